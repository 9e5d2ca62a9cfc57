//! The planner's occupancy term: the observed plasticine voxels carried by the model's
//! predicted node motion, compared with the goal's occupancy on the occupancy grid.
//!
//! The paper's loss compares 300 sampled points with 300 of the goal, and two samplings of one
//! shape are already ≈ 4 mm EMD apart: a grip that changes the shape by less than that is
//! ranked mostly by sampling noise (docs/RESULTS.md, "What MPC needs"). This term uses every
//! voxel instead. Each observed voxel centre follows the nodes near it (inverse-distance
//! weights over its nearest nodes, fixed at the state before the grip, as the training targets
//! follow the particles); the carried centres are splatted back onto the grid, each spreading
//! its one voxel of material over the eight cells around it (trilinear weights), a cell's
//! occupancy is its material capped at one, and the term is one minus the soft IoU with the
//! goal's occupancy:
//!
//! `m_c = min(Σ_p w_c(p), 1)`, `L = 1 − Σ m_c g_c / (Σ m_c + Σ g_c − Σ m_c g_c)`
//!
//! Where nothing moved it is exactly 1 − the occupancy IoU that the benchmark scores; it is
//! continuous in the carried points, and its gradient in the nodes' end positions is exact
//! (almost everywhere: the cap and the cells' faces are kinks). [`surrogate`] turns that
//! gradient into a tensor whose backward pass carries it through the rollout to the grips.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_dynamics::states::{carry, carry_weights};
use clayform_geom::{GridSpec, Point};
use nalgebra::Vector3;
use rayon::prelude::*;

use crate::{PlanError, Result};

/// Nodes each voxel follows.
pub const NEIGHBOURS: usize = 4;

/// Keeps a voxel sitting on a node from taking that node's motion alone (m).
const SOFTEN: f64 = 1e-3;

/// The goal side of the term: the goal's occupancy on a grid.
pub struct GoalVoxels {
    spec: GridSpec,
    occupied: Vec<bool>,
    count: usize,
}

impl GoalVoxels {
    /// The goal's occupancy on `spec` (non-zero: occupied; at least one voxel).
    pub fn new(spec: GridSpec, occupancy: &[u8]) -> Result<GoalVoxels> {
        if occupancy.len() != spec.len() {
            return Err(PlanError::Input(format!(
                "the goal's occupancy has {} voxels for a grid of {}",
                occupancy.len(),
                spec.len()
            )));
        }
        let occupied: Vec<bool> = occupancy.iter().map(|&v| v != 0).collect();
        let count = occupied.iter().filter(|&&o| o).count();
        if count == 0 {
            return Err(PlanError::Input("the goal's occupancy is empty".into()));
        }
        Ok(GoalVoxels {
            spec,
            occupied,
            count,
        })
    }

    /// The grid the goal's occupancy is on.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// Whether the goal has material in the cell holding `p` (off the grid: no).
    pub fn occupied_at(&self, p: &Point) -> bool {
        self.spec
            .index_of(p)
            .is_some_and(|i| self.occupied[self.spec.linear(i)])
    }
}

/// Sub-points a carried voxel is split into along each axis, as the loop carries them
/// ([`Carried::new`]'s `sub`). A pinch squeezes the material one way and stretches it
/// another, and voxel centres carried apart by more than a cell leave holes where they are
/// put back ([`subdivide`] fills them); but at the benchmark's one-grip goals' own grips the
/// split voxels score hardly better (1 − IoU 0.073 for 0.077 moved exactly as the particles,
/// 0.002 less through the model; `examples/error_budget.rs` in clayform-loop), and eight
/// times the points cost the planner 40 % of its evaluations in a 4 s budget. So: centres.
pub const SUBDIVISION: usize = 1;

/// The `sub³` sub-cell centres of each voxel centre of `voxels` (edge `voxel`): where a voxel
/// of material lies, sampled `sub` times finer along each axis.
pub fn subdivide(voxels: &[Point], voxel: f64, sub: usize) -> Vec<Point> {
    let sub = sub.max(1);
    let offsets: Vec<Vector3<f64>> = (0..sub * sub * sub)
        .map(|i| {
            let o = |j: usize| voxel * ((j as f64 + 0.5) / sub as f64 - 0.5);
            Vector3::new(o(i / (sub * sub)), o(i / sub % sub), o(i % sub))
        })
        .collect();
    voxels
        .iter()
        .flat_map(|c| offsets.iter().map(move |o| c + o))
        .collect()
}

/// The state side: the observed voxels (as sub-points, [`subdivide`]) and the nodes each
/// follows.
pub struct Carried {
    points: Vec<Point>,
    weights: Vec<Vec<(usize, f64)>>,
    nodes: usize,
    sub: usize,
}

impl Carried {
    /// The voxel centres `voxels` (edge `voxel`), each split into `sub³` sub-points
    /// ([`subdivide`]; 1: the centres themselves), following `nodes` (the model's state, the
    /// positions before the grip).
    pub fn new(voxels: &[Point], voxel: f64, sub: usize, nodes: &[Point]) -> Result<Carried> {
        if voxels.is_empty() || nodes.len() < NEIGHBOURS {
            return Err(PlanError::Input(format!(
                "{} observed voxels and {} nodes: the occupancy term needs voxels and {NEIGHBOURS} nodes",
                voxels.len(),
                nodes.len()
            )));
        }
        if sub == 0 || !(voxel.is_finite() && voxel > 0.0) {
            return Err(PlanError::Input(format!(
                "voxels of {voxel} m split {sub} times: needs a positive edge and at least 1"
            )));
        }
        let points = subdivide(voxels, voxel, sub);
        let weights = carry_weights(&points, nodes, NEIGHBOURS, SOFTEN);
        Ok(Carried {
            points,
            weights,
            nodes: nodes.len(),
            sub,
        })
    }

    /// The sub-points carried by the nodes' motion from `before` to `after`.
    pub fn moved(&self, before: &[Point], after: &[Point]) -> Result<Vec<Point>> {
        if before.len() != self.nodes || after.len() != self.nodes {
            return Err(PlanError::Input(format!(
                "{} and {} node positions for a term of {} nodes",
                before.len(),
                after.len(),
                self.nodes
            )));
        }
        Ok(carry(&self.points, &self.weights, before, after))
    }

    /// The term's value with the nodes moved from `before` to `after`, and its gradient in
    /// `after` (one row a node).
    pub fn loss(
        &self,
        before: &[Point],
        after: &[Point],
        goal: &GoalVoxels,
    ) -> Result<(f64, Vec<Vector3<f64>>)> {
        let moved = self.moved(before, after)?;
        let (value, d_moved) = soft_iou_loss(&moved, self.sub, goal);
        let mut d_nodes = vec![Vector3::zeros(); self.nodes];
        for (w, d) in self.weights.iter().zip(&d_moved) {
            for &(i, wi) in w {
                d_nodes[i] += d * wi;
            }
        }
        Ok((value, d_nodes))
    }

    /// The voxels carried from `before` to `after` put back on `spec` as [`Carried::score`]
    /// puts them: the centres of the cells that hold at least half a voxel.
    pub fn put_back(
        &self,
        before: &[Point],
        after: &[Point],
        spec: &GridSpec,
    ) -> Result<Vec<Point>> {
        Ok(occupied_cells(&self.moved(before, after)?, self.sub, spec)
            .into_iter()
            .map(|c| spec.centre(spec.unlinear(c)))
            .collect())
    }

    /// One minus the IoU with the goal of the voxels carried from `before` to `after`, put back
    /// on the grid: a cell is occupied where at least half a voxel of material lands in it
    /// ([`threshold_iou_loss`]). The plan's score, to compare with the state as it is.
    pub fn score(&self, before: &[Point], after: &[Point], goal: &GoalVoxels) -> Result<f64> {
        Ok(threshold_iou_loss(
            &self.moved(before, after)?,
            self.sub,
            goal,
        ))
    }
}

/// Material at which a (sub-)cell counts as full.
const FULL: f64 = 1.0 - 1e-9;

/// A (sub-)cell's material counted toward its cell: at most its own volume.
fn capped(m: f64) -> f64 {
    if m >= FULL { 1.0 } else { m }
}

/// Points put on a grid `sub` times finer than `spec` (the same origin), each one sub-cell of
/// material spread trilinearly over the eight sub-cells around it; a sub-cell holds at most
/// its own volume, a cell the mean of its sub-cells. With `sub` 1 the points are voxels of
/// `spec` itself.
struct Material {
    sub: usize,
    /// The sub-grid's edge (m) and size in sub-cells.
    edge: f64,
    fine_dims: [i64; 3],
    /// The box of sub-cells the points reach: its first sub-cell and its size.
    lo: [i64; 3],
    dims: [usize; 3],
    /// Each point's first sub-cell (in the box) and its fractions past it; `None` for a point
    /// whose sub-cells are all off the grid.
    corners: Vec<Option<([usize; 3], Vector3<f64>)>>,
    /// The sub-cells' material, in the box.
    fine: Vec<f64>,
    /// The cells of `spec` that hold material (linear index, ascending) and how much (0–1).
    cells: Vec<(usize, f64)>,
}

/// Index of cell `c` in a box of `dims` cells, x slowest (as `GridSpec::linear`).
fn boxed(dims: [usize; 3], c: [usize; 3]) -> usize {
    (c[0] * dims[1] + c[1]) * dims[2] + c[2]
}

/// Corner `corner` (0–7, bit `a` up along axis `a`) of the eight cells around a point whose
/// first cell is `first` and whose fractions past it are `t`: the cell, its trilinear weight,
/// and that weight's gradient in the point (for cells of edge `edge`).
#[inline]
fn corner(
    first: [usize; 3],
    t: &Vector3<f64>,
    corner: usize,
    edge: f64,
) -> ([usize; 3], f64, Vector3<f64>) {
    let mut cell = first;
    let mut w = 1.0;
    let mut dw = Vector3::repeat(1.0);
    for a in 0..3 {
        let up = (corner >> a) & 1 == 1;
        cell[a] += usize::from(up);
        let (wa, da) = if up { (t[a], 1.0) } else { (1.0 - t[a], -1.0) };
        for b in 0..3 {
            dw[b] *= if a == b { da / edge } else { wa };
        }
        w *= wa;
    }
    (cell, w, dw)
}

impl Material {
    fn new(moved: &[Point], sub: usize, spec: &GridSpec) -> Material {
        let sub = sub.max(1);
        let edge = spec.voxel / sub as f64;
        let fine_dims = spec.dims.map(|d| (d * sub) as i64);
        // Continuous sub-cell coordinates, sub-cell centres at integers.
        let based: Vec<Option<([i64; 3], Vector3<f64>)>> = moved
            .par_iter()
            .map(|p| {
                let f = (p - spec.origin) / edge - Vector3::repeat(0.5);
                let i0 = f.map(f64::floor);
                let base = [0, 1, 2].map(|a| i0[a] as i64);
                let on = (0..3).all(|a| base[a] >= -1 && base[a] < fine_dims[a]);
                on.then(|| (base, f - i0))
            })
            .collect();
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for (b, _) in based.iter().flatten() {
            for a in 0..3 {
                lo[a] = lo[a].min(b[a]);
                hi[a] = hi[a].max(b[a] + 1);
            }
        }
        if lo[0] > hi[0] {
            lo = [0; 3];
            hi = [-1; 3];
        }
        let dims = [0, 1, 2].map(|a| (hi[a] - lo[a] + 1).max(0) as usize);
        let corners: Vec<Option<([usize; 3], Vector3<f64>)>> = based
            .iter()
            .map(|b| b.map(|(b, t)| ([0, 1, 2].map(|a| (b[a] - lo[a]) as usize), t)))
            .collect();
        let mut fine = vec![0.0; dims[0] * dims[1] * dims[2]];
        for (c, t) in corners.iter().flatten() {
            for k in 0..8 {
                let (cell, w, _) = corner(*c, t, k, edge);
                fine[boxed(dims, cell)] += w;
            }
        }
        // Sub-cells to cells, in the cells' order (the same points give the same loss to
        // the bit: the loop's noise estimate compares them).
        let share = 1.0 / (sub * sub * sub) as f64;
        let (clo, chi) = (
            [0, 1, 2].map(|a| lo[a].max(0) / sub as i64),
            [0, 1, 2].map(|a| (hi[a].min(fine_dims[a] - 1)).max(-1).div_euclid(sub as i64)),
        );
        let cdims = [0, 1, 2].map(|a| (chi[a] - clo[a] + 1).max(0) as usize);
        let mut coarse = vec![0.0; cdims[0] * cdims[1] * cdims[2]];
        for i in 0..dims[0] {
            let gi = lo[0] + i as i64;
            if gi < 0 || gi >= fine_dims[0] {
                continue;
            }
            for j in 0..dims[1] {
                let gj = lo[1] + j as i64;
                if gj < 0 || gj >= fine_dims[1] {
                    continue;
                }
                for k in 0..dims[2] {
                    let gk = lo[2] + k as i64;
                    let m = fine[boxed(dims, [i, j, k])];
                    if gk < 0 || gk >= fine_dims[2] || m == 0.0 {
                        continue;
                    }
                    let c = [gi, gj, gk].map(|g| g / sub as i64);
                    let ci = [0, 1, 2].map(|a| (c[a] - clo[a]) as usize);
                    coarse[boxed(cdims, ci)] += capped(m) * share;
                }
            }
        }
        let mut cells = Vec::new();
        for i in 0..cdims[0] {
            for j in 0..cdims[1] {
                for k in 0..cdims[2] {
                    let m = coarse[boxed(cdims, [i, j, k])];
                    if m > 0.0 {
                        let c = [i, j, k];
                        cells.push((spec.linear([0, 1, 2].map(|a| c[a] + clo[a] as usize)), m));
                    }
                }
            }
        }
        Material {
            sub,
            edge,
            fine_dims,
            lo,
            dims,
            corners,
            fine,
            cells,
        }
    }

    /// The gradient of a loss in every point, given its derivative in a cell's material
    /// (`d_cell`, by linear index on `spec`) where the cell's sub-cell is not full.
    fn gradients(
        &self,
        spec: &GridSpec,
        d_cell: impl Fn(usize) -> f64 + Sync,
    ) -> Vec<Vector3<f64>> {
        let share = 1.0 / (self.sub * self.sub * self.sub) as f64;
        self.corners
            .par_iter()
            .map(|c| {
                let mut g = Vector3::zeros();
                let Some((c, t)) = c else { return g };
                for k in 0..8 {
                    let (cell, _, dw) = corner(*c, t, k, self.edge);
                    let global = [0, 1, 2].map(|a| self.lo[a] + cell[a] as i64);
                    if (0..3).any(|a| global[a] < 0 || global[a] >= self.fine_dims[a]) {
                        continue;
                    }
                    // A full sub-cell stays full whichever way this point moves (up to
                    // rounding: a rigid shift refills it exactly from its neighbours).
                    if self.fine[boxed(self.dims, cell)] >= FULL {
                        continue;
                    }
                    let parent = global.map(|x| (x / self.sub as i64) as usize);
                    g += dw * (share * d_cell(spec.linear(parent)));
                }
                g
            })
            .collect()
    }
}

/// One minus the IoU with the goal of the cells that hold at least half a voxel of the
/// points `moved` (each a sub-cell of a grid `sub` times finer, [`Carried::new`]; with 1 a
/// voxel). The soft IoU of [`soft_iou_loss`] counts a cell a moved surface passes half
/// through as half occupied, so any motion lowers it a little even where the shape meets the
/// goal; rounding to occupied or empty, as the voxels were observed, does not (a rigid shift
/// of under half a cell leaves them as they were).
pub fn threshold_iou_loss(moved: &[Point], sub: usize, goal: &GoalVoxels) -> f64 {
    cells_loss(&occupied_cells(moved, sub, &goal.spec), goal)
}

/// The cells of `spec` (linear indices, ascending) that hold at least half a voxel of the
/// points `moved` (each a sub-cell of a grid `sub` times finer; with 1 a voxel), splatted
/// trilinearly: carried voxels put back on the grid.
pub fn occupied_cells(moved: &[Point], sub: usize, spec: &GridSpec) -> Vec<usize> {
    Material::new(moved, sub, spec)
        .cells
        .into_iter()
        .filter(|&(_, m)| m >= 0.5)
        .map(|(c, _)| c)
        .collect()
}

/// One minus the IoU of the occupied `cells` (linear indices, no repeats) with the goal's.
pub fn cells_loss(cells: &[usize], goal: &GoalVoxels) -> f64 {
    let inter = cells
        .iter()
        .filter(|&&c| goal.occupied.get(c).copied().unwrap_or(false))
        .count();
    1.0 - inter as f64 / (cells.len() + goal.count - inter) as f64
}

/// One minus the soft IoU of the points `moved` (each a sub-cell of material of a grid `sub`
/// times finer than the goal's; with 1 a voxel) with the goal's occupancy, and its gradient
/// in each point.
pub fn soft_iou_loss(moved: &[Point], sub: usize, goal: &GoalVoxels) -> (f64, Vec<Vector3<f64>>) {
    let spec = &goal.spec;
    let material = Material::new(moved, sub, spec);
    let (mut inter, mut total) = (0.0, 0.0);
    for &(c, d) in &material.cells {
        let m = capped(d);
        total += m;
        if goal.occupied[c] {
            inter += m;
        }
    }
    let union = total + goal.count as f64 - inter;
    let value = 1.0 - inter / union;
    // d(1 − I/U)/dm_c for a cell of the goal (I and Σm grow alike: U stays) and for one
    // outside it (only U grows).
    let (in_goal, outside) = (-1.0 / union, inter / (union * union));
    let grads = material.gradients(spec, |c| if goal.occupied[c] { in_goal } else { outside });
    (value, grads)
}

/// A scalar tensor whose gradient in `end` (nodes × 3, on the autodiff graph) is `d_end`:
/// `Σ end ⊙ d_end`. Its value is not the loss; the loss is computed on the host.
pub fn surrogate(end: &Tensor<2>, d_end: &[Vector3<f64>], device: &Device) -> Tensor<1> {
    let flat: Vec<f32> = d_end
        .iter()
        .flat_map(|d| [d.x as f32, d.y as f32, d.z as f32])
        .collect();
    let c = Tensor::<2>::from_data(TensorData::new(flat, [d_end.len(), 3]), device);
    (end.clone() * c).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        GridSpec::new(Point::new(-0.01, -0.01, -0.01), 0.002, [10, 10, 10]).unwrap()
    }

    /// The centres of the cells `[i, j, k]` with `lo ≤ i, j, k < hi`, and their occupancy.
    fn block(lo: usize, hi: usize) -> (Vec<Point>, Vec<u8>) {
        let s = spec();
        let mut occ = vec![0u8; s.len()];
        let mut pts = Vec::new();
        for i in lo..hi {
            for j in lo..hi {
                for k in lo..hi {
                    occ[s.linear([i, j, k])] = 1;
                    pts.push(s.centre([i, j, k]));
                }
            }
        }
        (pts, occ)
    }

    #[test]
    fn unmoved_voxels_score_one_minus_their_iou() {
        let (pts, occ) = block(2, 6);
        let goal = GoalVoxels::new(spec(), &occ).unwrap();
        let (v, g) = soft_iou_loss(&pts, 1, &goal);
        assert!(v.abs() < 1e-12, "{v}");
        assert_eq!(g.len(), pts.len());
        // A 4³ block against a 3³ block in its corner: IoU 27 / 64.
        let (small, _) = block(2, 5);
        let (v, _) = soft_iou_loss(&small, 1, &goal);
        assert!((v - (1.0 - 27.0 / 64.0)).abs() < 1e-12, "{v}");
    }

    #[test]
    fn a_half_cell_shift_halves_the_boundary() {
        // A 4³ block moved half a cell along x: the first and the new last layer hold half a
        // voxel each, the rest stay full: the intersection is 3·16 + 0.5·16 = 56, the union
        // 64 + 0.5·16 = 72.
        let (pts, occ) = block(2, 6);
        let goal = GoalVoxels::new(spec(), &occ).unwrap();
        let moved: Vec<Point> = pts
            .iter()
            .map(|p| p + Vector3::new(1e-3, 0.0, 0.0))
            .collect();
        let (v, g) = soft_iou_loss(&moved, 1, &goal);
        assert!((v - (1.0 - 56.0 / 72.0)).abs() < 1e-9, "{v}");
        // The same points give the same loss to the bit, whatever the cells' hashing.
        for _ in 0..4 {
            assert_eq!(soft_iou_loss(&moved, 1, &goal).0.to_bits(), v.to_bits());
        }
        // Moving on along +x only loses more: every point's x gradient is ≥ 0.
        assert!(g.iter().all(|d| d.x >= -1e-15), "{g:?}");
        // Put back on the grid the half-filled layers tie at 0.5 and both count: 80 cells,
        // 64 of them the goal's. A shift of 0.3 of a cell rounds back to the block itself.
        assert!((threshold_iou_loss(&moved, 1, &goal) - (1.0 - 64.0 / 80.0)).abs() < 1e-12);
        let near: Vec<Point> = pts
            .iter()
            .map(|p| p + Vector3::new(6e-4, 0.0, 0.0))
            .collect();
        assert_eq!(threshold_iou_loss(&near, 1, &goal), 0.0);
    }

    #[test]
    fn subdivided_voxels_at_rest_score_one_minus_their_iou() {
        let (_, occ) = block(2, 6);
        let goal = GoalVoxels::new(spec(), &occ).unwrap();
        let (small, _) = block(2, 5);
        let sub = subdivide(&small, 0.002, 2);
        assert_eq!(sub.len(), 27 * 8);
        let (v, _) = soft_iou_loss(&sub, 2, &goal);
        assert!((v - (1.0 - 27.0 / 64.0)).abs() < 1e-12, "{v}");
        let v = threshold_iou_loss(&sub, 2, &goal);
        assert!((v - (1.0 - 27.0 / 64.0)).abs() < 1e-12, "{v}");
    }

    #[test]
    fn a_squeeze_that_stretches_keeps_its_cells_when_subdivided() {
        // A 4³ block squeezed by f along x and stretched by f along z about its lower corner
        // (its volume kept): for f 1.75 and 2.25 it fills x cells 1–2 (the second 0.29 and
        // 0.78 of a cell past the first), y 1–4, z from 1 for 7 and 9 cells. Its voxel centres
        // alone, 3.5 and 4.5 mm apart along z, leave layers half empty; sub-points 1.75 and
        // 2.25 mm apart do not.
        let s = spec();
        let (voxels, _) = block(1, 5);
        let corner = s.origin + Vector3::repeat(s.voxel);
        for (f, top, lost) in [(1.75, 7, 0.1), (2.25, 9, 0.3)] {
            let mut ideal = vec![0u8; s.len()];
            for i in 1..3 {
                for j in 1..5 {
                    for k in 1..1 + top {
                        ideal[s.linear([i, j, k])] = 1;
                    }
                }
            }
            let goal = GoalVoxels::new(s, &ideal).unwrap();
            let loss = |sub: usize| {
                let moved: Vec<Point> = subdivide(&voxels, s.voxel, sub)
                    .iter()
                    .map(|p| {
                        let d = p - corner;
                        corner + Vector3::new(d.x / f, d.y, d.z * f)
                    })
                    .collect();
                threshold_iou_loss(&moved, sub, &goal)
            };
            assert!(loss(1) > lost, "f {f}: {}", loss(1));
            assert_eq!(loss(2), 0.0, "f {f}");
        }
    }

    #[test]
    fn the_node_gradient_matches_finite_differences() {
        for sub in [1, 2] {
            node_gradient_matches(sub);
        }
    }

    fn node_gradient_matches(sub: usize) {
        let (voxels, _) = block(3, 7);
        let (_, occ) = block(2, 6);
        let goal = GoalVoxels::new(spec(), &occ).unwrap();
        let nodes: Vec<Point> = voxels.iter().step_by(5).copied().collect();
        let term = Carried::new(&voxels, 0.002, sub, &nodes).unwrap();
        let after: Vec<Point> = nodes
            .iter()
            .enumerate()
            .map(|(i, p)| {
                p + Vector3::new(3e-4 * (i % 3) as f64, -7e-4, 2e-4 * (i % 2) as f64 - 4e-4)
            })
            .collect();
        let (v, d) = term.loss(&nodes, &after, &goal).unwrap();
        let h = 1e-8;
        for i in [0, 4, 9] {
            for a in 0..3 {
                let mut moved = after.clone();
                moved[i][a] += h;
                let (v2, _) = term.loss(&nodes, &moved, &goal).unwrap();
                let fd = (v2 - v) / h;
                assert!(
                    (fd - d[i][a]).abs() < 1e-4 * (1.0 + d[i][a].abs()),
                    "sub {sub}, node {i} axis {a}: {fd} vs {}",
                    d[i][a]
                );
            }
        }
    }

    #[test]
    fn voxels_follow_their_nodes() {
        let (nodes, _) = block(2, 4);
        let term = Carried::new(&nodes, 0.002, 1, &nodes).unwrap();
        let shift = Vector3::new(0.003, 0.0, -0.001);
        let after: Vec<Point> = nodes.iter().map(|p| p + shift).collect();
        // A rigid shift of every node shifts every voxel by it (the weights sum to one).
        for (m, v) in term.moved(&nodes, &after).unwrap().iter().zip(&nodes) {
            assert!((m - v - shift).norm() < 1e-12);
        }
        assert!(term.moved(&nodes, &after[1..]).is_err());
        assert!(GoalVoxels::new(spec(), &[0u8; 3]).is_err());
        assert!(GoalVoxels::new(spec(), &vec![0u8; spec().len()]).is_err());
    }
}

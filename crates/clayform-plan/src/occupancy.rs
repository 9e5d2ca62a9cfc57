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
}

/// The state side: the observed voxel centres and the nodes each follows.
pub struct Carried {
    voxels: Vec<Point>,
    weights: Vec<Vec<(usize, f64)>>,
    nodes: usize,
}

impl Carried {
    /// `voxels` following `nodes` (the model's state, the positions before the grip).
    pub fn new(voxels: Vec<Point>, nodes: &[Point]) -> Result<Carried> {
        if voxels.is_empty() || nodes.len() < NEIGHBOURS {
            return Err(PlanError::Input(format!(
                "{} observed voxels and {} nodes: the occupancy term needs voxels and {NEIGHBOURS} nodes",
                voxels.len(),
                nodes.len()
            )));
        }
        let weights = carry_weights(&voxels, nodes, NEIGHBOURS, SOFTEN);
        Ok(Carried {
            voxels,
            weights,
            nodes: nodes.len(),
        })
    }

    /// The voxels carried by the nodes' motion from `before` to `after`.
    pub fn moved(&self, before: &[Point], after: &[Point]) -> Result<Vec<Point>> {
        if before.len() != self.nodes || after.len() != self.nodes {
            return Err(PlanError::Input(format!(
                "{} and {} node positions for a term of {} nodes",
                before.len(),
                after.len(),
                self.nodes
            )));
        }
        Ok(carry(&self.voxels, &self.weights, before, after))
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
        let (value, d_moved) = soft_iou_loss(&moved, goal);
        let mut d_nodes = vec![Vector3::zeros(); self.nodes];
        for (w, d) in self.weights.iter().zip(&d_moved) {
            for &(i, wi) in w {
                d_nodes[i] += d * wi;
            }
        }
        Ok((value, d_nodes))
    }

    /// One minus the IoU with the goal of the voxels carried from `before` to `after`, put back
    /// on the grid: a cell is occupied where at least half a voxel of material lands in it
    /// ([`threshold_iou_loss`]). The plan's score, to compare with the state as it is.
    pub fn score(&self, before: &[Point], after: &[Point], goal: &GoalVoxels) -> Result<f64> {
        Ok(threshold_iou_loss(&self.moved(before, after)?, goal))
    }
}

/// The eight cells around a point (linear indices, `None` off the grid) and each one's
/// trilinear weight with its gradient in the point.
type Splat = [(Option<usize>, f64, Vector3<f64>); 8];

/// The [`Splat`] of `p` on `spec`.
fn splat(spec: &GridSpec, p: &Point) -> Splat {
    // Continuous cell coordinates, cell centres at integers.
    let f = (p - spec.origin) / spec.voxel - Vector3::repeat(0.5);
    let i0 = f.map(f64::floor);
    let t = f - i0;
    std::array::from_fn(|corner| {
        let mut w = 1.0;
        let mut dw = Vector3::repeat(1.0);
        let mut cell = [0usize; 3];
        let mut inside = true;
        for a in 0..3 {
            let up = (corner >> a) & 1 == 1;
            let c = i0[a] as i64 + i64::from(up);
            inside &= c >= 0 && (c as usize) < spec.dims[a];
            cell[a] = c.max(0) as usize;
            let (wa, da) = if up { (t[a], 1.0) } else { (1.0 - t[a], -1.0) };
            for b in 0..3 {
                dw[b] *= if a == b { da / spec.voxel } else { wa };
            }
            w *= wa;
        }
        (inside.then(|| spec.linear(cell)), w, dw)
    })
}

/// The points `moved` splatted on `spec`, and the material of every cell they reach (a voxel
/// of material a point).
fn material(
    moved: &[Point],
    spec: &GridSpec,
) -> (Vec<Splat>, std::collections::HashMap<usize, f64>) {
    let splats: Vec<Splat> = moved.par_iter().map(|p| splat(spec, p)).collect();
    let mut material = std::collections::HashMap::<usize, f64>::with_capacity(4 * moved.len());
    for s in &splats {
        for &(cell, w, _) in s {
            if let Some(c) = cell {
                *material.entry(c).or_default() += w;
            }
        }
    }
    (splats, material)
}

/// One minus the IoU with the goal of the cells that hold at least half a voxel of the
/// points `moved` (a voxel each). The soft IoU of [`soft_iou_loss`] counts a cell a moved
/// surface passes half through as half occupied, so any motion lowers it a little even where
/// the shape meets the goal; rounding to occupied or empty, as the voxels were observed, does
/// not (a rigid shift of under half a cell leaves them as they were).
pub fn threshold_iou_loss(moved: &[Point], goal: &GoalVoxels) -> f64 {
    cells_loss(&occupied_cells(moved, &goal.spec), goal)
}

/// The cells of `spec` (linear indices, ascending) that hold at least half a voxel of the
/// points `moved` splatted trilinearly: carried voxels put back on the grid.
pub fn occupied_cells(moved: &[Point], spec: &GridSpec) -> Vec<usize> {
    let mut cells: Vec<usize> = material(moved, spec)
        .1
        .into_iter()
        .filter(|&(_, d)| d >= 0.5)
        .map(|(c, _)| c)
        .collect();
    cells.sort_unstable();
    cells
}

/// One minus the IoU of the occupied `cells` (linear indices, no repeats) with the goal's.
pub fn cells_loss(cells: &[usize], goal: &GoalVoxels) -> f64 {
    let inter = cells
        .iter()
        .filter(|&&c| goal.occupied.get(c).copied().unwrap_or(false))
        .count();
    1.0 - inter as f64 / (cells.len() + goal.count - inter) as f64
}

/// Material at which a cell counts as full.
const FULL: f64 = 1.0 - 1e-9;

/// One minus the soft IoU of the points `moved` (each one voxel of material) with the goal's
/// occupancy, and its gradient in each point.
pub fn soft_iou_loss(moved: &[Point], goal: &GoalVoxels) -> (f64, Vec<Vector3<f64>>) {
    let spec = &goal.spec;
    let (splats, material) = material(moved, spec);
    // Summed in the cells' order: the map's own order changes from run to run, and the same
    // points must give the same loss to the bit (the loop's noise estimate compares them).
    let mut cells: Vec<(usize, f64)> = material.iter().map(|(&c, &d)| (c, d)).collect();
    cells.sort_unstable_by_key(|&(c, _)| c);
    let (mut inter, mut total) = (0.0, 0.0);
    for &(c, d) in &cells {
        let m = if d >= FULL { 1.0 } else { d };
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
    let grads = splats
        .par_iter()
        .map(|s| {
            let mut g = Vector3::zeros();
            for &(cell, _, dw) in s {
                // A full cell stays full whichever way this point moves (up to rounding: a
                // rigid shift refills it exactly from its neighbours).
                if let Some(c) = cell
                    && material[&c] < FULL
                {
                    g += dw * if goal.occupied[c] { in_goal } else { outside };
                }
            }
            g
        })
        .collect();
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
        let (v, g) = soft_iou_loss(&pts, &goal);
        assert!(v.abs() < 1e-12, "{v}");
        assert_eq!(g.len(), pts.len());
        // A 4³ block against a 3³ block in its corner: IoU 27 / 64.
        let (small, _) = block(2, 5);
        let (v, _) = soft_iou_loss(&small, &goal);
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
        let (v, g) = soft_iou_loss(&moved, &goal);
        assert!((v - (1.0 - 56.0 / 72.0)).abs() < 1e-9, "{v}");
        // The same points give the same loss to the bit, whatever the cells' hashing.
        for _ in 0..4 {
            assert_eq!(soft_iou_loss(&moved, &goal).0.to_bits(), v.to_bits());
        }
        // Moving on along +x only loses more: every point's x gradient is ≥ 0.
        assert!(g.iter().all(|d| d.x >= -1e-15), "{g:?}");
        // Put back on the grid the half-filled layers tie at 0.5 and both count: 80 cells,
        // 64 of them the goal's. A shift of 0.3 of a cell rounds back to the block itself.
        assert!((threshold_iou_loss(&moved, &goal) - (1.0 - 64.0 / 80.0)).abs() < 1e-12);
        let near: Vec<Point> = pts
            .iter()
            .map(|p| p + Vector3::new(6e-4, 0.0, 0.0))
            .collect();
        assert_eq!(threshold_iou_loss(&near, &goal), 0.0);
    }

    #[test]
    fn the_node_gradient_matches_finite_differences() {
        let (voxels, _) = block(3, 7);
        let (_, occ) = block(2, 6);
        let goal = GoalVoxels::new(spec(), &occ).unwrap();
        let nodes: Vec<Point> = voxels.iter().step_by(5).copied().collect();
        let term = Carried::new(voxels, &nodes).unwrap();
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
                    "node {i} axis {a}: {fd} vs {}",
                    d[i][a]
                );
            }
        }
    }

    #[test]
    fn voxels_follow_their_nodes() {
        let (nodes, _) = block(2, 4);
        let term = Carried::new(nodes.clone(), &nodes).unwrap();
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

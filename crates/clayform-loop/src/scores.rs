//! Sampling-free shape scores: the object's plasticine occupancy on the occupancy grid against
//! the goal's, at 2 mm and 4 mm, its top-view silhouette, and its heightmap — what 300-point
//! EMD/CD/DCD measure only through the sampling's ≈ 4.3 mm floor.
//!
//! An occupancy is one byte a voxel of `GridSpec::occupancy()` (1 plasticine, 0 not). Points
//! (the simulator's particles, a goal's solid lattice) become one as the occupancy oracle makes
//! it: each point spreads its volume over a smooth field, and a voxel is plasticine where its
//! centre is inside the field's ½ level (`clayform_render::Surface`).

use clayform_geom::{GridSpec, Point, class};
use clayform_render::Surface;
use serde::{Deserialize, Serialize};

/// The plasticine occupancy of `points`, each standing for `point_volume` m³, the surface field
/// on `cell`-sized cells (the renderer's `surface_cell`).
pub fn occupancy(points: &[Point], point_volume: f64, cell: f64) -> Vec<u8> {
    let spec = GridSpec::occupancy();
    let mut out = vec![0u8; spec.len()];
    if points.is_empty() {
        return out;
    }
    let surface = Surface::from_particles(points, point_volume, cell);
    let Some((lo, hi)) = surface.bounds() else {
        return out;
    };
    let [_, ny, nz] = spec.dims;
    for (i, v) in out.iter_mut().enumerate() {
        let c = spec.centre([i / (ny * nz), (i / nz) % ny, i % nz]);
        let inside_box = (0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]);
        if inside_box && surface.contains(&c) {
            *v = 1;
        }
    }
    out
}

/// The linear indices of an occupancy's occupied (non-zero) voxels, ascending.
pub fn occupied(occupancy: &[u8]) -> impl Iterator<Item = usize> + '_ {
    occupancy
        .iter()
        .enumerate()
        .filter(|(_, v)| **v != 0)
        .map(|(i, _)| i)
}

/// The plasticine of a class grid (`occ_gt.npy`, `occ_oracle.npy`, the network's prediction).
pub fn plasticine(classes: &[u8]) -> Vec<u8> {
    classes
        .iter()
        .map(|&c| u8::from(c == class::PLASTICINE))
        .collect()
}

/// The scores of a state's occupancy against a goal's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeScores {
    /// Intersection over union of the plasticine voxels, 2 mm grid.
    pub iou_2mm: f64,
    /// The same on the 4 mm grid (a 4 mm voxel is plasticine where at least half of its eight
    /// 2 mm voxels are).
    pub iou_4mm: f64,
    /// Intersection over union of the top views (columns holding any plasticine).
    pub silhouette_iou: f64,
    /// Mean absolute difference of the heightmaps (each column's top above the plane, 0 where
    /// empty) over the columns either holds material in (mm).
    pub height_mae_mm: f64,
}

/// IoU of two masks (1 where both are empty).
fn iou(a: &[u8], b: &[u8]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        inter += usize::from(x != 0 && y != 0);
        union += usize::from(x != 0 || y != 0);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// A mask pooled 2 × 2 × 2: a coarse voxel is set where at least half of its children are.
fn pooled(mask: &[u8], dims: [usize; 3]) -> (Vec<u8>, [usize; 3]) {
    let [nx, ny, nz] = dims;
    let d = [nx / 2, ny / 2, nz / 2];
    let mut out = vec![0u8; d[0] * d[1] * d[2]];
    for i in 0..d[0] {
        for j in 0..d[1] {
            for k in 0..d[2] {
                let mut n = 0;
                for (a, b, c) in (0..8).map(|m| (m & 1, (m >> 1) & 1, m >> 2)) {
                    let idx = ((2 * i + a) * ny + 2 * j + b) * nz + 2 * k + c;
                    n += usize::from(mask[idx] != 0);
                }
                out[(i * d[1] + j) * d[2] + k] = u8::from(n >= 4);
            }
        }
    }
    (out, d)
}

/// Each column's top above the plane z = 0 (m): the top face of its highest set voxel (0 where
/// empty), column `i·ny + j` at (x, y) index (i, j) of `spec`.
pub fn heightmap(mask: &[u8], spec: &GridSpec) -> Vec<f64> {
    let [nx, ny, nz] = spec.dims;
    (0..nx * ny)
        .map(|col| {
            (0..nz)
                .rev()
                .find(|&k| mask[col * nz + k] != 0)
                .map_or(0.0, |k| {
                    (spec.origin.z + (k + 1) as f64 * spec.voxel).max(0.0)
                })
        })
        .collect()
}

/// The scores of `state` against `goal`, both occupancies of `spec`.
pub fn shape_scores(state: &[u8], goal: &[u8], spec: &GridSpec) -> ShapeScores {
    assert_eq!(
        state.len(),
        spec.len(),
        "the state's occupancy is of another grid"
    );
    assert_eq!(
        goal.len(),
        spec.len(),
        "the goal's occupancy is of another grid"
    );
    let (s4, _) = pooled(state, spec.dims);
    let (g4, _) = pooled(goal, spec.dims);
    let (hs, hg) = (heightmap(state, spec), heightmap(goal, spec));
    let top = |h: &[f64]| h.iter().map(|&v| u8::from(v > 0.0)).collect::<Vec<u8>>();
    let (mut sum, mut n) = (0.0, 0usize);
    for (&a, &b) in hs.iter().zip(&hg) {
        if a > 0.0 || b > 0.0 {
            sum += (a - b).abs() * 1e3;
            n += 1;
        }
    }
    ShapeScores {
        iou_2mm: iou(state, goal),
        iou_4mm: iou(&s4, &g4),
        silhouette_iou: iou(&top(&hs), &top(&hg)),
        height_mae_mm: if n == 0 { 0.0 } else { sum / n as f64 },
    }
}

/// The share of the gap from the start to a perfect score that a run closed:
/// (IoU_final − IoU_initial) / (1 − IoU_initial); `None` where the start is already perfect.
pub fn gap_closed(initial: f64, last: f64) -> Option<f64> {
    (initial < 1.0).then(|| (last - initial) / (1.0 - initial))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box of voxels `[x0, x1) × [y0, y1) × [z0, z1)` on the occupancy grid.
    fn cuboid(x: [usize; 2], y: [usize; 2], z: [usize; 2]) -> Vec<u8> {
        let spec = GridSpec::occupancy();
        let [_, ny, nz] = spec.dims;
        let mut m = vec![0u8; spec.len()];
        for i in x[0]..x[1] {
            for j in y[0]..y[1] {
                for k in z[0]..z[1] {
                    m[(i * ny + j) * nz + k] = 1;
                }
            }
        }
        m
    }

    #[test]
    fn identical_shapes_score_one_and_disjoint_ones_zero() {
        let spec = GridSpec::occupancy();
        let a = cuboid([30, 60], [30, 60], [5, 15]);
        let s = shape_scores(&a, &a, &spec);
        assert_eq!(
            s,
            ShapeScores {
                iou_2mm: 1.0,
                iou_4mm: 1.0,
                silhouette_iou: 1.0,
                height_mae_mm: 0.0
            }
        );
        let b = cuboid([70, 90], [30, 60], [5, 15]);
        let d = shape_scores(&a, &b, &spec);
        assert_eq!((d.iou_2mm, d.iou_4mm, d.silhouette_iou), (0.0, 0.0, 0.0));
        // Every column of either holds 20 mm against none.
        assert!((d.height_mae_mm - 20.0).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn half_overlaps_score_a_half() {
        let spec = GridSpec::occupancy();
        // The same footprint, one twice as tall: half the volume shared, the same top view.
        let low = cuboid([30, 60], [30, 60], [6, 16]);
        let tall = cuboid([30, 60], [30, 60], [6, 26]);
        let s = shape_scores(&low, &tall, &spec);
        assert!((s.iou_2mm - 0.5).abs() < 1e-12, "{s:?}");
        assert!((s.iou_4mm - 0.5).abs() < 1e-12, "{s:?}");
        assert_eq!(s.silhouette_iou, 1.0);
        assert!((s.height_mae_mm - 20.0).abs() < 1e-9, "{s:?}");
        // Side by side, half of each shared: 1/3 of the union.
        let a = cuboid([30, 50], [30, 60], [6, 16]);
        let b = cuboid([40, 60], [30, 60], [6, 16]);
        let s = shape_scores(&a, &b, &spec);
        assert!((s.iou_2mm - 1.0 / 3.0).abs() < 1e-12, "{s:?}");
        assert!((s.silhouette_iou - 1.0 / 3.0).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn a_lattice_fills_the_box_it_samples() {
        // A 1 mm lattice filling [−20, 20] × [−20, 20] × [0, 20] mm.
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                for k in 0..20 {
                    pts.push(Point::new(
                        -0.0195 + i as f64 * 0.001,
                        -0.0195 + j as f64 * 0.001,
                        0.0005 + k as f64 * 0.001,
                    ));
                }
            }
        }
        let occ = occupancy(&pts, 1e-9, 0.001);
        // The box is 20 × 20 × 10 voxels of 2 mm (the plane at z index 5).
        let want = cuboid([40, 60], [40, 60], [5, 15]);
        let s = shape_scores(&occ, &want, &GridSpec::occupancy());
        assert!(s.iou_2mm > 0.9, "{s:?}");
        assert!(s.height_mae_mm < 1.0, "{s:?}");
    }

    #[test]
    fn the_gap_closed_is_a_share_of_what_was_left() {
        let near = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-12);
        assert!(near(gap_closed(0.5, 1.0), 1.0));
        assert!(near(gap_closed(0.5, 0.75), 0.5));
        assert!(near(gap_closed(0.6, 0.5), -0.25));
        assert_eq!(gap_closed(1.0, 1.0), None);
    }
}

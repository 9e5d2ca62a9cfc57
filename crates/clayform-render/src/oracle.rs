//! The occupancy oracle: the simulator's own state voxelised into the occupancy grid — the truth
//! the RGB-D pipeline and the occupancy network are scored against.

use clayform_geom::{GridSpec, Point, VoxelGrid};
use rayon::prelude::*;

use crate::render::Finger;
use crate::surface::Surface;

/// Voxel classes: defined once, in `clayform-geom`.
pub use clayform_geom::class;

/// Voxelises a state: a voxel is gripper when its centre is inside a finger, else plasticine
/// when its centre is inside the surface the renderer draws, else plane when it is the layer
/// just below z = 0 (the acrylic's top, one voxel thick) within the plane's extent
/// `plane_size`, else empty.
pub fn occupancy_oracle(
    spec: &GridSpec,
    surface: &Surface,
    fingers: &[Finger],
    plane_size: [f64; 2],
) -> VoxelGrid<u8> {
    let [nx, ny, nz] = spec.dims;
    let plane_k = spec.index_of(&Point::new(spec.origin.x, spec.origin.y, -0.5 * spec.voxel));
    let plane_k = plane_k.map(|i| i[2]);
    let bounds = surface.bounds();
    let mut data = vec![class::EMPTY; spec.len()];
    data.par_chunks_mut(ny * nz)
        .enumerate()
        .for_each(|(i, slab)| {
            for j in 0..ny {
                for k in 0..nz {
                    let c = spec.centre([i, j, k]);
                    let in_box = |(lo, hi): ([f64; 3], [f64; 3])| {
                        (0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a])
                    };
                    slab[j * nz + k] = if fingers.iter().any(|f| f.contains(&c)) {
                        class::GRIPPER
                    } else if bounds.is_some_and(in_box) && surface.contains(&c) {
                        class::PLASTICINE
                    } else if Some(k) == plane_k
                        && c.x.abs() <= 0.5 * plane_size[0]
                        && c.y.abs() <= 0.5 * plane_size[1]
                    {
                        class::PLANE
                    } else {
                        class::EMPTY
                    };
                }
            }
        });
    let _ = nx;
    VoxelGrid::from_data(*spec, data).expect("sized to the spec")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_by_priority() {
        let spec = GridSpec::occupancy();
        let mut pts = Vec::new();
        // A 32 × 32 × 16 mm box whose faces lie on voxel faces.
        let s = 0.0016;
        for i in 0..20 {
            for j in 0..20 {
                for k in 0..10 {
                    pts.push(Point::new(
                        -0.016 + (i as f64 + 0.5) * s,
                        -0.016 + (j as f64 + 0.5) * s,
                        (k as f64 + 0.5) * s,
                    ));
                }
            }
        }
        let surf = Surface::from_particles(&pts, s * s * s, 0.001);
        let finger = Finger::vertical([0.0, 0.0, 0.08], 0.0075, 0.15);
        let occ = occupancy_oracle(&spec, &surf, &[finger], [0.4, 0.4]);
        let count = |c: u8| occ.data.iter().filter(|&&v| v == c).count();
        assert_eq!(count(class::PLANE), 100 * 100);
        assert!(
            occ.data
                .iter()
                .enumerate()
                .all(|(l, &v)| (v == class::PLANE) == (spec.unlinear(l)[2] == 4))
        );
        // Without the finger: the box, 16 × 16 × 8 voxels less its rounded edges.
        let bare = occupancy_oracle(&spec, &surf, &[], [0.4, 0.4]);
        let bare_plast = bare
            .data
            .iter()
            .filter(|&&v| v == class::PLASTICINE)
            .count();
        let ratio = bare_plast as f64 / (16.0 * 16.0 * 8.0);
        assert!(ratio > 0.95 && ratio <= 1.0, "{bare_plast}");
        // With it, the finger's voxels inside the box are gripper instead.
        let taken = occ
            .data
            .iter()
            .zip(&bare.data)
            .filter(|(a, b)| **a == class::GRIPPER && **b == class::PLASTICINE)
            .count();
        assert!(taken > 0);
        assert_eq!(count(class::PLASTICINE) + taken, bare_plast);
        let c = occ.at_point(&Point::new(0.0, 0.0, 0.01)).copied();
        assert_eq!(c, Some(class::GRIPPER));
        let c = occ.at_point(&Point::new(0.01, 0.01, 0.007)).copied();
        assert_eq!(c, Some(class::PLASTICINE));
    }
}

//! The state representations of the paper's Table I: 300 points standing for the plasticine,
//! from this pipeline's occupancy (`occ-gt`) or from RoboCraft's and RoboCook's point-cloud
//! methods on the four upper RGB-D views (`crop`, `patch`, `surface`).

use clayform_geom::{Capsule, Point, PointIndex, farthest_points};

use crate::config::OccGtConfig;
use crate::error::{OccGtError, Result};
use crate::pipeline::reconstruct;
use crate::poisson::Implicit;
use crate::segment::{View, back_project, colour_filter, platform_and_roi};

/// Points in the state.
pub const STATE_POINTS: usize = 300;

/// FPS of the plasticine voxel centres of a class grid (`occ-gt`).
pub fn occupancy_state(
    spec: &clayform_geom::GridSpec,
    classes: &[u8],
    k: usize,
) -> Result<Vec<Point>> {
    let pts: Vec<Point> = (0..classes.len())
        .filter(|&l| classes[l] == crate::class::PLASTICINE)
        .map(|l| spec.centre(spec.unlinear(l)))
        .collect();
    fps(&pts, k)
}

/// Relabels as gripper every plasticine voxel whose centre lies inside one of the known
/// `fingers` (the robot's kinematics). The RGB-D pipeline and RoboCraft's `crop` use the same
/// poses; a network that reads colour alone marks some of the finger's volume plasticine where
/// a finger presses into the object, and nothing can be there.
pub fn clear_fingers(spec: &clayform_geom::GridSpec, classes: &mut [u8], fingers: &[Capsule]) {
    for f in fingers {
        spec.for_each_inside(f, |l| {
            if classes[l] == crate::class::PLASTICINE {
                classes[l] = crate::class::GRIPPER;
            }
        });
    }
}

/// Clears (relabels empty) every plasticine voxel whose centre lies inside one of the `swept`
/// capsules: the poses the fingers took since the latest grip began (the robot's kinematics).
/// A finger is rigid and pushes the plasticine ahead of it, so the channel it leaves behind is
/// empty but for the elastic recovery as it opens (at a grip's end 3–4 % of the channel's voxels
/// hold plasticine again in the simulator's oracle); a network that reads colour alone fills
/// the groove a finger cuts into the slab (docs/HISTORY.md, Table I). Earlier grips are not swept:
/// the slab slides and deforms under the next grip, and their channels fill.
pub fn clear_swept(spec: &clayform_geom::GridSpec, classes: &mut [u8], swept: &[Capsule]) {
    for f in swept {
        spec.for_each_inside(f, |l| {
            if classes[l] == crate::class::PLASTICINE {
                classes[l] = crate::class::EMPTY;
            }
        });
    }
}

fn fps(points: &[Point], k: usize) -> Result<Vec<Point>> {
    if points.len() < k {
        return Err(OccGtError::Input(format!(
            "only {} plasticine points for a {k}-point state",
            points.len()
        )));
    }
    farthest_points(points, k).map_err(|e| OccGtError::Input(e.to_string()))
}

/// RoboCraft's reconstruction shared by `crop` and `patch`: the views fused, cropped to the
/// platform and ROI, colour-segmented, Poisson-meshed; a lattice of points inside the mesh,
/// less those inside the fingers, less statistical outliers. Dense (before FPS).
pub fn robocraft_points(
    views: &[View<'_>],
    fingers: &[Capsule],
    cfg: &OccGtConfig,
    lattice: f64,
) -> Result<Vec<Point>> {
    let implicit = plasticine_implicit(views, cfg)?;
    let (lo, hi) = implicit.bounds();
    let grid = clayform_geom::GridSpec::covering(lo, hi, lattice)
        .map_err(|e| OccGtError::Input(e.to_string()))?;
    let pts: Vec<Point> = grid
        .centres()
        .filter(|p| p.z >= 0.0 && implicit.contains(p) && !fingers.iter().any(|f| f.contains(p)))
        .collect();
    Ok(remove_outliers(&pts, 20, 2.0))
}

fn plasticine_implicit(views: &[View<'_>], cfg: &OccGtConfig) -> Result<Implicit> {
    let eyes: Vec<Point> = views.iter().map(|v| v.camera.centre()).collect();
    let cloud = back_project(views)?;
    let roi = platform_and_roi(&cloud, cfg);
    let (plasticine, _) = colour_filter(&roi, cfg);
    reconstruct(
        &plasticine,
        &eyes,
        cfg,
        &clayform_geom::GridSpec::occupancy(),
    )
    .map(|r| r.implicit)
    .ok_or_else(|| OccGtError::Input("no plasticine in view".into()))
}

/// Statistical outlier removal (Open3D's `remove_statistical_outlier`): drop points whose mean
/// distance to their `k` nearest neighbours exceeds the mean of that over all points by
/// `std_ratio` standard deviations.
pub fn remove_outliers(points: &[Point], k: usize, std_ratio: f64) -> Vec<Point> {
    if points.len() <= k {
        return points.to_vec();
    }
    let index = PointIndex::new(points);
    let mean_d: Vec<f64> = points
        .iter()
        .map(|p| {
            let nb = index.k_nearest(p, k + 1);
            nb.iter().skip(1).map(|n| n.distance).sum::<f64>() / k as f64
        })
        .collect();
    let (mu, sd) = clayform_geom::math::mean_std(&mean_d);
    points
        .iter()
        .zip(&mean_d)
        .filter(|(_, d)| **d <= mu + std_ratio * sd)
        .map(|(p, _)| *p)
        .collect()
}

/// `crop`: FPS of [`robocraft_points`].
pub fn crop_state(dense: &[Point], k: usize) -> Result<Vec<Point>> {
    fps(dense, k)
}

/// `patch`: [`robocraft_points`] with the regions the fingers hide filled from the previous
/// frame's dense points: a previous point joins when it is outside the fingers, within
/// `reach` of one (where they occlude), and farther than `gap` from every current point.
pub fn patch_points(
    dense: &[Point],
    previous: &[Point],
    fingers: &[Capsule],
    reach: f64,
    gap: f64,
) -> Vec<Point> {
    if fingers.is_empty() || previous.is_empty() {
        return dense.to_vec();
    }
    let index = PointIndex::new(dense);
    let mut out = dense.to_vec();
    for p in previous {
        let near_finger = fingers
            .iter()
            .any(|f| f.signed_distance(p) > 0.0 && f.signed_distance(p) < reach);
        let uncovered = index.nearest(p).is_none_or(|n| n.distance > gap);
        if near_finger && uncovered {
            out.push(*p);
        }
    }
    out
}

/// `surface` (RoboCook): points on the reconstructed surface, Poisson-disk sampled to `k`.
/// RoboCook meshes with an alpha shape; here the surface is the same Poisson mesh `crop`
/// uses, and the Poisson-disk sample is taken by farthest-point selection over a dense,
/// area-uniform sample of its triangles (FPS yields a Poisson-disk set).
pub fn surface_state(views: &[View<'_>], cfg: &OccGtConfig, k: usize) -> Result<Vec<Point>> {
    let implicit = plasticine_implicit(views, cfg)?;
    let (verts, tris) = implicit.mesh();
    // Triangles above the plane, sampled by area at a fixed density (deterministic).
    let mut dense = Vec::new();
    let spacing = 0.5e-3;
    for t in &tris {
        let [a, b, c] = t.map(|i| verts[i as usize]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        let n = (area / (spacing * spacing)).ceil().max(1.0) as usize;
        // A fixed low-discrepancy pattern on the triangle.
        for s in 0..n {
            let u = (s as f64 + 0.5) / n as f64;
            let v = ((s as f64 * 0.618_033_988_749_895) + 0.5).fract();
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            let p = a + (b - a) * u + (c - a) * v;
            if p.z >= 0.0 {
                dense.push(p);
            }
        }
    }
    fps(&dense, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outliers_go() {
        let mut pts: Vec<Point> = (0..1000)
            .map(|i| {
                Point::new(
                    (i % 10) as f64 * 1e-3,
                    ((i / 10) % 10) as f64 * 1e-3,
                    (i / 100) as f64 * 1e-3,
                )
            })
            .collect();
        pts.push(Point::new(0.5, 0.5, 0.5));
        let kept = remove_outliers(&pts, 20, 2.0);
        assert_eq!(kept.len(), 1000);
        assert!(kept.iter().all(|p| p.x < 0.1));
    }

    #[test]
    fn no_plasticine_is_left_inside_a_finger() {
        let spec = clayform_geom::GridSpec::occupancy();
        let mut classes = vec![crate::class::PLASTICINE; spec.len()];
        let centre = spec.centre([50, 50, 20]);
        let f = [Capsule::vertical(
            [centre.x, centre.y, centre.z],
            0.0075,
            0.03,
        )];
        clear_fingers(&spec, &mut classes, &f);
        for (l, &c) in classes.iter().enumerate() {
            let inside = f[0].contains(&spec.centre(spec.unlinear(l)));
            assert_eq!(c == crate::class::GRIPPER, inside, "voxel {l}");
        }
        // A capsule of radius r = 7.5 mm, 30 mm long (axis a = 30 mm - 2r), holds pi r^2 (a + 4r/3),
        // over (2 mm)^3 a voxel.
        let cleared = classes
            .iter()
            .filter(|&&c| c == crate::class::GRIPPER)
            .count() as f64;
        let volume = std::f64::consts::PI * 0.0075f64.powi(2) * (0.03 - 0.015 + 0.01) / 8e-9;
        assert!(
            (cleared / volume - 1.0).abs() < 0.1,
            "{cleared} voxels for {volume:.0}"
        );
        let mut none = vec![crate::class::PLASTICINE; 10];
        clear_fingers(&spec, &mut none, &[]);
        assert!(none.iter().all(|&c| c == crate::class::PLASTICINE));
    }

    #[test]
    fn a_finger_sweep_is_cleared_to_its_steiner_volume() {
        let spec = clayform_geom::GridSpec::occupancy();
        let mut classes = vec![crate::class::PLASTICINE; spec.len()];
        // A gripper voxel inside the sweep keeps its class: only plasticine is cleared.
        let keep = spec.linear([50, 50, 20]);
        classes[keep] = crate::class::GRIPPER;
        let c = spec.centre([50, 50, 20]);
        let (r, length, d) = (0.0075, 0.03, 0.02);
        // The finger's poses, 0.5 mm apart (a quarter of a voxel), along x over d.
        let swept: Vec<Capsule> = (0..=40)
            .map(|s| Capsule::vertical([c.x - 0.01 + d * s as f64 / 40.0, c.y, c.z], r, length))
            .collect();
        clear_swept(&spec, &mut classes, &swept);
        for (l, &k) in classes.iter().enumerate() {
            let inside = swept
                .iter()
                .any(|f| f.contains(&spec.centre(spec.unlinear(l))));
            let want = if l == keep {
                crate::class::GRIPPER
            } else if inside {
                crate::class::EMPTY
            } else {
                crate::class::PLASTICINE
            };
            assert_eq!(k, want, "voxel {l}");
        }
        // The sweep is the Minkowski sum of an a × d rectangle (a = length - 2r, the axis) and
        // a ball of radius r; Steiner: V = 2r·A + (pi r^2 / 2)·P + (4/3) pi r^3.
        let a = length - 2.0 * r;
        let pi = std::f64::consts::PI;
        let volume =
            2.0 * r * a * d + 0.5 * pi * r * r * 2.0 * (a + d) + 4.0 / 3.0 * pi * r.powi(3);
        let cleared = classes
            .iter()
            .filter(|&&k| k == crate::class::EMPTY)
            .count() as f64
            + 1.0;
        assert!(
            (cleared * 8e-9 / volume - 1.0).abs() < 0.05,
            "{cleared} voxels for {:.0}",
            volume / 8e-9
        );
    }

    #[test]
    fn patch_fills_only_near_the_fingers() {
        let f = [Capsule::vertical([0.0, 0.0, 0.08], 0.0075, 0.15)];
        let dense = vec![Point::new(0.03, 0.0, 0.01)];
        let previous = vec![
            Point::new(0.0095, 0.0, 0.01),  // 2 mm off the finger, uncovered: joins
            Point::new(0.005, 0.0, 0.01),   // inside the finger: no
            Point::new(0.03, 0.0005, 0.01), // covered by a current point: no
            Point::new(0.05, 0.0, 0.01),    // far from the finger: no
        ];
        let out = patch_points(&dense, &previous, &f, 0.01, 0.002);
        assert_eq!(out.len(), 2);
        assert_eq!(out[1], previous[0]);
    }
}

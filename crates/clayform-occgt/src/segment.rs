//! Stages 1–5 of the pipeline: back-projection of the RGB-D views into one coloured world cloud,
//! the platform mask and ROI crop, the colour filter, DBSCAN of the gripper points, and the
//! geometry-prior refinement with the known finger poses.

use clayform_geom::io::png::{DepthImage, RgbImage};
use clayform_geom::{Camera, Capsule, Point, PointIndex};

use crate::config::OccGtConfig;
use crate::error::{OccGtError, Result};

/// One camera's frame.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// The calibrated camera (intrinsics at the images' size).
    pub camera: &'a Camera,
    /// 8-bit sRGB.
    pub rgb: &'a RgbImage,
    /// 16-bit depth, millimetres, 0 = no return.
    pub depth: &'a DepthImage,
}

/// Coloured world points, each remembering the camera that saw it.
#[derive(Clone, Debug, Default)]
pub struct Cloud {
    /// Positions (world m).
    pub points: Vec<Point>,
    /// sRGB colours.
    pub colors: Vec<[u8; 3]>,
    /// Index of the capturing camera.
    pub camera: Vec<u16>,
}

impl Cloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn push(&mut self, p: Point, c: [u8; 3], cam: u16) {
        self.points.push(p);
        self.colors.push(c);
        self.camera.push(cam);
    }

    /// The points for which `keep` holds.
    pub fn filter(&self, mut keep: impl FnMut(usize) -> bool) -> Cloud {
        let mut out = Cloud::default();
        for i in 0..self.len() {
            if keep(i) {
                out.push(self.points[i], self.colors[i], self.camera[i]);
            }
        }
        out
    }

    /// Appends another cloud.
    pub fn extend(&mut self, other: &Cloud) {
        self.points.extend_from_slice(&other.points);
        self.colors.extend_from_slice(&other.colors);
        self.camera.extend_from_slice(&other.camera);
    }
}

/// Back-projects every depth return of every view (stage 1). Views must pair images of the
/// camera's size; a view with no return at all is refused (a camera that sees nothing).
pub fn back_project(views: &[View<'_>]) -> Result<Cloud> {
    let mut cloud = Cloud::default();
    for (c, v) in views.iter().enumerate() {
        let k = &v.camera.intrinsics;
        if (v.rgb.width, v.rgb.height) != (k.width, k.height)
            || (v.depth.width, v.depth.height) != (k.width, k.height)
        {
            return Err(OccGtError::Input(format!(
                "camera {c}: RGB {}×{} and depth {}×{} do not match the calibration's {}×{}",
                v.rgb.width, v.rgb.height, v.depth.width, v.depth.height, k.width, k.height
            )));
        }
        let before = cloud.len();
        let w = k.width as usize;
        for (i, &d) in v.depth.data.iter().enumerate() {
            if d == 0 {
                continue;
            }
            let (u, r) = ((i % w) as f64, (i / w) as f64);
            let p = v.camera.back_project(u, r, d as f64 * 1e-3);
            let rgb = [
                v.rgb.data[i * 3],
                v.rgb.data[i * 3 + 1],
                v.rgb.data[i * 3 + 2],
            ];
            cloud.push(p, rgb, c as u16);
        }
        if cloud.len() == before {
            return Err(OccGtError::Input(format!(
                "camera {c}: the depth image has no return at all (a camera that sees nothing)"
            )));
        }
    }
    Ok(cloud)
}

/// The platform mask M and the ROI crop (stage 2).
pub fn platform_and_roi(cloud: &Cloud, cfg: &OccGtConfig) -> Cloud {
    let [l, w, h] = cfg.platform;
    cloud.filter(|i| {
        let p = &cloud.points[i];
        let on_platform =
            p.x.abs() <= 0.5 * l && p.y.abs() <= 0.5 * w && p.z >= -cfg.below && p.z <= h;
        on_platform && (0..3).all(|a| p[a] >= cfg.roi_min[a] && p[a] <= cfg.roi_max[a])
    })
}

/// Hue (degrees), saturation and value of an sRGB colour.
pub fn hsv(c: [u8; 3]) -> [f64; 3] {
    let [r, g, b] = c.map(|v| v as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let s = if max > 0.0 { d / max } else { 0.0 };
    [h, s, max]
}

fn in_range(v: f64, r: [f64; 2]) -> bool {
    v >= r[0] && v <= r[1]
}

fn hue_in(h: f64, r: [f64; 2]) -> bool {
    if r[0] <= r[1] {
        in_range(h, r)
    } else {
        h >= r[0] || h <= r[1]
    }
}

/// The colour filter (stage 3): (plasticine, gripper); points of neither colour are dropped.
pub fn colour_filter(cloud: &Cloud, cfg: &OccGtConfig) -> (Cloud, Cloud) {
    let class: Vec<u8> = cloud
        .colors
        .iter()
        .map(|&c| {
            let [h, s, v] = hsv(c);
            if hue_in(h, cfg.plasticine_hue)
                && in_range(s, cfg.plasticine_saturation)
                && in_range(v, cfg.plasticine_value)
            {
                1
            } else if in_range(s, cfg.gripper_saturation) && in_range(v, cfg.gripper_value) {
                2
            } else {
                0
            }
        })
        .collect();
    (
        cloud.filter(|i| class[i] == 1),
        cloud.filter(|i| class[i] == 2),
    )
}

/// DBSCAN (Ester et al. 1996): cluster label per point, `None` for noise. Clusters are numbered
/// in order of their first point, so the result does not depend on thread count or order of
/// neighbour lists.
pub fn dbscan(points: &[Point], eps: f64, min_points: usize) -> Vec<Option<usize>> {
    let index = PointIndex::new(points);
    let neighbours: Vec<Vec<usize>> = points
        .iter()
        .map(|p| index.within(p, eps).into_iter().map(|n| n.index).collect())
        .collect();
    let core: Vec<bool> = neighbours.iter().map(|n| n.len() >= min_points).collect();
    let mut label: Vec<Option<usize>> = vec![None; points.len()];
    let mut next = 0;
    let mut stack = Vec::new();
    for start in 0..points.len() {
        if label[start].is_some() || !core[start] {
            continue;
        }
        label[start] = Some(next);
        stack.push(start);
        while let Some(i) = stack.pop() {
            for &j in &neighbours[i] {
                if label[j].is_none() {
                    label[j] = Some(next);
                    // Border points join the cluster but do not grow it.
                    if core[j] {
                        stack.push(j);
                    }
                }
            }
        }
        next += 1;
    }
    label
}

/// The fingers' points (stage 4): DBSCAN clusters of the gripper cloud, each assigned to the
/// nearest known finger (by distance to its axis) when poses are known, else the largest ones.
/// Clusters smaller than `min_finger_points` are noise.
pub fn fingers(gripper: &Cloud, known: &[Capsule], cfg: &OccGtConfig) -> Vec<Cloud> {
    let labels = dbscan(&gripper.points, cfg.dbscan_eps, cfg.dbscan_min_points);
    let n = labels.iter().flatten().max().map_or(0, |m| m + 1);
    let mut sizes = vec![0usize; n];
    for l in labels.iter().flatten() {
        sizes[*l] += 1;
    }
    if known.is_empty() {
        // No poses: the two largest clusters are the fingers.
        let mut order: Vec<usize> = (0..n)
            .filter(|&c| sizes[c] >= cfg.min_finger_points)
            .collect();
        order.sort_by_key(|&c| std::cmp::Reverse(sizes[c]));
        order.truncate(2);
        return order
            .iter()
            .map(|&c| gripper.filter(|i| labels[i] == Some(c)))
            .collect();
    }
    let mut out = vec![Cloud::default(); known.len()];
    for c in 0..n {
        if sizes[c] < cfg.min_finger_points {
            continue;
        }
        let members = gripper.filter(|i| labels[i] == Some(c));
        let centroid = members
            .points
            .iter()
            .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
            / members.len() as f64;
        let centroid = Point::from(centroid);
        let nearest = (0..known.len())
            .min_by(|&a, &b| {
                known[a]
                    .axis_distance(&centroid)
                    .total_cmp(&known[b].axis_distance(&centroid))
            })
            .expect("known is not empty");
        // A cluster far from every finger (more than a radius off the surface) is not one.
        if known[nearest].signed_distance(&centroid) > known[nearest].radius {
            continue;
        }
        out[nearest].extend(&members);
    }
    out
}

/// The geometry-prior refinement (stage 5): plasticine points inside a known finger dilated by
/// `dilation` move to that finger. Returns the plasticine left and the points moved per finger.
pub fn refine(plasticine: &Cloud, known: &[Capsule], dilation: f64) -> (Cloud, Vec<Cloud>) {
    let owner: Vec<Option<usize>> = plasticine
        .points
        .iter()
        .map(|p| {
            known
                .iter()
                .position(|f| f.axis_distance(p) <= f.radius + dilation)
        })
        .collect();
    let kept = plasticine.filter(|i| owner[i].is_none());
    let moved = (0..known.len())
        .map(|f| plasticine.filter(|i| owner[i] == Some(f)))
        .collect();
    (kept, moved)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_of_primaries() {
        assert_eq!(hsv([255, 0, 0]), [0.0, 1.0, 1.0]);
        assert_eq!(hsv([0, 0, 255]), [240.0, 1.0, 1.0]);
        let [h, s, _] = hsv([40, 90, 210]);
        assert!((h - 222.35).abs() < 0.1 && (s - 0.8095).abs() < 1e-3);
        assert!(hsv([150, 150, 150])[1] == 0.0);
        assert!(hue_in(350.0, [340.0, 20.0]) && hue_in(10.0, [340.0, 20.0]));
        assert!(!hue_in(30.0, [340.0, 20.0]));
    }

    /// Points on the surfaces of two parallel capsules 30 mm apart.
    fn two_capsules() -> (Vec<Point>, [Capsule; 2]) {
        let caps = [
            Capsule::vertical([0.015, 0.0, 0.08], 0.0075, 0.15),
            Capsule::vertical([-0.015, 0.0, 0.08], 0.0075, 0.15),
        ];
        let mut pts = Vec::new();
        for c in &caps {
            for k in 0..60 {
                for t in 0..24 {
                    let a = t as f64 / 24.0 * std::f64::consts::TAU;
                    let z = c.a.z + (c.b.z - c.a.z) * k as f64 / 59.0;
                    pts.push(Point::new(
                        c.a.x + c.radius * a.cos(),
                        c.a.y + c.radius * a.sin(),
                        z,
                    ));
                }
            }
        }
        (pts, caps)
    }

    #[test]
    fn dbscan_separates_two_capsules() {
        let (mut pts, _) = two_capsules();
        // An isolated point is noise.
        pts.push(Point::new(0.3, 0.3, 0.3));
        let labels = dbscan(&pts, 0.004, 4);
        let half = 60 * 24;
        assert!(labels[..half].iter().all(|&l| l == Some(0)));
        assert!(labels[half..2 * half].iter().all(|&l| l == Some(1)));
        assert_eq!(labels[2 * half], None);
    }

    #[test]
    fn fingers_follow_the_known_poses() {
        let (pts, caps) = two_capsules();
        let n = pts.len();
        let cloud = Cloud {
            points: pts,
            colors: vec![[150; 3]; n],
            camera: vec![0; n],
        };
        let cfg = OccGtConfig::default();
        // Poses listed in the other order: clusters follow the poses, not the cluster order.
        let f = fingers(&cloud, &[caps[1], caps[0]], &cfg);
        assert_eq!(f.len(), 2);
        assert!(f[0].points.iter().all(|p| p.x < 0.0) && f[0].len() == n / 2);
        assert!(f[1].points.iter().all(|p| p.x > 0.0) && f[1].len() == n / 2);
        let f = fingers(&cloud, &[], &cfg);
        assert_eq!(f.len(), 2);
    }

    #[test]
    fn refinement_moves_exactly_the_points_in_the_dilated_capsules() {
        let caps = [Capsule::vertical([0.0, 0.0, 0.08], 0.0075, 0.15)];
        let mut pts = Vec::new();
        for i in 0..200 {
            // Radii 0.05 .. 19.95 mm around the axis at mid-height, none on the boundary.
            let r = (i as f64 + 0.5) * 1e-4;
            pts.push(Point::new(r, 0.0, 0.08));
        }
        let n = pts.len();
        let cloud = Cloud {
            points: pts,
            colors: vec![[40, 90, 210]; n],
            camera: vec![0; n],
        };
        let (kept, moved) = refine(&cloud, &caps, 0.0015);
        // Inside r ≤ 7.5 + 1.5 mm: indices 0..=89.
        assert_eq!(moved[0].len(), 90);
        assert!(moved[0].points.iter().all(|p| p.x <= 0.009 + 1e-12));
        assert!(kept.points.iter().all(|p| p.x > 0.009));
        assert_eq!(kept.len() + moved[0].len(), n);
    }
}

//! Where every voxel query looks: the voxel centres of each scale projected into every camera
//! (SurroundOcc's reference points), with the mask of the cameras that see them.
//!
//! The rig is fixed while a model runs, so this is computed once per rig and reused for every
//! frame; only the learned offsets around these points change during training.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::{Camera, GridSpec, Point};

use crate::error::{PerceiveError, Result};
use crate::model::Window;

/// One scale's reference points.
#[derive(Clone, Debug)]
pub struct ScaleRefs {
    /// Voxels per axis at this scale.
    pub dims: [usize; 3],
    /// Normalised image coordinates of every voxel centre in every view, `[V, Q, 2]` flattened
    /// (`grid_sample`'s convention, `align_corners = false`); points a view does not see lie
    /// outside `[-1, 1]`.
    pub uv: Vec<f32>,
    /// Each view's share of the mean over the views that see the voxel centre: 1/n where the
    /// view is one of n that see it, else 0; `[V, Q]` flattened.
    pub mean_weight: Vec<f32>,
    /// The same as a tensor `[V, Q]`.
    pub mean_weight_tensor: Tensor<2>,
}

/// The reference points of every scale for one rig.
#[derive(Clone, Debug)]
pub struct Rig {
    /// One entry per downsampling factor asked for, in that order.
    pub scales: Vec<ScaleRefs>,
}

/// Pixels of margin around a workspace's projection: the box's faces are where the object
/// can reach, and the image features near a window's edge see zero padding.
const WINDOW_MARGIN: f64 = 4.0;

/// The eight corners of the box `min..max`.
fn box_corners(min: [f64; 3], max: [f64; 3]) -> [Point; 8] {
    std::array::from_fn(|i| {
        let pick = |a: usize| if i >> a & 1 == 0 { min[a] } else { max[a] };
        Point::new(pick(0), pick(1), pick(2))
    })
}

/// Each camera's window (`[u0, v0, w, h]` in pixel-edge coordinates,
/// [`clayform_geom::camera::Intrinsics::windowed`]) for a network of input `image` =
/// `[width, height]`: the whole image, or the smallest window of the input's aspect ratio
/// around the workspace's projection (plus a margin), moved inside the image (and no larger
/// than it). Refuses a camera that sees none of the workspace.
pub fn windows(cameras: &[Camera], window: &Window, image: [usize; 2]) -> Result<Vec<[f64; 4]>> {
    let aspect = image[0] as f64 / image[1] as f64;
    cameras
        .iter()
        .enumerate()
        .map(|(c, cam)| {
            let (iw, ih) = (cam.intrinsics.width as f64, cam.intrinsics.height as f64);
            let full = [0.0, 0.0, iw, ih];
            let Window::Workspace { min, max } = window else {
                return Ok(full);
            };
            let corners = box_corners(*min, *max).map(|p| cam.project(&p));
            if corners.iter().all(Option::is_none) {
                return Err(PerceiveError::Input(format!(
                    "camera {c} looks away from the network's workspace {min:?}..{max:?} m \
                     (check its extrinsics)"
                )));
            }
            if corners.iter().any(Option::is_none) {
                // The box reaches behind the camera: its projection is unbounded.
                return Ok(full);
            }
            let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for p in corners.into_iter().flatten() {
                // Pixel coordinates to pixel-edge coordinates.
                u0 = u0.min(p.u + 0.5);
                v0 = v0.min(p.v + 0.5);
                u1 = u1.max(p.u + 0.5);
                v1 = v1.max(p.v + 0.5);
            }
            let (u0, v0) = ((u0 - WINDOW_MARGIN).max(0.0), (v0 - WINDOW_MARGIN).max(0.0));
            let (u1, v1) = ((u1 + WINDOW_MARGIN).min(iw), (v1 + WINDOW_MARGIN).min(ih));
            if u1 <= u0 || v1 <= v0 {
                return Err(PerceiveError::Input(format!(
                    "camera {c} sees none of the network's workspace {min:?}..{max:?} m \
                     (check its extrinsics)"
                )));
            }
            let w = (u1 - u0).max((v1 - v0) * aspect).min(iw).min(ih * aspect);
            let h = w / aspect;
            let place = |lo: f64, hi: f64, size: f64, limit: f64| {
                (0.5 * (lo + hi) - 0.5 * size).clamp(0.0, (limit - size).max(0.0))
            };
            Ok([place(u0, u1, w, iw), place(v0, v1, h, ih), w, h])
        })
        .collect()
}

/// The cameras as the network sees them: each camera's window (see [`windows`]) resampled to
/// the network's input size.
pub fn network_cameras(cameras: &[Camera], windows: &[[f64; 4]], image: [usize; 2]) -> Vec<Camera> {
    cameras
        .iter()
        .zip(windows)
        .map(|(c, &win)| Camera {
            intrinsics: c.intrinsics.windowed(win, image[0] as u32, image[1] as u32),
            extrinsics: c.extrinsics,
        })
        .collect()
}

impl Rig {
    /// The reference points of `grid` downsampled by each of `factors`, seen by `cams`: the
    /// cameras of the network's input images ([`network_cameras`]), all of one size. Refuses a
    /// camera that sees none of the grid: it would only ever add zeros.
    pub fn new(
        cams: &[Camera],
        grid: &GridSpec,
        factors: &[usize],
        device: &Device,
    ) -> Result<Rig> {
        let Some(first) = cams.first() else {
            return Err(PerceiveError::Input("no cameras".into()));
        };
        let (w, h) = (first.intrinsics.width, first.intrinsics.height);
        if let Some(c) = cams
            .iter()
            .position(|c| (c.intrinsics.width, c.intrinsics.height) != (w, h))
        {
            return Err(PerceiveError::Input(format!(
                "camera {c}'s input is not {w}x{h} like camera 0's"
            )));
        }
        let (w, h) = (w as f64, h as f64);
        let v = cams.len();
        let mut scales = Vec::with_capacity(factors.len());
        for &f in factors {
            if f == 0 || grid.dims.iter().any(|d| d % f != 0) {
                return Err(PerceiveError::Input(format!(
                    "grid {:?} does not divide by {f}",
                    grid.dims
                )));
            }
            let dims = [grid.dims[0] / f, grid.dims[1] / f, grid.dims[2] / f];
            let q = dims[0] * dims[1] * dims[2];
            let edge = grid.voxel * f as f64;
            let mut uv = vec![-2.0f32; v * q * 2];
            let mut valid = vec![0.0f32; v * q];
            let mut count = vec![0u8; q];
            let mut seen = vec![0usize; v];
            for i in 0..dims[0] {
                for j in 0..dims[1] {
                    for k in 0..dims[2] {
                        let n = (i * dims[1] + j) * dims[2] + k;
                        let p = Point::new(
                            grid.origin.x + (i as f64 + 0.5) * edge,
                            grid.origin.y + (j as f64 + 0.5) * edge,
                            grid.origin.z + (k as f64 + 0.5) * edge,
                        );
                        for (c, cam) in cams.iter().enumerate() {
                            let Some(pr) = cam.project(&p) else { continue };
                            if !cam.in_image(pr.u, pr.v) {
                                continue;
                            }
                            uv[(c * q + n) * 2] = ((2.0 * pr.u + 1.0) / w - 1.0) as f32;
                            uv[(c * q + n) * 2 + 1] = ((2.0 * pr.v + 1.0) / h - 1.0) as f32;
                            valid[c * q + n] = 1.0;
                            count[n] += 1;
                            seen[c] += 1;
                        }
                    }
                }
            }
            if let Some(c) = seen.iter().position(|&s| s == 0) {
                return Err(PerceiveError::Input(format!(
                    "camera {c} sees none of the occupancy grid (check its extrinsics)"
                )));
            }
            let mean_weight: Vec<f32> = valid
                .iter()
                .enumerate()
                .map(|(s, &ok)| ok / count[s % q].max(1) as f32)
                .collect();
            scales.push(ScaleRefs {
                dims,
                uv,
                mean_weight_tensor: Tensor::from_data(
                    TensorData::new(mean_weight.clone(), [v, q]),
                    device,
                ),
                mean_weight,
            });
        }
        Ok(Rig { scales })
    }
}

/// A rig like the tabletop scene's four upper cameras at `width × height` (one above, three
/// around at 35° elevation, 55° horizontal field of view): for tests and benchmarks that need
/// cameras without a scene file.
pub fn tabletop_like_cameras(width: u32, height: u32) -> Vec<Camera> {
    use clayform_geom::Vector;
    use clayform_geom::camera::Intrinsics;
    let k = Intrinsics::from_fov(width, height, 55f64.to_radians());
    let look = |eye: Point, up: Vector| {
        Camera::look_at(k, eye, Point::origin(), up).expect("a camera looking at the origin")
    };
    let mut c = vec![look(
        Point::new(0.0, -0.07, 0.28),
        Vector::new(0.0, 1.0, 0.0),
    )];
    for a in [90.0f64, 210.0, 330.0] {
        let a = a.to_radians();
        c.push(look(
            Point::new(0.24 * a.cos(), 0.24 * a.sin(), 0.168),
            Vector::new(0.0, 0.0, 1.0),
        ));
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use clayform_geom::camera::Intrinsics;
    use clayform_geom::{Point, Vector};

    fn top() -> Camera {
        Camera::look_at(
            Intrinsics::from_fov(64, 48, 1.0),
            Point::new(0.0, 0.0, 0.3),
            Point::new(0.0, 0.0, 0.0),
            Vector::new(0.0, 1.0, 0.0),
        )
        .unwrap()
    }

    #[test]
    fn the_centre_projects_to_the_principal_point() {
        // A 2 x 2 x 2 grid centred on the optical axis: its centre is not a voxel centre, but
        // the mean of the eight projections of a symmetric grid is the image centre.
        let grid = GridSpec::new(Point::new(-0.01, -0.01, -0.01), 0.01, [2, 2, 2]).unwrap();
        let rig = Rig::new(&[top()], &grid, &[1], &Device::flex()).unwrap();
        let g = &rig.scales[0].uv;
        let (mut sx, mut sy) = (0.0, 0.0);
        for p in g.chunks(2) {
            sx += p[0];
            sy += p[1];
        }
        assert!((sx / 8.0).abs() < 1e-5 && (sy / 8.0).abs() < 1e-5);
        // The one view sees every voxel centre: each one's whole mean.
        assert_eq!(rig.scales[0].mean_weight, vec![1.0; 8]);
    }

    #[test]
    fn a_workspace_window_holds_the_box_at_the_network_aspect() {
        let cams = tabletop_like_cameras(320, 240);
        let wins = windows(&cams, &Window::TABLETOP, [160, 120]).unwrap();
        let Window::Workspace { min, max } = Window::TABLETOP else {
            unreachable!()
        };
        for (cam, &[u0, v0, w, h]) in cams.iter().zip(&wins) {
            assert!((w / h - 4.0 / 3.0).abs() < 1e-12, "{w} x {h}");
            assert!(u0 >= 0.0 && v0 >= 0.0 && u0 + w <= 320.0 && v0 + h <= 240.0);
            // More pixels per millimetre than the whole image, and every corner of the box
            // inside the window with its margin.
            assert!(w < 0.8 * 320.0, "{w}");
            for corner in box_corners(min, max) {
                let p = cam.project(&corner).unwrap();
                let (eu, ev) = (p.u + 0.5, p.v + 0.5);
                assert!(eu >= u0 + WINDOW_MARGIN - 1e-9 && eu <= u0 + w - WINDOW_MARGIN + 1e-9);
                assert!(ev >= v0 + WINDOW_MARGIN - 1e-9 && ev <= v0 + h - WINDOW_MARGIN + 1e-9);
            }
        }
        // The whole image: the cameras `scaled` to the input.
        let full = windows(&cams, &Window::Full, [160, 120]).unwrap();
        for (c, n) in cams.iter().zip(network_cameras(&cams, &full, [160, 120])) {
            assert_eq!(n.intrinsics, c.intrinsics.scaled(160, 120));
        }
    }

    #[test]
    fn a_camera_looking_away_is_refused() {
        let away = Camera::look_at(
            Intrinsics::from_fov(64, 48, 1.0),
            Point::new(0.0, 0.0, 0.3),
            Point::new(0.0, 0.0, 1.0),
            Vector::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        let err = Rig::new(
            &[top(), away.clone()],
            &GridSpec::occupancy(),
            &[4],
            &Device::flex(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("camera 1 sees none"), "{err}");
        let err = windows(&[top(), away], &Window::TABLETOP, [64, 48]).unwrap_err();
        assert!(err.to_string().contains("camera 1 looks away"), "{err}");
    }
}

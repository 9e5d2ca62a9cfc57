//! Pinhole cameras in the OpenCV convention (x right, y down, z forward) with world-from-camera
//! extrinsics. Pixel `(u, v)` = (column, row); the centre of pixel `(c, r)` is at `(c, r)`, as in
//! OpenCV, so `cx = (width − 1)/2` puts the principal point at the image centre.

use crate::error::{GeomError, Result};
use crate::math::{Isometry, Point, Real, Vector};

/// Pinhole intrinsics (pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along u.
    pub fx: Real,
    /// Focal length along v.
    pub fy: Real,
    /// Principal point u.
    pub cx: Real,
    /// Principal point v.
    pub cy: Real,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

impl Intrinsics {
    /// Intrinsics with a horizontal field of view `fov_x` (radians), square pixels, centred.
    pub fn from_fov(width: u32, height: u32, fov_x: Real) -> Self {
        let f = 0.5 * width as Real / (0.5 * fov_x).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: (width as Real - 1.0) * 0.5,
            cy: (height as Real - 1.0) * 0.5,
            width,
            height,
        }
    }

    /// The same camera rendered at another resolution (focal lengths and principal point scaled).
    pub fn scaled(&self, width: u32, height: u32) -> Self {
        self.windowed(
            [0.0, 0.0, self.width as Real, self.height as Real],
            width,
            height,
        )
    }

    /// The camera of a window of this one's image resampled to `width × height`: `window` =
    /// `[u0, v0, w, h]` in pixel-edge coordinates (pixel `(c, r)` covers `[c, c + 1) × [r, r +
    /// 1)` there, its centre at `(c + ½, r + ½)`), so the whole image is `[0, 0, width,
    /// height]`. The window may reach outside the image.
    pub fn windowed(&self, window: [Real; 4], width: u32, height: u32) -> Self {
        let [u0, v0, w, h] = window;
        let sx = width as Real / w;
        let sy = height as Real / h;
        Intrinsics {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5 - u0) * sx - 0.5,
            cy: (self.cy + 0.5 - v0) * sy - 0.5,
            width,
            height,
        }
    }

    /// Checks positive focal lengths and image size.
    pub fn check(&self) -> Result<()> {
        let ok = self.fx.is_finite()
            && self.fy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
            && self.cx.is_finite()
            && self.cy.is_finite()
            && self.width > 0
            && self.height > 0;
        if ok {
            Ok(())
        } else {
            Err(GeomError::Invalid(format!(
                "invalid camera intrinsics {self:?}"
            )))
        }
    }
}

/// A point projected into an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Column coordinate (pixels).
    pub u: Real,
    /// Row coordinate (pixels).
    pub v: Real,
    /// Depth along the optical axis (metres), > 0.
    pub depth: Real,
}

/// A calibrated camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// World-from-camera transform (camera pose in the world).
    pub extrinsics: Isometry,
}

impl Camera {
    /// A camera at `eye` looking at `target`, image "up" as close to `up` as possible.
    pub fn look_at(intrinsics: Intrinsics, eye: Point, target: Point, up: Vector) -> Result<Self> {
        let forward = target - eye;
        if forward.norm() < 1e-12 {
            return Err(GeomError::Invalid("camera eye and target coincide".into()));
        }
        let z = forward.normalize();
        let x = z.cross(&up);
        if x.norm() < 1e-9 {
            return Err(GeomError::Invalid(
                "camera up vector is parallel to the viewing direction".into(),
            ));
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let rot =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        let extrinsics = Isometry::from_parts(
            nalgebra::Translation3::from(eye.coords),
            nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
        );
        Ok(Camera {
            intrinsics,
            extrinsics,
        })
    }

    /// Camera centre in the world.
    pub fn centre(&self) -> Point {
        Point::from(self.extrinsics.translation.vector)
    }

    /// Projects a world point; `None` if it is behind (or on) the camera plane. The result may
    /// fall outside the image: see [`Camera::in_image`].
    pub fn project(&self, p_world: &Point) -> Option<Projection> {
        let p = self.extrinsics.inverse_transform_point(p_world);
        if p.z <= 1e-12 {
            return None;
        }
        let k = &self.intrinsics;
        Some(Projection {
            u: k.fx * p.x / p.z + k.cx,
            v: k.fy * p.y / p.z + k.cy,
            depth: p.z,
        })
    }

    /// Whether image coordinates lie on the sensor (pixel centres at integers, edges at ±½).
    pub fn in_image(&self, u: Real, v: Real) -> bool {
        let k = &self.intrinsics;
        u >= -0.5 && v >= -0.5 && u < k.width as Real - 0.5 && v < k.height as Real - 0.5
    }

    /// The world point at depth `depth` (along the optical axis) behind pixel `(u, v)`.
    pub fn back_project(&self, u: Real, v: Real, depth: Real) -> Point {
        let k = &self.intrinsics;
        let p = Point::new((u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth);
        self.extrinsics.transform_point(&p)
    }

    /// The world-frame ray through pixel `(u, v)`: origin and unit direction.
    pub fn ray(&self, u: Real, v: Real) -> (Point, Vector) {
        let k = &self.intrinsics;
        let d = Vector::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize();
        (self.centre(), self.extrinsics.rotation * d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::look_at(
            Intrinsics::from_fov(640, 480, 60f64.to_radians()),
            Point::new(0.3, -0.2, 0.4),
            Point::new(0.0, 0.0, 0.02),
            Vector::z(),
        )
        .unwrap()
    }

    #[test]
    fn project_back_project_round_trip() {
        let c = cam();
        let p = Point::new(0.01, 0.02, 0.03);
        let pr = c.project(&p).unwrap();
        let q = c.back_project(pr.u, pr.v, pr.depth);
        assert!((p - q).norm() < 1e-12);
        assert!(c.in_image(pr.u, pr.v));
    }

    #[test]
    fn target_projects_to_principal_point_and_up_is_up() {
        let c = cam();
        let t = c.project(&Point::new(0.0, 0.0, 0.02)).unwrap();
        assert!((t.u - 319.5).abs() < 1e-9 && (t.v - 239.5).abs() < 1e-9);
        // A point above the target appears higher in the image (smaller v).
        let above = c.project(&Point::new(0.0, 0.0, 0.05)).unwrap();
        assert!(above.v < t.v);
    }

    #[test]
    fn a_window_maps_its_edges_to_the_new_image_edges() {
        // The rays through the window's corners (pixel-edge coordinates, so pixel coordinates
        // half a pixel less) are the new image's corners: −½ and size − ½.
        let c = cam();
        let window = [100.0, 60.0, 320.0, 240.0];
        let win = Camera {
            intrinsics: c.intrinsics.windowed(window, 160, 120),
            extrinsics: c.extrinsics,
        };
        for (eu, ev, wu, wv) in [
            (100.0, 60.0, -0.5, -0.5),
            (420.0, 300.0, 159.5, 119.5),
            (260.0, 180.0, 79.5, 59.5),
        ] {
            let p = c.back_project(eu - 0.5, ev - 0.5, 0.3);
            let q = win.project(&p).unwrap();
            assert!((q.u - wu).abs() < 1e-9 && (q.v - wv).abs() < 1e-9, "{q:?}");
        }
        // The whole image is the window of `scaled`.
        let k = c.intrinsics;
        assert_eq!(
            k.scaled(160, 120),
            k.windowed([0.0, 0.0, 640.0, 480.0], 160, 120)
        );
    }

    #[test]
    fn ray_passes_through_back_projected_point() {
        let c = cam();
        let (o, d) = c.ray(100.0, 50.0);
        let p = c.back_project(100.0, 50.0, 0.5);
        let along = (p - o).dot(&d);
        assert!(((o + d * along) - p).norm() < 1e-12);
    }

    #[test]
    fn behind_the_camera_does_not_project() {
        let c = cam();
        let behind = c.centre() + (c.centre() - Point::new(0.0, 0.0, 0.02));
        assert!(c.project(&behind).is_none());
    }

    #[test]
    fn scaled_intrinsics_keep_the_view() {
        let c = cam();
        let small = Camera {
            intrinsics: c.intrinsics.scaled(160, 120),
            ..c.clone()
        };
        let p = Point::new(0.02, -0.01, 0.01);
        let a = c.project(&p).unwrap();
        let b = small.project(&p).unwrap();
        assert!(((a.u + 0.5) / 4.0 - 0.5 - b.u).abs() < 1e-9);
        assert!(((a.v + 0.5) / 4.0 - 0.5 - b.v).abs() < 1e-9);
    }
}

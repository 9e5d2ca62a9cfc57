//! The scene file's `[[cameras]]` and `[render]` sections (the simulator reads the rest of the
//! same file). Unknown keys and impossible values are refused with the file and the key.

use std::path::{Path, PathBuf};

use clayform_geom::{Camera, Intrinsics, Isometry, Point, Vector};
use serde::Deserialize;

use crate::error::{RenderError, Result};

/// One calibrated camera as written in the scene: intrinsics from a field of view or explicit
/// `fx, fy, cx, cy` at the native `width × height`; extrinsics from `position` + `look_at`
/// (+ `up`) or an explicit world-from-camera 4×4 `extrinsics` (a calibration's output).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Name, for reports (`top`, `side-1`, …).
    pub name: String,
    /// Native sensor width (pixels).
    pub width: u32,
    /// Native sensor height (pixels).
    pub height: u32,
    /// Horizontal field of view (degrees), square pixels, centred principal point.
    pub hfov_deg: Option<f64>,
    /// Focal length along u (pixels, native resolution).
    pub fx: Option<f64>,
    /// Focal length along v.
    pub fy: Option<f64>,
    /// Principal point u.
    pub cx: Option<f64>,
    /// Principal point v.
    pub cy: Option<f64>,
    /// Camera centre (world m).
    pub position: Option<[f64; 3]>,
    /// A world point on the optical axis.
    pub look_at: Option<[f64; 3]>,
    /// Direction that appears "up" in the image (default world +z).
    pub up: Option<[f64; 3]>,
    /// World-from-camera transform, row-major 4×4 (OpenCV camera frame).
    pub extrinsics: Option<[[f64; 4]; 4]>,
}

/// A camera with its name and native intrinsics (the depth noise depends on the native focal
/// length, whatever resolution the image is rendered at).
#[derive(Clone, Debug, PartialEq)]
pub struct NamedCamera {
    /// Name from the scene.
    pub name: String,
    /// The camera at the rendered resolution.
    pub camera: Camera,
    /// Intrinsics at the native resolution.
    pub native: Intrinsics,
}

/// `[render]`: how the platform looks and what the renderer builds.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Default rendered resolution `[width, height]` (`--resolution` overrides); the cameras'
    /// native size when absent.
    pub resolution: Option<[u32; 2]>,
    /// Cell of the density field the plasticine surface is extracted from (m).
    pub surface_cell: f64,
    /// Ambient light (fraction of the albedo).
    pub ambient: f64,
    /// Extent of the acrylic operating plane `[x, y]` (m), centred on the world origin.
    pub plane_size: [f64; 2],
    /// Colour the acrylic tints what is seen through it (sRGB).
    pub plane_tint: [u8; 3],
    /// Opacity of that tint (0 = invisible).
    pub plane_opacity: f64,
    /// Draw the aluminium frame around the plane.
    pub frame: bool,
    /// Cross-section of the frame's profiles (m).
    pub frame_width: f64,
    /// Depth-sensor noise.
    pub noise: NoiseConfig,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            resolution: None,
            surface_cell: 0.001,
            ambient: 0.3,
            plane_size: [0.4, 0.4],
            plane_tint: [190, 220, 235],
            plane_opacity: 0.12,
            frame: true,
            frame_width: 0.02,
            noise: NoiseConfig::default(),
        }
    }
}

/// `[render.noise]`: an active-stereo depth sensor like the RealSense D435. Depth error
/// σ(z) = z² · subpixel / (f · baseline) with f the native focal length in pixels (the stereo
/// error model of the D400 datasheet), dropouts at grazing angles and at depth edges.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Apply the noise (`generate --no-noise` turns it off).
    pub enabled: bool,
    /// Stereo baseline (m); D435: 50 mm.
    pub baseline: f64,
    /// Subpixel disparity error (pixels); D435: ≈ 0.08.
    pub subpixel: f64,
    /// Incidence angle (degrees from the surface normal) where dropouts start; all returns are
    /// lost at 90°.
    pub grazing_deg: f64,
    /// A pixel whose neighbour differs by more than this (m) lies on a depth edge.
    pub edge_threshold: f64,
    /// Probability that a depth-edge pixel returns nothing.
    pub edge_dropout: f64,
    /// Nearest depth measured (m).
    pub min_range: f64,
    /// Farthest depth measured (m).
    pub max_range: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            enabled: true,
            baseline: 0.05,
            subpixel: 0.08,
            grazing_deg: 75.0,
            edge_threshold: 0.008,
            edge_dropout: 0.5,
            min_range: 0.1,
            max_range: 3.0,
        }
    }
}

/// The rendering sections of a scene file.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSetup {
    /// The cameras, in file order (camera `i` writes `cam{i}.*`).
    pub cameras: Vec<CameraConfig>,
    /// How to render.
    pub render: RenderConfig,
}

#[derive(Deserialize)]
struct Sections {
    #[serde(default)]
    cameras: Vec<CameraConfig>,
    #[serde(default)]
    render: RenderConfig,
}

impl RenderSetup {
    /// Parses the `[[cameras]]` and `[render]` sections of a scene file's text; `path` names it
    /// in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<RenderSetup> {
        let s: Sections = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            RenderError::Config {
                path: path.to_path_buf(),
                key: line.map_or("toml".into(), |l| format!("line {l}")),
                message: e.message().replace('\n', " "),
            }
        })?;
        let setup = RenderSetup {
            cameras: s.cameras,
            render: s.render,
        };
        setup.validate(path)?;
        Ok(setup)
    }

    /// Checks every value; errors name `path` and the key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let err = |key: String, message: String| RenderError::Config {
            path: path.to_path_buf(),
            key,
            message,
        };
        let r = &self.render;
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(format!("render.{key}"), format!("{v} is not positive")))
            }
        };
        positive("surface_cell", r.surface_cell)?;
        positive("plane_size", r.plane_size[0].min(r.plane_size[1]))?;
        positive("frame_width", r.frame_width)?;
        if !(0.0..=1.0).contains(&r.ambient) {
            return Err(err("render.ambient".into(), "must be in [0, 1]".into()));
        }
        if !(0.0..=1.0).contains(&r.plane_opacity) {
            return Err(err(
                "render.plane_opacity".into(),
                "must be in [0, 1]".into(),
            ));
        }
        if let Some([w, h]) = r.resolution
            && (w == 0 || h == 0)
        {
            return Err(err("render.resolution".into(), "has a zero side".into()));
        }
        let n = &r.noise;
        positive("noise.baseline", n.baseline)?;
        positive("noise.max_range", n.max_range)?;
        positive("noise.edge_threshold", n.edge_threshold)?;
        if !(n.subpixel.is_finite() && n.subpixel >= 0.0) {
            return Err(err("render.noise.subpixel".into(), "must be ≥ 0".into()));
        }
        if !(0.0..=90.0).contains(&n.grazing_deg) {
            return Err(err(
                "render.noise.grazing_deg".into(),
                "must be in [0, 90]".into(),
            ));
        }
        if !(0.0..=1.0).contains(&n.edge_dropout) {
            return Err(err(
                "render.noise.edge_dropout".into(),
                "must be in [0, 1]".into(),
            ));
        }
        if !(n.min_range >= 0.0 && n.min_range < n.max_range) {
            return Err(err(
                "render.noise.min_range".into(),
                format!("must be in [0, max_range = {}) m", n.max_range),
            ));
        }
        for (i, c) in self.cameras.iter().enumerate() {
            c.native_camera()
                .map_err(|m| err(format!("cameras[{i}] ({})", c.name), m))?;
        }
        Ok(())
    }

    /// The cameras at `resolution` (`None`: the `[render]` default, else native), each aimed
    /// at something: a camera whose view misses the operating plane is refused.
    pub fn cameras_at(&self, resolution: Option<[u32; 2]>) -> Result<Vec<NamedCamera>> {
        let res = resolution.or(self.render.resolution);
        self.cameras
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let native = c.native_camera().map_err(|m| RenderError::Config {
                    path: PathBuf::from("scene"),
                    key: format!("cameras[{i}]"),
                    message: m,
                })?;
                let intrinsics = match res {
                    Some([w, h]) => native.intrinsics.scaled(w, h),
                    None => native.intrinsics,
                };
                Ok(NamedCamera {
                    name: c.name.clone(),
                    camera: Camera {
                        intrinsics,
                        extrinsics: native.extrinsics,
                    },
                    native: native.intrinsics,
                })
            })
            .collect()
    }
}

impl CameraConfig {
    /// The camera at its native resolution, or why it cannot be built.
    pub fn native_camera(&self) -> std::result::Result<Camera, String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}×{} has a zero side",
                self.width, self.height
            ));
        }
        let explicit = [self.fx, self.fy, self.cx, self.cy];
        let intrinsics = match (self.hfov_deg, explicit) {
            (Some(fov), [None, None, None, None]) => {
                if !(fov > 1.0 && fov < 179.0) {
                    return Err(format!("hfov_deg = {fov} is not in (1, 179)"));
                }
                Intrinsics::from_fov(self.width, self.height, fov.to_radians())
            }
            (None, [Some(fx), Some(fy), Some(cx), Some(cy)]) => Intrinsics {
                fx,
                fy,
                cx,
                cy,
                width: self.width,
                height: self.height,
            },
            _ => return Err("give either hfov_deg or all of fx, fy, cx, cy".into()),
        };
        intrinsics.check().map_err(|e| e.to_string())?;
        let camera = match (self.position, self.look_at, self.extrinsics) {
            (Some(p), Some(t), None) => {
                let up = self.up.unwrap_or([0.0, 0.0, 1.0]);
                Camera::look_at(intrinsics, Point::from(p), Point::from(t), Vector::from(up))
                    .map_err(|e| e.to_string())?
            }
            (None, None, Some(m)) => {
                if self.up.is_some() {
                    return Err("up only goes with position and look_at".into());
                }
                Camera {
                    intrinsics,
                    extrinsics: isometry_from_rows(&m)?,
                }
            }
            _ => return Err("give either position and look_at, or extrinsics".into()),
        };
        // A camera that sees none of the operating plane's centre region looks at nothing.
        let target = Point::new(0.0, 0.0, 0.0);
        match camera.project(&target) {
            Some(p) if camera.in_image(p.u, p.v) => Ok(camera),
            _ => Err("looks away from the operating plane (its centre is not in view)".into()),
        }
    }
}

/// A rigid transform from a row-major 4×4 matrix whose rotation part is orthonormal.
fn isometry_from_rows(m: &[[f64; 4]; 4]) -> std::result::Result<Isometry, String> {
    let r = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let t = nalgebra::Vector3::new(m[0][3], m[1][3], m[2][3]);
    let ortho = (r.transpose() * r - nalgebra::Matrix3::identity()).norm();
    if !m.iter().flatten().all(|v| v.is_finite()) || ortho > 1e-6 || r.determinant() < 0.0 {
        return Err("extrinsics: the rotation part is not a rotation".into());
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err("extrinsics: the last row must be [0, 0, 0, 1]".into());
    }
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    Ok(Isometry::from_parts(
        nalgebra::Translation3::from(t),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAM: &str = r#"
name = "x"
[[cameras]]
name = "top"
width = 640
height = 480
hfov_deg = 69.0
position = [0.0, -0.05, 0.4]
look_at = [0.0, 0.0, 0.0]
"#;

    #[test]
    fn parses_and_scales() {
        let s = RenderSetup::from_toml(CAM, Path::new("a.toml")).unwrap();
        assert_eq!(s.cameras.len(), 1);
        let c = s.cameras_at(Some([160, 120])).unwrap();
        assert_eq!(c[0].camera.intrinsics.width, 160);
        assert_eq!(c[0].native.width, 640);
        assert!((c[0].camera.intrinsics.fx * 4.0 - c[0].native.fx).abs() < 1e-9);
    }

    #[test]
    fn explicit_extrinsics_round_trip() {
        let s = RenderSetup::from_toml(CAM, Path::new("a.toml")).unwrap();
        let cam = s.cameras[0].native_camera().unwrap();
        let m = cam.extrinsics.to_homogeneous();
        let rows: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
        let text = format!(
            "[[cameras]]\nname = \"c\"\nwidth = 640\nheight = 480\nhfov_deg = 69.0\nextrinsics = {rows:?}\n"
        );
        let s2 = RenderSetup::from_toml(&text, Path::new("b.toml")).unwrap();
        let cam2 = s2.cameras[0].native_camera().unwrap();
        let p = Point::new(0.01, 0.02, 0.03);
        let (a, b) = (cam.project(&p).unwrap(), cam2.project(&p).unwrap());
        assert!((a.u - b.u).abs() < 1e-6 && (a.v - b.v).abs() < 1e-6);
    }

    #[test]
    fn refuses_bad_cameras() {
        let bad = [
            (
                CAM.replace("hfov_deg = 69.0", "hfov_deg = 69.0\nfx = 500.0"),
                "either hfov_deg",
            ),
            (
                CAM.replace("look_at = [0.0, 0.0, 0.0]", "look_at = [0.5, 0.5, 0.9]"),
                "looks away",
            ),
            (
                CAM.replace("width = 640", "width = 640\nfov = 3"),
                "unknown field",
            ),
            (
                CAM.replace("position = [0.0, -0.05, 0.4]\n", ""),
                "position and look_at",
            ),
        ];
        for (text, want) in bad {
            let e = RenderSetup::from_toml(&text, Path::new("s.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("s.toml") && e.contains(want), "{e}");
        }
        let e = RenderSetup::from_toml("[render]\nsurface_cell = -1.0\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("render.surface_cell"), "{e}");
    }
}

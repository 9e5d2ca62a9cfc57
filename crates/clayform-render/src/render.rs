//! The multi-view renderer: the platform (acrylic plane, aluminium frame, room), the
//! plasticine's surface and the capsule fingers, seen by every camera of the scene.

use clayform_geom::Point;
use clayform_geom::io::png::{DepthImage, RgbImage};
use rayon::prelude::*;

use crate::config::{NamedCamera, RenderConfig};
use crate::noise::sensor_depth;
use crate::raster::{CamF, Framebuffer, Label, normalize};
use crate::surface::{Mesh, Surface};

/// A capsule finger (the geometry core's [`Capsule`](clayform_geom::Capsule)).
pub use clayform_geom::Capsule as Finger;

/// What is in front of the cameras.
#[derive(Clone, Copy, Debug)]
pub struct SceneState<'a> {
    /// The plasticine's surface.
    pub surface: &'a Surface,
    /// Its colour (sRGB).
    pub color: [u8; 3],
    /// The fingers, when the gripper is down.
    pub fingers: &'a [Finger],
}

/// One camera's image before the sensor model: exact depth and what each pixel shows.
#[derive(Clone, Debug)]
pub struct RawView {
    /// Width (pixels).
    pub width: u32,
    /// Height (pixels).
    pub height: u32,
    /// 8-bit sRGB, row-major.
    pub rgb: Vec<u8>,
    /// Camera-frame z of the visible surface (m), `∞` where the ray meets nothing.
    pub depth: Vec<f32>,
    /// |cos| of the angle between the viewing ray and the surface normal.
    pub cos_incidence: Vec<f32>,
    /// What each pixel shows.
    pub label: Vec<Label>,
}

/// One camera's sensor output.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdView {
    /// 8-bit sRGB colour.
    pub rgb: RgbImage,
    /// 16-bit depth in mm (0 = no return).
    pub depth: DepthImage,
}

/// Renders scene states for a fixed set of cameras.
pub struct Renderer {
    config: RenderConfig,
    cameras: Vec<NamedCamera>,
    frame: Mesh,
    srgb: Vec<u8>,
}

/// Light from above (the room's ceiling lights) and a weaker one from below (the lamps under the
/// platform that light the bottom cameras' view), world frame, with their strengths.
const KEY: ([f32; 3], f32) = ([0.35, -0.3, 1.0], 0.75);
const FILL: ([f32; 3], f32) = ([-0.3, 0.35, -0.8], 0.35);
const FINGER_GREY: [u8; 3] = [150, 152, 158];
const FRAME_GREY: [u8; 3] = [178, 181, 186];
/// The room: light above, darker below.
const SKY: [u8; 3] = [214, 218, 224];
const FLOOR: [u8; 3] = [92, 90, 88];
/// Surfaces this close to the plane (m) rest on it.
const ON_PLANE: f32 = 0.002;
/// Entries of the linear → sRGB table.
const SRGB_LUT: usize = 4096;

impl Renderer {
    /// A renderer for `cameras` with the platform of `config`.
    pub fn new(config: RenderConfig, cameras: Vec<NamedCamera>) -> Renderer {
        let frame = if config.frame {
            frame_mesh(config.plane_size, config.frame_width)
        } else {
            Mesh::default()
        };
        let srgb = (0..SRGB_LUT)
            .map(|i| {
                let l = i as f64 / (SRGB_LUT - 1) as f64;
                let s = if l <= 0.003_130_8 {
                    12.92 * l
                } else {
                    1.055 * l.powf(1.0 / 2.4) - 0.055
                };
                (s * 255.0).round() as u8
            })
            .collect();
        Renderer {
            config,
            cameras,
            frame,
            srgb,
        }
    }

    /// The cameras.
    pub fn cameras(&self) -> &[NamedCamera] {
        &self.cameras
    }

    /// The configuration.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// Exact images from every camera (no sensor model), cameras in parallel.
    pub fn render_raw(&self, state: &SceneState<'_>) -> Vec<RawView> {
        self.cameras
            .par_iter()
            .map(|c| self.render_camera(c, state))
            .collect()
    }

    /// Sensor images from every camera: `noise_seeds[i]` seeds camera `i`'s depth noise, or
    /// `None` for exact depth (rounded to mm, range-limited).
    pub fn render(&self, state: &SceneState<'_>, noise_seeds: Option<&[u64]>) -> Vec<RgbdView> {
        self.cameras
            .par_iter()
            .enumerate()
            .map(|(i, c)| {
                let raw = self.render_camera(c, state);
                let noise = &self.config.noise;
                let seed = noise_seeds.filter(|_| noise.enabled).map(|s| s[i]);
                let depth = sensor_depth(
                    &raw.depth,
                    &raw.cos_incidence,
                    raw.width as usize,
                    noise,
                    c.native.fx,
                    seed,
                );
                RgbdView {
                    rgb: RgbImage {
                        width: raw.width,
                        height: raw.height,
                        data: raw.rgb,
                    },
                    depth: DepthImage {
                        width: raw.width,
                        height: raw.height,
                        data: depth,
                    },
                }
            })
            .collect()
    }

    fn render_camera(&self, nc: &NamedCamera, state: &SceneState<'_>) -> RawView {
        let k = &nc.camera.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let cam = CamF::new(&nc.camera);
        let mut fb = Framebuffer::new(w, h);
        fb.draw_mesh(&cam, &self.frame, Label::Frame);
        fb.draw_mesh(&cam, &state.surface.mesh, Label::Plasticine);
        let f32p = |p: &Point| [p.x as f32, p.y as f32, p.z as f32];
        for f in state.fingers {
            fb.draw_capsule(&cam, f32p(&f.a), f32p(&f.b), f.radius as f32, Label::Finger);
        }
        self.shade(&cam, &fb, state.color)
    }

    fn shade(&self, cam: &CamF, fb: &Framebuffer, color: [u8; 3]) -> RawView {
        let cfg = &self.config;
        let lin = |c: [u8; 3]| c.map(srgb_to_linear);
        let albedo = [lin([0; 3]), lin(color), lin(FINGER_GREY), lin(FRAME_GREY)];
        let (sky, floor, tint) = (lin(SKY), lin(FLOOR), lin(cfg.plane_tint));
        let key = normalize(KEY.0);
        let fill = normalize(FILL.0);
        let ambient = cfg.ambient as f32;
        let alpha = cfg.plane_opacity as f32;
        let half = [
            0.5 * cfg.plane_size[0] as f32,
            0.5 * cfg.plane_size[1] as f32,
        ];
        let n = fb.width * fb.height;
        let mut rgb = vec![0u8; n * 3];
        let mut cos_incidence = vec![0f32; n];
        for y in 0..fb.height {
            for x in 0..fb.width {
                let k = y * fb.width + x;
                let dc = cam.ray_cam(x as f32, y as f32);
                let dw = normalize(cam.to_world_dir(dc));
                let z = fb.depth[k];
                let label = fb.label[k];
                let mut c = if label == Label::Background {
                    let t = 0.5 + 0.5 * dw[2];
                    std::array::from_fn(|i| floor[i] + (sky[i] - floor[i]) * t)
                } else {
                    let nrm = fb.normal[k];
                    cos_incidence[k] = (nrm[0] * dw[0] + nrm[1] * dw[1] + nrm[2] * dw[2]).abs();
                    let d = |l: [f32; 3]| (nrm[0] * l[0] + nrm[1] * l[1] + nrm[2] * l[2]).max(0.0);
                    let light = ambient + KEY.1 * d(key) + FILL.1 * d(fill);
                    albedo[label as usize].map(|a| a * light)
                };
                // The acrylic tints whatever lies beyond its plane z = 0 within its extent.
                // What rests on it (within ON_PLANE of z = 0, its bottom as the surface rounds
                // it) counts as beyond it from below and in front of it from above.
                if alpha > 0.0 && dw[2].abs() > 1e-6 {
                    let t_plane = -cam.c[2] / dw[2];
                    let ray_len = (dc[0] * dc[0] + dc[1] * dc[1] + 1.0).sqrt();
                    let hit_z = cam.c[2] + z * ray_len * dw[2];
                    let beyond = !z.is_finite()
                        || if cam.c[2] < 0.0 {
                            hit_z > -ON_PLANE
                        } else {
                            hit_z < -ON_PLANE
                        };
                    let px = cam.c[0] + t_plane * dw[0];
                    let py = cam.c[1] + t_plane * dw[1];
                    if t_plane > 0.0 && beyond && px.abs() <= half[0] && py.abs() <= half[1] {
                        c = std::array::from_fn(|i| c[i] * (1.0 - alpha) + tint[i] * alpha);
                    }
                }
                for i in 0..3 {
                    let idx = (c[i].clamp(0.0, 1.0) * (SRGB_LUT - 1) as f32).round() as usize;
                    rgb[k * 3 + i] = self.srgb[idx];
                }
            }
        }
        RawView {
            width: fb.width as u32,
            height: fb.height as u32,
            rgb,
            depth: fb.depth.clone(),
            cos_incidence,
            label: fb.label.clone(),
        }
    }
}

fn srgb_to_linear(v: u8) -> f32 {
    let s = v as f32 / 255.0;
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// The four aluminium profiles around the plane's edge, their top flush with the plane.
fn frame_mesh(plane: [f64; 2], width: f64) -> Mesh {
    let (hx, hy, w) = (0.5 * plane[0], 0.5 * plane[1], width);
    let bars = [
        ([-hx - w, -hy - w, -w], [hx + w, -hy, 0.0]),
        ([-hx - w, hy, -w], [hx + w, hy + w, 0.0]),
        ([-hx - w, -hy, -w], [-hx, hy, 0.0]),
        ([hx, -hy, -w], [hx + w, hy, 0.0]),
    ];
    let mut mesh = Mesh::default();
    for (lo, hi) in bars {
        add_box(&mut mesh, lo, hi);
    }
    mesh
}

/// Appends an axis-aligned box with flat face normals.
pub fn add_box(mesh: &mut Mesh, lo: [f64; 3], hi: [f64; 3]) {
    for axis in 0..3 {
        for side in [0, 1] {
            let mut n = [0f32; 3];
            n[axis] = if side == 0 { -1.0 } else { 1.0 };
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = mesh.positions.len() as u32;
            for (du, dv) in [(0, 0), (1, 0), (1, 1), (0, 1)] {
                let mut p = [0f32; 3];
                p[axis] = if side == 0 { lo[axis] } else { hi[axis] } as f32;
                p[u] = if du == 0 { lo[u] } else { hi[u] } as f32;
                p[v] = if dv == 0 { lo[v] } else { hi[v] } as f32;
                mesh.positions.push(p);
                mesh.normals.push(n);
            }
            mesh.triangles.push([base, base + 1, base + 2]);
            mesh.triangles.push([base, base + 2, base + 3]);
        }
    }
}

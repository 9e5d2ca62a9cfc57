//! The world of a `clayform shape` run and what the planner sees of it: the simulator or a
//! real rig (through `clayform-robot`'s `Robot` and `Cameras`), and the object's state from a
//! capture.

use anyhow::Context;
use clayform_dynamics::Voxels;
use clayform_geom::io::png::RgbImage;
use clayform_geom::{Camera, GridSpec, Point, farthest_points};
use clayform_occgt::OccGtConfig;
use clayform_occgt::segment::View;
use clayform_perceive::OccNet;
use clayform_robot::ros::RosRig;
use clayform_robot::sim::SimWorld;
use clayform_robot::{CameraFrame, Cameras, Capture, Robot};

use super::{K, ORACLE_NEEDS_SIM};

/// What the planner sees of the object.
pub(super) struct Observation {
    /// The object's k points.
    pub(super) state: Vec<Point>,
    /// The occupied voxels for the CNN, when the planner's model has one.
    pub(super) voxels: Option<Voxels>,
    /// The top camera's colour image.
    pub(super) top: clayform_geom::io::png::RgbImage,
}

/// The world a run acts on: the simulator, or a real rig over ROS.
pub(super) enum World {
    Sim(Box<SimWorld>),
    Ros(Box<RosRig>),
}

impl World {
    pub(super) fn robot(&mut self) -> &mut dyn Robot {
        match self {
            World::Sim(w) => w.as_mut(),
            World::Ros(r) => r.as_mut(),
        }
    }

    pub(super) fn cameras(&mut self) -> &mut dyn Cameras {
        match self {
            World::Sim(w) => w.as_mut(),
            World::Ros(r) => r.as_mut(),
        }
    }

    /// The simulator's particles (the truth), where there is a simulator.
    pub(super) fn particles(&self) -> Option<Vec<Point>> {
        match self {
            World::Sim(w) => Some(w.sim.particles()),
            World::Ros(_) => None,
        }
    }

    /// The object as `method` sees it in `capture` (`oracle`: the simulator's particles; `gt`:
    /// the RGB-D views → the occupancy pipeline; `pred`: the upper RGB views → the occupancy
    /// network `occnet`; `crop`: the upper views → RoboCraft's points), and the CNN's voxels if
    /// `voxels`.
    pub(super) fn observe(
        &self,
        capture: &Capture,
        method: &str,
        voxels: bool,
        cfg: &OccGtConfig,
        occnet: Option<(&OccNet, &burn::tensor::Device)>,
    ) -> anyhow::Result<Observation> {
        let frames = &capture.frames;
        let upper: Vec<usize> = (0..frames.len())
            .filter(|&c| frames[c].camera.centre().z > 0.0)
            .collect();
        let top = top_camera(capture)?.rgb.clone();
        let spec = GridSpec::occupancy();
        let all = views(frames, method)?;
        let occ = || clayform_occgt::occupancy_gt(&all, &capture.fingers, cfg, &spec, None);
        let (state, grid) = match (method, self) {
            ("oracle", World::Sim(w)) => {
                let grid = voxels.then(|| {
                    let o = clayform_render::occupancy_oracle(
                        &spec,
                        &w.surface(),
                        &[],
                        w.renderer().config().plane_size,
                    );
                    let rgb: Vec<u8> = o
                        .data
                        .iter()
                        .flat_map(|&c| {
                            if c == clayform_occgt::class::PLASTICINE {
                                w.color()
                            } else {
                                [0; 3]
                            }
                        })
                        .collect();
                    (o.data, rgb)
                });
                (farthest_points(&w.sim.particles(), K)?, grid)
            }
            ("oracle", World::Ros(_)) => {
                anyhow::bail!(ORACLE_NEEDS_SIM)
            }
            ("pred", _) => {
                let (net, device) = occnet.context("--state pred needs the occupancy network")?;
                let up: Vec<&CameraFrame> = upper.iter().map(|&c| &frames[c]).collect();
                let cams: Vec<Camera> = up.iter().map(|f| f.camera.clone()).collect();
                let images: Vec<&RgbImage> = up.iter().map(|f| &f.rgb).collect();
                let v = net
                    .views(&images, &cams)
                    .context("the occupancy network's views")?;
                let rig = net.rig(&cams, device)?;
                let mut p = net.predict(&v, &rig, device)?;
                clayform_occgt::state::clear_fingers(&spec, &mut p.classes, &capture.fingers);
                let s = clayform_occgt::state::occupancy_state(&spec, &p.classes, K)
                    .context("the predicted occupancy")?;
                let grid = voxels.then(|| {
                    let rgb = colours(&spec, &p.classes, top_camera(capture).expect("checked"));
                    (p.classes, rgb)
                });
                (s, grid)
            }
            ("gt", _) => {
                let o = occ().context("the occupancy pipeline")?;
                let s = clayform_occgt::state::occupancy_state(&spec, &o.classes, K)
                    .context("the observed occupancy")?;
                (s, voxels.then_some((o.classes, o.rgb)))
            }
            ("crop", _) => {
                let up: Vec<View<'_>> = upper
                    .iter()
                    .map(|&c| View {
                        camera: all[c].camera,
                        rgb: all[c].rgb,
                        depth: all[c].depth,
                    })
                    .collect();
                let raw =
                    clayform_occgt::state::robocraft_points(&up, &capture.fingers, cfg, 0.0015)
                        .context("RoboCraft's points")?;
                let s = clayform_occgt::state::crop_state(&raw, K).context("the crop state")?;
                let grid = if voxels {
                    let o = occ().context("the occupancy pipeline")?;
                    Some((o.classes, o.rgb))
                } else {
                    None
                };
                (s, grid)
            }
            (other, _) => anyhow::bail!("state method `{other}`"),
        };
        Ok(Observation {
            state,
            voxels: grid.map(|(c, rgb)| Voxels::from_grid(&spec, &c, Some(&rgb))),
            top,
        })
    }
}

/// The first camera above the plane: the report's view of the object.
pub(super) fn top_camera(capture: &Capture) -> anyhow::Result<&CameraFrame> {
    capture
        .frames
        .iter()
        .find(|f| f.camera.centre().z > 0.0)
        .context("no camera looks down at the object (all are below the plane)")
}

/// Colours of the occupied voxels of `classes` for the CNN: each voxel centre's pixel in the
/// top view (the network predicts classes, not colours; black where the view misses it).
fn colours(spec: &GridSpec, classes: &[u8], top: &CameraFrame) -> Vec<u8> {
    let mut rgb = vec![0u8; classes.len() * 3];
    let (w, img) = (top.rgb.width as usize, &top.rgb);
    let [_, ny, nz] = spec.dims;
    for (i, &c) in classes.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let p = spec.centre([i / (ny * nz), (i / nz) % ny, i % nz]);
        if let Some(pr) = top.camera.project(&p)
            && top.camera.in_image(pr.u, pr.v)
        {
            let o = (pr.v.round().max(0.0) as usize * w + pr.u.round().max(0.0) as usize) * 3;
            if o + 3 <= img.data.len() {
                rgb[i * 3..i * 3 + 3].copy_from_slice(&img.data[o..o + 3]);
            }
        }
    }
    rgb
}

/// The RGB-D views of a capture for the occupancy pipeline (the oracle needs none).
fn views<'a>(frames: &'a [CameraFrame], method: &str) -> anyhow::Result<Vec<View<'a>>> {
    if method == "oracle" || method == "pred" {
        return Ok(Vec::new());
    }
    frames
        .iter()
        .map(|f| {
            let depth = f.depth.as_ref().ok_or_else(|| {
                anyhow::anyhow!(
                    "camera `{}` has no depth stream: --state gt needs RGB-D cameras (give it a depth topic in the rig)",
                    f.name
                )
            })?;
            Ok(View {
                camera: &f.camera,
                rgb: &f.rgb,
                depth,
            })
        })
        .collect()
}

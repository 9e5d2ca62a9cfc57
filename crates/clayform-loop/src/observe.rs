//! The world a run acts on and what the planner sees of it: the [`World`] (a robot with
//! cameras, and the simulator's truth where there is one) and the [`Observer`]s, one per state
//! method, that turn a capture into the object's state.

use anyhow::Context;
use burn::tensor::Device;
use clayform_dynamics::Voxels;
use clayform_geom::io::png::RgbImage;
use clayform_geom::{Camera, GridSpec, Point, StateMethod, class, farthest_points};
use clayform_occgt::OccGtConfig;
use clayform_occgt::segment::View;
use clayform_perceive::OccNet;
use clayform_robot::ros::RosRig;
use clayform_robot::sim::SimWorld;
use clayform_robot::{CameraFrame, Cameras, Capture, Robot};

use crate::K;
use crate::scores::plasticine;

/// Why the oracle cannot observe a real rig.
pub const ORACLE_NEEDS_SIM: &str =
    "--state oracle needs the simulator's particles: use --state gt with --robot ros";

/// What the loop acts on: a robot with a gripper and calibrated cameras, and, where the world
/// is a simulator, its truth (the run is then scored on its particles).
pub trait World: Robot + Cameras {
    /// The simulator behind the world, if it is one.
    fn simulator(&self) -> Option<&SimWorld> {
        None
    }

    /// The simulator's particles (the truth), where there is a simulator.
    fn particles(&self) -> Option<Vec<Point>> {
        self.simulator().map(|w| w.sim.particles())
    }
}

impl World for SimWorld {
    fn simulator(&self) -> Option<&SimWorld> {
        Some(self)
    }
}

impl World for RosRig {}

/// What the planner sees of the object.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The object's k points.
    pub state: Vec<Point>,
    /// The occupied voxels for the CNN, when they were asked for.
    pub voxels: Option<Voxels>,
    /// The plasticine occupancy seen (`scores`), where the method has one: occ-gt, occ-pred.
    pub occupancy: Option<Vec<u8>>,
}

/// A state method: how a capture becomes the object's state.
pub trait Observer {
    /// Which method it is.
    fn method(&self) -> StateMethod;

    /// The object in `capture` (`sim`: the simulator, where the world is one), with the
    /// CNN's voxels if `voxels`.
    fn observe(
        &self,
        capture: &Capture,
        sim: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation>;

    /// Whether two observations of one object differ (camera noise): the loop measures that
    /// noise before the first grip only where they do.
    fn noisy(&self) -> bool {
        true
    }
}

/// The observer of `method` (`occnet`: the occupancy network of `occ-pred`, on its device).
/// RoboCraft's patch state needs the previous frame's cloud, which the loop does not keep.
pub fn observer<'a>(
    method: StateMethod,
    cfg: &OccGtConfig,
    occnet: Option<(&'a OccNet, Device)>,
) -> anyhow::Result<Box<dyn Observer + 'a>> {
    Ok(match method {
        StateMethod::OccGt => Box::new(OccGt { cfg: cfg.clone() }),
        StateMethod::OccPred => {
            let (net, device) = occnet.context("--state pred needs the occupancy network")?;
            Box::new(OccPred { net, device })
        }
        StateMethod::Crop => Box::new(Crop { cfg: cfg.clone() }),
        StateMethod::Surface => Box::new(Surface { cfg: cfg.clone() }),
        StateMethod::Oracle => Box::new(Oracle),
        StateMethod::Patch => anyhow::bail!(
            "--state patch: the patch state completes each frame with the previous one's cloud, which the closed loop does not keep (use crop)"
        ),
    })
}

/// The occupancy pipeline on the RGB-D views (the paper's Sec. IV), FPS of its plasticine.
#[derive(Clone, Debug)]
pub struct OccGt {
    /// The pipeline's settings (the scene's `[occgt]`).
    pub cfg: OccGtConfig,
}

impl Observer for OccGt {
    fn method(&self) -> StateMethod {
        StateMethod::OccGt
    }

    fn observe(
        &self,
        capture: &Capture,
        _: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation> {
        let spec = GridSpec::occupancy();
        let all = rgbd_views(&capture.frames)?;
        let o = clayform_occgt::occupancy_gt(&all, &capture.fingers, &self.cfg, &spec, None)
            .context("the occupancy pipeline")?;
        let state = clayform_occgt::state::occupancy_state(&spec, &o.classes, K)
            .context("the observed occupancy")?;
        let seen = plasticine(&o.classes);
        observation(state, voxels.then_some((o.classes, o.rgb)), Some(seen))
    }
}

/// The occupancy network on the upper RGB views, less the known fingers, FPS of its
/// plasticine.
pub struct OccPred<'a> {
    /// The network.
    pub net: &'a OccNet,
    /// Where it runs.
    pub device: Device,
}

impl Observer for OccPred<'_> {
    fn method(&self) -> StateMethod {
        StateMethod::OccPred
    }

    fn observe(
        &self,
        capture: &Capture,
        _: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation> {
        let spec = GridSpec::occupancy();
        let top = top_camera(capture)?;
        let up = upper(&capture.frames);
        let cams: Vec<Camera> = up.iter().map(|f| f.camera.clone()).collect();
        let images: Vec<&RgbImage> = up.iter().map(|f| &f.rgb).collect();
        let v = self
            .net
            .views(&images, &cams)
            .context("the occupancy network's views")?;
        let rig = self.net.rig(&cams, &self.device)?;
        let mut p = self.net.predict(&v, &rig, &self.device)?;
        clayform_occgt::state::clear_fingers(&spec, &mut p.classes, &capture.fingers);
        let state = clayform_occgt::state::occupancy_state(&spec, &p.classes, K)
            .context("the predicted occupancy")?;
        let seen = plasticine(&p.classes);
        let grid = voxels.then(|| {
            let rgb = colours(&spec, &p.classes, top);
            (p.classes, rgb)
        });
        observation(state, grid, Some(seen))
    }
}

/// RoboCraft's crop state from the upper RGB-D views (the CNN's voxels, when asked for, from
/// the occupancy pipeline on every view).
#[derive(Clone, Debug)]
pub struct Crop {
    /// The segmentation's settings (the scene's `[occgt]`).
    pub cfg: OccGtConfig,
}

impl Observer for Crop {
    fn method(&self) -> StateMethod {
        StateMethod::Crop
    }

    fn observe(
        &self,
        capture: &Capture,
        _: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation> {
        let all = rgbd_views(&capture.frames)?;
        let up = upper_views(&capture.frames, &all);
        let raw = clayform_occgt::state::robocraft_points(&up, &capture.fingers, &self.cfg, 0.0015)
            .context("RoboCraft's points")?;
        let state = clayform_occgt::state::crop_state(&raw, K).context("the crop state")?;
        let grid = if voxels {
            let spec = GridSpec::occupancy();
            let o = clayform_occgt::occupancy_gt(&all, &capture.fingers, &self.cfg, &spec, None)
                .context("the occupancy pipeline")?;
            Some((o.classes, o.rgb))
        } else {
            None
        };
        observation(state, grid, None)
    }
}

/// RoboCook's surface state from the upper RGB-D views (no voxels: its model has no CNN).
#[derive(Clone, Debug)]
pub struct Surface {
    /// The segmentation's settings (the scene's `[occgt]`).
    pub cfg: OccGtConfig,
}

impl Observer for Surface {
    fn method(&self) -> StateMethod {
        StateMethod::Surface
    }

    fn observe(
        &self,
        capture: &Capture,
        _: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation> {
        if voxels {
            anyhow::bail!("--state surface gives no voxels for a model with a CNN");
        }
        let all = rgbd_views(&capture.frames)?;
        let up = upper_views(&capture.frames, &all);
        let state =
            clayform_occgt::state::surface_state(&up, &self.cfg, K).context("the surface state")?;
        observation(state, None, None)
    }
}

/// FPS of the simulator's particles, and its occupancy oracle as the voxels: the floor that
/// perception sets. In simulation only.
#[derive(Clone, Copy, Debug, Default)]
pub struct Oracle;

impl Observer for Oracle {
    fn method(&self) -> StateMethod {
        StateMethod::Oracle
    }

    fn observe(
        &self,
        _capture: &Capture,
        sim: Option<&SimWorld>,
        voxels: bool,
    ) -> anyhow::Result<Observation> {
        // The particles themselves: no camera needed.
        let w = sim.context(ORACLE_NEEDS_SIM)?;
        let spec = GridSpec::occupancy();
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
                    if c == class::PLASTICINE {
                        w.color()
                    } else {
                        [0; 3]
                    }
                })
                .collect();
            (o.data, rgb)
        });
        observation(farthest_points(&w.sim.particles(), K)?, grid, None)
    }

    fn noisy(&self) -> bool {
        false
    }
}

/// An observation of `state` with the CNN's voxels of `grid` (classes and colours over the
/// occupancy grid) and the plasticine `occupancy` seen.
fn observation(
    state: Vec<Point>,
    grid: Option<(Vec<u8>, Vec<u8>)>,
    occupancy: Option<Vec<u8>>,
) -> anyhow::Result<Observation> {
    let spec = GridSpec::occupancy();
    Ok(Observation {
        state,
        voxels: grid.map(|(c, rgb)| Voxels::from_grid(&spec, &c, Some(&rgb))),
        occupancy,
    })
}

/// The first camera above the plane: the report's view of the object.
pub fn top_camera(capture: &Capture) -> anyhow::Result<&CameraFrame> {
    capture
        .frames
        .iter()
        .find(|f| f.camera.centre().z > 0.0)
        .context("no camera looks down at the object (all are below the plane)")
}

/// The cameras above the plane.
fn upper(frames: &[CameraFrame]) -> Vec<&CameraFrame> {
    frames
        .iter()
        .filter(|f| f.camera.centre().z > 0.0)
        .collect()
}

/// The views of `all` (one per frame) whose cameras are above the plane.
fn upper_views<'a>(frames: &[CameraFrame], all: &[View<'a>]) -> Vec<View<'a>> {
    frames
        .iter()
        .zip(all)
        .filter(|(f, _)| f.camera.centre().z > 0.0)
        .map(|(_, v)| View {
            camera: v.camera,
            rgb: v.rgb,
            depth: v.depth,
        })
        .collect()
}

/// Colours of the occupied voxels of `classes` for the CNN: each voxel centre's pixel in the
/// top view (the network predicts classes, not colours; black where the view misses it).
fn colours(spec: &GridSpec, classes: &[u8], top: &CameraFrame) -> Vec<u8> {
    let mut rgb = vec![0u8; classes.len() * 3];
    let (w, img) = (top.rgb.width as usize, &top.rgb);
    let [_, ny, nz] = spec.dims;
    for (i, &c) in classes.iter().enumerate() {
        if c == class::EMPTY {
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

/// The RGB-D views of a capture for the occupancy pipeline.
fn rgbd_views(frames: &[CameraFrame]) -> anyhow::Result<Vec<View<'_>>> {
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

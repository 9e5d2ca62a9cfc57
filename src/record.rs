//! `--record FILE.rrd`: a rerun recording of a run, to scrub in rerun's viewer
//! (`rerun FILE.rrd`). Behind the cargo feature `rerun` (off by default: `re_sdk` is a large
//! build); without it the flag is refused in one line.
//!
//! Two timelines: `grip` (the number of grips made before that point) and `time` (seconds of
//! the robot's motion, for the fingers). Entities, under the run's prefix (`bench shape`: the
//! goal's name):
//! - `goal/points` (the goal's 300 points), `goal/occupancy` (its plasticine voxels' centres);
//! - `cameras/NAME` (pose and pinhole) and `cameras/NAME/image` (each camera's colour image);
//! - `state/points` (the state the planner saw), `state/occupancy` (the occupancy the run is
//!   scored on: the simulator's particles' or, on a rig, the observed one), and
//!   `state/observed` (what the occupancy pipeline saw, where the planner's method has one);
//! - `gripper/fingers` (the finger capsules over time), `grips/planned` and `grips/executed`
//!   (each grip as the segment between its closed fingers);
//! - `scores/*` (the sampling-free scores and EMD/CD, one scalar series each).

use std::path::{Path, PathBuf};

use clayform_loop::{LoopGoal, LoopResult};
use clayform_sim::Scene;

/// An open recording: written to `FILE.rrd.partial`, renamed to `FILE.rrd` by [`finish`];
/// dropped unfinished (the run failed), the partial file is removed.
///
/// [`finish`]: Recorder::finish
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
pub struct Recorder {
    path: PathBuf,
    partial: PathBuf,
    finished: bool,
    #[cfg(feature = "rerun")]
    stream: Option<re_sdk::RecordingStream>,
}

/// The one-line refusal of `--record` in a build without the `rerun` feature.
#[cfg(not(feature = "rerun"))]
const NO_RERUN: &str =
    "this build cannot write rerun recordings: build with `cargo build --release --features rerun`";

impl Recorder {
    /// Opens a recording of application `app` at `path` (which must end in `.rrd`).
    pub fn create(path: &Path, app: &'static str) -> anyhow::Result<Recorder> {
        if path.extension().and_then(|e| e.to_str()) != Some("rrd") {
            anyhow::bail!(
                "--record {}: a rerun recording's name ends in .rrd",
                path.display()
            );
        }
        let partial = path.with_extension("rrd.partial");
        #[cfg(not(feature = "rerun"))]
        {
            let _ = (app, partial);
            anyhow::bail!("--record {}: {NO_RERUN}", path.display());
        }
        #[cfg(feature = "rerun")]
        {
            use anyhow::Context as _;
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
            }
            // An earlier run's recording must not stand for this one until it finishes.
            if path.exists() {
                std::fs::remove_file(path).with_context(|| path.display().to_string())?;
            }
            let stream = re_sdk::RecordingStreamBuilder::new(app)
                .save(&partial)
                .with_context(|| format!("--record {}", partial.display()))?;
            Ok(Recorder {
                path: path.to_path_buf(),
                partial,
                finished: false,
                stream: Some(stream),
            })
        }
    }

    /// Logs a run under `prefix` ("" for the root).
    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    pub fn log_run(
        &self,
        prefix: &str,
        run: &LoopResult,
        goal: &LoopGoal,
        scene: &Scene,
        metrics: &serde_json::Value,
    ) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        if let Some(stream) = &self.stream {
            log::run(stream, prefix, run, goal, scene, metrics)?;
        }
        Ok(())
    }

    /// Writes everything out and gives the file its name.
    pub fn finish(mut self) -> anyhow::Result<PathBuf> {
        use anyhow::Context as _;
        #[cfg(feature = "rerun")]
        if let Some(stream) = self.stream.take() {
            stream
                .flush_blocking()
                .with_context(|| format!("--record {}", self.partial.display()))?;
        }
        std::fs::rename(&self.partial, &self.path)
            .with_context(|| format!("--record {}", self.path.display()))?;
        self.finished = true;
        Ok(self.path.clone())
    }

    /// Where the recording goes.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if !self.finished {
            // The sink closes the file first.
            #[cfg(feature = "rerun")]
            drop(self.stream.take());
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

#[cfg(feature = "rerun")]
mod log {
    use clayform_geom::io::png::RgbImage;
    use clayform_geom::{Camera, GridSpec, Point};
    use clayform_loop::{LoopGoal, LoopResult};
    use clayform_sim::{Grip, Scene};
    use re_sdk::RecordingStream;
    use re_sdk_types::archetypes::{
        Capsules3D, Image, LineStrips3D, Pinhole, Points3D, Scalars, Transform3D,
    };
    use re_sdk_types::components::Color;
    use re_sdk_types::datatypes::Quaternion;

    const GOAL: [u8; 3] = [230, 130, 40];
    const STATE: [u8; 3] = [40, 90, 220];
    const TRUTH: [u8; 3] = [120, 120, 120];
    const OBSERVED: [u8; 3] = [60, 170, 90];

    fn points(p: &[Point]) -> Vec<[f32; 3]> {
        p.iter()
            .map(|q| [q.x as f32, q.y as f32, q.z as f32])
            .collect()
    }

    /// The centres of an occupancy's set voxels.
    fn voxel_centres(mask: &[u8]) -> Vec<[f32; 3]> {
        let spec = GridSpec::occupancy();
        let [_, ny, nz] = spec.dims;
        mask.iter()
            .enumerate()
            .filter(|(_, v)| **v != 0)
            .map(|(i, _)| {
                let c = spec.centre([i / (ny * nz), (i / nz) % ny, i % nz]);
                [c.x as f32, c.y as f32, c.z as f32]
            })
            .collect()
    }

    fn cloud(p: Vec<[f32; 3]>, radius: f32, colour: [u8; 3]) -> Points3D {
        Points3D::new(p)
            .with_radii([radius])
            .with_colors([Color::from_rgb(colour[0], colour[1], colour[2])])
    }

    fn image(rgb: &RgbImage) -> Image {
        Image::from_rgb24(rgb.data.clone(), [rgb.width, rgb.height])
    }

    /// The camera's pose (rerun's `Transform3D`: world from camera) and pinhole. The camera
    /// frame is x right, y down, z forward, as rerun's default; rerun puts pixel centres at
    /// +0.5, OpenCV's principal point (ours) at 0.
    fn camera(c: &Camera) -> (Transform3D, Pinhole) {
        let t = c.extrinsics.translation.vector;
        let q = c.extrinsics.rotation.coords;
        let k = &c.intrinsics;
        (
            Transform3D::from_translation_rotation(
                [t.x as f32, t.y as f32, t.z as f32],
                Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
            ),
            Pinhole::from_focal_length_and_resolution(
                [k.fx as f32, k.fy as f32],
                [k.width as f32, k.height as f32],
            )
            .with_principal_point([(k.cx + 0.5) as f32, (k.cy + 0.5) as f32]),
        )
    }

    /// A grip as the segment between its fingers' centres when closed.
    fn grip_strip(g: &[f64; 5], label: &str, colour: [u8; 3]) -> anyhow::Result<LineStrips3D> {
        let grip = Grip::from_array(*g);
        let (a, b) = grip.finger_centres(grip.l);
        let f = |p: [f64; 3]| [p[0] as f32, p[1] as f32, p[2] as f32];
        Ok(LineStrips3D::new([[f(a), f(b)]])
            .with_radii([0.002])
            .with_colors([Color::from_rgb(colour[0], colour[1], colour[2])])
            .with_labels([label.to_string()]))
    }

    pub(super) fn run(
        rec: &RecordingStream,
        prefix: &str,
        run: &LoopResult,
        goal: &LoopGoal,
        scene: &Scene,
        metrics: &serde_json::Value,
    ) -> anyhow::Result<()> {
        let path = |p: &str| {
            if prefix.is_empty() {
                p.to_string()
            } else {
                format!("{prefix}/{p}")
            }
        };
        let voxel = GridSpec::occupancy().voxel as f32;
        let voxels = |mask: &[u8], colour| cloud(voxel_centres(mask), 0.5 * voxel, colour);
        rec.log_static(
            path("goal/points"),
            &cloud(points(&goal.points), 0.0015, GOAL),
        )?;
        if let Some(o) = &goal.occupancy {
            rec.log_static(path("goal/occupancy"), &voxels(o, GOAL))?;
        }
        let per = metrics["per_grip"].as_array().cloned().unwrap_or_default();
        let mut t = 0.0;
        for (k, s) in run.snapshots.iter().enumerate() {
            rec.set_time_sequence("grip", k as i64);
            rec.set_duration_secs("time", t);
            for f in &s.capture.frames {
                let (pose, pinhole) = camera(&f.camera);
                let cam = path(&format!("cameras/{}", f.name));
                rec.log(cam.as_str(), &pose)?;
                rec.log(cam.as_str(), &pinhole)?;
                rec.log(format!("{cam}/image"), &image(&f.rgb))?;
            }
            rec.log(
                path("state/points"),
                &cloud(points(&s.state), 0.0015, STATE),
            )?;
            for (name, mask, colour) in [
                ("state/occupancy", &s.occupancy, TRUTH),
                ("state/observed", &s.observed, OBSERVED),
            ] {
                if let Some(o) = mask {
                    rec.log(path(name), &voxels(o, colour))?;
                }
            }
            // The scores at this point: before the first grip, or after grip k.
            let (scores, dist) = if k == 0 {
                (&metrics["scores"]["initial"], &metrics["initial"])
            } else {
                (&per[k - 1]["scores"], &per[k - 1])
            };
            for key in ["iou_2mm", "iou_4mm", "silhouette_iou", "height_mae_mm"] {
                if let Some(v) = scores[key].as_f64() {
                    rec.log(path(&format!("scores/{key}")), &Scalars::single(v))?;
                }
            }
            for key in ["emd", "cd"] {
                if let Some(v) = dist[key].as_f64().filter(|v| v.is_finite()) {
                    rec.log(path(&format!("scores/{key}_mm")), &Scalars::single(v * 1e3))?;
                }
            }
            // The grip made from here.
            let Some((grip, done)) = run.executed.get(k) else {
                continue;
            };
            let record = &run.records[k];
            if let Some(p) = &record.planned {
                rec.log(
                    path("grips/planned"),
                    &grip_strip(p, "planned", [250, 200, 0])?,
                )?;
            }
            rec.log(
                path("grips/executed"),
                &grip_strip(&grip.to_array(), "executed", [220, 40, 30])?,
            )?;
            let seg = (scene.fingers.length - 2.0 * scene.fingers.radius) as f32;
            for sample in &done.fingers {
                rec.set_duration_secs("time", t + sample.t);
                let base = |c: [f64; 3]| [c[0] as f32, c[1] as f32, c[2] as f32 - 0.5 * seg];
                rec.log(
                    path("gripper/fingers"),
                    &Capsules3D::from_lengths_and_radii(
                        [seg, seg],
                        [scene.fingers.radius as f32; 2],
                    )
                    .with_translations([base(sample.left), base(sample.right)])
                    .with_colors([Color::from_rgb(200, 60, 40)]),
                )?;
            }
            t += done.fingers.last().map_or(done.seconds, |s| s.t);
        }
        Ok(())
    }
}

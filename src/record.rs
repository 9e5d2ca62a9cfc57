//! `--record FILE.rrd`: a rerun recording of a run, to scrub in rerun's viewer
//! (`rerun FILE.rrd`): the run turned into `clayform-record`'s plain data, which writes it.
//! Behind the cargo feature `rerun` (off by default: `re_sdk` is a large build); without it
//! the flag is refused in one line.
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

use clayform_geom::io::png::RgbImage;
use clayform_geom::{Camera, GridSpec, Point};
use clayform_loop::{LoopGoal, LoopResult};
use clayform_record::{Capsules, Cloud, Moment, Recording, Segment, View};
use clayform_sim::{Grip, Scene};

pub use clayform_record::Recorder;

/// Opens `--record FILE.rrd` for application `app` (a build without the feature refuses).
pub fn create(path: &std::path::Path, app: &'static str) -> anyhow::Result<Recorder> {
    Recorder::create(path, app).map_err(|e| anyhow::anyhow!("--record {e}"))
}

/// Logs a finished run under `prefix` ("" for the root).
pub fn log_run(
    recorder: &Recorder,
    prefix: &str,
    run: &LoopResult,
    goal: &LoopGoal,
    scene: &Scene,
    metrics: &serde_json::Value,
) -> anyhow::Result<()> {
    recorder
        .log(prefix, &recording(run, goal, scene, metrics))
        .map_err(|e| anyhow::anyhow!("--record {e}"))
}

const GOAL: [u8; 3] = [230, 130, 40];
const STATE: [u8; 3] = [40, 90, 220];
const TRUTH: [u8; 3] = [120, 120, 120];
const OBSERVED: [u8; 3] = [60, 170, 90];

fn f32s(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

fn cloud(p: &[Point], radius: f32, colour: [u8; 3]) -> Cloud {
    Cloud {
        points: p.iter().map(|q| f32s([q.x, q.y, q.z])).collect(),
        radius,
        colour,
    }
}

/// An occupancy's set voxels as a cloud of their centres, each half a voxel wide.
fn voxels(mask: &[u8], colour: [u8; 3]) -> Cloud {
    let spec = GridSpec::occupancy();
    let [_, ny, nz] = spec.dims;
    Cloud {
        points: mask
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0)
            .map(|(i, _)| {
                let c = spec.centre([i / (ny * nz), (i / nz) % ny, i % nz]);
                f32s([c.x, c.y, c.z])
            })
            .collect(),
        radius: 0.5 * spec.voxel as f32,
        colour,
    }
}

/// A camera as rerun's `Transform3D` (world from camera) and pinhole: the camera frame is x
/// right, y down, z forward, as rerun's default; rerun puts pixel centres at +0.5, OpenCV's
/// principal point (ours) at 0.
fn view(name: &str, c: &Camera, rgb: &RgbImage) -> View {
    let t = c.extrinsics.translation.vector;
    let q = c.extrinsics.rotation.coords;
    let k = &c.intrinsics;
    View {
        name: format!("cameras/{name}"),
        translation: f32s([t.x, t.y, t.z]),
        rotation: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
        focal: [k.fx as f32, k.fy as f32],
        principal_point: [(k.cx + 0.5) as f32, (k.cy + 0.5) as f32],
        size: [rgb.width, rgb.height],
        rgb: rgb.data.clone(),
    }
}

/// A grip as the segment between its fingers' centres when closed.
fn grip_segment(g: &[f64; 5], label: &str, colour: [u8; 3]) -> Segment {
    let grip = Grip::from_array(*g);
    let (a, b) = grip.finger_centres(grip.l);
    Segment {
        ends: [f32s(a), f32s(b)],
        radius: 0.002,
        colour,
        label: label.to_string(),
    }
}

/// The run as rerun shows it (the module's doc lists the entities); `metrics` is the run's
/// `metrics.json`, whose scores are logged.
pub fn recording(
    run: &LoopResult,
    goal: &LoopGoal,
    scene: &Scene,
    metrics: &serde_json::Value,
) -> Recording {
    let mut statics = vec![("goal/points".to_string(), cloud(&goal.points, 0.0015, GOAL))];
    if let Some(o) = &goal.occupancy {
        statics.push(("goal/occupancy".into(), voxels(o, GOAL)));
    }
    let per = metrics["per_grip"].as_array().cloned().unwrap_or_default();
    let mut moments = Vec::new();
    let mut t = 0.0;
    for (k, s) in run.snapshots.iter().enumerate() {
        let mut m = Moment {
            grip: k as i64,
            time: t,
            views: s
                .capture
                .frames
                .iter()
                .map(|f| view(&f.name, &f.camera, &f.rgb))
                .collect(),
            clouds: vec![("state/points".into(), cloud(&s.state, 0.0015, STATE))],
            ..Moment::default()
        };
        for (name, mask, colour) in [
            ("state/occupancy", &s.occupancy, TRUTH),
            ("state/observed", &s.observed, OBSERVED),
        ] {
            if let Some(o) = mask {
                m.clouds.push((name.into(), voxels(o, colour)));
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
                m.scalars.push((format!("scores/{key}"), v));
            }
        }
        for key in ["emd", "cd"] {
            if let Some(v) = dist[key].as_f64().filter(|v| v.is_finite()) {
                m.scalars.push((format!("scores/{key}_mm"), v * 1e3));
            }
        }
        // The grip made from here, and the fingers making it.
        if let Some((grip, done)) = run.executed.get(k) {
            if let Some(p) = &run.records[k].planned {
                m.segments.push((
                    "grips/planned".into(),
                    grip_segment(p, "planned", [250, 200, 0]),
                ));
            }
            m.segments.push((
                "grips/executed".into(),
                grip_segment(&grip.to_array(), "executed", [220, 40, 30]),
            ));
            let length = scene.fingers.length - 2.0 * scene.fingers.radius;
            let base = |c: [f64; 3]| f32s([c[0], c[1], c[2] - 0.5 * length]);
            m.capsules.push(Capsules {
                name: "gripper/fingers".into(),
                length: length as f32,
                radius: scene.fingers.radius as f32,
                colour: [200, 60, 40],
                poses: done
                    .fingers
                    .iter()
                    .map(|f| (f.t, vec![base(f.left), base(f.right)]))
                    .collect(),
            });
            t += done.fingers.last().map_or(done.seconds, |s| s.t);
        }
        moments.push(m);
    }
    Recording { statics, moments }
}

//! `clayform shape`: the closed loop of the paper's Sec. III-D.
//! Observe the object (cameras → state), plan one grip by MPC through the learned dynamics,
//! execute it, re-observe, re-plan; stop when a grip no longer helps or the budget of grips is
//! spent. The world is the simulator (`--robot sim`: scores against the goal come from its
//! particles, whatever the planner saw) or a real rig over ROS 1 (`--robot ros`, docs/ROS.md:
//! scores are of the observed state); the loop sees either only through `clayform-robot`'s
//! `Robot` and `Cameras`.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use burn::tensor::Device;
use clayform_data::DatasetSpec;
use clayform_dynamics::{Dynamics, Variant, file};
use clayform_geom::io::npy::{read_points, write_points_f32};
use clayform_geom::io::png::write_rgb;
use clayform_geom::metrics::{DcdParams, LossWeights, SetDistances, distances};
use clayform_geom::{GridSpec, Point, farthest_points};
use clayform_occgt::OccGtConfig;
use clayform_plan::goal::{Placement, stamp_heights};
use clayform_plan::mpc::{
    Bounds, Cem, GripParams, PlanOptions, Problem, Timing, cem, goal_loss, plan, refine,
};
use clayform_plan::trajectory::FingerModel;
use clayform_robot::Capture;
use clayform_robot::rig::Rig;
use clayform_robot::ros::{FingerGeometry, RosRig};
use clayform_robot::sim::SimWorld;
use clayform_sim::{Grip, Scene, Simulator};
use rand::{Rng, SeedableRng};
use serde_json::json;

use super::goal::{Dims, Shape, make};
use super::occgt::scaled_alpha;
use crate::args::parse_ratio;
use crate::args::{DeviceChoice, ShapeArgs};
use crate::{progress, scenes};

mod report;
mod search;
mod world;

use report::{write_report, write_state_panels};
use search::{bounds, executable, starts};
use world::{Observation, World, top_camera};

/// Points of a state and of the goal.
const K: usize = 300;

/// Why `--state oracle` cannot run on a real rig.
const ORACLE_NEEDS_SIM: &str =
    "--state oracle needs the simulator's particles: use --state gt with --robot ros";

/// A stamp goal's height ratio and where its layers are.
struct StampLayout {
    ratio: f64,
    place: Placement,
}

/// The layers of a stamp goal measured on `points` (null for another goal). An object that
/// left the stamp's square is said so in the file rather than losing the run's results.
fn stamp_layers(stamp: Option<&StampLayout>, points: &[Point], scene: &Scene) -> serde_json::Value {
    let Some(StampLayout { ratio, place }) = stamp else {
        return serde_json::Value::Null;
    };
    match stamp_heights(points, place, scene.floor_z()) {
        Ok(m) => json!({"goal_ratio": ratio, "h1": m.h1, "h2": m.h2, "ratio": m.ratio()}),
        Err(e) => json!({"goal_ratio": ratio, "error": e.to_string()}),
    }
}

/// The goal of `spec`: a letter or digit, `stamp:H1/H2` (a two-layer stamp; with its layout,
/// to measure the layers against), or a file (`.npy` points, `.png` silhouette, `.ply` / `.obj`
/// mesh).
fn resolve_goal(
    spec: &str,
    scene: &Scene,
) -> anyhow::Result<(String, Vec<Point>, Option<StampLayout>)> {
    if let Some(r) = spec.strip_prefix("stamp:") {
        let ratio = parse_ratio(r).map_err(|e| anyhow::anyhow!("--goal {spec}: {e}"))?;
        let (name, goal, size) = make(scene, &Shape::Stamp(ratio), Dims::default(), [0.0; 2], K)?;
        let place = Placement {
            size,
            centre: [0.0; 2],
            max_height: f64::INFINITY,
        };
        return Ok((name, goal.points, Some(StampLayout { ratio, place })));
    }
    let (name, points) = resolve_shape(spec, scene)?;
    Ok((name, points, None))
}

/// The goal of a letter, digit or file `spec`.
fn resolve_shape(spec: &str, scene: &Scene) -> anyhow::Result<(String, Vec<Point>)> {
    let drawn = |shape: Shape| {
        make(scene, &shape, Dims::default(), [0.0, 0.0], K).map(|(name, g, _)| (name, g.points))
    };
    let mut chars = spec.chars();
    if let (Some(c), None) = (chars.next(), chars.next()) {
        return drawn(Shape::Letter(c));
    }
    let path = Path::new(spec);
    match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => {
            let p = read_points(path).with_context(|| format!("--goal {spec}"))?;
            if p.len() < K {
                anyhow::bail!("--goal {spec}: {} points, need at least {K}", p.len());
            }
            Ok((spec.to_string(), farthest_points(&p, K)?))
        }
        Some("png") => drawn(Shape::Png(path.into())),
        Some("ply" | "obj") => drawn(Shape::Mesh(path.into())),
        _ => anyhow::bail!(
            "--goal {spec}: not a letter or digit (A–Z, 0–9), stamp:H1/H2, a goal .npy (from `clayform goal`), a silhouette .png or a mesh .ply/.obj"
        ),
    }
}

/// One grip of the run, as `metrics.json` lists it.
#[derive(Clone, Debug, serde::Serialize)]
struct GripRecord {
    grip: GripParams,
    emd: f64,
    cd: f64,
    dcd: f64,
    plan_seconds: f64,
    /// Seconds the robot (or simulator) took to execute it.
    robot_seconds: f64,
    predicted_loss: f64,
    rest_loss: f64,
    timing: Timing,
    /// A stamp goal's layers after the grip, on the simulator's particles.
    #[serde(skip_serializing_if = "serde_json::Value::is_null")]
    stamp: serde_json::Value,
}

/// Runs `clayform shape`.
pub fn run(args: ShapeArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let (text, path) = scenes::load_text(&args.scene).context("--scene")?;
    let spec = DatasetSpec::new(text.clone(), &path, args.seed, 1, None, true)?;
    let scene = spec.scene.clone();
    let cfg = OccGtConfig::from_toml(&text, &path)?;
    let (goal_name, goal, stamp) = resolve_goal(&args.goal, &scene)?;
    let variant = match args.planner.as_str() {
        "ours" => Variant::Ours,
        "robocraft" => Variant::Robocraft,
        other => anyhow::bail!("--planner {other}: expected ours or robocraft"),
    };
    let method = match (args.state.as_str(), variant) {
        ("pred", _) => "pred",
        ("oracle", _) => "oracle",
        ("gt", Variant::Robocraft) => "crop",
        ("gt", _) => "gt",
        (other, _) => anyhow::bail!("--state {other}: expected pred, gt or oracle"),
    };
    let random_init = match args.init.as_str() {
        "shape" => false,
        "random" => true,
        other => anyhow::bail!("--init {other}: expected shape or random"),
    };
    if args.plan_budget.is_nan() || args.plan_budget <= 0.0 {
        anyhow::bail!("--plan-budget {}: must be > 0 seconds", args.plan_budget);
    }
    let model_path = args.models.join(format!("dyn-{}.mpk", variant.name()));
    let base = super::device(device)?;
    let device = base.clone().autodiff();
    let mut model: Dynamics = file::load(&model_path, Some(variant), &device)
        .with_context(|| format!("the {} planner's model", args.planner))?
        .model;
    let occnet = if method == "pred" {
        let p = args.models.join("occnet.mpk");
        Some((
            clayform_perceive::file::load(&p, &base)
                .context("--state pred: the occupancy network")?
                .net,
            base.clone(),
        ))
    } else {
        None
    };
    // Only the grip is optimised: the network's weights need no gradients.
    model.net = burn::module::Module::no_grad(model.net);

    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    // Results of an earlier run must not vouch for this one until it finishes.
    for f in ["metrics.json", "report.html"] {
        let p = args.out.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| p.display().to_string())?;
        }
    }
    let mut world = match args.robot.as_str() {
        "sim" => World::Sim(Box::new(SimWorld::new(
            Simulator::new(scene.clone()),
            spec.renderer()?,
            args.seed,
        ))),
        "ros" => {
            if method == "oracle" {
                // Refused before connecting to the robot (observe would refuse it too, later).
                anyhow::bail!(ORACLE_NEEDS_SIM);
            }
            let rig = Rig::load(&args.rig).context("--rig")?;
            let master = args
                .ros_master
                .clone()
                .or_else(|| std::env::var("ROS_MASTER_URI").ok())
                .unwrap_or_else(|| "http://127.0.0.1:11311".into());
            let geometry = FingerGeometry {
                radius: scene.fingers.radius,
                length: scene.fingers.length,
            };
            World::Ros(Box::new(RosRig::connect(&master, rig, geometry)?))
        }
        other => anyhow::bail!("--robot {other}: expected sim or ros"),
    };
    let eval_dcd = DcdParams {
        alpha: scaled_alpha(&scene, 500.0),
        lambda: 0.5,
    };
    let plan_dcd = DcdParams {
        alpha: scaled_alpha(&scene, 20.0),
        lambda: 0.1,
    };
    let fm = FingerModel::new(
        scene.fingers.radius,
        scene.fingers.length,
        scene.grip.closing_frames,
        scene.grip.opening_frames,
        &model.config,
    );
    write_points_f32(&args.out.join("goal.npy"), &goal)?;
    let ctx = Loop {
        args: &args,
        scene: &scene,
        cfg: &cfg,
        goal: &goal,
        model: &model,
        variant,
        method,
        random_init,
        eval_dcd,
        plan_dcd,
        fingers: fm,
        min_gap: spec.generate.min_gap,
        device: &device,
        occnet: occnet.as_ref().map(|(n, d)| (n, d)),
        stamp: stamp.as_ref(),
    };
    // The layers of a stamp goal, measured on the simulator's particles (a real rig: on the
    // observed state, after the run only). An object that left the stamp's square is said so
    // in the file rather than losing the run's results.
    let layers = |points: &[Point]| stamp_layers(stamp.as_ref(), points, &scene);
    let initial_layers = world
        .particles()
        .map_or(serde_json::Value::Null, |p| layers(&p));
    let result = ctx.run(&mut world);
    // The gripper is left open however the run ended.
    let opened = world.robot().open();
    let run = match (result, opened) {
        (Ok(r), Ok(())) => r,
        (Ok(_), Err(e)) => return Err(e).context("opening the gripper at the end"),
        (Err(e), Ok(())) => return Err(e),
        (Err(e), Err(o)) => {
            anyhow::bail!("{e:#}; opening the gripper afterwards failed too: {o}")
        }
    };
    let (initial, last) = (run.initial, run.last);
    let scored_on = match world {
        World::Sim(_) => {
            write_points_f32(&args.out.join("final_particles_fps.npy"), &run.final_state)?;
            "the simulator's particles (FPS)"
        }
        World::Ros(_) => {
            write_points_f32(&args.out.join("final_observed.npy"), &run.final_state)?;
            "the observed state (RGB-D occupancy pipeline)"
        }
    };
    let final_layers = layers(&world.particles().unwrap_or_else(|| run.final_state.clone()));
    let mut metrics = json!({
        "goal": goal_name,
        "final_emd": last.emd.unwrap_or(f64::NAN),
        "final_cd": last.cd,
        "final_dcd": last.dcd,
        "initial": {"emd": initial.emd, "cd": initial.cd, "dcd": initial.dcd},
        "per_grip": run.records,
        "planner": args.planner,
        "state": args.state,
        "init": args.init,
        "robot": args.robot,
        "scored_on": scored_on,
        "seed": args.seed,
        "plan_budget": args.plan_budget,
        "dcd_alpha": eval_dcd.alpha,
        "dcd_lambda": eval_dcd.lambda,
        "stopped": run.stop_reason,
        "observation_noise": run.noise,
        "seconds": run.seconds,
    });
    if stamp.is_some() {
        metrics["stamp"] = json!({"initial": initial_layers, "final": final_layers});
    }
    write_report(&args.out, &goal_name, &metrics, &run.pictures)?;
    let mpath = args.out.join("metrics.json");
    let tmp = mpath.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&metrics)?)
        .with_context(|| tmp.display().to_string())?;
    std::fs::rename(&tmp, &mpath).with_context(|| mpath.display().to_string())?;
    let planning = match run.records.len() {
        0 => "no grip made".to_string(),
        n => format!(
            "planning {:.1} s a grip",
            run.records.iter().map(|r| r.plan_seconds).sum::<f64>() / n as f64
        ),
    };
    eprintln!(
        "shape {goal_name}: {} grips ({}); CD {:.2} → {:.2} mm, EMD {:.2} → {:.2} mm; {planning}; wrote {} and {}",
        run.records.len(),
        run.stop_reason,
        initial.cd * 1e3,
        last.cd * 1e3,
        initial.emd.unwrap_or(f64::NAN) * 1e3,
        last.emd.unwrap_or(f64::NAN) * 1e3,
        mpath.display(),
        args.out.join("report.html").display()
    );
    if let Some(f) = metrics.get("stamp").map(|s| &s["final"]) {
        eprintln!(
            "stamp layers: H1 {:.1} mm, H2 {:.1} mm, H1/H2 {} (goal {})",
            f["h1"].as_f64().unwrap_or(f64::NAN) * 1e3,
            f["h2"].as_f64().unwrap_or(f64::NAN) * 1e3,
            f["ratio"]
                .as_f64()
                .map_or("— (no upper layer)".to_string(), |r| format!("{r:.2}")),
            f["goal_ratio"]
        );
    }
    println!("{}", serde_json::to_string(&metrics)?);
    Ok(())
}

/// Observations of the object before the first grip that measure the observation's noise.
const NOISE_VIEWS: usize = 5;

/// What a run needs besides the world.
struct Loop<'a> {
    args: &'a ShapeArgs,
    scene: &'a Scene,
    cfg: &'a OccGtConfig,
    goal: &'a [Point],
    model: &'a Dynamics,
    variant: Variant,
    method: &'a str,
    random_init: bool,
    eval_dcd: DcdParams,
    plan_dcd: DcdParams,
    fingers: FingerModel,
    min_gap: f64,
    device: &'a Device,
    /// The occupancy network of `--state pred`.
    occnet: Option<(&'a clayform_perceive::OccNet, &'a Device)>,
    /// A stamp goal's layout (its layers are measured after every grip).
    stamp: Option<&'a StampLayout>,
}

/// What a run did.
struct Run {
    records: Vec<GripRecord>,
    /// (top camera, state panels) before every grip and at the end.
    pictures: Vec<(String, String)>,
    /// The observation's noise in the planner's loss (standard deviation).
    noise: f64,
    initial: SetDistances,
    /// The scores after the last grip (the initial ones if none was made).
    last: SetDistances,
    /// The state they are of.
    final_state: Vec<Point>,
    stop_reason: String,
    seconds: f64,
}

impl Loop<'_> {
    /// The points a run is scored on: the simulator's particles (FPS) where there is one, else
    /// the object as the RGB-D pipeline sees it in `capture` — and then, when the planner sees
    /// the object the same way, that observation too, so that the next plan does not run the
    /// pipeline on the same capture again.
    fn scored(
        &self,
        world: &World,
        capture: &Capture,
    ) -> anyhow::Result<(Vec<Point>, Option<Observation>)> {
        match world.particles() {
            Some(p) => Ok((farthest_points(&p, K)?, None)),
            None => {
                let reuse = self.method == "gt";
                let voxels = reuse && self.variant.uses_cnn();
                let obs = world.observe(capture, "gt", voxels, self.cfg, None)?;
                Ok((obs.state.clone(), reuse.then_some(obs)))
            }
        }
    }

    /// What the planner sees of the object in `capture` (`--state`'s method, with the CNN's
    /// voxels where the model has one).
    fn observe(&self, world: &World, capture: &Capture) -> anyhow::Result<Observation> {
        world.observe(
            capture,
            self.method,
            self.variant.uses_cnn(),
            self.cfg,
            self.occnet,
        )
    }

    /// The noise of the observed state in the planner's loss: its standard deviation over
    /// NOISE_VIEWS observations of the object before the first grip (each capture draws
    /// fresh camera noise; the first observation is kept in `seen` for the first plan).
    /// Zero for `--state oracle`, whose state has none.
    fn observation_noise(
        &self,
        world: &mut World,
        capture: &Capture,
        seen: &mut Option<Observation>,
    ) -> anyhow::Result<f64> {
        if self.method == "oracle" {
            return Ok(0.0);
        }
        let first = match seen.take() {
            Some(o) => o,
            None => self.observe(world, capture)?,
        };
        let loss = |o: &Observation| {
            goal_loss(
                &o.state,
                self.goal,
                self.plan_dcd,
                LossWeights::PAPER,
                self.device,
            )
        };
        let mut losses = vec![loss(&first)?];
        for _ in 1..NOISE_VIEWS {
            let again = world
                .cameras()
                .capture()
                .context("observing the object again (the observation's noise)")?;
            losses.push(loss(&self.observe(world, &again)?)?);
        }
        *seen = Some(first);
        // The sample standard deviation (n − 1): a few observations of an unknown mean.
        let n = losses.len() as f64;
        let (_, population) = clayform_geom::math::mean_std(&losses);
        Ok(population * (n / (n - 1.0)).sqrt())
    }

    /// Observe → plan → grip → re-observe until the grips are spent or a grip no longer helps.
    fn run(&self, world: &mut World) -> anyhow::Result<Run> {
        let args = self.args;
        let (scene, goal, model, variant, device) =
            (self.scene, self.goal, self.model, self.variant, self.device);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
        let out = &args.out;
        let mut capture = world.cameras().capture().context("observing the object")?;
        let (mut state, mut seen) = self.scored(world, &capture)?;
        let noise = self.observation_noise(world, &capture, &mut seen)?;
        // A change of the observed loss is read as a grip's only past twice the noise of a
        // difference of two observations.
        let tolerance = 2.0 * std::f64::consts::SQRT_2 * noise;
        let initial = distances(&state, goal, self.eval_dcd)?;
        let mut last = initial;
        let mut records: Vec<GripRecord> = Vec::new();
        let mut pictures: Vec<(String, String)> = Vec::new();
        let mut stop_reason = format!("{} grips done", args.grips);
        let mut executed: Vec<serde_json::Value> = Vec::new();
        let pb = progress::bar(args.grips as u64, "shape");
        let t_run = Instant::now();
        for k in 0..args.grips {
            pb.set_message(format!("grip {}: observing", k + 1));
            let obs = match seen.take() {
                Some(o) => o,
                None => self.observe(world, &capture)?,
            };
            let top = format!("grip{k}_before_top.png");
            write_rgb(&out.join(&top), &obs.top)?;
            let panels = format!("grip{k}_before_state.png");
            write_state_panels(&out.join(&panels), &obs.state, goal)?;
            pictures.push((top, panels));
            pb.set_message(format!("grip {}: planning", k + 1));
            let t0 = Instant::now();
            let spec_grid = GridSpec::occupancy();
            let features = match &obs.voxels {
                Some(v) => model.voxel_features(v, &obs.state, &spec_grid, device)?,
                None => None,
            };
            let b = bounds(scene, &obs.state, self.min_gap);
            let state_pts = obs.state.clone();
            let sw_scene = scene.clone();
            let start_width = move |p: &GripParams| {
                Grip {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                    rz: p[3],
                    l: p[4],
                }
                .start_width(&sw_scene, &state_pts)
            };
            let problem = Problem {
                model,
                state: &obs.state,
                features,
                goal,
                fingers: self.fingers,
                start_width: &start_width,
                bounds: b,
                dcd: self.plan_dcd,
                weights: LossWeights::PAPER,
                device,
            };
            // A grip no longer helps when the last one moved the observed state away from the
            // goal (by the planner's own loss, past the observation's noise): the model's
            // predictions do not hold there, and grips planned on them drift further
            // (docs/RESULTS.md, "Closed-loop shaping"). The planners reuse the loss (their
            // objective's scale and what a grip must beat).
            let observed = problem.rest_loss()?;
            if let Some(before) = records.last().map(|r| r.rest_loss)
                && observed > before + tolerance
                && k >= args.min_grips
            {
                stop_reason = format!(
                    "grip {k} moved the observed state away from the goal (loss {before:.5} → {observed:.5}, noise {noise:.5})"
                );
                break;
            }

            let planned = match variant {
                Variant::Robocraft => robocraft_plan(&problem, observed, &b, args, t0, &mut rng)?,
                _ => {
                    let s = starts(
                        &scene.fingers,
                        &obs.state,
                        goal,
                        &b,
                        args.starts,
                        self.random_init,
                        &mut rng,
                    )?;
                    plan(
                        &problem,
                        observed,
                        &s,
                        PlanOptions {
                            iterations: args.iterations,
                            // The budget covers the whole plan: the voxel features and the
                            // starts already took some of it.
                            budget: (args.plan_budget - t0.elapsed().as_secs_f64()).max(0.0),
                        },
                    )?
                }
            };
            let plan_seconds = t0.elapsed().as_secs_f64();
            // A grip is made only if the model says it helps, the first one too (unless
            // --min-grips asks for it): a grip the model expects to move the object away from
            // the goal cannot be taken back. The loss it improves on is of the observed state,
            // known only to the observation's noise: a plan within that of it is made (the
            // initialization's judgement stands where the model cannot tell), and the rules
            // above stop the run if the grip did hurt.
            let helps = planned.loss.is_finite() && planned.loss < planned.rest_loss + noise;
            if !helps && k >= args.min_grips {
                stop_reason = format!(
                    "grip {}: the best plan ({:.5}) does not improve on not gripping ({:.5})",
                    k + 1,
                    planned.loss,
                    planned.rest_loss
                );
                break;
            }
            pb.set_message(format!("grip {}: executing", k + 1));
            // The start width is the simulator's (from its particles) or, on a real rig, the
            // planner's estimate from the observed state.
            let width_points = world.particles().unwrap_or_else(|| obs.state.clone());
            let grip = executable(scene, &width_points, &obs.state, b.clamp(planned.grip), k)?;
            let done = world
                .robot()
                .execute(&grip, k)
                .with_context(|| format!("executing grip {}", k + 1))?;
            capture = world
                .cameras()
                .capture()
                .with_context(|| format!("observing the object after grip {}", k + 1))?;
            (state, seen) = self.scored(world, &capture)?;
            let d = distances(&state, goal, self.eval_dcd)?;
            last = d;
            executed.push(json!({
                "grip": grip.to_array(),
                "seconds": done.seconds,
                "fingers": done.fingers,
            }));
            records.push(GripRecord {
                grip: grip.to_array(),
                emd: d.emd.unwrap_or(f64::NAN),
                cd: d.cd,
                dcd: d.dcd,
                plan_seconds,
                robot_seconds: done.seconds,
                predicted_loss: planned.loss,
                rest_loss: planned.rest_loss,
                timing: planned.timing,
                // Only a stamp goal has layers: the particles are not copied for another.
                stamp: self
                    .stamp
                    .and_then(|_| world.particles())
                    .map_or(serde_json::Value::Null, |p| {
                        stamp_layers(self.stamp, &p, scene)
                    }),
            });
            pb.inc(1);
        }
        pb.finish_and_clear();
        let seconds = t_run.elapsed().as_secs_f64();
        let p = out.join("executed.json");
        std::fs::write(&p, serde_json::to_string_pretty(&executed)?)
            .with_context(|| p.display().to_string())?;
        let top = "final_top.png".to_string();
        write_rgb(&out.join(&top), &top_camera(&capture)?.rgb)?;
        let panels = "final_state.png".to_string();
        write_state_panels(&out.join(&panels), &state, goal)?;
        pictures.push((top, panels));
        Ok(Run {
            records,
            pictures,
            noise,
            initial,
            last,
            final_state: state,
            stop_reason,
            seconds,
        })
    }
}

/// RoboCraft's planner: sampling and CEM over the whole box, then a gradient refinement of the
/// best sample, in the same budget.
fn robocraft_plan(
    problem: &Problem<'_>,
    rest_loss: f64,
    b: &Bounds,
    args: &ShapeArgs,
    t0: Instant,
    rng: &mut impl Rng,
) -> anyhow::Result<clayform_plan::mpc::Plan> {
    let mut timing = Timing::default();
    let end = t0 + std::time::Duration::from_secs_f64(args.plan_budget);
    let mean = [
        0.5 * (b.lo[0] + b.hi[0]),
        0.5 * (b.lo[1] + b.hi[1]),
        0.5 * (b.lo[2] + b.hi[2]),
        std::f64::consts::FRAC_PI_2,
        0.5 * (b.lo[4] + b.hi[4]),
    ];
    let spread = [
        0.35 * (b.hi[0] - b.lo[0]),
        0.35 * (b.hi[1] - b.lo[1]),
        0.35 * (b.hi[2] - b.lo[2]),
        1.0,
        0.35 * (b.hi[4] - b.lo[4]),
    ];
    let search = Cem {
        mean,
        spread,
        samples: 16,
        elite: 4,
        rounds: 2,
    };
    let (best, _) = cem(problem, search, end, rng, &mut timing)?;
    let r = refine(problem, &best, rest_loss, args.iterations, end)?;
    timing.add(&r.timing);
    timing.close(t0);
    Ok(clayform_plan::mpc::Plan {
        grip: r.grip,
        loss: r.loss,
        rest_loss,
        starts: 1,
        timing,
    })
}

//! `clayform shape`: the closed loop of the paper's Sec. III-D (`clayform-loop`) on the
//! simulator (`--robot sim`: scores against the goal come from its particles, whatever the
//! planner saw) or a real rig over ROS 1 (`--robot ros`, docs/ROS.md: scores are of the
//! observed state). This module turns the arguments into a [`ShapeLoop`] and writes the
//! run's files.

use anyhow::Context;
use clayform_data::DatasetSpec;
use clayform_dynamics::{Dynamics, file};
use clayform_geom::StateMethod;
use clayform_geom::io::npy::write_points_f32;
use clayform_loop::observe::{ORACLE_NEEDS_SIM, observer};
use clayform_loop::scores::gap_closed;
use clayform_loop::{LoopConfig, LoopGoal, Observer, Phase, Planner, ShapeLoop, World};
use clayform_occgt::OccGtConfig;
use clayform_robot::rig::Rig;
use clayform_robot::ros::{FingerGeometry, RosRig};
use clayform_robot::sim::SimWorld;
use clayform_sim::Simulator;
use serde_json::json;

use crate::args::{DeviceChoice, RobotKind, ShapeArgs};
use crate::record::Recorder;
use crate::{progress, scenes};

pub mod report;

use report::{write_pictures, write_report};

/// The state method `--state` names, or the planner's own: the occupancy pipeline's for
/// `ours` and `replay`, RoboCraft's crop for `robocraft`, the particles for `sim`.
fn state_method(state: Option<StateMethod>, planner: Planner) -> StateMethod {
    state.unwrap_or(match planner {
        Planner::Ours | Planner::Replay => StateMethod::OccGt,
        Planner::Robocraft => StateMethod::Crop,
        // It plans on the truth; what it observes is for the report only.
        Planner::Sim => StateMethod::Oracle,
    })
}

/// Runs `clayform shape`: the run's files, and `metrics.json` as one line on stdout.
pub fn run(args: ShapeArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let recorder = match &args.record {
        Some(p) => Some(crate::record::create(p, "clayform shape")?),
        None => None,
    };
    let metrics = execute(&args, device, recorder.as_ref().map(|r| (r, "")))?;
    if let Some(r) = recorder {
        eprintln!(
            "shape: recorded {} (open it with `rerun`)",
            r.finish()
                .map_err(|e| anyhow::anyhow!("--record {e}"))?
                .display()
        );
    }
    println!("{}", serde_json::to_string(&metrics)?);
    Ok(())
}

/// A `clayform shape` run: writes its files into `args.out` (and, where given, the run into
/// the recorder, under its prefix) and returns `metrics.json`.
pub fn execute(
    args: &ShapeArgs,
    device: DeviceChoice,
    recorder: Option<(&Recorder, &str)>,
) -> anyhow::Result<serde_json::Value> {
    let (text, path) = scenes::load_text(&args.scene).context("--scene")?;
    let spec = DatasetSpec::new(text.clone(), &path, args.seed, 1, None, true)?;
    let scene = spec.scene.clone();
    let cfg = OccGtConfig::from_toml(&text, &path)?;
    let goal = LoopGoal::resolve(&args.goal, &scene, spec.render.render.surface_cell)?;
    let method = state_method(args.state, args.planner);
    let config = LoopConfig {
        grips: args.grips,
        min_grips: args.min_grips,
        planner: args.planner,
        init: args.init,
        seed: args.seed,
        plan_budget: args.plan_budget,
        starts: args.starts,
        iterations: args.iterations,
        horizon: args.horizon,
        loss: args.loss,
        polish: args.polish,
        nodes: args.nodes,
        draws: args.draws,
        imprints: args.imprints,
        generate: spec.generate.clone(),
    };
    config.check()?;
    let variant = args.planner.variant();
    let model_path = args.models.join(format!("dyn-{}.mpk", variant.name()));
    let base = super::device(device)?;
    let device = base.clone().autodiff();
    let mut model: Dynamics = file::load(&model_path, Some(variant), &device)
        .with_context(|| format!("the {} planner's model", args.planner.name()))?
        .model;
    // Only the grip is optimised: the network's weights need no gradients.
    model.net = burn::module::Module::no_grad(model.net);
    let occnet = if method == StateMethod::OccPred {
        let p = args.models.join("occnet.mpk");
        Some(
            clayform_perceive::file::load(&p, &base)
                .context("--state pred: the occupancy network")?
                .net,
        )
    } else {
        None
    };
    let observer = observer(method, &cfg, occnet.as_ref().map(|n| (n, base.clone())))?;

    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    // Results of an earlier run must not vouch for this one until it finishes.
    for f in ["metrics.json", "report.html"] {
        let p = args.out.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| p.display().to_string())?;
        }
    }
    let shape = ShapeLoop::new(config, &scene, &goal, &model, &device, &cfg);
    match args.robot {
        RobotKind::Sim => {
            let mut world =
                SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, args.seed);
            drive(&shape, &mut world, observer.as_ref(), args, recorder)
        }
        RobotKind::Ros => {
            if method == StateMethod::Oracle {
                // Refused before connecting to the robot (the observer would refuse it later).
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
            let mut world = RosRig::connect(&master, rig, geometry)?;
            drive(&shape, &mut world, observer.as_ref(), args, recorder)
        }
    }
}

/// Runs the loop on `world`, writes the run's files and returns `metrics.json`.
fn drive<W: World>(
    shape: &ShapeLoop<'_>,
    world: &mut W,
    observer: &dyn Observer,
    args: &ShapeArgs,
    recorder: Option<(&Recorder, &str)>,
) -> anyhow::Result<serde_json::Value> {
    let (scene, goal) = (shape.scene, shape.goal);
    write_points_f32(&args.out.join("goal.npy"), &goal.points)?;
    // The layers of a stamp goal, measured on the simulator's particles (a real rig: on the
    // observed state, after the run only).
    let initial_layers = world
        .particles()
        .map_or(serde_json::Value::Null, |p| goal.layers(&p, scene));
    let pb = progress::bar(shape.config.grips as u64, "shape");
    let run = shape.run(world, observer, &mut |phase| match phase {
        Phase::Observing(k) => pb.set_message(format!("grip {}: observing", k + 1)),
        Phase::Planning(k) => pb.set_message(format!("grip {}: planning", k + 1)),
        Phase::Executing(k) => pb.set_message(format!("grip {}: executing", k + 1)),
        Phase::Done(_) => pb.inc(1),
    });
    pb.finish_and_clear();
    let run = run?;
    let pictures = write_pictures(&args.out, &run, goal.occupancy.as_deref())?;
    let executed: Vec<serde_json::Value> = run
        .executed
        .iter()
        .map(|(grip, done)| {
            json!({"grip": grip.to_array(), "seconds": done.seconds, "fingers": done.fingers})
        })
        .collect();
    let p = args.out.join("executed.json");
    std::fs::write(&p, serde_json::to_string_pretty(&executed)?)
        .with_context(|| p.display().to_string())?;
    let (initial, last) = (run.initial, run.last);
    let (robot, scored_on) = match world.simulator() {
        Some(w) => {
            write_points_f32(&args.out.join("final_particles_fps.npy"), &run.final_state)?;
            write_points_f32(&args.out.join("final_particles.npy"), &w.sim.particles())?;
            ("sim", "the simulator's particles (FPS)")
        }
        None => {
            write_points_f32(&args.out.join("final_observed.npy"), &run.final_state)?;
            ("ros", "the observed state (RGB-D occupancy pipeline)")
        }
    };
    let final_layers = goal.layers(
        &world.particles().unwrap_or_else(|| run.final_state.clone()),
        scene,
    );
    let config = &shape.config;
    let mut metrics = json!({
        "goal": goal.name,
        "final_emd": last.emd.unwrap_or(f64::NAN),
        "final_cd": last.cd,
        "final_dcd": last.dcd,
        "initial": {"emd": initial.emd, "cd": initial.cd, "dcd": initial.dcd},
        "per_grip": run.records,
        "planner": config.planner.name(),
        "state": observer.method().name(),
        "init": config.init.name(),
        "robot": robot,
        "scored_on": scored_on,
        "seed": config.seed,
        "plan_budget": config.plan_budget,
        "horizon": config.horizon,
        "loss": config.loss.name(),
        "polish": config.polish,
        "nodes": config.nodes,
        "draws": config.draws,
        "imprints": config.imprints,
        "dcd_alpha": shape.eval_dcd.alpha,
        "dcd_lambda": shape.eval_dcd.lambda,
        "stopped": run.stop_reason,
        "observation_noise": run.noise,
        "seconds": run.seconds,
    });
    if goal.stamp.is_some() {
        metrics["stamp"] = json!({"initial": initial_layers, "final": final_layers});
    }
    if let (Some(i), Some(f)) = (run.initial_scores, run.last_scores) {
        // On the simulator's particles in simulation, on the observed occupancy on a rig.
        metrics["scores"] = json!({"initial": i, "final": f, "scored_on": match robot {
            "sim" => "the simulator's particles (occupancy)",
            _ => "the observed occupancy (RGB-D pipeline)",
        }});
        // A reachable goal's top score is 1.
        if goal.grips.is_some() {
            metrics["gap_closed"] = json!(gap_closed(i.iou_2mm, f.iou_2mm));
        }
    }
    write_report(&args.out, &goal.name, &metrics, &pictures)?;
    if let Some((r, prefix)) = recorder {
        crate::record::log_run(r, prefix, &run, goal, scene, &metrics)?;
    }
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
    if let (Some(i), Some(f)) = (run.initial_scores, run.last_scores) {
        eprintln!(
            "occupancy IoU {:.3} → {:.3} (4 mm {:.3} → {:.3}), top view {:.3} → {:.3}, heightmap error {:.2} → {:.2} mm{}",
            i.iou_2mm,
            f.iou_2mm,
            i.iou_4mm,
            f.iou_4mm,
            i.silhouette_iou,
            f.silhouette_iou,
            i.height_mae_mm,
            f.height_mae_mm,
            metrics["gap_closed"]
                .as_f64()
                .map_or(String::new(), |g| format!("; gap closed {g:.2}"))
        );
    }
    eprintln!(
        "shape {}: {} grips ({}); CD {:.2} → {:.2} mm, EMD {:.2} → {:.2} mm; {planning}; wrote {} and {}",
        goal.name,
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
    Ok(metrics)
}

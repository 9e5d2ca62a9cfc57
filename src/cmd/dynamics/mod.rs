//! `clayform train dynamics` and `clayform eval dynamics`: training with checkpoints, and the
//! table of Tables II–III, on the step sequences `dataset` reads.

mod dataset;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Instant;

use clayform_data::layout::*;
use clayform_dynamics::file::{self, DatasetUse, DynamicsTraining, TrainingRecord};
use clayform_dynamics::states::{ADVECT_NEIGHBOURS, advect};
use clayform_dynamics::train::{
    Evaluation, adam, evaluate, evaluate_predictions, evaluate_static, fit, gap_closed, resume,
};
use clayform_dynamics::{Dynamics, DynamicsConfig, GripSequence, Variant};
use clayform_geom::io::npy::read_points;
use clayform_geom::metrics::DcdParams;
use clayform_geom::{GridSpec, Point};
use clayform_nn::training::{command_line, loss_png_path};
use rayon::prelude::*;

use crate::args::{self, DeviceChoice, EvalDynamicsArgs, Schedule, TrainDynamicsArgs};
use crate::preview::{Panel, write_panels};
use crate::progress;
use dataset::{Dataset, Targets, TrainingSet, open, open_training_sets, sequences};

/// A preset's sizes.
struct Preset {
    width: usize,
    epochs: usize,
    learning_rate: f64,
    horizon: usize,
    schedule: Schedule,
    gnn_warmup: usize,
    node_loss: f64,
}

fn preset(name: args::Preset) -> Preset {
    match name {
        // The paper's: RoboCraft's width and 24 epochs (Sec. V-B) — its epochs pass over every
        // step of every grip, eight five-frame steps a grip here, and an epoch here is one
        // step of each grip, so 24 of the paper's are 192 of these (24 would end on the
        // plateau the cpu preset's note below describes).
        args::Preset::Gpu => Preset {
            width: 150,
            epochs: 192,
            learning_rate: 1e-3,
            horizon: 1,
            schedule: Schedule::Cosine,
            gnn_warmup: 0,
            node_loss: 0.0,
        },
        // Two cores: a narrower network (the rollout step then fits the 5 ms budget). Both
        // train one step at a time: whole-grip unrolls (`--horizon 8`) cost eight times as
        // much and scored no better (docs/HISTORY.md). An epoch is one sample of every
        // training grip, and the loss sits on a plateau for the first ~60 epochs: 30 epochs
        // at a constant rate (the earlier preset) and 80 down a cosine never left it; 150
        // did (no-cnn's loss −33 %, held-out whole-grip EMD 4.98 → 4.77 mm). The CNN is nine
        // tenths of a CNN variant's step (≈ 25 s an epoch against 2.5): 150 epochs of the
        // whole model take ≈ 65 min, so the propagation network first trains alone for 100
        // epochs (the CNN's features at zero) and the whole model the last 50, down the same
        // cosine: ≈ 25 min.
        args::Preset::Cpu => Preset {
            width: 64,
            epochs: 150,
            learning_rate: 1e-3,
            horizon: 1,
            schedule: Schedule::Cosine,
            gnn_warmup: 100,
            node_loss: 0.0,
        },
    }
}

/// `clayform train dynamics`.
pub fn train(args: TrainDynamicsArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let variant = args.variant;
    let sets = open_training_sets(&args.data, args.holdout)?;
    let uses: Vec<DatasetUse> = sets.iter().map(TrainingSet::used).collect();
    let ds = &sets[0].ds;
    let (train_eps, held) = (&sets[0].train, &sets[0].held);
    let p = preset(args.preset);
    let epochs = args.epochs.unwrap_or(p.epochs);
    let dcd = DcdParams {
        alpha: args
            .alpha
            .unwrap_or_else(|| ds.scene.scaled_dcd_alpha(20.0)),
        lambda: args.lambda,
    };
    let device = super::device(device)?.autodiff();
    let (model, optim, mut record) = if args.resume {
        resume(&args.out, variant, &uses, &device)?
    } else {
        device.seed(args.seed);
        // Fine-tuning keeps the model's configuration and what it had seen.
        let init = match &args.init {
            Some(f) => {
                let l = file::load(f, Some(variant), &device)?;
                if l.model.config.finger_capsule != ds.scene.fingers.radius {
                    anyhow::bail!(
                        "--init {}: trained with {} m fingers, the data has {} m",
                        f.display(),
                        l.model.config.finger_capsule,
                        ds.scene.fingers.radius
                    );
                }
                Some((f.display().to_string(), l))
            }
            None => None,
        };
        let mut more_data = uses[1..].to_vec();
        if let Some((_, l)) = &init {
            more_data.extend(l.training.datasets());
        }
        let record = TrainingRecord {
            // The program's own name, not the path it was started from.
            command: command_line(),
            dataset: uses[0].dataset.clone(),
            dataset_sha256: uses[0].dataset_sha256.clone(),
            train_episodes: train_eps.clone(),
            epochs,
            epochs_done: 0,
            learning_rate: args.learning_rate.unwrap_or(p.learning_rate),
            seed: args.seed,
            loss_history: Vec::new(),
            seconds: 0.0,
            more_data,
            init: init.as_ref().map(|(f, _)| f.clone()),
            model: DynamicsTraining {
                preset: args.preset.name().to_string(),
                horizon: args.horizon.unwrap_or(p.horizon),
                batch: args.batch.unwrap_or(1),
                dcd_alpha: dcd.alpha,
                dcd_lambda: dcd.lambda,
                node_loss: args.node_loss.unwrap_or(p.node_loss),
                // A simulated dataset has the particles to follow the material by.
                targets: if ds.frame_dir(train_eps[0], 0).join(PARTICLES).is_file() {
                    Targets::Material
                } else {
                    Targets::Observed
                }
                .name()
                .to_string(),
                augment: true,
                schedule: args.schedule.unwrap_or(p.schedule).name().to_string(),
                gnn_warmup: match (variant.uses_cnn(), &init) {
                    (false, _) => 0,
                    // A trained model's propagation network needs no warm-up.
                    (true, Some(_)) => args.gnn_warmup.unwrap_or(0),
                    (true, None) => args.gnn_warmup.unwrap_or(p.gnn_warmup),
                },
            },
        };
        let model = match init {
            Some((_, l)) => l.model,
            None => Dynamics::new(
                DynamicsConfig {
                    finger_capsule: ds.scene.fingers.radius,
                    ..DynamicsConfig::new(variant, p.width)
                },
                &device,
            ),
        };
        (model, adam(), record)
    };
    record.epochs = epochs;
    let targets = match record.model.targets.as_str() {
        "material" => Targets::Material,
        _ => Targets::Observed,
    };
    let mut seqs = Vec::new();
    for set in &sets {
        seqs.extend(sequences(
            &set.ds,
            &set.train,
            variant.state_method(),
            targets,
            variant.uses_cnn().then_some(record.model.horizon),
            false,
            &model.config,
        )?);
    }
    eprintln!(
        "train dynamics: {variant} on {} ({} training episodes, {} held out; {} grips), {} states, {} targets, width {}, {} epochs ({} of GNN warm-up), horizon {}, α {:.0} λ {}, correspondence weight {}",
        uses.iter()
            .map(|u| u.dataset.as_str())
            .collect::<Vec<_>>()
            .join(" + "),
        sets.iter().map(|s| s.train.len()).sum::<usize>(),
        sets.iter().map(|s| s.held.len()).sum::<usize>(),
        seqs.len(),
        variant.state_method().name(),
        targets.name(),
        model.config.width,
        epochs,
        record.model.gnn_warmup.min(epochs),
        record.model.horizon,
        record.model.dcd_alpha,
        record.model.dcd_lambda,
        record.model.node_loss
    );
    let png = loss_png_path(&args.out);
    fit(
        model,
        optim,
        &mut record,
        &seqs,
        &GridSpec::occupancy(),
        &args.out,
        &device,
        &mut progress::Epochs::new(5),
    )?;
    eprintln!(
        "trained {variant}: {} epochs in {:.0} s, final loss {:.5}; wrote {} and {}",
        record.epochs_done,
        record.seconds,
        record.loss_history.last().copied().unwrap_or(f64::NAN),
        args.out.display(),
        png.display()
    );
    println!(
        "{}",
        serde_json::json!({"variant": variant.name(), "out": args.out, "epochs": record.epochs_done,
            "seconds": record.seconds, "loss": record.loss_history, "train_episodes": train_eps,
            "held_out": held, "loss_png": png})
    );
    Ok(())
}

/// `clayform eval dynamics`.
pub fn eval(args: EvalDynamicsArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let ds = open(&args.data)?;
    let device = super::device(device)?;
    let mut models = Vec::new();
    for v in Variant::ALL {
        let p = args.models.join(format!("dyn-{v}.mpk"));
        if p.is_file() {
            models.push((v, file::load(&p, Some(v), &device)?));
        }
    }
    if models.is_empty() {
        anyhow::bail!(
            "{}: no model files (dyn-VARIANT.mpk, VARIANT one of {})",
            args.models.display(),
            Variant::ALL.map(|v| v.name()).join(", ")
        );
    }
    // Score on what no model saw: the episodes outside every training set of this dataset.
    let trained: BTreeSet<usize> = models
        .iter()
        .flat_map(|(_, l)| l.training.trained_on(&ds.sha256))
        .collect();
    let held: Vec<usize> = ds
        .episodes
        .iter()
        .copied()
        .filter(|e| !trained.contains(e))
        .collect();
    if held.is_empty() {
        anyhow::bail!(
            "{}: every episode was trained on; nothing held out to score",
            ds.dir.display()
        );
    }
    let dcd = DcdParams {
        alpha: args
            .alpha
            .unwrap_or_else(|| ds.scene.scaled_dcd_alpha(500.0)),
        lambda: args.lambda,
    };
    let spec = GridSpec::occupancy();
    let t0 = Instant::now();
    let mut rows: BTreeMap<&str, Evaluation> = BTreeMap::new();
    let mut order = Vec::new();
    // No motion, from each state representation in use: what the models must beat; and the
    // particles' own motion from the same states, what a perfect model would score (and, node
    // for node, the rollouts' targets). Rows of (name, states, what moves them).
    let mut references: Vec<(String, &str, &str, Evaluation)> = Vec::new();
    let mut targets: BTreeMap<&str, Vec<Vec<Point>>> = BTreeMap::new();
    let mut picture: Vec<(Variant, Vec<Point>, Vec<Point>)> = Vec::new();
    for (v, l) in &models {
        let m = &l.model;
        let seqs = sequences(
            &ds,
            &held,
            v.state_method(),
            Targets::Observed,
            // One step from every step: the CNN at every step.
            v.uses_cnn().then_some(1),
            true,
            &m.config,
        )?;
        let method = v.state_method().name();
        if !targets.contains_key(method) {
            let (moved, e) = material_motion(&ds, &seqs, dcd)?;
            let s = evaluate_static(&seqs, dcd, Some(&moved))?;
            references.push((format!("static-{method}"), method, "no motion", s));
            references.push((
                format!("material-{method}"),
                method,
                "the particles' motion",
                e,
            ));
            targets.insert(method, moved);
        }
        let pb = progress::bar(seqs.len() as u64, &format!("eval {v}"));
        let e = evaluate(
            m,
            &seqs,
            dcd,
            &spec,
            &device,
            Some(&targets[method]),
            || pb.inc(1),
        )?;
        pb.finish_and_clear();
        let preds = m.rollout_grip(&seqs[0], &spec, &device)?;
        picture.push((
            *v,
            seqs[0].truth.last().cloned().unwrap_or_default(),
            clayform_nn::losses::to_points(preds.last().expect("a grip has steps"))?,
        ));
        rows.insert(v.name(), e);
        order.push(*v);
    }
    // The share of the gap from no motion to the particles' motion that each rollout closes,
    // from the variant's own states.
    let reference = |prefix: &str, method: &str| {
        references
            .iter()
            .find(|(n, ..)| *n == format!("{prefix}-{method}"))
            .map(|(.., e)| e.rollout)
            .expect("references of every method in use")
    };
    let gaps = |v: &Variant| -> [Option<f64>; 3] {
        let e = rows[v.name()].rollout;
        let (s, p) = (
            reference("static", v.state_method().name()),
            reference("material", v.state_method().name()),
        );
        [
            gap_closed(s.emd.mean, e.emd.mean, p.emd.mean),
            gap_closed(s.dcd.mean, e.dcd.mean, p.dcd.mean),
            gap_closed(s.cd.mean, e.cd.mean, p.cd.mean),
        ]
    };
    let png = ds.dir.join("eval_dynamics.png");
    write_picture(&png, &picture)?;
    let count = rows.values().next().map_or(0, |e| e.one_step_count);
    let rollouts = rows.values().next().map_or(0, |e| e.rollouts);
    if args.json {
        let stat =
            |s: clayform_dynamics::train::Stat| serde_json::json!({"mean": s.mean, "std": s.std});
        let scored = |e: &Evaluation| {
            serde_json::json!({
                "emd": stat(e.one_step.emd), "dcd": stat(e.one_step.dcd), "cd": stat(e.one_step.cd),
                "rollout": {"emd": stat(e.rollout.emd), "dcd": stat(e.rollout.dcd), "cd": stat(e.rollout.cd),
                    "node_error": e.rollout_node_error.map(stat)},
            })
        };
        let variants: serde_json::Map<String, serde_json::Value> = order
            .iter()
            .map(|v| {
                let mut j = scored(&rows[v.name()]);
                let [emd, dcd, cd] = gaps(v);
                j["gap_closed"] = serde_json::json!({"emd": emd, "dcd": dcd, "cd": cd});
                (v.name().to_string(), j)
            })
            .collect();
        let reference: serde_json::Map<String, serde_json::Value> = references
            .iter()
            .map(|(name, _, _, e)| (name.clone(), scored(e)))
            .collect();
        println!(
            "{}",
            serde_json::json!({"alpha": dcd.alpha, "lambda": dcd.lambda, "episodes": held,
                "one_step": count, "rollouts": rollouts, "variants": variants,
                "reference": reference})
        );
    } else {
        println!(
            "| variant | states | model | EMD ×1e-3 | DCD (α {:.0}, λ {}) | CD ×1e-3 | rollout EMD ×1e-3 | rollout DCD | rollout CD ×1e-3 | rollout node error mm | gap closed EMD / DCD / CD |",
            dcd.alpha, dcd.lambda
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
        let pm = |s: clayform_dynamics::train::Stat, k: f64| {
            format!("{:.2} ± {:.2}", s.mean * k, s.std * k)
        };
        let pd = |s: clayform_dynamics::train::Stat| format!("{:.4} ± {:.4}", s.mean, s.std);
        let line = |name: &str, states: &str, model: &str, e: &Evaluation, gap: String| {
            println!(
                "| {name} | {states} | {model} | {} | {} | {} | {} | {} | {} | {} | {gap} |",
                pm(e.one_step.emd, 1e3),
                pd(e.one_step.dcd),
                pm(e.one_step.cd, 1e3),
                pm(e.rollout.emd, 1e3),
                pd(e.rollout.dcd),
                pm(e.rollout.cd, 1e3),
                e.rollout_node_error.map_or("—".into(), |s| pm(s, 1e3)),
            )
        };
        let pct = |g: Option<f64>| g.map_or("—".into(), |g| format!("{:.0} %", g * 100.0));
        for v in &order {
            let model = if v.uses_cnn() { "3D CNN + GNN" } else { "GNN" };
            let gap = gaps(v).map(pct).join(" / ");
            line(
                v.name(),
                v.state_method().name(),
                model,
                &rows[v.name()],
                gap,
            );
        }
        for (name, states, model, e) in &references {
            line(name, states, model, e, "—".into());
        }
    }
    eprintln!(
        "eval dynamics: {} models on held-out episodes {:?} ({count} one-step predictions, {rollouts} grip rollouts each) in {:.0} s; truth: FPS of the particles; picture {}",
        models.len(),
        held,
        t0.elapsed().as_secs_f64(),
        png.display()
    );
    Ok(())
}

/// The scores of moving `seqs`' observed states exactly as the simulator's particles moved
/// (`states::advect`): what a perfect model would score from these states, the ceiling that
/// sampling 300 points sets. One step from every step's state; the grip from its first.
fn material_motion(
    ds: &Dataset,
    seqs: &[GripSequence],
    dcd: DcdParams,
) -> anyhow::Result<(Vec<Vec<Point>>, Evaluation)> {
    type Moved = (Vec<Vec<Point>>, Vec<Point>);
    let moved: Vec<Moved> = seqs
        .par_iter()
        .map(|seq| -> anyhow::Result<Moved> {
            let particles: Vec<Vec<Point>> = seq
                .frames
                .iter()
                .map(|&f| read_points(&ds.frame_dir(seq.episode, f).join(PARTICLES)))
                .collect::<Result<_, _>>()?;
            let one = (0..seq.steps())
                .map(|j| {
                    advect(
                        &seq.states[j],
                        &particles[j],
                        &[&particles[j + 1]],
                        ADVECT_NEIGHBOURS,
                    )
                    .map(|mut v| v.remove(0))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let later: Vec<&[Point]> = particles[1..].iter().map(|p| &p[..]).collect();
            let whole = advect(&seq.states[0], &particles[0], &later, ADVECT_NEIGHBOURS)?
                .pop()
                .expect("a grip has steps");
            Ok((one, whole))
        })
        .collect::<anyhow::Result<_>>()?;
    let wholes: Vec<Vec<Point>> = moved.iter().map(|m| m.1.clone()).collect();
    let e = evaluate_predictions(
        seqs,
        dcd,
        |i, j| Ok(moved[i].0[j].clone()),
        |i| Ok(moved[i].1.clone()),
        Some(&wholes),
    )?;
    Ok((wholes, e))
}

/// Per variant: the truth at the end of the first held-out grip and its rollout, from above
/// and from the side.
fn write_picture(path: &Path, rows: &[(Variant, Vec<Point>, Vec<Point>)]) -> anyhow::Result<()> {
    let panel = |points, axes, color| Panel {
        points,
        axes,
        color,
    };
    let (grey, blue) = ([90, 90, 90], [40, 90, 220]);
    let panels: Vec<Vec<Panel<'_>>> = rows
        .iter()
        .map(|(_, truth, pred)| {
            vec![
                panel(truth, (0, 1), grey),
                panel(pred, (0, 1), blue),
                panel(truth, (0, 2), grey),
                panel(pred, (0, 2), blue),
            ]
        })
        .collect();
    write_panels(
        path,
        &panels,
        [-0.06, -0.06, -0.01],
        [0.06, 0.06, 0.05],
        240,
    )
}

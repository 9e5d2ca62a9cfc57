//! `clayform train dynamics` and `clayform eval dynamics`: the dataset's grips turned into
//! step sequences of each variant's states, training with checkpoints, and the table of
//! Tables II–III.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use burn::optim::AdamConfig;
use burn::tensor::Device;
use clayform_data::EpisodeRecord;
use clayform_data::layout::*;
use clayform_data::manifest::{read_json, sha256_hex};
use clayform_dynamics::file::{self, TrainingRecord};
use clayform_dynamics::sequence::{before_first, step_frames};
use clayform_dynamics::states::{ADVECT_NEIGHBOURS, advect, correspond, finger_nodes};
use clayform_dynamics::train::{
    Evaluation, TrainOptions, epoch_samples, evaluate, evaluate_predictions, evaluate_static,
    train_step,
};
use clayform_dynamics::{Dynamics, DynamicsConfig, GripSequence, StateMethod, Variant, Voxels};
use clayform_geom::io::npy::{read_array_shaped, read_points, write_points_f32};
use clayform_geom::metrics::DcdParams;
use clayform_geom::{Camera, GridSpec, Point, farthest_points};
use clayform_occgt::OccGtConfig;
use rayon::prelude::*;

use super::occgt::{Job, load_manifest, scaled_alpha, scene_text, state_of};
use super::training::{
    checkpoint_path, command_line, loss_png_path, optimizer_state, resumed_optimizer, split,
    write_loss_png,
};
use crate::args::{EvalDynamicsArgs, TrainDynamicsArgs};
use crate::preview::{Panel, write_panels};
use crate::progress;

/// A preset's sizes.
struct Preset {
    width: usize,
    epochs: usize,
    learning_rate: f64,
    horizon: usize,
    schedule: &'static str,
    gnn_warmup: usize,
}

fn preset(name: &str) -> Preset {
    match name {
        // The paper's: RoboCraft's width, 24 epochs (Sec. V-B).
        "gpu" => Preset {
            width: 150,
            epochs: 24,
            learning_rate: 1e-3,
            horizon: 1,
            schedule: "cosine",
            gnn_warmup: 0,
        },
        // Two cores: a narrower network (the rollout step then fits the 5 ms budget). Both
        // train one step at a time: whole-grip unrolls (`--horizon 8`) cost eight times as
        // much and scored no better (docs/RESULTS.md). An epoch is one sample of every
        // training grip, and the loss sits on a plateau for the first ~60 epochs: 30 epochs
        // at a constant rate (the earlier preset) and 80 down a cosine never left it; 150
        // did (no-cnn's loss −33 %, held-out whole-grip EMD 4.98 → 4.77 mm). The CNN is nine
        // tenths of a CNN variant's step (≈ 25 s an epoch against 2.5): 150 epochs of the
        // whole model take ≈ 65 min, so the propagation network first trains alone for 100
        // epochs (the CNN's features at zero) and the whole model the last 50, down the same
        // cosine: ≈ 25 min.
        _ => Preset {
            width: 64,
            epochs: 150,
            learning_rate: 1e-3,
            horizon: 1,
            schedule: "cosine",
            gnn_warmup: 100,
        },
    }
}

/// A dataset opened for the dynamics: what every frame's states need.
struct Dataset {
    dir: PathBuf,
    episodes: Vec<usize>,
    records: HashMap<usize, EpisodeRecord>,
    cameras: Vec<Camera>,
    upper: Vec<usize>,
    cfg: OccGtConfig,
    scene: clayform_sim::Scene,
    /// sha256 of dataset.json: which dataset a model was trained on.
    sha256: String,
}

fn open(dir: &Path) -> anyhow::Result<Dataset> {
    let manifest = load_manifest(dir)?;
    let (text, scene_path) = scene_text(dir, &None)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    let cameras: Vec<Camera> = manifest.cameras.iter().map(|c| c.camera()).collect();
    let upper = (0..cameras.len())
        .filter(|&c| cameras[c].centre().z > 0.0)
        .collect();
    let mut episodes = Vec::new();
    let mut records = HashMap::new();
    for ep in &manifest.episodes {
        let e = parse_episode_name(&ep.name)
            .with_context(|| format!("{}: episode `{}`", dir.display(), ep.name))?;
        let record: EpisodeRecord = read_json(&dir.join(&ep.name).join(EPISODE_JSON))?;
        episodes.push(e);
        records.insert(e, record);
    }
    episodes.sort_unstable();
    let ds_json = dir.join(DATASET_JSON);
    let sha256 =
        sha256_hex(&std::fs::read(&ds_json).with_context(|| format!("{}", ds_json.display()))?);
    Ok(Dataset {
        dir: dir.to_path_buf(),
        episodes,
        records,
        cameras,
        upper,
        cfg,
        scene,
        sha256,
    })
}

impl Dataset {
    fn frame_dir(&self, e: usize, f: usize) -> PathBuf {
        self.dir.join(episode_name(e)).join(frame_dir(f))
    }

    fn job(&self, e: usize, f: usize) -> anyhow::Result<Job> {
        let record = &self.records[&e];
        let ff = record
            .frames
            .iter()
            .find(|x| x.frame == f)
            .with_context(|| format!("{}: no frame {f}", episode_name(e)))?;
        Ok(Job {
            episode: episode_name(e),
            frame: f,
            fingers: record.fingers(ff),
        })
    }

    /// One frame's class grid (`occ_gt.npy`).
    fn classes(&self, e: usize, f: usize) -> anyhow::Result<Vec<u8>> {
        let path = self.frame_dir(e, f).join(OCC_GT);
        if !path.is_file() {
            anyhow::bail!(
                "{}: missing (run `clayform occgt {} --every 5` first)",
                path.display(),
                self.dir.display()
            );
        }
        let dims = GridSpec::occupancy().dims.map(Some);
        Ok(read_array_shaped::<u8>(&path, &dims)?.data)
    }

    /// One frame's `k`-point state by `method` (`Occupancy`: from the frame's `classes`); the
    /// point-cloud methods' (seconds a frame) are cached next to the frame's images as
    /// `state_METHOD.npy`.
    fn state(
        &self,
        e: usize,
        f: usize,
        method: StateMethod,
        k: usize,
        classes: Option<&[u8]>,
    ) -> anyhow::Result<Vec<Point>> {
        let job = self.job(e, f)?;
        let name = method.name();
        if method == StateMethod::Occupancy {
            let classes = classes.expect("the occupancy is read for occupancy states");
            return clayform_occgt::state::occupancy_state(&GridSpec::occupancy(), classes, k)
                .with_context(|| format!("{} frame {f}", job.episode));
        }
        let cache = self.frame_dir(e, f).join(format!("state_{name}.npy"));
        if cache.is_file()
            && let Ok(p) = read_points(&cache)
            && p.len() == k
        {
            return Ok(p);
        }
        let raw = state_of(name, &self.dir, &job, &self.cameras, &self.upper, &self.cfg)?;
        let points = if method == StateMethod::Crop {
            clayform_occgt::state::crop_state(&raw, k)
                .with_context(|| format!("{} frame {f}", job.episode))?
        } else {
            raw
        };
        let tmp = cache.with_extension("partial");
        write_points_f32(&tmp, &points)?;
        std::fs::rename(&tmp, &cache).with_context(|| format!("{}", cache.display()))?;
        Ok(points)
    }

    /// The CNN's input: the frame's `classes` and their colours (`occ_gt_rgb.npy`).
    fn voxels(&self, e: usize, f: usize, classes: &[u8]) -> anyhow::Result<Voxels> {
        let spec = GridSpec::occupancy();
        let [x, y, z] = spec.dims;
        let rgb = read_array_shaped::<u8>(
            &self.frame_dir(e, f).join(OCC_GT_RGB),
            &[Some(x), Some(y), Some(z), Some(3)],
        )?;
        Ok(Voxels::from_grid(&spec, classes, Some(&rgb.data)))
    }

    fn finger_nodes(
        &self,
        e: usize,
        f: usize,
        per: usize,
        reach: f64,
    ) -> anyhow::Result<Vec<Point>> {
        Ok(finger_nodes(&self.job(e, f)?.fingers, per, reach))
    }
}

/// What a sequence's states after its first are.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Targets {
    /// Each step's own observed state, matched to the previous one by optimal transport (what
    /// a model sees at run time, and all a real-robot dataset has).
    Observed,
    /// The first step's observed state carried along by the simulator's particles
    /// (`states::advect`): the material's true motion, for training.
    Material,
}

impl Targets {
    fn name(self) -> &'static str {
        match self {
            Targets::Observed => "observed",
            Targets::Material => "material",
        }
    }
}

/// The step sequences of every grip of `episodes`, with `method`'s states (after the first,
/// as `targets` says), the CNN's voxels if `voxels`, and the truth if `truth`.
fn sequences(
    ds: &Dataset,
    episodes: &[usize],
    method: StateMethod,
    targets: Targets,
    voxels: bool,
    truth: bool,
    config: &DynamicsConfig,
) -> anyhow::Result<Vec<GripSequence>> {
    let mut plan = Vec::new();
    for &e in episodes {
        for (g, grip) in ds.records[&e].grips.iter().enumerate() {
            let frames = step_frames(grip.frames[0], grip.frames[1], config.stride)
                .with_context(|| format!("{} grip {g}", episode_name(e)))?;
            plan.push((e, g, frames));
        }
    }
    let material = targets == Targets::Material;
    // Which frames need a state of their own: with material targets, only a grip's first.
    let observed: BTreeSet<(usize, usize)> = plan
        .iter()
        .flat_map(|(e, _, fs)| {
            let n = if material { 1 } else { fs.len() };
            fs[..n].iter().map(move |&f| (*e, f))
        })
        .collect();
    let frames: BTreeSet<(usize, usize)> = plan
        .iter()
        .flat_map(|(e, _, fs)| fs.iter().map(move |&f| (*e, f)))
        .collect();
    let frames: Vec<(usize, usize)> = frames.into_iter().collect();
    let pb = progress::bar(frames.len() as u64, &format!("{} states", method.name()));
    struct PerFrame {
        state: Option<Vec<Point>>,
        voxels: Option<Voxels>,
        truth: Option<Vec<Point>>,
        particles: Option<Vec<Point>>,
    }
    let loaded: HashMap<(usize, usize), PerFrame> = frames
        .par_iter()
        .map(|&(e, f)| -> anyhow::Result<_> {
            let own = observed.contains(&(e, f));
            // One read of occ_gt.npy serves both the state and the CNN's input.
            let classes = ((own && method == StateMethod::Occupancy) || voxels)
                .then(|| ds.classes(e, f))
                .transpose()?;
            let state = own
                .then(|| ds.state(e, f, method, config.points, classes.as_deref()))
                .transpose()?;
            let v = match (&classes, voxels) {
                (Some(c), true) => Some(ds.voxels(e, f, c)?),
                _ => None,
            };
            let particles = (material || truth)
                .then(|| read_points(&ds.frame_dir(e, f).join(PARTICLES)))
                .transpose()?;
            let t = match (&particles, truth) {
                (Some(p), true) => Some(farthest_points(p, config.points)?),
                _ => None,
            };
            pb.inc(1);
            let particles = particles.filter(|_| material);
            Ok((
                (e, f),
                PerFrame {
                    state,
                    voxels: v,
                    truth: t,
                    particles,
                },
            ))
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    plan.into_iter()
        .map(|(e, g, frames)| {
            let get = |f: usize| &loaded[&(e, f)];
            let states = if material {
                let first = get(frames[0]);
                let s0 = first.state.clone().expect("a grip's first state is loaded");
                let p0 = first.particles.as_deref().expect("particles are loaded");
                let later: Vec<&[Point]> = frames[1..]
                    .iter()
                    .map(|&f| get(f).particles.as_deref().expect("particles are loaded"))
                    .collect();
                let moved = advect(&s0, p0, &later, ADVECT_NEIGHBOURS)
                    .with_context(|| format!("{} grip {g}", episode_name(e)))?;
                std::iter::once(s0).chain(moved).collect()
            } else {
                correspond(
                    frames
                        .iter()
                        .map(|&f| get(f).state.clone().expect("every state is loaded"))
                        .collect(),
                )?
            };
            let mut fingers = Vec::with_capacity(frames.len());
            for (j, &f) in frames.iter().enumerate() {
                fingers.push(if j == 0 {
                    before_first(
                        &ds.finger_nodes(e, f + 1, config.finger_nodes, config.finger_reach)?,
                        &ds.finger_nodes(e, f + 2, config.finger_nodes, config.finger_reach)?,
                    )
                } else {
                    ds.finger_nodes(e, f, config.finger_nodes, config.finger_reach)?
                });
            }
            let seq = GripSequence {
                episode: e,
                grip: g,
                states,
                fingers,
                voxels: frames
                    .iter()
                    .filter_map(|&f| get(f).voxels.clone())
                    .collect(),
                truth: frames
                    .iter()
                    .filter_map(|&f| get(f).truth.clone())
                    .collect(),
                frames,
            };
            seq.check()?;
            Ok(seq)
        })
        .collect()
}

/// The symmetry of sample `n` of `epoch`: a fixed function of the seed, so that a resumed run
/// sees what an uninterrupted one would.
fn symmetry(seed: u64, epoch: usize, n: usize) -> usize {
    let mut h = seed ^ 0x51_7cc1_b727_220a;
    for v in [epoch as u64, n as u64] {
        h = (h ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h ^= h >> 29;
    }
    (h % 8) as usize
}

/// `clayform train dynamics`.
pub fn train(args: TrainDynamicsArgs) -> anyhow::Result<()> {
    let variant = Variant::parse(&args.variant)?;
    let ds = open(&args.data)?;
    let (train_eps, held) = split(&ds.episodes, args.holdout)?;
    let p = preset(&args.preset);
    let epochs = args.epochs.unwrap_or(p.epochs);
    let dcd = DcdParams {
        alpha: args.alpha.unwrap_or_else(|| scaled_alpha(&ds.scene, 20.0)),
        lambda: args.lambda,
    };
    let device = Device::flex().autodiff();
    let ckpt = checkpoint_path(&args.out);
    let (mut model, mut optim, mut record) = if args.resume {
        if !ckpt.is_file() {
            anyhow::bail!("{}: no checkpoint to resume from", ckpt.display());
        }
        let l = file::load(&ckpt, Some(variant), &device)?;
        if l.training.dataset_sha256 != ds.sha256 || l.training.train_episodes != train_eps {
            anyhow::bail!(
                "{}: trained on another dataset or split than {} --holdout {}",
                ckpt.display(),
                ds.dir.display(),
                args.holdout
            );
        }
        (l.model, resumed_optimizer(&ckpt, l.optimizer)?, l.training)
    } else {
        device.seed(args.seed);
        let record = TrainingRecord {
            // The program's own name, not the path it was started from.
            command: command_line(),
            dataset: ds.dir.display().to_string(),
            dataset_sha256: ds.sha256.clone(),
            train_episodes: train_eps.clone(),
            preset: args.preset.clone(),
            epochs,
            epochs_done: 0,
            learning_rate: args.learning_rate.unwrap_or(p.learning_rate),
            horizon: args.horizon.unwrap_or(p.horizon),
            dcd_alpha: dcd.alpha,
            dcd_lambda: dcd.lambda,
            seed: args.seed,
            loss_history: Vec::new(),
            seconds: 0.0,
            // A simulated dataset has the particles to follow the material by.
            targets: if ds.frame_dir(train_eps[0], 0).join(PARTICLES).is_file() {
                Targets::Material
            } else {
                Targets::Observed
            }
            .name()
            .to_string(),
            augment: true,
            schedule: args.schedule.clone().unwrap_or_else(|| p.schedule.into()),
            gnn_warmup: if variant.uses_cnn() {
                args.gnn_warmup.unwrap_or(p.gnn_warmup)
            } else {
                0
            },
        };
        (
            Dynamics::new(
                DynamicsConfig {
                    finger_capsule: ds.scene.fingers.radius,
                    ..DynamicsConfig::new(variant, p.width)
                },
                &device,
            ),
            AdamConfig::new().init(),
            record,
        )
    };
    record.epochs = epochs;
    let opts = TrainOptions {
        learning_rate: record.learning_rate,
        horizon: record.horizon,
        dcd: DcdParams {
            alpha: record.dcd_alpha,
            lambda: record.dcd_lambda,
        },
        seed: record.seed,
        cnn: true,
    };
    let targets = match record.targets.as_str() {
        "material" => Targets::Material,
        _ => Targets::Observed,
    };
    let seqs = sequences(
        &ds,
        &train_eps,
        variant.state_method(),
        targets,
        variant.uses_cnn(),
        false,
        &model.config,
    )?;
    eprintln!(
        "train dynamics: {variant} on {} ({} training episodes, {} held out), {} states, {} targets, width {}, {} epochs ({} of GNN warm-up), α {:.0} λ {}",
        ds.dir.display(),
        train_eps.len(),
        held.len(),
        variant.state_method().name(),
        targets.name(),
        model.config.width,
        epochs,
        record.gnn_warmup.min(epochs),
        opts.dcd.alpha,
        opts.dcd.lambda
    );
    let spec = GridSpec::occupancy();
    let t0 = Instant::now();
    let base = record.seconds;
    let png = loss_png_path(&args.out);
    for epoch in record.epochs_done..epochs {
        let opts = TrainOptions {
            learning_rate: record.learning_rate_at(epoch),
            cnn: epoch >= record.gnn_warmup,
            ..opts
        };
        let phase = if opts.cnn { "" } else { ", GNN warm-up" };
        let samples = epoch_samples(&seqs, opts.horizon, opts.seed, epoch);
        let pb = progress::bar(
            samples.len() as u64,
            &format!("epoch {}/{epochs}{phase}", epoch + 1),
        );
        let mut sum = 0.0;
        for (n, &(i, j)) in samples.iter().enumerate() {
            // Each sample under one of the square's eight symmetries (plasticine on a plane
            // deforms the same under all of them): eight times the grips to learn from.
            let image;
            let seq = if record.augment {
                image = seqs[i].symmetric(symmetry(opts.seed, epoch, n));
                &image
            } else {
                &seqs[i]
            };
            let (m, l) = train_step(model, &mut optim, (seq, j), &opts, &spec, &device)?;
            model = m;
            sum += l;
            pb.set_message(format!("loss {:.5}", sum / (n + 1) as f64));
            pb.inc(1);
        }
        pb.finish_and_clear();
        let mean = sum / samples.len().max(1) as f64;
        record.loss_history.push(mean);
        record.epochs_done = epoch + 1;
        record.seconds = base + t0.elapsed().as_secs_f64();
        let state = optimizer_state(&optim)?;
        file::save(&ckpt, &model, &record, Some(&state))?;
        write_loss_png(&png, &record.loss_history)?;
        eprintln!(
            "epoch {}/{epochs}{phase}: loss {mean:.5} ({:.0} s so far)",
            epoch + 1,
            record.seconds
        );
    }
    // The checkpoint stays: `--resume --epochs N` trains a finished model further.
    file::save(&args.out, &model, &record, None)?;
    write_loss_png(&png, &record.loss_history)?;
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
pub fn eval(args: EvalDynamicsArgs) -> anyhow::Result<()> {
    let ds = open(&args.data)?;
    let device = Device::flex();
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
        .filter(|(_, l)| l.training.dataset_sha256 == ds.sha256)
        .flat_map(|(_, l)| l.training.train_episodes.iter().copied())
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
        alpha: args.alpha.unwrap_or_else(|| scaled_alpha(&ds.scene, 500.0)),
        lambda: args.lambda,
    };
    let spec = GridSpec::occupancy();
    let t0 = Instant::now();
    let mut rows: BTreeMap<&str, Evaluation> = BTreeMap::new();
    let mut order = Vec::new();
    // No motion, from each state representation in use: what the models must beat; and for
    // occupancy states the particles' own motion, what a perfect model would score. Rows of
    // (name, states, what moves them).
    let mut references: Vec<(String, &str, &str, Evaluation)> = Vec::new();
    let mut picture: Vec<(Variant, Vec<Point>, Vec<Point>)> = Vec::new();
    for (v, l) in &models {
        let m = &l.model;
        let seqs = sequences(
            &ds,
            &held,
            v.state_method(),
            Targets::Observed,
            v.uses_cnn(),
            true,
            &m.config,
        )?;
        let pb = progress::bar(seqs.len() as u64, &format!("eval {v}"));
        let e = evaluate(m, &seqs, dcd, &spec, &device, || pb.inc(1))?;
        pb.finish_and_clear();
        let preds = m.rollout_grip(&seqs[0], &spec, &device)?;
        picture.push((
            *v,
            seqs[0].truth.last().cloned().unwrap_or_default(),
            clayform_nn::losses::to_points(preds.last().expect("a grip has steps"))?,
        ));
        rows.insert(v.name(), e);
        order.push(*v);
        let method = v.state_method().name();
        if !references.iter().any(|(_, m, _, _)| *m == method) {
            let e = evaluate_static(&seqs, dcd)?;
            references.push((format!("static-{method}"), method, "no motion", e));
            if v.state_method() == StateMethod::Occupancy {
                let e = material_motion(&ds, &seqs, dcd)?;
                let moved = "the particles' motion";
                references.push((format!("material-{method}"), method, moved, e));
            }
        }
    }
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
                "rollout": {"emd": stat(e.rollout.emd), "dcd": stat(e.rollout.dcd), "cd": stat(e.rollout.cd)},
            })
        };
        let variants: serde_json::Map<String, serde_json::Value> = order
            .iter()
            .map(|v| {
                let e = &rows[v.name()];
                (v.name().to_string(), scored(e))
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
            "| variant | states | model | EMD ×1e-3 | DCD (α {:.0}, λ {}) | CD ×1e-3 | rollout EMD ×1e-3 | rollout DCD | rollout CD ×1e-3 |",
            dcd.alpha, dcd.lambda
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        let pm = |s: clayform_dynamics::train::Stat, k: f64| {
            format!("{:.2} ± {:.2}", s.mean * k, s.std * k)
        };
        let pd = |s: clayform_dynamics::train::Stat| format!("{:.4} ± {:.4}", s.mean, s.std);
        let line = |name: &str, states: &str, model: &str, e: &Evaluation| {
            println!(
                "| {name} | {states} | {model} | {} | {} | {} | {} | {} | {} |",
                pm(e.one_step.emd, 1e3),
                pd(e.one_step.dcd),
                pm(e.one_step.cd, 1e3),
                pm(e.rollout.emd, 1e3),
                pd(e.rollout.dcd),
                pm(e.rollout.cd, 1e3),
            )
        };
        for v in &order {
            let model = if v.uses_cnn() { "3D CNN + GNN" } else { "GNN" };
            line(v.name(), v.state_method().name(), model, &rows[v.name()]);
        }
        for (name, states, model, e) in &references {
            line(name, states, model, e);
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
) -> anyhow::Result<Evaluation> {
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
    Ok(evaluate_predictions(
        seqs,
        dcd,
        |i, j| Ok(moved[i].0[j].clone()),
        |i| Ok(moved[i].1.clone()),
    )?)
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

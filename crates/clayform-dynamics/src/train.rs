//! Multi-step rollout training (one step, and the whole run: epochs, the schedule, the warm-up,
//! checkpoints, resume, the loss curve) and the evaluation of Tables II–III.

use std::borrow::Cow;
use std::path::Path;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use clayform_geom::metrics::{DcdParams, distances};
use clayform_geom::{GridSpec, Point};
use clayform_nn::losses::{batch_point_losses, correspondence_loss, to_points};
use clayform_nn::training::{
    DatasetUse, Progress, checkpoint_path, optimizer_state, resumed_optimizer, run_epochs,
};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::Serialize;

use crate::error::{DynamicsError, Result};
use crate::file::{self, TrainingRecord, learning_rate_at};
use crate::model::{Dynamics, Variant, points_tensor};
use crate::sequence::GripSequence;

/// How to train.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainOptions {
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Steps unrolled per sample.
    pub horizon: usize,
    /// Training DCD parameters.
    pub dcd: DcdParams,
    /// Weight of the correspondence term added to the variant's set losses (0: the paper's
    /// loss alone); see [`batch_rollout_loss`].
    pub node: f64,
    /// Shuffling seed.
    pub seed: u64,
    /// Whether the CNN runs. `false` (the warm-up epochs of [`TrainingRecord`]'s
    /// `gnn_warmup`): the propagation network trains on CNN features held at zero, at a
    /// GNN-only variant's cost.
    pub cnn: bool,
}

fn tensors(sets: &[&[Point]], device: &Device) -> Vec<Tensor<2>> {
    sets.iter().map(|s| points_tensor(s, device)).collect()
}

/// The variant's loss of unrolling `horizon` steps of `seq` from step `start`, averaged over
/// the steps, against the sequence's own states (each variant learns its own representation's
/// dynamics, as in the paper), plus `node` times the correspondence term (see
/// [`batch_rollout_loss`]).
#[allow(clippy::too_many_arguments)]
pub fn rollout_loss(
    model: &Dynamics,
    seq: &GripSequence,
    start: usize,
    horizon: usize,
    dcd: DcdParams,
    node: f64,
    spec: &GridSpec,
    device: &Device,
) -> Result<Tensor<1>> {
    let features = model.features_at(seq, start, spec, device)?;
    rollout_loss_from(
        model,
        seq,
        start,
        horizon,
        dcd,
        node,
        features.as_ref(),
        device,
    )
}

/// [`rollout_loss`] with the nodes' CNN features given (`None` for GNN-only variants).
#[allow(clippy::too_many_arguments)]
pub fn rollout_loss_from(
    model: &Dynamics,
    seq: &GripSequence,
    start: usize,
    horizon: usize,
    dcd: DcdParams,
    node: f64,
    features: Option<&Tensor<2>>,
    device: &Device,
) -> Result<Tensor<1>> {
    batch_rollout_loss(model, &[(seq, start)], horizon, dcd, node, features, device)
}

/// [`rollout_loss_from`] of every sample `(grip, start step)` of `samples` at once: one rollout
/// of the disjoint graph of all of them ([`Dynamics::step_batch`]) and one pass of the losses
/// ([`batch_point_losses`]); `features` are the samples' CNN features stacked in their order.
/// Returns each sample's loss, `[samples]`: equal to its [`rollout_loss_from`] alone, and so
/// are the gradients of their sum. The samples' grips must have as many object and finger
/// nodes as each other.
///
/// `node > 0` adds `node` times the mean distance of every predicted node to its own target
/// node ([`correspondence_loss`]) at every step. With material targets (the first state
/// carried along by the simulator's particles) that is where the node's material went: the
/// set losses let a node take any target point, and a rollout that barely moves scores
/// nearly as well under them as the true motion (docs/HISTORY.md, "A correspondence term").
#[allow(clippy::too_many_arguments)]
pub fn batch_rollout_loss(
    model: &Dynamics,
    samples: &[(&GripSequence, usize)],
    horizon: usize,
    dcd: DcdParams,
    node: f64,
    features: Option<&Tensor<2>>,
    device: &Device,
) -> Result<Tensor<1>> {
    let Some(&(first, _)) = samples.first() else {
        return Err(DynamicsError::Input("a batch of no samples".into()));
    };
    let (k, f) = (first.states[0].len(), first.fingers[0].len());
    for &(seq, start) in samples {
        if start + horizon > seq.steps() {
            return Err(DynamicsError::Input(format!(
                "steps {start}+{horizon} past the grip's {}",
                seq.steps()
            )));
        }
        if seq.states[0].len() != k || seq.fingers[0].len() != f {
            return Err(DynamicsError::Input(format!(
                "episode {} grip {}: {} object and {} finger nodes in a batch of {k} and {f}",
                seq.episode,
                seq.grip,
                seq.states[0].len(),
                seq.fingers[0].len()
            )));
        }
    }
    // Row block `t` of each sample, stacked in the samples' order.
    let stacked = |pick: &dyn Fn(&GripSequence, usize) -> &[Point]| -> Tensor<2> {
        let rows: Vec<Point> = samples
            .iter()
            .flat_map(|&(seq, start)| pick(seq, start).iter().copied())
            .collect();
        points_tensor(&rows, device)
    };
    let history = model.config.history;
    let past: Vec<Tensor<2>> = (0..=history)
        .map(|h| stacked(&|seq, start| seq.past(start, history)[h]))
        .collect();
    let fingers: Vec<Tensor<2>> = (0..=horizon)
        .map(|t| stacked(&|seq, start| &seq.fingers[start + t]))
        .collect();
    let graphs = samples.len();
    let preds = model.rollout_batch(past, &fingers, features, graphs)?;
    let w = model.config.variant.loss_weights();
    let mut total: Option<Tensor<1>> = None;
    for (h, p) in preds.iter().enumerate() {
        let target = stacked(&|seq, start| &seq.states[start + h + 1]);
        let mut l = batch_point_losses(p, &target, graphs, dcd)?.total(w);
        if node > 0.0 {
            l = l + correspondence_loss(p, &target, graphs)?.mul_scalar(node);
        }
        total = Some(match total {
            Some(t) => t + l,
            None => l,
        });
    }
    Ok(total.expect("horizon ≥ 1").div_scalar(preds.len() as f32))
}

/// The training samples of an epoch: one random window of `horizon` steps per grip, in a
/// shuffled order.
pub fn epoch_samples(
    seqs: &[GripSequence],
    horizon: usize,
    seed: u64,
    epoch: usize,
) -> Vec<(usize, usize)> {
    use rand::Rng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
    );
    let mut s: Vec<(usize, usize)> = seqs
        .iter()
        .enumerate()
        .filter(|(_, q)| q.steps() >= horizon)
        .map(|(i, q)| (i, rng.gen_range(0..=q.steps() - horizon)))
        .collect();
    s.shuffle(&mut rng);
    s
}

/// One optimisation step on one sample; returns the model and the sample's loss.
pub fn train_step(
    model: Dynamics,
    optim: &mut ModuleOptimizer,
    sample: (&GripSequence, usize),
    opts: &TrainOptions,
    spec: &GridSpec,
    device: &Device,
) -> Result<(Dynamics, f64)> {
    let (model, losses) = train_batch(model, optim, &[sample], opts, spec, device)?;
    Ok((model, losses[0]))
}

/// One optimisation step on a batch of samples ([`batch_rollout_loss`]), down the gradient of
/// their mean loss; returns the model and each sample's loss.
pub fn train_batch(
    mut model: Dynamics,
    optim: &mut ModuleOptimizer,
    samples: &[(&GripSequence, usize)],
    opts: &TrainOptions,
    spec: &GridSpec,
    device: &Device,
) -> Result<(Dynamics, Vec<f64>)> {
    let mut features = Vec::new();
    for &(seq, start) in samples {
        let f = if opts.cnn {
            model.features_at(seq, start, spec, device)?
        } else {
            model.blank_features(seq.states[start].len(), device)
        };
        features.extend(f);
    }
    let features = (!features.is_empty()).then(|| Tensor::cat(features, 0));
    let losses = batch_rollout_loss(
        &model,
        samples,
        opts.horizon,
        opts.dcd,
        opts.node,
        features.as_ref(),
        device,
    )?;
    let values = values(&losses)?;
    if let Some((&(seq, _), v)) = samples.iter().zip(&values).find(|(_, v)| !v.is_finite()) {
        return Err(DynamicsError::Input(format!(
            "episode {} grip {}: the loss is {v}",
            seq.episode, seq.grip
        )));
    }
    let grads = GradientsParams::from_grads(losses.mean().backward(), &model.net);
    model.net = optim.step(opts.learning_rate, model.net, grads);
    Ok((model, values))
}

/// The symmetry of sample `n` of `epoch`: a fixed function of the seed, so that a resumed run
/// sees what an uninterrupted one would.
pub fn symmetry(seed: u64, epoch: usize, n: usize) -> usize {
    let mut h = seed ^ 0x51_7cc1_b727_220a;
    for v in [epoch as u64, n as u64] {
        h = (h ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h ^= h >> 29;
    }
    (h % 8) as usize
}

/// The model, Adam and the record of the checkpoint `out.ckpt`, refused if it is of another
/// variant or was trained on other datasets or splits than `uses`.
pub fn resume(
    out: &Path,
    variant: Variant,
    uses: &[DatasetUse],
    device: &Device,
) -> Result<(Dynamics, ModuleOptimizer, TrainingRecord)> {
    let ckpt = checkpoint_path(out);
    if !ckpt.is_file() {
        return Err(DynamicsError::Input(format!(
            "{}: no checkpoint to resume from",
            ckpt.display()
        )));
    }
    let l = file::load(&ckpt, Some(variant), device)?;
    if l.training.datasets().get(..uses.len()) != Some(uses) {
        return Err(DynamicsError::Input(format!(
            "{}: trained on other datasets or splits than --data {} (or another --holdout)",
            ckpt.display(),
            uses.iter()
                .map(|u| u.dataset.as_str())
                .collect::<Vec<_>>()
                .join(" --data "),
        )));
    }
    Ok((l.model, resumed_optimizer(&ckpt, l.optimizer)?, l.training))
}

/// A fresh Adam.
pub fn adam() -> ModuleOptimizer {
    AdamConfig::new().init()
}

/// Trains `model` from `record.epochs_done` to `record.epochs` epochs over `seqs`: each epoch
/// one random window of the record's horizon per grip, shuffled by the seed and the epoch, each
/// sample under one of the square's eight symmetries (if the record augments), the learning
/// rate by the record's schedule, the CNN held at zero through its GNN warm-up; after each
/// epoch the checkpoint `out.ckpt` and the loss curve `out.loss.png`, at the end `out` (the
/// checkpoint stays: `--resume --epochs N` trains a finished model further).
#[allow(clippy::too_many_arguments)]
pub fn fit(
    model: Dynamics,
    optim: ModuleOptimizer,
    record: &mut TrainingRecord,
    seqs: &[GripSequence],
    spec: &GridSpec,
    out: &Path,
    device: &Device,
    progress: &mut dyn Progress,
) -> Result<Dynamics> {
    let opts = TrainOptions {
        learning_rate: record.learning_rate,
        horizon: record.model.horizon,
        dcd: DcdParams {
            alpha: record.model.dcd_alpha,
            lambda: record.model.dcd_lambda,
        },
        node: record.model.node_loss,
        seed: record.seed,
        cnn: true,
    };
    let (epochs, warmup, augment) = (record.epochs, record.model.gnn_warmup, record.model.augment);
    let batch = record.model.batch.max(1);
    let rates: Vec<f64> = (0..epochs).map(|e| learning_rate_at(record, e)).collect();
    let epoch = |(mut model, mut optim): (Dynamics, ModuleOptimizer),
                 epoch: usize,
                 progress: &mut dyn Progress|
     -> Result<((Dynamics, ModuleOptimizer), f64)> {
        let opts = TrainOptions {
            learning_rate: rates[epoch],
            cnn: epoch >= warmup,
            ..opts
        };
        let samples = epoch_samples(seqs, opts.horizon, opts.seed, epoch);
        let note = if opts.cnn { "" } else { "GNN warm-up" };
        progress.epoch_start(epoch, epochs, samples.len(), note);
        let mut sum = 0.0;
        for (b, chunk) in samples.chunks(batch).enumerate() {
            // Each sample under one of the square's eight symmetries (plasticine on a plane
            // deforms the same under all of them): eight times the grips to learn from.
            let images: Vec<(Cow<GripSequence>, usize)> = chunk
                .iter()
                .enumerate()
                .map(|(c, &(i, j))| {
                    let n = b * batch + c;
                    let seq = if augment {
                        Cow::Owned(seqs[i].symmetric(symmetry(opts.seed, epoch, n)))
                    } else {
                        Cow::Borrowed(&seqs[i])
                    };
                    (seq, j)
                })
                .collect();
            let batch_samples: Vec<(&GripSequence, usize)> =
                images.iter().map(|(s, j)| (s.as_ref(), *j)).collect();
            let (m, losses) = train_batch(model, &mut optim, &batch_samples, &opts, spec, device)?;
            model = m;
            for (c, l) in losses.into_iter().enumerate() {
                sum += l;
                progress.sample(sum / (b * batch + c + 1) as f64);
            }
        }
        Ok(((model, optim), sum / samples.len().max(1) as f64))
    };
    let save = |path: &Path,
                (model, optim): &(Dynamics, ModuleOptimizer),
                record: &TrainingRecord,
                checkpoint: bool|
     -> Result<()> {
        let state = checkpoint.then(|| optimizer_state(optim)).transpose()?;
        file::save(path, model, record, state.as_deref())
    };
    let (model, _) = run_epochs((model, optim), record, out, progress, epoch, save)?;
    Ok(model)
}

/// Host value of a one-element tensor.
pub fn scalar(t: &Tensor<1>) -> Result<f64> {
    Ok(values(t)?[0])
}

/// Host values of a tensor.
pub fn values(t: &Tensor<1>) -> Result<Vec<f64>> {
    let v: Vec<f32> = t
        .to_data()
        .convert::<f32>()
        .try_into_vec()
        .map_err(|e| DynamicsError::Input(format!("{e:?}")))?;
    Ok(v.into_iter().map(f64::from).collect())
}

/// Mean and standard deviation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

impl Stat {
    /// Of `v`.
    pub fn of(v: &[f64]) -> Stat {
        if v.is_empty() {
            return Stat {
                mean: 0.0,
                std: 0.0,
            };
        }
        let (mean, std) = clayform_geom::math::mean_std(v);
        Stat { mean, std }
    }
}

/// EMD, DCD and CD over a set of predictions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Scores {
    /// EMD (m).
    pub emd: Stat,
    /// DCD.
    pub dcd: Stat,
    /// CD (m).
    pub cd: Stat,
}

impl Scores {
    fn of(d: &[clayform_geom::metrics::SetDistances]) -> Scores {
        let pick = |f: fn(&clayform_geom::metrics::SetDistances) -> f64| {
            Stat::of(&d.iter().map(f).collect::<Vec<_>>())
        };
        Scores {
            emd: pick(|x| x.emd.unwrap_or(f64::NAN)),
            dcd: pick(|x| x.dcd),
            cd: pick(|x| x.cd),
        }
    }
}

/// A variant's scores against the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Evaluation {
    /// One step from every step's observed state.
    pub one_step: Scores,
    /// The whole grip rolled out from the state before it, scored at its end.
    pub rollout: Scores,
    /// One-step predictions scored.
    pub one_step_count: usize,
    /// Rollouts scored.
    pub rollouts: usize,
    /// The mean distance of each node at the end of the rollout from where the particles
    /// carried it (`states::advect`: the training targets), per grip (m); where the targets
    /// were given.
    pub rollout_node_error: Option<Stat>,
}

/// The mean distance between corresponding nodes of `pred` and `target` (m).
pub fn node_error(pred: &[Point], target: &[Point]) -> Result<f64> {
    if pred.len() != target.len() || pred.is_empty() {
        return Err(DynamicsError::Input(format!(
            "{} predicted nodes against {} targets",
            pred.len(),
            target.len()
        )));
    }
    Ok(pred
        .iter()
        .zip(target)
        .map(|(p, t)| (p - t).norm())
        .sum::<f64>()
        / pred.len() as f64)
}

/// The share of the gap from `reference` (predicting no motion) to `perfect` (the particles'
/// own motion) that a score of `model` closes: (reference − model) / (reference − perfect);
/// `None` where the two ends coincide.
pub fn gap_closed(reference: f64, model: f64, perfect: f64) -> Option<f64> {
    let span = reference - perfect;
    (span.abs() > 1e-15 && span.is_finite()).then(|| (reference - model) / span)
}

/// The rollouts' node errors against `targets` (one whole-grip target per sequence).
fn node_errors(finals: &[Vec<Point>], targets: Option<&[Vec<Point>]>) -> Result<Option<Stat>> {
    let Some(t) = targets else {
        return Ok(None);
    };
    if t.len() != finals.len() {
        return Err(DynamicsError::Input(format!(
            "{} rollout targets for {} grips",
            t.len(),
            finals.len()
        )));
    }
    let e = finals
        .iter()
        .zip(t)
        .map(|(p, t)| node_error(p, t))
        .collect::<Result<Vec<_>>>()?;
    Ok(Some(Stat::of(&e)))
}

fn has_truth(seq: &GripSequence) -> Result<()> {
    if seq.truth.len() != seq.frames.len() {
        return Err(DynamicsError::Input(format!(
            "episode {} grip {}: no truth to score against",
            seq.episode, seq.grip
        )));
    }
    Ok(())
}

/// Scores `model` on `seqs` (which must carry the truth): every one-step prediction, and
/// every grip rolled out whole from its first state.
pub fn evaluate(
    model: &Dynamics,
    seqs: &[GripSequence],
    dcd: DcdParams,
    spec: &GridSpec,
    device: &Device,
    targets: Option<&[Vec<Point>]>,
    mut progress: impl FnMut(),
) -> Result<Evaluation> {
    let mut one = Vec::new();
    let mut whole = Vec::new();
    let mut finals = Vec::new();
    for seq in seqs {
        has_truth(seq)?;
        let fingers: Vec<&[Point]> = seq.fingers.iter().map(|f| &f[..]).collect();
        let fingers = tensors(&fingers, device);
        let mut first = None;
        for j in 0..seq.steps() {
            let features = model.features_at(seq, j, spec, device)?;
            let past = tensors(&seq.past(j, model.config.history), device);
            let p = model.step(&past, (&fingers[j], &fingers[j + 1]), features.as_ref())?;
            one.push(distances(&to_points(&p)?, &seq.truth[j + 1], dcd)?);
            if j == 0 {
                first = Some((past, features));
            }
        }
        // The whole grip from step 0, reusing that step's inputs and CNN features.
        let (past, features) = first.expect("a grip has steps");
        let preds = model.rollout(past, &fingers, features.as_ref())?;
        let last = to_points(preds.last().expect("a grip has steps"))?;
        whole.push(distances(&last, seq.truth.last().expect("checked"), dcd)?);
        finals.push(last);
        progress();
    }
    Ok(Evaluation {
        one_step: Scores::of(&one),
        rollout: Scores::of(&whole),
        one_step_count: one.len(),
        rollouts: whole.len(),
        rollout_node_error: node_errors(&finals, targets)?,
    })
}

/// The scores of predicting no motion at all — each step's state taken as the next one, a
/// grip's first state as its last — from the same states and against the same truth as
/// [`evaluate`]: the floor that the state representation alone sets, and what a model must
/// beat to have learnt any dynamics.
pub fn evaluate_static(
    seqs: &[GripSequence],
    dcd: DcdParams,
    targets: Option<&[Vec<Point>]>,
) -> Result<Evaluation> {
    evaluate_predictions(
        seqs,
        dcd,
        |i, j| Ok(seqs[i].states[j].clone()),
        |i| Ok(seqs[i].states[0].clone()),
        targets,
    )
}

/// Scores predictions made outside a model against the same truth as [`evaluate`]: `one(i,
/// j)` is the state predicted for step `j + 1` of `seqs[i]` from step `j`'s, `whole(i)` its
/// last state predicted from its first.
pub fn evaluate_predictions(
    seqs: &[GripSequence],
    dcd: DcdParams,
    one: impl Fn(usize, usize) -> Result<Vec<Point>>,
    whole: impl Fn(usize) -> Result<Vec<Point>>,
    targets: Option<&[Vec<Point>]>,
) -> Result<Evaluation> {
    let mut ones = Vec::new();
    let mut wholes = Vec::new();
    let mut finals = Vec::new();
    for (i, seq) in seqs.iter().enumerate() {
        has_truth(seq)?;
        for j in 0..seq.steps() {
            ones.push(distances(&one(i, j)?, &seq.truth[j + 1], dcd)?);
        }
        let last = whole(i)?;
        wholes.push(distances(&last, seq.truth.last().expect("checked"), dcd)?);
        finals.push(last);
    }
    Ok(Evaluation {
        one_step: Scores::of(&ones),
        rollout: Scores::of(&wholes),
        one_step_count: ones.len(),
        rollouts: wholes.len(),
        rollout_node_error: node_errors(&finals, targets)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_error_is_the_mean_distance_of_corresponding_nodes() {
        let p = [Point::new(0.0, 0.0, 0.0), Point::new(1.0, 0.0, 0.0)];
        // Moved by 3-4-5 and by 1: (5 + 1) / 2.
        let t = [Point::new(3.0, 4.0, 0.0), Point::new(1.0, 0.0, 1.0)];
        assert!((node_error(&p, &t).unwrap() - 3.0).abs() < 1e-12);
        assert!(node_error(&p, &t[..1]).is_err());
        let s = node_errors(&[p.to_vec(), t.to_vec()], Some(&[t.to_vec(), t.to_vec()]))
            .unwrap()
            .unwrap();
        assert!((s.mean - 1.5).abs() < 1e-12 && (s.std - 1.5).abs() < 1e-12);
    }

    #[test]
    fn gap_closed_runs_from_no_motion_to_the_particles() {
        assert_eq!(gap_closed(5.0, 5.0, 4.0), Some(0.0));
        assert_eq!(gap_closed(5.0, 4.0, 4.0), Some(1.0));
        assert_eq!(
            gap_closed(5.05, 4.75, 4.38).map(|g| (g * 100.0).round()),
            Some(45.0)
        );
        // Worse than no motion: negative.
        assert_eq!(gap_closed(5.0, 6.0, 4.0), Some(-1.0));
        assert_eq!(gap_closed(5.0, 4.0, 5.0), None);
    }
}

//! Training: one step, the learning-rate schedule, the class weights, and the whole run over
//! a dataset's frames (epochs, shuffling, jitter, checkpoints, resume, the loss curve).

use std::path::Path;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use clayform_nn::training::{
    Progress, Schedule, checkpoint_path, optimizer_state, resumed_optimizer, run_epochs,
};
use rand::SeedableRng;
use rand::seq::SliceRandom;

use crate::OccNet;
use crate::error::{PerceiveError, Result};
use crate::file::{self, TrainingRecord};
use crate::geometry::Rig;
use crate::loss::{Targets, total_loss};
use crate::model::CLASSES;
use crate::views::{Jitter, Views};

/// Cross-entropy weights from the classes' voxel frequencies: the square root of ENet's
/// `1 / ln(1.02 + f)`, relative to the empty class. (ENet's full weights, ~12–25× for the
/// small classes here, make the network paint plasticine over its boundary; the scene-class
/// affinity losses already balance the classes' extents.)
pub fn class_weights(counts: &[u64; CLASSES]) -> [f32; CLASSES] {
    let total = counts.iter().sum::<u64>().max(1) as f64;
    let enet = |c: u64| 1.0 / (1.02 + c as f64 / total).ln();
    let base = enet(counts[0]);
    let mut w = [1f32; CLASSES];
    for c in 0..CLASSES {
        w[c] = (enet(counts[c]) / base).sqrt() as f32;
    }
    w
}

/// The network's schedule: a cosine from the peak to a tenth of it, over the steps.
const COSINE: Schedule = Schedule::Cosine { floor: 0.1 };

/// Cosine decay from `peak` to `peak / 10` over `total` steps.
pub fn learning_rate(peak: f64, step: usize, total: usize) -> f64 {
    COSINE.rate(peak, step as f64 / total.max(1) as f64)
}

/// One labelled training frame: the views at the network's size and the labels.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The network's views.
    pub views: Views,
    /// One class a voxel (`occ_gt.npy`).
    pub labels: Vec<u8>,
    /// Its episode and frame in the dataset (for errors).
    pub at: (usize, usize),
}

/// The class weights of a first run from its frames' labels (a resumed run keeps its own).
pub fn weigh_classes(record: &mut TrainingRecord, frames: &[Frame]) {
    if record.epochs_done > 0 {
        return;
    }
    let mut counts = [0u64; CLASSES];
    for f in frames {
        for &c in &f.labels {
            if (c as usize) < CLASSES {
                counts[c as usize] += 1;
            }
        }
    }
    record.model.class_weights = class_weights(&counts);
}

/// The network, Adam and the record of the checkpoint `out.ckpt`, refused if it was trained
/// on another dataset (`sha256` of its `dataset.json`) or split.
pub fn resume(
    out: &Path,
    sha256: &str,
    train_episodes: &[usize],
    device: &Device,
) -> Result<(OccNet, ModuleOptimizer, TrainingRecord)> {
    let ckpt = checkpoint_path(out);
    if !ckpt.is_file() {
        return Err(PerceiveError::Input(format!(
            "{}: no checkpoint to resume from",
            ckpt.display()
        )));
    }
    let l = file::load(&ckpt, device)?;
    if l.training.dataset_sha256 != sha256 || l.training.train_episodes != train_episodes {
        return Err(PerceiveError::Input(format!(
            "{}: trained on another dataset or split (its `dataset.json` or its training episodes differ)",
            ckpt.display()
        )));
    }
    Ok((l.net, resumed_optimizer(&ckpt, l.optimizer)?, l.training))
}

/// A fresh Adam.
pub fn adam() -> ModuleOptimizer {
    AdamConfig::new().init()
}

/// Trains `net` from `record.epochs_done` to `record.epochs` epochs over `frames`, seen through
/// `rig`: each epoch shuffles the frames by the record's seed and the epoch (a resumed run sees
/// what an uninterrupted one would), jitters each view's colours, steps Adam down the cosine
/// over the whole run's steps, and writes the checkpoint `out.ckpt` and the loss curve
/// `out.loss.png`; at the end it writes `out`.
#[allow(clippy::too_many_arguments)]
pub fn fit(
    net: OccNet,
    optim: ModuleOptimizer,
    record: &mut TrainingRecord,
    frames: &[Frame],
    rig: &Rig,
    out: &Path,
    device: &Device,
    progress: &mut dyn Progress,
) -> Result<OccNet> {
    let factors = net.config.factors();
    let grid = net.config.grid;
    let (seed, jitter, weights, peak) = (
        record.seed,
        record.model.jitter,
        record.model.class_weights,
        record.learning_rate,
    );
    let total_steps = record.epochs * frames.len();
    let epochs = record.epochs;
    let epoch = |(mut net, mut optim): (OccNet, ModuleOptimizer),
                 epoch: usize,
                 progress: &mut dyn Progress|
     -> Result<((OccNet, ModuleOptimizer), f64)> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let mut order: Vec<usize> = (0..frames.len()).collect();
        order.shuffle(&mut rng);
        progress.epoch_start(epoch, epochs, order.len(), "");
        let mut sum = 0.0;
        for (n, &i) in order.iter().enumerate() {
            let f = &frames[i];
            let jitter: Vec<Jitter> = (0..f.views.count)
                .map(|_| Jitter::random(&mut rng, jitter))
                .collect();
            let images = f.views.tensor(Some(&jitter), device);
            let targets = Targets::new(&f.labels, grid, &factors, &weights, device);
            let lr = learning_rate(peak, epoch * frames.len() + n, total_steps);
            let (m, l) = train_step(net, &mut optim, images, rig, &targets, lr).map_err(|e| {
                PerceiveError::Input(format!("episode {} frame {}: {e}", f.at.0, f.at.1))
            })?;
            net = m;
            sum += l;
            progress.sample(sum / (n + 1) as f64);
        }
        Ok(((net, optim), sum / order.len().max(1) as f64))
    };
    let save = |path: &Path,
                (net, optim): &(OccNet, ModuleOptimizer),
                record: &TrainingRecord,
                checkpoint: bool|
     -> Result<()> {
        let state = checkpoint.then(|| optimizer_state(optim)).transpose()?;
        file::save(path, net, record, state.as_deref())
    };
    let (net, _) = run_epochs((net, optim), record, out, progress, epoch, save)?;
    Ok(net)
}

/// One optimisation step on one frame: the model and the frame's loss.
pub fn train_step(
    mut net: OccNet,
    optim: &mut ModuleOptimizer,
    images: Tensor<4>,
    rig: &Rig,
    targets: &Targets,
    lr: f64,
) -> Result<(OccNet, f64)> {
    let out = net.module.forward(images, rig);
    let (loss, _) = total_loss(&out, targets);
    let value: Vec<f32> = loss
        .clone()
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map_err(|e| PerceiveError::Input(format!("{e:?}")))?;
    let value = value[0] as f64;
    if !value.is_finite() {
        return Err(PerceiveError::Input(format!("the loss is {value}")));
    }
    let grads = GradientsParams::from_grads(loss.backward(), &net.module);
    net.module = optim.step(lr, net.module, grads);
    Ok((net, value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_favour_rare_classes() {
        let w = class_weights(&[930, 36, 7, 25]);
        assert_eq!(w[0], 1.0);
        assert!(w[2] > w[3] && w[3] > w[1] && w[1] > 1.0, "{w:?}");
    }

    #[test]
    fn schedule_ends_at_a_tenth() {
        assert_eq!(learning_rate(1.0, 0, 10), 1.0);
        assert!((learning_rate(1.0, 10, 10) - 0.1).abs() < 1e-12);
    }
}

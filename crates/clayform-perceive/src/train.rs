//! One training step, the learning-rate schedule and the class weights.

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::Tensor;

use crate::OccNet;
use crate::error::{PerceiveError, Result};
use crate::geometry::Rig;
use crate::loss::{Targets, total_loss};
use crate::model::CLASSES;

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

/// Cosine decay from `peak` to `peak / 10` over `total` steps.
pub fn learning_rate(peak: f64, step: usize, total: usize) -> f64 {
    let t = step as f64 / total.max(1) as f64;
    peak * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos()))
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

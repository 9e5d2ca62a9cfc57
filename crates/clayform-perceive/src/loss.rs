//! Supervision (SurroundOcc): at every scale, weighted cross-entropy plus MonoScene's
//! scene-class affinity losses — per class, −log of precision, recall and specificity of the
//! predicted probabilities (`sem_scal`), and the same for occupied vs empty (`geo_scal`) —
//! which reward getting each class's extent right rather than its majority voxels. Scales
//! weigh 1, ½, ¼, … from the full grid down (the paper: 1, 0.5, 0.25, 0.125 over four scales).

use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::model::{CLASSES, Outputs};

/// Labels of the grid downsampled by `factor`: a coarse voxel is empty only if all its voxels
/// are; otherwise it takes the most frequent non-empty class among them (ties: the lower
/// class). 255 (ignore) counts as nothing; a coarse voxel of ignored voxels only is ignored.
pub fn downsample_labels(labels: &[u8], dims: [usize; 3], factor: usize) -> Vec<u8> {
    let d = [dims[0] / factor, dims[1] / factor, dims[2] / factor];
    let mut out = vec![0u8; d[0] * d[1] * d[2]];
    for i in 0..d[0] {
        for j in 0..d[1] {
            for k in 0..d[2] {
                let mut n = [0usize; CLASSES];
                let mut ignored = 0;
                for a in 0..factor {
                    for b in 0..factor {
                        for c in 0..factor {
                            let x = ((i * factor + a) * dims[1] + j * factor + b) * dims[2]
                                + k * factor
                                + c;
                            match labels[x] as usize {
                                l if l < CLASSES => n[l] += 1,
                                _ => ignored += 1,
                            }
                        }
                    }
                }
                let best = (1..CLASSES).fold(0, |best, c| {
                    if n[c] > 0 && (best == 0 || n[c] > n[best]) {
                        c
                    } else {
                        best
                    }
                });
                out[(i * d[1] + j) * d[2] + k] = if best == 0 && ignored == factor.pow(3) {
                    255
                } else {
                    best as u8
                };
            }
        }
    }
    out
}

/// One frame's labels at every supervised scale, as the loss needs them.
#[derive(Clone, Debug)]
pub struct Targets {
    /// Per scale (coarse to fine): labels `[N]` (ignored voxels hold class 0, masked out).
    pub labels: Vec<Tensor<1, Int>>,
    /// Per scale: one-hot `[N, CLASSES]`, zero rows where ignored.
    pub one_hot: Vec<Tensor<2>>,
    /// Per scale: the cross-entropy weight of every voxel `[N]` (its class's, 0 if ignored).
    pub weight: Vec<Tensor<1>>,
}

impl Targets {
    /// From the full-grid labels, for outputs at `factors` (coarse to fine).
    pub fn new(
        labels: &[u8],
        dims: [usize; 3],
        factors: &[usize],
        class_weights: &[f32; CLASSES],
        device: &Device,
    ) -> Targets {
        let mut t = Targets {
            labels: Vec::new(),
            one_hot: Vec::new(),
            weight: Vec::new(),
        };
        for &f in factors {
            let l = if f == 1 {
                labels.to_vec()
            } else {
                downsample_labels(labels, dims, f)
            };
            let n = l.len();
            let mut oh = vec![0f32; n * CLASSES];
            let mut w = vec![0f32; n];
            let mut idx = vec![0i64; n];
            for (v, &c) in l.iter().enumerate() {
                if (c as usize) < CLASSES {
                    oh[v * CLASSES + c as usize] = 1.0;
                    w[v] = class_weights[c as usize];
                    idx[v] = c as i64;
                }
            }
            t.labels
                .push(Tensor::from_data(TensorData::new(idx, [n]), device));
            t.one_hot
                .push(Tensor::from_data(TensorData::new(oh, [n, CLASSES]), device));
            t.weight
                .push(Tensor::from_data(TensorData::new(w, [n]), device));
        }
        t
    }
}

/// `[CLASSES, X, Y, Z]` → `[N, CLASSES]`.
pub fn flat(logits: &Tensor<4>) -> Tensor<2> {
    let [c, x, y, z] = logits.dims();
    logits.clone().reshape([c, x * y * z]).transpose()
}

fn neg_log(x: Tensor<1>) -> Tensor<1> {
    x.clamp(1e-6, 1.0).log().neg()
}

/// The loss terms of one scale.
#[derive(Clone, Debug)]
pub struct ScaleLoss {
    /// Weighted cross-entropy (mean over non-ignored voxels, by weight).
    pub ce: Tensor<1>,
    /// Semantic scene-class affinity.
    pub sem_scal: Tensor<1>,
    /// Geometric scene-class affinity.
    pub geo_scal: Tensor<1>,
}

/// The loss terms of one scale's logits `[N, CLASSES]`.
pub fn scale_loss(
    logits: Tensor<2>,
    labels: &Tensor<1, Int>,
    one_hot: &Tensor<2>,
    weight: &Tensor<1>,
) -> ScaleLoss {
    let [n, _] = logits.dims();
    let logp = log_softmax(logits.clone(), 1);
    let picked = logp.gather(1, labels.clone().reshape([n, 1])).reshape([n]);
    let wsum = weight.clone().sum().clamp_min(1e-6);
    let ce = (picked * weight.clone()).sum().neg() / wsum;
    let p = softmax(logits, 1);
    let mask = one_hot.clone().sum_dim(1); // [N, 1]: 0 where ignored
    let p = p * mask.clone();
    // Per class: precision, recall, specificity of the soft prediction; classes absent from
    // the frame contribute only their specificity (MonoScene skips their precision and
    // recall).
    let tp = (p.clone() * one_hot.clone()).sum_dim(0).reshape([CLASSES]);
    let pred = p.clone().sum_dim(0).reshape([CLASSES]);
    let truth = one_hot.clone().sum_dim(0).reshape([CLASSES]);
    let valid = mask.clone().sum().reshape([1]);
    let tn = ((mask.clone() - p.clone()) * (mask.clone() - one_hot.clone()))
        .sum_dim(0)
        .reshape([CLASSES]);
    let present: Vec<f32> = truth
        .to_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("a float tensor");
    let present = Tensor::<1>::from_data(
        TensorData::new(
            present
                .iter()
                .map(|&t| if t > 0.0 { 1.0f32 } else { 0.0 })
                .collect(),
            [CLASSES],
        ),
        &tp.device(),
    );
    let precision = neg_log(tp.clone() / pred.clamp_min(1e-6));
    let recall = neg_log(tp / truth.clone().clamp_min(1e-6));
    let specificity = neg_log(tn / (valid.clone() - truth).clamp_min(1e-6));
    let sem_scal = ((precision + recall) * present + specificity).sum() / CLASSES as f32;
    // Occupied vs empty.
    let empty_p = p.clone().slice([0..n, 0..1]).reshape([n]);
    let occupied_p = mask.clone().reshape([n]) - empty_p.clone();
    let occupied_t = mask.reshape([n]) - one_hot.clone().slice([0..n, 0..1]).reshape([n]);
    let inter = (occupied_p.clone() * occupied_t.clone()).sum();
    let geo_scal = neg_log(inter.clone() / occupied_p.sum().clamp_min(1e-6))
        + neg_log(inter / occupied_t.clone().sum().clamp_min(1e-6))
        + neg_log(
            (empty_p * (occupied_t.clone().neg() + 1.0)).sum()
                / (valid - occupied_t.sum()).clamp_min(1e-6),
        );
    ScaleLoss {
        ce,
        sem_scal,
        geo_scal,
    }
}

/// Weight of each supervised scale, coarse to fine: 1 for the full grid, halved per scale.
pub fn scale_weights(scales: usize) -> Vec<f32> {
    (0..scales)
        .map(|i| 0.5f32.powi((scales - 1 - i) as i32))
        .collect()
}

/// The total loss of one frame and its full-grid terms (for the progress line).
pub fn total_loss(outputs: &Outputs, targets: &Targets) -> (Tensor<1>, ScaleLoss) {
    let w = scale_weights(outputs.logits.len());
    let mut total: Option<Tensor<1>> = None;
    let mut last = None;
    for (s, l) in outputs.logits.iter().enumerate() {
        let t = scale_loss(
            flat(l),
            &targets.labels[s],
            &targets.one_hot[s],
            &targets.weight[s],
        );
        let v = (t.ce.clone() + t.sem_scal.clone() + t.geo_scal.clone()).mul_scalar(w[s]);
        total = Some(match total {
            Some(a) => a + v,
            None => v,
        });
        last = Some(t);
    }
    (
        total.expect("at least one scale"),
        last.expect("at least one scale"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsampling_keeps_any_occupied_voxel() {
        // 2 x 2 x 2 → 1: one plasticine voxel among empties makes the coarse voxel plasticine;
        // two plane voxels outvote it.
        let mut l = vec![0u8; 8];
        l[3] = 1;
        assert_eq!(downsample_labels(&l, [2, 2, 2], 2), vec![1]);
        l[0] = 3;
        l[5] = 3;
        assert_eq!(downsample_labels(&l, [2, 2, 2], 2), vec![3]);
        assert_eq!(downsample_labels(&[255; 8], [2, 2, 2], 2), vec![255]);
        assert_eq!(downsample_labels(&[0; 8], [2, 2, 2], 2), vec![0]);
    }

    #[test]
    fn scale_weights_halve() {
        assert_eq!(scale_weights(4), vec![0.125, 0.25, 0.5, 1.0]);
    }
}

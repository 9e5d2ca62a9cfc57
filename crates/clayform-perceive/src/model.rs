//! The occupancy network (paper Sec. III-B, SurroundOcc's structure).
//!
//! - A ResNet-style image backbone (a stride-2 stem, then per stage a stride-2 convolution and a
//!   basic residual block; group norm) shared by the views, and an FPN: levels at strides 2, 4, 8.
//! - Per 3D scale (coarse to fine) a learned query per voxel. Its centre, projected into every
//!   view, is the reference point of a spatial cross-attention averaged over the views that see
//!   the point: deformable (learned offsets around it on each FPN level it reads, learned
//!   softmax weights, bilinear samples — `grid_sample`'s, by row gathers) or, where 50 000
//!   queries make that too dear for two cores, the reference point's nearest feature pixel.
//!   Then a residual feed-forward block and a 3D convolution block.
//! - A 3D deconvolution decoder: each scale's volume is the deconvolved coarser one plus its own;
//!   the last deconvolution reaches the full 100 × 100 × 40 grid.
//! - A class head (empty, plasticine, gripper, plane) at every scale, for per-scale supervision.

use burn::module::{Module, Param};
use burn::nn::conv::{
    Conv2d, Conv2dConfig, Conv3d, Conv3dConfig, ConvTranspose3d, ConvTranspose3dConfig,
};
use burn::nn::{
    GroupNorm, GroupNormConfig, Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig,
    PaddingConfig2d, PaddingConfig3d,
};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::error::{PerceiveError, Result};
use crate::geometry::{Rig, ScaleRefs};
use crate::sampling::{HostFeatures, bilinear_sum, nearest_sum};
use rayon::prelude::*;

/// Semantic classes of the grid (DESIGN.md): empty, plasticine, gripper, operating plane.
pub const CLASSES: usize = 4;

/// One 3D scale of the network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScaleConfig {
    /// Downsampling factor of the grid (4: 25 × 25 × 10 voxels of 8 mm).
    pub factor: usize,
    /// Channels of its queries and volume.
    pub channels: usize,
    /// FPN levels its attention reads (0: stride 2, 1: stride 4, 2: stride 8).
    pub levels: Vec<usize>,
    /// Deformable (learned offsets and weights, bilinear) or reference-point attention (the
    /// nearest feature pixel of each view's reference point only: what 50 000 queries afford
    /// on two cores).
    pub deformable: bool,
}

/// The network's shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OccNetConfig {
    /// Preset name it was built from.
    pub preset: String,
    /// Views (the four upper cameras).
    pub views: usize,
    /// Network input `[width, height]`; views are resampled to it.
    pub image: [usize; 2],
    /// Backbone channels at strides 2, 4, 8.
    pub backbone: [usize; 3],
    /// FPN channels.
    pub fpn: usize,
    /// 3D scales, coarse to fine (factors strictly decreasing, each half the previous).
    pub scales: Vec<ScaleConfig>,
    /// Channels of the full-resolution volume.
    pub full: usize,
    /// Sampling points per FPN level per query.
    pub points: usize,
    /// The grid, voxels per axis.
    pub grid: [usize; 3],
}

impl OccNetConfig {
    /// `cpu` (sized to train on two cores) or `gpu` (wider, closer to the paper's).
    pub fn preset(name: &str) -> Result<OccNetConfig> {
        let scales = |c: [usize; 2], levels: (Vec<usize>, Vec<usize>)| {
            vec![
                ScaleConfig {
                    factor: 4,
                    channels: c[0],
                    levels: levels.0.clone(),
                    deformable: true,
                },
                ScaleConfig {
                    factor: 2,
                    channels: c[1],
                    levels: levels.1.clone(),
                    deformable: false,
                },
            ]
        };
        Ok(match name {
            "cpu" => OccNetConfig {
                preset: name.into(),
                views: 4,
                image: [160, 120],
                backbone: [16, 32, 64],
                fpn: 32,
                scales: scales([32, 16], (vec![1], vec![0])),
                full: 8,
                points: 4,
                grid: [100, 100, 40],
            },
            "gpu" => OccNetConfig {
                preset: name.into(),
                views: 4,
                image: [320, 240],
                backbone: [32, 64, 128],
                fpn: 64,
                scales: scales([64, 32], (vec![1, 2], vec![0])),
                full: 16,
                points: 8,
                grid: [100, 100, 40],
            },
            other => {
                return Err(PerceiveError::Input(format!(
                    "unknown preset `{other}` (cpu, gpu)"
                )));
            }
        })
    }

    /// Downsampling factors of the supervised outputs, coarse to fine (the last is 1).
    pub fn factors(&self) -> Vec<usize> {
        self.scales
            .iter()
            .map(|s| s.factor)
            .chain(std::iter::once(1))
            .collect()
    }

    /// Downsampling factors of the scales with queries (the rig's reference points), coarse to
    /// fine.
    pub fn query_factors(&self) -> Vec<usize> {
        self.scales.iter().map(|s| s.factor).collect()
    }

    /// Checks that the scales halve down to the full grid.
    pub fn check(&self) -> Result<()> {
        let f = self.factors();
        let ok = !self.scales.is_empty()
            && f.windows(2).all(|w| w[0] == 2 * w[1])
            && self
                .scales
                .iter()
                .all(|s| !s.levels.is_empty() && s.levels.iter().all(|&l| l < 3) && s.channels > 0)
            && self.grid.iter().all(|d| d % f[0] == 0)
            && self.views > 0
            && self.points > 0
            && self.image.iter().all(|&d| d % 8 == 0 && d > 0);
        if ok {
            Ok(())
        } else {
            Err(PerceiveError::Input(format!(
                "inconsistent occupancy network configuration: {self:?}"
            )))
        }
    }
}

/// 3 × 3 convolution (stride 1 or 2) → group norm → ReLU.
#[derive(Module, Debug)]
pub struct ConvNorm {
    conv: Conv2d,
    norm: GroupNorm,
}

fn groups(c: usize) -> usize {
    if c.is_multiple_of(8) { 8 } else { 1 }
}

impl ConvNorm {
    fn new(c_in: usize, c_out: usize, stride: usize, device: &Device) -> Self {
        ConvNorm {
            conv: Conv2dConfig::new([c_in, c_out], [3, 3])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .with_bias(false)
                .init(device),
            norm: GroupNormConfig::new(groups(c_out), c_out).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.norm.forward(self.conv.forward(x)))
    }
}

/// ResNet's basic block: `relu(x + norm(conv(relu(norm(conv(x))))))`.
#[derive(Module, Debug)]
pub struct BasicBlock {
    a: ConvNorm,
    conv: Conv2d,
    norm: GroupNorm,
}

impl BasicBlock {
    fn new(c: usize, device: &Device) -> Self {
        BasicBlock {
            a: ConvNorm::new(c, c, 1, device),
            conv: Conv2dConfig::new([c, c], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .with_bias(false)
                .init(device),
            norm: GroupNormConfig::new(groups(c), c).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = self
            .norm
            .forward(self.conv.forward(self.a.forward(x.clone())));
        relu(x + y)
    }
}

/// The image backbone and its feature pyramid.
#[derive(Module, Debug)]
pub struct Backbone {
    stem: ConvNorm,
    down4: ConvNorm,
    block4: BasicBlock,
    down8: ConvNorm,
    block8: BasicBlock,
    lateral: Vec<Conv2d>,
    smooth: Vec<Conv2d>,
}

fn up2(x: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Nearest).with_output_size([2 * h, 2 * w]),
    )
}

impl Backbone {
    fn new(c: &OccNetConfig, device: &Device) -> Self {
        let [c2, c4, c8] = c.backbone;
        let lateral = [c2, c4, c8]
            .iter()
            .map(|&ci| Conv2dConfig::new([ci, c.fpn], [1, 1]).init(device))
            .collect();
        let smooth = (0..3)
            .map(|_| {
                Conv2dConfig::new([c.fpn, c.fpn], [3, 3])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init(device)
            })
            .collect();
        Backbone {
            stem: ConvNorm::new(3, c2, 2, device),
            down4: ConvNorm::new(c2, c4, 2, device),
            block4: BasicBlock::new(c4, device),
            down8: ConvNorm::new(c4, c8, 2, device),
            block8: BasicBlock::new(c8, device),
            lateral,
            smooth,
        }
    }

    /// Images `[V, 3, H, W]` → FPN levels `[V, fpn, H/s, W/s]` for s = 2, 4, 8.
    pub fn forward(&self, images: Tensor<4>) -> Vec<Tensor<4>> {
        let f2 = self.stem.forward(images);
        let f4 = self.block4.forward(self.down4.forward(f2.clone()));
        let f8 = self.block8.forward(self.down8.forward(f4.clone()));
        let p8 = self.lateral[2].forward(f8);
        let p4 = self.lateral[1].forward(f4) + up2(p8.clone());
        let p2 = self.lateral[0].forward(f2) + up2(p4.clone());
        vec![
            self.smooth[0].forward(p2),
            self.smooth[1].forward(p4),
            self.smooth[2].forward(p8),
        ]
    }
}

/// Deformable spatial cross-attention of one scale's queries into the views, with its
/// feed-forward block.
#[derive(Module, Debug)]
pub struct CrossAttention {
    value: Vec<Conv2d>,
    offsets: Linear,
    weights: Linear,
    out: Linear,
    norm1: LayerNorm,
    ffn1: Linear,
    ffn2: Linear,
    norm2: LayerNorm,
    levels: Vec<usize>,
    points: usize,
    deformable: bool,
}

impl CrossAttention {
    fn new(s: &ScaleConfig, fpn: usize, points: usize, device: &Device) -> Self {
        let c = s.channels;
        let l = s.levels.len();
        // Offsets start as a ring of `points` points one feature pixel around the reference
        // point on every level (Deformable DETR's initialisation), the weights uniform.
        let mut bias = Vec::with_capacity(l * points * 2);
        for _ in 0..l {
            for p in 0..points {
                let a = std::f64::consts::TAU * p as f64 / points as f64;
                bias.push(a.cos() as f32);
                bias.push(a.sin() as f32);
            }
        }
        let mut offsets = LinearConfig::new(c, l * points * 2)
            .with_initializer(Initializer::Zeros)
            .init(device);
        offsets.bias = Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(bias, [l * points * 2]),
            device,
        )));
        CrossAttention {
            value: s
                .levels
                .iter()
                .map(|_| Conv2dConfig::new([fpn, c], [1, 1]).init(device))
                .collect(),
            offsets,
            weights: LinearConfig::new(c, l * points)
                .with_initializer(Initializer::Zeros)
                .init(device),
            out: LinearConfig::new(c, c).init(device),
            norm1: LayerNormConfig::new(c).init(device),
            ffn1: LinearConfig::new(c, 2 * c).init(device),
            ffn2: LinearConfig::new(2 * c, c).init(device),
            norm2: LayerNormConfig::new(c).init(device),
            levels: s.levels.clone(),
            points,
            deformable: s.deformable,
        }
    }

    /// Queries `[Q, C]` → updated queries `[Q, C]`.
    /// With `host`, the samples are gathered on the host (inference: the same values, no
    /// gradients).
    fn forward(
        &self,
        query: Tensor<2>,
        fpn: &[Tensor<4>],
        refs: &ScaleRefs,
        host: bool,
    ) -> Tensor<2> {
        let [q, c] = query.dims();
        let (l, p) = (self.levels.len(), self.points);
        let device = query.device();
        let v = refs.mean_weight.len() / q;
        let mut acc: Option<Tensor<2>> = None;
        // Offsets `[Q, L, P, 2]` and weights `[Q, L, P]`, for a deformable attention.
        let deform = self.deformable.then(|| {
            (
                self.offsets.forward(query.clone()).reshape([q, l, p, 2]),
                softmax(self.weights.forward(query.clone()), 1).reshape([q, l, p]),
            )
        });
        for (i, &level) in self.levels.iter().enumerate() {
            let values = self.value[i].forward(fpn[level].clone());
            let r = match &deform {
                Some((off, w)) => {
                    let [_, _, h, wd] = values.dims();
                    // Reference points in this level's pixels, plus the offsets (in pixels).
                    let scale = Tensor::<3>::from_data(
                        TensorData::new(vec![wd as f32 / 2.0, h as f32 / 2.0], [1, 1, 2]),
                        &device,
                    );
                    let at = ((refs.uv_tensor.clone() + 1.0) * scale - 0.5).reshape([v, q, 1, 2]);
                    let o = off
                        .clone()
                        .slice([0..q, i..i + 1, 0..p, 0..2])
                        .reshape([1, q, p, 2]);
                    let pos = (at + o).reshape([v, q * p, 2]);
                    let wl = w.clone().slice([0..q, i..i + 1, 0..p]).reshape([1, q, p]);
                    let weight = (refs.mean_weight_tensor.clone().reshape([v, q, 1]) * wl)
                        .reshape([v, q * p]);
                    let sampled = if host {
                        let pos = host_vec(pos);
                        let weight = host_vec(weight);
                        let out = HostFeatures::new(values).bilinear_sum(&pos, &weight);
                        Tensor::<2>::from_data(TensorData::new(out, [q * p, c]), &device)
                    } else {
                        bilinear_sum(values, pos, weight)
                    };
                    sampled.reshape([q, p, c]).sum_dim(1).reshape([q, c])
                }
                None if host => {
                    let out = HostFeatures::new(values).nearest_sum(&refs.uv, &refs.mean_weight);
                    Tensor::<2>::from_data(TensorData::new(out, [q, c]), &device)
                }
                None => nearest_sum(values, &refs.uv, &refs.mean_weight),
            };
            acc = Some(match acc {
                Some(a) => a + r,
                None => r,
            });
        }
        let mean = acc.expect("a scale reads at least one level");
        if host {
            let out = self.host_block(&host_vec(query), &host_vec(mean), c);
            return Tensor::<2>::from_data(TensorData::new(out, [q, c]), &device);
        }
        let x = self.norm1.forward(query + self.out.forward(mean));
        let y = self.ffn2.forward(relu(self.ffn1.forward(x.clone())));
        self.norm2.forward(x + y)
    }

    /// The residual output and feed-forward block after the sampling, one query at a time on
    /// the host: `norm2(x + ffn2(relu(ffn1(x))))` with `x = norm1(query + out(mean))`, queries
    /// and means `[Q, C]` row-major. Equal to the tensor path (test); on 50 000 queries the
    /// tensor path's ten passes over the whole `[Q, 2C]` take 9–11 ms, this 5 ms.
    fn host_block(&self, query: &[f32], mean: &[f32], c: usize) -> Vec<f32> {
        let out = HostLinear::of(&self.out);
        let (ffn1, ffn2) = (HostLinear::of(&self.ffn1), HostLinear::of(&self.ffn2));
        let (norm1, norm2) = (
            HostLayerNorm::of(&self.norm1),
            HostLayerNorm::of(&self.norm2),
        );
        let mut result = vec![0f32; query.len()];
        let p = BlockParams {
            out: &out,
            ffn1: &ffn1,
            ffn2: &ffn2,
            norm1: &norm1,
            norm2: &norm2,
        };
        result
            .par_chunks_mut(256 * c)
            .zip(query.par_chunks(256 * c).zip(mean.par_chunks(256 * c)))
            .for_each(|(res, (qs, ms))| {
                wide(|| match (c, ffn1.d_out) {
                    (16, 32) => block_rows::<16, 32>(&p, res, qs, ms),
                    (32, 64) => block_rows::<32, 64>(&p, res, qs, ms),
                    (64, 128) => block_rows::<64, 128>(&p, res, qs, ms),
                    _ => block_rows_any(&p, c, res, qs, ms),
                })
            });
        result
    }
}

/// The parameters of [`CrossAttention::host_block`] on the host.
struct BlockParams<'a> {
    out: &'a HostLinear,
    ffn1: &'a HostLinear,
    ffn2: &'a HostLinear,
    norm1: &'a HostLayerNorm,
    norm2: &'a HostLayerNorm,
}

/// [`CrossAttention::host_block`] on rows of `C` channels with `H` hidden ones, sizes known
/// at compile time: each row's vectors stay in registers (with AVX2, 4.5–5.6 ms for 50 000 rows
/// of 16 channels, where the general loops of [`block_rows_any`] without it took 8.6–9.5 ms).
#[inline(always)]
fn block_rows<const C: usize, const H: usize>(
    p: &BlockParams<'_>,
    res: &mut [f32],
    qs: &[f32],
    ms: &[f32],
) {
    #[inline(always)]
    fn linear<const I: usize, const O: usize>(l: &HostLinear, x: &[f32; I]) -> [f32; O] {
        let mut y = [0f32; O];
        y.copy_from_slice(&l.bias);
        let (rows, _) = l.weight.as_chunks::<O>();
        for (&xi, row) in x.iter().zip(rows) {
            for (y, &w) in y.iter_mut().zip(row) {
                *y += xi * w;
            }
        }
        y
    }
    let (res, _) = res.as_chunks_mut::<C>();
    let (qs, _) = qs.as_chunks::<C>();
    let (ms, _) = ms.as_chunks::<C>();
    for ((r, q), m) in res.iter_mut().zip(qs).zip(ms) {
        let mut x: [f32; C] = linear(p.out, m);
        for (x, q) in x.iter_mut().zip(q) {
            *x += q;
        }
        p.norm1.apply(&mut x);
        let mut h: [f32; H] = linear(p.ffn1, &x);
        for h in h.iter_mut() {
            *h = h.max(0.0);
        }
        let y: [f32; C] = linear(p.ffn2, &h);
        for (x, y) in x.iter_mut().zip(&y) {
            *x += y;
        }
        p.norm2.apply(&mut x);
        *r = x;
    }
}

/// [`block_rows`] for any width.
#[inline(always)]
fn block_rows_any(p: &BlockParams<'_>, c: usize, res: &mut [f32], qs: &[f32], ms: &[f32]) {
    let mut hidden = vec![0f32; p.ffn1.d_out];
    let mut y = vec![0f32; c];
    for ((r, q), m) in res.chunks_mut(c).zip(qs.chunks(c)).zip(ms.chunks(c)) {
        p.out.apply(m, r);
        for (r, q) in r.iter_mut().zip(q) {
            *r += q;
        }
        p.norm1.apply(r);
        p.ffn1.apply(r, &mut hidden);
        for h in hidden.iter_mut() {
            *h = h.max(0.0);
        }
        p.ffn2.apply(&hidden, &mut y);
        for (r, y) in r.iter_mut().zip(&y) {
            *r += y;
        }
        p.norm2.apply(r);
    }
}

/// Runs `f` compiled for AVX2 where the processor has it (the build targets baseline x86-64,
/// whose 4-lane SSE halves the host kernels' speed), else as built. The same operations in
/// the same order either way: the results are identical.
#[inline(always)]
fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor was just found to support AVX2.
            return unsafe { avx2(f) };
        }
    }
    f()
}

/// A [`Linear`]'s parameters on the host: weight `[in, out]` row-major (burn's row layout),
/// bias `[out]`.
struct HostLinear {
    weight: Vec<f32>,
    bias: Vec<f32>,
    d_out: usize,
}

impl HostLinear {
    fn of(layer: &Linear) -> Self {
        let w = layer.weight.val();
        let [_, d_out] = w.dims();
        HostLinear {
            weight: host_vec(w),
            bias: layer
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; d_out], |b| host_vec(b.val())),
            d_out,
        }
    }

    /// `out = x · W + b`.
    #[inline(always)]
    fn apply(&self, x: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&self.bias);
        for (&xi, row) in x.iter().zip(self.weight.chunks_exact(self.d_out)) {
            for (o, &w) in out.iter_mut().zip(row) {
                *o += xi * w;
            }
        }
    }
}

/// A [`LayerNorm`]'s parameters on the host.
struct HostLayerNorm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
    epsilon: f32,
}

impl HostLayerNorm {
    fn of(norm: &LayerNorm) -> Self {
        let gamma = host_vec(norm.gamma.val());
        let d = gamma.len();
        HostLayerNorm {
            beta: norm
                .beta
                .as_ref()
                .map_or_else(|| vec![0.0; d], |b| host_vec(b.val())),
            gamma,
            // Private in burn's module; ours are all built with the config's default.
            epsilon: LayerNormConfig::new(d).epsilon as f32,
        }
    }

    /// Normalises `x` in place (biased variance, as burn).
    #[inline(always)]
    fn apply(&self, x: &mut [f32]) {
        let n = x.len() as f32;
        let mean = x.iter().sum::<f32>() / n;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
        let inv = 1.0 / (var + self.epsilon).sqrt();
        for ((v, g), b) in x.iter_mut().zip(&self.gamma).zip(&self.beta) {
            *v = (*v - mean) * inv * g + b;
        }
    }
}

fn host_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("a float tensor")
}

/// A stride-2, size-2 transposed 3D convolution as the matrix product it is: every input
/// voxel's channels times `[C_in, C_out·8]` give its eight children (flex's general
/// `conv_transpose3d` takes 26 ms for the 16 → 8 channels into the full grid; this, 5 ms).
/// Returns the children `[Q, C_out, 8]` (child `a·4 + b·2 + c` at offset (a, b, c)), bias
/// included.
fn deconv_children(x: Tensor<5>, layer: &ConvTranspose3d) -> Tensor<3> {
    let [_, ci, nx, ny, nz] = x.dims();
    let w = layer.weight.val();
    let co = w.dims()[1];
    let q = nx * ny * nz;
    let y = x
        .reshape([ci, q])
        .transpose()
        .matmul(w.reshape([ci, co * 8]));
    let y = y.reshape([q, co, 8]);
    match &layer.bias {
        Some(b) => y + b.val().reshape([1, co, 1]),
        None => y,
    }
}

/// [`deconv_children`] arranged as the volume `[1, C_out, 2X, 2Y, 2Z]`: equal to
/// `layer.forward(x)` (test).
pub fn deconv(x: Tensor<5>, layer: &ConvTranspose3d) -> Tensor<5> {
    let [_, _, nx, ny, nz] = x.dims();
    let y = deconv_children(x, layer);
    let co = y.dims()[1];
    y.reshape([nx, ny, nz, co, 2, 2, 2])
        .permute([3, 0, 4, 1, 5, 2, 6])
        .reshape([1, co, 2 * nx, 2 * ny, 2 * nz])
}

/// 3 × 3 × 3 convolution → group norm → ReLU, with a residual connection.
#[derive(Module, Debug)]
pub struct Conv3dBlock {
    conv: Conv3d,
    norm: GroupNorm,
}

impl Conv3dBlock {
    fn new(c: usize, device: &Device) -> Self {
        Conv3dBlock {
            conv: Conv3dConfig::new([c, c], [3, 3, 3])
                .with_padding(PaddingConfig3d::Explicit(1, 1, 1))
                .with_bias(false)
                .init(device),
            norm: GroupNormConfig::new(groups(c), c).init(device),
        }
    }

    fn forward(&self, x: Tensor<5>) -> Tensor<5> {
        relu(x.clone() + self.norm.forward(self.conv.forward(x)))
    }

    /// [`Conv3dBlock::forward`] on the host for inference, channels last: `x` is `[X, Y, Z, C]`
    /// (a scale's queries as the attention returns them), and so is the result. `None` for a
    /// width without a compiled kernel (16 and 32 channels have one), or a norm without its
    /// affine parameters. Equal to the tensor path (test); at the `cpu` preset's 4 mm scale
    /// (50 000 voxels of 16 channels) flex's convolution and the group norm's separate passes
    /// took 20–25 ms, this 13–21 ms (the machine's noise; 345 M multiply-adds).
    fn forward_host(&self, x: &[f32], [nx, ny, nz]: [usize; 3]) -> Option<Vec<f32>> {
        let w = self.conv.weight.val(); // [C_out, C_in, 3, 3, 3]
        let [co, ci, kx, ky, kz] = w.dims();
        let (gamma, beta) = (self.norm.gamma.as_ref()?, self.norm.beta.as_ref()?);
        if co != ci || [kx, ky, kz] != [3, 3, 3] || !matches!(ci, 16 | 32) {
            return None;
        }
        let c = ci;
        let w = host_vec(w);
        // Taps `[27][C_in][C_out]`, tap (dx·3 + dy)·3 + dz.
        let mut taps = vec![0f32; 27 * c * c];
        for o in 0..c {
            for i in 0..c {
                for t in 0..27 {
                    taps[(t * c + i) * c + o] = w[(o * c + i) * 27 + t];
                }
            }
        }
        let mut y = vec![0f32; x.len()];
        y.par_chunks_mut(ny * nz * c)
            .enumerate()
            .for_each(|(sx, slab)| {
                wide(|| match c {
                    16 => conv3_slab::<16>(&taps, x, [nx, ny, nz], sx, slab),
                    _ => conv3_slab::<32>(&taps, x, [nx, ny, nz], sx, slab),
                })
            });
        // Group statistics over every voxel and the group's channels (f64 sums).
        let g = self.norm.num_groups;
        let per = c / g;
        let (sum, sq) = y
            .par_chunks(ny * nz * c)
            .map(|slab| {
                let (mut s, mut q) = (vec![0f64; c], vec![0f64; c]);
                for v in slab.chunks_exact(c) {
                    for ((s, q), &v) in s.iter_mut().zip(q.iter_mut()).zip(v) {
                        *s += v as f64;
                        *q += (v as f64) * (v as f64);
                    }
                }
                (s, q)
            })
            .reduce(
                || (vec![0f64; c], vec![0f64; c]),
                |(mut a, mut b), (s, q)| {
                    a.iter_mut().zip(&s).for_each(|(a, s)| *a += s);
                    b.iter_mut().zip(&q).for_each(|(b, q)| *b += q);
                    (a, b)
                },
            );
        let n = (y.len() / c * per) as f64;
        let (gamma, beta) = (host_vec(gamma.val()), host_vec(beta.val()));
        let (mut scale, mut shift) = (vec![0f32; c], vec![0f32; c]);
        for k in 0..g {
            let ch = k * per..(k + 1) * per;
            let mean = sum[ch.clone()].iter().sum::<f64>() / n;
            let var = (sq[ch.clone()].iter().sum::<f64>() / n - mean * mean).max(0.0);
            let inv = 1.0 / (var + self.norm.epsilon).sqrt();
            for j in ch {
                scale[j] = (inv * gamma[j] as f64) as f32;
                shift[j] = (beta[j] as f64 - mean * inv * gamma[j] as f64) as f32;
            }
        }
        y.par_chunks_mut(ny * nz * c)
            .zip(x.par_chunks(ny * nz * c))
            .for_each(|(ys, xs)| {
                for (yv, xv) in ys.chunks_exact_mut(c).zip(xs.chunks_exact(c)) {
                    for (j, (yv, &xv)) in yv.iter_mut().zip(xv).enumerate() {
                        *yv = (xv + *yv * scale[j] + shift[j]).max(0.0);
                    }
                }
            });
        Some(y)
    }
}

/// One x slab `sx` of a 3 × 3 × 3 convolution (padding 1, no bias) of the channels-last volume
/// `x` `[X, Y, Z, C]`, into `out` `[Y, Z, C]`; the taps `[27][C][C]`.
#[inline(always)]
fn conv3_slab<const C: usize>(
    taps: &[f32],
    x: &[f32],
    [nx, ny, nz]: [usize; 3],
    sx: usize,
    out: &mut [f32],
) {
    let (taps, _) = taps.as_chunks::<C>();
    let (x, _) = x.as_chunks::<C>();
    let (out, _) = out.as_chunks_mut::<C>();
    let range = |i: usize, n: usize| i.saturating_sub(1)..(i + 2).min(n);
    for sy in 0..ny {
        for sz in 0..nz {
            let mut acc = [0f32; C];
            for ix in range(sx, nx) {
                for iy in range(sy, ny) {
                    for iz in range(sz, nz) {
                        // Tap (dx, dy, dz) = (ix, iy, iz) − (sx, sy, sz) + 1.
                        let t = ((ix + 1 - sx) * 3 + (iy + 1 - sy)) * 3 + (iz + 1 - sz);
                        let v = &x[(ix * ny + iy) * nz + iz];
                        for (&vi, row) in v.iter().zip(&taps[t * C..(t + 1) * C]) {
                            for (a, &w) in acc.iter_mut().zip(row) {
                                *a += vi * w;
                            }
                        }
                    }
                }
            }
            out[sy * nz + sz] = acc;
        }
    }
}

/// One 3D scale: its queries, attention, 3D convolution and class head.
#[derive(Module, Debug)]
pub struct Scale {
    queries: Param<Tensor<2>>,
    attention: CrossAttention,
    conv: Conv3dBlock,
    head: Conv3d,
}

fn deconv_layer(c_in: usize, c_out: usize, device: &Device) -> ConvTranspose3d {
    ConvTranspose3dConfig::new([c_in, c_out], [2, 2, 2])
        .with_stride([2, 2, 2])
        .init(device)
}

fn head(c: usize, device: &Device) -> Conv3d {
    Conv3dConfig::new([c, CLASSES], [1, 1, 1]).init(device)
}

/// The whole network.
#[derive(Module, Debug)]
pub struct OccNetModule {
    backbone: Backbone,
    scales: Vec<Scale>,
    /// Deconvolutions into scales 1.. and into the full grid.
    ups: Vec<ConvTranspose3d>,
    full_head: Conv3d,
}

/// Class logits of every supervised scale, coarse to fine; the last is the full grid.
#[derive(Clone, Debug)]
pub struct Outputs {
    /// `[CLASSES, X, Y, Z]` per scale.
    pub logits: Vec<Tensor<4>>,
}

impl OccNetModule {
    /// A freshly initialised network.
    pub fn new(c: &OccNetConfig, device: &Device) -> Result<Self> {
        c.check()?;
        let scales = c
            .scales
            .iter()
            .map(|s| {
                let d = [
                    c.grid[0] / s.factor,
                    c.grid[1] / s.factor,
                    c.grid[2] / s.factor,
                ];
                Scale {
                    queries: Initializer::Normal {
                        mean: 0.0,
                        std: 1.0,
                    }
                    .init([d[0] * d[1] * d[2], s.channels], device),
                    attention: CrossAttention::new(s, c.fpn, c.points, device),
                    conv: Conv3dBlock::new(s.channels, device),
                    head: head(s.channels, device),
                }
            })
            .collect();
        let mut ups = Vec::new();
        for w in c.scales.windows(2) {
            ups.push(deconv_layer(w[0].channels, w[1].channels, device));
        }
        ups.push(deconv_layer(
            c.scales.last().expect("checked").channels,
            c.full,
            device,
        ));
        Ok(OccNetModule {
            backbone: Backbone::new(c, device),
            scales,
            ups,
            full_head: head(c.full, device),
        })
    }

    /// The finest scale's volume, and the coarser scales' logits if `heads`.
    fn volume(
        &self,
        images: Tensor<4>,
        rig: &Rig,
        host: bool,
        heads: bool,
    ) -> (Vec<Tensor<4>>, Tensor<5>) {
        let fpn = self.backbone.forward(images);
        let mut logits = Vec::with_capacity(self.scales.len() + 1);
        let mut volume: Option<Tensor<5>> = None;
        for (i, s) in self.scales.iter().enumerate() {
            let refs = &rig.scales[i];
            let [x, y, z] = refs.dims;
            let q = s.attention.forward(s.queries.val(), &fpn, refs, host);
            let [n, c] = q.dims();
            let on_host = host
                .then(|| s.conv.forward_host(&host_vec(q.clone()), [x, y, z]))
                .flatten();
            let own = match on_host {
                Some(v) => Tensor::<2>::from_data(TensorData::new(v, [n, c]), &q.device())
                    .transpose()
                    .reshape([1, c, x, y, z]),
                None => s.conv.forward(q.transpose().reshape([1, c, x, y, z])),
            };
            let v = match volume {
                Some(coarse) => relu(deconv(coarse, &self.ups[i - 1]) + own),
                None => own,
            };
            if heads {
                logits.push(s.head.forward(v.clone()).reshape([CLASSES, x, y, z]));
            }
            volume = Some(v);
        }
        (logits, volume.expect("checked: at least one scale"))
    }

    /// Images `[V, 3, H, W]` (normalised) seen from `rig` → logits of every scale.
    pub fn forward(&self, images: Tensor<4>, rig: &Rig) -> Outputs {
        let (mut logits, volume) = self.volume(images, rig, false, true);
        let full = relu(deconv(
            volume,
            self.ups.last().expect("one deconvolution per scale"),
        ));
        let [_, _, x, y, z] = full.dims();
        logits.push(self.full_head.forward(full).reshape([CLASSES, x, y, z]));
        Outputs { logits }
    }

    /// The full grid's logits only, `[N, CLASSES]` on the host in grid order (x-major, z
    /// fastest): [`OccNetModule::forward`]'s last output by a faster path for inference —
    /// samples gathered on the host, no coarse heads, the attention's feed-forward blocks, the
    /// 3D convolution blocks, the last deconvolution and the head on the host.
    pub fn infer(&self, images: Tensor<4>, rig: &Rig) -> Vec<f32> {
        let (_, volume) = self.volume(images, rig, true, false);
        let [_, ci, nx, ny, nz] = volume.dims();
        // The finest scale's voxels `[C_in, Q]` on the host; for each, the last deconvolution
        // (`[C_in] · [C_in, C_out·8]`, ReLU) gives its eight children's channels and the
        // 1 × 1 × 1 head their logits, written straight to their places in the grid, one x
        // slab of the finest scale (two of the full grid) per task. As burn operations (the
        // product, the ReLU, the children to the host, then the head) this took 15–19 ms; now
        // 4–9 ms.
        let q = nx * ny * nz;
        let voxels = host_vec(volume); // [C_in, Q]
        let up = self.ups.last().expect("one per scale");
        let wd = host_vec(up.weight.val()); // [C_in, C_out, 2, 2, 2]
        let co8 = wd.len() / ci;
        let co = co8 / 8;
        let bd = match &up.bias {
            Some(b) => host_vec(b.val()),
            None => vec![0.0; co],
        };
        let wh = host_vec(self.full_head.weight.val()); // [CLASSES, C_out, 1, 1, 1]
        let bh = match &self.full_head.bias {
            Some(b) => host_vec(b.val()),
            None => vec![0.0; CLASSES],
        };
        let (fy, fz) = (2 * ny, 2 * nz);
        let mut out = vec![0f32; 8 * q * CLASSES];
        out.par_chunks_mut(2 * fy * fz * CLASSES)
            .enumerate()
            .for_each(|(i, slabs)| {
                wide(|| {
                    let mut children = vec![0f32; co8];
                    for j in 0..ny {
                        for k in 0..nz {
                            let p = (i * ny + j) * nz + k;
                            // children[o·8 + child] = bias[o] + Σ_c v[c]·W[c, o, child]
                            for (o, ch) in children.chunks_exact_mut(8).enumerate() {
                                ch.fill(bd[o]);
                            }
                            for (c, row) in wd.chunks_exact(co8).enumerate() {
                                let v = voxels[c * q + p];
                                for (ch, &w) in children.iter_mut().zip(row) {
                                    *ch += v * w;
                                }
                            }
                            for ch in children.iter_mut() {
                                *ch = ch.max(0.0);
                            }
                            // logits[l][child] = bias[l] + Σ_o W[l, o]·children[o·8 + child],
                            // the eight children at once.
                            let (by_channel, _) = children.as_chunks::<8>();
                            let mut logits = [[0f32; 8]; CLASSES];
                            for (l, acc) in logits.iter_mut().enumerate() {
                                *acc = [bh[l]; 8];
                                for (&w, ch) in wh[l * co..(l + 1) * co].iter().zip(by_channel) {
                                    for (a, &c) in acc.iter_mut().zip(ch) {
                                        *a += w * c;
                                    }
                                }
                            }
                            for child in 0..8 {
                                let (a, b, c) = (child / 4, (child / 2) % 2, child % 2);
                                let dst = ((a * fy + 2 * j + b) * fz + 2 * k + c) * CLASSES;
                                for (o, acc) in slabs[dst..dst + CLASSES].iter_mut().zip(&logits) {
                                    *o = acc[child];
                                }
                            }
                        }
                    }
                })
            });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn largest_difference(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max)
    }

    #[test]
    fn the_host_block_equals_the_tensor_path() {
        let d = Device::flex();
        d.seed(11);
        // 16 and 32 channels take fixed-width kernels, 24 the general one.
        for c in [16, 24, 32] {
            let s = ScaleConfig {
                factor: 2,
                channels: c,
                levels: vec![0],
                deformable: false,
            };
            let mut a = CrossAttention::new(&s, 8, 4, &d);
            // Norms away from their initial identity, so that gamma and beta are exercised.
            let random = |n: usize| Tensor::<1>::random([n], Distribution::Uniform(-1.5, 1.5), &d);
            for norm in [&mut a.norm1, &mut a.norm2] {
                norm.gamma = Param::from_tensor(random(c));
                norm.beta = Some(Param::from_tensor(random(c)));
            }
            let query = Tensor::<2>::random([1000, c], Distribution::Normal(0.0, 1.0), &d);
            let mean = Tensor::<2>::random([1000, c], Distribution::Normal(0.0, 1.0), &d);
            let x = a.norm1.forward(query.clone() + a.out.forward(mean.clone()));
            let y = a.ffn2.forward(relu(a.ffn1.forward(x.clone())));
            let want = host_vec(a.norm2.forward(x + y));
            let got = a.host_block(&host_vec(query), &host_vec(mean), c);
            let worst = largest_difference(&want, &got);
            assert!(worst < 1e-4, "{c} channels: largest difference {worst}");
        }
    }

    #[test]
    fn the_host_convolution_block_equals_the_tensor_path() {
        let d = Device::flex();
        d.seed(12);
        let dims = [6, 5, 7];
        let q = dims.iter().product::<usize>();
        for c in [16, 32] {
            let mut block = Conv3dBlock::new(c, &d);
            let random = |n: usize| Tensor::<1>::random([n], Distribution::Uniform(-1.5, 1.5), &d);
            block.norm.gamma = Some(Param::from_tensor(random(c)));
            block.norm.beta = Some(Param::from_tensor(random(c)));
            let x = Tensor::<2>::random([q, c], Distribution::Normal(0.0, 1.0), &d);
            let [nx, ny, nz] = dims;
            let want = block.forward(x.clone().transpose().reshape([1, c, nx, ny, nz]));
            let want = host_vec(want.reshape([c, q]).transpose());
            let got = block
                .forward_host(&host_vec(x), dims)
                .expect("a compiled width");
            let worst = largest_difference(&want, &got);
            assert!(worst < 1e-4, "{c} channels: largest difference {worst}");
        }
        assert!(
            Conv3dBlock::new(8, &d)
                .forward_host(&[0.0; 8], [1, 1, 1])
                .is_none()
        );
    }

    #[test]
    fn deconv_is_the_transposed_convolution() {
        let d = Device::flex();
        let layer = deconv_layer(3, 2, &d);
        let x = Tensor::<5>::random([1, 3, 2, 3, 4], Distribution::Default, &d);
        let a = host_vec(deconv(x.clone(), &layer));
        let b = host_vec(layer.forward(x));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }
}

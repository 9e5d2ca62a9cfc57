//! The occupancy network (paper Sec. III-B, SurroundOcc's structure).
//!
//! - A ResNet-style image backbone (a stride-2 stem, then per stage a stride-2 convolution and a
//!   basic residual block; group norm) shared by the views, and an FPN: levels at strides 2, 4, 8.
//! - Per 3D scale (coarse to fine) a learned query per voxel. Its centre, projected into every
//!   view, is the reference point of a spatial cross-attention averaged over the views that see
//!   the point: deformable (learned offsets around it on each FPN level it reads, learned
//!   softmax weights, bilinear samples — `grid_sample`'s, by row gathers) or, where 50 000
//!   queries make that too dear for two cores, the reference point alone: bilinear between
//!   its four feature pixels (the networks trained before that: its nearest pixel).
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

mod host;

/// Semantic classes of the grid (`clayform_geom::class`): empty, plasticine, gripper, operating plane.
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
    /// Deformable (learned offsets and weights, bilinear) or reference-point attention (each
    /// view's reference point only: what 50 000 queries afford on two cores).
    pub deformable: bool,
    /// How a reference-point attention samples the features at the point. Files written
    /// before the field have none: their networks were trained on the nearest pixel.
    #[serde(default)]
    pub sampling: Sampling,
}

/// A reference-point attention's sample of a feature map at a projected point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// The pixel nearest to the point. A pixel of the `cpu` preset's stride-2 level (80 × 60)
    /// spans about 3 mm at the tabletop's slab, more than a 2 mm layer, so where a 4 mm
    /// query's centre falls inside it is lost.
    #[default]
    Nearest,
    /// Bilinear between the four pixels around the point (`grid_sample`'s): four times the
    /// gathers, and where the point lies inside the pixel reaches the query.
    Bilinear,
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
    /// The part of each view the network reads. Files written before the field have none:
    /// their networks read the whole image.
    #[serde(default)]
    pub window: Window,
}

/// The part of each camera's image resampled to the network's input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// The whole image.
    #[default]
    Full,
    /// The smallest window of the network's aspect ratio around the projection of a world box
    /// (m; a small margin added), inside the image: the pixels where the object can be, at
    /// more pixels per millimetre than the whole image resampled. Voxels outside every view's
    /// window are seen by none.
    Workspace {
        /// The box's lower corner.
        min: [f64; 3],
        /// The box's upper corner.
        max: [f64; 3],
    },
}

impl Window {
    /// The tabletop's workspace: ±60 mm about the plane's centre, 40 mm high — the plasticine
    /// of every frame of the generated datasets lies inside it (its voxels reach ±59 mm and
    /// 39 mm over `data/occ4` and `data/table1`), which the fingers' tips enter as they grip.
    pub const TABLETOP: Window = Window::Workspace {
        min: [-0.06, -0.06, 0.0],
        max: [0.06, 0.06, 0.04],
    };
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
                    sampling: Sampling::Bilinear,
                },
                ScaleConfig {
                    factor: 2,
                    channels: c[1],
                    levels: levels.1.clone(),
                    deformable: false,
                    sampling: Sampling::Bilinear,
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
                grid: clayform_geom::OCCUPANCY_DIMS,
                window: Window::TABLETOP,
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
                grid: clayform_geom::OCCUPANCY_DIMS,
                window: Window::TABLETOP,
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
            && self.image.iter().all(|&d| d % 8 == 0 && d > 0)
            && match self.window {
                Window::Full => true,
                Window::Workspace { min, max } => (0..3).all(|i| min[i] < max[i]),
            };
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
    #[module(skip)]
    sampling: Sampling,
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
            sampling: s.sampling,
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
                    let at = Tensor::<4>::from_data(
                        TensorData::new(pixel_positions(&refs.uv, wd, h), [v, q, 1, 2]),
                        &device,
                    );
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
                None if self.sampling == Sampling::Bilinear => {
                    let [_, _, h, wd] = values.dims();
                    let pos = pixel_positions(&refs.uv, wd, h);
                    if host {
                        let out = HostFeatures::new(values).bilinear_sum(&pos, &refs.mean_weight);
                        Tensor::<2>::from_data(TensorData::new(out, [q, c]), &device)
                    } else {
                        let pos = Tensor::<3>::from_data(TensorData::new(pos, [v, q, 2]), &device);
                        bilinear_sum(values, pos, refs.mean_weight_tensor.clone())
                    }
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
        if host
            && let Some(out) = self.host_block(&host_vec(query.clone()), &host_vec(mean.clone()), c)
        {
            return Tensor::<2>::from_data(TensorData::new(out, [q, c]), &device);
        }
        let x = self.norm1.forward(query + self.out.forward(mean));
        let y = self.ffn2.forward(relu(self.ffn1.forward(x.clone())));
        self.norm2.forward(x + y)
    }
}

/// Normalised positions (`grid_sample`'s convention, x and y interleaved) → pixel positions of
/// a `w × h` map (pixel centres at integers): the reference points of both attentions.
fn pixel_positions(uv: &[f32], w: usize, h: usize) -> Vec<f32> {
    let (sx, sy) = (w as f32 / 2.0, h as f32 / 2.0);
    uv.chunks_exact(2)
        .flat_map(|p| [(p[0] + 1.0) * sx - 0.5, (p[1] + 1.0) * sy - 0.5])
        .collect()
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
}

/// One 3D scale: its queries, attention, 3D convolution and class head.
#[derive(Module, Debug)]
pub struct Scale {
    queries: Param<Tensor<2>>,
    attention: CrossAttention,
    conv: Conv3dBlock,
    head: Conv3d,
}

impl OccNetModule {
    /// The same parameters, every reference-point attention sampling by `sampling` (the
    /// configuration's `scales[i].sampling` must be set to match: [`crate::OccNet::with_sampling`]).
    pub(crate) fn with_sampling(mut self, sampling: Sampling) -> OccNetModule {
        for s in &mut self.scales {
            s.attention.sampling = sampling;
        }
        self
    }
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
        host::full_grid(
            volume,
            self.ups.last().expect("one deconvolution per scale"),
            &self.full_head,
        )
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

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

    #[test]
    fn files_without_sampling_sample_the_nearest_pixel() {
        // A scale as the files written before `sampling` existed store it.
        let old: ScaleConfig = serde_json::from_str(
            r#"{"factor": 2, "channels": 16, "levels": [0], "deformable": false}"#,
        )
        .unwrap();
        assert_eq!(old.sampling, Sampling::Nearest);
        let new = OccNetConfig::preset("cpu").unwrap();
        let text = serde_json::to_string(&new).unwrap();
        assert!(text.contains(r#""sampling":"bilinear""#), "{text}");
        assert_eq!(serde_json::from_str::<OccNetConfig>(&text).unwrap(), new);
    }

    #[test]
    fn files_without_a_window_read_the_whole_image() {
        // A configuration as the files written before `window` existed store it.
        let preset = OccNetConfig::preset("cpu").unwrap();
        let mut value = serde_json::to_value(&preset).unwrap();
        assert_eq!(
            value["window"],
            serde_json::json!({"workspace": {"min": [-0.06, -0.06, 0.0], "max": [0.06, 0.06, 0.04]}})
        );
        value.as_object_mut().unwrap().remove("window");
        let old: OccNetConfig = serde_json::from_value(value).unwrap();
        assert_eq!(old.window, Window::Full);
        let bad = OccNetConfig {
            window: Window::Workspace {
                min: [0.0; 3],
                max: [0.1, 0.1, 0.0],
            },
            ..preset
        };
        assert!(bad.check().is_err());
    }

    #[test]
    fn pixel_centres_map_to_integer_positions() {
        // grid_sample's normalised centre of pixel x in a map of width w: (2x + 1) / w − 1.
        let (w, h) = (80, 60);
        let uv = [
            1.0 / w as f32 - 1.0,
            1.0 / h as f32 - 1.0,
            0.0,
            0.0,
            1.0,
            59.0 / 60.0,
        ];
        let pos = pixel_positions(&uv, w, h);
        let want = [0.0, 0.0, 39.5, 29.5, 79.5, 59.0];
        for (p, q) in pos.iter().zip(want) {
            assert!((p - q).abs() < 1e-4, "{pos:?}");
        }
    }
}

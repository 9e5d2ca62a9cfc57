//! The inference path's kernels on the host: the attention's output and feed-forward block,
//! the 3D convolution blocks and the full-grid stage (last deconvolution and head). Each keeps
//! a voxel's channels in registers (the channel counts as const generics where a width has a
//! compiled kernel), runs compiled for AVX2 where the processor has it, and equals its tensor
//! path (tests).
//! [`OccNetModule::infer`](super::OccNetModule::infer) uses them; training keeps the tensor path.

use burn::nn::conv::{Conv3d, ConvTranspose3d};
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::tensor::Tensor;
use rayon::prelude::*;

use super::{CLASSES, Conv3dBlock, CrossAttention, host_vec};

impl CrossAttention {
    /// The residual output and feed-forward block after the sampling, one query at a time on
    /// the host: `norm2(x + ffn2(relu(ffn1(x))))` with `x = norm1(query + out(mean))`, queries
    /// and means `[Q, C]` row-major. `None` for a width without a compiled kernel (16, 32 and
    /// 64 channels with a feed-forward block twice as wide have one: every preset's), as
    /// [`Conv3dBlock::forward_host`]. Equal to the tensor path (test); on 50 000 queries the
    /// tensor path's ten passes over the whole `[Q, 2C]` take 9–11 ms, this 5 ms.
    pub(super) fn host_block(&self, query: &[f32], mean: &[f32], c: usize) -> Option<Vec<f32>> {
        let hidden = self.ffn1.weight.dims()[1];
        if !matches!((c, hidden), (16, 32) | (32, 64) | (64, 128)) {
            return None;
        }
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
                wide(|| match c {
                    16 => block_rows::<16, 32>(&p, res, qs, ms),
                    32 => block_rows::<32, 64>(&p, res, qs, ms),
                    _ => block_rows::<64, 128>(&p, res, qs, ms),
                })
            });
        Some(result)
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
/// of 16 channels, where general loops over slices without it took 8.6–9.5 ms).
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

impl Conv3dBlock {
    /// [`Conv3dBlock::forward`] on the host for inference, channels last: `x` is `[X, Y, Z, C]`
    /// (a scale's queries as the attention returns them), and so is the result. `None` for a
    /// width without a compiled kernel (16 and 32 channels have one), or a norm without its
    /// affine parameters. Equal to the tensor path (test); at the `cpu` preset's 4 mm scale
    /// (50 000 voxels of 16 channels) flex's convolution and the group norm's separate passes
    /// took 20–25 ms, this 13–21 ms (the machine's noise; 345 M multiply-adds).
    pub(super) fn forward_host(&self, x: &[f32], [nx, ny, nz]: [usize; 3]) -> Option<Vec<f32>> {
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

/// [`OccNetModule::infer`](super::OccNetModule::infer)'s last stage: the finest scale's `volume` `[1, C_in, X, Y, Z]`
/// through the last deconvolution `up`, the ReLU and the 1 × 1 × 1 `head`, to the full grid's
/// logits `[N, CLASSES]` in grid order (x-major, z fastest).
pub(super) fn full_grid(volume: Tensor<5>, up: &ConvTranspose3d, head: &Conv3d) -> Vec<f32> {
    let [_, ci, nx, ny, nz] = volume.dims();
    // The finest scale's voxels `[C_in, Q]` on the host; for each, the last deconvolution
    // (`[C_in] · [C_in, C_out·8]`, ReLU) gives its eight children's channels and the
    // 1 × 1 × 1 head their logits, written straight to their places in the grid, one x
    // slab of the finest scale (two of the full grid) per task. As burn operations (the
    // product, the ReLU, the children to the host, then the head) this took 15–19 ms; now
    // 4–9 ms.
    let q = nx * ny * nz;
    let voxels = host_vec(volume); // [C_in, Q]
    let wd = host_vec(up.weight.val()); // [C_in, C_out, 2, 2, 2]
    let co8 = wd.len() / ci;
    let co = co8 / 8;
    let bd = match &up.bias {
        Some(b) => host_vec(b.val()),
        None => vec![0.0; co],
    };
    let wh = host_vec(head.weight.val()); // [CLASSES, C_out, 1, 1, 1]
    let bh = match &head.bias {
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

#[cfg(test)]
mod tests {
    use super::super::*;
    use burn::module::Param;
    use burn::tensor::Distribution;
    use burn::tensor::activation::relu;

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
        // 16 and 32 channels take fixed-width kernels; 24 has none (the tensor path runs).
        for c in [16, 24, 32] {
            let s = ScaleConfig {
                factor: 2,
                channels: c,
                levels: vec![0],
                deformable: false,
                sampling: Sampling::Nearest,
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
            let Some(got) = a.host_block(&host_vec(query), &host_vec(mean), c) else {
                assert_eq!(c, 24, "no host kernel for {c} channels");
                continue;
            };
            assert_ne!(c, 24, "a host kernel for 24 channels");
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
}

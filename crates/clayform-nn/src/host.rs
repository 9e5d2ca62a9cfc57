//! Inference kernels on the host for the propagation network's per-edge work, where no
//! gradient is wanted: each is one pass over the rows with nothing allocated per operation.
//!
//! Measured on the rollout step (k = 300 object nodes, 4 800 edges, width 64, 2 cores): as
//! tensor operations the edge encoder took 3.5 ms of a 10 ms step and a round's gather, ReLU
//! and scatter-add 0.6 ms each, mostly memory traffic through fresh edge-sized tensors
//! (docs/BENCHMARKS.md). The tensor path stays the reference (and the only path under
//! autodiff); tests hold these to it.

use burn::nn::Linear;
use burn::tensor::Tensor;

/// A linear layer's weight `[in, out]` (row-major) and bias (zeros if it has none) on the host.
pub(crate) struct HostLinear {
    pub(crate) w: Vec<f32>,
    pub(crate) b: Vec<f32>,
}

impl HostLinear {
    pub(crate) fn new(l: &Linear) -> HostLinear {
        let out = l.weight.dims()[1];
        HostLinear {
            w: host_values(l.weight.val()),
            b: match &l.bias {
                Some(b) => host_values(b.val().unsqueeze_dim::<2>(0)),
                None => vec![0.0; out],
            },
        }
    }
}

/// A float tensor's values, row-major.
pub(crate) fn host_values(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("an f32 tensor")
}

/// `relu(x·w1 + b1)·w2 + b2` for every row of `x` (`[rows, d_in]`, row-major), with `w1`
/// `[d_in, hidden]` and `w2` `[hidden, out]` as burn's `Linear` stores them: `[rows, out]`.
///
/// At the `cpu` preset's width (64 hidden, 64 out) a block of rows is summed in registers,
/// four rows at once with AVX-512, two with AVX2 and FMA: measured on the 4 800 edges of a
/// rollout step, 1.1 ms against 2.0 ms for burn's `[4800, 64] × [64, 64]` product alone and
/// 3.4 ms for one row at a time skipping the units the ReLU zeroes (docs/BENCHMARKS.md).
pub fn dense_relu_dense(
    x: &[f32],
    d_in: usize,
    (w1, b1): (&[f32], &[f32]),
    (w2, b2): (&[f32], &[f32]),
) -> Vec<f32> {
    let (hidden, out) = (b1.len(), b2.len());
    assert_eq!(w1.len(), d_in * hidden, "first layer is [{d_in}, {hidden}]");
    assert_eq!(w2.len(), hidden * out, "second layer is [{hidden}, {out}]");
    let rows = x.len() / d_in.max(1);
    let mut y = vec![0f32; rows * out];
    let layers = ((w1, b1), (w2, b2));
    #[cfg(target_arch = "x86_64")]
    if (hidden, out) == (64, 64) {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            unsafe { blocks_avx512(x, d_in, layers, &mut y) };
            return y;
        }
        if has!("avx2") && has!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { blocks_avx2(x, d_in, layers, &mut y) };
            return y;
        }
    }
    rows_any(x, d_in, layers, &mut y);
    y
}

/// The two layers' weights and biases.
type Layers<'a> = ((&'a [f32], &'a [f32]), (&'a [f32], &'a [f32]));

/// [`blocks`] of four rows compiled for AVX-512: 4 rows × 4 registers of 16 outputs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn blocks_avx512(x: &[f32], d_in: usize, layers: Layers, y: &mut [f32]) {
    blocks::<64, 64, 4>(x, d_in, layers, y)
}

/// [`blocks`] of two rows compiled for AVX2 and FMA: 2 rows × 8 registers of 8 outputs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn blocks_avx2(x: &[f32], d_in: usize, layers: Layers, y: &mut [f32]) {
    blocks::<64, 64, 2>(x, d_in, layers, y)
}

/// Rows `R` at a time, the outputs of a block in fixed-size arrays the compiler keeps in
/// registers; the rows left over one at a time. Only for callers compiled with FMA
/// (`f32::mul_add` without the instruction is a slow library call).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn blocks<const H: usize, const OUT: usize, const R: usize>(
    x: &[f32],
    d_in: usize,
    layers: Layers,
    y: &mut [f32],
) {
    by_blocks::<R>(
        (x, d_in),
        (y, OUT),
        |xb, yb| block::<H, OUT, R>(xb, d_in, layers, yb),
        |xr, yr| block::<H, OUT, 1>(xr, d_in, layers, yr),
    );
}

/// Calls `block` on the rows of `x` (`d_in` wide) and `y` (`out` wide) `R` at a time, and
/// `row` on each row left over.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn by_blocks<const R: usize>(
    (x, d_in): (&[f32], usize),
    (y, out): (&mut [f32], usize),
    mut block: impl FnMut(&[f32], &mut [f32]),
    mut row: impl FnMut(&[f32], &mut [f32]),
) {
    let whole = x.len() / (d_in * R) * R;
    let (x_whole, x_rest) = x.split_at(whole * d_in);
    let (y_whole, y_rest) = y.split_at_mut(whole * out);
    for (xb, yb) in x_whole
        .chunks_exact(d_in * R)
        .zip(y_whole.chunks_exact_mut(out * R))
    {
        block(xb, yb);
    }
    for (xr, yr) in x_rest.chunks_exact(d_in).zip(y_rest.chunks_exact_mut(out)) {
        row(xr, yr);
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn block<const H: usize, const OUT: usize, const R: usize>(
    x: &[f32],
    d_in: usize,
    ((w1, b1), (w2, b2)): Layers,
    y: &mut [f32],
) {
    let a = affine::<H, R>(x, d_in, (w1, b1));
    let b2: &[f32; OUT] = b2.try_into().expect("OUT outputs");
    let mut acc = [*b2; R];
    for (k, wk) in w2.chunks_exact(OUT).enumerate() {
        let wk: &[f32; OUT] = wk.try_into().expect("a row of OUT");
        for (ar, yr) in a.iter().zip(acc.iter_mut()) {
            // The ReLU as a clamp: a unit's sign is a coin toss, a branch on it mispredicted.
            let p = ar[k].max(0.0);
            for (yi, &wi) in yr.iter_mut().zip(wk) {
                *yi = p.mul_add(wi, *yi);
            }
        }
    }
    for (yr, acc) in y.chunks_exact_mut(OUT).zip(&acc) {
        yr.copy_from_slice(acc);
    }
}

/// Any widths, a row at a time (the baseline build's vector width).
fn rows_any(x: &[f32], d_in: usize, ((w1, b1), (w2, b2)): Layers, y: &mut [f32]) {
    let (hidden, out) = (b1.len(), b2.len());
    let mut a = vec![0f32; hidden];
    for (xr, yr) in x.chunks_exact(d_in).zip(y.chunks_exact_mut(out)) {
        a.copy_from_slice(b1);
        for (&xk, wk) in xr.iter().zip(w1.chunks_exact(hidden)) {
            for (ai, &wi) in a.iter_mut().zip(wk) {
                *ai += xk * wi;
            }
        }
        yr.copy_from_slice(b2);
        for (&ak, wk) in a.iter().zip(w2.chunks_exact(out)) {
            let p = ak.max(0.0);
            for (yi, &wi) in yr.iter_mut().zip(wk) {
                *yi += p * wi;
            }
        }
    }
}

/// `x·w + b` for every row of `x` (`[rows, d_in]`), `w` `[d_in, out]` as burn's `Linear`
/// stores it: `[rows, out]`. At 64 outputs in register blocks as [`dense_relu_dense`]; burn's
/// product of these `[322, 64] × [64, 64]` sizes is mostly its fixed cost.
pub fn dense(x: &[f32], d_in: usize, (w, b): (&[f32], &[f32])) -> Vec<f32> {
    let out = b.len();
    assert_eq!(w.len(), d_in * out, "the layer is [{d_in}, {out}]");
    let rows = x.len() / d_in.max(1);
    let mut y = vec![0f32; rows * out];
    #[cfg(target_arch = "x86_64")]
    if out == 64 {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            unsafe { linear_blocks_avx512(x, d_in, (w, b), &mut y) };
            return y;
        }
        if has!("avx2") && has!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { linear_blocks_avx2(x, d_in, (w, b), &mut y) };
            return y;
        }
    }
    for (xr, yr) in x.chunks_exact(d_in).zip(y.chunks_exact_mut(out)) {
        yr.copy_from_slice(b);
        for (&xk, wk) in xr.iter().zip(w.chunks_exact(out)) {
            for (yi, &wi) in yr.iter_mut().zip(wk) {
                *yi += xk * wi;
            }
        }
    }
    y
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn linear_blocks_avx512(x: &[f32], d_in: usize, layer: (&[f32], &[f32]), y: &mut [f32]) {
    linear_blocks::<64, 4>(x, d_in, layer, y)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn linear_blocks_avx2(x: &[f32], d_in: usize, layer: (&[f32], &[f32]), y: &mut [f32]) {
    linear_blocks::<64, 2>(x, d_in, layer, y)
}

/// [`blocks`] for one layer.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn linear_blocks<const OUT: usize, const R: usize>(
    x: &[f32],
    d_in: usize,
    layer: (&[f32], &[f32]),
    y: &mut [f32],
) {
    by_blocks::<R>(
        (x, d_in),
        (y, OUT),
        |xb, yb| linear_block::<OUT, R>(xb, d_in, layer, yb),
        |xr, yr| linear_block::<OUT, 1>(xr, d_in, layer, yr),
    );
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn linear_block<const OUT: usize, const R: usize>(
    x: &[f32],
    d_in: usize,
    (w, b): (&[f32], &[f32]),
    y: &mut [f32],
) {
    let acc = affine::<OUT, R>(x, d_in, (w, b));
    for (yr, acc) in y.chunks_exact_mut(OUT).zip(&acc) {
        yr.copy_from_slice(acc);
    }
}

/// `x·w + b` for the `R` rows of `x` (`d_in` wide), in registers.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn affine<const OUT: usize, const R: usize>(
    x: &[f32],
    d_in: usize,
    (w, b): (&[f32], &[f32]),
) -> [[f32; OUT]; R] {
    let b: &[f32; OUT] = b.try_into().expect("OUT outputs");
    let mut acc = [*b; R];
    for (k, wk) in w.chunks_exact(OUT).enumerate() {
        let wk: &[f32; OUT] = wk.try_into().expect("a row of OUT");
        for (r, yr) in acc.iter_mut().enumerate() {
            let xk = x[r * d_in + k];
            for (yi, &wi) in yr.iter_mut().zip(wk) {
                *yi = xk.mul_add(wi, *yi);
            }
        }
    }
    acc
}

/// `Σ_{e → i} relu(term[e] + sender[s(e)] + receiver[i])` for every node `i < v`: a round's
/// pooled relation effects, rows of `width`, summed in edge order (as `select_assign` sums
/// them). `senders` and `receivers` are the edges' nodes, `term` `[edges, width]`, `sender`
/// and `receiver` the per-node blocks `[v, width]`.
pub fn pool_relations(
    (term, width): (&[f32], usize),
    (senders, receivers): (&[usize], &[usize]),
    sender: &[f32],
    receiver: &[f32],
    v: usize,
) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe {
            pool_relations_avx2((term, width), (senders, receivers), sender, receiver, v)
        };
    }
    pool_relations_body((term, width), (senders, receivers), sender, receiver, v)
}

/// [`pool_relations_body`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn pool_relations_avx2(
    term: (&[f32], usize),
    edges: (&[usize], &[usize]),
    sender: &[f32],
    receiver: &[f32],
    v: usize,
) -> Vec<f32> {
    pool_relations_body(term, edges, sender, receiver, v)
}

#[inline(always)]
fn pool_relations_body(
    (term, width): (&[f32], usize),
    (senders, receivers): (&[usize], &[usize]),
    sender: &[f32],
    receiver: &[f32],
    v: usize,
) -> Vec<f32> {
    let mut out = vec![0f32; v * width];
    for ((t, &s), &r) in term.chunks_exact(width).zip(senders).zip(receivers) {
        let a = &sender[s * width..(s + 1) * width];
        let b = &receiver[r * width..(r + 1) * width];
        let o = &mut out[r * width..(r + 1) * width];
        for j in 0..width {
            o[j] += (t[j] + a[j] + b[j]).max(0.0);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both layers written out as sums, in f64: at widths of their own and at the preset's,
    /// summed in register blocks (7 rows: blocks and rows left over).
    #[test]
    fn dense_relu_dense_is_the_two_layers() {
        check_dense_relu_dense(7, 5, 12, 9);
        check_dense_relu_dense(7, 6, 64, 64);
        check_dense_relu_dense(1, 6, 64, 64);
    }

    fn check_dense_relu_dense(rows: usize, d_in: usize, hidden: usize, out: usize) {
        let val = |i: usize| ((i * 7919 % 101) as f32 - 50.0) / 37.0;
        let x: Vec<f32> = (0..rows * d_in).map(val).collect();
        let w1: Vec<f32> = (0..d_in * hidden).map(|i| val(i + 3)).collect();
        let b1: Vec<f32> = (0..hidden).map(|i| val(i + 11)).collect();
        let w2: Vec<f32> = (0..hidden * out).map(|i| val(i + 29)).collect();
        let b2: Vec<f32> = (0..out).map(|i| val(i + 5)).collect();
        let y = dense_relu_dense(&x, d_in, (&w1, &b1), (&w2, &b2));
        assert_eq!(y.len(), rows * out);
        let mut zeroed = 0;
        for r in 0..rows {
            let a: Vec<f64> = (0..hidden)
                .map(|h| {
                    let s = b1[h] as f64
                        + (0..d_in)
                            .map(|k| x[r * d_in + k] as f64 * w1[k * hidden + h] as f64)
                            .sum::<f64>();
                    s.max(0.0)
                })
                .collect();
            zeroed += a.iter().filter(|&&v| v == 0.0).count();
            for o in 0..out {
                let want = b2[o] as f64
                    + (0..hidden)
                        .map(|h| a[h] * w2[h * out + o] as f64)
                        .sum::<f64>();
                let got = y[r * out + o] as f64;
                assert!(
                    (got - want).abs() <= 1e-5 * want.abs().max(1.0),
                    "{got} vs {want}"
                );
            }
        }
        // The ReLU had something to skip.
        assert!(zeroed > 0 && zeroed < rows * hidden);
        // Every path this CPU has gives the same (the one-row path is the reference).
        let layers = ((&w1[..], &b1[..]), (&w2[..], &b2[..]));
        let mut reference = vec![0f32; rows * out];
        rows_any(&x, d_in, layers, &mut reference);
        #[cfg(target_arch = "x86_64")]
        if (hidden, out) == (64, 64) {
            use std::arch::is_x86_feature_detected as has;
            let close = |a: &[f32]| {
                a.iter()
                    .zip(&reference)
                    .all(|(a, b)| (a - b).abs() <= 1e-5 * b.abs().max(1.0))
            };
            let mut z = vec![0f32; rows * out];
            if has!("avx2") && has!("fma") {
                // SAFETY: checked just above.
                unsafe { blocks_avx2(&x, d_in, layers, &mut z) };
                assert!(close(&z), "AVX2 blocks");
            }
            if has!("avx512f") {
                // SAFETY: checked just above.
                unsafe { blocks_avx512(&x, d_in, layers, &mut z) };
                assert!(close(&z), "AVX-512 blocks");
            }
        }
    }

    /// One layer against its sums in f64, at 64 outputs (register blocks, 7 rows: blocks and
    /// rows left over) and at 5.
    #[test]
    fn dense_is_the_layer() {
        for (rows, d_in, out) in [(7, 64, 64), (3, 9, 5)] {
            let val = |i: usize| ((i * 7919 % 101) as f32 - 50.0) / 37.0;
            let x: Vec<f32> = (0..rows * d_in).map(val).collect();
            let w: Vec<f32> = (0..d_in * out).map(|i| val(i + 3)).collect();
            let b: Vec<f32> = (0..out).map(|i| val(i + 11)).collect();
            let y = dense(&x, d_in, (&w, &b));
            for r in 0..rows {
                for o in 0..out {
                    let want = b[o] as f64
                        + (0..d_in)
                            .map(|k| x[r * d_in + k] as f64 * w[k * out + o] as f64)
                            .sum::<f64>();
                    let got = y[r * out + o] as f64;
                    assert!(
                        (got - want).abs() <= 1e-5 * want.abs().max(1.0),
                        "{got} vs {want}"
                    );
                }
            }
            // The AVX2 blocks too, where the CPU has AVX-512 (which `dense` then takes).
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::is_x86_feature_detected as has;
                if out == 64 && has!("avx2") && has!("fma") {
                    let mut z = vec![0f32; rows * out];
                    // SAFETY: checked just above.
                    unsafe { linear_blocks_avx2(&x, d_in, (&w, &b), &mut z) };
                    let close = |(a, b): (&f32, &f32)| (a - b).abs() <= 1e-5 * a.abs().max(1.0);
                    assert!(y.iter().zip(&z).all(close), "AVX2 blocks");
                }
            }
        }
    }

    #[test]
    fn pooling_sums_each_receivers_edges() {
        let width = 3;
        // Edges 0→1, 2→1, 1→0; node 2 receives nothing.
        let (senders, receivers) = ([0usize, 2, 1], [1usize, 1, 0]);
        let term = [1.0, -5.0, 0.5, 2.0, 0.0, -1.0, 0.0, 1.0, 1.0];
        let sender = [0.0, 1.0, 0.0, 1.0, 1.0, 1.0, -1.0, 0.0, 2.0];
        let receiver = [0.5, 0.5, 0.5, 0.0, 0.0, -1.0, 9.0, 9.0, 9.0];
        let p = pool_relations(
            (&term, width),
            (&senders, &receivers),
            &sender,
            &receiver,
            3,
        );
        // Node 0: relu([0, 1, 1] + [1, 1, 1] + [0.5; 3]). Node 1: relu([1, -5, 0.5] + [0, 1, 0]
        // + [0, 0, -1]) + relu([2, 0, -1] + [-1, 0, 2] + [0, 0, -1]) = [1, 0, 0] + [1, 0, 0].
        assert_eq!(p, vec![1.5, 2.5, 2.5, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
}

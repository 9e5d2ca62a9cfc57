//! Sparse 3D convolution over the occupied voxels (the paper's 3D sparse CNN, PV-RCNN's
//! VoxelBackBone8x), built from a rulebook: a hash of the active coordinates gives, for each of
//! the k³ kernel offsets, the pairs (input site, output site) it connects; the convolution is then
//! per offset a gather of the input rows, a matmul with that offset's weights and a scatter-add
//! into the output rows — plain burn tensor ops, so autodiff is exact.
//!
//! The convention is the dense `conv3d`'s (cross-correlation): output site `o` takes input
//! `s·o − p + κ` for kernel offset `κ ∈ [0, k)³`, stride `s`, padding `p`. A submanifold
//! convolution keeps the input's sites as output sites; a strided one outputs every site whose
//! window holds an active input.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use burn::tensor::{Device, Int, Tensor, TensorData};

/// Integer voxel coordinates `[x, y, z]`.
pub type Coord = [i32; 3];

/// Which input rows feed which output rows, per kernel offset.
#[derive(Clone, Debug)]
pub struct Rulebook {
    /// Output sites, in order of their rows.
    pub out_coords: Vec<Coord>,
    /// Kernel edge `k`.
    pub kernel: usize,
    /// Per kernel offset (index `(κx·k + κy)·k + κz`): (input rows, output rows).
    pub pairs: Vec<(Vec<i64>, Vec<i64>)>,
}

/// A hash map keyed by voxel coordinates. std's SipHash, made to resist adversarial keys,
/// was about a twentieth of a training step of the CNN variants in `perf` (rulebooks are
/// rebuilt for every sample); grid coordinates need only a fast mix.
pub type CoordMap<V> = HashMap<Coord, V, BuildHasherDefault<CoordHasher>>;

/// The hasher of [`CoordMap`]: a multiply–rotate mix of the coordinates' bytes (FxHash's).
#[derive(Clone, Copy, Debug, Default)]
pub struct CoordHasher(u64);

impl CoordHasher {
    fn add(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for CoordHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(4);
        for c in &mut chunks {
            self.add(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64);
        }
        for &b in chunks.remainder() {
            self.add(b as u64);
        }
    }

    fn write_usize(&mut self, v: usize) {
        self.add(v as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

fn index(coords: &[Coord]) -> CoordMap<usize> {
    coords.iter().enumerate().map(|(i, &c)| (c, i)).collect()
}

impl Rulebook {
    /// A submanifold convolution (stride 1, padding k/2): outputs exactly at the inputs' sites.
    pub fn submanifold(coords: &[Coord], kernel: usize) -> Rulebook {
        Self::connect(coords, coords.to_vec(), kernel, 1, kernel / 2)
    }

    /// A strided convolution on a grid of `dims` sites: output `o` wherever some input
    /// `s·o − p + κ` is active, within the dense output grid of
    /// `⌊(n + 2p − k)/s⌋ + 1` sites per axis ([`Rulebook::strided_dims`]); output sites sorted.
    pub fn strided(
        coords: &[Coord],
        dims: [usize; 3],
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> Rulebook {
        let (k, s, p) = (kernel as i32, stride as i32, padding as i32);
        let out_dims = Self::strided_dims(dims, kernel, stride, padding);
        // Every output whose window can hold input c: s·o = c + p − κ, for κ with that divisible.
        let mut outs: Vec<Coord> = Vec::new();
        for c in coords {
            for kx in 0..k {
                for ky in 0..k {
                    for kz in 0..k {
                        let n = [c[0] + p - kx, c[1] + p - ky, c[2] + p - kz];
                        if n.iter().all(|v| v.rem_euclid(s) == 0) {
                            let o = n.map(|v| v.div_euclid(s));
                            if (0..3).all(|a| o[a] >= 0 && (o[a] as usize) < out_dims[a]) {
                                outs.push(o);
                            }
                        }
                    }
                }
            }
        }
        outs.sort_unstable();
        outs.dedup();
        Self::connect(coords, outs, kernel, stride, padding)
    }

    /// The rulebook joining each output site `o` to the active inputs `s·o − p + κ`.
    fn connect(
        coords: &[Coord],
        outs: Vec<Coord>,
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> Rulebook {
        let (k, s, p) = (kernel as i32, stride as i32, padding as i32);
        let at = index(coords);
        let mut pairs = vec![(Vec::new(), Vec::new()); kernel.pow(3)];
        for (o, oc) in outs.iter().enumerate() {
            for kx in 0..k {
                for ky in 0..k {
                    for kz in 0..k {
                        let q = [s * oc[0] - p + kx, s * oc[1] - p + ky, s * oc[2] - p + kz];
                        if let Some(&i) = at.get(&q) {
                            let slot = ((kx * k + ky) * k + kz) as usize;
                            pairs[slot].0.push(i as i64);
                            pairs[slot].1.push(o as i64);
                        }
                    }
                }
            }
        }
        Rulebook {
            out_coords: outs,
            kernel,
            pairs,
        }
    }

    /// Sites per axis of a strided convolution's output grid (the dense convolution's).
    pub fn strided_dims(
        dims: [usize; 3],
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> [usize; 3] {
        dims.map(|n| (n + 2 * padding).saturating_sub(kernel) / stride + 1)
    }
}

fn ints(v: &[i64], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
}

/// The convolution of input rows `x` `[N_in, C_in]` by `weight` `[k³, C_in, C_out]` (offset
/// order as the rulebook's) and an optional `bias` `[C_out]`: `[N_out, C_out]`.
pub fn sparse_conv(
    x: &Tensor<2>,
    rules: &Rulebook,
    weight: &Tensor<3>,
    bias: Option<&Tensor<1>>,
) -> Tensor<2> {
    let device = x.device();
    let [k3, _, c_out] = weight.dims();
    assert_eq!(
        k3,
        rules.pairs.len(),
        "weight has {k3} offsets, the rulebook {}",
        rules.pairs.len()
    );
    let n_out = rules.out_coords.len();
    let [n_in, c_in] = x.dims();
    // im2col: row o of the gathered matrix holds, offset by offset, the input rows that
    // output o sees (a zero row where the neighbour is inactive), so the whole convolution is
    // one gather and one `[N, k³·C_in] × [k³·C_in, C_out]` product. Per-offset gathers
    // scatter-added into the output (the rulebook's own order) cost 27 passes over the
    // output and as many in the backward pass (BENCHMARKS.md).
    let mut table = vec![n_in as i64; n_out * k3];
    for (slot, (ins, outs)) in rules.pairs.iter().enumerate() {
        for (&i, &o) in ins.iter().zip(outs) {
            table[o as usize * k3 + slot] = i;
        }
    }
    let padded = Tensor::cat(vec![x.clone(), Tensor::<2>::zeros([1, c_in], &device)], 0);
    let cols = padded
        .select(0, ints(&table, &device))
        .reshape([n_out, k3 * c_in]);
    let out = cols.matmul(weight.clone().reshape([k3 * c_in, c_out]));
    match bias {
        Some(b) => out + b.clone().unsqueeze_dim::<2>(0).expand([n_out, c_out]),
        None => out,
    }
}

/// Dense `conv3d` weights `[C_out, C_in, k, k, k]` in the rulebook's layout `[k³, C_in, C_out]`.
pub fn from_dense_weight(w: &Tensor<5>) -> Tensor<3> {
    let [c_out, c_in, k, _, _] = w.dims();
    // [C_out, C_in, k³] with axes 0 and 2 exchanged.
    w.clone().reshape([c_out, c_in, k * k * k]).swap_dims(0, 2)
}

//! The 3D sparse CNN over the occupied voxels (PV-RCNN's VoxelBackBone8x, without batch norm)
//! and the voxel set abstraction that hands its features to the graph's nodes (paper Sec.
//! III-C.2, Fig. 3b).
//!
//! Four levels with strides 1, 2, 4, 8 and widths 16, 32, 64, 64: an input submanifold
//! convolution, then per level a strided convolution (levels 2–4) and submanifold
//! convolutions, ReLU after each. A node at voxel `v` (level-1 coordinates) takes the level-l
//! features at `⌊v / 2^(l−1)⌋` for l = 2, 3, 4 (zeros where that voxel is inactive) and the
//! bilinearly interpolated bird's-eye-view features of the height-collapsed level 4.

use burn::module::{Module, Param};
use burn::nn::Initializer;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::sparse::{Coord, CoordMap, Rulebook, sparse_conv};

/// One sparse convolution's weights `[27, C_in, C_out]` and bias.
#[derive(Module, Debug)]
pub struct SparseConvLayer {
    weight: Param<Tensor<3>>,
    bias: Param<Tensor<1>>,
}

impl SparseConvLayer {
    /// Kaiming-uniform weights (fan-in 27·C_in), zero bias.
    pub fn new(c_in: usize, c_out: usize, device: &Device) -> Self {
        let init = Initializer::KaimingUniform {
            gain: 1.0 / 3f64.sqrt(),
            fan_out_only: false,
        };
        SparseConvLayer {
            weight: init.init_with([27, c_in, c_out], Some(27 * c_in), Some(27 * c_out), device),
            bias: Initializer::Zeros.init([c_out], device),
        }
    }

    /// ReLU(conv(x)).
    pub fn forward(&self, x: &Tensor<2>, rules: &Rulebook) -> Tensor<2> {
        relu(sparse_conv(
            x,
            rules,
            &self.weight.val(),
            Some(&self.bias.val()),
        ))
    }
}

/// The active voxels of one level and their features.
#[derive(Clone, Debug)]
pub struct Level {
    /// Coordinates in this level's grid.
    pub coords: Vec<Coord>,
    /// Sites per axis of this level's grid.
    pub dims: [usize; 3],
    /// Features `[N, C]`, rows in `coords` order.
    pub features: Tensor<2>,
}

/// Channels of the four levels.
pub const WIDTHS: [usize; 4] = [16, 32, 64, 64];

/// The four-level sparse backbone.
#[derive(Module, Debug)]
pub struct SparseBackbone {
    input: SparseConvLayer,
    level1: SparseConvLayer,
    down: Vec<SparseConvLayer>,
    levels: Vec<SparseConvLayer>,
}

impl SparseBackbone {
    /// A backbone for voxels with `c_in` input features (x, y, z, r, g, b, class: 7).
    pub fn new(c_in: usize, device: &Device) -> Self {
        let w = WIDTHS;
        SparseBackbone {
            input: SparseConvLayer::new(c_in, w[0], device),
            level1: SparseConvLayer::new(w[0], w[0], device),
            down: (1..4)
                .map(|l| SparseConvLayer::new(w[l - 1], w[l], device))
                .collect(),
            levels: (1..4)
                .map(|l| SparseConvLayer::new(w[l], w[l], device))
                .collect(),
        }
    }

    /// The four levels' features for voxels `coords` (in a grid of `dims`) with input
    /// features `x` `[N, c_in]`.
    pub fn forward(&self, coords: &[Coord], dims: [usize; 3], x: Tensor<2>) -> Vec<Level> {
        let rules = Rulebook::submanifold(coords, 3);
        let f = self.input.forward(&x, &rules);
        let f = self.level1.forward(&f, &rules);
        let mut out = vec![Level {
            coords: coords.to_vec(),
            dims,
            features: f,
        }];
        for l in 0..3 {
            let prev = out.last().expect("level 1 is there");
            let down = Rulebook::strided(&prev.coords, prev.dims, 3, 2, 1);
            let dims = Rulebook::strided_dims(prev.dims, 3, 2, 1);
            let f = self.down[l].forward(&prev.features, &down);
            let same = Rulebook::submanifold(&down.out_coords, 3);
            let f = self.levels[l].forward(&f, &same);
            out.push(Level {
                coords: down.out_coords,
                dims,
                features: f,
            });
        }
        out
    }
}

fn ints(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// Voxel set abstraction: for nodes at level-1 voxel coordinates `nodes`, the concatenation
/// of the level-2..4 features at their voxels (zeros where inactive) and the bilinear BEV
/// features of level 4 (summed over height): `[K, C2 + C3 + 2·C4]`.
pub fn voxel_set_abstraction(levels: &[Level], nodes: &[[f64; 3]]) -> Tensor<2> {
    assert_eq!(levels.len(), 4, "four levels");
    let device = levels[0].features.device();
    let mut parts = Vec::new();
    for (l, level) in levels.iter().enumerate().skip(1) {
        let scale = (1usize << l) as f64;
        let at: CoordMap<usize> = level
            .coords
            .iter()
            .enumerate()
            .map(|(i, &c)| (c, i))
            .collect();
        let n = level.coords.len();
        let c = level.features.dims()[1];
        // A zero row at index n stands for inactive voxels.
        let padded = Tensor::cat(
            vec![level.features.clone(), Tensor::<2>::zeros([1, c], &device)],
            0,
        );
        let idx: Vec<i64> = nodes
            .iter()
            .map(|v| {
                let q = v.map(|x| (x / scale).floor() as i32);
                at.get(&q).map_or(n as i64, |&i| i as i64)
            })
            .collect();
        parts.push(padded.select(0, ints(idx, &device)));
    }
    parts.push(bev(&levels[3], nodes, 8.0));
    Tensor::cat(parts, 1)
}

/// Bilinear interpolation of the height-collapsed features of `level` (stride `scale`) at the
/// nodes' (x, y), sample points at the voxel centres.
fn bev(level: &Level, nodes: &[[f64; 3]], scale: f64) -> Tensor<2> {
    let device = level.features.device();
    let [nx, ny, _] = level.dims;
    let c = level.features.dims()[1];
    // Column of every active voxel in the BEV grid; the grid's extra last row is zeros.
    let cells = nx * ny;
    let col: Vec<i64> = level
        .coords
        .iter()
        .map(|q| (q[0] as usize * ny + q[1] as usize) as i64)
        .collect();
    let grid = Tensor::<2>::zeros([cells + 1, c], &device).select_assign(
        0,
        ints(col, &device),
        level.features.clone(),
        burn::tensor::IndexingUpdateOp::Add,
    );
    let mut idx: [Vec<i64>; 4] = std::array::from_fn(|_| Vec::with_capacity(nodes.len()));
    let mut w: [Vec<f32>; 4] = std::array::from_fn(|_| Vec::with_capacity(nodes.len()));
    for v in nodes {
        // Voxel centres of the level sit at (i + ½)·scale in level-1 units.
        let (gx, gy) = (v[0] / scale - 0.5, v[1] / scale - 0.5);
        let (x0, y0) = (gx.floor(), gy.floor());
        let (fx, fy) = (gx - x0, gy - y0);
        for (corner, (dx, dy)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            let (x, y) = (x0 as i64 + dx, y0 as i64 + dy);
            let inside = x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny;
            idx[corner].push(if inside {
                x * ny as i64 + y
            } else {
                cells as i64
            });
            let wx = if dx == 0 { 1.0 - fx } else { fx };
            let wy = if dy == 0 { 1.0 - fy } else { fy };
            w[corner].push((wx * wy) as f32);
        }
    }
    let k = nodes.len();
    let mut out = Tensor::<2>::zeros([k, c], &device);
    for corner in 0..4 {
        let f = grid
            .clone()
            .select(0, ints(std::mem::take(&mut idx[corner]), &device));
        let wt = Tensor::<1>::from_data(
            TensorData::new(std::mem::take(&mut w[corner]), [k]),
            &device,
        )
        .unsqueeze_dim::<2>(1)
        .expand([k, c]);
        out = out + f * wt;
    }
    out
}

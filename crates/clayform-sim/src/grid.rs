//! The background grid, stored block-major: 4 × 4 × 4 nodes per block, each block contiguous.
//!
//! Blocks serve three purposes: locality of the 3 × 3 × 3 stencil, clearing and updating only
//! the blocks that hold mass, and race-free parallel scatter. A particle whose stencil base lies
//! in block `b` writes only nodes of blocks `b` and `b + 1` (per axis); blocks of equal parity
//! along all three axes (one of 8 colours) are two blocks apart, so their writes never overlap
//! and one colour's blocks can be scattered concurrently. Each node then sums its contributions
//! in a fixed order (colour, then particle index) whatever the thread count: results are
//! bitwise reproducible.

use crate::math::Real;

/// Nodes per block edge.
pub const B: usize = 4;
/// Nodes per block.
pub const B3: usize = B * B * B;

/// Momentum (or velocity after the grid update) in `[0..3]`, mass in `[3]`.
pub type Node = [Real; 4];

/// Grid storage: the layout and the nodes.
#[derive(Clone)]
pub struct Grid {
    /// Sizes and index maps.
    pub layout: Layout,
    /// Block-major node storage.
    pub nodes: Vec<Node>,
}

impl Grid {
    /// A zeroed grid of `size` nodes (padded to whole blocks).
    pub fn new(size: [usize; 3]) -> Self {
        let layout = Layout {
            size,
            blocks: size.map(|n| n.div_ceil(B)),
        };
        Grid {
            layout,
            nodes: vec![[0.0; 4]; layout.num_blocks() * B3],
        }
    }

    /// Sum of node masses (for conservation checks).
    pub fn total_mass(&self) -> f64 {
        self.nodes.iter().map(|n| n[3] as f64).sum()
    }
}

/// Sizes of the grid and its index maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Nodes per axis (the physical size).
    pub size: [usize; 3],
    /// Blocks per axis.
    pub blocks: [usize; 3],
}

impl Layout {
    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks[0] * self.blocks[1] * self.blocks[2]
    }

    /// Linear block index of block coordinates.
    #[inline(always)]
    pub fn block_index(&self, b: [usize; 3]) -> usize {
        (b[0] * self.blocks[1] + b[1]) * self.blocks[2] + b[2]
    }

    /// Block coordinates of a linear block index.
    #[inline(always)]
    pub fn block_coords(&self, l: usize) -> [usize; 3] {
        let k = l % self.blocks[2];
        let ij = l / self.blocks[2];
        [ij / self.blocks[1], ij % self.blocks[1], k]
    }

    /// Storage index of node `(i, j, k)`.
    #[inline(always)]
    pub fn node_index(&self, i: usize, j: usize, k: usize) -> usize {
        let b = self.block_index([i / B, j / B, k / B]);
        b * B3 + ((i % B) * B + (j % B)) * B + (k % B)
    }

    /// Storage offsets of the three stencil nodes `base + 0..3` along each axis: node
    /// `(base + (i, j, k))` is at `o[0][i] + o[1][j] + o[2][k]`. Computed once per particle
    /// instead of once per node.
    #[inline(always)]
    pub fn stencil_offsets(&self, base: [usize; 3]) -> [[usize; 3]; 3] {
        let stride = [
            self.blocks[1] * self.blocks[2] * B3,
            self.blocks[2] * B3,
            B3,
        ];
        let local = [B * B, B, 1];
        std::array::from_fn(|a| {
            std::array::from_fn(|o| {
                let n = base[a] + o;
                (n / B) * stride[a] + (n % B) * local[a]
            })
        })
    }

    /// Linear index of the block holding stencil base node `base` (the block a particle is
    /// binned in).
    #[inline(always)]
    pub fn block_of_base(&self, base: [usize; 3]) -> u32 {
        self.block_index([base[0] / B, base[1] / B, base[2] / B]) as u32
    }

    /// Colour (0..8) of a block: the parities of its coordinates.
    #[inline(always)]
    pub fn colour(b: [usize; 3]) -> usize {
        (b[0] & 1) | ((b[1] & 1) << 1) | ((b[2] & 1) << 2)
    }
}

/// A raw view of the node array for the colour-phased parallel scatter.
#[derive(Clone, Copy)]
pub(crate) struct NodesPtr(*mut Node);

impl NodesPtr {
    /// Wraps the start of the node storage.
    pub(crate) fn new(nodes: &mut [Node]) -> Self {
        NodesPtr(nodes.as_mut_ptr())
    }

    /// Pointer to node `n` (a method, so closures capture the `Sync` wrapper, not the field).
    ///
    /// # Safety
    /// `n` is within the storage the pointer was made from.
    #[inline(always)]
    pub(crate) unsafe fn at(self, n: usize) -> *mut Node {
        unsafe { self.0.add(n) }
    }
}

// SAFETY: concurrent writers touch disjoint nodes (the colouring argument in the module docs);
// the pointer outlives every phase (it borrows `Grid::nodes` for the duration of the scatter).
unsafe impl Send for NodesPtr {}
unsafe impl Sync for NodesPtr {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_index_is_a_bijection_onto_storage() {
        let grid = Grid::new([10, 7, 9]);
        let g = grid.layout;
        let mut seen = vec![false; grid.nodes.len()];
        for i in 0..10 {
            for j in 0..7 {
                for k in 0..9 {
                    let n = g.node_index(i, j, k);
                    assert!(!std::mem::replace(&mut seen[n], true));
                }
            }
        }
        for l in 0..g.num_blocks() {
            assert_eq!(g.block_index(g.block_coords(l)), l);
        }
        for base in [[0, 0, 0], [2, 3, 6], [7, 4, 6]] {
            let o = g.stencil_offsets(base);
            for (i, j, k) in [(0, 0, 0), (1, 2, 0), (2, 2, 2), (0, 1, 2)] {
                assert_eq!(
                    o[0][i] + o[1][j] + o[2][k],
                    g.node_index(base[0] + i, base[1] + j, base[2] + k)
                );
            }
        }
    }

    #[test]
    fn same_colour_blocks_have_disjoint_stencils() {
        // Bases in block b reach nodes [4b, 4b + 5]; same-colour neighbours start at 4(b+2).
        for b in 0..10usize {
            let hi = B * b + (B - 1) + 2;
            let next_same_colour_lo = B * (b + 2);
            assert!(hi < next_same_colour_lo);
        }
    }
}

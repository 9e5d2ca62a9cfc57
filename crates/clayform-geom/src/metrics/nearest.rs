//! Nearest neighbours from one set into another, shared by CD and DCD.

use crate::kdtree::PointIndex;
use crate::math::{Point, Real, dist2};

/// For each point of a query set: its nearest neighbour in the other set.
#[derive(Clone, Debug, PartialEq)]
pub struct NearestNeighbours {
    /// Index of the nearest neighbour in the other set.
    pub index: Vec<usize>,
    /// Squared distance to it.
    pub dist2: Vec<Real>,
    /// Size of the other set.
    pub other_len: usize,
}

/// Above this many distance evaluations a k-d tree beats the brute-force scan.
const BRUTE_FORCE_LIMIT: usize = 1 << 20;

/// Nearest neighbour in `to` of every point of `from`. The brute-force path (small sets, the
/// 300-point states of the planner) breaks ties by the lowest index, as the reference CUDA kernel
/// does; the k-d tree path (large sets) may break exact ties either way.
///
/// # Panics
/// If `to` is empty while `from` is not.
pub fn nearest_neighbours(from: &[Point], to: &[Point]) -> NearestNeighbours {
    assert!(
        from.is_empty() || !to.is_empty(),
        "nearest neighbour in an empty set"
    );
    let (index, dist2): (Vec<usize>, Vec<Real>) =
        if from.len().saturating_mul(to.len()) <= BRUTE_FORCE_LIMIT {
            let xs: Vec<Real> = to.iter().map(|p| p.x).collect();
            let ys: Vec<Real> = to.iter().map(|p| p.y).collect();
            let zs: Vec<Real> = to.iter().map(|p| p.z).collect();
            from.iter()
                .map(|p| {
                    let mut best = (0usize, Real::INFINITY);
                    for j in 0..xs.len() {
                        let (dx, dy, dz) = (xs[j] - p.x, ys[j] - p.y, zs[j] - p.z);
                        let d2 = dx * dx + dy * dy + dz * dz;
                        if d2 < best.1 {
                            best = (j, d2);
                        }
                    }
                    best
                })
                .unzip()
        } else {
            let index = PointIndex::new(to);
            from.iter()
                .map(|p| {
                    let n = index.nearest(p).expect("non-empty index");
                    // Recompute exactly so both paths give bit-identical distances.
                    (n.index, dist2(p, &to[n.index]))
                })
                .unzip()
        };
    NearestNeighbours {
        index,
        dist2,
        other_len: to.len(),
    }
}

//! k-d tree queries over a fixed point set (kiddo's immutable tree).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::math::{Point, Real};

/// A neighbour found by a query: index into the indexed set and Euclidean distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Index of the point in the set the index was built from.
    pub index: usize,
    /// Euclidean distance to the query (metres).
    pub distance: Real,
}

/// A spatial index over a point set for nearest, k-nearest and radius queries.
pub struct PointIndex {
    tree: Option<ImmutableKdTree<Real, 3>>,
    len: usize,
}

impl PointIndex {
    /// Builds the index. Indices returned by queries refer to `points`.
    ///
    /// # Panics
    /// If `points` has more than `u32::MAX` entries.
    pub fn new(points: &[Point]) -> Self {
        assert!(
            points.len() <= u32::MAX as usize,
            "too many points for the index"
        );
        let raw: Vec<[Real; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        // kiddo refuses to build an empty tree; an empty index answers every query with nothing.
        let tree = (!raw.is_empty()).then(|| {
            ImmutableKdTree::new_from_slice(&raw).expect("k-d tree construction of finite points")
        });
        PointIndex {
            tree,
            len: points.len(),
        }
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the index is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest indexed point to `q`; `None` for an empty index.
    pub fn nearest(&self, q: &Point) -> Option<Neighbour> {
        let tree = self.tree.as_ref()?;
        let n = tree
            .query(&[q.x, q.y, q.z])
            .nearest_one::<SquaredEuclidean<Real>>()
            .execute();
        Some(Neighbour {
            index: n.item as usize,
            distance: n.distance.sqrt(),
        })
    }

    /// The `k` nearest indexed points to `q`, closest first (fewer if the set is smaller).
    pub fn k_nearest(&self, q: &Point, k: usize) -> Vec<Neighbour> {
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return Vec::new();
        };
        let Some(tree) = &self.tree else {
            return Vec::new();
        };
        tree.query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<Real>>(k)
            .execute()
            .into_iter()
            .map(|n| Neighbour {
                index: n.item as usize,
                distance: n.distance.sqrt(),
            })
            .collect()
    }

    /// All indexed points within `radius` of `q` (inclusive), closest first (ties by index).
    pub fn within(&self, q: &Point, radius: Real) -> Vec<Neighbour> {
        let mut out = self.within_unsorted(q, radius);
        out.sort_by(closer);
        out
    }

    /// The `cap` nearest of the points within `radius` of `q`, closest first (ties by index):
    /// `within(q, radius)` cut to `cap`, with only the kept ones sorted (a state graph keeps
    /// 12 of some 40 neighbours per node).
    pub fn nearest_within(&self, q: &Point, radius: Real, cap: usize) -> Vec<Neighbour> {
        let mut out = self.within_unsorted(q, radius);
        if cap == 0 {
            out.clear();
        } else if cap < out.len() {
            out.select_nth_unstable_by(cap - 1, closer);
            out.truncate(cap);
        }
        out.sort_by(closer);
        out
    }

    fn within_unsorted(&self, q: &Point, radius: Real) -> Vec<Neighbour> {
        let Some(tree) = &self.tree else {
            return Vec::new();
        };
        tree.query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<Real>>(radius * radius)
            .unsorted()
            .execute()
            .into_iter()
            .map(|n| Neighbour {
                index: n.item as usize,
                distance: n.distance.sqrt(),
            })
            .collect()
    }
}

/// The order of query results: nearer first, ties by index.
fn closer(a: &Neighbour, b: &Neighbour) -> std::cmp::Ordering {
    a.distance
        .total_cmp(&b.distance)
        .then(a.index.cmp(&b.index))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::dist2;

    fn cloud(n: usize) -> Vec<Point> {
        // A deterministic scatter without an RNG dependency.
        (0..n)
            .map(|i| {
                let t = i as Real;
                Point::new(
                    (t * 0.618_033_988_7).fract(),
                    (t * 0.414_213_562_3).fract(),
                    (t * 0.732_050_807_5).fract(),
                )
            })
            .collect()
    }

    #[test]
    fn queries_agree_with_brute_force() {
        let pts = cloud(2000);
        let idx = PointIndex::new(&pts);
        for q in cloud(57).iter().map(|p| Point::new(p.y, p.z, p.x)) {
            let mut brute: Vec<(Real, usize)> = pts
                .iter()
                .enumerate()
                .map(|(i, p)| (dist2(p, &q), i))
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0));
            let n = idx.nearest(&q).unwrap();
            assert!((n.distance - brute[0].0.sqrt()).abs() < 1e-12);
            let k = idx.k_nearest(&q, 7);
            for (a, b) in k.iter().zip(&brute) {
                assert!((a.distance - b.0.sqrt()).abs() < 1e-12);
            }
            let r = 0.1;
            let w = idx.within(&q, r);
            assert_eq!(w.len(), brute.iter().filter(|b| b.0 <= r * r).count());
            for cap in [0, 1, 5, w.len(), w.len() + 3] {
                let near = idx.nearest_within(&q, r, cap);
                assert_eq!(near, w[..cap.min(w.len())], "cap {cap}");
            }
        }
        // Ties (a grid, as FPS of voxel centres gives) are broken by index, as `within` does.
        let grid: Vec<Point> = (0..125)
            .map(|i| Point::new((i % 5) as Real, (i / 5 % 5) as Real, (i / 25) as Real))
            .collect();
        let idx = PointIndex::new(&grid);
        let q = Point::new(2.0, 2.0, 2.0);
        let w = idx.within(&q, 1.5);
        assert_eq!(w.len(), 1 + 6 + 12);
        for cap in 1..w.len() {
            assert_eq!(idx.nearest_within(&q, 1.5, cap), w[..cap]);
        }
    }
}

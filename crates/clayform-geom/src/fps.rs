//! Farthest point sampling (paper Sec. III-B: `s_t = FPS(O_t)`).
//!
//! Deterministic: the first sample is a fixed index, and each next sample is the point whose
//! distance to the samples so far is largest, ties going to the lowest index. The result does not
//! depend on thread count: the max–min reduction uses the same total order as the serial scan.

use rayon::prelude::*;

use crate::error::{GeomError, Result};
use crate::math::{Point, Real};

/// The `k` points that [`farthest_point_sampling`] picks from `points` (start index 0), in
/// sampling order: a state, a goal or a truth set of `k` points.
///
/// # Errors
/// As [`farthest_point_sampling`].
pub fn farthest_points(points: &[Point], k: usize) -> Result<Vec<Point>> {
    Ok(farthest_point_sampling(points, k, 0)?
        .into_iter()
        .map(|i| points[i])
        .collect())
}

/// Picks `k` distinct indices of `points` by farthest point sampling, starting at `start`.
///
/// # Errors
/// An empty set, `k > points.len()`, `k == 0`, or `start` out of range.
pub fn farthest_point_sampling(points: &[Point], k: usize, start: usize) -> Result<Vec<usize>> {
    let n = points.len();
    if n == 0 {
        return Err(GeomError::Invalid(
            "farthest point sampling of an empty set".into(),
        ));
    }
    if k == 0 || k > n {
        return Err(GeomError::Invalid(format!(
            "cannot sample k = {k} points from a set of {n}"
        )));
    }
    if start >= n {
        return Err(GeomError::Invalid(format!(
            "start index {start} out of range for {n} points"
        )));
    }
    // Structure of arrays keeps the inner loop vectorisable.
    let xs: Vec<Real> = points.iter().map(|p| p.x).collect();
    let ys: Vec<Real> = points.iter().map(|p| p.y).collect();
    let zs: Vec<Real> = points.iter().map(|p| p.z).collect();
    let mut min_d2 = vec![Real::INFINITY; n];
    let mut picked = Vec::with_capacity(k);
    let mut current = start;
    // Chunks big enough that rayon's overhead stays below the arithmetic.
    const CHUNK: usize = 8192;
    for _ in 0..k {
        picked.push(current);
        // A picked point can never be picked again, even among exact duplicates.
        min_d2[current] = Real::NEG_INFINITY;
        let (cx, cy, cz) = (xs[current], ys[current], zs[current]);
        let update = |(c, d): (usize, &mut [Real])| -> (Real, usize) {
            let base = c * CHUNK;
            let mut best = (Real::NEG_INFINITY, usize::MAX);
            for (o, m) in d.iter_mut().enumerate() {
                let i = base + o;
                let dx = xs[i] - cx;
                let dy = ys[i] - cy;
                let dz = zs[i] - cz;
                let d2 = dx * dx + dy * dy + dz * dz;
                if d2 < *m {
                    *m = d2;
                }
                if *m > best.0 {
                    best = (*m, i);
                }
            }
            best
        };
        let pick = |a: (Real, usize), b: (Real, usize)| {
            if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                b
            } else {
                a
            }
        };
        let best = if n >= 4 * CHUNK {
            min_d2
                .par_chunks_mut(CHUNK)
                .enumerate()
                .map(update)
                .reduce(|| (Real::NEG_INFINITY, usize::MAX), pick)
        } else {
            min_d2
                .chunks_mut(CHUNK)
                .enumerate()
                .map(update)
                .fold((Real::NEG_INFINITY, usize::MAX), pick)
        };
        current = best.1;
    }
    Ok(picked)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_clear() {
        let pts = vec![Point::origin(); 3];
        assert!(farthest_point_sampling(&[], 1, 0).is_err());
        let e = farthest_point_sampling(&pts, 4, 0).unwrap_err().to_string();
        assert!(e.contains("k = 4") && e.contains("3"), "{e}");
        assert!(farthest_point_sampling(&pts, 1, 3).is_err());
    }

    #[test]
    fn duplicates_still_give_distinct_indices() {
        let pts = vec![Point::origin(); 5];
        let mut idx = farthest_point_sampling(&pts, 5, 2).unwrap();
        assert_eq!(idx[0], 2);
        idx.sort();
        assert_eq!(idx, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn line_picks_the_ends_first() {
        let pts: Vec<Point> = (0..11).map(|i| Point::new(i as Real, 0.0, 0.0)).collect();
        assert_eq!(farthest_point_sampling(&pts, 3, 0).unwrap(), vec![0, 10, 5]);
    }
}

//! Farthest point sampling against a brute-force reimplementation of its definition.

use clayform_geom::{Point, farthest_point_sampling, farthest_points};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The definition, computed the slow way: each pick maximises the min distance to all previous
/// picks (recomputed from scratch), ties to the lowest index.
fn brute(points: &[Point], k: usize, start: usize) -> Vec<usize> {
    let mut picked = vec![start];
    while picked.len() < k {
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        for (i, p) in points.iter().enumerate() {
            if picked.contains(&i) {
                continue;
            }
            let d = picked
                .iter()
                .map(|&j| (p - points[j]).norm_squared())
                .fold(f64::INFINITY, f64::min);
            if d > best.0 {
                best = (d, i);
            }
        }
        picked.push(best.1);
    }
    picked
}

#[test]
fn matches_brute_force_and_has_the_max_min_property() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for &(n, k) in &[(1usize, 1usize), (10, 10), (200, 37), (1000, 64)] {
        // Points on a coarse lattice so exact distance ties occur.
        let pts: Vec<Point> = (0..n)
            .map(|_| {
                Point::new(
                    rng.gen_range(0..12) as f64 * 0.01,
                    rng.gen_range(0..12) as f64 * 0.01,
                    rng.gen_range(0..5) as f64 * 0.01,
                )
            })
            .collect();
        let start = n / 3;
        let ours = farthest_point_sampling(&pts, k, start).unwrap();
        assert_eq!(ours, brute(&pts, k, start), "n = {n}, k = {k}");
        let mut sorted = ours.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), k, "indices are distinct");
    }
}

#[test]
fn large_sets_take_the_parallel_path_with_the_same_answer() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let pts: Vec<Point> = (0..40_000)
        .map(|_| Point::new(rng.r#gen(), rng.r#gen(), rng.r#gen()))
        .collect();
    let ours = farthest_point_sampling(&pts, 12, 0).unwrap();
    assert_eq!(ours, brute(&pts, 12, 0));
    // The points themselves, in the same order.
    let picked: Vec<Point> = brute(&pts, 12, 0).into_iter().map(|i| pts[i]).collect();
    assert_eq!(farthest_points(&pts, 12).unwrap(), picked);
}

#[test]
fn k_larger_than_n_is_an_error() {
    let pts = vec![Point::origin(); 4];
    let e = farthest_point_sampling(&pts, 5, 0).unwrap_err().to_string();
    assert!(e.contains("k = 5"), "{e}");
}

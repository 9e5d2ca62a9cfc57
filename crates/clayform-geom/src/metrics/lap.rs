//! Dense linear assignment by the Jonker–Volgenant algorithm (LAPJV, Computing 38, 1987):
//! column reduction, reduction transfer, two passes of augmenting row reduction, then
//! Dijkstra-style shortest augmenting paths for the rows still free.
//!
//! Hand-written because the `lsap` crate (a shortest-augmenting-path solver without JV's
//! initialisation) measured 3.5 ms for a 300 × 300 Euclidean cost matrix, and the EMD loss of the
//! planner and the dynamics training needs it far below that (`cargo bench -p clayform-geom`,
//! docs/BENCHMARKS.md). The tests check it against `lsap` and against brute force.

use crate::math::Real;

/// Solves `min Σ_i cost[i][σ(i)]` over permutations σ of a square `n × n` cost matrix given
/// row-major. Returns `σ` as `row → column`.
///
/// # Panics
/// If `cost.len() != n * n` or a cost is NaN.
pub fn linear_assignment(cost: &[Real], n: usize) -> Vec<usize> {
    assert_eq!(cost.len(), n * n, "cost matrix is not {n} × {n}");
    assert!(cost.iter().all(|c| !c.is_nan()), "NaN in the cost matrix");
    match n {
        0 => return Vec::new(),
        1 => return vec![0],
        _ => {}
    }
    let c = |i: usize, j: usize| cost[i * n + j];
    const FREE: usize = usize::MAX;
    let mut rowsol = vec![FREE; n];
    let mut colsol = vec![FREE; n];
    let mut v = vec![0.0 as Real; n];
    let mut matches = vec![0u32; n];

    // Column reduction: each column to its cheapest row (the first on ties), then the rows
    // claimed by several columns keep the cheapest of them, scanning columns right to left as
    // JV do. The minima are found row by row, the cache-friendly order.
    let mut colmin = cost[..n].to_vec();
    let mut argmin = vec![0usize; n];
    for i in 1..n {
        let row = &cost[i * n..(i + 1) * n];
        for j in 0..n {
            if row[j] < colmin[j] {
                colmin[j] = row[j];
                argmin[j] = i;
            }
        }
    }
    for j in (0..n).rev() {
        let imin = argmin[j];
        v[j] = colmin[j];
        matches[imin] += 1;
        if matches[imin] == 1 {
            rowsol[imin] = j;
            colsol[j] = imin;
        } else if v[j] < v[rowsol[imin]] {
            let j1 = rowsol[imin];
            rowsol[imin] = j;
            colsol[j] = imin;
            colsol[j1] = FREE;
        } else {
            colsol[j] = FREE;
        }
    }

    // Reduction transfer from the rows assigned once.
    let mut free = Vec::with_capacity(n);
    for i in 0..n {
        if matches[i] == 0 {
            free.push(i);
        } else if matches[i] == 1 {
            let j1 = rowsol[i];
            let mut min = Real::INFINITY;
            for j in 0..n {
                if j != j1 {
                    min = min.min(c(i, j) - v[j]);
                }
            }
            v[j1] -= min;
        }
    }

    // Augmenting row reduction, two passes. JV retry a displaced row at once; with real-valued
    // costs that bounces between near-equal columns for tens of thousands of steps, each lowering
    // a price by a hair (measured: 58k steps, 15 ms, for a 300-point EMD). Displaced rows wait
    // for the next pass or the shortest-path phase instead, which resolves them exactly
    // (measured fastest of retry budgets 0, n, 2n, 8n).
    for _ in 0..2 {
        let queue = std::mem::take(&mut free);
        for i in queue {
            let (mut umin, mut j1) = (c(i, 0) - v[0], 0usize);
            let (mut usubmin, mut j2) = (Real::INFINITY, 0usize);
            for j in 1..n {
                let h = c(i, j) - v[j];
                if h < usubmin {
                    if h >= umin {
                        usubmin = h;
                        j2 = j;
                    } else {
                        usubmin = umin;
                        umin = h;
                        j2 = j1;
                        j1 = j;
                    }
                }
            }
            let mut i0 = colsol[j1];
            if umin < usubmin {
                v[j1] -= usubmin - umin;
            } else if i0 != FREE {
                j1 = j2;
                i0 = colsol[j2];
            }
            rowsol[i] = j1;
            colsol[j1] = i;
            if i0 != FREE {
                rowsol[i0] = FREE;
                free.push(i0);
            }
        }
    }

    // Shortest augmenting paths for the remaining free rows: Dijkstra over columns in reduced
    // costs. Unlike JV's original two sweeps per scanned column (relax, then look for the new
    // minimum), one fused sweep relaxes and finds the next minimum (measured 1.4× faster here).
    let mut d = vec![0.0 as Real; n];
    let mut pred = vec![0usize; n];
    let mut todo: Vec<usize> = Vec::with_capacity(n);
    let mut scanned: Vec<usize> = Vec::with_capacity(n);
    for &freerow in &free {
        todo.clear();
        scanned.clear();
        let row = &cost[freerow * n..(freerow + 1) * n];
        let mut best = (Real::INFINITY, 0usize);
        for j in 0..n {
            d[j] = row[j] - v[j];
            pred[j] = freerow;
            todo.push(j);
            best = next_best(best, d[j], j, colsol[j] == FREE);
        }
        let (min, endofpath) = loop {
            let (min, k1) = best;
            let j1 = todo[k1];
            if colsol[j1] == FREE {
                break (min, j1);
            }
            todo.swap_remove(k1);
            scanned.push(j1);
            let i = colsol[j1];
            let row = &cost[i * n..(i + 1) * n];
            let h = row[j1] - v[j1] - min;
            best = (Real::INFINITY, 0);
            for (k, &j) in todo.iter().enumerate() {
                // SAFETY: todo holds column indices < n; row, v, d and pred have length n.
                unsafe {
                    let dj = d.get_unchecked_mut(j);
                    let v2 = *row.get_unchecked(j) - *v.get_unchecked(j) - h;
                    if v2 < *dj {
                        *dj = v2;
                        *pred.get_unchecked_mut(j) = i;
                    }
                    best = next_best(best, *dj, k, *colsol.get_unchecked(j) == FREE);
                }
            }
        };
        // Prices of the scanned columns move so that reduced costs stay non-negative.
        for &j in &scanned {
            v[j] += d[j] - min;
        }
        // Flip the alternating path.
        let mut j = endofpath;
        loop {
            let i = pred[j];
            colsol[j] = i;
            std::mem::swap(&mut rowsol[i], &mut j);
            if i == freerow {
                break;
            }
        }
    }
    debug_assert!(rowsol.iter().all(|&j| j != FREE));
    rowsol
}

/// The running minimum of a Dijkstra sweep; on equal distances a free column wins, so that an
/// augmenting path ends as soon as one is available.
#[inline(always)]
fn next_best(best: (Real, usize), dj: Real, k: usize, free: bool) -> (Real, usize) {
    if dj < best.0 || (dj == best.0 && free) {
        (dj, k)
    } else {
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn total(cost: &[Real], n: usize, sol: &[usize]) -> Real {
        sol.iter().enumerate().map(|(i, &j)| cost[i * n + j]).sum()
    }

    fn is_permutation(sol: &[usize]) -> bool {
        let mut seen = vec![false; sol.len()];
        sol.iter()
            .all(|&j| j < sol.len() && !std::mem::replace(&mut seen[j], true))
    }

    fn brute(cost: &[Real], n: usize) -> Real {
        fn rec(cost: &[Real], n: usize, i: usize, used: &mut [bool]) -> Real {
            if i == n {
                return 0.0;
            }
            let mut best = Real::INFINITY;
            for j in 0..n {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[i * n + j] + rec(cost, n, i + 1, used));
                    used[j] = false;
                }
            }
            best
        }
        rec(cost, n, 0, &mut vec![false; n])
    }

    #[test]
    fn matches_brute_force_on_small_problems() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in 1..=7 {
            for _ in 0..40 {
                // Integer costs make ties (and JV's tie paths) common.
                let cost: Vec<Real> = (0..n * n).map(|_| rng.gen_range(0..5) as Real).collect();
                let sol = linear_assignment(&cost, n);
                assert!(is_permutation(&sol));
                assert_eq!(total(&cost, n, &sol), brute(&cost, n), "n = {n}: {cost:?}");
            }
        }
    }

    #[test]
    fn matches_lsap_on_random_euclidean_problems() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for &n in &[10usize, 50, 300] {
            let a: Vec<[Real; 3]> = (0..n).map(|_| rng.r#gen()).collect();
            let b: Vec<[Real; 3]> = (0..n).map(|_| rng.r#gen()).collect();
            let cost: Vec<Real> = a
                .iter()
                .flat_map(|p| {
                    b.iter().map(move |q| {
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt()
                    })
                })
                .collect();
            let sol = linear_assignment(&cost, n);
            assert!(is_permutation(&sol));
            let (rows, cols) = lsap::solve(n, n, &cost, false).unwrap();
            let reference: Real = rows.iter().zip(&cols).map(|(&i, &j)| cost[i * n + j]).sum();
            let ours = total(&cost, n, &sol);
            assert!(
                (ours - reference).abs() <= 1e-9 * reference,
                "{ours} vs {reference}"
            );
        }
    }

    #[test]
    fn handles_constant_and_negative_costs() {
        let n = 6;
        let sol = linear_assignment(&vec![3.0; n * n], n);
        assert!(is_permutation(&sol));
        let cost: Vec<Real> = (0..n * n).map(|k| -((k * 7 % 11) as Real)).collect();
        let sol = linear_assignment(&cost, n);
        assert_eq!(total(&cost, n, &sol), brute(&cost, n));
    }
}

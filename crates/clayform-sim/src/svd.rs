//! Singular value decomposition of 3 × 3 matrices for the per-particle constitutive update.
//!
//! One-sided Jacobi: the eigenvectors `V` of `AᵀA` by cyclic Jacobi rotations, then `U` and the
//! singular values from a Givens QR of `A V`. Both `U` and `V` are rotations (det = +1); the last
//! singular value carries the sign of det A, the "signed" SVD MPM codes use (Taichi's `ti.svd`,
//! as PlasticineLab calls it), so that `R = U Vᵀ` is the rotation of the polar decomposition.
//! nalgebra's general SVD is several times slower for this fixed small case and returns
//! reflections; the tests compare the two.

use crate::math::{Mat3, Real, Vec3};

/// `A = U · diag(sigma) · Vᵀ` with `U`, `V` rotations and `sigma` sorted by decreasing magnitude
/// (`sigma[0] ≥ sigma[1] ≥ |sigma[2]|`).
#[derive(Clone, Copy, Debug)]
pub struct Svd3 {
    /// Left rotation.
    pub u: Mat3,
    /// Singular values (the last may be negative).
    pub sigma: Vec3,
    /// Right rotation.
    pub v: Mat3,
}

/// Rotation `(c, s, t = s/c)` that zeroes the off-diagonal `apq` of a symmetric 2 × 2 block
/// (Golub & Van Loan, Alg. 8.4.1, arranged for two square roots and two divisions: the chain of
/// dependent rotations is latency-bound).
#[inline(always)]
fn sym_schur2(app: Real, aqq: Real, apq: Real) -> (Real, Real, Real) {
    if apq.abs() <= Real::MIN_POSITIVE {
        return (1.0, 0.0, 0.0);
    }
    let d = aqq - app;
    let e = 2.0 * apq;
    // t = e / (d + sign(d)·sqrt(d² + e²)), the smaller root of t² + 2τt − 1 = 0 with τ = d/e.
    let t = if d >= 0.0 {
        e / (d + (d * d + e * e).sqrt())
    } else {
        e / (d - (d * d + e * e).sqrt())
    };
    let c = 1.0 / (1.0 + t * t).sqrt();
    (c, t * c, t)
}

/// Signed SVD of a 3 × 3 matrix.
pub fn svd3(a: &Mat3) -> Svd3 {
    // Plain arrays, row-major: fixed-size loops the compiler unrolls without bounds checks.
    let a: [[Real; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]));
    // Eigen-decomposition of the symmetric S = AᵀA by cyclic Jacobi, on its unique entries.
    let mut s = [[0.0 as Real; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            s[i][j] = a[0][i] * a[0][j] + a[1][i] * a[1][j] + a[2][i] * a[2][j];
        }
    }
    let mut v = [[1.0 as Real, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale = (s[0][0] + s[1][1] + s[2][2]).max(Real::MIN_POSITIVE);
    let tol = (4.0 * Real::EPSILON * scale) * (4.0 * Real::EPSILON * scale);
    for _sweep in 0..6 {
        let off = s[0][1] * s[0][1] + s[0][2] * s[0][2] + s[1][2] * s[1][2];
        if off <= tol {
            break;
        }
        for (p, q, r) in [(0usize, 1usize, 2usize), (0, 2, 1), (1, 2, 0)] {
            let spq = s[p][q];
            let (c, sn, t) = sym_schur2(s[p][p], s[q][q], spq);
            if sn == 0.0 {
                continue;
            }
            // S ← Jᵀ S J: the (p, q) entry vanishes, the diagonal moves by t·S_pq.
            s[p][p] -= t * spq;
            s[q][q] += t * spq;
            s[p][q] = 0.0;
            s[q][p] = 0.0;
            let (srp, srq) = (s[r][p], s[r][q]);
            s[r][p] = c * srp - sn * srq;
            s[p][r] = s[r][p];
            s[r][q] = sn * srp + c * srq;
            s[q][r] = s[r][q];
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - sn * vq;
                row[q] = sn * vp + c * vq;
            }
        }
    }
    // B = A V; order its columns by decreasing norm, keeping V a rotation.
    let mut b = [[0.0 as Real; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            b[i][j] = a[i][0] * v[0][j] + a[i][1] * v[1][j] + a[i][2] * v[2][j];
        }
    }
    let norm2 =
        |b: &[[Real; 3]; 3], j: usize| b[0][j] * b[0][j] + b[1][j] * b[1][j] + b[2][j] * b[2][j];
    let mut norms = [norm2(&b, 0), norm2(&b, 1), norm2(&b, 2)];
    // A column swap is a reflection: negate one of the two columns to stay a rotation.
    let swap = |i: usize,
                j: usize,
                b: &mut [[Real; 3]; 3],
                v: &mut [[Real; 3]; 3],
                norms: &mut [Real; 3]| {
        for m in [b, v] {
            for row in m.iter_mut() {
                let t = row[i];
                row[i] = row[j];
                row[j] = -t;
            }
        }
        norms.swap(i, j);
    };
    if norms[0] < norms[1] {
        swap(0, 1, &mut b, &mut v, &mut norms);
    }
    if norms[0] < norms[2] {
        swap(0, 2, &mut b, &mut v, &mut norms);
    }
    if norms[1] < norms[2] {
        swap(1, 2, &mut b, &mut v, &mut norms);
    }
    // Givens QR of B: U = Q, the diagonal of R are the singular values.
    let mut u = [[1.0 as Real, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
        // Zero b[q][p] with a rotation of rows p and q.
        let (x, y) = (b[p][p], b[q][p]);
        let h2 = x * x + y * y;
        if h2 <= Real::MIN_POSITIVE {
            continue;
        }
        let inv = 1.0 / h2.sqrt();
        let (c, sn) = (x * inv, y * inv);
        for k in 0..3 {
            let (bp, bq) = (b[p][k], b[q][k]);
            b[p][k] = c * bp + sn * bq;
            b[q][k] = -sn * bp + c * bq;
        }
        for row in &mut u {
            let (up, uq) = (row[p], row[q]);
            row[p] = c * up + sn * uq;
            row[q] = -sn * up + c * uq;
        }
    }
    Svd3 {
        u: Mat3::from_fn(|i, j| u[i][j]),
        sigma: Vec3::new(b[0][0], b[1][1], b[2][2]),
        v: Mat3::from_fn(|i, j| v[i][j]),
    }
}

/// Particles decomposed together by [`svd3_lanes`].
pub const LANES: usize = 4;

type L = [Real; LANES];

#[inline(always)]
fn lanes(f: impl Fn(usize) -> Real) -> L {
    std::array::from_fn(f)
}

/// [`svd3`] of `LANES` matrices at once: the same arithmetic laid out lane by lane, so that the
/// compiler issues one vector instruction for the four particles. The Jacobi rotations form a
/// chain of dependent square roots and divisions; four independent chains in one register hide
/// most of that latency (measured ≈ 3× the throughput of four scalar calls, docs/BENCHMARKS.md).
/// Results agree with [`svd3`] to rounding.
pub fn svd3_lanes(a: &[Mat3; LANES]) -> [Svd3; LANES] {
    svd3_lanes_warm(a, &[Mat3::identity(); LANES])
}

/// [`svd3_lanes`] started from rotations `v0` near the answer (each particle's previous right
/// rotation): Jacobi then works on `V0ᵀ AᵀA V0`, nearly diagonal, and mostly stops after one
/// sweep instead of two or three. `v0` is re-orthonormalised first (Gram–Schmidt), so rounding
/// cannot accumulate from substep to substep. The result does not depend on `v0` beyond rounding.
pub fn svd3_lanes_warm(a: &[Mat3; LANES], v0: &[Mat3; LANES]) -> [Svd3; LANES] {
    let am: [[L; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| lanes(|l| a[l][(i, j)])));
    let mut v: [[L; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| lanes(|l| v0[l][(i, j)])));
    for l in 0..LANES {
        // Columns c0, c1 by Gram–Schmidt, c2 = c0 × c1: a rotation again.
        let col = |v: &[[L; 3]; 3], j: usize| Vec3::new(v[0][j][l], v[1][j][l], v[2][j][l]);
        let c0 = col(&v, 0);
        let n0 = c0.norm();
        let c0 = if n0 > 0.5 { c0 / n0 } else { Vec3::x() };
        let c1 = col(&v, 1);
        let c1 = c1 - c0 * c0.dot(&c1);
        let n1 = c1.norm();
        let c1 = if n1 > 0.5 {
            c1 / n1
        } else {
            c0.cross(&Vec3::z())
                .try_normalize(0.1)
                .unwrap_or_else(|| c0.cross(&Vec3::y()).normalize())
        };
        let c2 = c0.cross(&c1);
        for (j, c) in [c0, c1, c2].iter().enumerate() {
            for i in 0..3 {
                v[i][j][l] = c[i];
            }
        }
    }
    let mut ata = [[[0.0 as Real; LANES]; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            ata[i][j] = lanes(|l| {
                am[0][i][l] * am[0][j][l] + am[1][i][l] * am[1][j][l] + am[2][i][l] * am[2][j][l]
            });
        }
    }
    // S = V0ᵀ (AᵀA) V0, made exactly symmetric.
    let mut t = [[[0.0 as Real; LANES]; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = lanes(|l| {
                ata[i][0][l] * v[0][j][l] + ata[i][1][l] * v[1][j][l] + ata[i][2][l] * v[2][j][l]
            });
        }
    }
    let mut s = [[[0.0 as Real; LANES]; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            s[i][j] = lanes(|l| {
                v[0][i][l] * t[0][j][l] + v[1][i][l] * t[1][j][l] + v[2][i][l] * t[2][j][l]
            });
            s[j][i] = s[i][j];
        }
    }
    let one = [1.0 as Real; LANES];
    let zero = [0.0 as Real; LANES];
    let tol = lanes(|l| {
        let scale = (s[0][0][l] + s[1][1][l] + s[2][2][l]).max(Real::MIN_POSITIVE);
        (4.0 * Real::EPSILON * scale) * (4.0 * Real::EPSILON * scale)
    });
    for _sweep in 0..6 {
        let converged = (0..LANES).all(|l| {
            s[0][1][l] * s[0][1][l] + s[0][2][l] * s[0][2][l] + s[1][2][l] * s[1][2][l] <= tol[l]
        });
        if converged {
            break;
        }
        for (p, q, r) in [(0usize, 1usize, 2usize), (0, 2, 1), (1, 2, 0)] {
            let spq = s[p][q];
            let mut c = one;
            let mut sn = zero;
            let mut t = zero;
            for l in 0..LANES {
                // Branch-free sym_schur2; a zero off-diagonal gives the identity rotation.
                let d = s[q][q][l] - s[p][p][l];
                let e = 2.0 * spq[l];
                let root = (d * d + e * e).sqrt();
                let den = d + root.copysign(d);
                let tl = if den != 0.0 { e / den } else { 0.0 };
                let cl = 1.0 / (1.0 + tl * tl).sqrt();
                t[l] = tl;
                c[l] = cl;
                sn[l] = tl * cl;
            }
            for l in 0..LANES {
                s[p][p][l] -= t[l] * spq[l];
                s[q][q][l] += t[l] * spq[l];
                s[p][q][l] = 0.0;
                s[q][p][l] = 0.0;
                let (srp, srq) = (s[r][p][l], s[r][q][l]);
                s[r][p][l] = c[l] * srp - sn[l] * srq;
                s[p][r][l] = s[r][p][l];
                s[r][q][l] = sn[l] * srp + c[l] * srq;
                s[q][r][l] = s[r][q][l];
            }
            for row in &mut v {
                for l in 0..LANES {
                    let (vp, vq) = (row[p][l], row[q][l]);
                    row[p][l] = c[l] * vp - sn[l] * vq;
                    row[q][l] = sn[l] * vp + c[l] * vq;
                }
            }
        }
    }
    let mut b = [[zero; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            b[i][j] = lanes(|l| {
                am[i][0][l] * v[0][j][l] + am[i][1][l] * v[1][j][l] + am[i][2][l] * v[2][j][l]
            });
        }
    }
    // Column order per lane (cheap, branchy: scalar).
    for l in 0..LANES {
        let norm2 = |b: &[[L; 3]; 3], j: usize| {
            b[0][j][l] * b[0][j][l] + b[1][j][l] * b[1][j][l] + b[2][j][l] * b[2][j][l]
        };
        let mut norms = [norm2(&b, 0), norm2(&b, 1), norm2(&b, 2)];
        for (i, j) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if norms[i] < norms[j] {
                for m in [&mut b, &mut v] {
                    for row in m.iter_mut() {
                        let t = row[i][l];
                        row[i][l] = row[j][l];
                        row[j][l] = -t;
                    }
                }
                norms.swap(i, j);
            }
        }
    }
    let mut u = [[one, zero, zero], [zero, one, zero], [zero, zero, one]];
    for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
        let mut c = one;
        let mut sn = zero;
        for l in 0..LANES {
            let (x, y) = (b[p][p][l], b[q][p][l]);
            let h2 = x * x + y * y;
            if h2 > Real::MIN_POSITIVE {
                let inv = 1.0 / h2.sqrt();
                c[l] = x * inv;
                sn[l] = y * inv;
            }
        }
        for k in 0..3 {
            for l in 0..LANES {
                let (bp, bq) = (b[p][k][l], b[q][k][l]);
                b[p][k][l] = c[l] * bp + sn[l] * bq;
                b[q][k][l] = -sn[l] * bp + c[l] * bq;
            }
        }
        for row in &mut u {
            for l in 0..LANES {
                let (up, uq) = (row[p][l], row[q][l]);
                row[p][l] = c[l] * up + sn[l] * uq;
                row[q][l] = -sn[l] * up + c[l] * uq;
            }
        }
    }
    std::array::from_fn(|l| Svd3 {
        u: Mat3::from_fn(|i, j| u[i][j][l]),
        sigma: Vec3::new(b[0][0][l], b[1][1][l], b[2][2][l]),
        v: Mat3::from_fn(|i, j| v[i][j][l]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(a: &Mat3) {
        let d = svd3(a);
        let recon = d.u * Mat3::from_diagonal(&d.sigma) * d.v.transpose();
        let tol = 2e-5 * a.norm().max(1.0);
        assert!((recon - a).norm() < tol, "reconstruction {a} vs {recon}");
        for m in [d.u, d.v] {
            assert!((m.transpose() * m - Mat3::identity()).norm() < 1e-5);
            assert!((m.determinant() - 1.0).abs() < 1e-5);
        }
        assert!(d.sigma[0] >= d.sigma[1] - tol && d.sigma[1] >= d.sigma[2].abs() - tol);
        // Magnitudes agree with nalgebra's (unsigned) SVD in f64.
        let a64 = a.map(|x| x as f64);
        let mut reference: Vec<f64> = a64
            .svd(false, false)
            .singular_values
            .iter()
            .copied()
            .collect();
        reference.sort_by(|x, y| y.total_cmp(x));
        for k in 0..3 {
            assert!((d.sigma[k].abs() as f64 - reference[k]).abs() < 1e-5 * reference[0].max(1.0));
        }
        assert_eq!(
            d.sigma[2] < 0.0,
            a64.determinant() < -1e-9,
            "sign of det in sigma[2]"
        );
    }

    #[test]
    fn random_and_deformation_like_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..2000 {
            let a = Mat3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            check(&a);
            let f = Mat3::identity() + Mat3::from_fn(|_, _| rng.gen_range(-0.2..0.2));
            check(&f);
        }
    }

    #[test]
    fn lanes_agree_with_the_scalar_decomposition() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..500 {
            let a: [Mat3; LANES] = std::array::from_fn(|k| {
                if k == 3 {
                    Mat3::identity()
                } else {
                    Mat3::identity() + Mat3::from_fn(|_, _| rng.gen_range(-0.3..0.3))
                }
            });
            let batch = svd3_lanes(&a);
            for k in 0..LANES {
                let d = batch[k];
                let recon = d.u * Mat3::from_diagonal(&d.sigma) * d.v.transpose();
                assert!((recon - a[k]).norm() < 3e-5);
                assert!((d.sigma - svd3(&a[k]).sigma).norm() < 3e-5);
                assert!(
                    (d.u.determinant() - 1.0).abs() < 1e-5
                        && (d.v.determinant() - 1.0).abs() < 1e-5
                );
            }
        }
    }

    #[test]
    fn warm_start_gives_the_same_decomposition() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..500 {
            let a: [Mat3; LANES] = std::array::from_fn(|_| {
                Mat3::identity() + Mat3::from_fn(|_, _| rng.gen_range(-0.3..0.3))
            });
            let cold = svd3_lanes(&a);
            // A nearby start, slightly off orthogonal, as a drifting previous V would be.
            let r = nalgebra::Rotation3::from_euler_angles(0.01, -0.02, 0.015);
            let v0: [Mat3; LANES] =
                std::array::from_fn(|k| cold[k].v * r.matrix().map(|x| x as Real) * 1.001);
            let warm = svd3_lanes_warm(&a, &v0);
            for k in 0..LANES {
                let d = warm[k];
                let recon = d.u * Mat3::from_diagonal(&d.sigma) * d.v.transpose();
                assert!((recon - a[k]).norm() < 3e-5);
                assert!((d.sigma - cold[k].sigma).norm() < 3e-5);
                assert!((d.v.transpose() * d.v - Mat3::identity()).norm() < 1e-5);
                assert!((d.v.determinant() - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn warm_start_chained_over_many_steps_stays_orthonormal() {
        // The previous V fed back 100 000 times, as over a long simulation.
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut f = [Mat3::identity(); LANES];
        let mut v = [Mat3::identity(); LANES];
        for _ in 0..100_000 {
            for m in &mut f {
                *m = (Mat3::identity() + Mat3::from_fn(|_, _| rng.gen_range(-1e-3..1e-3))) * *m;
                // Keep it near the identity (a particle that deforms and recovers).
                *m = *m * 0.999 + Mat3::identity() * 0.001;
            }
            let d = svd3_lanes_warm(&f, &v);
            for k in 0..LANES {
                v[k] = d[k].v;
            }
        }
        let d = svd3_lanes_warm(&f, &v);
        for k in 0..LANES {
            let recon = d[k].u * Mat3::from_diagonal(&d[k].sigma) * d[k].v.transpose();
            assert!((recon - f[k]).norm() < 1e-5, "{}", (recon - f[k]).norm());
            assert!((d[k].v.transpose() * d[k].v - Mat3::identity()).norm() < 1e-5);
            assert!((d[k].u.transpose() * d[k].u - Mat3::identity()).norm() < 1e-5);
        }
    }

    #[test]
    fn degenerate_matrices() {
        check(&Mat3::identity());
        check(&Mat3::zeros());
        check(&Mat3::from_diagonal(&Vec3::new(1.0, 1.0, -1.0)));
        check(&Mat3::from_diagonal(&Vec3::new(0.5, 2.0, 2.0)));
        check(&Mat3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 1.0, 0.0, 1.0)); // rank 2
        check(&Mat3::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)); // rank 1
    }
}

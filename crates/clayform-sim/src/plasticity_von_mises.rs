//! Von Mises plasticity by return mapping in log-strain space, as PlasticineLab does it: clamp the
//! singular values at 0.05, `ε = log σ`, deviatoric `ε̂ = ε − mean(ε)`,
//! `Δγ = ‖ε̂‖ − τ_y / (2μ)`; if `Δγ > 0`, `ε ← ε − (Δγ/‖ε̂‖) ε̂` and `F = U exp(ε) Vᵀ`.

use crate::math::{Mat3, Real, Vec3};
use crate::svd::Svd3;

/// Smallest singular value kept (PlasticineLab's clamp; prevents inversion and log of ≤ 0).
pub const SIGMA_MIN: Real = 0.05;

/// Projects a trial deformation gradient (given by its SVD) onto the yield surface. Returns the
/// new F and whether the particle yielded.
#[inline(always)]
pub fn return_mapping(svd: &Svd3, yield_stress: Real, mu: Real) -> (Mat3, bool) {
    let (sig, yielded) = project_singular_values(&svd.sigma, yield_stress, mu);
    (u_diag_vt(&svd.u, &sig, &svd.v), yielded)
}

/// The return mapping on the singular values alone: the new F is `U · diag(result) · Vᵀ` with
/// the trial F's `U` and `V`. Returns the new singular values and whether the particle yielded.
#[inline(always)]
pub fn project_singular_values(sigma: &Vec3, yield_stress: Real, mu: Real) -> (Vec3, bool) {
    let sig = sigma.map(|s| s.max(SIGMA_MIN));
    let clamped = sig != *sigma;
    let radius = yield_stress / (2.0 * mu);
    if !clamped && surely_elastic(&sig, radius) {
        // Inside the yield surface, and no logarithm needed to know it.
        return (sig, false);
    }
    let eps = sig.map(|s| s.ln());
    let mean = (eps.x + eps.y + eps.z) / 3.0;
    let dev = eps - Vec3::repeat(mean);
    let norm = dev.norm();
    let dgamma = norm - radius;
    if !(dgamma > 0.0 && norm > 0.0) {
        return (sig, false);
    }
    ((eps - dev * (dgamma / norm)).map(|e| e.exp()), true)
}

/// `U · diag(d) · Vᵀ` as the sum of three scaled outer products (what a diagonal middle factor
/// costs, not a general product).
#[inline(always)]
pub fn u_diag_vt(u: &Mat3, d: &Vec3, v: &Mat3) -> Mat3 {
    let mut m = Mat3::zeros();
    for k in 0..3 {
        m += (u.column(k) * d[k]) * v.column(k).transpose();
    }
    m
}

/// A cheap sufficient test for `‖dev(log σ)‖ < radius`, without logarithms: the deviatoric
/// norm is `‖dev ε‖² = ⅓ Σ_{i<j} log²(σ_i/σ_j)`, and `|log r| ≤ |r − 1| / min(r, 1)`. Most
/// particles are well inside the yield surface at any time; only the rest pay for the exact test.
#[inline(always)]
fn surely_elastic(sig: &Vec3, radius: Real) -> bool {
    let bound = |a: Real, b: Real| {
        let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
        (hi - lo) / lo
    };
    let (b01, b02, b12) = (
        bound(sig.x, sig.y),
        bound(sig.x, sig.z),
        bound(sig.y, sig.z),
    );
    (b01 * b01 + b02 * b02 + b12 * b12) < 3.0 * radius * radius * 0.999
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svd::svd3;

    #[test]
    fn the_cheap_elastic_test_never_claims_a_yielding_state() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let radius = 0.048;
        let mut claimed = 0;
        for _ in 0..100_000 {
            let sig = Vec3::new(
                rng.gen_range(0.9..1.1),
                rng.gen_range(0.9..1.1),
                rng.gen_range(0.9..1.1),
            );
            let eps = sig.map(|s| s.ln());
            let dev = eps - Vec3::repeat(eps.sum() / 3.0);
            if surely_elastic(&sig, radius) {
                claimed += 1;
                assert!(dev.norm() < radius, "{sig:?}");
            }
        }
        assert!(
            claimed > 10_000,
            "the test should settle most elastic states ({claimed})"
        );
    }

    #[test]
    fn below_yield_is_unchanged_and_above_lands_on_the_surface() {
        let (mu, ty) = (2083.33, 200.0);
        let small = Mat3::from_diagonal(&Vec3::new(1.01, 0.995, 0.995));
        let (f, y) = return_mapping(&svd3(&small), ty, mu);
        assert!(!y && (f - small).norm() < 1e-5);

        let big = Mat3::from_diagonal(&Vec3::new(1.3, 0.9, 0.85));
        let (f, y) = return_mapping(&svd3(&big), ty, mu);
        assert!(y);
        let s = svd3(&f).sigma;
        let eps = s.map(|x| x.ln());
        let dev = eps - Vec3::repeat((eps.x + eps.y + eps.z) / 3.0);
        assert!((dev.norm() - ty / (2.0 * mu)).abs() < 1e-4);
        // Volume (the mean log strain) is preserved by the projection.
        let before = (1.3f32 * 0.9 * 0.85).ln();
        assert!((eps.sum() - before).abs() < 1e-4);
    }
}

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
    let sig = svd.sigma.map(|s| s.max(SIGMA_MIN));
    let eps = sig.map(|s| s.ln());
    let mean = (eps.x + eps.y + eps.z) / 3.0;
    let dev = eps - Vec3::repeat(mean);
    let norm = dev.norm();
    let dgamma = norm - yield_stress / (2.0 * mu);
    let yielded = dgamma > 0.0 && norm > 0.0;
    let clamped = sig != svd.sigma;
    if !(yielded || clamped) {
        // Inside the yield surface: F is the trial F (U σ Vᵀ, rebuilt from the SVD).
        return (svd.u * Mat3::from_diagonal(&sig) * svd.v.transpose(), false);
    }
    let eps = if yielded {
        eps - dev * (dgamma / norm)
    } else {
        eps
    };
    let f = svd.u * Mat3::from_diagonal(&eps.map(|e| e.exp())) * svd.v.transpose();
    (f, yielded)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svd::svd3;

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

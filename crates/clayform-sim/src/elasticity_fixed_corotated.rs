//! Fixed-corotated elasticity (Stomakhin et al. 2012), in PlasticineLab's form: the Kirchhoff
//! stress `τ = 2μ (F − R) Fᵀ + λ J (J − 1) I`, R the rotation of the polar decomposition of F.

use crate::math::{Mat3, Real, Vec3};

/// Lamé parameters from Young's modulus and Poisson's ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lame {
    /// Shear modulus μ (Pa).
    pub mu: Real,
    /// First Lamé parameter λ (Pa).
    pub lambda: Real,
}

impl Lame {
    /// `μ = E / (2(1+ν))`, `λ = E ν / ((1+ν)(1−2ν))`.
    pub fn from_young_poisson(e: Real, nu: Real) -> Self {
        Lame {
            mu: e / (2.0 * (1.0 + nu)),
            lambda: e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        }
    }

    /// P-wave speed `sqrt((λ + 2μ)/ρ)`, the fastest signal the explicit scheme must resolve.
    pub fn wave_speed(&self, density: Real) -> Real {
        ((self.lambda + 2.0 * self.mu) / density).sqrt()
    }
}

/// Kirchhoff stress of deformation gradient `f` whose polar rotation is `r`.
#[inline(always)]
pub fn kirchhoff_stress(f: &Mat3, r: &Mat3, lame: Lame) -> Mat3 {
    let j = f.determinant();
    (f - r) * f.transpose() * (2.0 * lame.mu) + Mat3::identity() * (lame.lambda * j * (j - 1.0))
}

/// Principal Kirchhoff stresses of a deformation gradient with singular values `sigma`
/// (`F = U Σ Vᵀ`, `R = U Vᵀ`): `τ = U · diag(result) · Uᵀ`. Since `(F − R)Fᵀ = U (Σ − I) Σ Uᵀ`
/// and `J = Π σ_i`, this is [`kirchhoff_stress`] without forming F, R or their product.
#[inline(always)]
pub fn principal_kirchhoff_stress(sigma: &Vec3, lame: Lame) -> Vec3 {
    let j = sigma.x * sigma.y * sigma.z;
    let volumetric = lame.lambda * j * (j - 1.0);
    sigma.map(|s| 2.0 * lame.mu * (s - 1.0) * s + volumetric)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_form_equals_the_full_formula() {
        use crate::plasticity_von_mises::u_diag_vt;
        use crate::svd::svd3;
        use rand::{Rng, SeedableRng};
        let lame = Lame::from_young_poisson(5e3, 0.2);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let f = Mat3::identity() + Mat3::from_fn(|_, _| rng.gen_range(-0.2..0.2));
            let d = svd3(&f);
            let full = kirchhoff_stress(&f, &(d.u * d.v.transpose()), lame);
            let principal = u_diag_vt(&d.u, &principal_kirchhoff_stress(&d.sigma, lame), &d.u);
            assert!(
                (full - principal).norm() <= 1e-3 * full.norm().max(1.0),
                "{full} vs {principal}"
            );
        }
    }

    #[test]
    fn rest_and_rotation_are_stress_free() {
        let lame = Lame::from_young_poisson(5e3, 0.2);
        assert!(kirchhoff_stress(&Mat3::identity(), &Mat3::identity(), lame).norm() < 1e-6);
        let r = *nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1).matrix();
        let r = r.map(|x| x as Real);
        assert!(kirchhoff_stress(&r, &r, lame).norm() < 1e-2);
    }

    #[test]
    fn lame_parameters_of_the_robocraft_material() {
        let l = Lame::from_young_poisson(5e3, 0.2);
        assert!((l.mu - 2083.333).abs() < 1e-2);
        assert!((l.lambda - 1388.889).abs() < 1e-2);
        // CFL of PlasticineLab's setting: dt · c / dx with dt = 1e-4, dx = 1/64.
        let cfl = 1e-4 * l.wave_speed(1.0) * 64.0;
        assert!((cfl - 0.477).abs() < 1e-3);
    }

    #[test]
    fn uniaxial_small_strain_matches_linear_elasticity() {
        // For small ε, τ ≈ 2μ ε + λ tr(ε) I.
        let lame = Lame::from_young_poisson(1e5, 0.3);
        let eps = 1e-4;
        let f = Mat3::from_diagonal(&crate::math::Vec3::new(1.0 + eps, 1.0, 1.0));
        let tau = kirchhoff_stress(&f, &Mat3::identity(), lame);
        let want_xx = (2.0 * lame.mu + lame.lambda) * eps;
        assert!((tau[(0, 0)] - want_xx).abs() < 1e-2 * want_xx);
        assert!((tau[(1, 1)] - lame.lambda * eps).abs() < 2e-2 * lame.lambda * eps);
    }
}

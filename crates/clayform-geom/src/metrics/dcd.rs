//! Density-aware Chamfer distance (Wu et al., NeurIPS 2021), in its reference implementation's
//! convention.

use super::nearest::{NearestNeighbours, nearest_neighbours};
use crate::error::{GeomError, Result};
use crate::math::{Point, Real};
use crate::pointcloud::check_points;

/// Parameters of DCD: temperature α (multiplies a squared length) and density exponent λ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DcdParams {
    /// Temperature (1/m²).
    pub alpha: Real,
    /// Exponent of the neighbour count.
    pub lambda: Real,
}

impl DcdParams {
    /// The paper's evaluation parameters (α = 500, λ = 0.5) at its simulation scale.
    pub const fn eval() -> Self {
        DcdParams {
            alpha: 500.0,
            lambda: 0.5,
        }
    }

    /// The paper's training parameters (α = 20, λ = 0.1) at its simulation scale.
    pub const fn train() -> Self {
        DcdParams {
            alpha: 20.0,
            lambda: 0.1,
        }
    }

    /// The same parameters for an object `scale` times the size of the one they were tuned for:
    /// α scales with 1/scale² so that `α d²` is unchanged.
    pub fn rescaled(self, scale: Real) -> Self {
        DcdParams {
            alpha: self.alpha / (scale * scale),
            lambda: self.lambda,
        }
    }

    /// Checks that α and λ are finite and non-negative.
    pub fn check(&self) -> Result<()> {
        if self.alpha.is_finite()
            && self.alpha >= 0.0
            && self.lambda.is_finite()
            && self.lambda >= 0.0
        {
            Ok(())
        } else {
            Err(GeomError::Invalid(format!(
                "DCD parameters must be finite and non-negative (alpha {}, lambda {})",
                self.alpha, self.lambda
            )))
        }
    }
}

/// `DCD(a, b; α, λ)`, see [the module docs](crate::metrics).
///
/// # Errors
/// An empty set, a non-finite coordinate or invalid parameters.
pub fn dcd(a: &[Point], b: &[Point], params: DcdParams) -> Result<Real> {
    check_points(a)?;
    check_points(b)?;
    params.check()?;
    Ok(dcd_from(
        &nearest_neighbours(a, b),
        &nearest_neighbours(b, a),
        params,
    ))
}

/// One direction of DCD: the term of the points whose nearest neighbours are `nn`.
fn dcd_term(nn: &NearestNeighbours, params: DcdParams) -> Real {
    let n_self = nn.index.len();
    let mut count = vec![0u32; nn.other_len];
    for &j in &nn.index {
        count[j] += 1;
    }
    let frac = n_self as Real / nn.other_len as Real;
    let sum: Real = nn
        .index
        .iter()
        .zip(&nn.dist2)
        .map(|(&j, &d2)| {
            let weight = frac / ((count[j] as Real).powf(params.lambda) + 1e-6);
            1.0 - (-params.alpha * d2).exp() * weight
        })
        .sum();
    sum / n_self as Real
}

pub(crate) fn dcd_from(ab: &NearestNeighbours, ba: &NearestNeighbours, params: DcdParams) -> Real {
    0.5 * (dcd_term(ab, params) + dcd_term(ba, params))
}

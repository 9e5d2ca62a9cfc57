//! Point-set distances of the paper (Sec. III-C.3): EMD, CD and DCD, and their weighted sum.
//!
//! Conventions (pinned by `tests/data/metrics.json`, computed with numpy/scipy):
//! - `CD(a, b) = mean_a min_b |a − b| + mean_b min_a |b − a|` (Euclidean, not squared);
//! - `EMD(a, b) = mean_i |a_i − b_σ(i)|`, σ the exact optimal assignment (|a| = |b|);
//! - `DCD(a, b; α, λ) = ½ [mean_a (1 − e^{−α d²} (|a|/|b|) / (n^λ + 1e-6)) + (same from b)]`,
//!   `d²` the squared distance to the nearest neighbour in the other set and `n` the number of
//!   points of the same set sharing that nearest neighbour (the reference implementation of
//!   Wu et al., 2021).
//!
//! α multiplies a squared length and so depends on scale: [`DcdParams::eval`] and
//! [`DcdParams::train`] are the paper's values at its simulation scale (object 0.25 wide).

mod chamfer;
mod dcd;
mod emd;
pub mod lap;
mod nearest;

pub use chamfer::chamfer;
pub use dcd::{DcdParams, dcd};
pub use emd::{Emd, emd};
pub use nearest::{NearestNeighbours, nearest_neighbours};

use crate::error::{GeomError, Result};
use crate::math::{Point, Real};
use crate::pointcloud::check_points;

/// Weights of the total loss `w_emd·EMD + w_dcd·DCD + w_cd·CD`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossWeights {
    /// Weight of EMD.
    pub emd: Real,
    /// Weight of DCD.
    pub dcd: Real,
    /// Weight of CD.
    pub cd: Real,
}

impl LossWeights {
    /// The paper's weights: 0.5·EMD + 0.4·DCD + 0.1·CD.
    pub const PAPER: LossWeights = LossWeights {
        emd: 0.5,
        dcd: 0.4,
        cd: 0.1,
    };
}

/// All three distances between two sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetDistances {
    /// EMD, `None` when the sets differ in size.
    pub emd: Option<Real>,
    /// Chamfer distance.
    pub cd: Real,
    /// Density-aware Chamfer distance with the parameters given.
    pub dcd: Real,
}

impl SetDistances {
    /// The weighted total loss; `None` if EMD is undefined (sets of different size).
    pub fn total(&self, w: LossWeights) -> Option<Real> {
        self.emd
            .map(|e| w.emd * e + w.dcd * self.dcd + w.cd * self.cd)
    }
}

/// EMD (when the sizes agree), CD and DCD between `a` and `b`, sharing the nearest-neighbour
/// queries between CD and DCD.
///
/// # Errors
/// An empty set or a non-finite coordinate.
pub fn distances(a: &[Point], b: &[Point], params: DcdParams) -> Result<SetDistances> {
    check_points(a).map_err(|e| prefix(e, "first set"))?;
    check_points(b).map_err(|e| prefix(e, "second set"))?;
    let ab = nearest_neighbours(a, b);
    let ba = nearest_neighbours(b, a);
    let emd = (a.len() == b.len())
        .then(|| emd(a, b).map(|e| e.value))
        .transpose()?;
    Ok(SetDistances {
        emd,
        cd: chamfer::chamfer_from(&ab, &ba),
        dcd: dcd::dcd_from(&ab, &ba, params),
    })
}

fn prefix(e: GeomError, what: &str) -> GeomError {
    match e {
        GeomError::Invalid(m) => GeomError::Invalid(format!("{what}: {m}")),
        other => other,
    }
}

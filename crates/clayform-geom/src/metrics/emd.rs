//! Earth mover's distance by exact optimal assignment.

use super::lap::linear_assignment;
use crate::error::{GeomError, Result};
use crate::math::{Point, Real};
use crate::pointcloud::check_points;

/// The EMD between two equal-sized sets and the matching that realises it.
#[derive(Clone, Debug, PartialEq)]
pub struct Emd {
    /// `mean_i |a_i − b_σ(i)|`.
    pub value: Real,
    /// `σ`: `assignment[i]` is the point of `b` matched to `a[i]`. Losses built on EMD hold this
    /// fixed and differentiate the matched distances.
    pub assignment: Vec<usize>,
}

/// Exact EMD (Euclidean ground cost, uniform weights) between sets of the same size.
///
/// # Errors
/// Sets of different sizes, an empty set or a non-finite coordinate.
pub fn emd(a: &[Point], b: &[Point]) -> Result<Emd> {
    check_points(a)?;
    check_points(b)?;
    if a.len() != b.len() {
        return Err(GeomError::Invalid(format!(
            "EMD needs sets of equal size, got {} and {}",
            a.len(),
            b.len()
        )));
    }
    let n = a.len();
    let mut cost = vec![0.0 as Real; n * n];
    for (i, p) in a.iter().enumerate() {
        let row = &mut cost[i * n..(i + 1) * n];
        for (c, q) in row.iter_mut().zip(b) {
            *c = (p - q).norm();
        }
    }
    let assignment = linear_assignment(&cost, n);
    let value = assignment
        .iter()
        .enumerate()
        .map(|(i, &j)| cost[i * n + j])
        .sum::<Real>()
        / n as Real;
    Ok(Emd { value, assignment })
}

//! Chamfer distance.

use super::nearest::{NearestNeighbours, nearest_neighbours};
use crate::error::Result;
use crate::math::{Point, Real};
use crate::pointcloud::check_points;

/// `CD(a, b) = mean_a min_b |a − b| + mean_b min_a |b − a|` (Euclidean distances).
///
/// # Errors
/// An empty set or a non-finite coordinate.
pub fn chamfer(a: &[Point], b: &[Point]) -> Result<Real> {
    check_points(a)?;
    check_points(b)?;
    Ok(chamfer_from(
        &nearest_neighbours(a, b),
        &nearest_neighbours(b, a),
    ))
}

pub(crate) fn chamfer_from(ab: &NearestNeighbours, ba: &NearestNeighbours) -> Real {
    let mean_dist = |nn: &NearestNeighbours| {
        nn.dist2.iter().map(|d| d.sqrt()).sum::<Real>() / nn.dist2.len() as Real
    };
    mean_dist(ab) + mean_dist(ba)
}

//! Point clouds: positions with optional per-point colours and normals.

use crate::error::{GeomError, Result};
use crate::math::{Point, Vector};

/// A set of points, optionally coloured (8-bit sRGB) and with normals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions (metres).
    pub points: Vec<Point>,
    /// One colour per point, if known.
    pub colors: Option<Vec<[u8; 3]>>,
    /// One unit normal per point, if known.
    pub normals: Option<Vec<Vector>>,
}

impl PointCloud {
    /// A cloud of bare positions.
    pub fn from_points(points: Vec<Point>) -> Self {
        PointCloud {
            points,
            colors: None,
            normals: None,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Checks that the attribute arrays match the positions in length.
    pub fn check_consistent(&self) -> Result<()> {
        let n = self.points.len();
        if let Some(c) = &self.colors
            && c.len() != n
        {
            return Err(GeomError::Invalid(format!(
                "{} colours for {n} points",
                c.len()
            )));
        }
        if let Some(nr) = &self.normals
            && nr.len() != n
        {
            return Err(GeomError::Invalid(format!(
                "{} normals for {n} points",
                nr.len()
            )));
        }
        Ok(())
    }
}

/// Checks that a point set is non-empty and all coordinates are finite.
pub fn check_points(points: &[Point]) -> Result<()> {
    if points.is_empty() {
        return Err(GeomError::Invalid("empty point set".into()));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        let p = points[i];
        return Err(GeomError::Invalid(format!(
            "point {i} has a non-finite coordinate ({}, {}, {})",
            p.x, p.y, p.z
        )));
    }
    Ok(())
}

//! Precision and the nalgebra types used at the crate's edges.
//!
//! Geometry and metrics run in `f64`: the metrics are pinned to scipy's float64 results at 1e-6
//! relative, and DCD's `exp(-α d²)` with α up to ~6400 amplifies single-precision rounding.
//! Bulk data on disk (particles, states) is float32; it is widened on load.

/// Scalar type of the geometry core.
pub type Real = f64;
/// A point in 3D (metres, world frame unless stated).
pub type Point = nalgebra::Point3<Real>;
/// A 3D vector.
pub type Vector = nalgebra::Vector3<Real>;
/// A rigid transform (rotation + translation).
pub type Isometry = nalgebra::Isometry3<Real>;

pub use nalgebra;

/// The rigid transform of a planar gripper pose: translation `(x, y, z)` and rotation `rz` about
/// world z (radians).
pub fn isometry_xyz_rz(x: Real, y: Real, z: Real, rz: Real) -> Isometry {
    Isometry::new(Vector::new(x, y, z), Vector::new(0.0, 0.0, rz))
}

/// Squared Euclidean distance between two points.
#[inline]
pub fn dist2(a: &Point, b: &Point) -> Real {
    let d = a - b;
    d.x * d.x + d.y * d.y + d.z * d.z
}

/// Mean of a set of points; `None` for an empty set.
pub fn centroid(points: &[Point]) -> Option<Point> {
    if points.is_empty() {
        return None;
    }
    let sum = points.iter().fold(Vector::zeros(), |acc, p| acc + p.coords);
    Some(Point::from(sum / points.len() as Real))
}

/// Per-axis minimum and maximum of a set of points (`[+∞; 3]`, `[−∞; 3]` for an empty set).
pub fn bounds<'a>(points: impl IntoIterator<Item = &'a Point>) -> ([Real; 3], [Real; 3]) {
    let (mut lo, mut hi) = ([Real::INFINITY; 3], [Real::NEG_INFINITY; 3]);
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// Mean and population standard deviation (divided by n) of `values`; NaN for none. The one
/// formula every crate's summaries use (two passes: the mean, then the squared deviations).
pub fn mean_std(values: &[Real]) -> (Real, Real) {
    let n = values.len() as Real;
    let mean = values.iter().sum::<Real>() / n;
    let var = values.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_of_a_known_sample() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, population standard deviation 2.
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!((m, s), (5.0, 2.0));
        assert!(mean_std(&[]).0.is_nan());
    }

    #[test]
    fn rz_rotates_about_world_z() {
        let iso = isometry_xyz_rz(1.0, 2.0, 3.0, std::f64::consts::FRAC_PI_2);
        let p = iso * Point::new(1.0, 0.0, 0.0);
        assert!((p - Point::new(1.0, 3.0, 3.0)).norm() < 1e-12);
    }

    #[test]
    fn bounds_per_axis() {
        let pts = [Point::new(1.0, -2.0, 0.5), Point::new(-1.0, 3.0, 0.25)];
        assert_eq!(bounds(&pts), ([-1.0, -2.0, 0.25], [1.0, 3.0, 0.5]));
        let none: [Point; 0] = [];
        assert_eq!(bounds(&none).0, [Real::INFINITY; 3]);
    }
}

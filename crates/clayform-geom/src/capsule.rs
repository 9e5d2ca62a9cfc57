//! Capsules: the points within a radius of a segment — the shape of the gripper's fingers.

use crate::math::{Point, Real};

/// The points within `radius` of the segment `a`–`b` (world m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// One end of the axis segment.
    pub a: Point,
    /// The other end.
    pub b: Point,
    /// Radius (m).
    pub radius: Real,
}

impl Capsule {
    /// A vertical capsule of total `length` (tip to tip) centred at `centre`.
    pub fn vertical(centre: [Real; 3], radius: Real, length: Real) -> Capsule {
        let half = 0.5 * length - radius;
        Capsule {
            a: Point::new(centre[0], centre[1], centre[2] - half),
            b: Point::new(centre[0], centre[1], centre[2] + half),
            radius,
        }
    }

    /// Distance from `p` to the axis segment.
    pub fn axis_distance(&self, p: &Point) -> Real {
        let ba = self.b - self.a;
        let h = ((p - self.a).dot(&ba) / ba.norm_squared().max(1e-30)).clamp(0.0, 1.0);
        (p - (self.a + ba * h)).norm()
    }

    /// Signed distance to the surface (negative inside).
    pub fn signed_distance(&self, p: &Point) -> Real {
        self.axis_distance(p) - self.radius
    }

    /// Whether `p` is inside (or on) the capsule.
    pub fn contains(&self, p: &Point) -> bool {
        self.axis_distance(p) <= self.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        let c = Capsule::vertical([0.0, 0.0, 0.1], 0.01, 0.1);
        assert!((c.a.z - 0.06).abs() < 1e-12 && (c.b.z - 0.14).abs() < 1e-12);
        assert!((c.signed_distance(&Point::new(0.02, 0.0, 0.1)) - 0.01).abs() < 1e-12);
        assert!((c.signed_distance(&Point::new(0.0, 0.0, 0.0)) - 0.05).abs() < 1e-12);
        assert!(c.contains(&Point::new(0.0, 0.009, 0.06)));
        assert!(!c.contains(&Point::new(0.0, 0.0, 0.049)));
    }
}

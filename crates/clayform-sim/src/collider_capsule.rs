//! Capsule fingers and PlasticineLab's soft collider coupling at the grid nodes.

use crate::math::{Real, Vec3};

/// A vertical capsule (axis along world z): the points within `radius` of the segment
/// `centre ± (0, 0, half_height)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// Geometric centre (grid-local metres).
    pub centre: Vec3,
    /// Radius (m).
    pub radius: Real,
    /// Half the length of the axis segment (m): total length = 2·half_height + 2·radius.
    pub half_height: Real,
}

impl Capsule {
    /// Signed distance and outward unit normal at `p`.
    #[inline(always)]
    pub fn sdf_normal(&self, p: &Vec3) -> (Real, Vec3) {
        let mut d = p - self.centre;
        d.z -= d.z.clamp(-self.half_height, self.half_height);
        let len = d.norm();
        let n = if len > 1e-12 { d / len } else { Vec3::z() };
        (len - self.radius, n)
    }
}

/// Coupling parameters shared by the fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColliderParams {
    /// Coulomb friction coefficient.
    pub friction: Real,
    /// Softness (1/m): influence = min(exp(−sdf·softness), 1).
    pub softness: Real,
}

/// PlasticineLab's collide(): blends the node velocity `v` toward the collider's velocity
/// `v_col` where the node is inside or near the capsule, removing the approaching normal part
/// and applying Coulomb friction to the tangential part.
#[inline(always)]
pub fn collide(capsule: &Capsule, v_col: &Vec3, params: ColliderParams, x: &Vec3, v: Vec3) -> Vec3 {
    let (dist, n) = capsule.sdf_normal(x);
    let influence = (-dist * params.softness).exp().min(1.0);
    if !((params.softness > 0.0 && influence > 0.1) || dist <= 0.0) {
        return v;
    }
    let rel = v - v_col;
    let vn = rel.dot(&n);
    let vt = rel - n * vn.min(0.0);
    let vt_norm = vt.norm();
    let vt = if vn < 0.0 && vt_norm > 1e-30 {
        vt * ((vt_norm + vn * params.friction).max(0.0) / vt_norm)
    } else {
        vt
    };
    v_col + rel * (1.0 - influence) + vt * influence
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cap() -> Capsule {
        Capsule {
            centre: Vec3::new(0.0, 0.0, 1.0),
            radius: 0.1,
            half_height: 0.5,
        }
    }

    #[test]
    fn sdf_of_the_segment_and_the_caps() {
        let c = cap();
        let (d, n) = c.sdf_normal(&Vec3::new(0.3, 0.0, 1.2));
        assert!((d - 0.2).abs() < 1e-6 && (n - Vec3::x()).norm() < 1e-6);
        let (d, n) = c.sdf_normal(&Vec3::new(0.0, 0.0, 1.9));
        assert!((d - 0.3).abs() < 1e-6 && (n - Vec3::z()).norm() < 1e-6);
        let (d, _) = c.sdf_normal(&Vec3::new(0.05, 0.0, 0.7));
        assert!((d + 0.05).abs() < 1e-6);
    }

    #[test]
    fn inside_nodes_take_the_collider_velocity_when_approaching() {
        let c = cap();
        let p = ColliderParams {
            friction: 1.0,
            softness: 666.0,
        };
        let vcol = Vec3::new(1.0, 0.0, 0.0);
        // Inside: influence 1, a node moving into the finger gets the finger's normal velocity.
        let v = collide(
            &c,
            &vcol,
            p,
            &Vec3::new(0.09, 0.0, 1.0),
            Vec3::new(-2.0, 0.0, 0.0),
        );
        assert!((v - vcol).norm() < 1e-5, "{v}");
        // Far away: untouched.
        let far = Vec3::new(-3.0, 0.5, 0.0);
        assert_eq!(collide(&c, &vcol, p, &Vec3::new(0.5, 0.0, 1.0), far), far);
        // Separating at contact: kept.
        let sep = Vec3::new(3.0, 0.0, 0.0);
        let v = collide(&c, &vcol, p, &Vec3::new(0.1, 0.0, 1.0), sep);
        assert!((v - sep).norm() < 1e-5);
    }
}

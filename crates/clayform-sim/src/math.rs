//! The solver's precision and small linear-algebra types. `Real` is `f32` (what PlasticineLab and
//! Taichi run); the `f64` feature switches the whole solver for debugging.

#[cfg(not(feature = "f64"))]
/// Scalar type of the solver.
pub type Real = f32;
#[cfg(feature = "f64")]
/// Scalar type of the solver.
pub type Real = f64;

/// 3-vector of the solver.
pub type Vec3 = nalgebra::Vector3<Real>;
/// 3 × 3 matrix of the solver.
pub type Mat3 = nalgebra::Matrix3<Real>;

/// Widens a solver vector to the geometry core's `f64` point.
#[inline]
pub fn to_point(v: &Vec3) -> clayform_geom::Point {
    clayform_geom::Point::new(v.x as f64, v.y as f64, v.z as f64)
}

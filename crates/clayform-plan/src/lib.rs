//! Planning (paper Sec. III-D): goal shapes, the shape-based action initialization and the
//! L-BFGS MPC through the learned dynamics.
//!
//! - [`goal`]: letters and digits from a 5 × 7 glyph set embedded in the crate, silhouettes,
//!   extruded to the height that gives the object's volume, sampled to k points.
//! - [`init`]: the shape-based action initialization of Fig. 6.
//! - [`imprint`]: the grips whose fingers would sweep the material the goal lacks.
//! - [`trajectory`]: a grip's finger nodes at the model's steps, differentiable in the grip.
//! - [`mpc`]: the goal loss of a sequence of grips through the model's chained rollouts,
//!   L-BFGS over all of them from several starts, and RoboCraft's cross-entropy sampling for
//!   the baseline planner.
//! - [`occupancy`]: the planner's occupancy term, every observed voxel carried by the nodes.
#![warn(missing_docs)]

pub mod goal;
pub mod imprint;
pub mod init;
pub mod mpc;
pub mod occupancy;
pub mod trajectory;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Bad input: an unknown letter, an empty silhouette, a goal the object cannot fill.
    #[error("{0}")]
    Input(String),
    /// From the geometry core.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, PlanError>;

//! Elasto-plastic MLS-MPM simulator with a capsule parallel gripper: PlasticineLab's scheme
//! (the paper's simulation, Sec. V-A), deterministic and parallel.
//!
//! Entry points:
//! - [`Scene`]: a TOML scene (`configs/tabletop.toml`, `configs/robocraft.toml`).
//! - [`Simulator`]: world-frame particles, [`Simulator::execute_grip`] for a [`Grip`],
//!   [`Simulator::rest`], and the per-frame finger poses.
//! - [`solver`]: the substep pipeline (P2G in colour phases, grid update, G2P) for those who
//!   need the raw state.
//!
//! The physics, one file per stage: [`p2g`], [`grid_update`], [`g2p`], with
//! [`elasticity_fixed_corotated`], [`plasticity_von_mises`] and [`collider_capsule`].
#![warn(missing_docs)]
// Index loops mirror the published algorithms (JV, MLS-MPM) line by line.
#![allow(clippy::needless_range_loop)]

pub mod collider_capsule;
pub mod elasticity_fixed_corotated;
pub mod error;
pub mod g2p;
pub mod grid;
pub mod grid_update;
pub mod grip;
pub mod math;
pub mod p2g;
pub mod params;
pub mod plasticity_von_mises;
pub mod sampling;
pub mod scene;
pub mod simulator;
pub mod solver;
pub mod svd;

/// Version of the simulator (recorded with generated data).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

pub use error::{Result, SimError};
pub use grip::{FingerFrame, Grip};
pub use math::Real;
pub use scene::Scene;
pub use simulator::{OnFrame, Simulator};

//! The closed loop of the paper's Sec. III-D as a library: observe the object (cameras →
//! state), plan a grip by MPC through the learned dynamics, execute it, re-observe, re-plan;
//! stop when a grip no longer helps or the budget of grips is spent.
//!
//! - [`ShapeLoop`]: the loop, configured by a plain [`LoopConfig`], run on any [`World`] (a
//!   `clayform-robot` [`Robot`](clayform_robot::Robot) + [`Cameras`](clayform_robot::Cameras))
//!   through any [`Observer`] (the state methods: [`observe::OccGt`], [`observe::OccPred`],
//!   [`observe::Crop`], [`observe::Surface`], [`observe::Oracle`]).
//! - [`rules`]: the stop rules and the observation-noise estimate, as plain functions.
//! - [`search`]: the grips the planner searches, the imprint planner, the L-BFGS planner's
//!   starts (the shape-based initialization, a drawn grip, and sequences of them for a
//!   horizon), RoboCraft's sampling planner, and the executable grip nearest a plan.
//! - [`goal`]: the goals `clayform shape --goal` names (letters, stamps, files), and the
//!   reachable goals: the simulator's result of a grip sequence.
//! - [`bench`]: the shaping benchmark's suite of goals.
//! - [`ranking`]: whether a model ranks candidate grips as the simulator does (what MPC needs
//!   of it).
//! - [`scores`]: sampling-free shape scores (occupancy IoU at 2 and 4 mm, the top view's IoU,
//!   the heightmap's error).
//!
//! `examples/logging_robot.rs` runs the loop with a robot written in the example itself.
#![warn(missing_docs)]

pub mod bench;
pub mod config;
pub mod goal;
mod lbfgs;
pub mod observe;
pub mod ranking;
pub mod rules;
mod run;
pub mod scores;
pub mod search;
pub mod sim_plan;

pub use config::{Init, LoopConfig, PlanLoss, Planner};
pub use goal::{LoopGoal, StampLayout};
pub use observe::{Observation, Observer, World};
pub use run::{GripRecord, LoopResult, Phase, ShapeLoop, Snapshot, finger_model, voxel_centres};

/// Points of a state and of the goal (the paper's k).
pub const K: usize = 300;

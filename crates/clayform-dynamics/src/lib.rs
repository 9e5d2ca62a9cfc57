//! Learned dynamics (paper Sec. III-C, Tables II–III): the 3D CNN + GNN model over the voxel
//! state graph, its baselines, training by multi-step rollouts and the evaluation.
//!
//! - [`states`]: each frame's k = 300 FPS points of the plasticine voxels, put in temporal
//!   correspondence with the previous frame's by optimal assignment (so that point i's history
//!   t−3..t is one material point's), and the finger nodes along each capsule axis.
//! - [`sequence`]: one grip at the model's step resolution (what training and evaluation read).
//! - [`model`]: [`model::Variant`], [`model::DynamicsConfig`], [`model::Dynamics`] (one step,
//!   rollouts, the CNN's voxel set abstraction features).
//! - [`train`]: rollout losses, training steps, the evaluation against the simulator's truth.
//! - [`file`]: model and checkpoint files that refuse what is not theirs.
#![warn(missing_docs)]

pub mod error;
pub mod file;
pub mod model;
pub mod sequence;
pub mod states;
pub mod train;

pub use error::{DynamicsError, Result};
pub use model::{Dynamics, DynamicsConfig, StateMethod, Variant, Voxels};
pub use sequence::GripSequence;

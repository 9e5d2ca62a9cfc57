//! Learned dynamics (paper Sec. III-C) — in progress: the training states so far.
//!
//! - [`states`]: each frame's k = 300 FPS points of the plasticine voxels, put in temporal
//!   correspondence with the previous frame's by optimal assignment (so that point i's history
//!   t−3..t is one material point's), and the finger nodes along each capsule axis.
#![warn(missing_docs)]

pub mod states;

//! Dense semantic occupancy from multi-view RGB-D — the paper's Sec. IV pipeline, for simulated
//! and real data alike. It reads only the images, their calibration and the fingers' known
//! poses; the simulator's particles and oracle only score it.
//!
//! Stages ([`occupancy_gt`] runs them all): back-projection of every view into one coloured
//! world cloud; the platform mask and ROI crop; the HSV colour filter (plasticine vs gripper);
//! DBSCAN of the gripper points into the two fingers; the geometry-prior refinement (plasticine
//! points inside the slightly dilated known capsules move to the fingers); PCA normals oriented
//! toward the capturing camera; Poisson reconstruction on a regular grid of the whole scene, the
//! plasticine and each finger; voxelisation into the 100 × 100 × 40 grid with labels and
//! colours.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod error;
pub mod iou;
pub mod normals;
pub mod pipeline;
pub mod poisson;
pub mod segment;
pub mod state;

pub use config::OccGtConfig;
pub use error::{OccGtError, Result};
pub use pipeline::{OccGt, Stages, class, occupancy_gt};
pub use segment::View;

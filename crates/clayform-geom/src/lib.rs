//! Geometry core of clayform: the plain data types every stage exchanges and the numeric kernels
//! they share.
//!
//! Entry points:
//! - [`math`]: the precision (`Real = f64`) and nalgebra types ([`Point`], [`Vector`], [`Isometry`]).
//! - [`PointCloud`]: points with optional colours and normals.
//! - [`GridSpec`] / [`VoxelGrid`]: dense `[x][y][z]` voxel grids with world ↔ index maps; the
//!   occupancy grid of the paper (Sec. V-B, 100 × 100 × 40 voxels of 2 mm) is [`GridSpec::occupancy`].
//! - [`Capsule`]: the fingers' shape.
//! - [`Camera`]: pinhole cameras in the OpenCV convention with world-from-camera extrinsics.
//! - [`PointIndex`]: k-d tree queries (nearest, k nearest, radius).
//! - [`farthest_point_sampling`]: the deterministic FPS that turns occupancy into the k-point
//!   state of the paper (Sec. III-B).
//! - [`metrics`]: EMD, CD and DCD (paper Sec. III-C.3) with exact optimal assignment.
//! - [`io`]: `.npy`, `.ply` and PNG (8-bit RGB, 16-bit depth) readers and writers.
#![warn(missing_docs)]
// Index loops mirror the published algorithms (JV, MLS-MPM) line by line.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod capsule;
pub mod error;
pub mod fps;
pub mod io;
pub mod kdtree;
pub mod math;
pub mod metrics;
pub mod pointcloud;
pub mod state;
pub mod voxel;

pub use camera::{Camera, Intrinsics, Projection};
pub use capsule::Capsule;
pub use error::{GeomError, Result};
pub use fps::{farthest_point_sampling, farthest_points};
pub use kdtree::PointIndex;
pub use math::{Isometry, Point, Real, Vector};
pub use pointcloud::PointCloud;
pub use state::StateMethod;
pub use voxel::{GridSpec, OCCUPANCY_DIMS, VoxelGrid, class};

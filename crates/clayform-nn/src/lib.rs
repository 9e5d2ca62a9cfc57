//! Network building blocks on burn 0.22 (the device — `flex` on the CPU by default — is chosen at
//! run time): the point-set losses of the paper as differentiable tensor operations, and sparse
//! 3D convolution over occupied voxels from a rulebook.
//!
//! Entry points: [`losses::point_losses`] (EMD, CD, DCD sharing one matching),
//! [`losses::emd_loss`], [`losses::chamfer_loss`], [`losses::dcd_loss`],
//! [`losses::PointLosses::total`] with `clayform_geom::metrics::LossWeights`;
//! [`sparse::Rulebook`] (submanifold, strided) and [`sparse::sparse_conv`]; the state
//! [`gnn::Graph`] and the propagation network [`gnn::PropNet`]; the four-level sparse CNN
//! [`backbone::SparseBackbone`] and [`backbone::voxel_set_abstraction`]; [`host`], the
//! propagation network's inference kernels where no gradient is wanted; and
//! [`alloc::keep_freed_memory`], the allocator setting the program and its benches run under;
//! [`training`], what every trainer shares (the training record, the schedule, checkpoints).
#![warn(missing_docs)]

pub mod alloc;
pub mod backbone;
pub mod container;
pub mod error;
pub mod gnn;
pub mod host;
pub mod losses;
pub mod sparse;
pub mod training;

pub use error::{NnError, Result};

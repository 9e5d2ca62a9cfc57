//! Episode datasets (the layout is in [`layout`]): random grips executed on the simulator, every
//! frame seen by the scene's cameras (RGB-D), its particles and its occupancy oracle, with a
//! manifest of checksums. Generation is deterministic per episode, resumable (finished
//! episodes are skipped, half-written ones redone) and shardable (`--shard i/n`).
//!
//! Entry points:
//! - [`DatasetSpec`] + [`generate()`]: write a dataset or a shard of one.
//! - [`verify()`]: check completeness and checksums.
//! - [`contact_sheet`]: one picture of a stored frame.
//! - [`layout`]: the file names.
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod generate;
pub mod layout;
pub mod manifest;
pub mod reader;
pub mod sample;
pub mod sheet;

pub use config::GenerateConfig;
pub use error::{DataError, Result};
pub use generate::{DatasetSpec, EpisodeRecord, Progress, Summary, generate};
pub use manifest::{DatasetRecord, Manifest, VerifyReport, verify};
pub use reader::{Dataset, FrameInfo};
pub use sheet::{contact_sheet, occupancy_views};

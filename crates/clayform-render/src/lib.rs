//! Multi-view RGB-D rendering of a simulator state, as the six cameras of the paper's platform
//! (Sec. IV, Fig. 10) see it — four above the transparent operating plane, two below looking up
//! through it — and the occupancy oracle voxelised from the same geometry.
//!
//! Entry points:
//! - [`RenderSetup`]: the scene file's `[[cameras]]` and `[render]` sections.
//! - [`Surface`]: the plasticine's closed surface from its particles (volume fraction on a fine
//!   grid, ½ iso-surface meshed with surface nets).
//! - [`Renderer`]: RGB (sRGB, Lambert + ambient) and depth (camera z; 16-bit mm through the
//!   sensor model of [`noise`]) for every camera.
//! - [`occupancy_oracle`]: the 100 × 100 × 40 semantic occupancy of the same state.
#![warn(missing_docs)]
// Index loops mirror the rasteriser's and splatter's pixel/node arithmetic.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod error;
pub mod noise;
pub mod oracle;
pub mod raster;
pub mod render;
pub mod surface;

pub use config::{CameraConfig, NamedCamera, NoiseConfig, RenderConfig, RenderSetup};
pub use error::{RenderError, Result};
pub use oracle::{class, occupancy_oracle};
pub use raster::Label;
pub use render::{Finger, RawView, Renderer, RgbdView, SceneState};
pub use surface::{Mesh, Surface};

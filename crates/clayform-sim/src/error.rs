//! Errors of the simulator: bad scene files (naming the file and the key) and refused grips.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// What can go wrong in the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scene file could not be read.
    #[error("{path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The scene file is malformed or a value is out of range; `key` is the TOML key.
    #[error("{path}: {key}: {message}")]
    Scene {
        /// The file (or `<inline>`).
        path: PathBuf,
        /// Dotted TOML key, e.g. `material.poisson_ratio`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A grip the simulator refuses to execute (through the floor, outside the domain …).
    #[error("grip {index}: {message}")]
    Grip {
        /// 0-based index of the grip in the request.
        index: usize,
        /// Why.
        message: String,
    },
}

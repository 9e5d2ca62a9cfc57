//! Errors of the occupancy ground-truth stage.

use std::path::PathBuf;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum OccGtError {
    /// A bad value or key in the scene's `[occgt]` section.
    #[error("{}: {key}: {message}", path.display())]
    Config {
        /// The scene file.
        path: PathBuf,
        /// Dotted key or line.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// Views that cannot be used (sizes, no returns).
    #[error("{0}")]
    Input(String),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing a PLY failed.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
}

impl OccGtError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        OccGtError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, OccGtError>;

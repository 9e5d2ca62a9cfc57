//! Errors of the dataset stage.

use std::path::PathBuf;

/// What can go wrong generating or reading a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A bad value or key in the scene's `[generate]` section.
    #[error("{}: {key}: {message}", path.display())]
    Config {
        /// The scene file.
        path: PathBuf,
        /// Dotted key or line.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A dataset file that is not what it should be.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The simulator refused.
    #[error(transparent)]
    Sim(#[from] clayform_sim::SimError),
    /// Reading or writing an array or image failed.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
    /// The rendering sections of the scene are wrong.
    #[error(transparent)]
    Render(#[from] clayform_render::RenderError),
}

impl DataError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }

    /// An invalid file.
    pub fn invalid(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        DataError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, DataError>;

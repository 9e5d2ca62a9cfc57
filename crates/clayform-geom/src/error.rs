//! Errors of the geometry core. File errors always carry the path so that a command can print
//! one line naming the file and the problem.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T, E = GeomError> = std::result::Result<T, E>;

/// What can go wrong in the geometry core.
#[derive(Debug, thiserror::Error)]
pub enum GeomError {
    /// The operating system refused a read or write.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its contents are not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An argument is out of range or inconsistent (an empty set, k > N, NaN coordinates …).
    #[error("{0}")]
    Invalid(String),
}

impl GeomError {
    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        GeomError::Format {
            path: path.into(),
            message: message.into(),
        }
    }

    /// An I/O error for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        GeomError::Io {
            path: path.into(),
            source,
        }
    }

    /// Attach a file to an `Invalid` error (other kinds already name theirs).
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            GeomError::Invalid(message) => GeomError::Format {
                path: path.into(),
                message,
            },
            other => other,
        }
    }
}

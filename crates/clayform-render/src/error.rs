//! Errors of the rendering stage.

use std::path::PathBuf;

/// What can go wrong reading the rendering sections of a scene.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A bad value or key in the scene file.
    #[error("{}: {key}: {message}", path.display())]
    Config {
        /// The scene file.
        path: PathBuf,
        /// Dotted key or line.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, RenderError>;

//! Errors of the network building blocks.

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// A tensor of the wrong shape or content.
    #[error("{0}")]
    Shape(String),
    /// A training argument that cannot be used.
    #[error("{0}")]
    Input(String),
    /// Reading or writing.
    #[error("{0}")]
    Io(String),
    /// From the geometry core.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, NnError>;

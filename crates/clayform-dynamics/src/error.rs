//! Errors of the dynamics crate.

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsError {
    /// Bad input: shapes, missing data, an unknown variant.
    #[error("{0}")]
    Input(String),
    /// A model file that is not one, or not this one.
    #[error("{path}: {why}")]
    ModelFile {
        /// The file.
        path: String,
        /// What is wrong with it.
        why: String,
    },
    /// From the network blocks.
    #[error(transparent)]
    Nn(#[from] clayform_nn::NnError),
    /// From the geometry core.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
    /// Reading or writing.
    #[error("{0}")]
    Io(String),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, DynamicsError>;

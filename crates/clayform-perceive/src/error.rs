//! Errors of the occupancy network.

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum PerceiveError {
    /// Bad input: the wrong number of views, an image of the wrong size, a camera that sees
    /// none of the grid.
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
    /// From the geometry core.
    #[error(transparent)]
    Geom(#[from] clayform_geom::GeomError),
    /// Reading or writing.
    #[error("{0}")]
    Io(String),
    /// From the network blocks and the training helpers.
    #[error(transparent)]
    Nn(#[from] clayform_nn::NnError),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, PerceiveError>;

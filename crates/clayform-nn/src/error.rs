//! Errors of the network building blocks.

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// A tensor of the wrong shape or content.
    #[error("{0}")]
    Shape(String),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, NnError>;

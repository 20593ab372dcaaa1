//! The crate's one error type.

/// What can go wrong in calibration. Solver outcomes (converged, stalled, out of
/// iterations) are a [`crate::Status`], not errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// From the model, the integrators or the record readers.
    #[error(transparent)]
    Core(#[from] ris_core::Error),
    /// A malformed request (parameters, bounds, channels).
    #[error("{field}: {message}")]
    Invalid {
        /// What was wrong.
        field: String,
        /// Why, and what was expected.
        message: String,
    },
    /// clarabel could not set up or solve a step subproblem.
    #[error("step subproblem: {0}")]
    Subproblem(String),
}

impl Error {
    /// An [`Error::Invalid`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

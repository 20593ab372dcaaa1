//! The binding's errors and the Python exceptions they become: `ValueError` for bad values
//! and records, `OSError` for files, `ris.SolverError` (a `RuntimeError`) for a run that
//! fails to integrate, `RuntimeError` for a panic caught at the boundary.

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::{PyErr, create_exception};

create_exception!(
    ris,
    SolverError,
    PyRuntimeError,
    "A run that failed to integrate (step size underflow, step budget, non-finite state...)."
);

/// Everything a binding call can fail with, before it becomes a Python exception.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the physics crate.
    #[error(transparent)]
    Core(#[from] ris_core::Error),
    /// From the study library.
    #[error(transparent)]
    Study(#[from] ris::Error),
    /// From the calibration library.
    #[error(transparent)]
    Calibrate(#[from] ris_calibrate::Error),
    /// A bad argument of this API (its name is in the message).
    #[error("{0}")]
    Value(String),
    /// A panic inside the libraries, caught before it reached the interpreter.
    #[error("internal error in ris (please report it): {0}")]
    Panic(String),
}

/// The binding's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A [`Error::Value`].
pub fn value(message: impl Into<String>) -> Error {
    Error::Value(message.into())
}

/// The exception a physics error is, by its kind.
fn core_err(e: &ris_core::Error) -> PyErr {
    use ris_core::Error as E;
    let msg = e.to_string();
    match e {
        E::Io { .. } => PyOSError::new_err(msg),
        E::Parse { .. } | E::Invalid { .. } => PyValueError::new_err(msg),
        _ => SolverError::new_err(msg),
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        let msg = e.to_string();
        match &e {
            Error::Core(c) | Error::Calibrate(ris_calibrate::Error::Core(c)) => core_err(c),
            Error::Study(ris::Error::Core(c)) => core_err(c),
            Error::Study(ris::Error::Io { .. } | ris::Error::Locked { .. }) => {
                PyOSError::new_err(msg)
            }
            Error::Study(ris::Error::Plot { .. }) => PyOSError::new_err(msg),
            Error::Panic(_) => PyRuntimeError::new_err(msg),
            Error::Calibrate(ris_calibrate::Error::Subproblem(_)) => SolverError::new_err(msg),
            _ => PyValueError::new_err(msg),
        }
    }
}

/// Runs `f`, turning a panic into [`Error::Panic`] so that none unwinds into Python.
pub fn guard<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|p| Err(Error::Panic(panic_message(p.as_ref()))))
}

/// The text of a caught panic.
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

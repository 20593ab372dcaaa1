//! The study library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in a study: the physics crate's errors, and the study's own
/// (its files, its directory, its identity). A run that fails to integrate is not an error
/// of the study: it is recorded in the run's status.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An error of the physics crate (a system, a record, an integration).
    #[error(transparent)]
    Core(#[from] ris_core::Error),
    /// A file or directory could not be read or written.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating system's reason.
        reason: std::io::Error,
    },
    /// A study file is malformed at a known line.
    #[error("{path}:{line}: {field}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line number (0 when the whole file is at fault).
        line: usize,
        /// The column or field at fault.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// An argument of a library call is outside its valid range.
    #[error("invalid {field}: {message}")]
    Invalid {
        /// The argument (or its field) at fault.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A study directory is held by another live run (the operating system releases the
    /// lock when that run ends, however it ends).
    #[error("{} is being written by another ris run ({holder})", dir.display())]
    Locked {
        /// The study directory.
        dir: PathBuf,
        /// Who holds it (process and host).
        holder: String,
    },
    /// A study directory holds a different study than the one asked for.
    #[error("{} holds a different study ({what} differ)", dir.display())]
    DifferentStudy {
        /// The study directory.
        dir: PathBuf,
        /// What differs.
        what: String,
    },
    /// The study was stopped through [`crate::study::Study::cancel`]; the runs that
    /// finished are stored, and a rerun resumes from them.
    #[error("the study was stopped; its finished runs are in {}", dir.join("results.csv").display())]
    Cancelled {
        /// The study directory.
        dir: PathBuf,
    },
    /// A figure could not be drawn.
    #[error("{}: cannot draw the figure: {message}", path.display())]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// The drawing backend's reason.
        message: String,
    },
}

impl Error {
    /// An [`Error::Invalid`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// An [`Error::Parse`].
    pub fn parse(
        path: impl Into<String>,
        line: usize,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            field: field.into(),
            message: message.into(),
        }
    }

    /// An [`Error::Io`] on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |reason| Error::Io { path, reason }
    }
}

/// The study library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

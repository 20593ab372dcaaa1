//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in ris-core. Solver outcomes that are not failures
/// (a converged fit, a stiffness switch) are status values, not errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason (part of the message, so not also a `source`,
        /// which would print it twice in an error chain).
        reason: std::io::Error,
    },
    /// A file's content is malformed at a known line.
    #[error("{path}:{line}: {field}: {message}")]
    Parse {
        /// The file (or a name for in-memory input).
        path: String,
        /// 1-based line number (0 when the whole file is at fault).
        line: usize,
        /// The column, key or field at fault.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A value is outside its valid range.
    #[error("invalid {field}: {message}")]
    Invalid {
        /// The parameter at fault.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The integrator's step size fell below what floating point can resolve.
    #[error("{method}: step size underflow at t = {t:.6} s (h = {h:.3e} s){detail}")]
    StepSizeUnderflow {
        /// The integration method.
        method: String,
        /// Time reached.
        t: f64,
        /// The step size that was too small.
        h: f64,
        /// Where the state was (for example, which bearing is in the impact region).
        detail: String,
    },
    /// The integrator exceeded its step budget.
    #[error("{method}: more than {max_steps} steps before t = {t:.6} s{detail}")]
    TooManySteps {
        /// The integration method.
        method: String,
        /// Time reached.
        t: f64,
        /// The budget.
        max_steps: usize,
        /// Where the state was.
        detail: String,
    },
    /// The step size collapsed: many attempts advanced time by almost nothing.
    #[error(
        "{method}: the step size collapsed at t = {t:.6} s: {attempts} steps advanced only {advanced:.3e} s (h = {h:.3e} s){detail}"
    )]
    NoProgress {
        /// The integration method.
        method: String,
        /// Time reached.
        t: f64,
        /// The attempts (accepted and rejected steps) the advance was measured over.
        attempts: usize,
        /// How far time advanced over them (s).
        advanced: f64,
        /// The step size last tried.
        h: f64,
        /// Where the state was.
        detail: String,
    },
    /// An accepted state left the region the model describes (a ball far outside the bowl).
    #[error("{method}: the state left the model's domain at t = {t:.6} s: {detail}")]
    OutsideDomain {
        /// The integration method.
        method: String,
        /// Time reached.
        t: f64,
        /// What happened and where.
        detail: String,
    },
    /// The right-hand side produced a non-finite value.
    #[error("{method}: non-finite state at t = {t:.6} s{detail}")]
    NonFinite {
        /// The integration method.
        method: String,
        /// Time reached.
        t: f64,
        /// Where the state was.
        detail: String,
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

    /// Adds a description of where the state was to an integration failure.
    pub fn with_detail(mut self, text: &str) -> Self {
        match &mut self {
            Error::StepSizeUnderflow { detail, .. }
            | Error::TooManySteps { detail, .. }
            | Error::NoProgress { detail, .. }
            | Error::OutsideDomain { detail, .. }
            | Error::NonFinite { detail, .. } => {
                detail.push_str(", ");
                detail.push_str(text);
            }
            _ => {}
        }
        self
    }

    /// The time an integration failure happened at, if this is one.
    pub fn failure_time(&self) -> Option<f64> {
        match self {
            Error::StepSizeUnderflow { t, .. }
            | Error::TooManySteps { t, .. }
            | Error::NoProgress { t, .. }
            | Error::OutsideDomain { t, .. }
            | Error::NonFinite { t, .. } => Some(*t),
            _ => None,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Reads a text file, naming the line of the first invalid UTF-8 byte (exports from
/// data-acquisition software are sometimes Latin-1).
pub fn read_text(path: &std::path::Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        reason: source,
    })?;
    decode_text(bytes, &path.display().to_string())
}

/// The text of a file's bytes, naming (as `name`) the line of the first invalid UTF-8 byte:
/// [`read_text`] without the file, for input that is already in memory.
pub fn decode_text(bytes: Vec<u8>, name: &str) -> Result<String> {
    String::from_utf8(bytes).map_err(|e| {
        let good = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..good].iter().filter(|b| **b == b'\n').count() + 1;
        Error::parse(
            name,
            line,
            "text",
            "not valid UTF-8 (save the file as UTF-8; Latin-1 characters such as ° or µ need converting)",
        )
    })
}

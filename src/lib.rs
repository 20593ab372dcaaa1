//! # ris
//!
//! The study library of ris, built on the physics crate [`ris_core`]: the paper's
//! incremental dynamic analysis ([`study`]: grid, store, performance tables, the parallel
//! runner and its identity, the level of a synthetic floor motion) and the SVG figures
//! ([`plot`]), the report of one run ([`report`]), what a calibration shares around its fit
//! ([`calibration`]) and the text forms of the command line's values ([`values`]). The
//! `ris` command line is a thin layer over it.
//!
//! ```no_run
//! use ris::study::{Grid, Study};
//! use ris_core::{System, record::builtin};
//!
//! // The paper's 640-run study on the built-in floor motion, resumable in `ida-study/`.
//! let study = Study::new(Grid::default(), vec![builtin::surrogate()], System::default());
//! let done = study.run(std::path::Path::new("ida-study"), &|_| {})?;
//! assert_eq!(done.failed, 0);
//! # Ok::<(), ris::Error>(())
//! ```

pub mod calibration;
pub mod error;
pub mod plot;
pub mod report;
pub mod study;
pub mod values;

pub use error::{Error, Result};

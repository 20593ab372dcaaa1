//! # ris-calibrate
//!
//! Fits the bowl slope and the damping of an RIS model to free-response records — as the
//! paper did by hand in Section 3.1 — by a bounded trust-region Gauss–Newton method whose
//! every step is a conic program solved by clarabel, with the residual Jacobian from
//! forward sensitivity equations (the compiled models' generated ∂f/∂x and ∂f/∂p), and
//! honest uncertainties.
//!
//! ```no_run
//! use ris_calibrate::{fit, params, FitSettings, FreeResponseRecord, Problem};
//! use std::collections::BTreeMap;
//!
//! let rec = FreeResponseRecord::from_file("data/free_response_N2.csv".as_ref())?;
//! let sys = ris_core::System::with_cabinets(2);
//! let problem = Problem::new(rec, sys, None, &BTreeMap::new())?;
//! let p = params::parse_fit("slope,damping_scale", 3)?;
//! let report = fit(&[problem], &p, &FitSettings::default())?;
//! println!("slope = {} ± {}", report.fitted["slope"], report.stderr["slope"]);
//! # Ok::<(), ris_calibrate::Error>(())
//! ```

pub mod error;
pub mod fit;
pub mod params;
pub mod record;
pub mod residuals;
pub mod synth;

pub use error::{Error, Result};
pub use fit::{
    DEFAULT_INTERPOLATION, FitSettings, JacobianSource, Problem, Report, StageReport, StartFrom,
    Status, fit,
};
pub use record::{Channel, FreeResponseRecord};

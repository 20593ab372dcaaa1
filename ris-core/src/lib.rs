//! # ris-core
//!
//! The physics of rolling isolation system (RIS) arrays: N server cabinets on N + 1 planks
//! carried by 2(N + 1) balls rolling between concave bowls. This crate holds the system
//! description ([`System`]), the derived geometry ([`Geometry`]), the state's layout
//! ([`state`], Eq. 15) and kinematics ([`kinematics`]), the bowl ([`bowl::Bowl`], Eq. 13)
//! and damping (Eq. 14), the models ([`AnyModel`]: compiled by [`ris_model!`] where ris
//! ships one, else the generic reference [`GenericModel`], Eqs. 2, 11, 12), ground-motion
//! records ([`record`]), the integrators ([`integrate`]), the responses ([`response`],
//! Eqs. 17-20) and response spectra ([`spectrum`]). Studies, figures and files of results
//! are the `ris` crate's.
//!
//! Conventions (docs/model.md in the repository): SI units, accelerations in m/s² inside
//! and in g only in named outputs, loading angle 0° side-to-side (x) and 90° front-to-back.
//!
//! ```
//! use ris_core::integrate::NoObserver;
//! use ris_core::record::{Excitation, builtin};
//! use ris_core::{AnyModel, SimOptions, System, simulate};
//!
//! // The paper's two-cabinet array under the built-in floor motion at 80%, side-to-side.
//! let model = AnyModel::new(&System::with_cabinets(2))?; // compiled: ris ships N = 2
//! let floor = Excitation::new(builtin::surrogate(), 0.8, 0.0);
//! let run = simulate(&model, &floor, &SimOptions::new(30.0), &mut NoObserver)?;
//! println!("a_max = {:.3} g, d_max = {:.3} m", run.peaks.a_max_g(), run.peaks.d_max_m);
//! assert!(run.peaks.d_max_m > 0.0);
//! # Ok::<(), ris_core::Error>(())
//! ```
//!
//! Features: `compiled-models` (default) builds the compiled models ris ships, N = 1, 2, 4
//! and 8; without it every array runs on the generic model and the crate builds in seconds.

// generated models name this crate `::ris_core`, inside it as outside
extern crate self as ris_core;

// the generated code's contract with this crate (`ris_model!`), not public API
#[doc(hidden)]
pub mod __private;
pub mod bowl;
pub mod damping;
pub mod energy;
pub mod error;
pub mod geometry;
pub mod integrate;
pub mod kinematics;
pub mod linalg;
pub mod model;
pub mod real;
pub mod record;
pub mod response;
pub mod simulate;
pub mod spectrum;
pub mod state;
pub mod synth;
pub mod system;

pub use error::{Error, Result};
pub use geometry::Geometry;
pub use model::{AnyModel, GenericModel, Model};
pub use nalgebra;
/// Derives and compiles the model of an N-cabinet array (see the `ris-macros` crate).
pub use ris_macros::ris_model;
pub use simulate::{Method, SimOptions, SimResult, simulate};
pub use system::{Cabinet, System};

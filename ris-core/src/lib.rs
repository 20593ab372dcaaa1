//! # ris-core
//!
//! The physics of rolling isolation system (RIS) arrays: N server cabinets on N + 1 planks
//! carried by 2(N + 1) balls rolling between concave bowls. This crate holds the system
//! description ([`System`]), the derived geometry ([`Geometry`]), the bowl
//! ([`bowl::Bowl`], Eq. 13) and damping (Eq. 14), the generic reference model
//! ([`GenericModel`], Eqs. 2, 11, 12), ground-motion records ([`record`]), the
//! integrators ([`integrate`]) and the responses ([`response`], Eqs. 17-20).
//!
//! Conventions follow the project's MODEL-NOTES: SI units, state
//! `[u_x, u_y, θ, u̇_x, u̇_y, θ̇, r_1x, r_1y, …]`, bearings numbered plank by plank.
//!
//! ```
//! use ris_core::{simulate, GenericModel, SimOptions, System};
//! use ris_core::record::{Excitation, TablePulse};
//! use ris_core::integrate::NoObserver;
//!
//! // The paper's two-cabinet array, the free-response table pulse front-to-back (90°).
//! let model = GenericModel::new(&System::with_cabinets(2)).unwrap();
//! let pulse = Excitation::new(TablePulse::default(), 1.0, 90.0);
//! let result = simulate(&model, &pulse, &SimOptions::new(5.0), &mut NoObserver).unwrap();
//! assert!(result.peaks.d_max_m > 0.05 && !result.peaks.impact());
//! ```

// generated models name this crate `::ris_core`, inside it as outside
extern crate self as ris_core;

// the generated code's contract with this crate (`ris_model!`), not public API
#[doc(hidden)]
pub mod __private;
pub mod bowl;
pub mod damping;
pub mod error;
pub mod geometry;
pub mod ida;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod plot;
pub mod real;
pub mod record;
pub mod response;
pub mod simulate;
pub mod spectrum;
pub mod synth;
pub mod system;

pub use error::{Error, Result};
pub use geometry::Geometry;
pub use model::{GenericModel, Model};
pub use nalgebra;
pub use simulate::{Method, SimOptions, SimResult, simulate};
pub use system::System;

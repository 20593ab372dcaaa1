//! The contract between `ris_model!`'s generated code and this crate: every item the
//! generated code names, re-exported in one place so that the generated code names only
//! `::ris_core::__private::…` paths and ris-core can move its modules without breaking it.
//! Not public API: hidden from the docs, and may change with any release.

pub use crate::bowl::BowlKernel;
pub use crate::energy::Energy;
pub use crate::linalg::Spd3;
pub use crate::model::{GenericModel, LaneCode};
pub use crate::nalgebra::DMatrix;
pub use crate::{Error, Geometry, Model, Result, System};

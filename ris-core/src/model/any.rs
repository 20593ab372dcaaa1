//! [`AnyModel`]: the model of a system, compiled where ris ships one for its N and generic
//! otherwise, behind one type.

#[cfg(feature = "compiled-models")]
use super::compiled::{Compiled1, Compiled2, Compiled4, Compiled8, CompiledAny};
use super::{
    ANY_N_MAX_CABINETS, GenericModel, LaneCode, Model, ModelChoice, ModelVisitor, compiled_cabinets,
};
use crate::energy::Energy;
use crate::error::{Error, Result};
use crate::geometry::Geometry;
use crate::system::System;
use nalgebra::DMatrix;

/// The model of a system (with the `compiled-models` feature, on by default): the
/// unrolled compiled model for N = 1, 2, 4 and 8; the compiled any-N model, its bearing
/// template looped over the bearings, for the other N up to [`ANY_N_MAX_CABINETS`] on
/// CPUs with AVX2 and FMA; the generic reference model otherwise.
///
/// ```
/// use ris_core::{AnyModel, Model, System};
///
/// let model = AnyModel::new(&System::with_cabinets(4))?;
/// assert_eq!(model.name(), "compiled");
/// let model = AnyModel::new(&System::with_cabinets(13))?;
/// assert_eq!(model.name(), "generic"); // more than 12 cabinets
/// # Ok::<(), ris_core::Error>(())
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
// a model is built once per run and then borrowed: its size costs nothing, and boxing the
// compiled models would put a pointer between every rhs call and its parameters
#[allow(clippy::large_enum_variant)]
pub enum AnyModel {
    /// The generic reference model.
    Generic(GenericModel),
    /// The compiled one-cabinet model.
    #[cfg(feature = "compiled-models")]
    Compiled1(Compiled1),
    /// The compiled two-cabinet model.
    #[cfg(feature = "compiled-models")]
    Compiled2(Compiled2),
    /// The compiled four-cabinet model.
    #[cfg(feature = "compiled-models")]
    Compiled4(Compiled4),
    /// The compiled eight-cabinet model.
    #[cfg(feature = "compiled-models")]
    Compiled8(Compiled8),
    /// The compiled any-N model.
    #[cfg(feature = "compiled-models")]
    CompiledAny(CompiledAny),
}

/// Calls `$body` with `$m` bound to the model inside `$self`, whatever its type.
macro_rules! dispatch {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            AnyModel::Generic($m) => $body,
            #[cfg(feature = "compiled-models")]
            AnyModel::Compiled1($m) => $body,
            #[cfg(feature = "compiled-models")]
            AnyModel::Compiled2($m) => $body,
            #[cfg(feature = "compiled-models")]
            AnyModel::Compiled4($m) => $body,
            #[cfg(feature = "compiled-models")]
            AnyModel::Compiled8($m) => $body,
            #[cfg(feature = "compiled-models")]
            AnyModel::CompiledAny($m) => $body,
        }
    };
}

impl AnyModel {
    /// The compiled model of `sys` where ris ships one for its N, else the generic one.
    pub fn new(sys: &System) -> Result<Self> {
        Self::with_choice(sys, ModelChoice::Auto)
    }

    /// The model `choice` asks for. [`ModelChoice::Auto`] takes the compiled any-N model
    /// only where the CPU runs its lane code (elsewhere it would run the generic model's
    /// code); [`ModelChoice::Compiled`] takes it on any CPU, and is an error (naming
    /// `model`) for N above [`ANY_N_MAX_CABINETS`] or without the compiled models.
    pub fn with_choice(sys: &System, choice: ModelChoice) -> Result<Self> {
        let unrolled = compiled_cabinets().contains(&sys.cabinets);
        let any_n = cfg!(feature = "compiled-models") && sys.cabinets <= ANY_N_MAX_CABINETS;
        let lanes = LaneCode::detect() != LaneCode::Portable;
        match choice {
            ModelChoice::Generic => Ok(Self::Generic(GenericModel::new(sys)?)),
            ModelChoice::Auto if !(unrolled || any_n && lanes) => {
                Ok(Self::Generic(GenericModel::new(sys)?))
            }
            _ => Self::compiled(sys),
        }
    }

    /// The compiled model for `sys`'s N: unrolled where ris ships one, else the any-N one.
    fn compiled(sys: &System) -> Result<Self> {
        match sys.cabinets {
            #[cfg(feature = "compiled-models")]
            1 => Ok(Self::Compiled1(Compiled1::new(sys)?)),
            #[cfg(feature = "compiled-models")]
            2 => Ok(Self::Compiled2(Compiled2::new(sys)?)),
            #[cfg(feature = "compiled-models")]
            4 => Ok(Self::Compiled4(Compiled4::new(sys)?)),
            #[cfg(feature = "compiled-models")]
            8 => Ok(Self::Compiled8(Compiled8::new(sys)?)),
            #[cfg(feature = "compiled-models")]
            n if n <= ANY_N_MAX_CABINETS => Ok(Self::CompiledAny(CompiledAny::new(sys)?)),
            n => Err(no_compiled_model(n)),
        }
    }

    /// Hands the model inside, as its own type, to `v` (static dispatch, so that the code
    /// `v` runs is compiled for that model).
    pub fn visit<V: ModelVisitor>(&self, v: V) -> V::Output {
        dispatch!(self, m => v.visit(m))
    }
}

/// The error for a compiled model that ris does not ship.
fn no_compiled_model(n: usize) -> Error {
    let shipped = compiled_cabinets();
    let which = if shipped.is_empty() {
        "ris-core was built without its compiled models (the `compiled-models` feature)".to_string()
    } else {
        format!("ris compiles N = 1 to {ANY_N_MAX_CABINETS}")
    };
    Error::invalid(
        "model",
        format!(
            "no compiled model for N = {n} ({which}); use the generic model, or generate one with ris_core::ris_model!"
        ),
    )
}

impl Model for AnyModel {
    fn name(&self) -> &'static str {
        dispatch!(self, m => m.name())
    }
    fn geometry(&self) -> &Geometry {
        dispatch!(self, m => m.geometry())
    }
    fn n_states(&self) -> usize {
        dispatch!(self, m => m.n_states())
    }
    #[inline]
    fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
        dispatch!(self, m => m.rhs(x, ag, dx))
    }
    fn jacobian(&self, x: &[f64], ag: [f64; 2], jac: &mut DMatrix<f64>) -> bool {
        dispatch!(self, m => m.jacobian(x, ag, jac))
    }
    fn param_jacobian(&self, x: &[f64], ag: [f64; 2], out: &mut DMatrix<f64>) -> bool {
        dispatch!(self, m => m.param_jacobian(x, ag, out))
    }
    fn param_names(&self) -> &'static [&'static str] {
        dispatch!(self, m => m.param_names())
    }
    fn energy(&self, x: &[f64]) -> Energy {
        dispatch!(self, m => m.energy(x))
    }
}

#[cfg(all(test, feature = "compiled-models"))]
mod tests {
    use super::*;

    #[test]
    fn every_n_to_12_has_a_compiled_model_and_larger_arrays_the_generic_one() {
        let lanes = LaneCode::detect() != LaneCode::Portable;
        for n in 1..=13 {
            let sys = System::with_cabinets(n);
            let auto = AnyModel::new(&sys).unwrap().name();
            let compiled = AnyModel::with_choice(&sys, ModelChoice::Compiled);
            let expect = match n {
                1 | 2 | 4 | 8 => "compiled",
                13 => "generic",
                _ if lanes => "compiled-any",
                _ => "generic",
            };
            assert_eq!(auto, expect, "N = {n}");
            match n {
                1 | 2 | 4 | 8 => assert_eq!(compiled.unwrap().name(), "compiled"),
                13 => {
                    let e = compiled.unwrap_err().to_string();
                    assert!(e.contains("model") && e.contains("N = 13"), "{e}");
                }
                _ => assert_eq!(compiled.unwrap().name(), "compiled-any", "N = {n}"),
            }
        }
    }
}

//! # ris-macros
//!
//! `ris_model!` derives the Lagrangian equations of motion of an N-cabinet rolling
//! isolation system array, and their Jacobians, at compile time, and emits straight-line
//! Rust implementing `ris_core::Model`:
//!
//! ```ignore
//! ris_macros::ris_model! {
//!     /// A three-cabinet array.
//!     pub struct Array3;
//!     cabinets = 3;
//!     // ball_inertia = true;   // give the balls mass and rotational inertia
//! }
//! let model = Array3::new(&ris_core::System::with_cabinets(3))?;
//! ```
//!
//! The work happens in ordinary modules: [`expr`] (the expression graph: build,
//! differentiate, simplify), `mechanics` (T, V, the rolling constraint, Lagrange's
//! equations, elimination of the multipliers; and the same equations as the platform's
//! terms plus a per-bearing template), `codegen` (the model type, its scalar code) and
//! `lanes` (the rhs and state Jacobian evaluating the template four bearings at a time in
//! AVX2 lanes).
//!
//! On x86-64 the lane code (AVX2 and FMA, or AVX-512VL) and the parameter Jacobian's AVX2
//! copy are chosen at run time; those calls and the lane code's vector loads and stores
//! are the generated code's `unsafe` (under `#[allow(unsafe_code)]`, each with its
//! `SAFETY` reason), so a crate using the macro may deny `unsafe_code` but not forbid it.

mod codegen;
pub(crate) mod expr;
mod lanes;
mod mechanics;
mod spec;

use proc_macro::TokenStream;

/// Generates an RIS array model for a fixed number of cabinets: `[attributes] [vis] struct
/// Name; cabinets = N; [ball_inertia = true|false;]`.
#[proc_macro]
pub fn ris_model(input: TokenStream) -> TokenStream {
    let spec = syn::parse_macro_input!(input as spec::Spec);
    let mut derived = mechanics::derive(mechanics::Options {
        cabinets: spec.cabinets,
        ball_inertia: spec.ball_inertia,
    });
    codegen::generate(&spec, &mut derived).0.into()
}

#[cfg(test)]
mod dump {
    #[test]
    #[ignore]
    fn dump_expansions() {
        let tag = std::env::var("RIS_DUMP_TAG").unwrap();
        for (n, bi) in [
            (1, false),
            (2, false),
            (4, false),
            (8, false),
            (1, true),
            (2, true),
        ] {
            let spec: crate::spec::Spec = syn::parse_str(&format!(
                "/// doc\npub struct A{n}; cabinets = {n}; ball_inertia = {bi};"
            ))
            .unwrap();
            let mut derived = crate::mechanics::derive(crate::mechanics::Options {
                cabinets: spec.cabinets,
                ball_inertia: spec.ball_inertia,
            });
            let ts = crate::codegen::generate(&spec, &mut derived).0;
            std::fs::write(
                format!("/tmp/expansion_{tag}_N{n}_bi{bi}.rs"),
                ts.to_string(),
            )
            .unwrap();
        }
    }
}

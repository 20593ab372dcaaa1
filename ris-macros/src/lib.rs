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
//!
//! ris_macros::ris_model! {
//!     /// Any N, chosen when the model is built.
//!     pub struct AnyArray;
//!     cabinets = any;
//! }
//! let model = AnyArray::new(&ris_core::System::with_cabinets(10))?;
//! ```
//!
//! The macro is one pipeline of ordinary modules, each stage in its own file:
//!
//! - `spec`: the invocation, parsed;
//! - `mechanics`: T, V, the rolling constraint, Lagrange's equations and the elimination
//!   of the multipliers, as `expr` graphs (build, differentiate, simplify); and the same
//!   equations as the platform's terms plus a per-bearing template;
//! - `plan`: the roots of every generated function, and which nodes are computed at run
//!   time and which once when the model is built (hoisted), for the whole array and for
//!   the bearing template;
//! - `emit`: the code, by the scalar backend (every bearing unrolled: the construction and
//!   the code for CPUs without AVX2 and FMA) and the lane backend (the template four
//!   bearings at a time in AVX2 lanes);
//! - `model`: the type and its `ris_core::Model` implementation, assembled; `any_n`, the
//!   same for `cabinets = any` (the lane code in a loop over groups of bearings).
//!
//! `parameters` is the one table of the run-time parameters' order. The generated code
//! names ris-core only through `::ris_core::__private`, the contract between the two
//! crates.
//!
//! On x86-64 the lane code (AVX2 and FMA, or AVX-512VL) and the parameter Jacobian's AVX2
//! copy are chosen at run time; those calls and the lane code's vector loads and stores
//! are the generated code's `unsafe` (under `#[allow(unsafe_code)]`, each with its
//! `SAFETY` reason), so a crate using the macro may deny `unsafe_code` but not forbid it.

mod any_n;
mod emit;
pub(crate) mod expr;
mod mechanics;
mod model;
mod parameters;
mod plan;
mod spec;

use proc_macro::TokenStream;

/// Generates an RIS array model for a fixed number of cabinets, or for any number chosen
/// when the model is built: `[attributes] [vis] struct Name; cabinets = N | any;
/// [ball_inertia = true|false;]`.
#[proc_macro]
pub fn ris_model(input: TokenStream) -> TokenStream {
    match syn::parse::<spec::Spec>(input) {
        Ok(spec) => model::expand(&spec).0.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

#[cfg(test)]
mod dump {
    /// Writes the expansion for N = 1, 2, 4, 8 (and 1, 2 with ball inertia) to
    /// `/tmp/expansion_{RIS_DUMP_TAG}_N{n}_bi{ball_inertia}.rs`, for comparing two versions
    /// of the macro: `RIS_DUMP_TAG=x cargo test -p ris-macros --lib dump -- --ignored`.
    #[test]
    #[ignore]
    fn dump_expansions() {
        let tag = std::env::var("RIS_DUMP_TAG").expect("RIS_DUMP_TAG");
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
            let tokens = crate::model::expand(&spec).0;
            let path = format!("/tmp/expansion_{tag}_N{n}_bi{bi}.rs");
            std::fs::write(path, tokens.to_string()).unwrap();
        }
    }
}

//! The any-N model, `cabinets = any`: the lane backend's bearing template in a loop over
//! groups of four bearings, N chosen when the model is built.
//!
//! The template and the platform's terms are the same for every N once the platform's
//! mass M, first moment S and inertia I_O stay symbols (see `mechanics`); the model reads
//! their values, and each bearing's lane values, from its `Geometry`. Only the rhs and
//! the state Jacobian are generated (AVX2 and FMA, and the same code for AVX-512VL); on
//! other CPUs, and for the energy, the model runs the generic model's code, and it has no
//! parameter Jacobian.

use crate::emit::lanes::{self, LaneCode};
use crate::mechanics::{self, Options};
use crate::model::{Sizes, lane_code_methods};
use crate::plan::Template;
use crate::spec::{MAX_CABINETS, Spec};
use proc_macro2::TokenStream;
use quote::quote;

/// The any-N model of `spec`.
pub fn expand(spec: &Spec) -> (TokenStream, Sizes) {
    // the template does not depend on N: derive it with one cabinet
    let mut d = mechanics::derive(Options {
        cabinets: 1,
        ball_inertia: false,
    });
    let template = Template::any_n(&mut d);
    let code = lanes::generate_any_n(&d, &template);
    let sizes = Sizes {
        graph_nodes: d.g.node_count(),
        precomputed: template.plan.statics.len(),
        lane_group_lets: code.group_lets,
        ..Sizes::default()
    };
    (tokens(spec, &code), sizes)
}

/// The type, its constructor and lane code, and its `Model` implementation.
fn tokens(spec: &Spec, code: &LaneCode) -> TokenStream {
    let Spec {
        attrs, vis, name, ..
    } = spec;
    let doc = format!(
        "An RIS array of any N from 1 to {MAX_CABINETS}, its bearing template derived from the Lagrangian by `ris_model!` and run four bearings at a time in AVX2 lanes, in a loop over the bearings."
    );
    let (field, items) = (&code.field_type, &code.items);
    let constructor = constructor(name);
    let model_impl = model_impl(name);
    quote! {
        #(#attrs)*
        #[doc = #doc]
        #[derive(Clone, Debug)]
        #vis struct #name {
            geom: ::ris_core::__private::Geometry,
            kern: ::ris_core::__private::BowlKernel,
            bearings: usize,
            lanes: #field,
            simd: ::ris_core::__private::LaneCode,
            generic: ::ris_core::__private::GenericModel,
        }

        #[allow(clippy::all, clippy::pedantic, clippy::nursery, unused_parens, unused_variables)]
        impl #name {
            #constructor

            #items
        }

        #model_impl
    }
}

/// `new`, `lane_code` and `with_lane_code`.
fn constructor(name: &syn::Ident) -> TokenStream {
    let too_many = format!("{{}} takes N from 1 to {MAX_CABINETS}, the system has N = {{}}");
    let massive = format!(
        "{name} treats the balls as massless (Eq. 11); give them mass with a model compiled by ris_model! with cabinets = N and ball_inertia = true"
    );
    let lane_code = lane_code_methods(
        "Which code the rhs and the state Jacobian run on this CPU (`Portable`: the generic model's).",
    );
    quote! {
        /// The largest N the model takes.
        pub const MAX_CABINETS: usize = #MAX_CABINETS;

        /// The model of `sys`: N from 1 to [`Self::MAX_CABINETS`], massless balls.
        pub fn new(sys: &::ris_core::__private::System) -> ::ris_core::__private::Result<Self> {
            if sys.cabinets > Self::MAX_CABINETS {
                return Err(::ris_core::__private::Error::invalid(
                    "cabinets",
                    format!(#too_many, stringify!(#name), sys.cabinets),
                ));
            }
            if sys.balls.mass_kg > 0.0 {
                return Err(::ris_core::__private::Error::invalid("balls.mass_kg", #massive));
            }
            let geom = ::ris_core::__private::Geometry::new(sys)?;
            let generic = ::ris_core::__private::GenericModel::new(sys)?;
            let kern = geom.bowl.kernel();
            let lanes = Self::lanes(&geom);
            let simd = ::ris_core::__private::LaneCode::detect();
            Ok(Self { bearings: geom.bearings, geom, kern, lanes, simd, generic })
        }

        #lane_code
    }
}

/// `impl Model`: the lane code where the CPU has it, the generic model's code otherwise.
fn model_impl(name: &syn::Ident) -> TokenStream {
    quote! {
        impl ::ris_core::__private::Model for #name {
            fn name(&self) -> &'static str {
                "compiled-any"
            }
            fn geometry(&self) -> &::ris_core::__private::Geometry {
                &self.geom
            }
            fn n_states(&self) -> usize {
                6 + 2 * self.bearings
            }
            #[inline]
            #[allow(unsafe_code)]
            fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
                #[cfg(target_arch = "x86_64")]
                {
                    // SAFETY: the CPU has the callee's features (checked in `new`)
                    match self.simd {
                        ::ris_core::__private::LaneCode::Avx512 => return unsafe { self.rhs_avx512(x, ag, dx) },
                        ::ris_core::__private::LaneCode::Avx2 => return unsafe { self.rhs_avx2(x, ag, dx) },
                        ::ris_core::__private::LaneCode::Portable => {}
                    }
                }
                ::ris_core::__private::Model::rhs(&self.generic, x, ag, dx)
            }
            #[allow(unsafe_code)]
            fn jacobian(&self, x: &[f64], ag: [f64; 2], jac: &mut ::ris_core::__private::DMatrix<f64>) -> bool {
                #[cfg(target_arch = "x86_64")]
                {
                    let ns = 6 + 2 * self.bearings;
                    assert_eq!(jac.shape(), (ns, ns), "Jacobian must be n × n");
                    let js = jac.as_mut_slice();
                    // SAFETY: the CPU has the callee's features (checked in `new`)
                    match self.simd {
                        ::ris_core::__private::LaneCode::Avx512 => return { unsafe { self.jacobian_lanes_avx512(x, ag, js) }; true },
                        ::ris_core::__private::LaneCode::Avx2 => return { unsafe { self.jacobian_lanes(x, ag, js) }; true },
                        ::ris_core::__private::LaneCode::Portable => {}
                    }
                }
                ::ris_core::__private::Model::jacobian(&self.generic, x, ag, jac)
            }
        }
    }
}

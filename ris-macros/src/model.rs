//! The model: the type `ris_model!` generates, assembled from the scalar and lane code,
//! and the macro's pipeline from the parsed invocation to that type.

use crate::emit::{lanes, scalar};
use crate::mechanics::{self, Derived};
use crate::parameters;
use crate::plan::{Array, Template};
use crate::spec::{Cabinets, Spec};
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

/// Sizes of what was generated, for reports and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sizes {
    /// Nodes in the expression graph.
    pub graph_nodes: usize,
    /// `let` bindings in the right-hand side.
    pub rhs_lets: usize,
    /// `let` bindings in the state Jacobian.
    pub jacobian_lets: usize,
    /// Hoisted parameter-only values.
    pub precomputed: usize,
    /// Structurally nonzero entries of ∂f/∂x.
    pub jacobian_nonzeros: usize,
    /// `let` bindings in one group of four bearings of the AVX2 rhs and Jacobian.
    pub lane_group_lets: (usize, usize),
}

/// The macro's work: derive the equations (mechanics), plan the bearing template's and
/// the whole array's code (plan), write it (emit) and assemble the model type; for
/// `cabinets = any`, the any-N model of [`any_n`](crate::any_n).
pub fn expand(spec: &Spec) -> (TokenStream, Sizes) {
    match spec.cabinets {
        Cabinets::Fixed(n) => expand_fixed(spec, n),
        Cabinets::Any => crate::any_n::expand(spec),
    }
}

/// The model of one N, every bearing unrolled.
fn expand_fixed(spec: &Spec, cabinets: usize) -> (TokenStream, Sizes) {
    let mut d = mechanics::derive(mechanics::Options {
        cabinets,
        ball_inertia: spec.ball_inertia,
    });
    let ns = d.state.len();
    let template = Template::new(&mut d);
    let array = Array::new(&mut d);
    let lane_code = lanes::generate(&d, &template, ns);
    let scalar_code = scalar::generate(&d.g, &array, &d.sym.params, ns);
    let sizes = Sizes {
        graph_nodes: d.g.node_count(),
        rhs_lets: scalar_code.lets.0,
        jacobian_lets: scalar_code.lets.1,
        precomputed: array.plan.statics.len(),
        jacobian_nonzeros: scalar_code.sparsity.len(),
        lane_group_lets: lane_code.group_lets,
    };
    let model = Model {
        spec,
        d: &d,
        ns,
        npre: array.plan.statics.len(),
    };
    (model.tokens(&scalar_code, &lane_code), sizes)
}

/// What the model's items are written from.
struct Model<'a> {
    spec: &'a Spec,
    d: &'a Derived,
    /// States.
    ns: usize,
    /// Hoisted values.
    npre: usize,
}

impl Model<'_> {
    /// The type, its inherent items and its `Model` implementation.
    fn tokens(&self, scalar: &scalar::ScalarCode, lanes: &lanes::LaneCode) -> TokenStream {
        let ty = self.type_definition(&lanes.field_type);
        let constants = self.constants(&scalar.sparsity);
        let constructor = self.constructor(&scalar.precompute);
        let (dispatch, portable) = (self.rhs_dispatch(), self.rhs_portable(&scalar.rhs));
        let lane_items = &lanes.items;
        let jac_fns = self.jacobian_fns(&scalar.jacobian);
        let pj_fns = self.param_jacobian_fns(&scalar.param_jacobian);
        let energy = self.energy(&scalar.energy);
        let model_impl = self.model_impl();
        let name = &self.spec.name;
        quote! {
            #ty
            #[allow(clippy::all, clippy::pedantic, clippy::nursery, unused_parens, unused_variables)]
            impl #name {
                #constants
                #constructor
                #dispatch
                #portable
                #lane_items

                #jac_fns

                #pj_fns

                #energy
            }

            #model_impl
        }
    }

    /// The struct.
    fn type_definition(&self, lane_field: &TokenStream) -> TokenStream {
        let Spec {
            attrs, vis, name, ..
        } = self.spec;
        let (cabinets, n, ns) = (self.d.opts.cabinets, self.d.bearings(), self.ns);
        let doc = format!(
            "The RIS array with N = {cabinets} cabinets ({n} bearings, {ns} states){}, its equations of motion derived from the Lagrangian by `ris_model!`.",
            if self.spec.ball_inertia {
                " with ball mass and rotational inertia"
            } else {
                ""
            }
        );
        let (np, npre) = (self.d.sym.params.len(), self.npre);
        quote! {
            #(#attrs)*
            #[doc = #doc]
            #[derive(Clone, Debug)]
            #vis struct #name {
                geom: ::ris_core::__private::Geometry,
                kern: ::ris_core::__private::BowlKernel,
                params: [f64; #np],
                pre: [f64; #npre],
                lanes: #lane_field,
                simd: ::ris_core::__private::LaneCode,
            }
        }
    }

    /// The associated constants.
    fn constants(&self, sparsity: &[(u16, u16)]) -> TokenStream {
        let (g, ns) = (&self.d.g, self.ns);
        let (cabinets, ball_inertia) = (self.d.opts.cabinets, self.spec.ball_inertia);
        let np = self.d.sym.params.len();
        let param_names: Vec<String> = (self.d.sym.params.iter())
            .map(|p| g.symbols[g.sym_index(*p).unwrap() as usize].name.clone())
            .collect();
        let pj_names = parameters::jacobian_columns(self.d.bearings());
        let npj = pj_names.len();
        let nnz = sparsity.len();
        let sparsity_tokens = sparsity.iter().map(|(r, c)| quote!((#r, #c)));
        let graph_nodes = g.node_count();
        quote! {
            /// N, the number of cabinets this model is compiled for.
            pub const CABINETS: usize = #cabinets;
            /// Length of the state, 6 + 4(N + 1).
            pub const N_STATES: usize = #ns;
            /// Whether the balls have mass and rotational inertia.
            pub const BALL_INERTIA: bool = #ball_inertia;
            /// The run-time parameters, in the order of [`Self::params`].
            pub const PARAMETERS: [&'static str; #np] = [#(#param_names),*];
            /// The parameters of the columns of the parameter Jacobian.
            pub const PARAM_JACOBIAN_NAMES: [&'static str; #npj] = [#(#pj_names),*];
            /// Structurally nonzero entries (row, column) of ∂f/∂x.
            pub const JACOBIAN_SPARSITY: [(u16, u16); #nnz] = [#(#sparsity_tokens),*];
            /// Nodes in the expression graph the code was generated from.
            pub const EXPRESSION_NODES: usize = #graph_nodes;
        }
    }

    /// `new`, which fills `params` (in [`parameters`]' order) and computes the hoisted
    /// values and the lanes' statics; `params`; `precompute`.
    fn constructor(&self, precompute: &TokenStream) -> TokenStream {
        let (name, cabinets) = (&self.spec.name, self.d.opts.cabinets);
        let (n, np, npre) = (self.d.bearings(), self.d.sym.params.len(), self.npre);
        let platform_params = parameters::PLATFORM
            .iter()
            .enumerate()
            .map(|(k, (_, field))| {
                let (k, field) = (Literal::usize_unsuffixed(k), format_ident!("{field}"));
                quote!(params[#k] = geom.#field;)
            });
        let first_cabinet = Literal::usize_unsuffixed(parameters::PLATFORM.len());
        let first_damping = Literal::usize_unsuffixed(
            parameters::PLATFORM.len() + parameters::CABINET.len() * cabinets,
        );
        let ball_params = self.ball_params();
        quote! {
            /// The model of `sys`, which must have N = #cabinets.
            pub fn new(sys: &::ris_core::__private::System) -> ::ris_core::__private::Result<Self> {
                if sys.cabinets != #cabinets {
                    return Err(::ris_core::__private::Error::invalid(
                        "cabinets",
                        format!("{} is compiled for N = {}, the system has N = {}", stringify!(#name), #cabinets, sys.cabinets),
                    ));
                }
                let geom = ::ris_core::__private::Geometry::new(sys)?;
                let mut params = [0.0f64; #np];
                #(#platform_params)*
                for (j, (m, e)) in geom.cabinet_masses.iter().zip(&geom.eccentricities).enumerate() {
                    params[#first_cabinet + 3 * j..#first_cabinet + 3 * j + 3].copy_from_slice(&[*m, e[0], e[1]]);
                }
                params[#first_damping..#first_damping + #n].copy_from_slice(&geom.damping);
                #ball_params
                let kern = geom.bowl.kernel();
                let pre = Self::precompute(&params);
                let lanes = Self::lanes(&params);
                let simd = ::ris_core::__private::LaneCode::detect();
                Ok(Self { geom, kern, params, pre, lanes, simd })
            }

            /// The run-time parameter values (see [`Self::PARAMETERS`]).
            pub fn params(&self) -> &[f64; #np] {
                &self.params
            }

            fn precompute(params: &[f64; #np]) -> [f64; #npre] {
                let mut pre = [0.0f64; #npre];
                #precompute
                pre
            }
        }
    }

    /// With ball inertia, the ball's parameters after the damping; without, the check
    /// that the system's balls are massless.
    fn ball_params(&self) -> TokenStream {
        let (name, cabinets) = (&self.spec.name, self.d.opts.cabinets);
        let n = self.d.bearings();
        if self.spec.ball_inertia {
            let first = parameters::PLATFORM.len() + parameters::CABINET.len() * cabinets;
            let stores = parameters::BALL.iter().enumerate().map(|(k, (_, field))| {
                let k = Literal::usize_unsuffixed(first + k);
                let field = format_ident!("{field}");
                quote!(params[#k + #n] = sys.balls.#field;)
            });
            quote!(#(#stores)*)
        } else {
            let msg = format!(
                "the compiled model for N = {cabinets} ({name}) treats the balls as massless (Eq. 11); give them mass with a model compiled by ris_model! with ball_inertia = true"
            );
            quote! {
                if sys.balls.mass_kg > 0.0 {
                    return Err(::ris_core::__private::Error::invalid("balls.mass_kg", #msg));
                }
            }
        }
    }

    /// `rhs_fixed`, which runs the lane code where the CPU has it, and the lane code's
    /// choice.
    fn rhs_dispatch(&self) -> TokenStream {
        let ns = self.ns;
        let lane_code = lane_code_methods(
            "Which code [`Self::rhs_fixed`] and [`Self::jacobian_fixed`] run on this CPU.",
        );
        quote! {
            /// ẋ = f(x, ü_g) on fixed-size arrays.
            ///
            /// On x86-64 CPUs with AVX2 this evaluates the bearings four at a time in AVX2
            /// lanes (the bearing template, see [`Self::rhs_portable`] for the code used
            /// elsewhere); the two agree to rounding.
            #[inline]
            #[allow(unsafe_code)]
            pub fn rhs_fixed(&self, x: &[f64; #ns], ag: [f64; 2], dx: &mut [f64; #ns]) {
                #[cfg(target_arch = "x86_64")]
                {
                    // SAFETY: the CPU has the callee's features (checked in `new`)
                    match self.simd {
                        ::ris_core::__private::LaneCode::Avx512 => return unsafe { self.rhs_avx512(x, ag, dx) },
                        ::ris_core::__private::LaneCode::Avx2 => return unsafe { self.rhs_avx2(x, ag, dx) },
                        ::ris_core::__private::LaneCode::Portable => {}
                    }
                }
                self.rhs_portable(x, ag, dx);
            }

            #lane_code
        }
    }

    /// `rhs_portable`.
    fn rhs_portable(&self, rhs: &TokenStream) -> TokenStream {
        let ns = self.ns;
        quote! {
            /// [`Self::rhs_fixed`] for any CPU: every bearing unrolled, scalar.
            #[doc(hidden)]
            #[inline]
            pub fn rhs_portable(&self, x: &[f64; #ns], ag: [f64; 2], dx: &mut [f64; #ns]) {
                #rhs
            }
        }
    }

    /// `energy_fixed`.
    fn energy(&self, energy: &TokenStream) -> TokenStream {
        let ns = self.ns;
        quote! {
            /// [kinetic, potential] energy relative to the floor (J), from the derived T and V.
            pub fn energy_fixed(&self, x: &[f64; #ns]) -> [f64; 2] {
                #energy
            }
        }
    }

    /// `jacobian_fixed`, `jacobian_portable` (its `body`) and the lane code's dispatch.
    fn jacobian_fns(&self, body: &TokenStream) -> TokenStream {
        let ns = self.ns;
        dispatched(
            "jacobian",
            "∂f/∂x into a dense n × n matrix (entries outside [`Self::JACOBIAN_SPARSITY`] are zero).",
            (ns, ns),
            "Jacobian must be n × n",
            body.clone(),
            true,
        )
    }

    /// `param_jacobian_fixed`, `param_jacobian_portable` (its `body`) and its AVX2 copy.
    fn param_jacobian_fns(&self, body: &TokenStream) -> TokenStream {
        let npj = parameters::jacobian_columns(self.d.bearings()).len();
        dispatched(
            "param_jacobian",
            "∂f/∂p for p in [`Self::PARAM_JACOBIAN_NAMES`] (n × that many).",
            (self.ns, npj),
            "parameter Jacobian must be n × p",
            body.clone(),
            false,
        )
    }

    /// `impl Model`.
    fn model_impl(&self) -> TokenStream {
        let (name, ns) = (&self.spec.name, self.ns);
        let model_name = if self.spec.ball_inertia {
            "compiled-ball-inertia"
        } else {
            "compiled"
        };
        quote! {
            impl ::ris_core::__private::Model for #name {
                fn name(&self) -> &'static str {
                    #model_name
                }
                fn geometry(&self) -> &::ris_core::__private::Geometry {
                    &self.geom
                }
                fn n_states(&self) -> usize {
                    #ns
                }
                #[inline]
                fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
                    let x: &[f64; #ns] = x.try_into().expect("state length");
                    let dx: &mut [f64; #ns] = dx.try_into().expect("state length");
                    self.rhs_fixed(x, ag, dx);
                }
                fn jacobian(&self, x: &[f64], ag: [f64; 2], jac: &mut ::ris_core::__private::DMatrix<f64>) -> bool {
                    self.jacobian_fixed(x.try_into().expect("state length"), ag, jac);
                    true
                }
                fn param_jacobian(&self, x: &[f64], ag: [f64; 2], out: &mut ::ris_core::__private::DMatrix<f64>) -> bool {
                    self.param_jacobian_fixed(x.try_into().expect("state length"), ag, out);
                    true
                }
                fn param_names(&self) -> &'static [&'static str] {
                    &Self::PARAM_JACOBIAN_NAMES
                }
                fn energy(&self, x: &[f64]) -> ::ris_core::__private::Energy {
                    let [kinetic, potential] = self.energy_fixed(x.try_into().expect("state length"));
                    ::ris_core::__private::Energy { kinetic, potential }
                }
            }
        }
    }
}

/// `lane_code` (its doc `doc`) and `with_lane_code`: which code a generated model runs,
/// and the model running another (its `simd` field).
pub fn lane_code_methods(doc: &str) -> TokenStream {
    quote! {
        #[doc = #doc]
        pub fn lane_code(&self) -> ::ris_core::__private::LaneCode {
            self.simd
        }

        /// The model running `code` instead of the best this CPU has (for tests and
        /// benchmarks); `None` if the CPU lacks it.
        pub fn with_lane_code(mut self, code: ::ris_core::__private::LaneCode) -> Option<Self> {
            if code > ::ris_core::__private::LaneCode::detect() {
                return None;
            }
            self.simd = code;
            Some(self)
        }
    }
}

/// `{base}_fixed` (into an n × cols matrix), which runs `{base}_portable` (the column-major
/// `body`, writing `js` for the state Jacobian and `os` otherwise) or, where the CPU has
/// them, the lane code (with `lanes`) or else the same code compiled for AVX2: the same
/// bits in fewer instructions (the three-operand forms need no register copies), since
/// Rust never fuses multiply-adds.
fn dispatched(
    base: &str,
    doc: &str,
    (ns, cols): (usize, usize),
    shape_msg: &str,
    body: TokenStream,
    lanes: bool,
) -> TokenStream {
    let fixed = format_ident!("{base}_fixed");
    let avx2 = format_ident!("{base}_avx2");
    let portable = format_ident!("{base}_portable");
    let out = format_ident!("{}", if base == "jacobian" { "js" } else { "os" });
    let portable_doc = format!("[`Self::{fixed}`] for any CPU (column-major into `{out}`).");
    let lanes_fn = format_ident!("{base}_lanes");
    let lanes_avx512 = format_ident!("{base}_lanes_avx512");
    let (check, call, avx2_doc, avx2_fn) = if lanes {
        (
            quote!(self.simd != ::ris_core::__private::LaneCode::Portable),
            quote! {
                // SAFETY: the CPU has the callee's features (checked in `new`)
                match self.simd {
                    ::ris_core::__private::LaneCode::Avx512 => unsafe { self.#lanes_avx512(x, ag, #out) },
                    _ => unsafe { self.#lanes_fn(x, ag, #out) },
                }
            },
            "On x86-64 CPUs with AVX2 and FMA this runs the lane code, the bearings four at a \
             time in AVX2 lanes (equal to the portable code to rounding).",
            quote!(),
        )
    } else {
        (
            quote!(::std::arch::is_x86_feature_detected!("avx2")),
            quote! {
                // SAFETY: the CPU has AVX2, the one feature the callee is compiled with
                unsafe { self.#avx2(x, ag, #out) };
            },
            "On x86-64 CPUs with AVX2 this runs a copy of the same code compiled for AVX2 \
             (identical results: no fused multiply-adds, only the instruction encoding differs).",
            quote! {
                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx2")]
                fn #avx2(&self, x: &[f64; #ns], ag: [f64; 2], #out: &mut [f64; #ns * #cols]) {
                    self.#portable(x, ag, #out);
                }
            },
        )
    };
    quote! {
        #[doc = #doc]
        ///
        #[doc = #avx2_doc]
        #[allow(unsafe_code)]
        pub fn #fixed(&self, x: &[f64; #ns], ag: [f64; 2], m: &mut ::ris_core::__private::DMatrix<f64>) {
            assert_eq!(m.shape(), (#ns, #cols), #shape_msg);
            let #out: &mut [f64; #ns * #cols] = m.as_mut_slice().try_into().expect(#shape_msg);
            #[cfg(target_arch = "x86_64")]
            {
                if #check {
                    #call
                    return;
                }
            }
            self.#portable(x, ag, #out);
        }

        #avx2_fn

        #[doc = #portable_doc]
        #[doc(hidden)]
        #[inline(always)]
        pub fn #portable(&self, x: &[f64; #ns], ag: [f64; 2], #out: &mut [f64; #ns * #cols]) {
            #body
        }
    }
}

#[cfg(test)]
mod size_probe {
    #[test]
    fn print_sizes() {
        for n in [1, 2, 8] {
            let spec: crate::spec::Spec =
                syn::parse_str(&format!("struct A; cabinets = {n};")).unwrap();
            let t = std::time::Instant::now();
            let (ts, sizes) = super::expand(&spec);
            eprintln!(
                "N={n}: total {:?} {sizes:?} bytes {}",
                t.elapsed(),
                ts.to_string().len()
            );
        }
    }
}

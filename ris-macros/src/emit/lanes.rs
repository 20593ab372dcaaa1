//! The lane backend: the right-hand side and the state Jacobian with the bearing template
//! of [`Template`](crate::mechanics::Template) evaluated for four bearings at a time in
//! AVX2 lanes.
//!
//! The bearings go in groups of four (the last group of two when n = 2(N + 1) is not a
//! multiple of four), every group unrolled with its offsets fixed. A group's ball
//! coordinates are two unaligned loads, [x₁ y₁ x₂ y₂] and [x₃ y₃ x₄ y₄], de-interleaved by
//! `unpacklo`/`unpackhi` into [x₁ x₃ x₂ x₄] and [y₁ y₃ y₂ y₄]; so a group's lanes hold its
//! bearings in the order (1, 3, 2, 4), and the ball rates re-interleave with the same two
//! instructions into two stores. Every value the template's plan hoists (the lane symbols
//! ξ, W, c and what is built from them and the run-time parameters) is computed per
//! bearing when the model is built and stored lane by lane (`lanes`), so the lanes only do
//! state-dependent work. The platform's own terms are evaluated once, the lane sums
//! reduced, and the 3×3 system solved as in the scalar code. Products inside sums become
//! fused multiply-adds, and the bowl kernels (`BowlKernel::k_avx2`, `k_dk_avx2`) come
//! right after their arguments.
//!
//! The Jacobian: the template's derivatives by the platform's six states are summed over
//! the lanes (the platform's columns, solved one by one), its derivatives by the bearing's
//! own ball stay per lane (each lane is its own pair of columns, solved four at a time
//! with A⁻¹), and the ball rates' derivatives are stored lane by lane.
//!
//! Each function is emitted twice, for AVX2 with FMA and, identical, for CPUs with
//! AVX-512VL, whose 32 vector registers remove most of the spills (up to 10% faster on
//! this machine; no 512-bit instructions, the same bits). The scalar code stays the code
//! for CPUs without AVX2 and FMA; the lanes agree with it to rounding (the sums run in
//! another order, the multiply-adds are fused), tested in ris-core.

mod emitter;

use crate::emit::scalar::{Scalar, work_array};
use crate::emit::{factor_and_solve, jacobian_start, lit, platform_rows, solve_column, upper};
use crate::expr::{Graph, Id, Node};
use crate::mechanics::Derived;
use crate::plan::Template;
use emitter::Emitter;
use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};
use std::collections::HashMap;

/// Lanes per AVX register of f64.
const WIDTH: usize = 4;

/// What the lane code adds to a model.
pub struct LaneCode {
    /// `lanes: [[f64; 4]; K]`, the struct field's type.
    pub field_type: TokenStream,
    /// Associated functions computing the field from `params`, the AVX2 rhs method
    /// `rhs_avx2(&self, x, ag, dx)` and the AVX2 state Jacobian
    /// `jacobian_lanes(&self, x, ag, js)`, each with its AVX-512VL copy.
    pub items: TokenStream,
    /// `let` bindings in one group's code (rhs, Jacobian).
    pub group_lets: (usize, usize),
}

/// A group of bearings: each lane's bearing, `None` for padding.
type Group = [Option<usize>; WIDTH];

/// What the lane functions share: the template, its plan's groups, inputs and statics.
struct Lanes<'a> {
    g: &'a Graph,
    t: &'a Template,
    /// The bearing's ball symbols (bound to `rx`, `ry` in a group).
    ball: [Id; 2],
    groups: Vec<Group>,
    /// Inputs and how the lanes read them (broadcast).
    inputs: Vec<(Id, TokenStream)>,
    /// The accumulators of the summed entries, `acc{entry}`.
    accumulators: Vec<Ident>,
    ns: usize,
}

/// The lane code of a derived model with `ns` states, planned as `t`.
pub fn generate(d: &Derived, t: &Template, ns: usize) -> LaneCode {
    let n = d.bearings();
    let groups: Vec<Group> = (0..n.div_ceil(WIDTH))
        .map(|k| {
            let b = |j: usize| Some(WIDTH * k + j).filter(|i| *i < n);
            // lanes hold the group's bearings in the order (1, 3, 2, 4)
            [b(0), b(2), b(1), b(3)]
        })
        .collect();
    let g = &d.g;
    let th = d.state[2];
    let mut inputs: Vec<(Id, TokenStream)> = (0..6)
        .map(|k| (d.state[k], quote!(_mm256_set1_pd(x[#k]))))
        .collect();
    inputs.push((d.sym.ag[0], quote!(_mm256_set1_pd(ag[0]))));
    inputs.push((d.sym.ag[1], quote!(_mm256_set1_pd(ag[1]))));
    for (node, value) in [
        (Node::Sin(th), quote!(_mm256_set1_pd(sin_th))),
        (Node::Cos(th), quote!(_mm256_set1_pd(cos_th))),
    ] {
        if let Some(id) = g.find(&node) {
            inputs.push((id, value));
        }
    }
    let accumulators = t.sums.iter().map(|(k, _)| format_ident!("acc{}", k));
    let lanes = Lanes {
        g,
        t,
        ball: d.template.r,
        groups,
        inputs,
        accumulators: accumulators.collect(),
        ns,
    };
    let (rhs, rhs_lets) = lanes.rhs();
    let (jacobian, jacobian_lets) = lanes.jacobian();
    let construction = lanes.construction(d);
    let nsq = ns * ns;
    let rhs = twice(
        ("rhs_avx2", "rhs_avx512"),
        "ẋ with the bearings in AVX2 lanes, four at a time.",
        (ns, quote!(dx: &mut [f64; #ns])),
        &rhs,
    );
    let jacobian = twice(
        ("jacobian_lanes", "jacobian_lanes_avx512"),
        "∂f/∂x (column-major) with the bearings in AVX2 lanes, four at a time.",
        (ns, quote!(js: &mut [f64; #nsq])),
        &jacobian,
    );
    let slots = lanes.groups.len() * t.plan.statics.len();
    LaneCode {
        field_type: quote!([[f64; 4]; #slots]),
        items: quote! {
            #construction

            #rhs

            #jacobian
        },
        group_lets: (rhs_lets, jacobian_lets),
    }
}

/// A lane function twice: for AVX2 and FMA, and the same code where AVX-512VL gives it 32
/// vector registers instead of 16 (no 512-bit instructions: the same lanes, fewer spills).
fn twice(
    (name, name512): (&str, &str),
    doc: &str,
    (ns, out): (usize, TokenStream),
    body: &TokenStream,
) -> TokenStream {
    let (avx2, avx512) = (format_ident!("{name}"), format_ident!("{name512}"));
    let doc512 = format!("[`Self::{name}`] with AVX-512VL's 32 registers.");
    quote! {
        #[doc = #doc]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(unsafe_code, clippy::all)]
        fn #avx2(&self, x: &[f64; #ns], ag: [f64; 2], #out) {
            #body
        }

        #[doc = #doc512]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
        #[allow(unsafe_code, clippy::all)]
        fn #avx512(&self, x: &[f64; #ns], ag: [f64; 2], #out) {
            #body
        }
    }
}

impl Lanes<'_> {
    /// The construction of the `lanes` field: each bearing's lane symbols, then the
    /// statics per bearing, stored group by group and lane by lane.
    fn construction(&self, d: &Derived) -> TokenStream {
        let (n, np) = (d.bearings(), d.sym.params.len());
        let statics = &self.t.plan.statics;
        let nk = statics.len();
        let mut bound: HashMap<Id, TokenStream> = HashMap::new();
        for (k, p) in d.sym.params.iter().enumerate() {
            bound.insert(*p, quote!(params[#k]));
        }
        let s = Scalar::construction(self.g, bound.clone());
        let lane_roots: Vec<Id> = d.template.lane_values.iter().flatten().copied().collect();
        let (lane_lets, lane_slots) = s.construction_body(&lane_roots);
        let lane_work = work_array(&lane_slots);
        let lane_rows = d.template.lane_values.iter().map(|v| {
            let e = v.iter().map(|id| s.value(*id, &lane_slots));
            quote!([#(#e),*])
        });
        for (k, sym) in d.template.lane.iter().enumerate() {
            bound.insert(*sym, quote!(lane[#k]));
        }
        let s = Scalar::construction(self.g, bound);
        let (static_lets, static_slots) = s.construction_body(statics);
        let static_work = work_array(&static_slots);
        let static_values = statics.iter().map(|id| s.value(*id, &static_slots));
        let ng = self.groups.len();
        let slots = ng * nk;
        let group_bearings = self.groups.iter().map(|lanes| {
            let b = lanes.iter().map(|l| match l {
                Some(i) => quote!(#i),
                None => quote!(usize::MAX),
            });
            quote!([#(#b),*])
        });
        quote! {
            /// Each bearing's values of the template's lane symbols (ξ_x, ξ_y, W, c).
            fn lane_inputs(params: &[f64; #np]) -> [[f64; 4]; #n] {
                #lane_work
                #(#lane_lets)*
                [#(#lane_rows),*]
            }

            /// The parameter-only values the lane code reads, for one bearing.
            fn lane_statics(params: &[f64; #np], lane: [f64; 4]) -> [f64; #nk] {
                #static_work
                #(#static_lets)*
                [#(#static_values),*]
            }

            /// The statics of every group, lane by lane (padding lanes hold a zero bearing).
            fn lanes(params: &[f64; #np]) -> [[f64; 4]; #slots] {
                const GROUPS: [[usize; 4]; #ng] = [#(#group_bearings),*];
                let inputs = Self::lane_inputs(params);
                let mut out = [[0.0f64; 4]; #slots];
                for (group, bearings) in GROUPS.iter().enumerate() {
                    for (lane, b) in bearings.iter().enumerate() {
                        let input = if *b < #n { inputs[*b] } else { [0.0; 4] };
                        let values = Self::lane_statics(params, input);
                        for (k, v) in values.iter().enumerate() {
                            out[group * #nk + k][lane] = *v;
                        }
                    }
                }
                out
            }
        }
    }

    /// An emitter for group `gi` (`None`: the platform's terms, which read group 0's
    /// statics, every lane of it holding a bearing), and the loads of its statics; `fuse`
    /// computes k and dk/dρ together.
    fn emitter(&self, gi: Option<usize>, fuse: bool) -> (Emitter<'_>, Vec<TokenStream>) {
        let mut em = Emitter::new(self.g, &self.t.plan, fuse);
        for (id, v) in &self.inputs {
            em.bind(*id, v.clone());
        }
        if gi.is_some() {
            em.bind(self.ball[0], quote!(rx));
            em.bind(self.ball[1], quote!(ry));
        }
        let statics = &self.t.plan.statics;
        let group = gi.unwrap_or(0);
        let loads = statics
            .iter()
            .enumerate()
            .map(|(k, id)| {
                let slot = group * statics.len() + k;
                let name = format_ident!("s{}", k);
                em.bind(*id, quote!(#name));
                quote!(let #name = load(&lanes[#slot]);)
            })
            .collect();
        (em, loads)
    }

    /// Whether group `gi` has a bearing in every lane.
    fn full(&self, gi: usize) -> bool {
        self.groups[gi].iter().all(Option::is_some)
    }

    /// The loads of group `gi`'s balls into `rx`, `ry`.
    fn ball_loads(&self, gi: usize) -> TokenStream {
        let at = 6 + 2 * WIDTH * gi;
        let hi = if self.full(gi) {
            let at = at + WIDTH;
            quote!(load(&x[#at..#at + 4]))
        } else {
            quote!(_mm256_setzero_pd())
        };
        quote! {
            let lo = load(&x[#at..#at + 4]);
            let hi = #hi;
            let rx = _mm256_unpacklo_pd(lo, hi);
            let ry = _mm256_unpackhi_pd(lo, hi);
        }
    }

    /// The mask of a half group's valid lanes, if there is a half group.
    fn mask(&self) -> TokenStream {
        if self.groups.iter().any(|l| l.iter().any(Option::is_none)) {
            quote!(let pair_mask = _mm256_castsi256_pd(_mm256_setr_epi64x(-1, 0, -1, 0));)
        } else {
            quote!()
        }
    }

    /// A and b: the platform's terms (`values`, as `f64`) plus the lane sums.
    fn totals(&self, values: &[TokenStream]) -> Vec<TokenStream> {
        (0..9)
            .map(|k| {
                let p = &values[k];
                match self.t.sums.iter().position(|(j, _)| *j == k) {
                    Some(i) => {
                        let acc = &self.accumulators[i];
                        quote!(#p + hsum(#acc))
                    }
                    None => p.clone(),
                }
            })
            .collect()
    }

    /// The platform's terms, evaluated once: their loads, statements, and A p̈ = b solved.
    fn platform(&self, fuse: bool, roots: &[Id]) -> (TokenStream, Emitter<'_>) {
        let (mut em, loads) = self.emitter(None, fuse);
        em.emit(roots);
        let values: Vec<TokenStream> = self.t.platform.iter().map(|id| lane0(&em, *id)).collect();
        let solve = factor_and_solve(&self.totals(&values));
        let stmts = &em.stmts;
        let code = quote! {
            #(#loads)*
            #(#stmts)*
            #solve
        };
        (code, em)
    }

    /// `rhs_avx2`'s body, and the most statements of a group.
    fn rhs(&self) -> (TokenStream, usize) {
        let blocks: Vec<(TokenStream, usize)> = (0..self.groups.len())
            .map(|gi| self.rhs_group(gi))
            .collect();
        let lets = blocks.iter().map(|(_, n)| *n).max().unwrap_or(0);
        let blocks = blocks.into_iter().map(|(b, _)| b);
        let (helpers, mask, zeroed) = (helpers(), self.mask(), self.accumulators.iter());
        let (platform, _) = self.platform(false, &self.t.platform);
        let platform_rows = platform_rows();
        let body = quote! {
            #helpers
            #mask
            #(let mut #zeroed = _mm256_setzero_pd();)*
            #(#blocks)*
            #platform
            #platform_rows
        };
        (body, lets)
    }

    /// Group `gi` of the rhs: its sums accumulated, its ball rates stored.
    fn rhs_group(&self, gi: usize) -> (TokenStream, usize) {
        let full = self.full(gi);
        let at = 6 + 2 * WIDTH * gi;
        let (mut em, loads) = self.emitter(Some(gi), false);
        em.emit(&self.t.rhs_roots());
        let adds = (self.t.sums.iter().zip(&self.accumulators))
            .map(|((_, id), acc)| accumulate(&em, acc, *id, full));
        let (rate_x, rate_y) = (em.get(self.t.rates[0]), em.get(self.t.rates[1]));
        let hi_store = if full {
            let at = at + WIDTH;
            quote!(store(&mut dx[#at..#at + 4], _mm256_unpackhi_pd(rate_x, rate_y));)
        } else {
            quote!()
        };
        let (stmts, balls) = (&em.stmts, self.ball_loads(gi));
        let block = quote! {
            {
                #balls
                #(#loads)*
                #(#stmts)*
                #(#adds)*
                let (rate_x, rate_y) = (#rate_x, #rate_y);
                store(&mut dx[#at..#at + 4], _mm256_unpacklo_pd(rate_x, rate_y));
                #hi_store
            }
        };
        (block, em.stmts.len())
    }

    /// The accumulators of the summed entries' derivatives by the platform's state:
    /// `dacc{entry}_{j}` for entry `si` of the sums and state `j`, `None` where zero.
    fn derivative_accumulators(&self) -> Vec<Vec<Option<Ident>>> {
        (self.t.sums.iter().enumerate())
            .map(|(si, (e, _))| {
                (0..6)
                    .map(|j| {
                        let nonzero = !self.g.is_zero(self.t.d_sums[si][j]);
                        nonzero.then(|| format_ident!("dacc{}_{}", e, j))
                    })
                    .collect()
            })
            .collect()
    }

    /// `jacobian_lanes`'s body, and the most statements of a group: per group, A and b,
    /// their derivatives by the platform's state summed over the lanes, by the own ball
    /// kept per lane, and the rates' derivatives stored; then the platform's columns, and
    /// the balls' columns four at a time with A⁻¹.
    fn jacobian(&self) -> (TokenStream, usize) {
        let d_acc = self.derivative_accumulators();
        let d_zeroed = d_acc.iter().flatten().flatten();
        let blocks: Vec<(TokenStream, usize)> = (0..self.groups.len())
            .map(|gi| self.jacobian_group(gi, &d_acc))
            .collect();
        let lets = blocks.iter().map(|(_, n)| *n).max().unwrap_or(0);
        let blocks = blocks.into_iter().map(|(b, _)| b);
        let (platform, em) = self.platform(true, &self.t.platform_jacobian_roots());
        let platform_cols = self.platform_columns(&em, &d_acc);
        let ball_cols = (0..self.groups.len()).flat_map(|gi| (0..2).map(move |c| (gi, c)));
        let ball_cols = ball_cols.map(|(gi, c)| self.ball_column(gi, c));
        let own_len = (self.groups.len() * self.t.sums.len() * 2).max(1);
        let (helpers, mask, zeroed) = (helpers(), self.mask(), self.accumulators.iter());
        let jac_start = jacobian_start(self.ns);
        let body = quote! {
            #helpers
            #mask
            #jac_start
            let mut tmp = [0.0f64; 4];
            let mut own = [_mm256_setzero_pd(); #own_len];
            #(let mut #zeroed = _mm256_setzero_pd();)*
            #(let mut #d_zeroed = _mm256_setzero_pd();)*
            #(#blocks)*
            #platform
            #(#platform_cols)*
            let unit = [lu.solve([1.0, 0.0, 0.0]), lu.solve([0.0, 1.0, 0.0]), lu.solve([0.0, 0.0, 1.0])];
            let (inv00, inv01, inv02) = (_mm256_set1_pd(unit[0][0]), _mm256_set1_pd(unit[0][1]), _mm256_set1_pd(unit[0][2]));
            let (inv11, inv12, inv22) = (_mm256_set1_pd(unit[1][1]), _mm256_set1_pd(unit[1][2]), _mm256_set1_pd(unit[2][2]));
            let (pdd0, pdd1, pdd2) = (_mm256_set1_pd(acc[0]), _mm256_set1_pd(acc[1]), _mm256_set1_pd(acc[2]));
            #(#ball_cols)*
        };
        (body, lets)
    }

    /// Group `gi` of the state Jacobian.
    fn jacobian_group(&self, gi: usize, d_acc: &[Vec<Option<Ident>>]) -> (TokenStream, usize) {
        let (t, full) = (self.t, self.full(gi));
        let (mut em, loads) = self.emitter(Some(gi), true);
        em.emit(&t.jacobian_roots());
        let mut tail = Vec::new();
        for (si, ((_, id), acc)) in t.sums.iter().zip(&self.accumulators).enumerate() {
            tail.push(accumulate(&em, acc, *id, full));
            for j in 0..6 {
                if let Some(a) = &d_acc[si][j] {
                    tail.push(accumulate(&em, a, t.d_sums[si][j], full));
                }
            }
            for c in 0..2 {
                let v = em.get(t.d_sums[si][6 + c]);
                let slot = (gi * t.sums.len() + si) * 2 + c;
                tail.push(quote!(own[#slot] = #v;));
            }
        }
        tail.extend(self.rate_derivatives(&em, gi));
        let (stmts, balls) = (&em.stmts, self.ball_loads(gi));
        let block = quote! {
            {
                #balls
                #(#loads)*
                #(#stmts)*
                #(#tail)*
            }
        };
        (block, em.stmts.len())
    }

    /// Group `gi`'s ball rates' derivatives, lane by lane into their rows.
    fn rate_derivatives(&self, em: &Emitter, gi: usize) -> Vec<TokenStream> {
        let (g, ns) = (self.g, self.ns);
        let mut out = Vec::new();
        for (c, row) in self.t.d_rates.iter().enumerate() {
            for (v, id) in row.iter().enumerate() {
                if g.is_zero(*id) {
                    continue;
                }
                let lanes = self.groups[gi].iter().enumerate();
                let writes: Vec<TokenStream> = lanes
                    .filter_map(|(l, b)| b.map(|b| (l, b)))
                    .map(|(l, b)| {
                        let r = 6 + 2 * b + c;
                        let col = if v < 6 { v } else { 6 + 2 * b + (v - 6) };
                        let at = r + col * ns;
                        match g.as_const(*id) {
                            Some(k) => {
                                let k = lit(k);
                                quote!(js[#at] = #k;)
                            }
                            None => quote!(js[#at] = tmp[#l];),
                        }
                    })
                    .collect();
                if g.as_const(*id).is_none() {
                    let val = em.get(*id);
                    out.push(quote!(store(&mut tmp, #val);));
                }
                out.extend(writes);
            }
        }
        out
    }

    /// The platform's columns: A⁻¹ (∂b/∂x_j − ∂A/∂x_j p̈), the platform's terms (`em`)
    /// plus the lane sums.
    fn platform_columns(&self, em: &Emitter, d_acc: &[Vec<Option<Ident>>]) -> Vec<TokenStream> {
        let t = self.t;
        let d_total = |e: usize, j: usize| -> Option<TokenStream> {
            let mut parts = Vec::new();
            if !self.g.is_zero(t.d_platform[e][j]) {
                parts.push(lane0(em, t.d_platform[e][j]));
            }
            if let Some(si) = t.sums.iter().position(|(k, _)| *k == e)
                && let Some(a) = &d_acc[si][j]
            {
                parts.push(quote!(hsum(#a)));
            }
            (!parts.is_empty()).then(|| quote!(#(#parts)+*))
        };
        let js = format_ident!("js");
        (0..6)
            .map(|j| solve_column(|k| d_total(6 + k, j), |e| d_total(e, j), &js, j * self.ns))
            .collect()
    }

    /// Ball coordinate `c` of group `gi`'s columns: A⁻¹ (∂b/∂r_i − ∂A/∂r_i p̈), each lane
    /// its own column.
    fn ball_column(&self, gi: usize, c: usize) -> TokenStream {
        let t = self.t;
        let own = |e: usize| -> Option<TokenStream> {
            t.sums.iter().position(|(k, _)| *k == e).and_then(|si| {
                (!self.g.is_zero(t.d_sums[si][6 + c])).then(|| {
                    let slot = (gi * t.sums.len() + si) * 2 + c;
                    quote!(own[#slot])
                })
            })
        };
        let v: Vec<TokenStream> = (0..3)
            .map(|k| {
                let mut e = own(6 + k).unwrap_or_else(|| quote!(_mm256_setzero_pd()));
                for l in 0..3 {
                    if let Some(a) = own(upper(k, l)) {
                        let p = format_ident!("pdd{}", l);
                        e = quote!(_mm256_sub_pd(#e, _mm256_mul_pd(#a, #p)));
                    }
                }
                e
            })
            .collect();
        let (v0, v1, v2) = (&v[0], &v[1], &v[2]);
        let ns = self.ns;
        let writes = (self.groups[gi].iter().enumerate())
            .filter_map(|(l, b)| b.map(|b| (l, b)))
            .flat_map(|(l, b)| {
                let col = 6 + 2 * b + c;
                (0..3).map(move |r| {
                    let at = 3 + r + col * ns;
                    let name = format_ident!("col{}", r);
                    quote!(js[#at] = #name[#l];)
                })
            });
        quote! {
            {
                let (v0, v1, v2) = (#v0, #v1, #v2);
                let (mut col0, mut col1, mut col2) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
                store(&mut col0, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv00, v0), _mm256_mul_pd(inv01, v1)), _mm256_mul_pd(inv02, v2)));
                store(&mut col1, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv01, v0), _mm256_mul_pd(inv11, v1)), _mm256_mul_pd(inv12, v2)));
                store(&mut col2, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv02, v0), _mm256_mul_pd(inv12, v1)), _mm256_mul_pd(inv22, v2)));
                #(#writes)*
            }
        }
    }
}

/// `acc = acc ± v` (a negated value subtracted), masked to the valid lanes of a half group.
fn accumulate(em: &Emitter, acc: &Ident, id: Id, full: bool) -> TokenStream {
    let (v, op) = match em.negated(id) {
        Some(v) => (v, quote!(_mm256_sub_pd)),
        None => (em.get(id), quote!(_mm256_add_pd)),
    };
    if full {
        quote!(#acc = #op(#acc, #v);)
    } else {
        // the padding lanes' values are masked out, whatever they are
        quote!(#acc = #op(#acc, _mm256_and_pd(#v, pair_mask));)
    }
}

/// Lane 0 of a value, as `f64`.
fn lane0(em: &Emitter, id: Id) -> TokenStream {
    let v = em.get(id);
    quote!(_mm256_cvtsd_f64(#v))
}

/// The lane functions' helpers (loads, stores and the horizontal sum) and inputs.
fn helpers() -> TokenStream {
    quote! {
        use ::core::arch::x86_64::*;
        #[target_feature(enable = "avx2")]
        #[inline]
        fn load(v: &[f64]) -> __m256d {
            assert!(v.len() >= 4);
            // SAFETY: four f64 in bounds, checked above (the check folds away)
            unsafe { _mm256_loadu_pd(v.as_ptr()) }
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        fn store(v: &mut [f64], a: __m256d) {
            assert!(v.len() >= 4);
            // SAFETY: four f64 in bounds, checked above (the check folds away)
            unsafe { _mm256_storeu_pd(v.as_mut_ptr(), a) }
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        fn hsum(a: __m256d) -> f64 {
            let s = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
            _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
        }
        let kern = &self.kern;
        let lanes = &self.lanes;
        let (sin_th, cos_th) = x[2].sin_cos();
    }
}

#[cfg(test)]
mod tests {
    use crate::mechanics::{Options, derive};
    use crate::plan::Template;

    fn code(cabinets: usize, ball_inertia: bool) -> (String, super::LaneCode) {
        let mut d = derive(Options {
            cabinets,
            ball_inertia,
        });
        let ns = d.state.len();
        let template = Template::new(&mut d);
        let code = super::generate(&d, &template, ns);
        (code.items.to_string(), code)
    }

    /// The part of the emitted code between two function names.
    fn between<'a>(text: &'a str, from: &str, to: &str) -> &'a str {
        let i = text.find(from).expect("from");
        let j = text[i..].find(to).map_or(text.len(), |j| i + j);
        &text[i..j]
    }

    #[test]
    fn one_kernel_per_contact_and_group_and_no_trigonometry_in_the_lanes() {
        // N = 1: 4 bearings, one full group; N = 2: 6, a full and a half group
        for (n, groups, half) in [(1, 1, false), (2, 2, true), (8, 5, true)] {
            let (text, lanes) = code(n, false);
            let rhs = between(&text, "fn rhs_avx2", "fn rhs_avx512");
            assert_eq!(rhs.matches("k_avx2").count(), 2 * groups, "N = {n}");
            assert_eq!(rhs.contains("pair_mask"), half, "N = {n}");
            // sin θ and cos θ are computed once, outside the lanes
            assert_eq!(rhs.matches("sin_cos").count(), 1, "N = {n}");
            assert!(!rhs.contains(". sin ()") && !rhs.contains(". cos ()"));
            let jac = between(&text, "fn jacobian_lanes", "fn jacobian_lanes_avx512");
            assert_eq!(jac.matches("k_dk_avx2").count(), 2 * groups, "N = {n}");
            // the two copies are the same code
            let other = between(&text, "fn rhs_avx512", "fn jacobian_lanes");
            let body = |t: &str| {
                let t = &t[t.find('{').unwrap()..];
                t[..t.find("# [doc").unwrap_or(t.len())].to_string()
            };
            assert_eq!(body(rhs), body(other));
            assert!(lanes.group_lets.0 > 0 && lanes.group_lets.1 > lanes.group_lets.0);
        }
    }

    #[test]
    fn massless_balls_sum_only_the_forcing_and_massive_ones_the_mass_matrix_too() {
        let (plain, _) = code(1, false);
        let rhs = between(&plain, "fn rhs_avx2", "fn rhs_avx512");
        // accumulators acc6..acc8: b only
        assert!(rhs.contains("acc6") && !rhs.contains("acc0"));
        let (balls, _) = code(1, true);
        let rhs = between(&balls, "fn rhs_avx2", "fn rhs_avx512");
        assert!(rhs.contains("acc0") && rhs.contains("acc5") && rhs.contains("acc8"));
    }
}

//! The lane backend: the right-hand side and the state Jacobian with the bearing template
//! of [`Template`](crate::mechanics::Template) evaluated for four bearings at a time in
//! AVX2 lanes.
//!
//! The bearings go in groups of four (the last group of two when n = 2(N + 1) is not a
//! multiple of four), every group unrolled with its offsets fixed ([`generate`]), or, for
//! the any-N model, one group's code in a loop over the groups with its offsets computed
//! at run time ([`generate_any_n`]; the first and the half group and the platform's terms
//! as straight-line code before the loop). A group's ball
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
use crate::emit::{
    Offset, factor_and_solve, jacobian_start, lit, platform_rows, solve_column, upper,
};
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
    /// The unrolled code's groups; none for the any-N code.
    groups: Vec<Group>,
    /// Inputs and how the lanes read them (broadcast).
    inputs: Vec<(Id, TokenStream)>,
    /// The accumulators of the summed entries, `acc{entry}`.
    accumulators: Vec<Ident>,
    /// The number of states (the unrolled code's; the any-N code reads `ns`).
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
    let lanes = Lanes::new(d, t, groups, ns);
    let (rhs, rhs_lets) = lanes.rhs();
    let (jacobian, jacobian_lets) = lanes.jacobian();
    let construction = lanes.construction(d);
    let nsq = ns * ns;
    let rhs = twice(
        ("rhs_avx2", "rhs_avx512"),
        "ẋ with the bearings in AVX2 lanes, four at a time.",
        (quote!(&[f64; #ns]), quote!(dx: &mut [f64; #ns])),
        &rhs,
    );
    let jacobian = twice(
        ("jacobian_lanes", "jacobian_lanes_avx512"),
        "∂f/∂x (column-major) with the bearings in AVX2 lanes, four at a time.",
        (quote!(&[f64; #ns]), quote!(js: &mut [f64; #nsq])),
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

/// The most groups of four bearings the any-N code takes: those of
/// [`MAX_CABINETS`](crate::spec::MAX_CABINETS) cabinets.
pub const MAX_GROUPS: usize = (2 * (crate::spec::MAX_CABINETS + 1)).div_ceil(WIDTH);

/// The any-N lane code of `t` planned by [`Template::any_n`]: one group's code in a loop
/// over the groups, its offsets computed at run time (the model's `bearings` field), and
/// the half group's after it. `lanes: Vec<[f64; 4]>`, built by `lanes(&geom)`.
pub fn generate_any_n(d: &Derived, t: &Template) -> LaneCode {
    let lanes = Lanes::new(d, t, Vec::new(), 0);
    let (rhs, rhs_lets) = lanes.rhs();
    let (jacobian, jacobian_lets) = lanes.jacobian();
    let construction = lanes.construction_any_n(d);
    let rhs = twice(
        ("rhs_avx2", "rhs_avx512"),
        "ẋ with the bearings in AVX2 lanes, four at a time, in a loop over the groups.",
        (quote!(&[f64]), quote!(dx: &mut [f64])),
        &rhs,
    );
    let jacobian = twice(
        ("jacobian_lanes", "jacobian_lanes_avx512"),
        "∂f/∂x (column-major) with the bearings in AVX2 lanes, four at a time, in a loop over the groups.",
        (quote!(&[f64]), quote!(js: &mut [f64])),
        &jacobian,
    );
    LaneCode {
        field_type: quote!(Vec<[f64; 4]>),
        items: quote! {
            #construction

            #rhs

            #jacobian
        },
        group_lets: (rhs_lets, jacobian_lets),
    }
}

impl<'a> Lanes<'a> {
    /// The lane functions' shared parts for the unrolled `groups` (none: the any-N code).
    fn new(d: &'a Derived, t: &'a Template, groups: Vec<Group>, ns: usize) -> Self {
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
        Lanes {
            g,
            t,
            ball: d.template.r,
            groups,
            inputs,
            accumulators: accumulators.collect(),
            ns,
        }
    }
}

/// A lane function twice: for AVX2 and FMA, and the same code where AVX-512VL gives it 32
/// vector registers instead of 16 (no 512-bit instructions: the same lanes, fewer spills).
fn twice(
    (name, name512): (&str, &str),
    doc: &str,
    (x, out): (TokenStream, TokenStream),
    body: &TokenStream,
) -> TokenStream {
    let (avx2, avx512) = (format_ident!("{name}"), format_ident!("{name512}"));
    let doc512 = format!("[`Self::{name}`] with AVX-512VL's 32 registers.");
    quote! {
        #[doc = #doc]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(unsafe_code, clippy::all)]
        fn #avx2(&self, x: #x, ag: [f64; 2], #out) {
            #body
        }

        #[doc = #doc512]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
        #[allow(unsafe_code, clippy::all)]
        fn #avx512(&self, x: #x, ag: [f64; 2], #out) {
            #body
        }
    }
}

/// Where a group's code sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Place {
    /// Group `gi` of the unrolled code, its offsets fixed.
    Unrolled(usize),
    /// The body of the any-N code's loop over groups: its balls at `off` past the first
    /// ball's coordinates, its `own` slots from `og`, its statics in the group's own
    /// `lanes`; every lane a bearing (`full`), or only lanes 0 and 2 (the last group when
    /// n is not a multiple of four).
    Looped { full: bool },
}

/// A row or a column of the state: a fixed one, or a ball's (`6 + 2j + c` for the
/// group's bearing j), offset by the group's place.
#[derive(Clone, Copy, Debug)]
enum Coord {
    Fixed(usize),
    Ball(usize),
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

    /// The any-N code's construction of its `lanes`: the statics of every bearing from
    /// its lane values and the platform's values (g, l_x, l_y, M, S_x, S_y, I_O, which
    /// are all the template reads), stored group by group and lane by lane.
    fn construction_any_n(&self, d: &Derived) -> TokenStream {
        let statics = &self.t.plan.statics;
        let nk = statics.len();
        let mut bound: HashMap<Id, TokenStream> = HashMap::new();
        let platform: Vec<Id> = d.sym.params[..3]
            .iter()
            .chain(&d.template.inertia)
            .copied()
            .collect();
        for (k, p) in platform.iter().enumerate() {
            bound.insert(*p, quote!(platform[#k]));
        }
        for (k, sym) in d.template.lane.iter().enumerate() {
            bound.insert(*sym, quote!(lane[#k]));
        }
        for id in statics {
            for sym in self.g.free_symbols(*id) {
                let node = self.g.find(&Node::Sym(sym)).expect("a symbol in the graph");
                assert!(
                    bound.contains_key(&node),
                    "the any-N template reads `{}`, which is not one of the platform's values",
                    self.g.symbols[sym as usize].name
                );
            }
        }
        let np = platform.len();
        let s = Scalar::construction(self.g, bound);
        let (static_lets, static_slots) = s.construction_body(statics);
        let static_work = work_array(&static_slots);
        let static_values = statics.iter().map(|id| s.value(*id, &static_slots));
        quote! {
            /// The parameter-only values the lane code reads, for one bearing of lane
            /// values `lane` (ξ_x, ξ_y, W, c), from the platform's `platform`.
            fn lane_statics(platform: &[f64; #np], lane: [f64; 4]) -> [f64; #nk] {
                #static_work
                #(#static_lets)*
                [#(#static_values),*]
            }

            /// The statics of every group of four bearings, lane by lane (lanes hold the
            /// group's bearings in the order 1, 3, 2, 4; padding lanes a zero bearing).
            fn lanes(geom: &::ris_core::__private::Geometry) -> Vec<[f64; 4]> {
                let [mass, sx, sy, inertia] = geom.mass_moments();
                let platform = [geom.gravity, geom.plank_spacing, geom.bearing_spacing, mass, sx, sy, inertia];
                let n = geom.bearings;
                let mut out = vec![[0.0f64; 4]; n.div_ceil(4) * #nk];
                for group in 0..n.div_ceil(4) {
                    for (lane, j) in [0usize, 2, 1, 3].into_iter().enumerate() {
                        let b = 4 * group + j;
                        let input = if b < n {
                            let xi = geom.xi[b];
                            [xi[0], xi[1], geom.bearing_mass[b] * geom.gravity, geom.damping[b]]
                        } else {
                            [0.0; 4]
                        };
                        let values = Self::lane_statics(&platform, input);
                        for (k, v) in values.iter().enumerate() {
                            out[group * #nk + k][lane] = *v;
                        }
                    }
                }
                out
            }
        }
    }

    /// An emitter for a group at `place` (`None`: the platform's terms, which read the
    /// first group's statics, every lane of it holding a bearing), and the loads of its
    /// statics; `fuse` computes k and dk/dρ together.
    fn emitter(&self, place: Option<Place>, fuse: bool) -> (Emitter<'_>, Vec<TokenStream>) {
        let mut em = Emitter::new(self.g, &self.t.plan, fuse);
        for (id, v) in &self.inputs {
            em.bind(*id, v.clone());
        }
        if place.is_some() {
            em.bind(self.ball[0], quote!(rx));
            em.bind(self.ball[1], quote!(ry));
        }
        let statics = &self.t.plan.statics;
        let first = match place {
            Some(Place::Unrolled(gi)) => gi * statics.len(),
            _ => 0,
        };
        let loads = statics
            .iter()
            .enumerate()
            .map(|(k, id)| {
                let slot = first + k;
                let name = format_ident!("s{}", k);
                em.bind(*id, quote!(#name));
                quote!(let #name = load(&lanes[#slot]);)
            })
            .collect();
        (em, loads)
    }

    /// Whether the group at `place` has a bearing in every lane.
    fn full(&self, place: Place) -> bool {
        match place {
            Place::Unrolled(gi) => self.groups[gi].iter().all(Option::is_some),
            Place::Looped { full } => full,
        }
    }

    /// The group's lanes that hold a bearing, each with its bearing's place j in the
    /// group (the bearing 4 gi + j).
    fn bearing_lanes(&self, place: Place) -> Vec<(usize, usize)> {
        match place {
            Place::Unrolled(gi) => (self.groups[gi].iter().enumerate())
                .filter_map(|(l, b)| b.map(|b| (l, b - WIDTH * gi)))
                .collect(),
            Place::Looped { full } => ([0, 2, 1, 3].into_iter().enumerate())
                .filter(|(_, j)| full || *j < 2)
                .collect(),
        }
    }

    /// The index of ball coordinate `base` (6 for the group's first) of the group.
    fn at(&self, place: Place, base: usize) -> TokenStream {
        match place {
            Place::Unrolled(gi) => {
                let i = base + 2 * WIDTH * gi;
                quote!(#i)
            }
            Place::Looped { .. } => quote!((#base + off)),
        }
    }

    /// The four values of `x` from the group's ball coordinate `base`.
    fn load_x(&self, place: Place, base: usize) -> TokenStream {
        let at = self.at(place, base);
        match place {
            Place::Unrolled(_) => quote!(load(&x[#at..#at + 4])),
            // SAFETY: the group's coordinates are in x (its length checked at the start)
            Place::Looped { .. } => quote!(unsafe { load_at(x, #at) }),
        }
    }

    /// `v` stored to four values of `dx` from the group's ball coordinate `base`.
    fn store_dx(&self, place: Place, base: usize, v: TokenStream) -> TokenStream {
        let at = self.at(place, base);
        match place {
            Place::Unrolled(_) => quote!(store(&mut dx[#at..#at + 4], #v);),
            // SAFETY: the group's coordinates are in dx (its length checked at the start)
            Place::Looped { .. } => quote!(unsafe { store_at(dx, #at, #v) };),
        }
    }

    /// `js[at] = v`.
    fn put_js(&self, place: Place, at: TokenStream, v: TokenStream) -> TokenStream {
        match place {
            Place::Unrolled(_) => quote!(js[#at] = #v;),
            // SAFETY: rows and columns of the state, in js (its length checked at the start)
            Place::Looped { .. } => quote!(unsafe { put(js, #at, #v) };),
        }
    }

    /// The index of (row, col) in the column-major state Jacobian `js`.
    fn js_at(&self, place: Place, row: Coord, col: Coord) -> TokenStream {
        match place {
            Place::Unrolled(gi) => {
                let v = |c: Coord| match c {
                    Coord::Fixed(k) => k,
                    Coord::Ball(k) => k + 2 * WIDTH * gi,
                };
                let at = v(row) + v(col) * self.ns;
                quote!(#at)
            }
            Place::Looped { .. } => {
                let v = |c: Coord| match c {
                    Coord::Fixed(k) => quote!(#k),
                    Coord::Ball(k) => quote!((#k + off)),
                };
                let (r, c) = (v(row), v(col));
                quote!(#r + #c * ns)
            }
        }
    }

    /// Slot `within` of the group's `own` values (six per group with massless balls),
    /// written with `v`.
    fn own_write(&self, place: Place, within: usize, v: TokenStream) -> TokenStream {
        match place {
            Place::Unrolled(gi) => {
                let slot = gi * self.own_per_group() + within;
                quote!(own[#slot] = #v;)
            }
            // SAFETY: og + within < MAX_GROUPS * own_per_group, as gi < MAX_GROUPS
            Place::Looped { .. } => {
                quote!(unsafe { own.get_unchecked_mut(og + #within) }.write(#v);)
            }
        }
    }

    /// Slot `within` of the group's `own` values, read.
    fn own_read(&self, place: Place, within: usize) -> TokenStream {
        match place {
            Place::Unrolled(gi) => {
                let slot = gi * self.own_per_group() + within;
                quote!(own[#slot])
            }
            // SAFETY: in bounds (see `own_write`), and the group's pass wrote every slot
            // of the group before
            Place::Looped { .. } => {
                quote!(unsafe { own.get_unchecked(og + #within).assume_init() })
            }
        }
    }

    /// `own` slots per group: the summed entries' derivatives by the bearing's own ball.
    fn own_per_group(&self) -> usize {
        self.t.sums.len() * 2
    }

    /// The loads of the group's balls into `rx`, `ry`.
    fn ball_loads(&self, place: Place) -> TokenStream {
        let hi = if self.full(place) {
            self.load_x(place, 6 + WIDTH)
        } else {
            quote!(_mm256_setzero_pd())
        };
        let lo = self.load_x(place, 6);
        quote! {
            let lo = #lo;
            let hi = #hi;
            let rx = _mm256_unpacklo_pd(lo, hi);
            let ry = _mm256_unpackhi_pd(lo, hi);
        }
    }

    /// The mask of a half group's valid lanes, if there is a half group.
    fn mask(&self) -> TokenStream {
        let half = self.groups.iter().any(|l| l.iter().any(Option::is_none));
        if half || self.groups.is_empty() {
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

    /// The platform's terms, evaluated once: their loads and statements, and the
    /// emitter that read them.
    fn platform(&self, fuse: bool, roots: &[Id]) -> (TokenStream, Emitter<'_>) {
        let (mut em, loads) = self.emitter(None, fuse);
        em.emit(roots);
        let stmts = &em.stmts;
        let terms = quote! {
            #(#loads)*
            #(#stmts)*
        };
        (terms, em)
    }

    /// How the code after the groups reads the platform's values `ids` (as `f64`): from
    /// the platform's emitter `em` in the unrolled code; from `pv`, the array the any-N
    /// code's first block returns (its expression, the second value), in the any-N code.
    fn platform_values(&self, em: &Emitter, ids: &[Id]) -> (HashMap<Id, TokenStream>, TokenStream) {
        let looped = self.groups.is_empty();
        let read = ids.iter().enumerate().map(|(k, id)| {
            let value = if looped {
                quote!(pv[#k])
            } else {
                lane0(em, *id)
            };
            (*id, value)
        });
        let exports = ids.iter().map(|id| lane0(em, *id));
        (read.collect(), quote!([#(#exports),*]))
    }

    /// A p̈ = b solved: the platform's entries (`values`) plus the lane sums.
    fn solve(&self, values: &HashMap<Id, TokenStream>) -> TokenStream {
        let entries: Vec<TokenStream> = self
            .t
            .platform
            .iter()
            .map(|id| values[id].clone())
            .collect();
        factor_and_solve(&self.totals(&entries))
    }

    /// The unrolled code's groups, each at its place by `block`, then `platform` (the
    /// platform's terms), and the most statements of a group. Or the any-N code: with
    /// `exports`, a head of straight-line code (so that the compiler interleaves it as
    /// it does the unrolled code) with the first group (always full), the half group if
    /// n is not a multiple of four, and `platform`, ending with `exports` bound to `pv`;
    /// then a loop over the other full groups. Without `exports`, a plain loop over the
    /// groups. Each group's statics at its own `lanes`.
    fn groups_code(
        &self,
        block: impl Fn(Place) -> (TokenStream, usize),
        platform: TokenStream,
        exports: Option<TokenStream>,
    ) -> (TokenStream, usize) {
        if !self.groups.is_empty() {
            let blocks: Vec<(TokenStream, usize)> = (0..self.groups.len())
                .map(|gi| block(Place::Unrolled(gi)))
                .collect();
            let lets = blocks.iter().map(|(_, n)| *n).max().unwrap_or(0);
            let blocks = blocks.into_iter().map(|(b, _)| b);
            return (quote!(#(#blocks)* #platform), lets);
        }
        let (full, lets) = block(Place::Looped { full: true });
        let (half, _) = block(Place::Looped { full: false });
        let pg = self.own_per_group();
        let group = |gi: TokenStream, body: &TokenStream| {
            quote! {
                {
                    let gi: usize = #gi;
                    #[allow(unused_variables)]
                    let (off, og) = (8 * gi, #pg * gi);
                    // SAFETY: gi < n.div_ceil(4), checked against lanes at the start
                    let lanes = unsafe { group_statics(&self.lanes, gi) };
                    #body
                }
            }
        };
        let last = group(quote!(n / 4), &half);
        let Some(exports) = exports else {
            let each = group(quote!(gi), &full);
            let code = quote! {
                for gi in 0..n / 4 {
                    #each
                }
                if n % 4 != 0 {
                    #last
                }
            };
            return (code, lets);
        };
        let first = quote! {
            {
                #[allow(unused_variables)]
                let (off, og) = (0usize, 0usize);
                #full
            }
        };
        let middle = group(quote!(gi), &full);
        let code = quote! {
            // the two ways start and end differently, so that the compiler does not hoist
            // the first group, or sink the platform's terms, out of them
            let pv = if n % 4 != 0 {
                #last
                #platform
                #first
                #exports
            } else {
                #first
                #platform
                #exports
            };
            for gi in 1..n / 4 {
                #middle
            }
        };
        (code, lets)
    }

    /// The any-N code's start: n, ns and NK, and the slices checked against them.
    fn any_n_start(&self, out: &Ident, out_len: TokenStream) -> TokenStream {
        let nk = self.t.plan.statics.len();
        if !self.groups.is_empty() {
            return quote!();
        }
        quote! {
            const NK: usize = #nk;
            let n = self.bearings;
            let ns = 6 + 2 * n;
            assert!(x.len() == ns && #out.len() == #out_len, "state length");
            assert_eq!(self.lanes.len(), n.div_ceil(4) * NK, "statics");
            /// Group `gi`'s statics; `gi < n.div_ceil(4)`.
            #[inline(always)]
            unsafe fn group_statics(lanes: &[[f64; 4]], gi: usize) -> &[[f64; 4]; NK] {
                debug_assert!((gi + 1) * NK <= lanes.len());
                // SAFETY: in bounds, as the caller promises; [[f64; 4]; NK] is NK of them
                unsafe { &*lanes.as_ptr().add(gi * NK).cast::<[[f64; 4]; NK]>() }
            }
            /// Four values from `v[i]`; `i + 4 <= v.len()`.
            #[target_feature(enable = "avx2")]
            #[inline]
            unsafe fn load_at(v: &[f64], i: usize) -> __m256d {
                debug_assert!(i + 4 <= v.len());
                // SAFETY: in bounds, as the caller promises
                unsafe { _mm256_loadu_pd(v.as_ptr().add(i)) }
            }
            /// Four values to `v[i]`; `i + 4 <= v.len()`.
            #[target_feature(enable = "avx2")]
            #[inline]
            unsafe fn store_at(v: &mut [f64], i: usize, a: __m256d) {
                debug_assert!(i + 4 <= v.len());
                // SAFETY: in bounds, as the caller promises
                unsafe { _mm256_storeu_pd(v.as_mut_ptr().add(i), a) }
            }
            /// `v[i] = a`; `i < v.len()`.
            #[inline(always)]
            unsafe fn put(v: &mut [f64], i: usize, a: f64) {
                debug_assert!(i < v.len());
                // SAFETY: in bounds, as the caller promises
                unsafe { *v.get_unchecked_mut(i) = a }
            }
        }
    }

    /// `rhs_avx2`'s body, and the most statements of a group.
    fn rhs(&self) -> (TokenStream, usize) {
        let (platform, em) = self.platform(false, &self.t.platform);
        let (values, exports) = self.platform_values(&em, &self.t.platform);
        let block = |place| self.rhs_group(place);
        let (blocks, lets) = self.groups_code(block, platform, Some(exports));
        let solve = self.solve(&values);
        let (helpers, mask, zeroed) = (helpers(), self.mask(), self.accumulators.iter());
        let start = self.any_n_start(&format_ident!("dx"), quote!(ns));
        let first_group = self.first_group_statics();
        let platform_rows = platform_rows();
        let body = quote! {
            #helpers
            #mask
            #start
            #(let mut #zeroed = _mm256_setzero_pd();)*
            #first_group
            #blocks
            #solve
            #platform_rows
        };
        (body, lets)
    }

    /// The any-N code's `lanes` for the first group and the platform's terms.
    fn first_group_statics(&self) -> TokenStream {
        if self.groups.is_empty() {
            // SAFETY: every model has a first group, checked against lanes at the start
            quote!(let lanes = unsafe { group_statics(&self.lanes, 0) };)
        } else {
            quote!()
        }
    }

    /// The group at `place` of the rhs: its sums accumulated, its ball rates stored.
    fn rhs_group(&self, place: Place) -> (TokenStream, usize) {
        let full = self.full(place);
        let (mut em, loads) = self.emitter(Some(place), false);
        em.emit(&self.t.rhs_roots());
        let adds = (self.t.sums.iter().zip(&self.accumulators))
            .map(|((_, id), acc)| accumulate(&em, acc, *id, full));
        let (rate_x, rate_y) = (em.get(self.t.rates[0]), em.get(self.t.rates[1]));
        let lo_store = self.store_dx(place, 6, quote!(_mm256_unpacklo_pd(rate_x, rate_y)));
        let hi_store = if full {
            self.store_dx(place, 6 + WIDTH, quote!(_mm256_unpackhi_pd(rate_x, rate_y)))
        } else {
            quote!()
        };
        let (stmts, balls) = (&em.stmts, self.ball_loads(place));
        let block = quote! {
            {
                #balls
                #(#loads)*
                #(#stmts)*
                #(#adds)*
                let (rate_x, rate_y) = (#rate_x, #rate_y);
                #lo_store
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
        let (platform, em) = self.platform(true, &self.t.platform_jacobian_roots());
        let t = self.t;
        let mut read: Vec<Id> = Vec::new();
        let d_platform = t
            .d_platform
            .iter()
            .flatten()
            .filter(|id| !self.g.is_zero(**id));
        for id in t.platform.iter().chain(d_platform) {
            if !read.contains(id) {
                read.push(*id);
            }
        }
        let (values, exports) = self.platform_values(&em, &read);
        let block = |place| self.jacobian_group(place, &d_acc);
        let (blocks, lets) = self.groups_code(block, platform, Some(exports));
        let solve = self.solve(&values);
        let first_group = self.first_group_statics();
        let platform_cols = self.platform_columns(&values, &d_acc);
        let ball_column_pair = |place| {
            let cols = (0..2).map(|c| self.ball_column(place, c));
            (quote!(#(#cols)*), 0)
        };
        let (ball_cols, _) = self.groups_code(ball_column_pair, quote!(), None);
        let (helpers, mask, zeroed) = (helpers(), self.mask(), self.accumulators.iter());
        let (start, own) = if self.groups.is_empty() {
            let len = MAX_GROUPS * self.own_per_group();
            let start = self.any_n_start(&format_ident!("js"), quote!(ns * ns));
            let own = quote!(let mut own = [::core::mem::MaybeUninit::<__m256d>::uninit(); #len];);
            let zeroed_js = jacobian_start(&quote!(ns));
            (quote!(#start #zeroed_js), own)
        } else {
            let len = (self.groups.len() * self.own_per_group()).max(1);
            let own = quote!(let mut own = [_mm256_setzero_pd(); #len];);
            let ns = self.ns;
            (jacobian_start(&quote!(#ns)), own)
        };
        let body = quote! {
            #helpers
            #mask
            #start
            let mut tmp = [0.0f64; 4];
            #own
            #(let mut #zeroed = _mm256_setzero_pd();)*
            #(let mut #d_zeroed = _mm256_setzero_pd();)*
            #first_group
            #blocks
            #solve
            #(#platform_cols)*
            let unit = [lu.solve([1.0, 0.0, 0.0]), lu.solve([0.0, 1.0, 0.0]), lu.solve([0.0, 0.0, 1.0])];
            let (inv00, inv01, inv02) = (_mm256_set1_pd(unit[0][0]), _mm256_set1_pd(unit[0][1]), _mm256_set1_pd(unit[0][2]));
            let (inv11, inv12, inv22) = (_mm256_set1_pd(unit[1][1]), _mm256_set1_pd(unit[1][2]), _mm256_set1_pd(unit[2][2]));
            let (pdd0, pdd1, pdd2) = (_mm256_set1_pd(acc[0]), _mm256_set1_pd(acc[1]), _mm256_set1_pd(acc[2]));
            #ball_cols
        };
        (body, lets)
    }

    /// The group at `place` of the state Jacobian.
    fn jacobian_group(&self, place: Place, d_acc: &[Vec<Option<Ident>>]) -> (TokenStream, usize) {
        let (t, full) = (self.t, self.full(place));
        let (mut em, loads) = self.emitter(Some(place), true);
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
                tail.push(self.own_write(place, si * 2 + c, v));
            }
        }
        tail.extend(self.rate_derivatives(&em, place));
        let (stmts, balls) = (&em.stmts, self.ball_loads(place));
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

    /// The group's ball rates' derivatives, lane by lane into their rows.
    fn rate_derivatives(&self, em: &Emitter, place: Place) -> Vec<TokenStream> {
        let g = self.g;
        let mut out = Vec::new();
        for (c, row) in self.t.d_rates.iter().enumerate() {
            for (v, id) in row.iter().enumerate() {
                if g.is_zero(*id) {
                    continue;
                }
                let writes: Vec<TokenStream> = (self.bearing_lanes(place).into_iter())
                    .map(|(l, j)| {
                        let r = Coord::Ball(6 + 2 * j + c);
                        let col = if v < 6 {
                            Coord::Fixed(v)
                        } else {
                            Coord::Ball(6 + 2 * j + (v - 6))
                        };
                        let at = self.js_at(place, r, col);
                        match g.as_const(*id) {
                            Some(k) => {
                                let k = lit(k);
                                self.put_js(place, at, k)
                            }
                            None => self.put_js(place, at, quote!(tmp[#l])),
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

    /// The platform's columns: A⁻¹ (∂b/∂x_j − ∂A/∂x_j p̈), the platform's terms (read as
    /// `values` says) plus the lane sums.
    fn platform_columns(
        &self,
        values: &HashMap<Id, TokenStream>,
        d_acc: &[Vec<Option<Ident>>],
    ) -> Vec<TokenStream> {
        let t = self.t;
        let d_total = |e: usize, j: usize| -> Option<TokenStream> {
            let mut parts = Vec::new();
            if !self.g.is_zero(t.d_platform[e][j]) {
                parts.push(values[&t.d_platform[e][j]].clone());
            }
            if let Some(si) = t.sums.iter().position(|(k, _)| *k == e)
                && let Some(a) = &d_acc[si][j]
            {
                parts.push(quote!(hsum(#a)));
            }
            (!parts.is_empty()).then(|| quote!(#(#parts)+*))
        };
        let js = format_ident!("js");
        let offset = |j: usize| {
            if self.groups.is_empty() {
                Offset::Column(j)
            } else {
                Offset::Fixed(j * self.ns)
            }
        };
        (0..6)
            .map(|j| solve_column(|k| d_total(6 + k, j), |e| d_total(e, j), &js, offset(j)))
            .collect()
    }

    /// Ball coordinate `c` of the group's columns: A⁻¹ (∂b/∂r_i − ∂A/∂r_i p̈), each lane
    /// its own column.
    fn ball_column(&self, place: Place, c: usize) -> TokenStream {
        let t = self.t;
        let own = |e: usize| -> Option<TokenStream> {
            t.sums.iter().position(|(k, _)| *k == e).and_then(|si| {
                (!self.g.is_zero(t.d_sums[si][6 + c])).then(|| self.own_read(place, si * 2 + c))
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
        let writes = (self.bearing_lanes(place).into_iter()).flat_map(|(l, j)| {
            let col = Coord::Ball(6 + 2 * j + c);
            (0..3).map(move |r| {
                let at = self.js_at(place, Coord::Fixed(3 + r), col);
                let name = format_ident!("col{}", r);
                self.put_js(place, at, quote!(#name[#l]))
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
    fn the_any_n_code_is_four_bodies_of_one_group_whatever_n() {
        let mut d = derive(Options {
            cabinets: 1,
            ball_inertia: false,
        });
        let template = Template::any_n(&mut d);
        let text = super::generate_any_n(&d, &template).items.to_string();
        let rhs = between(&text, "fn rhs_avx2", "fn rhs_avx512");
        // the first group (with and without a half group), the half group and the loop's
        // group, two contacts each
        assert_eq!(rhs.matches("k_avx2").count(), 8);
        assert!(rhs.contains("for gi in 1 .. n / 4"));
        assert_eq!(rhs.matches("sin_cos").count(), 1);
        // the platform's terms read M, S and I_O from the statics, not the cabinets
        let statics = between(&text, "fn lane_statics", "fn lanes");
        assert!(statics.contains("platform [3usize]") && !statics.contains("params"));
        let jac = between(&text, "fn jacobian_lanes", "fn jacobian_lanes_avx512");
        assert_eq!(jac.matches("k_dk_avx2").count(), 8);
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

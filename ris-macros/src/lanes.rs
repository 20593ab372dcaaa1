//! The right-hand side in AVX2 lanes: the bearing template of [`Template`] evaluated for
//! four bearings at a time.
//!
//! The bearings go in groups of four (the last group of two when n = 2(N + 1) is not a
//! multiple of four), every group unrolled with its offsets fixed. A group's ball
//! coordinates are two unaligned loads, [x₁ y₁ x₂ y₂] and [x₃ y₃ x₄ y₄], de-interleaved by
//! `unpacklo`/`unpackhi` into [x₁ x₃ x₂ x₄] and [y₁ y₃ y₂ y₄]; so a group's lanes hold its
//! bearings in the order (1, 3, 2, 4), and the ball rates re-interleave with the same two
//! instructions into two stores. Every parameter-only value the template reads (the lane
//! symbols ξ, W, c and what is built from them and the run-time parameters) is computed
//! per bearing when the model is built and stored lane by lane (`lanes`), so the lanes
//! only do state-dependent work. The platform's own terms are evaluated once, the lane
//! sums reduced, and the 3×3 system solved as in the scalar code.
//!
//! Emitted once per model next to the scalar rhs, which stays the code for CPUs without
//! AVX2; the two agree to rounding (the sums run in another order), tested in ris-core.

use crate::expr::{Graph, Id, Node, Prim};
use crate::mechanics::Derived;
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use std::collections::{BTreeSet, HashMap, HashSet};

/// Lanes per AVX register of f64.
const WIDTH: usize = 4;

/// What the emitted values are: plain `f64`s, or `__m256d` lanes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Scalar,
    Lanes,
}

/// Emits one `let` per node, in dependency order, from values bound to its inputs.
struct Emitter<'a> {
    g: &'a Graph,
    mode: Mode,
    names: HashMap<Id, TokenStream>,
    /// Nodes read from outside rather than computed here.
    bound: HashSet<Id>,
    stmts: Vec<TokenStream>,
}

fn lit(v: f64) -> TokenStream {
    assert!(v.is_finite(), "non-finite constant in generated code");
    let l = Literal::f64_suffixed(v.abs());
    if v < 0.0 { quote!((-#l)) } else { quote!(#l) }
}

impl<'a> Emitter<'a> {
    fn new(g: &'a Graph, mode: Mode) -> Self {
        Self {
            g,
            mode,
            names: HashMap::new(),
            bound: HashSet::new(),
            stmts: Vec::new(),
        }
    }

    /// Makes `id` read `value` instead of being computed.
    fn bind(&mut self, id: Id, value: TokenStream) {
        self.names.insert(id, value);
        self.bound.insert(id);
    }

    /// Emits the nodes `roots` need that are not bound yet.
    fn emit(&mut self, roots: &[Id]) {
        // depth first, not descending into what is bound or computed already
        let mut order = Vec::new();
        let mut seen = HashSet::new();
        for &r in roots {
            let mut stack = vec![(r, false)];
            while let Some((id, done)) = stack.pop() {
                if done {
                    order.push(id);
                    continue;
                }
                if self.names.contains_key(&id) || self.g.as_const(id).is_some() || !seen.insert(id)
                {
                    continue;
                }
                stack.push((id, true));
                stack.extend(self.g.children(id).into_iter().map(|c| (c, false)));
            }
        }
        for id in order {
            let e = self.expr(id);
            let name = format_ident!("v{}", id);
            self.stmts.push(quote!(let #name = #e;));
            self.names.insert(id, quote!(#name));
        }
    }

    /// How `id` is read.
    fn get(&self, id: Id) -> TokenStream {
        if let Some(c) = self.g.as_const(id) {
            let c = lit(c);
            return match self.mode {
                Mode::Scalar => c,
                Mode::Lanes => quote!(_mm256_set1_pd(#c)),
            };
        }
        match self.names.get(&id) {
            Some(t) => t.clone(),
            None => panic!("lane code: node {id} read before it was computed"),
        }
    }

    fn add(&self, a: TokenStream, b: TokenStream) -> TokenStream {
        match self.mode {
            Mode::Scalar => quote!((#a + #b)),
            Mode::Lanes => quote!(_mm256_add_pd(#a, #b)),
        }
    }

    fn mul(&self, a: TokenStream, b: TokenStream) -> TokenStream {
        match self.mode {
            Mode::Scalar => quote!((#a * #b)),
            Mode::Lanes => quote!(_mm256_mul_pd(#a, #b)),
        }
    }

    fn div(&self, a: TokenStream, b: TokenStream) -> TokenStream {
        match self.mode {
            Mode::Scalar => quote!((#a / #b)),
            Mode::Lanes => quote!(_mm256_div_pd(#a, #b)),
        }
    }

    fn neg(&self, a: TokenStream) -> TokenStream {
        match self.mode {
            Mode::Scalar => quote!((-#a)),
            // flipping the sign bit is exact, as negation is
            Mode::Lanes => quote!(_mm256_xor_pd(#a, _mm256_set1_pd(-0.0f64))),
        }
    }

    fn product(&self, items: Vec<TokenStream>) -> Option<TokenStream> {
        items.into_iter().reduce(|a, b| self.mul(a, b))
    }

    fn power(&self, b: TokenStream, k: i32) -> TokenStream {
        let items = (0..k).map(|_| b.clone()).collect();
        self.product(items).expect("positive power")
    }

    /// The expression of one node from its children's values.
    fn expr(&self, id: Id) -> TokenStream {
        let g = self.g;
        match g.node(id) {
            Node::Const(_) => self.get(id),
            Node::Sym(k) => panic!(
                "lane code: symbol `{}` is not bound",
                g.symbols[*k as usize].name
            ),
            Node::Add(ts) => ts
                .iter()
                .map(|t| self.get(*t))
                .reduce(|a, b| self.add(a, b))
                .expect("a sum has terms"),
            Node::Mul(fs) => {
                let mut coef = 1.0;
                let (mut num, mut den) = (Vec::new(), Vec::new());
                for f in fs.iter() {
                    match g.node(*f) {
                        Node::Const(b) => coef *= f64::from_bits(*b),
                        Node::Pow(b, k) if *k < 0 && !self.bound.contains(f) => {
                            den.push(self.power(self.get(*b), -k))
                        }
                        _ => num.push(self.get(*f)),
                    }
                }
                if coef == -1.0 && !num.is_empty() {
                    let p = self.product(num).expect("factors");
                    num = vec![self.neg(p)];
                } else if coef != 1.0 || num.is_empty() {
                    num.insert(0, self.get_const(coef));
                }
                let num = self.product(num).expect("factors");
                match self.product(den) {
                    Some(d) => self.div(num, d),
                    None => num,
                }
            }
            Node::Pow(b, k) => {
                let p = self.power(self.get(*b), k.abs());
                if *k > 0 {
                    p
                } else {
                    self.div(self.get_const(1.0), p)
                }
            }
            Node::Sqrt(a) => {
                let a = self.get(*a);
                match self.mode {
                    Mode::Scalar => quote!(#a.sqrt()),
                    Mode::Lanes => quote!(_mm256_sqrt_pd(#a)),
                }
            }
            Node::Sin(a) | Node::Cos(a) => {
                let a = self.get(*a);
                let f = if matches!(g.node(id), Node::Sin(_)) {
                    quote!(sin)
                } else {
                    quote!(cos)
                };
                match self.mode {
                    Mode::Scalar => quote!(#a.#f()),
                    Mode::Lanes => panic!("lane code: sin/cos of a lane value"),
                }
            }
            Node::Prim(p, a) => {
                let a = self.get(*a);
                match (p, self.mode) {
                    (Prim::K, Mode::Lanes) => quote!(kern.k_avx2(#a)),
                    (Prim::K, Mode::Scalar) => quote!(kern.k(#a)),
                    _ => panic!("lane code: bowl primitive {p:?} in the right-hand side"),
                }
            }
        }
    }

    fn get_const(&self, c: f64) -> TokenStream {
        let c = lit(c);
        match self.mode {
            Mode::Scalar => c,
            Mode::Lanes => quote!(_mm256_set1_pd(#c)),
        }
    }
}

/// The upper triangle of the 3×3 mass matrix, row-major.
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// What the lane code adds to a model.
pub struct LaneCode {
    /// `lanes: [[f64; 4]; K]`, the struct field's type.
    pub field_type: TokenStream,
    /// Associated functions computing the field from `params`, and the AVX2 rhs method
    /// `rhs_avx2(&self, x, ag, dx)`.
    pub items: TokenStream,
    /// `let` bindings in one group's code.
    pub group_lets: usize,
}

/// The lane code of a derived model with `ns` states.
pub fn generate(d: &Derived, ns: usize) -> LaneCode {
    let g = &d.g;
    let t = &d.template;
    let n = d.bearings();
    let np = d.sym.params.len();

    // groups of bearings; a lane's bearing or None for padding
    let groups: Vec<[Option<usize>; WIDTH]> = (0..n.div_ceil(WIDTH))
        .map(|k| {
            let b = |j: usize| Some(WIDTH * k + j).filter(|i| *i < n);
            // lanes hold the group's bearings in the order (1, 3, 2, 4)
            [b(0), b(2), b(1), b(3)]
        })
        .collect();

    // the template's roots: nonzero parts of A (upper triangle) and b, and the rates
    let sums: Vec<(usize, Id)> = UPPER
        .iter()
        .map(|(a, b)| t.mass[*a][*b])
        .chain(t.forcing)
        .enumerate()
        .filter(|(_, id)| !g.is_zero(*id))
        .collect();
    let platform: Vec<Id> = UPPER
        .iter()
        .map(|(a, b)| t.platform_mass[*a][*b])
        .chain(t.platform_forcing)
        .collect();
    let mut roots: Vec<Id> = sums.iter().map(|(_, id)| *id).collect();
    roots.extend(t.rates);
    roots.extend(&platform);

    // inputs of the lane code: the platform's state, the floor, the ball, sin θ and cos θ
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
    let input_ids: BTreeSet<Id> = inputs.iter().map(|(id, _)| *id).collect();
    let ball = t.r;

    // dynamic: depends on an input or a bowl primitive; the parameter-only values dynamic
    // nodes (or the roots) read are the statics, stored per lane
    let order = g.topological(&roots);
    let mut dynamic: HashMap<Id, bool> = HashMap::new();
    for id in &order {
        let dy = input_ids.contains(id)
            || ball.contains(id)
            || matches!(g.node(*id), Node::Prim(..))
            || (!input_ids.contains(id) && g.children(*id).iter().any(|c| dynamic[c]));
        dynamic.insert(*id, dy);
    }
    let mut statics = BTreeSet::new();
    for id in &order {
        let is_static = |c: &Id| !dynamic[c] && g.as_const(*c).is_none();
        if dynamic[id] && !input_ids.contains(id) {
            statics.extend(g.children(*id).iter().filter(|c| is_static(c)));
        }
        if roots.contains(id) && is_static(id) {
            statics.insert(*id);
        }
    }
    let statics: Vec<Id> = statics.into_iter().collect();
    let nk = statics.len();

    // --- construction: each bearing's lane symbols, then the statics per bearing
    let mut em = Emitter::new(g, Mode::Scalar);
    for (k, p) in d.sym.params.iter().enumerate() {
        em.bind(*p, quote!(params[#k]));
    }
    let lane_roots: Vec<Id> = t.lane_values.iter().flatten().copied().collect();
    em.emit(&lane_roots);
    let lane_rows: Vec<TokenStream> = t
        .lane_values
        .iter()
        .map(|v| {
            let e: Vec<TokenStream> = v.iter().map(|id| em.get(*id)).collect();
            quote!([#(#e),*])
        })
        .collect();
    let lane_lets = em.stmts;

    let mut em = Emitter::new(g, Mode::Scalar);
    for (k, p) in d.sym.params.iter().enumerate() {
        em.bind(*p, quote!(params[#k]));
    }
    for (k, s) in t.lane.iter().enumerate() {
        em.bind(*s, quote!(lane[#k]));
    }
    em.emit(&statics);
    let static_values: Vec<TokenStream> = statics.iter().map(|id| em.get(*id)).collect();
    let static_lets = em.stmts;

    let ng = groups.len();
    let slots = ng * nk;
    let group_bearings: Vec<TokenStream> = groups
        .iter()
        .map(|lanes| {
            let b: Vec<TokenStream> = lanes
                .iter()
                .map(|l| match l {
                    Some(i) => quote!(#i),
                    None => quote!(usize::MAX),
                })
                .collect();
            quote!([#(#b),*])
        })
        .collect();

    // --- the lanes: one block per group
    let bind_inputs = |em: &mut Emitter| {
        for (id, v) in &inputs {
            em.bind(*id, v.clone());
        }
    };
    let load_statics = |em: &mut Emitter, group: usize| -> Vec<TokenStream> {
        statics
            .iter()
            .enumerate()
            .map(|(k, id)| {
                let slot = group * nk + k;
                let name = format_ident!("s{}", k);
                em.bind(*id, quote!(#name));
                quote!(let #name = load(&lanes[#slot]);)
            })
            .collect()
    };
    let accumulators: Vec<proc_macro2::Ident> = sums
        .iter()
        .map(|(k, _)| format_ident!("acc{}", k))
        .collect();
    let mut blocks = Vec::new();
    let mut group_lets = 0;
    for (gi, lanes) in groups.iter().enumerate() {
        let full = lanes.iter().all(Option::is_some);
        let at = 6 + 2 * WIDTH * gi;
        let mut em = Emitter::new(g, Mode::Lanes);
        bind_inputs(&mut em);
        em.bind(ball[0], quote!(rx));
        em.bind(ball[1], quote!(ry));
        let loads = load_statics(&mut em, gi);
        em.emit(&roots[..sums.len() + 2]);
        group_lets = group_lets.max(em.stmts.len());
        let hi = if full {
            let at = at + WIDTH;
            quote!(load(&x[#at..#at + 4]))
        } else {
            quote!(_mm256_setzero_pd())
        };
        let adds: Vec<TokenStream> = sums
            .iter()
            .zip(&accumulators)
            .map(|((_, id), acc)| {
                let v = em.get(*id);
                if full {
                    quote!(#acc = _mm256_add_pd(#acc, #v);)
                } else {
                    // the padding lanes' values are masked out, whatever they are
                    quote!(#acc = _mm256_add_pd(#acc, _mm256_and_pd(#v, pair_mask));)
                }
            })
            .collect();
        let (rate_x, rate_y) = (em.get(t.rates[0]), em.get(t.rates[1]));
        let hi_store = if full {
            let at = at + WIDTH;
            quote!(store(&mut dx[#at..#at + 4], _mm256_unpackhi_pd(rate_x, rate_y));)
        } else {
            quote!()
        };
        let stmts = &em.stmts;
        blocks.push(quote! {
            {
                let lo = load(&x[#at..#at + 4]);
                let hi = #hi;
                let rx = _mm256_unpacklo_pd(lo, hi);
                let ry = _mm256_unpackhi_pd(lo, hi);
                #(#loads)*
                #(#stmts)*
                #(#adds)*
                let (rate_x, rate_y) = (#rate_x, #rate_y);
                store(&mut dx[#at..#at + 4], _mm256_unpacklo_pd(rate_x, rate_y));
                #hi_store
            }
        });
    }

    // --- the platform's terms (the statics of group 0: every lane holds a bearing)
    let mut em = Emitter::new(g, Mode::Lanes);
    bind_inputs(&mut em);
    let loads = load_statics(&mut em, 0);
    em.emit(&platform);
    let platform_values: Vec<TokenStream> = platform
        .iter()
        .map(|id| {
            let v = em.get(*id);
            quote!(_mm256_cvtsd_f64(#v))
        })
        .collect();
    let platform_stmts = &em.stmts;
    let totals: Vec<TokenStream> = (0..9)
        .map(|k| {
            let p = &platform_values[k];
            match sums.iter().position(|(j, _)| *j == k) {
                Some(i) => {
                    let acc = &accumulators[i];
                    quote!(#p + hsum(#acc))
                }
                None => p.clone(),
            }
        })
        .collect();
    let (m00, m01, m02, m11, m12, m22) = (
        &totals[0], &totals[1], &totals[2], &totals[3], &totals[4], &totals[5],
    );
    let (f0, f1, f2) = (&totals[6], &totals[7], &totals[8]);
    let zeroed: Vec<TokenStream> = accumulators
        .iter()
        .map(|a| quote!(let mut #a = _mm256_setzero_pd();))
        .collect();
    let needs_mask = groups.iter().any(|l| l.iter().any(Option::is_none));
    let mask = if needs_mask {
        quote!(let pair_mask = _mm256_castsi256_pd(_mm256_setr_epi64x(-1, 0, -1, 0));)
    } else {
        quote!()
    };
    let items = quote! {
        /// Each bearing's values of the template's lane symbols (ξ_x, ξ_y, W, c).
        fn lane_inputs(params: &[f64; #np]) -> [[f64; 4]; #n] {
            #(#lane_lets)*
            [#(#lane_rows),*]
        }

        /// The parameter-only values the lane code reads, for one bearing.
        fn lane_statics(params: &[f64; #np], lane: [f64; 4]) -> [f64; #nk] {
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

        /// ẋ with the bearings in AVX2 lanes, four at a time.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[allow(unsafe_code, clippy::all)]
        fn rhs_avx2(&self, x: &[f64; #ns], ag: [f64; 2], dx: &mut [f64; #ns]) {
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
            #mask
            #(#zeroed)*
            #(#blocks)*
            #(#loads)*
            #(#platform_stmts)*
            let lu = ::ris_core::linalg::Spd3::factor([[#m00, #m01, #m02], [#m01, #m11, #m12], [#m02, #m12, #m22]]);
            let acc = lu.solve([#f0, #f1, #f2]);
            dx[0] = x[3];
            dx[1] = x[4];
            dx[2] = x[5];
            dx[3] = acc[0];
            dx[4] = acc[1];
            dx[5] = acc[2];
        }
    };
    LaneCode {
        field_type: quote!([[f64; 4]; #slots]),
        items,
        group_lets,
    }
}

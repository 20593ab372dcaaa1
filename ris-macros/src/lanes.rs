//! The right-hand side and the state Jacobian in AVX2 lanes: the bearing template of
//! [`Template`](crate::mechanics::Template) evaluated for four bearings at a time.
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
//! sums reduced, and the 3×3 system solved as in the scalar code. Products inside sums
//! become fused multiply-adds, and the bowl kernels (`BowlKernel::k_avx2`, `k_dk_avx2`)
//! come right after their arguments.
//!
//! The Jacobian: the template's derivatives by the platform's six states are summed over
//! the lanes (the platform's columns, solved one by one), its derivatives by the bearing's
//! own ball stay per lane (each lane is its own pair of columns, solved four at a time
//! with A⁻¹), and the ball rates' derivatives are stored lane by lane.
//!
//! Each function is emitted twice, for AVX2 with FMA and, identical, for CPUs with
//! AVX-512VL, whose 32 vector registers remove most of the spills (up to 10% faster on
//! this machine; no 512-bit instructions, the same bits). The scalar code stays the code for
//! CPUs without AVX2 and FMA; the lanes agree with it to rounding (the sums run in
//! another order, the multiply-adds are fused), tested in ris-core.

use crate::codegen::{entries, gradients, jacobian_start, platform_rows, solve_column_with, upper};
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
    /// Sums and products read through other children (their parameter-only part as one
    /// value).
    splits: &'a HashMap<Id, Vec<Id>>,
    names: HashMap<Id, TokenStream>,
    /// Nodes read from outside rather than computed here.
    bound: HashSet<Id>,
    stmts: Vec<TokenStream>,
    /// Compute k(ρ) and dk/dρ together (one square root), for the Jacobian.
    fuse: bool,
}

fn lit(v: f64) -> TokenStream {
    assert!(v.is_finite(), "non-finite constant in generated code");
    let l = Literal::f64_suffixed(v.abs());
    if v < 0.0 { quote!((-#l)) } else { quote!(#l) }
}

impl<'a> Emitter<'a> {
    fn new(g: &'a Graph, mode: Mode, splits: &'a HashMap<Id, Vec<Id>>) -> Self {
        Self {
            g,
            mode,
            splits,
            names: HashMap::new(),
            bound: HashSet::new(),
            stmts: Vec::new(),
            fuse: false,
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
                stack.extend(self.operands(id).into_iter().map(|c| (c, false)));
            }
        }
        if self.mode == Mode::Lanes {
            self.emit_contacts(&order);
        }
        for id in order {
            if self.names.contains_key(&id) {
                continue;
            }
            let e = self.expr(id);
            let name = format_ident!("v{}", id);
            self.stmts.push(quote!(let #name = #e;));
            self.names.insert(id, quote!(#name));
        }
    }

    /// The bowl primitives among `order` (`k_avx2`, or `k_dk_avx2` with `fuse`), their
    /// arguments emitted first.
    fn emit_contacts(&mut self, order: &[Id]) {
        let mut args: Vec<Id> = Vec::new();
        for id in order {
            if let Node::Prim(Prim::K | Prim::DkDrho, a) = self.g.node(*id)
                && !args.contains(a)
            {
                args.push(*a);
            }
        }
        if args.is_empty() {
            return;
        }
        self.emit(&args);
        for a in args {
            let (k, dk) = (format_ident!("k{}", a), format_ident!("dk{}", a));
            let v = self.get(a);
            self.stmts.push(match self.fuse {
                true => quote!(let (#k, #dk) = kern.k_dk_avx2(#v);),
                false => quote!(let #k = kern.k_avx2(#v);),
            });
            if let Some(id) = self.g.find(&Node::Prim(Prim::K, a)) {
                self.names.insert(id, quote!(#k));
            }
            if self.fuse
                && let Some(id) = self.g.find(&Node::Prim(Prim::DkDrho, a))
            {
                self.names.insert(id, quote!(#dk));
            }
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

    /// The children of `id` (through its split), or of a sum, the factors of its negated
    /// products, which it subtracts.
    fn children(&self, id: Id) -> Vec<Id> {
        self.splits
            .get(&id)
            .cloned()
            .unwrap_or_else(|| self.g.children(id))
    }

    /// What emitting `id` reads.
    fn operands(&self, id: Id) -> Vec<Id> {
        let children = self.children(id);
        if !matches!(self.g.node(id), Node::Add(_)) {
            return children;
        }
        let mut out = Vec::new();
        for c in children {
            match self.is_negated(c) || self.is_fused(c) {
                true => out.extend(self.children(c)),
                false => out.push(c),
            }
        }
        out
    }

    /// A product computed here (not read) as its coefficient, how many of its factors are
    /// values (not constants), and how many of those are in its numerator.
    fn product_shape(&self, id: Id) -> Option<(f64, usize, usize)> {
        if self.bound.contains(&id) || !matches!(self.g.node(id), Node::Mul(_)) {
            return None;
        }
        let children = self.children(id);
        let coef: f64 = children
            .iter()
            .filter_map(|f| self.g.as_const(*f))
            .product();
        let values = children.iter().filter(|f| self.g.as_const(**f).is_none());
        let numerator = values
            .clone()
            .filter(|f| match self.g.node(**f) {
                Node::Pow(_, k) => *k > 0 || self.bound.contains(f),
                _ => true,
            })
            .count();
        Some((coef, values.count(), numerator))
    }

    /// Whether a sum takes the product `id` into a fused multiply-add: a product computed
    /// here (not read) of at least two values, or of one and a coefficient.
    fn is_fused(&self, id: Id) -> bool {
        match (self.mode, self.product_shape(id)) {
            (Mode::Lanes, Some((coef, _, num))) => num >= 2 || (num == 1 && coef.abs() != 1.0),
            _ => false,
        }
    }

    /// acc ± (the product `id`), fused.
    fn fused(&self, acc: TokenStream, id: Id) -> TokenStream {
        let (coef, mut num, den) = self.factors(id);
        let last = num.pop().expect("a fused product has a value");
        let rest = self.quotient(coef.abs(), num, den);
        if coef < 0.0 {
            quote!(_mm256_fnmadd_pd(#rest, #last, #acc))
        } else {
            quote!(_mm256_fmadd_pd(#rest, #last, #acc))
        }
    }

    /// Whether `id` is a product with a negative coefficient computed here (not read).
    fn is_negated(&self, id: Id) -> bool {
        self.product_shape(id)
            .is_some_and(|(coef, values, _)| coef < 0.0 && values > 0)
    }

    /// A negated product (see [`Self::is_negated`]) as its positive value.
    fn negated(&self, id: Id) -> Option<TokenStream> {
        self.is_negated(id).then(|| {
            let (coef, num, den) = self.factors(id);
            self.quotient(-coef, num, den)
        })
    }

    /// A product as its coefficient, numerator values and denominator values.
    fn factors(&self, id: Id) -> (f64, Vec<TokenStream>, Vec<TokenStream>) {
        let mut coef = 1.0;
        let (mut num, mut den) = (Vec::new(), Vec::new());
        for f in self.children(id) {
            match self.g.node(f) {
                Node::Const(b) => coef *= f64::from_bits(*b),
                Node::Pow(b, k) if *k < 0 && !self.bound.contains(&f) => {
                    den.push(self.power(self.get(*b), -k))
                }
                _ => num.push(self.get(f)),
            }
        }
        (coef, num, den)
    }

    /// coef · Π num / Π den.
    fn quotient(&self, coef: f64, mut num: Vec<TokenStream>, den: Vec<TokenStream>) -> TokenStream {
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

    fn sub(&self, a: TokenStream, b: TokenStream) -> TokenStream {
        match self.mode {
            Mode::Scalar => quote!((#a - #b)),
            Mode::Lanes => quote!(_mm256_sub_pd(#a, #b)),
        }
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
            Node::Add(_) => {
                let (mut plus, mut minus, mut fused) = (Vec::new(), Vec::new(), Vec::new());
                for t in self.children(id) {
                    if self.is_fused(t) {
                        fused.push(t);
                    } else {
                        match self.negated(t) {
                            Some(v) => minus.push(v),
                            None => plus.push(self.get(t)),
                        }
                    }
                }
                // the products are added last, each into the sum so far
                let first = if !plus.is_empty() {
                    plus.remove(0)
                } else if !minus.is_empty() {
                    self.neg(minus.remove(0))
                } else {
                    let t = fused.remove(0);
                    let (coef, num, den) = self.factors(t);
                    self.quotient(coef, num, den)
                };
                let sum = plus.into_iter().fold(first, |a, b| self.add(a, b));
                let sum = minus.into_iter().fold(sum, |a, b| self.sub(a, b));
                fused.into_iter().fold(sum, |a, t| self.fused(a, t))
            }
            Node::Mul(_) => {
                let (coef, num, den) = self.factors(id);
                self.quotient(coef, num, den)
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
                    // in lanes, the contacts are emitted in pairs beforehand
                    (Prim::K, Mode::Scalar) => quote!(kern.k(#a)),
                    _ => panic!("lane code: bowl primitive {p:?} where none is expected"),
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

/// What the lane code adds to a model.
pub struct LaneCode {
    /// `lanes: [[f64; 4]; K]`, the struct field's type.
    pub field_type: TokenStream,
    /// Associated functions computing the field from `params`, the AVX2 rhs method
    /// `rhs_avx2(&self, x, ag, dx)` and the AVX2 state Jacobian
    /// `jacobian_lanes(&self, x, ag, js)`.
    pub items: TokenStream,
    /// `let` bindings in one group's code (rhs, Jacobian).
    pub group_lets: (usize, usize),
}

/// The lane code of a derived model with `ns` states.
pub fn generate(d: &mut Derived, ns: usize) -> LaneCode {
    let t = d.template.clone();
    let n = d.bearings();
    let np = d.sym.params.len();
    let pvars: Vec<Id> = d.state[..6].to_vec();
    let g = &mut d.g;

    // groups of bearings; a lane's bearing or None for padding
    let groups: Vec<[Option<usize>; WIDTH]> = (0..n.div_ceil(WIDTH))
        .map(|k| {
            let b = |j: usize| Some(WIDTH * k + j).filter(|i| *i < n);
            // lanes hold the group's bearings in the order (1, 3, 2, 4)
            [b(0), b(2), b(1), b(3)]
        })
        .collect();

    // the template's entries E = (A_00, A_01, A_02, A_11, A_12, A_22, b_0, b_1, b_2): the
    // nonzero ones are summed over the lanes
    let sums: Vec<(usize, Id)> = entries(&t.mass, t.forcing)
        .into_iter()
        .enumerate()
        .filter(|(_, id)| !g.is_zero(*id))
        .collect();
    let platform = entries(&t.platform_mass, t.platform_forcing);
    // their derivatives by the platform's state (6) and the bearing's ball (2)
    let vars: Vec<Id> = pvars.iter().copied().chain(t.r).collect();
    let sum_ids: Vec<Id> = sums.iter().map(|(_, id)| *id).collect();
    let d_sums = gradients(g, &sum_ids, &vars);
    let d_rates = gradients(g, &t.rates, &vars);
    let d_platform = gradients(g, &platform, &pvars);
    let mut rhs_roots: Vec<Id> = sums.iter().map(|(_, id)| *id).collect();
    rhs_roots.extend(t.rates);
    let mut jac_roots: Vec<Id> = sums.iter().map(|(_, id)| *id).collect();
    jac_roots.extend(d_sums.iter().flatten());
    jac_roots.extend(d_rates.iter().flatten());
    let mut platform_jac_roots = platform.clone();
    platform_jac_roots.extend(d_platform.iter().flatten());
    let mut roots = rhs_roots.clone();
    roots.extend(&jac_roots);
    roots.extend(&platform_jac_roots);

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
    // the parameter-only part of a dynamic product or sum becomes one value (a static);
    // a product keeps its sign apart, so that a sum can subtract it
    let mut splits: HashMap<Id, Vec<Id>> = HashMap::new();
    for id in &order {
        if !dynamic[id] || input_ids.contains(id) {
            continue;
        }
        match g.node(*id).clone() {
            Node::Mul(fs) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = fs.iter().partition(|f| !dynamic[*f]);
                let coef: f64 = p.iter().filter_map(|f| g.as_const(*f)).product();
                let mut part: Vec<Id> =
                    p.into_iter().filter(|f| g.as_const(*f).is_none()).collect();
                if part.len() >= 2 || (part.len() == 1 && coef.abs() != 1.0) {
                    if coef.abs() != 1.0 {
                        part.push(g.cst(coef.abs()));
                    }
                    let mut children = vec![g.mul(part)];
                    if coef < 0.0 {
                        children.push(g.cst(-1.0));
                    }
                    children.extend(rest);
                    splits.insert(*id, children);
                }
            }
            Node::Add(ts) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = ts.iter().partition(|t| !dynamic[*t]);
                if p.len() >= 2 {
                    let mut children = vec![g.add(p)];
                    children.extend(rest);
                    splits.insert(*id, children);
                }
            }
            _ => {}
        }
    }
    let g = &*g;
    let children_of = |id: Id| splits.get(&id).cloned().unwrap_or_else(|| g.children(id));
    let is_static = |c: &Id| !dynamic.get(c).copied().unwrap_or(false) && g.as_const(*c).is_none();
    let root_set: HashSet<Id> = roots.iter().copied().collect();
    let mut statics = BTreeSet::new();
    for id in &order {
        if dynamic[id] && !input_ids.contains(id) {
            statics.extend(children_of(*id).into_iter().filter(|c| is_static(c)));
        }
        if root_set.contains(id) && is_static(id) {
            statics.insert(*id);
        }
    }
    let statics: Vec<Id> = statics.into_iter().collect();
    let nk = statics.len();

    // --- construction: each bearing's lane symbols, then the statics per bearing
    let no_splits = HashMap::new();
    let mut em = Emitter::new(g, Mode::Scalar, &no_splits);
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

    let mut em = Emitter::new(g, Mode::Scalar, &no_splits);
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

    // --- shared pieces of the two functions
    let new_emitter = |gi: Option<usize>, fuse: bool| -> (Emitter, Vec<TokenStream>) {
        let mut em = Emitter::new(g, Mode::Lanes, &splits);
        em.fuse = fuse;
        for (id, v) in &inputs {
            em.bind(*id, v.clone());
        }
        if gi.is_some() {
            em.bind(ball[0], quote!(rx));
            em.bind(ball[1], quote!(ry));
        }
        // the platform's terms read the statics of group 0 (every lane holds a bearing)
        let group = gi.unwrap_or(0);
        let loads = statics
            .iter()
            .enumerate()
            .map(|(k, id)| {
                let slot = group * nk + k;
                let name = format_ident!("s{}", k);
                em.bind(*id, quote!(#name));
                quote!(let #name = load(&lanes[#slot]);)
            })
            .collect();
        (em, loads)
    };
    // `acc = acc ± v` (a negated value subtracted), masked to the valid lanes of a half group
    let accumulate = |em: &Emitter, acc: &proc_macro2::Ident, id: Id, full: bool| {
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
    };
    let ball_loads = |gi: usize, full: bool| {
        let at = 6 + 2 * WIDTH * gi;
        let hi = if full {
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
    };
    let accumulators: Vec<proc_macro2::Ident> = sums
        .iter()
        .map(|(k, _)| format_ident!("acc{}", k))
        .collect();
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
    // A and b: the platform's terms plus the lane sums
    let totals = |values: &[TokenStream]| -> Vec<TokenStream> {
        (0..9)
            .map(|k| {
                let p = &values[k];
                match sums.iter().position(|(j, _)| *j == k) {
                    Some(i) => {
                        let acc = &accumulators[i];
                        quote!(#p + hsum(#acc))
                    }
                    None => p.clone(),
                }
            })
            .collect()
    };
    let factor_and_solve = |tot: &[TokenStream]| {
        let (m00, m01, m02, m11, m12, m22) = (&tot[0], &tot[1], &tot[2], &tot[3], &tot[4], &tot[5]);
        let (f0, f1, f2) = (&tot[6], &tot[7], &tot[8]);
        quote! {
            let lu = ::ris_core::__private::Spd3::factor([[#m00, #m01, #m02], [#m01, #m11, #m12], [#m02, #m12, #m22]]);
            let acc = lu.solve([#f0, #f1, #f2]);
        }
    };
    let lane0 = |em: &Emitter, id: Id| {
        let v = em.get(id);
        quote!(_mm256_cvtsd_f64(#v))
    };

    // --- the rhs: one block per group
    let mut blocks = Vec::new();
    let mut rhs_lets = 0;
    for (gi, lanes) in groups.iter().enumerate() {
        let full = lanes.iter().all(Option::is_some);
        let at = 6 + 2 * WIDTH * gi;
        let (mut em, loads) = new_emitter(Some(gi), false);
        em.emit(&rhs_roots);
        rhs_lets = rhs_lets.max(em.stmts.len());
        let adds: Vec<TokenStream> = sums
            .iter()
            .zip(&accumulators)
            .map(|((_, id), acc)| accumulate(&em, acc, *id, full))
            .collect();
        let (rate_x, rate_y) = (em.get(t.rates[0]), em.get(t.rates[1]));
        let hi_store = if full {
            let at = at + WIDTH;
            quote!(store(&mut dx[#at..#at + 4], _mm256_unpackhi_pd(rate_x, rate_y));)
        } else {
            quote!()
        };
        let stmts = &em.stmts;
        let balls = ball_loads(gi, full);
        blocks.push(quote! {
            {
                #balls
                #(#loads)*
                #(#stmts)*
                #(#adds)*
                let (rate_x, rate_y) = (#rate_x, #rate_y);
                store(&mut dx[#at..#at + 4], _mm256_unpacklo_pd(rate_x, rate_y));
                #hi_store
            }
        });
    }
    let (mut em, platform_loads) = new_emitter(None, false);
    em.emit(&platform);
    let platform_values: Vec<TokenStream> = platform.iter().map(|id| lane0(&em, *id)).collect();
    let platform_stmts = em.stmts.clone();
    let rhs_solve = factor_and_solve(&totals(&platform_values));

    // --- the state Jacobian: per group, A and b, their derivatives by the platform's
    // state summed over the lanes, by the own ball kept per lane, and the rates'
    // derivatives stored; then the platform's columns, and the balls' columns four at a
    // time with A⁻¹
    let nonzero = |id: Id| !g.is_zero(id);
    // derivative accumulators: (entry E, platform variable j)
    let d_acc: Vec<Vec<Option<proc_macro2::Ident>>> = sums
        .iter()
        .enumerate()
        .map(|(si, (e, _))| {
            (0..6)
                .map(|j| nonzero(d_sums[si][j]).then(|| format_ident!("dacc{}_{}", e, j)))
                .collect()
        })
        .collect();
    let d_zeroed: Vec<TokenStream> = d_acc
        .iter()
        .flatten()
        .flatten()
        .map(|a| quote!(let mut #a = _mm256_setzero_pd();))
        .collect();
    let ns_sums = sums.len();
    let mut jac_blocks = Vec::new();
    let mut jac_lets = 0;
    for (gi, lanes) in groups.iter().enumerate() {
        let full = lanes.iter().all(Option::is_some);
        let (mut em, loads) = new_emitter(Some(gi), true);
        em.emit(&jac_roots);
        jac_lets = jac_lets.max(em.stmts.len());
        let mut tail = Vec::new();
        for (si, ((_, id), acc)) in sums.iter().zip(&accumulators).enumerate() {
            tail.push(accumulate(&em, acc, *id, full));
            for j in 0..6 {
                if let Some(a) = &d_acc[si][j] {
                    tail.push(accumulate(&em, a, d_sums[si][j], full));
                }
            }
            for c in 0..2 {
                let v = em.get(d_sums[si][6 + c]);
                let slot = (gi * ns_sums + si) * 2 + c;
                tail.push(quote!(own[#slot] = #v;));
            }
        }
        // the rates' derivatives, lane by lane into their rows
        for (c, row) in d_rates.iter().enumerate() {
            for (v, id) in row.iter().enumerate() {
                if !nonzero(*id) {
                    continue;
                }
                let writes: Vec<TokenStream> = lanes
                    .iter()
                    .enumerate()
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
                    tail.push(quote!(store(&mut tmp, #val);));
                }
                tail.extend(writes);
            }
        }
        let stmts = &em.stmts;
        let balls = ball_loads(gi, full);
        jac_blocks.push(quote! {
            {
                #balls
                #(#loads)*
                #(#stmts)*
                #(#tail)*
            }
        });
    }
    let (mut em, jac_platform_loads) = new_emitter(None, true);
    em.emit(&platform_jac_roots);
    let jac_platform_values: Vec<TokenStream> = platform.iter().map(|id| lane0(&em, *id)).collect();
    let jac_platform_stmts = em.stmts.clone();
    let jac_solve = factor_and_solve(&totals(&jac_platform_values));
    // the platform's columns: A⁻¹ (∂b/∂x_j − ∂A/∂x_j p̈)
    let d_total = |e: usize, j: usize| -> Option<TokenStream> {
        let mut parts = Vec::new();
        if nonzero(d_platform[e][j]) {
            parts.push(lane0(&em, d_platform[e][j]));
        }
        if let Some(si) = sums.iter().position(|(k, _)| *k == e)
            && let Some(a) = &d_acc[si][j]
        {
            parts.push(quote!(hsum(#a)));
        }
        (!parts.is_empty()).then(|| quote!(#(#parts)+*))
    };
    let js = format_ident!("js");
    let platform_cols: Vec<TokenStream> = (0..6)
        .map(|j| solve_column_with(|k| d_total(6 + k, j), |e| d_total(e, j), &js, j * ns))
        .collect();
    // the balls' columns: A⁻¹ (∂b/∂r_i − ∂A/∂r_i p̈), each lane its own column
    let own = |e: usize, gi: usize, c: usize| -> Option<TokenStream> {
        sums.iter().position(|(k, _)| *k == e).and_then(|si| {
            nonzero(d_sums[si][6 + c]).then(|| {
                let slot = (gi * ns_sums + si) * 2 + c;
                quote!(own[#slot])
            })
        })
    };
    let mut ball_cols = Vec::new();
    for (gi, lanes) in groups.iter().enumerate() {
        for c in 0..2 {
            let v: Vec<TokenStream> = (0..3)
                .map(|k| {
                    let mut e = match own(6 + k, gi, c) {
                        Some(b) => b,
                        None => quote!(_mm256_setzero_pd()),
                    };
                    for l in 0..3 {
                        if let Some(a) = own(upper(k, l), gi, c) {
                            let p = format_ident!("pdd{}", l);
                            e = quote!(_mm256_sub_pd(#e, _mm256_mul_pd(#a, #p)));
                        }
                    }
                    e
                })
                .collect();
            let (v0, v1, v2) = (&v[0], &v[1], &v[2]);
            let writes: Vec<TokenStream> = lanes
                .iter()
                .enumerate()
                .filter_map(|(l, b)| b.map(|b| (l, b)))
                .flat_map(|(l, b)| {
                    let col = 6 + 2 * b + c;
                    (0..3).map(move |r| {
                        let at = 3 + r + col * ns;
                        let name = format_ident!("col{}", r);
                        quote!(js[#at] = #name[#l];)
                    })
                })
                .collect();
            ball_cols.push(quote! {
                {
                    let (v0, v1, v2) = (#v0, #v1, #v2);
                    let (mut col0, mut col1, mut col2) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
                    store(&mut col0, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv00, v0), _mm256_mul_pd(inv01, v1)), _mm256_mul_pd(inv02, v2)));
                    store(&mut col1, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv01, v0), _mm256_mul_pd(inv11, v1)), _mm256_mul_pd(inv12, v2)));
                    store(&mut col2, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(inv02, v0), _mm256_mul_pd(inv12, v1)), _mm256_mul_pd(inv22, v2)));
                    #(#writes)*
                }
            });
        }
    }
    let own_len = (ng * ns_sums * 2).max(1);

    let helpers = quote! {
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
    };
    let nsq = ns * ns;
    let (platform_rows, jac_start) = (platform_rows(), jacobian_start(ns));
    let rhs_body = quote! {
            #helpers
            #mask
            #(#zeroed)*
            #(#blocks)*
            #(#platform_loads)*
            #(#platform_stmts)*
            #rhs_solve
            #platform_rows
    };
    let jac_body = quote! {
            #helpers
            #mask
            #jac_start
            let mut tmp = [0.0f64; 4];
            let mut own = [_mm256_setzero_pd(); #own_len];
            #(#zeroed)*
            #(#d_zeroed)*
            #(#jac_blocks)*
            #(#jac_platform_loads)*
            #(#jac_platform_stmts)*
            #jac_solve
            #(#platform_cols)*
            let unit = [lu.solve([1.0, 0.0, 0.0]), lu.solve([0.0, 1.0, 0.0]), lu.solve([0.0, 0.0, 1.0])];
            let (inv00, inv01, inv02) = (_mm256_set1_pd(unit[0][0]), _mm256_set1_pd(unit[0][1]), _mm256_set1_pd(unit[0][2]));
            let (inv11, inv12, inv22) = (_mm256_set1_pd(unit[1][1]), _mm256_set1_pd(unit[1][2]), _mm256_set1_pd(unit[2][2]));
            let (pdd0, pdd1, pdd2) = (_mm256_set1_pd(acc[0]), _mm256_set1_pd(acc[1]), _mm256_set1_pd(acc[2]));
            #(#ball_cols)*
    };
    // each twice: for AVX2 and FMA, and the same code where AVX-512VL gives it 32 vector
    // registers instead of 16 (no 512-bit instructions: the same lanes, fewer spills)
    let twice = |(name, name512): (&str, &str), doc: &str, out: TokenStream, body: &TokenStream| {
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
    };
    let rhs_fns = twice(
        ("rhs_avx2", "rhs_avx512"),
        "ẋ with the bearings in AVX2 lanes, four at a time.",
        quote!(dx: &mut [f64; #ns]),
        &rhs_body,
    );
    let jac_fns = twice(
        ("jacobian_lanes", "jacobian_lanes_avx512"),
        "∂f/∂x (column-major) with the bearings in AVX2 lanes, four at a time.",
        quote!(js: &mut [f64; #nsq]),
        &jac_body,
    );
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

        #rhs_fns

        #jac_fns
    };
    LaneCode {
        field_type: quote!([[f64; 4]; #slots]),
        items,
        group_lets: (rhs_lets, jac_lets),
    }
}

#[cfg(test)]
mod tests {
    use crate::mechanics::{Options, derive};

    fn code(cabinets: usize, ball_inertia: bool) -> (String, super::LaneCode) {
        let mut d = derive(Options {
            cabinets,
            ball_inertia,
        });
        let ns = d.state.len();
        let code = super::generate(&mut d, ns);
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

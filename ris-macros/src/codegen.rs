//! Code generation: a type implementing `ris_core::Model` for one N, from the derived
//! equations.
//!
//! Every node of the expression graph becomes one `let` (the graph is already free of
//! common subexpressions). Nodes that depend only on run-time parameters (masses,
//! eccentricity, spacings, damping) are hoisted into a `pre` array computed once when the
//! model is built, so the right-hand side does only state-dependent work. The platform
//! system A p̈ = b is solved numerically (LDLᵀ, `ris_core::linalg::Spd3`); the Jacobians
//! reuse the factorisation: ∂p̈/∂x_j = A⁻¹(∂b/∂x_j − ∂A/∂x_j p̈).
//!
//! This scalar code, every bearing unrolled, is what CPUs without AVX2 and FMA run; the
//! rhs and the state Jacobian also come as lane code (`crate::lanes`), chosen once per
//! model (`ris_core::model::LaneCode`). The parameter Jacobian is emitted once and compiled
//! twice on x86-64, portable and with AVX2, the CPU choosing at run time: the same bits
//! (Rust never fuses a multiply and an add on its own) in fewer, three-operand instructions.

use crate::expr::{Graph, Id, Node, Prim};
use crate::mechanics::Derived;
use crate::spec::Spec;
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use std::collections::{BTreeSet, HashMap};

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

/// What the emitter needs to know about symbols.
struct Ctx<'a> {
    g: &'a Graph,
    dynamic: Vec<bool>,
    /// state and input symbols → the expression that reads them
    inputs: HashMap<Id, TokenStream>,
    /// parameter symbols → index into `params`
    param_index: HashMap<Id, usize>,
    /// hoisted node → index into `pre`
    pre_index: HashMap<Id, usize>,
    /// dynamic products and sums whose parameter-only part is one hoisted value
    splits: HashMap<Id, Split>,
}

/// A dynamic product (sum) as its parameter-only factor (term) times (plus) the rest.
struct Split {
    param: Id,
    rest: Vec<Id>,
}

fn lit(v: f64) -> TokenStream {
    assert!(v.is_finite(), "non-finite constant in generated code");
    let l = Literal::f64_suffixed(v.abs());
    if v < 0.0 { quote!((-#l)) } else { quote!(#l) }
}

impl Ctx<'_> {
    /// How a node is referred to: a literal, `pre[k]`, an input, a parameter, or its slot
    /// `t[k]` in the function's work array.
    fn value(&self, id: Id, hoisted: bool, slots: &Slots) -> TokenStream {
        if let Some(c) = self.g.as_const(id) {
            return lit(c);
        }
        if let Some(k) = slots.get(&id) {
            return quote!(t[#k]);
        }
        if hoisted && let Some(k) = self.pre_index.get(&id) {
            return quote!(pre[#k]);
        }
        if let Some(t) = self.inputs.get(&id) {
            return t.clone();
        }
        if !hoisted && let Some(k) = self.param_index.get(&id) {
            return quote!(params[#k]);
        }
        panic!("node {id} used before it was computed")
    }

    /// The expression of one node in terms of its children.
    fn expr(&self, id: Id, hoisted: bool, slots: &Slots) -> TokenStream {
        let v = |c: Id| self.value(c, hoisted, slots);
        let split = if hoisted { self.splits.get(&id) } else { None };
        let regrouped: Option<Vec<Id>> = split.map(|sp| {
            std::iter::once(sp.param)
                .chain(sp.rest.iter().copied())
                .collect()
        });
        match self.g.node(id) {
            Node::Const(_) | Node::Sym(_) => v(id),
            Node::Add(ts) => {
                let ts: &[Id] = regrouped.as_deref().unwrap_or(ts);
                let parts: Vec<TokenStream> = ts.iter().map(|t| v(*t)).collect();
                quote!(#(#parts)+*)
            }
            Node::Mul(fs) => {
                let fs: &[Id] = regrouped.as_deref().unwrap_or(fs);
                let mut coef = 1.0;
                let mut num = Vec::new();
                let mut den = Vec::new();
                for f in fs.iter() {
                    match self.g.node(*f) {
                        Node::Const(b) => coef *= f64::from_bits(*b),
                        Node::Pow(b, k) if *k < 0 && !self.is_ref(*f, hoisted) => {
                            den.push(power(v(*b), -k))
                        }
                        _ => num.push(v(*f)),
                    }
                }
                let prod = product(&num);
                let num = if num.is_empty() {
                    lit(coef)
                } else if coef == 1.0 {
                    prod
                } else if coef == -1.0 {
                    quote!(-(#prod))
                } else {
                    let c = lit(coef);
                    quote!(#c * #prod)
                };
                if den.is_empty() {
                    num
                } else {
                    let den = product(&den);
                    quote!((#num) / (#den))
                }
            }
            Node::Pow(b, k) => {
                if *k > 0 {
                    power(v(*b), *k)
                } else {
                    let p = power(v(*b), -k);
                    quote!(1.0f64 / (#p))
                }
            }
            Node::Sqrt(a) => {
                let a = v(*a);
                quote!(#a.sqrt())
            }
            Node::Sin(a) => {
                let a = v(*a);
                quote!(#a.sin())
            }
            Node::Cos(a) => {
                let a = v(*a);
                quote!(#a.cos())
            }
            Node::Prim(p, a) => {
                let m = format_ident!("{}", p.method());
                let a = v(*a);
                quote!(kern.#m(#a))
            }
        }
    }

    /// Whether a node is read from somewhere rather than computed inline.
    fn is_ref(&self, id: Id, hoisted: bool) -> bool {
        (hoisted && self.pre_index.contains_key(&id)) || self.inputs.contains_key(&id)
    }

    /// Statements computing `roots` in a state-dependent function, into the work array `t`
    /// (one array rather than thousands of nested `let` scopes, which overflow LLVM's
    /// debug-info builder).
    fn body(&self, roots: &[Id]) -> (Vec<TokenStream>, Slots) {
        let needed = self.needed(roots);
        let mut slots = Slots::new();
        let mut stmts = Vec::new();
        self.body_into(roots, &needed, &mut slots, &mut stmts);
        (stmts, slots)
    }

    /// The state-dependent nodes that computing `roots` needs.
    fn needed(&self, roots: &[Id]) -> BTreeSet<Id> {
        self.g
            .topological(roots)
            .into_iter()
            .filter(|id| self.dynamic[*id as usize])
            .collect()
    }

    /// Appends to `stmts` the statements computing those of `roots` (and their
    /// dependencies) not yet in `slots`. Sin/cos and k/dk pairs are fused when `needed`
    /// (everything the whole function computes) holds both.
    fn body_into(
        &self,
        roots: &[Id],
        needed: &BTreeSet<Id>,
        slots: &mut Slots,
        stmts: &mut Vec<TokenStream>,
    ) {
        let order = self.g.topological(roots);
        for id in order {
            if !self.dynamic[id as usize]
                || self.inputs.contains_key(&id)
                || slots.contains_key(&id)
            {
                continue;
            }
            // sin and cos of one argument: one sin_cos
            if let Node::Sin(a) | Node::Cos(a) = *self.g.node(id) {
                let other = self.g.find(&match self.g.node(id) {
                    Node::Sin(_) => Node::Cos(a),
                    _ => Node::Sin(a),
                });
                if let Some(o) = other.filter(|o| needed.contains(o)) {
                    let (sn, cs) = if matches!(self.g.node(id), Node::Sin(_)) {
                        (id, o)
                    } else {
                        (o, id)
                    };
                    let av = self.value(a, true, slots);
                    let (ks, kc) = (slots.len(), slots.len() + 1);
                    slots.insert(sn, ks);
                    slots.insert(cs, kc);
                    stmts.push(quote!((t[#ks], t[#kc]) = #av.sin_cos();));
                    continue;
                }
            }
            // k(ρ) and dk/dρ of one argument: one call sharing the square root
            if let Node::Prim(p @ (Prim::K | Prim::DkDrho), a) = *self.g.node(id) {
                let other = self.g.find(&Node::Prim(
                    if p == Prim::K { Prim::DkDrho } else { Prim::K },
                    a,
                ));
                if let Some(o) = other.filter(|o| needed.contains(o)) {
                    let (kk, dk) = if p == Prim::K { (id, o) } else { (o, id) };
                    let av = self.value(a, true, slots);
                    let (s1, s2) = (slots.len(), slots.len() + 1);
                    slots.insert(kk, s1);
                    slots.insert(dk, s2);
                    stmts.push(quote!((t[#s1], t[#s2]) = kern.k_dk(#av);));
                    continue;
                }
            }
            let e = self.expr(id, true, slots);
            let k = slots.len();
            slots.insert(id, k);
            stmts.push(quote!(t[#k] = #e;));
        }
    }
}

/// Node → slot in a function's work array.
type Slots = HashMap<Id, usize>;

/// `let mut t = [0.0; K];` for a body with these slots.
fn work_array(slots: &Slots) -> TokenStream {
    let k = slots.len().max(1);
    quote!(let mut t = [0.0f64; #k];)
}

/// a * b * c (quote's `#(..)sep*` cannot take `*` as the separator).
fn product(items: &[TokenStream]) -> TokenStream {
    let mut it = items.iter();
    let first = it.next().cloned().unwrap_or_else(|| quote!(1.0f64));
    it.fold(first, |acc, x| quote!(#acc * #x))
}

fn power(b: TokenStream, k: i32) -> TokenStream {
    match k {
        1 => b,
        2 => quote!(#b * #b),
        3 => quote!(#b * #b * #b),
        _ => quote!(#b.powi(#k)),
    }
}

/// The upper triangle of the 3×3 mass matrix, in the order of `Derived::mass` entries used.
pub(crate) const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// A's upper triangle (in [`UPPER`]'s order) then b: the nine entries of A p̈ = b.
pub(crate) fn entries(mass: &[[Id; 3]; 3], forcing: [Id; 3]) -> Vec<Id> {
    UPPER
        .iter()
        .map(|(a, b)| mass[*a][*b])
        .chain(forcing)
        .collect()
}

/// ∂root/∂var for every root (rows) and var (columns).
pub(crate) fn gradients(g: &mut Graph, roots: &[Id], vars: &[Id]) -> Vec<Vec<Id>> {
    roots
        .iter()
        .map(|r| vars.iter().map(|v| g.diff(*r, *v)).collect())
        .collect()
}

/// The start of a column-major state Jacobian `js`: zero, but for ∂ẋ_k/∂x_{k+3} = 1 (the
/// platform's positions are rates of its velocities).
pub(crate) fn jacobian_start(ns: usize) -> TokenStream {
    quote! {
        js.fill(0.0);
        js[3 * #ns] = 1.0;
        js[1 + 4 * #ns] = 1.0;
        js[2 + 5 * #ns] = 1.0;
    }
}

/// ẋ's platform rows from the state and the solved accelerations `acc`.
pub(crate) fn platform_rows() -> TokenStream {
    quote! {
        dx[0] = x[3];
        dx[1] = x[4];
        dx[2] = x[5];
        dx[3] = acc[0];
        dx[4] = acc[1];
        dx[5] = acc[2];
    }
}

/// The position of A_kl (either triangle) in [`UPPER`].
pub(crate) fn upper(k: usize, l: usize) -> usize {
    UPPER
        .iter()
        .position(|e| *e == (k.min(l), k.max(l)))
        .expect("upper triangle")
}

/// One column of the platform rows of a Jacobian: solves A c = ∂b/∂ξ − (∂A/∂ξ) p̈ and stores
/// c in rows 3..6 of the column-major array `out` from `offset` (compile-time indices).
fn solve_column(
    g: &Graph,
    v: &dyn Fn(Id) -> TokenStream,
    db: [Id; 3],
    da: [Id; 6],
    out: &proc_macro2::Ident,
    offset: usize,
) -> TokenStream {
    let nonzero = |id: Id| (!g.is_zero(id)).then(|| v(id));
    solve_column_with(|k| nonzero(db[k]), |e| nonzero(da[e]), out, offset)
}

/// [`solve_column`] given the entries of ∂b/∂ξ (`db(k)`, k = 0..3) and of ∂A/∂ξ's upper
/// triangle (`da(e)`, e indexing [`UPPER`]) as code, `None` where zero.
pub(crate) fn solve_column_with(
    db: impl Fn(usize) -> Option<TokenStream>,
    da: impl Fn(usize) -> Option<TokenStream>,
    out: &proc_macro2::Ident,
    offset: usize,
) -> TokenStream {
    let rows: Vec<TokenStream> = (0..3)
        .map(|k| {
            let mut terms: Vec<TokenStream> = db(k).into_iter().collect();
            for l in 0..3 {
                if let Some(a) = da(upper(k, l)) {
                    terms.push(quote!(-((#a) * acc[#l])));
                }
            }
            if terms.is_empty() {
                quote!(0.0f64)
            } else {
                quote!(#(#terms)+*)
            }
        })
        .collect();
    let (r0, r1, r2) = (&rows[0], &rows[1], &rows[2]);
    let (i3, i4, i5) = (3 + offset, 4 + offset, 5 + offset);
    quote! {
        let c = lu.solve([#r0, #r1, #r2]);
        #out[#i3] = c[0];
        #out[#i4] = c[1];
        #out[#i5] = c[2];
    }
}

/// `{base}_fixed` (into an n × cols matrix), which runs `{base}_portable` (the column-major
/// `body`, writing `js` for the state Jacobian and `os` otherwise) or, where the CPU has
/// AVX2, the same code compiled for it: the same bits in fewer instructions (the
/// three-operand forms need no register copies), since Rust never fuses multiply-adds.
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

/// Generates the model type.
pub fn generate(spec: &Spec, d: &mut Derived) -> (TokenStream, Sizes) {
    let n = d.bearings();
    let ns = d.state.len();
    let lane_code = crate::lanes::generate(d, ns);
    let upper = UPPER;
    // derivatives
    let states = d.state.clone();
    let mass_u: Vec<Id> = upper.iter().map(|(a, b)| d.mass[*a][*b]).collect();
    let forcing = d.forcing;
    let rates: Vec<Id> = d.ball_rates.iter().flatten().copied().collect();
    let g = &mut d.g;
    let d_f = gradients(g, &forcing, &states);
    let d_a = gradients(g, &mass_u, &states);
    let d_r = gradients(g, &rates, &states);
    let mut pj_syms: Vec<Id> = d.sym.bowl.to_vec();
    pj_syms.extend(&d.sym.damping);
    let pf = gradients(g, &forcing, &pj_syms);
    let pa = gradients(g, &mass_u, &pj_syms);
    // every root of every function
    let rhs_roots: Vec<Id> = mass_u
        .iter()
        .chain(&forcing)
        .chain(&rates)
        .copied()
        .collect();
    let mut jac_roots = rhs_roots.clone();
    jac_roots.extend(d_f.iter().flatten());
    jac_roots.extend(d_a.iter().flatten());
    jac_roots.extend(d_r.iter().flatten());
    let mut pj_roots = rhs_roots.clone();
    pj_roots.extend(pf.iter().flatten());
    pj_roots.extend(pa.iter().flatten());
    let energy_roots = vec![d.kinetic, d.potential];

    // the parameter-only part of each state-dependent product or sum becomes one value
    let mut all_roots = jac_roots.clone();
    all_roots.extend(&pj_roots);
    all_roots.extend(&energy_roots);
    let mut splits: HashMap<Id, Split> = HashMap::new();
    for id in g.topological(&all_roots) {
        if g.is_param_only(id) {
            continue;
        }
        match g.node(id).clone() {
            Node::Mul(fs) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = fs.iter().partition(|f| g.is_param_only(**f));
                let coef = p.iter().filter_map(|f| g.as_const(*f)).product::<f64>();
                let nonconst = p.iter().filter(|f| g.as_const(**f).is_none()).count();
                if nonconst >= 2 || (nonconst == 1 && coef.abs() != 1.0) {
                    let param = g.mul(p);
                    splits.insert(id, Split { param, rest });
                }
            }
            Node::Add(ts) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = ts.iter().partition(|t| g.is_param_only(**t));
                if p.len() >= 2 {
                    let param = g.add(p);
                    splits.insert(id, Split { param, rest });
                }
            }
            _ => {}
        }
    }
    let g = &d.g;

    // classify nodes: dynamic = depends on the state, the input, or a bowl primitive
    let mut inputs: HashMap<Id, TokenStream> = HashMap::new();
    for (k, s) in states.iter().enumerate() {
        inputs.insert(*s, quote!(x[#k]));
    }
    inputs.insert(d.sym.ag[0], quote!(ag[0]));
    inputs.insert(d.sym.ag[1], quote!(ag[1]));
    let mut dynamic = vec![false; g.node_count()];
    for id in 0..g.node_count() as Id {
        dynamic[id as usize] = inputs.contains_key(&id)
            || matches!(g.node(id), Node::Prim(..))
            || g.children(id).iter().any(|c| dynamic[*c as usize]);
    }
    let param_index: HashMap<Id, usize> = d
        .sym
        .params
        .iter()
        .enumerate()
        .map(|(k, p)| (*p, k))
        .collect();

    // every root of every function
    let rhs_roots: Vec<Id> = mass_u
        .iter()
        .chain(&forcing)
        .chain(&rates)
        .copied()
        .collect();
    let mut jac_roots = rhs_roots.clone();
    jac_roots.extend(d_f.iter().flatten());
    jac_roots.extend(d_a.iter().flatten());
    jac_roots.extend(d_r.iter().flatten());
    let mut pj_roots = rhs_roots.clone();
    pj_roots.extend(pf.iter().flatten());
    pj_roots.extend(pa.iter().flatten());
    let energy_roots = vec![d.kinetic, d.potential];
    // parameter-only nodes that a dynamic node (or a root) reads: hoisted
    let mut hoist = BTreeSet::new();
    for roots in [&jac_roots, &pj_roots, &energy_roots] {
        for id in g.topological(roots) {
            let is_param_only = !dynamic[id as usize] && g.as_const(id).is_none();
            if is_param_only && roots.contains(&id) {
                hoist.insert(id);
            }
            if dynamic[id as usize] {
                let children = match splits.get(&id) {
                    Some(sp) => std::iter::once(sp.param)
                        .chain(sp.rest.iter().copied())
                        .collect(),
                    None => g.children(id),
                };
                for c in children {
                    if !dynamic[c as usize] && g.as_const(c).is_none() {
                        hoist.insert(c);
                    }
                }
            }
        }
    }
    let pre_index: HashMap<Id, usize> = hoist.iter().enumerate().map(|(k, id)| (*id, k)).collect();
    let ctx = Ctx {
        g,
        dynamic,
        inputs,
        param_index,
        pre_index,
        splits,
    };
    let npre = hoist.len();

    // precompute: parameter-only values
    let hoisted: Vec<Id> = hoist.iter().copied().collect();
    let pre_order = g.topological(&hoisted);
    let mut pre_slots = Slots::new();
    let mut pre_lets = Vec::new();
    for id in pre_order {
        if g.as_const(id).is_some() || ctx.param_index.contains_key(&id) {
            continue;
        }
        let e = ctx.expr(id, false, &pre_slots);
        let k = pre_slots.len();
        pre_slots.insert(id, k);
        pre_lets.push(quote!(t[#k] = #e;));
    }
    let pre_work = work_array(&pre_slots);
    let pre_stores: Vec<TokenStream> = hoisted
        .iter()
        .enumerate()
        .map(|(k, id)| {
            let v = ctx.value(*id, false, &pre_slots);
            quote!(pre[#k] = #v;)
        })
        .collect();

    let solve_platform = |slots: &Slots| {
        let v = |id: Id| ctx.value(id, true, slots);
        let m: Vec<TokenStream> = mass_u.iter().map(|id| v(*id)).collect();
        let (m00, m01, m02, m11, m12, m22) = (&m[0], &m[1], &m[2], &m[3], &m[4], &m[5]);
        let f: Vec<TokenStream> = forcing.iter().map(|id| v(*id)).collect();
        let (f0, f1, f2) = (&f[0], &f[1], &f[2]);
        quote! {
            let lu = ::ris_core::__private::Spd3::factor([[#m00, #m01, #m02], [#m01, #m11, #m12], [#m02, #m12, #m22]]);
            let acc = lu.solve([#f0, #f1, #f2]);
        }
    };

    // --- rhs
    let (rhs_lets, rhs_slots) = ctx.body(&rhs_roots);
    let rhs_work = work_array(&rhs_slots);
    let rhs_solve = solve_platform(&rhs_slots);
    let v = |id: Id| ctx.value(id, true, &rhs_slots);
    let rate_stores: Vec<TokenStream> = rates
        .iter()
        .enumerate()
        .map(|(k, id)| {
            let row = 6 + k;
            let e = v(*id);
            quote!(dx[#row] = #e;)
        })
        .collect();

    // --- state Jacobian: the rhs part first (for p̈), then column by column, each
    // column's derivatives computed just before they are solved for and stored, so that
    // few values stay live across the function
    let jac_needed = ctx.needed(&jac_roots);
    let mut jac_slots = Slots::new();
    let mut jac_lets = Vec::new();
    ctx.body_into(&rhs_roots, &jac_needed, &mut jac_slots, &mut jac_lets);
    let jac_solve = solve_platform(&jac_slots);
    let mut sparsity: Vec<(u16, u16)> = vec![(0, 3), (1, 4), (2, 5)];
    let mut jac_cols = Vec::new();
    for j in 0..ns {
        let mut roots: Vec<Id> = (0..3).map(|p| d_f[p][j]).collect();
        roots.extend((0..6).map(|e| d_a[e][j]));
        roots.extend(d_r.iter().map(|row| row[j]));
        let mut stmts = Vec::new();
        ctx.body_into(&roots, &jac_needed, &mut jac_slots, &mut stmts);
        let v = |id: Id| ctx.value(id, true, &jac_slots);
        let any = (0..3).any(|p| !g.is_zero(d_f[p][j])) || (0..6).any(|e| !g.is_zero(d_a[e][j]));
        let mut col = quote!(#(#stmts)*);
        if any {
            let db = [0, 1, 2].map(|p| d_f[p][j]);
            let da = [0, 1, 2, 3, 4, 5].map(|e| d_a[e][j]);
            col.extend(solve_column(g, &v, db, da, &format_ident!("js"), j * ns));
            for r in 3..6 {
                sparsity.push((r as u16, j as u16));
            }
        }
        for (k, row) in d_r.iter().enumerate() {
            if !g.is_zero(row[j]) {
                let e = v(row[j]);
                let r = 6 + k;
                let at = r + j * ns;
                col.extend(quote!(js[#at] = #e;));
                sparsity.push((r as u16, j as u16));
            }
        }
        jac_cols.push(col);
    }
    let jac_work = work_array(&jac_slots);
    sparsity.sort_unstable();
    let nnz = sparsity.len();
    let sparsity_tokens: Vec<TokenStream> =
        sparsity.iter().map(|(r, c)| quote!((#r, #c))).collect();

    // --- parameter Jacobian
    let (pj_lets, pj_slots) = ctx.body(&pj_roots);
    let pj_work = work_array(&pj_slots);
    let pj_solve = solve_platform(&pj_slots);
    let v = |id: Id| ctx.value(id, true, &pj_slots);
    let npj = pj_syms.len();
    let mut pj_cols = Vec::new();
    for k in 0..npj {
        let db = [0, 1, 2].map(|p| pf[p][k]);
        let da = [0, 1, 2, 3, 4, 5].map(|e| pa[e][k]);
        pj_cols.push(solve_column(g, &v, db, da, &format_ident!("os"), k * ns));
    }
    let mut pj_names: Vec<String> = ["radius", "slope", "lip_radius", "lip_stiffness"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    pj_names.extend((1..=n).map(|i| format!("damping_{i}")));

    // --- energy
    let (en_lets, en_slots) = ctx.body(&energy_roots);
    let en_work = work_array(&en_slots);
    let v = |id: Id| ctx.value(id, true, &en_slots);
    let (ek, ep) = (v(d.kinetic), v(d.potential));

    let sizes = Sizes {
        graph_nodes: g.node_count(),
        rhs_lets: rhs_lets.len(),
        jacobian_lets: jac_slots.len(),
        precomputed: npre,
        jacobian_nonzeros: nnz,
        lane_group_lets: lane_code.group_lets,
    };

    let Spec {
        attrs,
        vis,
        name,
        cabinets,
        ball_inertia,
        ..
    } = spec;
    let np = d.sym.params.len();
    let param_names: Vec<String> = d
        .sym
        .params
        .iter()
        .map(|p| g.symbols[g.sym_index(*p).unwrap() as usize].name.clone())
        .collect();
    let graph_nodes = g.node_count();
    let ball_params = if *ball_inertia {
        quote! {
            params[6 + #n] = sys.balls.mass_kg;
            params[7 + #n] = sys.balls.radius_m;
        }
    } else {
        let msg = format!(
            "the compiled model for N = {cabinets} ({name}) treats the balls as massless (Eq. 11); give them mass with a model compiled by ris_model! with ball_inertia = true"
        );
        quote! {
            if sys.balls.mass_kg > 0.0 {
                return Err(::ris_core::__private::Error::invalid("balls.mass_kg", #msg));
            }
        }
    };
    let doc = format!(
        "The RIS array with N = {cabinets} cabinets ({n} bearings, {ns} states){}, its equations of motion derived from the Lagrangian by `ris_model!`.",
        if *ball_inertia {
            " with ball mass and rotational inertia"
        } else {
            ""
        }
    );
    let model_name = if *ball_inertia {
        "compiled-ball-inertia"
    } else {
        "compiled"
    };
    let jac_start = jacobian_start(ns);
    let jac_fns = dispatched(
        "jacobian",
        "∂f/∂x into a dense n × n matrix (entries outside [`Self::JACOBIAN_SPARSITY`] are zero).",
        (ns, ns),
        "Jacobian must be n × n",
        quote! {
            let pre = &self.pre;
            let kern = &self.kern;
            #jac_work
            #(#jac_lets)*
            #jac_solve
            #jac_start
            #(#jac_cols)*
        },
        true,
    );
    let pj_fns = dispatched(
        "param_jacobian",
        "∂f/∂p for p in [`Self::PARAM_JACOBIAN_NAMES`] (n × that many).",
        (ns, npj),
        "parameter Jacobian must be n × p",
        quote! {
            let pre = &self.pre;
            let kern = &self.kern;
            #pj_work
            #(#pj_lets)*
            #pj_solve
            os.fill(0.0);
            #(#pj_cols)*
        },
        false,
    );
    let platform_rows = platform_rows();
    let crate::lanes::LaneCode {
        field_type: lane_field,
        items: lane_items,
        ..
    } = lane_code;
    let tokens = quote! {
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

        #[allow(clippy::all, clippy::pedantic, clippy::nursery, unused_parens, unused_variables)]
        impl #name {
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
                params[0] = sys.cabinet_mass_kg;
                params[1] = sys.gravity_m_per_s2;
                params[2] = sys.ex_m;
                params[3] = sys.ey_m;
                params[4] = sys.plank_spacing_m;
                params[5] = sys.bearing_spacing_m;
                params[6..6 + #n].copy_from_slice(&geom.damping);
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
                #pre_work
                #(#pre_lets)*
                #(#pre_stores)*
                pre
            }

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

            /// Which code [`Self::rhs_fixed`] and [`Self::jacobian_fixed`] run on this CPU.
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

            /// [`Self::rhs_fixed`] for any CPU: every bearing unrolled, scalar.
            #[doc(hidden)]
            #[inline]
            pub fn rhs_portable(&self, x: &[f64; #ns], ag: [f64; 2], dx: &mut [f64; #ns]) {
                let pre = &self.pre;
                let kern = &self.kern;
                #rhs_work
                #(#rhs_lets)*
                #rhs_solve
                #platform_rows
                #(#rate_stores)*
            }

            #lane_items

            #jac_fns

            #pj_fns

            /// [kinetic, potential] energy relative to the floor (J), from the derived T and V.
            pub fn energy_fixed(&self, x: &[f64; #ns]) -> [f64; 2] {
                let pre = &self.pre;
                let kern = &self.kern;
                #en_work
                #(#en_lets)*
                [#ek, #ep]
            }
        }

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
    };
    (tokens, sizes)
}

#[cfg(test)]
mod size_probe {
    #[test]
    fn print_sizes() {
        for n in [1, 2, 8] {
            let spec: crate::spec::Spec =
                syn::parse_str(&format!("struct A; cabinets = {n};")).unwrap();
            let t = std::time::Instant::now();
            let mut d = crate::mechanics::derive(crate::mechanics::Options {
                cabinets: n,
                ball_inertia: false,
            });
            let t1 = t.elapsed();
            let (ts, sizes) = super::generate(&spec, &mut d);
            eprintln!(
                "N={n}: derive {:?} total {:?} {sizes:?} bytes {}",
                t1,
                t.elapsed(),
                ts.to_string().len()
            );
        }
    }
}

//! The scalar backend: plain `f64` code, every bearing unrolled. It writes the model's
//! construction (the hoisted values, from `params`) and the code CPUs without AVX2 and FMA
//! run: the rhs, the state and parameter Jacobians and the energy.
//!
//! Every node of the expression graph is computed once (the graph is already free of
//! common subexpressions), into a slot `t[k]` of the function's work array: one array
//! rather than thousands of nested `let` scopes, which overflow LLVM's debug-info builder.
//! The platform system A p̈ = b is solved numerically (LDLᵀ, `Spd3`); the Jacobians reuse
//! the factorisation: ∂p̈/∂x_j = A⁻¹(∂b/∂x_j − ∂A/∂x_j p̈).

use crate::emit::{
    Kernel, Offset, factor_and_solve, jacobian_start, lit, platform_rows, solve_column,
};
use crate::expr::{Graph, Id, Node, Prim};
use crate::plan::{Array, Plan};
use proc_macro2::TokenStream;
use quote::{format_ident, quote};
use std::collections::{BTreeSet, HashMap};

/// Node → slot in a function's work array.
pub type Slots = HashMap<Id, usize>;

/// Writes scalar statements computing nodes from the values bound to others.
pub struct Scalar<'a> {
    g: &'a Graph,
    /// The run-time code's plan; `None` for construction code, which computes every node.
    plan: Option<&'a Plan>,
    /// Nodes read rather than computed: inputs, hoisted values or parameters.
    bound: HashMap<Id, TokenStream>,
}

impl<'a> Scalar<'a> {
    /// Run-time code: the dynamic nodes of `plan`, reading `bound`.
    pub fn run_time(g: &'a Graph, plan: &'a Plan, bound: HashMap<Id, TokenStream>) -> Self {
        Self {
            g,
            plan: Some(plan),
            bound,
        }
    }

    /// Construction code: every node from the parameters and symbols in `bound`.
    pub fn construction(g: &'a Graph, bound: HashMap<Id, TokenStream>) -> Self {
        Self {
            g,
            plan: None,
            bound,
        }
    }

    /// How a node is read: a literal, its slot `t[k]`, or its bound value.
    pub fn value(&self, id: Id, slots: &Slots) -> TokenStream {
        if let Some(c) = self.g.as_const(id) {
            return lit(c);
        }
        if let Some(k) = slots.get(&id) {
            return quote!(t[#k]);
        }
        match self.bound.get(&id) {
            Some(t) => t.clone(),
            None => panic!("node {id} used before it was computed"),
        }
    }

    /// The expression of one node in terms of its operands.
    fn expr(&self, id: Id, slots: &Slots) -> TokenStream {
        let v = |c: Id| self.value(c, slots);
        let operands = match self.plan {
            Some(plan) => plan.operands(self.g, id),
            None => self.g.children(id),
        };
        match self.g.node(id) {
            Node::Const(_) | Node::Sym(_) => v(id),
            Node::Add(_) => {
                let parts: Vec<TokenStream> = operands.iter().map(|t| v(*t)).collect();
                quote!(#(#parts)+*)
            }
            Node::Mul(_) => self.product_of(&operands, slots),
            Node::Pow(b, k) if *k > 0 => power(v(*b), *k),
            Node::Pow(b, k) => {
                let p = power(v(*b), -k);
                quote!(1.0f64 / (#p))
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
                let m = Kernel::Prim(*p).method();
                let a = v(*a);
                quote!(kern.#m(#a))
            }
        }
    }

    /// A product: its constants as one coefficient, and its computed negative powers as
    /// a denominator.
    fn product_of(&self, factors: &[Id], slots: &Slots) -> TokenStream {
        let mut coef = 1.0;
        let (mut num, mut den) = (Vec::new(), Vec::new());
        for f in factors {
            match self.g.node(*f) {
                Node::Const(b) => coef *= f64::from_bits(*b),
                Node::Pow(b, k) if *k < 0 && !self.bound.contains_key(f) => {
                    den.push(power(self.value(*b, slots), -k))
                }
                _ => num.push(self.value(*f, slots)),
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

    /// The dynamic nodes that computing `roots` needs.
    fn needed(&self, roots: &[Id]) -> BTreeSet<Id> {
        let plan = self.plan.expect("run-time code");
        let order = self.g.topological(roots).into_iter();
        order.filter(|id| plan.is_dynamic(*id)).collect()
    }

    /// Statements computing `roots` at run time, and the slots they fill.
    pub fn body(&self, roots: &[Id]) -> (Vec<TokenStream>, Slots) {
        let needed = self.needed(roots);
        let mut slots = Slots::new();
        let mut stmts = Vec::new();
        self.body_into(roots, &needed, &mut slots, &mut stmts);
        (stmts, slots)
    }

    /// Appends to `stmts` the statements computing those of `roots` (and their dynamic
    /// dependencies) not yet in `slots`. Sin/cos and k/dk pairs are computed together when
    /// `needed` (everything the whole function computes) holds both.
    pub fn body_into(
        &self,
        roots: &[Id],
        needed: &BTreeSet<Id>,
        slots: &mut Slots,
        stmts: &mut Vec<TokenStream>,
    ) {
        let plan = self.plan.expect("run-time code");
        for id in self.g.topological(roots) {
            if !plan.is_dynamic(id) || self.bound.contains_key(&id) || slots.contains_key(&id) {
                continue;
            }
            if let Some(pair) = self.pair(id, needed, slots) {
                stmts.push(pair);
                continue;
            }
            let e = self.expr(id, slots);
            let k = slots.len();
            slots.insert(id, k);
            stmts.push(quote!(t[#k] = #e;));
        }
    }

    /// `id` with its partner of the same argument, if `needed` holds it: sin and cos as
    /// one `sin_cos`, k(ρ) and dk/dρ as one kernel call sharing the square root.
    fn pair(&self, id: Id, needed: &BTreeSet<Id>, slots: &mut Slots) -> Option<TokenStream> {
        let g = self.g;
        let (first, second, arg, call) = match *g.node(id) {
            Node::Sin(a) => (id, g.find(&Node::Cos(a))?, a, quote!(sin_cos())),
            Node::Cos(a) => (g.find(&Node::Sin(a))?, id, a, quote!(sin_cos())),
            Node::Prim(p @ (Prim::K | Prim::DkDrho), a) => {
                let other = if p == Prim::K { Prim::DkDrho } else { Prim::K };
                let o = g.find(&Node::Prim(other, a))?;
                let (k, dk) = if p == Prim::K { (id, o) } else { (o, id) };
                let m = Kernel::KDk.method();
                (k, dk, a, quote!(#m))
            }
            _ => return None,
        };
        let partner = if first == id { second } else { first };
        if !needed.contains(&partner) {
            return None;
        }
        let av = self.value(arg, slots);
        let (s1, s2) = (slots.len(), slots.len() + 1);
        slots.insert(first, s1);
        slots.insert(second, s2);
        Some(match g.node(id) {
            Node::Sin(_) | Node::Cos(_) => quote!((t[#s1], t[#s2]) = #av.#call;),
            _ => quote!((t[#s1], t[#s2]) = kern.#call(#av);),
        })
    }

    /// Statements computing `targets` when the model is built, and the slots they fill.
    pub fn construction_body(&self, targets: &[Id]) -> (Vec<TokenStream>, Slots) {
        let mut slots = Slots::new();
        let mut stmts = Vec::new();
        for id in self.g.topological(targets) {
            if self.g.as_const(id).is_some() || self.bound.contains_key(&id) {
                continue;
            }
            let e = self.expr(id, &slots);
            let k = slots.len();
            slots.insert(id, k);
            stmts.push(quote!(t[#k] = #e;));
        }
        (stmts, slots)
    }
}

/// `let mut t = [0.0; K];` for a body with these slots.
pub fn work_array(slots: &Slots) -> TokenStream {
    let k = slots.len().max(1);
    quote!(let mut t = [0.0f64; #k];)
}

/// a * b * c (quote's `#(..)sep*` cannot take `*` as the separator).
fn product(items: &[TokenStream]) -> TokenStream {
    let mut it = items.iter();
    let first = it.next().cloned().unwrap_or_else(|| quote!(1.0f64));
    it.fold(first, |acc, x| quote!(#acc * #x))
}

/// b^k for k ≥ 1.
fn power(b: TokenStream, k: i32) -> TokenStream {
    match k {
        1 => b,
        2 => quote!(#b * #b),
        3 => quote!(#b * #b * #b),
        _ => quote!(#b.powi(#k)),
    }
}

/// The scalar code of a model, function bodies to be placed by the model stage.
pub struct ScalarCode {
    /// `precompute`: the hoisted values into `pre`.
    pub precompute: TokenStream,
    /// `rhs_portable`.
    pub rhs: TokenStream,
    /// `jacobian_portable`.
    pub jacobian: TokenStream,
    /// Structurally nonzero entries (row, column) of ∂f/∂x, sorted.
    pub sparsity: Vec<(u16, u16)>,
    /// `param_jacobian_portable`.
    pub param_jacobian: TokenStream,
    /// `energy_fixed`.
    pub energy: TokenStream,
    /// Statements in the rhs, and slots in the state Jacobian.
    pub lets: (usize, usize),
}

/// The scalar code of `array`, whose run-time parameters are `params` and states `ns`.
pub fn generate(g: &Graph, array: &Array, params: &[Id], ns: usize) -> ScalarCode {
    let plan = &array.plan;
    let mut bound: HashMap<Id, TokenStream> = HashMap::new();
    for (k, p) in params.iter().enumerate() {
        bound.insert(*p, quote!(params[#k]));
    }
    let precompute = precompute(&Scalar::construction(g, bound), &plan.statics);
    let mut bound: HashMap<Id, TokenStream> = HashMap::new();
    for (k, id) in plan.statics.iter().enumerate() {
        bound.insert(*id, quote!(pre[#k]));
    }
    bound.extend(inputs(array));
    let s = Scalar::run_time(g, plan, bound);
    let (rhs, rhs_lets) = rhs(&s, array);
    let (jacobian, sparsity, jacobian_lets) = jacobian(&s, array, ns);
    ScalarCode {
        precompute,
        rhs,
        jacobian,
        sparsity,
        param_jacobian: param_jacobian(&s, array, ns),
        energy: energy(&s, array),
        lets: (rhs_lets, jacobian_lets),
    }
}

/// The state `x[k]` and the floor's acceleration `ag`, as the run-time code reads them.
fn inputs(array: &Array) -> Vec<(Id, TokenStream)> {
    let states = array.states.iter().enumerate();
    let mut inputs: Vec<(Id, TokenStream)> = states.map(|(k, s)| (*s, quote!(x[#k]))).collect();
    inputs.push((array.ag[0], quote!(ag[0])));
    inputs.push((array.ag[1], quote!(ag[1])));
    inputs
}

/// The hoisted values, computed from `params` into `pre`.
fn precompute(s: &Scalar, statics: &[Id]) -> TokenStream {
    let (lets, slots) = s.construction_body(statics);
    let work = work_array(&slots);
    let stores = statics.iter().enumerate().map(|(k, id)| {
        let v = s.value(*id, &slots);
        quote!(pre[#k] = #v;)
    });
    quote! {
        #work
        #(#lets)*
        #(#stores)*
    }
}

/// A p̈ = b factored and solved, reading A and b from `slots`.
fn solve_platform(s: &Scalar, array: &Array, slots: &Slots) -> TokenStream {
    let entries: Vec<TokenStream> = (array.mass.iter().chain(&array.forcing))
        .map(|id| s.value(*id, slots))
        .collect();
    factor_and_solve(&entries)
}

/// `rhs_portable`'s body, and its number of statements.
fn rhs(s: &Scalar, array: &Array) -> (TokenStream, usize) {
    let (lets, slots) = s.body(&array.rhs_roots());
    let work = work_array(&slots);
    let solve = solve_platform(s, array, &slots);
    let platform_rows = platform_rows();
    let rate_stores = array.rates.iter().enumerate().map(|(k, id)| {
        let row = 6 + k;
        let e = s.value(*id, &slots);
        quote!(dx[#row] = #e;)
    });
    let body = quote! {
        let pre = &self.pre;
        let kern = &self.kern;
        #work
        #(#lets)*
        #solve
        #platform_rows
        #(#rate_stores)*
    };
    (body, lets.len())
}

/// `jacobian_portable`'s body, the sparsity and the number of slots: the rhs part first
/// (for p̈), then column by column, each column's derivatives computed just before they
/// are solved for and stored, so that few values stay live across the function.
fn jacobian(s: &Scalar, array: &Array, ns: usize) -> (TokenStream, Vec<(u16, u16)>, usize) {
    let needed = s.needed(&array.jacobian_roots());
    let mut slots = Slots::new();
    let mut lets = Vec::new();
    s.body_into(&array.rhs_roots(), &needed, &mut slots, &mut lets);
    let solve = solve_platform(s, array, &slots);
    let mut sparsity: Vec<(u16, u16)> = vec![(0, 3), (1, 4), (2, 5)];
    let columns: Vec<TokenStream> = (0..ns)
        .map(|j| jacobian_column(s, array, j, ns, (&needed, &mut slots), &mut sparsity))
        .collect();
    let work = work_array(&slots);
    sparsity.sort_unstable();
    let start = jacobian_start(&quote!(#ns));
    let body = quote! {
        let pre = &self.pre;
        let kern = &self.kern;
        #work
        #(#lets)*
        #solve
        #start
        #(#columns)*
    };
    (body, sparsity, slots.len())
}

/// Column `j` of the state Jacobian: its derivatives, the platform rows solved for, the
/// ball rates' rows stored; its nonzero entries added to `sparsity`.
fn jacobian_column(
    s: &Scalar,
    array: &Array,
    j: usize,
    ns: usize,
    (needed, slots): (&BTreeSet<Id>, &mut Slots),
    sparsity: &mut Vec<(u16, u16)>,
) -> TokenStream {
    let g = s.g;
    let (d_f, d_a, d_r) = (&array.d_forcing, &array.d_mass, &array.d_rates);
    let mut roots: Vec<Id> = (0..3).map(|p| d_f[p][j]).collect();
    roots.extend((0..6).map(|e| d_a[e][j]));
    roots.extend(d_r.iter().map(|row| row[j]));
    let mut stmts = Vec::new();
    s.body_into(&roots, needed, slots, &mut stmts);
    let mut col = quote!(#(#stmts)*);
    let nonzero = |id: Id| (!g.is_zero(id)).then(|| s.value(id, slots));
    if (0..3).any(|p| !g.is_zero(d_f[p][j])) || (0..6).any(|e| !g.is_zero(d_a[e][j])) {
        let js = format_ident!("js");
        col.extend(solve_column(
            |k| nonzero(d_f[k][j]),
            |e| nonzero(d_a[e][j]),
            &js,
            Offset::Fixed(j * ns),
        ));
        sparsity.extend((3..6).map(|r| (r as u16, j as u16)));
    }
    for (k, row) in d_r.iter().enumerate() {
        if !g.is_zero(row[j]) {
            let e = s.value(row[j], slots);
            let r = 6 + k;
            let at = r + j * ns;
            col.extend(quote!(js[#at] = #e;));
            sparsity.push((r as u16, j as u16));
        }
    }
    col
}

/// `param_jacobian_portable`'s body: one solved column per parameter.
fn param_jacobian(s: &Scalar, array: &Array, ns: usize) -> TokenStream {
    let g = s.g;
    let (lets, slots) = s.body(&array.param_jacobian_roots());
    let work = work_array(&slots);
    let solve = solve_platform(s, array, &slots);
    let nonzero = |id: Id| (!g.is_zero(id)).then(|| s.value(id, &slots));
    let (pf, pa) = (&array.p_forcing, &array.p_mass);
    let os = format_ident!("os");
    let columns = (0..array.p_symbols.len()).map(|k| {
        solve_column(
            |r| nonzero(pf[r][k]),
            |e| nonzero(pa[e][k]),
            &os,
            Offset::Fixed(k * ns),
        )
    });
    quote! {
        let pre = &self.pre;
        let kern = &self.kern;
        #work
        #(#lets)*
        #solve
        os.fill(0.0);
        #(#columns)*
    }
}

/// `energy_fixed`'s body: [T, V].
fn energy(s: &Scalar, array: &Array) -> TokenStream {
    let (lets, slots) = s.body(&array.energy);
    let work = work_array(&slots);
    let [ek, ep] = array.energy.map(|id| s.value(id, &slots));
    quote! {
        let pre = &self.pre;
        let kern = &self.kern;
        #work
        #(#lets)*
        [#ek, #ep]
    }
}

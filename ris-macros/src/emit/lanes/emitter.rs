//! One `let` per planned node, its value four bearings wide (`__m256d`).

use crate::emit::{Kernel, lit};
use crate::expr::{Graph, Id, Node, Prim};
use crate::plan::Plan;
use proc_macro2::TokenStream;
use quote::{format_ident, quote};
use std::collections::{HashMap, HashSet};

/// Emits one `let` per node, in dependency order, from values bound to its inputs.
pub struct Emitter<'a> {
    g: &'a Graph,
    /// The template's plan: what is read through its static part.
    plan: &'a Plan,
    /// How each bound or emitted node is read.
    names: HashMap<Id, TokenStream>,
    /// Nodes read from outside rather than computed here.
    bound: HashSet<Id>,
    /// The statements emitted so far.
    pub stmts: Vec<TokenStream>,
    /// Compute k(ρ) and dk/dρ together (one square root), for the Jacobian.
    fuse: bool,
}

impl<'a> Emitter<'a> {
    /// An emitter with nothing bound yet.
    pub fn new(g: &'a Graph, plan: &'a Plan, fuse: bool) -> Self {
        Self {
            g,
            plan,
            names: HashMap::new(),
            bound: HashSet::new(),
            stmts: Vec::new(),
            fuse,
        }
    }

    /// Makes `id` read `value` instead of being computed.
    pub fn bind(&mut self, id: Id, value: TokenStream) {
        self.names.insert(id, value);
        self.bound.insert(id);
    }

    /// Emits the nodes `roots` need that are not bound yet.
    pub fn emit(&mut self, roots: &[Id]) {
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
        self.emit_contacts(&order);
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

    /// The bowl primitives among `order` (k, or k and dk/dρ with `fuse`), their arguments
    /// emitted first.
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
            self.stmts.push(if self.fuse {
                let m = Kernel::KDkLanes.method();
                quote!(let (#k, #dk) = kern.#m(#v);)
            } else {
                let m = Kernel::KLanes.method();
                quote!(let #k = kern.#m(#v);)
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
    pub fn get(&self, id: Id) -> TokenStream {
        if let Some(c) = self.g.as_const(id) {
            return constant(c);
        }
        match self.names.get(&id) {
            Some(t) => t.clone(),
            None => panic!("lane code: node {id} read before it was computed"),
        }
    }

    /// What emitting `id` reads: its operands, or for a sum, the factors of the negated
    /// and fused products among them, which it takes in itself.
    fn operands(&self, id: Id) -> Vec<Id> {
        let operands = self.plan.operands(self.g, id);
        if !matches!(self.g.node(id), Node::Add(_)) {
            return operands;
        }
        let mut out = Vec::new();
        for c in operands {
            match self.is_negated(c) || self.is_fused(c) {
                true => out.extend(self.plan.operands(self.g, c)),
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
        let operands = self.plan.operands(self.g, id);
        let coef: f64 = operands
            .iter()
            .filter_map(|f| self.g.as_const(*f))
            .product();
        let values = operands.iter().filter(|f| self.g.as_const(**f).is_none());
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
        self.product_shape(id)
            .is_some_and(|(coef, _, num)| num >= 2 || (num == 1 && coef.abs() != 1.0))
    }

    /// acc ± (the product `id`), fused.
    fn fused(&self, acc: TokenStream, id: Id) -> TokenStream {
        let (coef, mut num, den) = self.factors(id);
        let last = num.pop().expect("a fused product has a value");
        let rest = quotient(coef.abs(), num, den);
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
    pub fn negated(&self, id: Id) -> Option<TokenStream> {
        self.is_negated(id).then(|| {
            let (coef, num, den) = self.factors(id);
            quotient(-coef, num, den)
        })
    }

    /// A product as its coefficient, numerator values and denominator values.
    fn factors(&self, id: Id) -> (f64, Vec<TokenStream>, Vec<TokenStream>) {
        let mut coef = 1.0;
        let (mut num, mut den) = (Vec::new(), Vec::new());
        for f in self.plan.operands(self.g, id) {
            match self.g.node(f) {
                Node::Const(b) => coef *= f64::from_bits(*b),
                Node::Pow(b, k) if *k < 0 && !self.bound.contains(&f) => {
                    den.push(power(self.get(*b), -k))
                }
                _ => num.push(self.get(f)),
            }
        }
        (coef, num, den)
    }

    /// The expression of one node from its operands' values.
    fn expr(&self, id: Id) -> TokenStream {
        let g = self.g;
        match g.node(id) {
            Node::Const(_) => self.get(id),
            Node::Sym(k) => panic!(
                "lane code: symbol `{}` is not bound",
                g.symbols[*k as usize].name
            ),
            Node::Add(_) => self.sum(id),
            Node::Mul(_) => {
                let (coef, num, den) = self.factors(id);
                quotient(coef, num, den)
            }
            Node::Pow(b, k) => {
                let p = power(self.get(*b), k.abs());
                if *k > 0 {
                    p
                } else {
                    let one = constant(1.0);
                    quote!(_mm256_div_pd(#one, #p))
                }
            }
            Node::Sqrt(a) => {
                let a = self.get(*a);
                quote!(_mm256_sqrt_pd(#a))
            }
            Node::Sin(_) | Node::Cos(_) => panic!("lane code: sin/cos of a lane value"),
            // the contacts are emitted beforehand (`emit_contacts`)
            Node::Prim(p, _) => panic!("lane code: bowl primitive {p:?} where none is expected"),
        }
    }

    /// A sum: its plain terms added, its negated products subtracted, then its fused
    /// products multiplied-and-added into the sum so far, one by one.
    fn sum(&self, id: Id) -> TokenStream {
        let (mut plus, mut minus, mut fused) = (Vec::new(), Vec::new(), Vec::new());
        for t in self.plan.operands(self.g, id) {
            if self.is_fused(t) {
                fused.push(t);
            } else {
                match self.negated(t) {
                    Some(v) => minus.push(v),
                    None => plus.push(self.get(t)),
                }
            }
        }
        let first = if !plus.is_empty() {
            plus.remove(0)
        } else if !minus.is_empty() {
            neg(minus.remove(0))
        } else {
            let t = fused.remove(0);
            let (coef, num, den) = self.factors(t);
            quotient(coef, num, den)
        };
        let sum = plus
            .into_iter()
            .fold(first, |a, b| quote!(_mm256_add_pd(#a, #b)));
        let sum = minus
            .into_iter()
            .fold(sum, |a, b| quote!(_mm256_sub_pd(#a, #b)));
        fused.into_iter().fold(sum, |a, t| self.fused(a, t))
    }
}

/// A constant in every lane.
fn constant(c: f64) -> TokenStream {
    let c = lit(c);
    quote!(_mm256_set1_pd(#c))
}

/// −a, by flipping the sign bit (exact, as negation is).
fn neg(a: TokenStream) -> TokenStream {
    quote!(_mm256_xor_pd(#a, _mm256_set1_pd(-0.0f64)))
}

/// The product of `items`, left to right; `None` if there are none.
fn product(items: Vec<TokenStream>) -> Option<TokenStream> {
    items
        .into_iter()
        .reduce(|a, b| quote!(_mm256_mul_pd(#a, #b)))
}

/// b^k for k ≥ 1, as k − 1 multiplications.
fn power(b: TokenStream, k: i32) -> TokenStream {
    let items = (0..k).map(|_| b.clone()).collect();
    product(items).expect("positive power")
}

/// coef · Π num / Π den.
fn quotient(coef: f64, mut num: Vec<TokenStream>, den: Vec<TokenStream>) -> TokenStream {
    if coef == -1.0 && !num.is_empty() {
        let p = product(num).expect("factors");
        num = vec![neg(p)];
    } else if coef != 1.0 || num.is_empty() {
        num.insert(0, constant(coef));
    }
    let num = product(num).expect("factors");
    match product(den) {
        Some(d) => quote!(_mm256_div_pd(#num, #d)),
        None => num,
    }
}

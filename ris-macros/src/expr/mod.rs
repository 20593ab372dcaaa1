//! A hash-consed expression graph with canonicalising constructors.
//!
//! Every node is interned once, so equal subexpressions share one id: the graph is its own
//! common-subexpression table, and code generation emits each node once. Constructors keep
//! sums and products flat and sorted, fold constants, collect like terms (`2x + 3x → 5x`)
//! and powers (`x·x → x²`, `x·x⁻¹ → 1`), and apply `c·X·sin²a + c·X·cos²a → c·X`.
//! [`Graph::expand`] distributes products over sums where the identity needs it.

mod diff;
#[cfg(test)]
mod eval;

#[cfg(test)]
pub use eval::PrimEval;

use std::collections::{BTreeMap, HashMap};

/// A node's index in its graph.
pub type Id = u32;

/// Opaque bowl primitives of ρ = r² (implemented in ris-core's `BowlKernel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Prim {
    /// H(ρ) = η(√ρ), the bowl height.
    Height,
    /// k(ρ) = η'(r)/r, so that η'(r) r̂ = k r.
    K,
    /// dk/dρ.
    DkDrho,
    /// ∂k/∂R.
    DkDradius,
    /// ∂k/∂s.
    DkDslope,
    /// ∂k/∂r_o.
    DkDlipRadius,
    /// ∂k/∂(lip stiffness: s_o or k_h).
    DkDlipStiffness,
}

/// The bowl parameters the primitives depend on implicitly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BowlParam {
    /// R.
    Radius,
    /// s.
    Slope,
    /// r_o.
    LipRadius,
    /// s_o or k_h.
    LipStiffness,
}

/// A node of the graph.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant (its bit pattern, so nodes hash).
    Const(u64),
    /// A symbol (an index into the graph's symbol table).
    Sym(u32),
    /// A sum of at least two terms, sorted by id.
    Add(Box<[Id]>),
    /// A product of at least two factors, sorted by id (a constant coefficient included).
    Mul(Box<[Id]>),
    /// An integer power (exponent not 0 or 1; base not a constant).
    Pow(Id, i32),
    /// Square root.
    Sqrt(Id),
    /// Sine.
    Sin(Id),
    /// Cosine.
    Cos(Id),
    /// A bowl primitive applied to ρ.
    Prim(Prim, Id),
}

/// A symbol: a name for generated code and what it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct Symbol {
    /// Identifier used in generated code.
    pub name: String,
    /// The bowl parameter it is, if any (bowl parameters appear only through primitives).
    pub bowl: Option<BowlParam>,
    /// Whether it is a run-time parameter (constant through a simulation), as opposed to a
    /// state or input.
    pub param: bool,
}

/// The expression graph.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    /// whether each node depends on parameters and constants only
    param_only: Vec<bool>,
    index: HashMap<Node, Id>,
    /// The symbol table.
    pub symbols: Vec<Symbol>,
    deriv_memo: HashMap<(Id, u32), Id>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// The node behind an id.
    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id as usize]
    }

    /// Number of interned nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    fn intern(&mut self, n: Node) -> Id {
        if let Some(&id) = self.index.get(&n) {
            return id;
        }
        let id = self.nodes.len() as Id;
        let p = match &n {
            Node::Const(_) => true,
            Node::Sym(k) => self.symbols[*k as usize].param,
            Node::Add(ts) | Node::Mul(ts) => ts.iter().all(|t| self.param_only[*t as usize]),
            Node::Pow(a, _) | Node::Sqrt(a) | Node::Sin(a) | Node::Cos(a) => {
                self.param_only[*a as usize]
            }
            Node::Prim(..) => false,
        };
        self.nodes.push(n.clone());
        self.param_only.push(p);
        self.index.insert(n, id);
        id
    }

    /// Whether a node depends on run-time parameters and constants only.
    pub fn is_param_only(&self, id: Id) -> bool {
        self.param_only[id as usize]
    }

    /// A new state or input symbol.
    pub fn symbol(&mut self, name: &str) -> Id {
        self.symbol_with(name, None, false)
    }

    /// A new run-time parameter symbol.
    pub fn param_symbol(&mut self, name: &str) -> Id {
        self.symbol_with(name, None, true)
    }

    /// A new symbol standing for a bowl parameter.
    pub fn bowl_symbol(&mut self, name: &str, p: BowlParam) -> Id {
        self.symbol_with(name, Some(p), false)
    }

    fn symbol_with(&mut self, name: &str, bowl: Option<BowlParam>, param: bool) -> Id {
        let k = self.symbols.len() as u32;
        self.symbols.push(Symbol {
            name: name.to_string(),
            bowl,
            param,
        });
        self.intern(Node::Sym(k))
    }

    /// The node of symbol number `k`.
    pub fn sym_node(&mut self, k: u32) -> Id {
        self.intern(Node::Sym(k))
    }

    /// The id of a node if it is already interned.
    pub fn find(&self, n: &Node) -> Option<Id> {
        self.index.get(n).copied()
    }

    /// The symbol index of a symbol node.
    pub fn sym_index(&self, id: Id) -> Option<u32> {
        match self.node(id) {
            Node::Sym(k) => Some(*k),
            _ => None,
        }
    }

    /// A constant.
    pub fn cst(&mut self, v: f64) -> Id {
        // one zero: −0 and 0 are the same value here
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    /// 0.
    pub fn zero(&mut self) -> Id {
        self.cst(0.0)
    }

    /// 1.
    pub fn one(&mut self) -> Id {
        self.cst(1.0)
    }

    /// Whether id is the constant 0.
    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id) == Some(0.0)
    }

    /// a + b.
    pub fn add2(&mut self, a: Id, b: Id) -> Id {
        self.add(vec![a, b])
    }

    /// a − b.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        let nb = self.neg(b);
        self.add(vec![a, nb])
    }

    /// −a.
    pub fn neg(&mut self, a: Id) -> Id {
        let m1 = self.cst(-1.0);
        self.mul(vec![m1, a])
    }

    /// a · b.
    pub fn mul2(&mut self, a: Id, b: Id) -> Id {
        self.mul(vec![a, b])
    }

    /// a / b.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        let ib = self.pow(b, -1);
        self.mul(vec![a, ib])
    }

    /// c · a for a constant c.
    pub fn scale(&mut self, c: f64, a: Id) -> Id {
        let k = self.cst(c);
        self.mul(vec![k, a])
    }

    /// Splits a term into (coefficient, the rest).
    fn coef_base(&mut self, t: Id) -> (f64, Id) {
        match self.node(t).clone() {
            Node::Const(b) => (f64::from_bits(b), self.one()),
            Node::Mul(fs) => match self.as_const(fs[0]) {
                Some(c) => {
                    let rest: Vec<Id> = fs[1..].to_vec();
                    (c, self.mul_sorted(rest))
                }
                None => (1.0, t),
            },
            _ => (1.0, t),
        }
    }

    /// Interns a product of canonical, sorted, coefficient-free factors.
    fn mul_sorted(&mut self, fs: Vec<Id>) -> Id {
        match fs.len() {
            0 => self.one(),
            1 => fs[0],
            _ => self.intern(Node::Mul(fs.into_boxed_slice())),
        }
    }

    /// A canonical sum. Terms are collected by their state-dependent part with parameter
    /// coefficients (`a·x + b·x → (a + b)·x`, for constants and parameters a, b), and
    /// parameter-only terms by constant coefficients.
    pub fn add(&mut self, terms: Vec<Id>) -> Id {
        let mut flat = Vec::with_capacity(terms.len());
        for t in terms {
            match self.node(t) {
                Node::Add(ts) => flat.extend_from_slice(ts),
                _ => flat.push(t),
            }
        }
        let mut param_terms: Vec<Id> = Vec::new();
        let mut groups: BTreeMap<Id, Vec<Id>> = BTreeMap::new();
        for t in flat {
            if self.is_param_only(t) {
                param_terms.push(t);
            } else {
                let (p, d) = self.split_param(t);
                groups.entry(d).or_default().push(p);
            }
        }
        let mut dynamic: BTreeMap<Id, Id> = BTreeMap::new();
        for (d, ps) in groups {
            let p = if ps.len() == 1 {
                ps[0]
            } else {
                self.add_params(ps)
            };
            if !self.is_zero(p) {
                dynamic.insert(d, p);
            }
        }
        self.pythagoras(&mut dynamic, &mut param_terms);
        let mut out: Vec<Id> = Vec::with_capacity(dynamic.len() + 1);
        for (d, p) in dynamic {
            out.push(self.mul2(p, d));
        }
        if !param_terms.is_empty() {
            let p = self.add_params(param_terms);
            if !self.is_zero(p) {
                match self.node(p) {
                    Node::Add(ts) => out.extend_from_slice(ts),
                    _ => out.push(p),
                }
            }
        }
        match out.len() {
            0 => self.zero(),
            1 => out[0],
            _ => {
                out.sort_unstable();
                self.intern(Node::Add(out.into_boxed_slice()))
            }
        }
    }

    /// Splits a state-dependent term into (parameter-only factor, state-dependent factor).
    fn split_param(&mut self, t: Id) -> (Id, Id) {
        match self.node(t).clone() {
            Node::Mul(fs) => {
                let (p, d): (Vec<Id>, Vec<Id>) = fs.iter().partition(|f| self.is_param_only(**f));
                let pp = if p.is_empty() {
                    self.one()
                } else {
                    self.mul(p)
                };
                (pp, self.mul_sorted(d))
            }
            _ => (self.one(), t),
        }
    }

    /// A sum of parameter-only terms, collected by constant coefficients.
    fn add_params(&mut self, terms: Vec<Id>) -> Id {
        let mut flat = Vec::with_capacity(terms.len());
        for t in terms {
            match self.node(t) {
                Node::Add(ts) => flat.extend_from_slice(ts),
                _ => flat.push(t),
            }
        }
        let mut acc: BTreeMap<Id, f64> = BTreeMap::new();
        for t in flat {
            let (c, b) = self.coef_base(t);
            *acc.entry(b).or_insert(0.0) += c;
        }
        acc.retain(|_, c| *c != 0.0);
        let one = self.one();
        let mut out: Vec<Id> = Vec::with_capacity(acc.len());
        for (b, c) in acc {
            let t = if b == one {
                self.cst(c)
            } else if c == 1.0 {
                b
            } else {
                let k = self.cst(c);
                self.with_coef(k, b)
            };
            out.push(t);
        }
        match out.len() {
            0 => self.zero(),
            1 => out[0],
            _ => {
                out.sort_unstable();
                self.intern(Node::Add(out.into_boxed_slice()))
            }
        }
    }

    /// c · b for a coefficient-free canonical b (no redistribution).
    fn with_coef(&mut self, k: Id, b: Id) -> Id {
        let mut fs = match self.node(b) {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![b],
        };
        fs.push(k);
        fs.sort_unstable();
        // the coefficient goes first
        let pos = fs.iter().position(|f| *f == k).unwrap();
        fs.remove(pos);
        fs.insert(0, k);
        self.intern(Node::Mul(fs.into_boxed_slice()))
    }

    /// P·X·sin²a + Q·X·cos²a → Q·X + (P − Q)·X·sin²a for parameter coefficients P, Q,
    /// repeated to a fixed point (so P·X·sin² + P·X·cos² → P·X).
    fn pythagoras(&mut self, dynamic: &mut BTreeMap<Id, Id>, param_terms: &mut Vec<Id>) {
        loop {
            let mut found = None;
            'search: for (&d, &p) in dynamic.iter() {
                let fs: Vec<Id> = match self.node(d) {
                    Node::Mul(fs) => fs.to_vec(),
                    _ => vec![d],
                };
                for (k, &f) in fs.iter().enumerate() {
                    if let Node::Pow(base, 2) = *self.node(f)
                        && let Node::Sin(a) = *self.node(base)
                    {
                        let Some(cos_a) = self.find(&Node::Cos(a)) else {
                            continue;
                        };
                        let Some(cos2) = self.find(&Node::Pow(cos_a, 2)) else {
                            continue;
                        };
                        let mut rest: Vec<Id> = fs.clone();
                        rest.remove(k);
                        let mut other = rest.clone();
                        other.push(cos2);
                        other.sort_unstable();
                        let other = self.mul_sorted(other);
                        if let Some(&q) = dynamic.get(&other) {
                            let x = self.mul_sorted(rest);
                            found = Some((d, p, other, q, x));
                            break 'search;
                        }
                    }
                }
            }
            let Some((sin_t, p, cos_t, q, x)) = found else {
                return;
            };
            dynamic.remove(&cos_t);
            let left = self.sub_params(p, q);
            if self.is_zero(left) {
                dynamic.remove(&sin_t);
            } else {
                dynamic.insert(sin_t, left);
            }
            if self.is_param_only(x) {
                let t = self.mul2(q, x);
                param_terms.push(t);
            } else {
                let e = match dynamic.get(&x) {
                    Some(&old) => self.add_params(vec![old, q]),
                    None => q,
                };
                if self.is_zero(e) {
                    dynamic.remove(&x);
                } else {
                    dynamic.insert(x, e);
                }
            }
        }
    }

    fn sub_params(&mut self, a: Id, b: Id) -> Id {
        let nb = self.scale(-1.0, b);
        self.add_params(vec![a, nb])
    }

    /// A canonical product.
    pub fn mul(&mut self, factors: Vec<Id>) -> Id {
        let mut coef = 1.0;
        let mut pows: BTreeMap<Id, i32> = BTreeMap::new();
        let mut stack = factors;
        while let Some(f) = stack.pop() {
            match self.node(f).clone() {
                Node::Const(b) => coef *= f64::from_bits(b),
                Node::Mul(fs) => stack.extend_from_slice(&fs),
                Node::Pow(b, k) => *pows.entry(b).or_insert(0) += k,
                _ => *pows.entry(f).or_insert(0) += 1,
            }
        }
        if coef == 0.0 {
            return self.zero();
        }
        let mut fs: Vec<Id> = Vec::with_capacity(pows.len());
        for (b, k) in pows {
            if k != 0 {
                fs.push(self.pow_raw(b, k));
            }
        }
        if fs.len() == 1 && coef != 1.0 && self.is_param_only(fs[0]) {
            // distribute a coefficient over a parameter-only sum, so that such sums cancel;
            // state-dependent sums stay whole, so that they stay shared
            if let Node::Add(ts) = self.node(fs[0]).clone() {
                let scaled: Vec<Id> = ts.iter().map(|t| self.scale(coef, *t)).collect();
                return self.add(scaled);
            }
        }
        fs.sort_unstable();
        if coef != 1.0 {
            let k = self.cst(coef);
            fs.insert(0, k);
        }
        match fs.len() {
            0 => self.cst(coef),
            1 => fs[0],
            _ => self.intern(Node::Mul(fs.into_boxed_slice())),
        }
    }

    fn pow_raw(&mut self, b: Id, k: i32) -> Id {
        match k {
            0 => self.one(),
            1 => b,
            _ => self.intern(Node::Pow(b, k)),
        }
    }

    /// b^k for an integer k.
    pub fn pow(&mut self, b: Id, k: i32) -> Id {
        match self.node(b).clone() {
            _ if k == 0 => self.one(),
            _ if k == 1 => b,
            Node::Const(c) => self.cst(f64::from_bits(c).powi(k)),
            Node::Pow(x, j) => self.pow(x, j * k),
            Node::Mul(fs) => {
                let p: Vec<Id> = fs.iter().map(|f| self.pow(*f, k)).collect();
                self.mul(p)
            }
            _ => self.intern(Node::Pow(b, k)),
        }
    }

    /// √a.
    pub fn sqrt(&mut self, a: Id) -> Id {
        match self.as_const(a) {
            Some(c) => self.cst(c.sqrt()),
            None => self.intern(Node::Sqrt(a)),
        }
    }

    /// sin a.
    pub fn sin(&mut self, a: Id) -> Id {
        match self.as_const(a) {
            Some(c) => self.cst(c.sin()),
            None => self.intern(Node::Sin(a)),
        }
    }

    /// cos a.
    pub fn cos(&mut self, a: Id) -> Id {
        match self.as_const(a) {
            Some(c) => self.cst(c.cos()),
            None => self.intern(Node::Cos(a)),
        }
    }

    /// A bowl primitive of ρ.
    pub fn prim(&mut self, p: Prim, rho: Id) -> Id {
        self.intern(Node::Prim(p, rho))
    }

    /// Replaces symbols by expressions (memoised over the graph).
    pub fn subst(&mut self, root: Id, map: &HashMap<Id, Id>) -> Id {
        let mut memo: HashMap<Id, Id> = HashMap::new();
        self.subst_memo(root, map, &mut memo)
    }

    /// [`Graph::subst`] sharing a memo across several roots.
    pub fn subst_memo(
        &mut self,
        root: Id,
        map: &HashMap<Id, Id>,
        memo: &mut HashMap<Id, Id>,
    ) -> Id {
        if let Some(&r) = memo.get(&root) {
            return r;
        }
        if let Some(&r) = map.get(&root) {
            memo.insert(root, r);
            return r;
        }
        let r = match self.node(root).clone() {
            Node::Const(_) | Node::Sym(_) => root,
            Node::Add(ts) => {
                let v: Vec<Id> = ts.iter().map(|t| self.subst_memo(*t, map, memo)).collect();
                if v[..] == ts[..] { root } else { self.add(v) }
            }
            Node::Mul(fs) => {
                let v: Vec<Id> = fs.iter().map(|t| self.subst_memo(*t, map, memo)).collect();
                if v[..] == fs[..] { root } else { self.mul(v) }
            }
            Node::Pow(b, k) => {
                let nb = self.subst_memo(b, map, memo);
                if nb == b { root } else { self.pow(nb, k) }
            }
            Node::Sqrt(a) => {
                let na = self.subst_memo(a, map, memo);
                self.sqrt(na)
            }
            Node::Sin(a) => {
                let na = self.subst_memo(a, map, memo);
                self.sin(na)
            }
            Node::Cos(a) => {
                let na = self.subst_memo(a, map, memo);
                self.cos(na)
            }
            Node::Prim(p, a) => {
                let na = self.subst_memo(a, map, memo);
                self.prim(p, na)
            }
        };
        memo.insert(root, r);
        r
    }

    /// Distributes products over sums and expands positive integer powers of sums.
    pub fn expand(&mut self, root: Id) -> Id {
        let mut memo = HashMap::new();
        self.expand_memo(root, &mut memo)
    }

    fn expand_memo(&mut self, root: Id, memo: &mut HashMap<Id, Id>) -> Id {
        if let Some(&r) = memo.get(&root) {
            return r;
        }
        let r = match self.node(root).clone() {
            Node::Add(ts) => {
                let v: Vec<Id> = ts.iter().map(|t| self.expand_memo(*t, memo)).collect();
                self.add(v)
            }
            Node::Mul(fs) => {
                let v: Vec<Id> = fs.iter().map(|t| self.expand_memo(*t, memo)).collect();
                // cartesian product of the sums among the factors
                let mut terms: Vec<Id> = vec![self.one()];
                for f in v {
                    let parts: Vec<Id> = match self.node(f) {
                        Node::Add(ts) => ts.to_vec(),
                        _ => vec![f],
                    };
                    let mut next = Vec::with_capacity(terms.len() * parts.len());
                    for t in &terms {
                        for p in &parts {
                            next.push(self.mul2(*t, *p));
                        }
                    }
                    terms = next;
                }
                self.add(terms)
            }
            Node::Pow(b, k) if k > 1 => {
                let eb = self.expand_memo(b, memo);
                if let Node::Add(ts) = self.node(eb).clone() {
                    // multiply term by term: mul2(sum, sum) would fold back into a power
                    let mut acc: Vec<Id> = ts.to_vec();
                    for _ in 1..k {
                        let mut next = Vec::with_capacity(acc.len() * ts.len());
                        for a in &acc {
                            for b in ts.iter() {
                                let m = self.mul2(*a, *b);
                                next.push(self.expand_memo(m, memo));
                            }
                        }
                        let sum = self.add(next);
                        acc = match self.node(sum) {
                            Node::Add(t) => t.to_vec(),
                            _ => vec![sum],
                        };
                    }
                    self.add(acc)
                } else {
                    self.pow(eb, k)
                }
            }
            Node::Pow(b, k) => {
                let eb = self.expand_memo(b, memo);
                self.pow(eb, k)
            }
            _ => root,
        };
        memo.insert(root, r);
        r
    }

    /// The symbols an expression depends on (bowl parameters count for primitives).
    pub fn free_symbols(&self, root: Id) -> Vec<u32> {
        let mut seen = vec![false; self.nodes.len()];
        let mut syms = std::collections::BTreeSet::new();
        let mut stack = vec![root];
        let mut has_prim = false;
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id as usize], true) {
                continue;
            }
            match self.node(id) {
                Node::Sym(k) => {
                    syms.insert(*k);
                }
                Node::Const(_) => {}
                Node::Add(ts) | Node::Mul(ts) => stack.extend_from_slice(ts),
                Node::Pow(a, _) | Node::Sqrt(a) | Node::Sin(a) | Node::Cos(a) => stack.push(*a),
                Node::Prim(_, a) => {
                    has_prim = true;
                    stack.push(*a);
                }
            }
        }
        if has_prim {
            for (k, s) in self.symbols.iter().enumerate() {
                if s.bowl.is_some() {
                    syms.insert(k as u32);
                }
            }
        }
        syms.into_iter().collect()
    }

    /// The nodes reachable from `roots`, children before parents.
    pub fn topological(&self, roots: &[Id]) -> Vec<Id> {
        let mut state = vec![0u8; self.nodes.len()];
        let mut order = Vec::new();
        for &r in roots {
            let mut stack = vec![(r, false)];
            while let Some((id, done)) = stack.pop() {
                if done {
                    if state[id as usize] != 2 {
                        state[id as usize] = 2;
                        order.push(id);
                    }
                    continue;
                }
                if state[id as usize] != 0 {
                    continue;
                }
                state[id as usize] = 1;
                stack.push((id, true));
                for c in self.children(id) {
                    if state[c as usize] == 0 {
                        stack.push((c, false));
                    }
                }
            }
        }
        order
    }

    /// The direct children of a node.
    pub fn children(&self, id: Id) -> Vec<Id> {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => vec![],
            Node::Add(ts) | Node::Mul(ts) => ts.to_vec(),
            Node::Pow(a, _) | Node::Sqrt(a) | Node::Sin(a) | Node::Cos(a) | Node::Prim(_, a) => {
                vec![*a]
            }
        }
    }

    /// Number of distinct nodes reachable from `roots` (a size measure).
    #[cfg(test)]
    pub fn size(&self, roots: &[Id]) -> usize {
        self.topological(roots).len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_consing_shares_equal_expressions() {
        let mut g = Graph::new();
        let x = g.symbol("x");
        let y = g.symbol("y");
        let a = g.add2(x, y);
        let b = g.add2(y, x);
        assert_eq!(a, b, "sums are sorted");
        let p = g.mul2(a, x);
        let q = g.mul2(x, b);
        assert_eq!(p, q);
    }

    #[test]
    fn constant_folding_and_identities() {
        let mut g = Graph::new();
        let x = g.symbol("x");
        let zero = g.zero();
        let one = g.one();
        assert_eq!(g.add2(x, zero), x);
        assert_eq!(g.mul2(x, one), x);
        assert_eq!(g.mul2(x, zero), zero);
        let two = g.cst(2.0);
        let three = g.cst(3.0);
        let s = g.add2(two, three);
        assert_eq!(g.as_const(s), Some(5.0));
        // 2x + 3x = 5x
        let a = g.mul2(two, x);
        let b = g.mul2(three, x);
        let c = g.add2(a, b);
        let five_x = g.scale(5.0, x);
        assert_eq!(c, five_x);
        // x − x = 0, x · x⁻¹ = 1, x · x = x²
        assert_eq!(g.sub(x, x), zero);
        let inv = g.pow(x, -1);
        assert_eq!(g.mul2(x, inv), one);
        let sq = g.mul2(x, x);
        assert_eq!(*g.node(sq), Node::Pow(x, 2));
        // (x²)³ = x⁶, (2x)² = 4x²
        let x6 = g.pow(sq, 3);
        assert_eq!(*g.node(x6), Node::Pow(x, 6));
        let tx = g.scale(2.0, x);
        let tx2 = g.pow(tx, 2);
        let four_x2 = g.scale(4.0, sq);
        assert_eq!(tx2, four_x2);
        // a coefficient does not distribute over a state-dependent sum (that would unshare
        // the sum), but expansion does: 2(x + 1) → 2x + 2
        let x1 = g.add2(x, one);
        let l = g.mul2(two, x1);
        assert!(matches!(g.node(l), Node::Mul(_)));
        let r = g.add2(a, two);
        assert_eq!(g.expand(l), r);
        // over a parameter-only sum it distributes, so that such sums cancel
        let p = g.param_symbol("p");
        let p1 = g.add2(p, one);
        let l = g.mul2(two, p1);
        let two_p = g.mul2(two, p);
        let r = g.add2(two_p, two);
        assert_eq!(l, r);
    }

    #[test]
    fn pythagorean_identity() {
        let mut g = Graph::new();
        let t = g.symbol("t");
        let k = g.symbol("k");
        let s = g.sin(t);
        let c = g.cos(t);
        let s2 = g.pow(s, 2);
        let c2 = g.pow(c, 2);
        let one = g.one();
        assert_eq!(g.add2(s2, c2), one);
        // 3k sin² + 3k cos² = 3k; 5 sin² + 2 cos² = 2 + 3 sin²
        let three = g.cst(3.0);
        let a = g.mul(vec![three, k, s2]);
        let b = g.mul(vec![three, k, c2]);
        let three_k = g.scale(3.0, k);
        assert_eq!(g.add2(a, b), three_k);
        let a = g.scale(5.0, s2);
        let b = g.scale(2.0, c2);
        let lhs = g.add2(a, b);
        let two = g.cst(2.0);
        let three_s2 = g.scale(3.0, s2);
        let rhs = g.add2(two, three_s2);
        assert_eq!(lhs, rhs);
    }

    #[test]
    fn expansion_exposes_cancellations() {
        // (c ex − s ey)² + (s ex + c ey)² = ex² + ey²
        let mut g = Graph::new();
        let t = g.symbol("t");
        let ex = g.symbol("ex");
        let ey = g.symbol("ey");
        let (s, c) = (g.sin(t), g.cos(t));
        let cex = g.mul2(c, ex);
        let sey = g.mul2(s, ey);
        let sex = g.mul2(s, ex);
        let cey = g.mul2(c, ey);
        let a = g.sub(cex, sey);
        let b = g.add2(sex, cey);
        let a2 = g.pow(a, 2);
        let b2 = g.pow(b, 2);
        let sum = g.add2(a2, b2);
        let e = g.expand(sum);
        let ex2 = g.pow(ex, 2);
        let ey2 = g.pow(ey, 2);
        let expect = g.add2(ex2, ey2);
        assert_eq!(e, expect);
    }

    #[test]
    fn substitution_resimplifies() {
        let mut g = Graph::new();
        let x = g.symbol("x");
        let y = g.symbol("y");
        let e = g.sub(x, y);
        let mut m = HashMap::new();
        m.insert(y, x);
        let z = g.zero();
        assert_eq!(g.subst(e, &m), z);
    }

    #[test]
    fn topological_order_puts_children_first() {
        let mut g = Graph::new();
        let x = g.symbol("x");
        let s = g.sin(x);
        let e = g.mul2(s, x);
        let order = g.topological(&[e]);
        let pos = |id| order.iter().position(|o| *o == id).unwrap();
        assert!(pos(x) < pos(s) && pos(s) < pos(e));
        assert_eq!(g.size(&[e]), 3);
    }
}

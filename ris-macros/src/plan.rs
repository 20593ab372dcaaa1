//! What the generated code computes, and when: the roots of every function, and for each
//! node whether it is computed at run time (dynamic) or once when the model is built
//! (static, hoisted).
//!
//! A node is dynamic if it depends on the state, the floor's acceleration or a bowl
//! primitive. The static nodes a dynamic node reads (and static roots) are hoisted: the
//! model computes them in its constructor and the run-time code reads them. A dynamic
//! product or sum with several static factors (terms) is read as one hoisted value times
//! (plus) the rest, so the run-time code does only state-dependent work.
//!
//! Two programs are planned: the whole array (the scalar code) and the bearing template
//! (the lane code, which hoists per bearing). Both plans are made by [`Plan::new`].

use crate::expr::{Graph, Id, Node};
use crate::mechanics::Derived;
use std::collections::{BTreeSet, HashMap, HashSet};

/// The upper triangle of the 3×3 mass matrix, the order its entries are listed in.
pub const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// How a split product keeps its sign.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sign {
    /// In its hoisted factor (the scalar code multiplies it in).
    Folded,
    /// As a separate factor −1, so that a sum can subtract the product (the lane code's
    /// fused negative multiply-adds).
    Apart,
}

/// The classification of a program's nodes, and the hoisted values.
pub struct Plan {
    /// Whether each node is dynamic; nodes made after the classification (the split-off
    /// static parts) are static.
    dynamic: Vec<bool>,
    /// The inputs: nodes the run-time code reads rather than computes.
    inputs: HashSet<Id>,
    /// Dynamic products and sums read through other operands: their static part first.
    splits: HashMap<Id, Vec<Id>>,
    /// The hoisted nodes, in id order.
    pub statics: Vec<Id>,
}

impl Plan {
    /// Plans computing `roots` from `inputs`, splitting products as `sign` says.
    pub fn new(g: &mut Graph, roots: &[Id], inputs: HashSet<Id>, sign: Sign) -> Self {
        let order = g.topological(roots);
        let mut plan = Plan {
            dynamic: classify(g, &inputs),
            inputs,
            splits: HashMap::new(),
            statics: Vec::new(),
        };
        for &id in &order {
            if plan.is_dynamic(id) && !plan.inputs.contains(&id) {
                let split = plan.split(g, id, sign);
                if let Some(operands) = split {
                    plan.splits.insert(id, operands);
                }
            }
        }
        plan.statics = plan.hoisted(g, &order, roots);
        plan
    }

    /// A plan of nothing, until the roots are known.
    fn empty() -> Self {
        Plan {
            dynamic: Vec::new(),
            inputs: HashSet::new(),
            splits: HashMap::new(),
            statics: Vec::new(),
        }
    }

    /// Whether `id` is computed at run time.
    pub fn is_dynamic(&self, id: Id) -> bool {
        self.dynamic.get(id as usize).copied().unwrap_or(false)
    }

    /// Whether `id` is hoisted if read: static and not a constant.
    fn is_static(&self, g: &Graph, id: Id) -> bool {
        !self.is_dynamic(id) && g.as_const(id).is_none()
    }

    /// What computing `id` reads: its split operands, or its children.
    pub fn operands(&self, g: &Graph, id: Id) -> Vec<Id> {
        self.splits
            .get(&id)
            .cloned()
            .unwrap_or_else(|| g.children(id))
    }

    /// A dynamic product's or sum's operands with its static part as one node, if it has
    /// more than one static factor (term) or a static factor and a coefficient.
    fn split(&self, g: &mut Graph, id: Id, sign: Sign) -> Option<Vec<Id>> {
        match g.node(id).clone() {
            Node::Mul(fs) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = fs.iter().partition(|f| !self.is_dynamic(**f));
                let coef: f64 = p.iter().filter_map(|f| g.as_const(*f)).product();
                let values = p.iter().filter(|f| g.as_const(**f).is_none()).count();
                if values < 2 && (values == 0 || coef.abs() == 1.0) {
                    return None;
                }
                let mut operands = match sign {
                    Sign::Folded => vec![g.mul(p)],
                    Sign::Apart => {
                        let mut part: Vec<Id> =
                            p.into_iter().filter(|f| g.as_const(*f).is_none()).collect();
                        if coef.abs() != 1.0 {
                            part.push(g.cst(coef.abs()));
                        }
                        let mut operands = vec![g.mul(part)];
                        if coef < 0.0 {
                            operands.push(g.cst(-1.0));
                        }
                        operands
                    }
                };
                operands.extend(rest);
                Some(operands)
            }
            Node::Add(ts) => {
                let (p, rest): (Vec<Id>, Vec<Id>) = ts.iter().partition(|t| !self.is_dynamic(**t));
                (p.len() >= 2).then(|| std::iter::once(g.add(p)).chain(rest).collect())
            }
            _ => None,
        }
    }

    /// The static nodes that dynamic nodes among `order` read, and the static `roots`.
    fn hoisted(&self, g: &Graph, order: &[Id], roots: &[Id]) -> Vec<Id> {
        let roots: HashSet<Id> = roots.iter().copied().collect();
        let mut statics = BTreeSet::new();
        for &id in order {
            if self.is_dynamic(id) && !self.inputs.contains(&id) {
                let read = self.operands(g, id).into_iter();
                statics.extend(read.filter(|c| self.is_static(g, *c)));
            }
            if roots.contains(&id) && self.is_static(g, id) {
                statics.insert(id);
            }
        }
        statics.into_iter().collect()
    }
}

/// Each node's dynamism: an input, a bowl primitive, or reading a dynamic node (children
/// have smaller ids than their parents).
fn classify(g: &Graph, inputs: &HashSet<Id>) -> Vec<bool> {
    let mut dynamic = vec![false; g.node_count()];
    for id in 0..g.node_count() as Id {
        dynamic[id as usize] = inputs.contains(&id)
            || matches!(g.node(id), Node::Prim(..))
            || g.children(id).iter().any(|c| dynamic[*c as usize]);
    }
    dynamic
}

/// ∂root/∂var for every root (rows) and var (columns).
pub fn gradients(g: &mut Graph, roots: &[Id], vars: &[Id]) -> Vec<Vec<Id>> {
    roots
        .iter()
        .map(|r| vars.iter().map(|v| g.diff(*r, *v)).collect())
        .collect()
}

/// The whole array's equations and their derivatives: what the scalar code computes.
pub struct Array {
    /// The state symbols, in the order of `x`.
    pub states: Vec<Id>,
    /// The floor's acceleration.
    pub ag: [Id; 2],
    /// A's upper triangle, in [`UPPER`]'s order.
    pub mass: Vec<Id>,
    /// b.
    pub forcing: [Id; 3],
    /// The ball rates ṙ, two per bearing.
    pub rates: Vec<Id>,
    /// ∂b/∂x (rows: entries; columns: states).
    pub d_forcing: Vec<Vec<Id>>,
    /// ∂A/∂x.
    pub d_mass: Vec<Vec<Id>>,
    /// ∂ṙ/∂x.
    pub d_rates: Vec<Vec<Id>>,
    /// ∂b/∂p for p the parameter Jacobian's parameters.
    pub p_forcing: Vec<Vec<Id>>,
    /// ∂A/∂p.
    pub p_mass: Vec<Vec<Id>>,
    /// The parameter Jacobian's parameters (symbols).
    pub p_symbols: Vec<Id>,
    /// T and V.
    pub energy: [Id; 2],
    /// The plan of every function's nodes.
    pub plan: Plan,
}

impl Array {
    /// Differentiates the array's equations and plans their code.
    pub fn new(d: &mut Derived) -> Self {
        let states = d.state.clone();
        let mass: Vec<Id> = UPPER.iter().map(|(a, b)| d.mass[*a][*b]).collect();
        let forcing = d.forcing;
        let rates: Vec<Id> = d.ball_rates.iter().flatten().copied().collect();
        let g = &mut d.g;
        let d_forcing = gradients(g, &forcing, &states);
        let d_mass = gradients(g, &mass, &states);
        let d_rates = gradients(g, &rates, &states);
        let mut p_symbols: Vec<Id> = d.sym.bowl.to_vec();
        p_symbols.extend(&d.sym.damping);
        let p_forcing = gradients(g, &forcing, &p_symbols);
        let p_mass = gradients(g, &mass, &p_symbols);
        let mut array = Array {
            states: states.clone(),
            ag: d.sym.ag,
            mass,
            forcing,
            rates,
            d_forcing,
            d_mass,
            d_rates,
            p_forcing,
            p_mass,
            p_symbols,
            energy: [d.kinetic, d.potential],
            plan: Plan::empty(),
        };
        let inputs = states.iter().chain(&d.sym.ag).copied().collect();
        array.plan = Plan::new(g, &array.all_roots(), inputs, Sign::Folded);
        array
    }

    /// The rhs: A, b and the ball rates.
    pub fn rhs_roots(&self) -> Vec<Id> {
        let rhs = self.mass.iter().chain(&self.forcing).chain(&self.rates);
        rhs.copied().collect()
    }

    /// The state Jacobian: the rhs and its derivatives.
    pub fn jacobian_roots(&self) -> Vec<Id> {
        let mut roots = self.rhs_roots();
        roots.extend(self.d_forcing.iter().flatten());
        roots.extend(self.d_mass.iter().flatten());
        roots.extend(self.d_rates.iter().flatten());
        roots
    }

    /// The parameter Jacobian: the rhs and the derivatives of A and b.
    pub fn param_jacobian_roots(&self) -> Vec<Id> {
        let mut roots = self.rhs_roots();
        roots.extend(self.p_forcing.iter().flatten());
        roots.extend(self.p_mass.iter().flatten());
        roots
    }

    /// Every root of every function.
    fn all_roots(&self) -> Vec<Id> {
        let mut roots = self.jacobian_roots();
        roots.extend(self.param_jacobian_roots());
        roots.extend(self.energy);
        roots
    }
}

/// The bearing template's equations and their derivatives: what the lane code computes.
pub struct Template {
    /// The nonzero entries E of the template's A and b (index into A's upper triangle then
    /// b, the node): summed over the lanes.
    pub sums: Vec<(usize, Id)>,
    /// The platform's nine entries.
    pub platform: Vec<Id>,
    /// ∂E/∂(platform state, own ball): six columns, then two.
    pub d_sums: Vec<Vec<Id>>,
    /// ∂ṙ/∂(platform state, own ball).
    pub d_rates: Vec<Vec<Id>>,
    /// ∂(platform entries)/∂(platform state).
    pub d_platform: Vec<Vec<Id>>,
    /// The bearing's ball rates ṙ.
    pub rates: [Id; 2],
    /// The plan of the template's nodes.
    pub plan: Plan,
}

impl Template {
    /// Differentiates the template and plans its code, the platform's terms with the
    /// values of M, S and I_O from `d`'s cabinets (the code of one N).
    pub fn new(d: &mut Derived) -> Self {
        let t = &d.template;
        let platform = entries(&t.platform_mass, t.platform_forcing);
        Self::with_platform(d, platform)
    }

    /// The template planned with the platform's terms in the symbols M, S and I_O, whose
    /// values the code reads: the code of any N.
    pub fn any_n(d: &mut Derived) -> Self {
        let t = &d.template;
        let platform = entries(&t.platform_mass_symbolic, t.platform_forcing_symbolic);
        Self::with_platform(d, platform)
    }

    /// Differentiates the template and the platform's nine entries `platform`, and plans
    /// their code.
    fn with_platform(d: &mut Derived, platform: Vec<Id>) -> Self {
        let t = d.template.clone();
        let pvars: Vec<Id> = d.state[..6].to_vec();
        let g = &mut d.g;
        let sums: Vec<(usize, Id)> = entries(&t.mass, t.forcing)
            .into_iter()
            .enumerate()
            .filter(|(_, id)| !g.is_zero(*id))
            .collect();
        let vars: Vec<Id> = pvars.iter().copied().chain(t.r).collect();
        let sum_ids: Vec<Id> = sums.iter().map(|(_, id)| *id).collect();
        let d_sums = gradients(g, &sum_ids, &vars);
        let d_rates = gradients(g, &t.rates, &vars);
        let d_platform = gradients(g, &platform, &pvars);
        let mut template = Template {
            sums,
            platform,
            d_sums,
            d_rates,
            d_platform,
            rates: t.rates,
            plan: Plan::empty(),
        };
        // the platform's state, the floor, sin θ and cos θ (computed once, outside the
        // lanes), and the bearing's own ball
        let th = d.state[2];
        let mut inputs: HashSet<Id> = pvars.iter().chain(&d.sym.ag).copied().collect();
        inputs.extend(
            [Node::Sin(th), Node::Cos(th)]
                .iter()
                .filter_map(|n| g.find(n)),
        );
        inputs.extend(t.r);
        let mut roots = template.rhs_roots();
        roots.extend(template.jacobian_roots());
        roots.extend(template.platform_jacobian_roots());
        template.plan = Plan::new(g, &roots, inputs, Sign::Apart);
        template
    }

    /// One group's rhs: the summed entries and the ball rates.
    pub fn rhs_roots(&self) -> Vec<Id> {
        let mut roots: Vec<Id> = self.sums.iter().map(|(_, id)| *id).collect();
        roots.extend(self.rates);
        roots
    }

    /// One group's Jacobian: the summed entries, their derivatives and the rates'.
    pub fn jacobian_roots(&self) -> Vec<Id> {
        let mut roots: Vec<Id> = self.sums.iter().map(|(_, id)| *id).collect();
        roots.extend(self.d_sums.iter().flatten());
        roots.extend(self.d_rates.iter().flatten());
        roots
    }

    /// The platform's part of the Jacobian: its entries and their derivatives.
    pub fn platform_jacobian_roots(&self) -> Vec<Id> {
        let mut roots = self.platform.clone();
        roots.extend(self.d_platform.iter().flatten());
        roots
    }
}

/// A's upper triangle (in [`UPPER`]'s order) then b: the nine entries of A p̈ = b.
fn entries(mass: &[[Id; 3]; 3], forcing: [Id; 3]) -> Vec<Id> {
    UPPER
        .iter()
        .map(|(a, b)| mass[*a][*b])
        .chain(forcing)
        .collect()
}

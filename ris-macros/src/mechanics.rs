//! The mechanics of an N-cabinet array, derived from its Lagrangian.
//!
//! Generalised coordinates q = (u_x, u_y, θ, r_1, …, r_n). The energies are built as
//! expressions: the kinetic energy T of Eqs. (3)-(4) (with I_G = I_O − M|e|², the
//! erratum to Eq. 4 in docs/model.md), the potential energy V of Eqs. (1) and (5)-(7) with
//! each cabinet's own mass m_j and weights of Eq. (6), and the Rayleigh function
//! F = ½ Σ c_i |ṙ_i|² of the ball damping. The rolling constraint, Eq. (2), is
//! ṙ_i = B_i(q) ṗ with ṗ = (u̇_x, u̇_y, θ̇).
//!
//! T is written in the platform's mass M, first moment S = M e and inertia I_O, as
//! ½ M |v|² + θ̇ v·(D R_θ S) + ½ I_O θ̇² with v = v_g + u̇ (the same T: |R_θ e| = |e|); these
//! three enter as symbols while Lagrange's equations are expanded, and their values from
//! the cabinets (Eqs. 8 and 16, parameter-only expressions computed once per model) are
//! substituted after, so that expansion never multiplies out their sums over the cabinets.
//!
//! Lagrange's equations with multipliers, E_k = d/dt ∂T/∂q̇_k − ∂T/∂q_k + ∂V/∂q_k +
//! ∂F/∂q̇_k = Σ_i λ_i·A_ik with A = [−B, I], give E_r = λ for the balls and E_p = −Bᵀλ for
//! the platform. Eliminating the multipliers (the ball equations, Eq. 10) leaves three
//! equations, E_p + Σ_i B_iᵀ E_{r_i} = 0, into which ṙ and r̈ are substituted from the
//! constraint. They are linear in p̈: A(q) p̈ = b(q, ṗ, ü_g), which is Eq. (11) when the
//! balls are massless. With `ball_inertia` the balls get mass m_b and the rotational inertia
//! of solid spheres rolling without slipping (ω_b = |ṙ|/ρ_b, I_b = 2/5 m_b ρ_b²), and their
//! weight rides on the lower bowls: the paper prints no equations for this; they follow
//! from the same derivation.

use crate::expr::{Graph, Id, Prim};
use crate::parameters;
use std::collections::HashMap;

/// What to derive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// N, the number of cabinets.
    pub cabinets: usize,
    /// Give the balls mass and rotational inertia.
    pub ball_inertia: bool,
}

/// The symbols of the derivation.
#[derive(Clone, Debug)]
#[cfg_attr(not(test), allow(dead_code))]
pub struct Symbols {
    /// Generalised coordinates (u_x, u_y, θ, r_1x, r_1y, …).
    pub q: Vec<Id>,
    /// Floor acceleration ü_g.
    pub ag: [Id; 2],
    /// Run-time parameters that enter the expressions directly: g, l_x, l_y, each cabinet's
    /// m_j, e_x,j, e_y,j, then c_1..c_n, and with ball inertia m_b, ρ_b.
    pub params: Vec<Id>,
    /// The bowl parameters (R, s, r_o, lip stiffness), which enter only through primitives.
    pub bowl: [Id; 4],
    /// The damping coefficients c_i (also in `params`).
    pub damping: Vec<Id>,
}

/// The derived equations.
#[derive(Clone, Debug)]
pub struct Derived {
    /// The graph holding every expression.
    pub g: Graph,
    /// The symbols.
    pub sym: Symbols,
    /// The options.
    pub opts: Options,
    /// A(q), symmetric.
    pub mass: [[Id; 3]; 3],
    /// b(q, ṗ, ü_g).
    pub forcing: [Id; 3],
    /// ṙ_i(q, ṗ) from the constraint.
    pub ball_rates: Vec<[Id; 2]>,
    /// T relative to the floor (ṙ from the constraint), for energy checks.
    pub kinetic: Id,
    /// V.
    pub potential: Id,
    /// The ODE state symbols in the order of Eq. (15).
    pub state: Vec<Id>,
    /// The same equations as platform terms plus a sum of one bearing's terms.
    pub template: Template,
}

/// The equations of motion as the platform's terms plus, for each bearing, one template
/// evaluated at that bearing's lane values: A = A_p + Σ_i A_b(i), b = b_p + Σ_i b_b(i). The
/// template is derived like the whole array, for one bearing whose geometry ξ, weight
/// W = m_i g and damping c are symbols, so that generated code can evaluate it for several
/// bearings at once (SIMD lanes).
#[derive(Clone, Debug)]
pub struct Template {
    /// A_p(θ): the platform's part of A.
    pub platform_mass: [[Id; 3]; 3],
    /// b_p(θ, θ̇, ü_g): the platform's part of b.
    pub platform_forcing: [Id; 3],
    /// A_p in the symbols M, S_x, S_y, I_O ([`Template::inertia`]), before their values
    /// from the cabinets are substituted: the same for every N.
    pub platform_mass_symbolic: [[Id; 3]; 3],
    /// b_p in the symbols M, S_x, S_y, I_O.
    pub platform_forcing_symbolic: [Id; 3],
    /// The symbols M, S_x, S_y, I_O.
    pub inertia: [Id; 4],
    /// A_b: one bearing's part of A (zero with massless balls).
    pub mass: [[Id; 3]; 3],
    /// b_b: one bearing's part of b.
    pub forcing: [Id; 3],
    /// ṙ of the bearing's ball, Eq. (2).
    pub rates: [Id; 2],
    /// The bearing's ball position r (state symbols of the template).
    pub r: [Id; 2],
    /// The lane symbols ξ_x, ξ_y, W, c.
    pub lane: [Id; 4],
    /// For each bearing, the parameter-only expressions of its lane symbols' values.
    pub lane_values: Vec<[Id; 4]>,
}

impl Derived {
    /// n = 2(N + 1).
    pub fn bearings(&self) -> usize {
        2 * (self.opts.cabinets + 1)
    }
}

/// 2-vectors of expressions.
type V2 = [Id; 2];

fn dot(g: &mut Graph, a: V2, b: V2) -> Id {
    let x = g.mul2(a[0], b[0]);
    let y = g.mul2(a[1], b[1]);
    g.add2(x, y)
}

/// (R_θ v): `v` rotated by θ, given (sin θ, cos θ).
fn rotate(g: &mut Graph, (s, c): (Id, Id), v: V2) -> V2 {
    let cx = g.mul2(c, v[0]);
    let sy = g.mul2(s, v[1]);
    let sx = g.mul2(s, v[0]);
    let cy = g.mul2(c, v[1]);
    [g.sub(cx, sy), g.add2(sx, cy)]
}

/// q = u + (R_θ − I)ξ − r: where the upper bowl's centre has moved relative to the ball.
fn contact(g: &mut Graph, sc: (Id, Id), u: V2, xi: V2, r: V2) -> V2 {
    let rx = rotate(g, sc, xi);
    let a = g.add(vec![u[0], rx[0]]);
    let a = g.sub(a, xi[0]);
    let a = g.sub(a, r[0]);
    let b = g.add(vec![u[1], rx[1]]);
    let b = g.sub(b, xi[1]);
    let b = g.sub(b, r[1]);
    [a, b]
}

/// The rolling constraint, Eq. (2): ṙ = ½ (u̇ + θ̇ D w), w = ξ + r − u.
fn rolling_rate(g: &mut Graph, xi: V2, r: V2, u: V2, (v, om): (V2, Id), half: Id) -> V2 {
    let wx = g.add(vec![xi[0], r[0]]);
    let wx = g.sub(wx, u[0]);
    let wy = g.add(vec![xi[1], r[1]]);
    let wy = g.sub(wy, u[1]);
    let dw = [g.neg(wy), wx];
    let a = g.mul2(om, dw[0]);
    let b = g.mul2(om, dw[1]);
    let sx = g.add2(v[0], a);
    let sy = g.add2(v[1], b);
    [g.mul2(half, sx), g.mul2(half, sy)]
}

/// One ball's kinetic energy: ½ m_b |v_g + ṙ|² and ½ I_b ω_b², I_b = 2/5 m_b ρ_b² and
/// ω_b = |ṙ|/ρ_b (a solid sphere rolling without slipping).
fn ball_kinetic(g: &mut Graph, vg: V2, rd: V2, (mb, rb): (Id, Id), half: Id) -> [Id; 2] {
    let vb = [g.add2(vg[0], rd[0]), g.add2(vg[1], rd[1])];
    let vb2 = dot(g, vb, vb);
    let translation = g.mul(vec![half, mb, vb2]);
    let rd2 = dot(g, rd, rd);
    let rb2 = g.mul2(rb, rb);
    let two_fifths = g.cst(0.4);
    let ib = g.mul(vec![two_fifths, mb, rb2]);
    let w2 = g.div(rd2, rb2);
    [translation, g.mul(vec![half, ib, w2])]
}

/// The symbols of an array and the kinematic quantities every energy is built from.
struct Array {
    /// N.
    cabinets: usize,
    /// n = 2(N + 1).
    n: usize,
    /// The whole array's coordinates, rates and accelerations, the floor's velocity and
    /// acceleration.
    coords: Coords,
    /// The run-time parameters in `params`' order.
    params: Vec<Id>,
    /// g, l_x, l_y.
    platform: [Id; 3],
    /// Each cabinet's m_j, e_x,j, e_y,j.
    cabinet: Vec<[Id; 3]>,
    /// M, S = (S_x, S_y) and I_O as symbols, for the kinetic energy (see the module's doc).
    inertia: [Id; 4],
    /// c_i.
    damping: Vec<Id>,
    /// m_b, ρ_b with ball inertia.
    ball: Option<(Id, Id)>,
    /// The bowl's parameters.
    bowl: [Id; 4],
    /// (sin θ, cos θ).
    sc: (Id, Id),
    /// ½.
    half: Id,
    /// ξ_i: each bearing's position on the platform.
    xi: Vec<V2>,
    /// r_i: each ball's position.
    r: Vec<V2>,
}

impl Array {
    /// The symbols and kinematics of the array of `opts`.
    fn new(g: &mut Graph, opts: Options) -> Self {
        let n_cab = opts.cabinets;
        let n = 2 * (n_cab + 1);
        let coord_names: Vec<String> = ["ux", "uy", "th"]
            .iter()
            .map(|s| s.to_string())
            .chain((0..n).flat_map(|i| [format!("r{}x", i + 1), format!("r{}y", i + 1)]))
            .collect();
        let q: Vec<Id> = coord_names.iter().map(|s| g.symbol(s)).collect();
        let qd: Vec<Id> = (coord_names.iter())
            .map(|s| g.symbol(&format!("{s}_d")))
            .collect();
        let qdd: Vec<Id> = (coord_names.iter())
            .map(|s| g.symbol(&format!("{s}_dd")))
            .collect();
        let vg = [g.symbol("vgx"), g.symbol("vgy")];
        let ag = [g.symbol("agx"), g.symbol("agy")];
        // the run-time parameters in the order of `params` (see `crate::parameters`)
        let platform = parameters::PLATFORM.map(|(symbol, _)| g.param_symbol(symbol));
        let cabinet: Vec<[Id; 3]> = (1..=n_cab)
            .map(|j| [0, 1, 2].map(|k| g.param_symbol(&parameters::cabinet_symbol(j, k))))
            .collect();
        let damping: Vec<Id> = (1..=n)
            .map(|i| g.param_symbol(&parameters::damping_symbol(i)))
            .collect();
        let mut params = platform.to_vec();
        params.extend(cabinet.iter().flatten());
        params.extend(&damping);
        let inertia = [
            "total_mass",
            "first_moment_x",
            "first_moment_y",
            "inertia_o",
        ]
        .map(|name| g.param_symbol(name));
        let ball = opts.ball_inertia.then(|| {
            let [mb, rb] = parameters::BALL.map(|(symbol, _)| g.param_symbol(symbol));
            params.extend([mb, rb]);
            (mb, rb)
        });
        let bowl = parameters::BOWL.map(|(symbol, which, _)| g.bowl_symbol(symbol, which));
        let th = q[2];
        let sc = (g.sin(th), g.cos(th));
        let half = g.cst(0.5);
        let [_, lx, ly] = platform;
        let xi: Vec<V2> = (0..n)
            .map(|i| {
                let plank = (i / 2) as f64 - 0.5 * n_cab as f64;
                let x = g.scale(plank, lx);
                let y = g.scale(if i % 2 == 0 { -0.5 } else { 0.5 }, ly);
                [x, y]
            })
            .collect();
        let r: Vec<V2> = (0..n).map(|i| [q[3 + 2 * i], q[4 + 2 * i]]).collect();
        let coords = Coords { q, qd, qdd, vg, ag };
        Array {
            cabinets: n_cab,
            n,
            coords,
            params,
            platform,
            cabinet,
            inertia,
            damping,
            ball,
            bowl,
            sc,
            half,
            xi,
            r,
        }
    }

    /// u = (u_x, u_y).
    fn u(&self) -> V2 {
        [self.coords.q[0], self.coords.q[1]]
    }

    /// The platform's rates: (u̇, θ̇).
    fn platform_rates(&self) -> (V2, Id) {
        let qd = &self.coords.qd;
        ([qd[0], qd[1]], qd[2])
    }

    /// The corner weights a_{j,k} of Eq. (6), (x−,y−), (x−,y+), (x+,y−), (x+,y+): how
    /// cabinet j's weight is shared among the four bearings under it.
    fn weights(&self, g: &mut Graph, j: usize) -> [Id; 4] {
        let [_, lx, ly] = self.platform;
        let [_, ex, ey] = self.cabinet[j];
        let two = g.cst(2.0);
        let epsx = g.div(ex, lx);
        let epsy = g.div(ey, ly);
        let one = g.one();
        let tx = g.mul2(two, epsx);
        let ty = g.mul2(two, epsy);
        let xm = g.sub(one, tx);
        let xp = g.add2(one, tx);
        let ym = g.sub(one, ty);
        let yp = g.add2(one, ty);
        let quarter = g.cst(0.25);
        [
            g.mul(vec![quarter, xm, ym]),
            g.mul(vec![quarter, xm, yp]),
            g.mul(vec![quarter, xp, ym]),
            g.mul(vec![quarter, xp, yp]),
        ]
    }

    /// Each bearing's mass m_i = Σ m_j a_{j,k} over the cabinet corners it carries
    /// (Eqs. 6 and 8), given every cabinet's weights `a`.
    fn bearing_masses(&self, g: &mut Graph, a: &[[Id; 4]]) -> Vec<Id> {
        let mut shares: Vec<Vec<Id>> = vec![Vec::new(); self.n];
        for (j, aj) in a.iter().enumerate() {
            for k in 0..4 {
                shares[2 * j + k].push(g.mul2(self.cabinet[j][0], aj[k]));
            }
        }
        shares.into_iter().map(|s| g.add(s)).collect()
    }

    /// V, Eqs. (1) and (5)-(7), given the contacts q_i and every cabinet's weights.
    fn potential(&self, g: &mut Graph, qv: &[V2], a: &[[Id; 4]]) -> Id {
        let grav = self.platform[0];
        let height: Vec<Id> = (0..self.n)
            .map(|i| {
                let r2 = dot(g, self.r[i], self.r[i]);
                let q2 = dot(g, qv[i], qv[i]);
                let hr = g.prim(Prim::Height, r2);
                let hq = g.prim(Prim::Height, q2);
                g.add2(hr, hq)
            })
            .collect();
        let mut v_terms = Vec::new();
        for (j, aj) in a.iter().enumerate() {
            // cabinet j rests on bearings 2j..2j+3 (0-based)
            let terms: Vec<Id> = (0..4).map(|k| g.mul2(aj[k], height[2 * j + k])).collect();
            let hj = g.add(terms);
            let mg = g.mul2(self.cabinet[j][0], grav);
            v_terms.push(g.mul2(mg, hj));
        }
        if let Some((mb, _)) = self.ball {
            for ri in &self.r {
                let r2 = dot(g, *ri, *ri);
                let h = g.prim(Prim::Height, r2);
                v_terms.push(g.mul(vec![mb, grav, h]));
            }
        }
        g.add(v_terms)
    }

    /// The platform's kinetic energy, Eqs. (3)-(4): ½ M |v|² + θ̇ v·(D R_θ S) and ½ I_O θ̇²,
    /// v = v_g + u̇, in the symbols M, S, I_O.
    fn platform_kinetic(&self, g: &mut Graph) -> [Id; 2] {
        let [big_m, sx, sy, inertia_o] = self.inertia;
        let rs = rotate(g, self.sc, [sx, sy]);
        let drs = [g.neg(rs[1]), rs[0]];
        let ([vx, vy], om) = self.platform_rates();
        let vg = self.coords.vg;
        let v = [g.add2(vg[0], vx), g.add2(vg[1], vy)];
        let v2 = dot(g, v, v);
        let v_drs = dot(g, v, drs);
        let om2 = g.mul2(om, om);
        let half = self.half;
        let translation = g.mul(vec![half, big_m, v2]);
        let coupling = g.mul2(om, v_drs);
        let t1 = g.add2(translation, coupling);
        let t2 = g.mul(vec![half, inertia_o, om2]);
        [t1, t2]
    }

    /// The values of the symbols M, S_x, S_y, I_O from the cabinets: M = Σ m_j,
    /// S = Σ_j m_j (c_j + e_j) = Σ_i m_i ξ_i (c_j the centre of cabinet j's footprint) and
    /// I_O = Σ_i m_i |ξ_i|² (Eq. 16), from the bearing masses `mi`.
    ///
    /// S_x is summed in mirror pairs, c_j (m_j − m_{N−1−j}) + (m_j e_x,j + m_{N−1−j} e_x,N−1−j)
    /// (since c_{N−1−j} = −c_j), so that a row symmetric about the y axis has S_x = 0
    /// exactly and a symmetric loading stays exactly symmetric.
    fn inertia_values(&self, g: &mut Graph, mi: &[Id]) -> HashMap<Id, Id> {
        let masses: Vec<Id> = self.cabinet.iter().map(|c| c[0]).collect();
        let big_m = g.add(masses);
        let lx = self.platform[1];
        let n = self.cabinets;
        let mut sx = Vec::new();
        for j in 0..n.div_ceil(2) {
            let [m, ex, _] = self.cabinet[j];
            let own = g.mul2(m, ex);
            if j == n - 1 - j {
                sx.push(own);
                continue;
            }
            let [mirror_m, mirror_ex, _] = self.cabinet[n - 1 - j];
            let centre = g.scale(j as f64 + 0.5 - 0.5 * n as f64, lx);
            let difference = g.sub(m, mirror_m);
            let mirror = g.mul2(mirror_m, mirror_ex);
            let moments = g.add2(own, mirror);
            let offset = g.mul2(centre, difference);
            sx.push(g.add2(offset, moments));
        }
        let sy: Vec<Id> = (self.cabinet.iter())
            .map(|[m, _, ey]| g.mul2(*m, *ey))
            .collect();
        let mut io = Vec::new();
        for (m, x) in mi.iter().zip(&self.xi) {
            let x2 = dot(g, *x, *x);
            io.push(g.mul2(*m, x2));
        }
        let values = [big_m, g.add(sx), g.add(sy), g.add(io)];
        self.inertia.into_iter().zip(values).collect()
    }

    /// The balls' rates ṙ_i (free, before the constraint).
    fn ball_rates(&self) -> Vec<V2> {
        let qd = &self.coords.qd;
        (0..self.n)
            .map(|i| [qd[3 + 2 * i], qd[4 + 2 * i]])
            .collect()
    }

    /// The balls' kinetic energies (with ball inertia; none without).
    fn ball_kinetic(&self, g: &mut Graph) -> Vec<Id> {
        let mut kinetic = Vec::new();
        if let Some(ball) = self.ball {
            for rdi in &self.ball_rates() {
                kinetic.extend(ball_kinetic(g, self.coords.vg, *rdi, ball, self.half));
            }
        }
        kinetic
    }

    /// The Rayleigh function F = ½ Σ c_i |ṙ_i|² of the ball damping.
    fn rayleigh(&self, g: &mut Graph) -> Id {
        let rd = self.ball_rates();
        let f_terms: Vec<Id> = (0..self.n)
            .map(|i| {
                let rd2 = dot(g, rd[i], rd[i]);
                g.mul(vec![self.half, self.damping[i], rd2])
            })
            .collect();
        g.add(f_terms)
    }
}

/// Derives the equations of motion for `opts`.
pub fn derive(opts: Options) -> Derived {
    let mut g = Graph::new();
    let arr = Array::new(&mut g, opts);
    let qv: Vec<V2> = (0..arr.n)
        .map(|i| contact(&mut g, arr.sc, arr.u(), arr.xi[i], arr.r[i]))
        .collect();
    let a: Vec<[Id; 4]> = (0..arr.cabinets).map(|j| arr.weights(&mut g, j)).collect();
    let bearing_mass = arr.bearing_masses(&mut g, &a);
    let potential = arr.potential(&mut g, &qv, &a);
    let [t1, t2] = arr.platform_kinetic(&mut g);
    let ball_kinetic = arr.ball_kinetic(&mut g);
    let kinetic_full = g.add([t1, t2].into_iter().chain(ball_kinetic).collect());
    let rayleigh = arr.rayleigh(&mut g);
    // the rolling constraint, Eq. (2): ṙ_i = ½ (u̇ + θ̇ D w_i), w_i = ξ_i + r_i − u
    let ball_rates: Vec<V2> = (0..arr.n)
        .map(|i| {
            rolling_rate(
                &mut g,
                arr.xi[i],
                arr.r[i],
                arr.u(),
                arr.platform_rates(),
                arr.half,
            )
        })
        .collect();
    let (mass, forcing, rate_map) = reduce(
        &mut g,
        &arr.coords,
        kinetic_full,
        potential,
        rayleigh,
        &ball_rates,
    );
    let zero = g.zero();
    let mut energy_map = rate_map;
    energy_map.insert(arr.coords.vg[0], zero);
    energy_map.insert(arr.coords.vg[1], zero);
    let inertia = arr.inertia_values(&mut g, &bearing_mass);
    energy_map.extend(&inertia);
    let kinetic = g.subst(kinetic_full, &energy_map);
    let mass = mass.map(|row| row.map(|e| g.subst(e, &inertia)));
    let forcing = forcing.map(|e| g.subst(e, &inertia));
    let platform_t = g.add(vec![t1, t2]);
    let template = template(&mut g, &arr, platform_t, &bearing_mass, &inertia);
    let q = &arr.coords.q;
    let qd = &arr.coords.qd;
    let mut state = vec![q[0], q[1], q[2], qd[0], qd[1], qd[2]];
    state.extend_from_slice(&q[3..]);
    Derived {
        sym: Symbols {
            q: q.clone(),
            ag: arr.coords.ag,
            params: arr.params.clone(),
            bowl: arr.bowl,
            damping: arr.damping.clone(),
        },
        g,
        opts,
        mass,
        forcing,
        ball_rates,
        kinetic,
        potential,
        state,
        template,
    }
}

/// The same equations split into the platform's terms (from its kinetic energy
/// `platform_t`) and one bearing's, that bearing's geometry, weight and damping symbols
/// (Lagrange's equations are linear in L, and T, V, F and the constraints are sums over
/// the bearings); `bearing_mass` are the m_i, `inertia` the values of M, S, I_O.
fn template(
    g: &mut Graph,
    arr: &Array,
    platform_t: Id,
    bearing_mass: &[Id],
    inertia: &HashMap<Id, Id>,
) -> Template {
    let c = &arr.coords;
    let (q, qd, qdd) = (&c.q, &c.qd, &c.qdd);
    let zero = g.zero();
    let platform_coords = Coords {
        q: q[..3].to_vec(),
        qd: qd[..3].to_vec(),
        qdd: qdd[..3].to_vec(),
        vg: c.vg,
        ag: c.ag,
    };
    let (platform_mass_symbolic, platform_forcing_symbolic, _) =
        reduce(g, &platform_coords, platform_t, zero, zero, &[]);
    let platform_mass = platform_mass_symbolic.map(|row| row.map(|e| g.subst(e, inertia)));
    let platform_forcing = platform_forcing_symbolic.map(|e| g.subst(e, inertia));
    let tr = [g.symbol("tr_x"), g.symbol("tr_y")];
    let trd = [g.symbol("tr_x_d"), g.symbol("tr_y_d")];
    let trdd = [g.symbol("tr_x_dd"), g.symbol("tr_y_dd")];
    let lane = [
        g.param_symbol("lane_xi_x"),
        g.param_symbol("lane_xi_y"),
        g.param_symbol("lane_weight"),
        g.param_symbol("lane_damping"),
    ];
    let lxi = [lane[0], lane[1]];
    let tq = contact(g, arr.sc, arr.u(), lxi, tr);
    let tr2 = dot(g, tr, tr);
    let tq2 = dot(g, tq, tq);
    let thr = g.prim(Prim::Height, tr2);
    let thq = g.prim(Prim::Height, tq2);
    let th_sum = g.add2(thr, thq);
    let mut tv_terms = vec![g.mul2(lane[2], th_sum)];
    let mut tt_terms = Vec::new();
    if let Some((mb, rb)) = arr.ball {
        tv_terms.push(g.mul(vec![mb, arr.platform[0], thr]));
        tt_terms.extend(ball_kinetic(g, c.vg, trd, (mb, rb), arr.half));
    }
    let tv = g.add(tv_terms);
    let tt = g.add(tt_terms);
    let trd2 = dot(g, trd, trd);
    let tf = g.mul(vec![arr.half, lane[3], trd2]);
    let trate = rolling_rate(g, lxi, tr, arr.u(), arr.platform_rates(), arr.half);
    let bearing_coords = Coords {
        q: vec![q[0], q[1], q[2], tr[0], tr[1]],
        qd: vec![qd[0], qd[1], qd[2], trd[0], trd[1]],
        qdd: vec![qdd[0], qdd[1], qdd[2], trdd[0], trdd[1]],
        vg: c.vg,
        ag: c.ag,
    };
    let (mass, forcing, _) = reduce(g, &bearing_coords, tt, tv, tf, &[trate]);
    Template {
        platform_mass,
        platform_forcing,
        platform_mass_symbolic,
        platform_forcing_symbolic,
        inertia: arr.inertia,
        mass,
        forcing,
        rates: trate,
        r: tr,
        lane,
        lane_values: lane_values(g, arr, bearing_mass),
    }
}

/// Each bearing's lane values: ξ_i, W_i = m_i g (m_i the shares of Eq. 6 of the cabinets
/// it carries), c_i.
fn lane_values(g: &mut Graph, arr: &Array, bearing_mass: &[Id]) -> Vec<[Id; 4]> {
    let grav = arr.platform[0];
    (0..arr.n)
        .map(|i| {
            let w = g.mul2(bearing_mass[i], grav);
            [arr.xi[i][0], arr.xi[i][1], w, arr.damping[i]]
        })
        .collect()
}

/// The coordinates of a Lagrangian system: the platform's (u_x, u_y, θ) then two per ball,
/// their rates and accelerations, and the floor's velocity and acceleration.
struct Coords {
    q: Vec<Id>,
    qd: Vec<Id>,
    qdd: Vec<Id>,
    vg: [Id; 2],
    ag: [Id; 2],
}

impl Coords {
    /// d/dt of `e` along the coordinates: q → q̇, q̇ → q̈, v_g → a_g.
    fn time_derivative(&self, g: &mut Graph, e: Id) -> Id {
        let mut terms = Vec::new();
        for k in g.free_symbols(e) {
            let sid = g.sym_node(k);
            let rate = if let Some(j) = self.q.iter().position(|x| *x == sid) {
                self.qd[j]
            } else if let Some(j) = self.qd.iter().position(|x| *x == sid) {
                self.qdd[j]
            } else if let Some(j) = self.vg.iter().position(|x| *x == sid) {
                self.ag[j]
            } else {
                continue;
            };
            let d = g.diff(e, sid);
            terms.push(g.mul2(d, rate));
        }
        g.add(terms)
    }
}

/// Lagrange's equations of a system with coordinates `c`, energies T (`kinetic_full`, with
/// the ball rates free), V and the Rayleigh function, and rolling constraints `ball_rates`,
/// reduced to the platform: the multipliers eliminated, ṙ and r̈ substituted and the
/// floor velocity dropped. Returns A (with A p̈ = b), b, and the map ṙ → constraint.
fn reduce(
    g: &mut Graph,
    c: &Coords,
    kinetic_full: Id,
    potential: Id,
    rayleigh: Id,
    ball_rates: &[V2],
) -> ([[Id; 3]; 3], [Id; 3], HashMap<Id, Id>) {
    let lagrange = lagrange(g, c, [kinetic_full, potential, rayleigh]);
    let reduced = eliminate_multipliers(g, c, &lagrange, ball_rates);
    let (eqs, rate_map) = constrain(g, c, reduced, ball_rates);
    let (mass, forcing) = linear_in_acceleration(g, c, eqs);
    (mass, forcing, rate_map)
}

/// Lagrange's expressions E_k = d/dt ∂T/∂q̇_k − ∂T/∂q_k + ∂V/∂q_k + ∂F/∂q̇_k for every
/// coordinate, from (T, V, F).
fn lagrange(g: &mut Graph, c: &Coords, [kinetic, potential, rayleigh]: [Id; 3]) -> Vec<Id> {
    (0..c.q.len())
        .map(|k| {
            let p = g.diff(kinetic, c.qd[k]);
            let dp = c.time_derivative(g, p);
            let tq = g.diff(kinetic, c.q[k]);
            let vq = g.diff(potential, c.q[k]);
            let fq = g.diff(rayleigh, c.qd[k]);
            // the inertial part is a small polynomial in sin θ, cos θ and the rates: expanded,
            // its velocity terms cancel down to the centripetal term of Eq. (11)
            let e = g.sub(dp, tq);
            let e = g.expand(e);
            g.add(vec![e, vq, fq])
        })
        .collect()
}

/// The platform's equations without the multipliers: E_p + Σ_i B_iᵀ E_{r_i}.
fn eliminate_multipliers(g: &mut Graph, c: &Coords, lagrange: &[Id], ball_rates: &[V2]) -> [Id; 3] {
    let mut reduced = [0; 3];
    for (pi, red) in reduced.iter_mut().enumerate() {
        let mut terms = vec![lagrange[pi]];
        for (i, rate) in ball_rates.iter().enumerate() {
            for cc in 0..2 {
                let bij = g.diff(rate[cc], c.qd[pi]);
                terms.push(g.mul2(bij, lagrange[3 + 2 * i + cc]));
            }
        }
        *red = g.add(terms);
    }
    reduced
}

/// The equations with the constraint substituted: ṙ and r̈ from Eq. (2), the floor
/// velocity dropped out; and the map ṙ → constraint.
fn constrain(
    g: &mut Graph,
    c: &Coords,
    reduced: [Id; 3],
    ball_rates: &[V2],
) -> ([Id; 3], HashMap<Id, Id>) {
    let mut rate_map: HashMap<Id, Id> = HashMap::new();
    for (i, rate) in ball_rates.iter().enumerate() {
        for cc in 0..2 {
            rate_map.insert(c.qd[3 + 2 * i + cc], rate[cc]);
        }
    }
    let mut full_map = rate_map.clone();
    for (i, rate) in ball_rates.iter().enumerate() {
        for cc in 0..2 {
            let d = c.time_derivative(g, rate[cc]);
            let d = g.subst(d, &rate_map);
            full_map.insert(c.qdd[3 + 2 * i + cc], d);
        }
    }
    let zero = g.zero();
    full_map.insert(c.vg[0], zero);
    full_map.insert(c.vg[1], zero);
    (reduced.map(|e| g.subst(e, &full_map)), rate_map)
}

/// The equations, linear in p̈, as A p̈ = b.
fn linear_in_acceleration(g: &mut Graph, c: &Coords, eqs: [Id; 3]) -> ([[Id; 3]; 3], [Id; 3]) {
    let mut mass = [[0; 3]; 3];
    for k in 0..3 {
        for l in 0..3 {
            let d = g.diff(eqs[k], c.qdd[l]);
            mass[k][l] = g.expand(d);
        }
    }
    let zero = g.zero();
    let acc_zero: HashMap<Id, Id> = (0..3).map(|l| (c.qdd[l], zero)).collect();
    let forcing = [0, 1, 2].map(|k| {
        let e = g.subst(eqs[k], &acc_zero);
        g.neg(e)
    });
    (mass, forcing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::PrimEval;

    /// The paper's bowl, for evaluating the derived expressions numerically.
    struct PaperBowl;
    impl PrimEval for PaperBowl {
        fn prim(&self, p: Prim, rho: f64, b: [f64; 4]) -> f64 {
            let [rr, s, ro, so] = b;
            let r1 = rr * s / (1.0 + s * s).sqrt();
            let r = rho.sqrt();
            let grad = |r: f64| {
                if r <= r1 {
                    r / (rr * rr - r * r).sqrt()
                } else if r <= ro {
                    s
                } else {
                    s + so * (r - ro)
                }
            };
            match p {
                Prim::K => {
                    if r <= r1 {
                        1.0 / (rr * rr - rho).sqrt()
                    } else {
                        grad(r) / r
                    }
                }
                Prim::Height => {
                    let h1 = rr - (rr * rr - r1 * r1).sqrt();
                    if r <= r1 {
                        rr - (rr * rr - rho).sqrt()
                    } else if r <= ro {
                        h1 + s * (r - r1)
                    } else {
                        h1 + s * (ro - r1) + s * (r - ro) + 0.5 * so * (r - ro).powi(2)
                    }
                }
                _ => unreachable!(),
            }
        }
    }

    /// Eq. (11) evaluated directly, as in the paper, with each cabinet's own mass and
    /// eccentricity: `p` in the layout of `params`.
    fn eq11(nc: usize, x: &[f64], ag: [f64; 2], p: &[f64]) -> [f64; 3] {
        let n = 2 * (nc + 1);
        let (grav, lx, ly) = (p[0], p[1], p[2]);
        let mut mi = vec![0.0; n];
        for j in 0..nc {
            let (m, ex, ey) = (p[3 + 3 * j], p[4 + 3 * j], p[5 + 3 * j]);
            let (epx, epy) = (ex / lx, ey / ly);
            let a = [
                (1.0 - 2.0 * epx) * (1.0 - 2.0 * epy) / 4.0,
                (1.0 - 2.0 * epx) * (1.0 + 2.0 * epy) / 4.0,
                (1.0 + 2.0 * epx) * (1.0 - 2.0 * epy) / 4.0,
                (1.0 + 2.0 * epx) * (1.0 + 2.0 * epy) / 4.0,
            ];
            for k in 0..4 {
                mi[2 * j + k] += m * a[k];
            }
        }
        let damping = &p[3 + 3 * nc..];
        let xi: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                [
                    ((i / 2) as f64 - 0.5 * nc as f64) * lx,
                    if i % 2 == 0 { -0.5 * ly } else { 0.5 * ly },
                ]
            })
            .collect();
        let big_m: f64 = (0..nc).map(|j| p[3 + 3 * j]).sum();
        let io: f64 = (0..n)
            .map(|i| mi[i] * (xi[i][0].powi(2) + xi[i][1].powi(2)))
            .sum();
        let ex = (0..n).map(|i| mi[i] * xi[i][0]).sum::<f64>() / big_m;
        let ey = (0..n).map(|i| mi[i] * xi[i][1]).sum::<f64>() / big_m;
        let (s, c) = x[2].sin_cos();
        let re = [c * ex - s * ey, s * ex + c * ey];
        let d = [-re[1], re[0]];
        let om = x[5];
        let mut rhs = [
            big_m * om * om * re[0] - big_m * ag[0],
            big_m * om * om * re[1] - big_m * ag[1],
            -big_m * (d[0] * ag[0] + d[1] * ag[1]),
        ];
        for i in 0..n {
            let r = [x[6 + 2 * i], x[7 + 2 * i]];
            let w = [xi[i][0] + r[0] - x[0], xi[i][1] + r[1] - x[1]];
            let rd = [0.5 * (x[3] - om * w[1]), 0.5 * (x[4] + om * w[0])];
            let qv = [
                x[0] + c * xi[i][0] - s * xi[i][1] - xi[i][0] - r[0],
                x[1] + s * xi[i][0] + c * xi[i][1] - xi[i][1] - r[1],
            ];
            let bw = [0.127, 0.095, 0.09, 100.0];
            let kr = PaperBowl.prim(Prim::K, r[0] * r[0] + r[1] * r[1], bw);
            let kq = PaperBowl.prim(Prim::K, qv[0] * qv[0] + qv[1] * qv[1], bw);
            let wgt = mi[i] * grav;
            let f = [
                damping[i] * rd[0] + wgt * (kr * r[0] + kq * qv[0]),
                damping[i] * rd[1] + wgt * (kr * r[1] + kq * qv[1]),
            ];
            rhs[0] -= 0.5 * f[0];
            rhs[1] -= 0.5 * f[1];
            rhs[2] -= 0.5 * (w[0] * f[1] - w[1] * f[0]);
        }
        let mass = [
            [big_m, 0.0, big_m * d[0]],
            [0.0, big_m, big_m * d[1]],
            [big_m * d[0], big_m * d[1], io],
        ];
        solve3(mass, rhs)
    }

    /// The parameters of `nc` cabinets of unequal masses and eccentricities, then damping.
    fn unequal_params(nc: usize) -> Vec<f64> {
        let mut p = vec![9.81, 0.57, 1.10];
        for j in 0..nc {
            let f = j as f64;
            p.extend([400.0 + 230.0 * f, 0.05 - 0.04 * f, 0.122 - 0.1 * f]);
        }
        p.extend((0..2 * (nc + 1)).map(|i| 80.0 + 10.0 * i as f64));
        p
    }

    fn values(d: &Derived, x: &[f64], ag: [f64; 2], p: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; d.g.symbols.len()];
        for (k, s) in d.state.iter().enumerate() {
            v[d.g.sym_index(*s).unwrap() as usize] = x[k];
        }
        v[d.g.sym_index(d.sym.ag[0]).unwrap() as usize] = ag[0];
        v[d.g.sym_index(d.sym.ag[1]).unwrap() as usize] = ag[1];
        for (k, s) in d.sym.params.iter().enumerate() {
            v[d.g.sym_index(*s).unwrap() as usize] = p[k];
        }
        for (k, b) in [0.127, 0.095, 0.09, 100.0].iter().enumerate() {
            v[d.g.sym_index(d.sym.bowl[k]).unwrap() as usize] = *b;
        }
        v
    }

    fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
        let det = |a: [[f64; 3]; 3]| {
            a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
                - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
        };
        let d0 = det(a);
        let mut out = [0.0; 3];
        for k in 0..3 {
            let mut mk = a;
            for r in 0..3 {
                mk[r][k] = b[r];
            }
            out[k] = det(mk) / d0;
        }
        out
    }

    fn state(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..6 + 4 * (n + 1))
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
                u * if i == 2 {
                    0.05
                } else if i < 6 {
                    0.4
                } else {
                    0.06
                }
            })
            .collect()
    }

    #[test]
    fn derived_equations_are_eq_11() {
        for nc in [1, 2, 3] {
            let d = derive(Options {
                cabinets: nc,
                ball_inertia: false,
            });
            let n = 2 * (nc + 1);
            let p = unequal_params(nc);
            for seed in 1..6 {
                let x = state(nc, seed);
                let ag = [0.8, -1.1];
                let v = values(&d, &x, ag, &p);
                let roots: Vec<Id> = d.mass.iter().flatten().copied().chain(d.forcing).collect();
                let ev = d.g.eval(&roots, &v, &PaperBowl);
                let a = [
                    [ev[0], ev[1], ev[2]],
                    [ev[3], ev[4], ev[5]],
                    [ev[6], ev[7], ev[8]],
                ];
                let acc = solve3(a, [ev[9], ev[10], ev[11]]);
                let expect = eq11(nc, &x, ag, &p);
                for k in 0..3 {
                    assert!(
                        (acc[k] - expect[k]).abs() < 1e-10 * (1.0 + expect[k].abs()),
                        "N={nc} seed {seed} k={k}: {} vs {}",
                        acc[k],
                        expect[k]
                    );
                }
                // the rates of the balls are Eq. (2)
                for i in 0..n {
                    let rr = d.g.eval(&d.ball_rates[i], &v, &PaperBowl);
                    let xi = [
                        ((i / 2) as f64 - 0.5 * nc as f64) * 0.57,
                        if i % 2 == 0 { -0.55 } else { 0.55 },
                    ];
                    let w = [xi[0] + x[6 + 2 * i] - x[0], xi[1] + x[7 + 2 * i] - x[1]];
                    assert!((rr[0] - 0.5 * (x[3] - x[5] * w[1])).abs() < 1e-14);
                    assert!((rr[1] - 0.5 * (x[4] + x[5] * w[0])).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn mass_matrix_simplifies_to_eq_11() {
        // the θθ entry is exactly I_O (sin² + cos² = 1 applied symbolically), with no θ
        let d = derive(Options {
            cabinets: 2,
            ball_inertia: false,
        });
        let free = d.g.free_symbols(d.mass[2][2]);
        let th = d.g.sym_index(d.sym.q[2]).unwrap();
        assert!(!free.contains(&th), "I_O should not depend on θ");
        // A_00 = M = m_1 + m_2
        let free = d.g.free_symbols(d.mass[0][0]);
        let masses: Vec<u32> = (1..=2)
            .map(|j| d.g.sym_index(d.sym.params[3 * j]).unwrap())
            .collect();
        assert_eq!(free.len(), 2, "A_00 = M");
        assert!(masses.iter().all(|m| free.contains(m)));
        assert!(d.g.is_zero(d.mass[0][1]));
    }

    #[test]
    fn ball_inertia_adds_to_the_mass_matrix_and_vanishes_with_the_mass() {
        let d = derive(Options {
            cabinets: 1,
            ball_inertia: true,
        });
        let n = 4;
        let mut p = vec![9.81, 0.57, 1.10, 705.0, 0.0, 0.122];
        p.extend((0..n).map(|_| 90.0));
        p.extend([0.0, 0.0254]);
        let x = state(1, 3);
        let ag = [0.3, 0.2];
        let roots: Vec<Id> = d.mass.iter().flatten().copied().chain(d.forcing).collect();
        let ev = d.g.eval(&roots, &values(&d, &x, ag, &p), &PaperBowl);
        let acc0 = solve3(
            [
                [ev[0], ev[1], ev[2]],
                [ev[3], ev[4], ev[5]],
                [ev[6], ev[7], ev[8]],
            ],
            [ev[9], ev[10], ev[11]],
        );
        let expect = eq11(1, &x, ag, &p);
        for k in 0..3 {
            assert!((acc0[k] - expect[k]).abs() < 1e-10 * (1.0 + expect[k].abs()));
        }
        p[6 + n] = 2.0;
        let ev = d.g.eval(&roots, &values(&d, &x, ag, &p), &PaperBowl);
        // each ball adds (7/5 m_b) Bᵀ B: ¼ · 7/5 · m_b per ball on the translational diagonal
        assert!(
            (ev[0] - (705.0 + 4.0 * 0.25 * 1.4 * 2.0)).abs() < 1e-9,
            "{}",
            ev[0]
        );
    }

    /// A, b of the whole array are the platform's terms plus the template summed over the
    /// bearings at their lane values.
    #[test]
    fn platform_plus_bearing_templates_is_the_whole_array() {
        for (nc, balls) in [(1, false), (2, false), (3, false), (1, true), (2, true)] {
            let d = derive(Options {
                cabinets: nc,
                ball_inertia: balls,
            });
            let n = 2 * (nc + 1);
            let mut p = unequal_params(nc);
            if balls {
                p.extend([1.5, 0.0254]);
            }
            let t = &d.template;
            let whole: Vec<Id> = d.mass.iter().flatten().copied().chain(d.forcing).collect();
            let platform: Vec<Id> = t
                .platform_mass
                .iter()
                .flatten()
                .copied()
                .chain(t.platform_forcing)
                .collect();
            let bearing: Vec<Id> = t
                .mass
                .iter()
                .flatten()
                .copied()
                .chain(t.forcing)
                .chain(t.rates)
                .collect();
            for seed in 1..4 {
                let x = state(nc, seed);
                let ag = [0.8, -1.1];
                let mut v = values(&d, &x, ag, &p);
                let expect = d.g.eval(&whole, &v, &PaperBowl);
                let mut sum = d.g.eval(&platform, &v, &PaperBowl);
                for i in 0..n {
                    let lane = d.g.eval(&d.template.lane_values[i], &v, &PaperBowl);
                    for k in 0..4 {
                        v[d.g.sym_index(t.lane[k]).unwrap() as usize] = lane[k];
                    }
                    for k in 0..2 {
                        v[d.g.sym_index(t.r[k]).unwrap() as usize] = x[6 + 2 * i + k];
                    }
                    let b = d.g.eval(&bearing, &v, &PaperBowl);
                    for k in 0..12 {
                        sum[k] += b[k];
                    }
                    let rates = d.g.eval(&d.ball_rates[i], &v, &PaperBowl);
                    assert!((rates[0] - b[12]).abs() < 1e-15 && (rates[1] - b[13]).abs() < 1e-15);
                }
                for k in 0..12 {
                    assert!(
                        (sum[k] - expect[k]).abs() < 1e-11 * (1.0 + expect[k].abs()),
                        "N={nc} balls {balls} seed {seed} entry {k}: {} vs {}",
                        sum[k],
                        expect[k]
                    );
                }
                if !balls {
                    assert!(t.mass.iter().flatten().all(|e| d.g.is_zero(*e)));
                }
            }
        }
    }
}

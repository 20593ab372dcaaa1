//! RIS models: the [`Model`] trait every implementation (the generic reference, the
//! macro-generated compiled models) satisfies, and [`Forced`], which couples a model to a
//! ground motion as an ODE problem for the integrators.
//!
//! The state's layout (Eq. 15) is [`crate::state`]'s; the kinematics the kink functions
//! use is [`crate::kinematics`]'s.

pub mod any;
#[cfg(feature = "compiled-models")]
pub mod compiled;
pub mod generic;

pub use any::AnyModel;
pub use generic::GenericModel;

use crate::bowl::Region;
use crate::energy::{Energy, energy};
use crate::error::Result;
use crate::geometry::Geometry;
use crate::integrate::{JacobianStructure, KinkJump, OdeProblem};
use crate::kinematics::{Rotation, ball_and_contact, ball_radii, bearing_displacement_vector};
use crate::record::GroundMotion;
use crate::state::{BALLS, OMEGA, THETA, UX, UY, VX, VY};
use crate::system::System;
use nalgebra::DMatrix;

/// An RIS array model: ẋ = f(x, ü_g).
pub trait Model: Send + Sync {
    /// A short name for outputs ("generic", "compiled", "compiled-any").
    fn name(&self) -> &'static str;
    /// The derived geometry and parameters the model was built from.
    fn geometry(&self) -> &Geometry;
    /// Length of the state, 6 + 2n.
    fn n_states(&self) -> usize {
        self.geometry().n_states()
    }
    /// ẋ = f(x, ü_g) into `dx`, with ü_g in m/s². Must not allocate.
    ///
    /// # Panics
    ///
    /// When `x` or `dx` is not [`Model::n_states`] long: the compiled models convert both
    /// slices to fixed-size arrays (their `rhs_fixed` takes `&[f64; N_STATES]` and cannot
    /// panic), the generic model indexes them. [`crate::state::State::new`] checks a slice's shape (6 + 2n entries), not the model's n.
    fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]);
    /// ∂f/∂x into `jac` (n × n); returns false if the model has no Jacobian. Panics as
    /// [`Model::rhs`] does when `x` or `jac` has the wrong size.
    fn jacobian(&self, _x: &[f64], _ag: [f64; 2], _jac: &mut DMatrix<f64>) -> bool {
        false
    }
    /// ∂f/∂p into `out` (n × [`Model::param_names`].len()); false if unavailable.
    fn param_jacobian(&self, _x: &[f64], _ag: [f64; 2], _out: &mut DMatrix<f64>) -> bool {
        false
    }
    /// The parameters of [`Model::param_jacobian`]'s columns, in order.
    fn param_names(&self) -> &'static [&'static str] {
        &[]
    }
    /// Kinetic and potential energy relative to the floor.
    fn energy(&self, x: &[f64]) -> Energy {
        energy(self.geometry(), x)
    }
}

impl<M: Model + ?Sized> Model for &M {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn geometry(&self) -> &Geometry {
        (**self).geometry()
    }
    fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
        (**self).rhs(x, ag, dx)
    }
    fn jacobian(&self, x: &[f64], ag: [f64; 2], jac: &mut DMatrix<f64>) -> bool {
        (**self).jacobian(x, ag, jac)
    }
    fn param_jacobian(&self, x: &[f64], ag: [f64; 2], out: &mut DMatrix<f64>) -> bool {
        (**self).param_jacobian(x, ag, out)
    }
    fn param_names(&self) -> &'static [&'static str] {
        (**self).param_names()
    }
    fn energy(&self, x: &[f64]) -> Energy {
        (**self).energy(x)
    }
}

/// The N for which ris-core ships unrolled compiled models, with their parameter
/// Jacobians (with the `compiled-models` feature).
pub const COMPILED_CABINETS: [usize; 4] = [1, 2, 4, 8];

/// The largest N [`AnyModel`] runs compiled: the other N up to it run the compiled any-N
/// model (`compiled::CompiledAny`, the rhs and state Jacobian only); larger arrays run the
/// generic model.
pub const ANY_N_MAX_CABINETS: usize = 12;

/// The N for which this build of ris-core has unrolled compiled models (with parameter
/// Jacobians): [`COMPILED_CABINETS`] with the `compiled-models` feature, none without it.
pub fn compiled_cabinets() -> &'static [usize] {
    if cfg!(feature = "compiled-models") {
        &COMPILED_CABINETS
    } else {
        &[]
    }
}

/// Which code a compiled model's rhs and state Jacobian run: its bearing template in AVX2
/// lanes (four bearings at a time), or the scalar code. Ordered: each level needs the CPU
/// features of the ones below it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LaneCode {
    /// Every bearing unrolled, scalar: any CPU.
    Portable,
    /// AVX2 and FMA lanes.
    Avx2,
    /// The same lanes compiled with AVX-512VL, for its 32 vector registers (fewer spills;
    /// no 512-bit instructions).
    Avx512,
}

impl LaneCode {
    /// The best this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return if has!("avx512f") && has!("avx512vl") {
                    Self::Avx512
                } else {
                    Self::Avx2
                };
            }
        }
        Self::Portable
    }

    /// Its name in outputs: `portable`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }
}

/// Which implementation of the model to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum ModelChoice {
    /// The compiled model when one exists for N, else the generic one.
    #[default]
    Auto,
    /// The compiled model (an error if none exists for N).
    Compiled,
    /// The generic reference model.
    Generic,
}

impl ModelChoice {
    /// Its name on the command line and in study files: `auto`, `compiled` or `generic`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Compiled => "compiled",
            Self::Generic => "generic",
        }
    }
}

impl std::str::FromStr for ModelChoice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "compiled" => Ok(Self::Compiled),
            "generic" => Ok(Self::Generic),
            o => Err(format!(
                "unknown model '{o}': expected compiled, generic or auto"
            )),
        }
    }
}

/// Something to do with a model, whatever its concrete type (static dispatch, so the
/// compiled right-hand sides inline into the integrators).
pub trait ModelVisitor {
    /// What the visit returns.
    type Output;
    /// Does the work with `model`.
    fn visit<M: Model>(self, model: &M) -> Self::Output;
}

/// Builds the chosen model of `sys` ([`AnyModel::with_choice`]) and hands it, as its own
/// type, to `v`.
pub fn with_model<V: ModelVisitor>(sys: &System, choice: ModelChoice, v: V) -> Result<V::Output> {
    Ok(AnyModel::with_choice(sys, choice)?.visit(v))
}

/// A model driven by a ground motion: the ODE problem the integrators solve.
#[derive(Clone, Copy, Debug)]
pub struct Forced<M, G> {
    /// The model.
    pub model: M,
    /// The floor motion.
    pub ground: G,
}

impl<M: Model, G: GroundMotion> Forced<M, G> {
    /// Couples `model` to `ground`.
    pub fn new(model: M, ground: G) -> Self {
        Self { model, ground }
    }
}

impl<M: Model, G: GroundMotion> OdeProblem for Forced<M, G> {
    fn dim(&self) -> usize {
        self.model.n_states()
    }
    #[inline]
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.rhs(y, self.ground.accel(t), dy);
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut DMatrix<f64>) -> bool {
        self.model.jacobian(y, self.ground.accel(t), jac)
    }
    fn jacobian_structure(&self) -> JacobianStructure {
        // each ball's two states couple only to themselves and to the six platform states
        JacobianStructure::RIS
    }
    fn breakpoints(&self) -> &[f64] {
        self.ground.breakpoints()
    }
    fn n_kinks(&self) -> usize {
        4 * self.model.geometry().bearings
    }
    fn kinks(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        kink_functions(self.model.geometry(), y, g);
    }
    fn kink(&self, k: usize, _t: f64, y: &[f64]) -> f64 {
        kink_function(self.model.geometry(), y, k)
    }
    fn kink_is_mild(&self, k: usize) -> bool {
        // the sphere-to-cone edge (η'' drops from about 1/R to 0), not the lip (η'' jumps
        // from 0 to s_o, or to the Hertz lip's infinite curvature)
        k.is_multiple_of(2)
    }
    fn kink_jump(&self, k: usize, y: &[f64]) -> Option<KinkJump> {
        // the bound holds for massless balls (state 6 + 2n), whose states have no jump
        let g = self.model.geometry();
        (self.model.n_states() == g.n_states())
            .then(|| kink_jump(g, y, k))
            .flatten()
    }
    fn kink_inputs(&self, k: usize) -> [std::ops::Range<usize>; 2] {
        // u and θ, and bearing k/4's ball
        let ball = BALLS + 2 * (k / 4);
        [0..THETA + 1, ball..ball + 2]
    }
    #[inline]
    fn leaves_domain(&self, _t: f64, y: &[f64]) -> Option<String> {
        outside_bowl(self.model.geometry(), y)
    }
    fn describe(&self, _t: f64, y: &[f64]) -> String {
        describe_state(self.model.geometry(), y)
    }
}

/// The bowl's kink functions for every bearing: |r_i|² − r_1², |r_i|² − r_o², |q_i|² − r_1²,
/// |q_i|² − r_o², where η'' jumps (r_1 = R sin(atan s), the edge of the spherical centre).
pub fn kink_functions(g: &Geometry, y: &[f64], out: &mut [f64]) {
    let [r1, ro] = g.bowl.kinks();
    let (r1s, ros) = (r1 * r1, ro * ro);
    let rot = Rotation::of_state(y);
    // the slices cut to the bearings: the loop runs without bounds checks
    let n = g.bearings;
    let (out, xi) = (&mut out[..4 * n], &g.xi[..n]);
    for i in 0..n {
        let (r, q) = ball_and_contact(y, &rot, i, xi[i]);
        let rr = r[0] * r[0] + r[1] * r[1];
        let qq = q[0] * q[0] + q[1] * q[1];
        out[4 * i] = rr - r1s;
        out[4 * i + 1] = rr - ros;
        out[4 * i + 2] = qq - r1s;
        out[4 * i + 3] = qq - ros;
    }
}

/// The jump of the platform's accelerations' derivative ∂(ü_x, ü_y, θ̈)/∂g_k across kink
/// `k` of [`kink_functions`] at the state y, in magnitude: at the sphere-to-cone edge (even
/// k, [`crate::bowl::Bowl::edge_dk_jump`]) and at the linear lip (odd k,
/// [`crate::bowl::Bowl::lip_dk_jump`]); `None` at the Hertzian lip, whose crossings are
/// always located.
///
/// Across a kink, bearing i's force f_i (Eq. 12) changes its derivative with respect to
/// ρ = |v|² (v = r_i or q_i, g_k = ρ − r_1² or ρ − r_o²) by Δf = m_i g [dk/dρ] v. It enters Eq. (11)'s
/// right-hand side as −½Δf in the force and −½(D w_i)ᵀΔf in the moment, and the
/// Schur-complement solve gives Δθ̈ = (Δb_θ − dᵀΔb_u) / I_G and Δü = Δb_u / M − d Δθ̈,
/// with d = D R_θ e and I_G = I_O − M|e|² (the generic model's solve).
pub fn kink_jump(g: &Geometry, y: &[f64], k: usize) -> Option<KinkJump> {
    let dk_jump = if k.is_multiple_of(2) {
        g.bowl.edge_dk_jump()
    } else {
        g.bowl.lip_dk_jump()?
    };
    let i = k / 4;
    let rot = Rotation::of_state(y);
    let (r, q) = ball_and_contact(y, &rot, i, g.xi[i]);
    let v = if k % 4 < 2 { r } else { q };
    let scale = g.bearing_mass[i] * g.gravity * dk_jump;
    let df = [scale * v[0], scale * v[1]];
    let w = [g.xi[i][0] + r[0] - y[UX], g.xi[i][1] + r[1] - y[UY]];
    let re = rot.apply(g.e);
    let d = [-re[1], re[0]];
    let db_u = [-0.5 * df[0], -0.5 * df[1]];
    let db_t = -0.5 * (w[0] * df[1] - w[1] * df[0]);
    let [ax, ay, alpha] = generic::solve_platform(g.total_mass, d, g.inertia_o, db_u, db_t);
    Some(KinkJump {
        start: VX,
        bounds: [ax.abs(), ay.abs(), alpha.abs()],
    })
}

/// `count` states spread over the bowl's regions (spherical centre, cone, lip), moving and
/// rotated, reproducible from `seed`: inputs for benchmarks and cross-checks.
pub fn representative_states(g: &Geometry, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|k| {
            let amp = [0.02, 0.12, 0.19][k % 3];
            let mut x = vec![0.0; g.n_states()];
            let ang = std::f64::consts::TAU * uniform();
            x[UX] = amp * ang.cos();
            x[UY] = amp * ang.sin();
            x[THETA] = 0.02 * (2.0 * uniform() - 1.0);
            x[VX] = 0.5 * (2.0 * uniform() - 1.0);
            x[VY] = 0.5 * (2.0 * uniform() - 1.0);
            x[OMEGA] = 0.2 * (2.0 * uniform() - 1.0);
            for i in 0..g.bearings {
                let p = bearing_displacement_vector(g, &x, i);
                let w = 0.4 + 0.2 * uniform();
                x[BALLS + 2 * i] = w * p[0];
                x[BALLS + 2 * i + 1] = w * p[1];
            }
            x
        })
        .collect()
}

/// Kink function `k` of [`kink_functions`] alone.
pub fn kink_function(g: &Geometry, y: &[f64], k: usize) -> f64 {
    let [r1, ro] = g.bowl.kinks();
    let i = k / 4;
    let r = [y[BALLS + 2 * i], y[BALLS + 2 * i + 1]];
    let rho = if k % 4 < 2 {
        r[0] * r[0] + r[1] * r[1]
    } else {
        let (_, q) = ball_and_contact(y, &Rotation::of_state(y), i, g.xi[i]);
        q[0] * q[0] + q[1] * q[1]
    };
    let edge = if k.is_multiple_of(2) { r1 } else { ro };
    rho - edge * edge
}

/// How far from its bowl's centre a ball may be before the state has left what the model
/// describes: [`OUTSIDE_BOWL`] lip radii. Past the lip (r_o) the bowl rises at the lip's
/// slope (s_o ≈ 100), so a ball there has climbed metres: the run has gone wrong (an
/// absurd input, a tolerance far too loose) and stops at once, saying where.
pub const OUTSIDE_BOWL: f64 = 3.0;

/// The first ball farther than [`OUTSIDE_BOWL`] r_o from its lower bowl's centre, described;
/// `None` while every ball is within. One comparison of |r_i|² per bearing, no trigonometry.
#[inline]
pub fn outside_bowl(g: &Geometry, y: &[f64]) -> Option<String> {
    let limit = OUTSIDE_BOWL * g.bowl.lip_radius;
    let outside = |r: &[f64]| !(r[0] * r[0] + r[1] * r[1] <= limit * limit);
    // every step asks, and nearly always every ball is inside: the whole array is
    // checked without a branch (the loop vectorises), and searched only when one is not
    let balls = &y[BALLS..BALLS + 2 * g.bearings];
    if !balls.chunks_exact(2).fold(false, |any, r| any | outside(r)) {
        return None;
    }
    let far = balls.chunks_exact(2).position(outside)?;
    let r = y[BALLS + 2 * far].hypot(y[BALLS + 2 * far + 1]);
    Some(format!(
        "the ball of bearing {} is r = {r:.4} m from its bowl's centre, beyond {OUTSIDE_BOWL} r_o = {limit} m (no bowl of this system reaches there)",
        far + 1
    ))
}

/// Names the bearings whose ball or upper-bowl contact is in the impact region.
pub fn describe_state(g: &Geometry, y: &[f64]) -> String {
    let mut hits = Vec::new();
    for i in 0..g.bearings {
        let (r, q) = ball_radii(g, y, i);
        if g.bowl.region(r) == Region::Lip || g.bowl.region(q) == Region::Lip {
            hits.push(format!("{} (r = {:.4} m, q = {:.4} m)", i + 1, r, q));
        }
    }
    if hits.is_empty() {
        format!("no bearing in the impact region (θ = {:.4} rad)", y[THETA])
    } else {
        format!(
            "in the impact region (r > r_o = {} m) of bearing {}",
            g.bowl.lip_radius,
            hits.join(", ")
        )
    }
}

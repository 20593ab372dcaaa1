//! Time integration: the problem and solver traits, tolerances, statistics and dense
//! output, and the methods.
//!
//! Integrators see only an [`OdeProblem`] (state size, right-hand side, an optional
//! Jacobian and its declared structure, the times where the right-hand side has kinks in
//! t), so the generic and compiled RIS models, and any other system, integrate alike. Each
//! accepted step is handed to an [`Observer`] as a [`DenseOutput`], which is how peaks and
//! histories are taken between step points. Every method's settings embed one
//! [`StepSettings`] (tolerances, step limits, kinks).

pub mod auto;
pub mod dopri5;
pub mod driver;
pub mod enclosure;
pub mod implicit;
pub mod radau5;
pub mod rodas;
pub mod settings;
#[cfg(test)]
mod stiff_tests;

pub use auto::Auto;
pub use dopri5::{Dopri5, Dopri5Settings, KeptStep};
pub use driver::{Attempt, Stepper, drive};
pub use enclosure::Bernstein;
pub use implicit::ImplicitSettings;
pub use radau5::Radau5;
pub use rodas::Rodas4;
pub use settings::StepSettings;

pub use crate::linalg::JacobianStructure;

use crate::error::Result;
use nalgebra::DMatrix;
use std::ops::{ControlFlow, Range};

/// An initial-value problem ẏ = f(t, y).
pub trait OdeProblem {
    /// Length of the state.
    fn dim(&self) -> usize;
    /// f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);
    /// ∂f/∂y into `jac` (dim × dim); returns false when no analytic Jacobian exists.
    fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut DMatrix<f64>) -> bool {
        false
    }
    /// Which entries of ∂f/∂y may be nonzero (default [`JacobianStructure::Dense`]): the
    /// implicit methods choose their linear solver from this declaration.
    fn jacobian_structure(&self) -> JacobianStructure {
        JacobianStructure::Dense
    }
    /// Sorted times where f is continuous but not smooth in t (for example the samples of a
    /// piecewise-linear record); integrators end a step exactly on each one.
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
    /// Number of kink functions: functions of the state whose sign changes where the
    /// right-hand side's derivative jumps.
    fn n_kinks(&self) -> usize {
        0
    }
    /// The kink functions at (t, y) into `g`.
    fn kinks(&self, _t: f64, _y: &[f64], _g: &mut [f64]) {}
    /// Kink function `k` alone at (t, y) (for root finding; by default through [`OdeProblem::kinks`]).
    fn kink(&self, k: usize, t: f64, y: &[f64]) -> f64 {
        let mut g = vec![0.0; self.n_kinks()];
        self.kinks(t, y, &mut g);
        g[k]
    }
    /// Whether kink `k` is mild: the jump in the right-hand side's derivative across it is
    /// small enough that an explicit step across it may be kept whole when its error
    /// estimate is well within the tolerance ([`StepSettings::kink_redo_error`]). By
    /// default none is.
    fn kink_is_mild(&self, _k: usize) -> bool {
        false
    }
    /// Bounds on the jump of ∂f/∂g_k across kink `k` at the state y, for the components of f
    /// it moves; `None` (the default) when there is none, and then every crossing of the
    /// kink is located exactly. With a bound, an explicit step whose stages run past the
    /// kink by little enough is kept ([`StepSettings::kink_error`]).
    fn kink_jump(&self, _k: usize, _y: &[f64]) -> Option<KinkJump> {
        None
    }
    /// The components of y that kink function `k` reads, as up to two ranges (by default
    /// all of them): root finding interpolates only these.
    fn kink_inputs(&self, _k: usize) -> [Range<usize>; 2] {
        [0..self.dim(), 0..0]
    }
    /// Where an accepted state has left the region the problem describes (for example, a
    /// ball far outside any bowl the system has): what happened and where, and the
    /// integration stops at once. `None` (the default) while the state is inside.
    fn leaves_domain(&self, _t: f64, _y: &[f64]) -> Option<String> {
        None
    }
    /// A short description of the state for error messages (for example, which bearing is
    /// in the impact region).
    fn describe(&self, _t: f64, _y: &[f64]) -> String {
        String::new()
    }
}

/// How much a kink moves the right-hand side: |[∂f_j/∂g]| ≤ `bounds[j - start]` for the
/// three components j = `start`, `start + 1`, `start + 2` of f, and no jump in the others
/// (for the RIS, the platform's accelerations ü_x, ü_y, θ̈).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinkJump {
    /// The first component of f the kink moves.
    pub start: usize,
    /// The bounds on the jump of ∂f_j/∂g, for j = start, start + 1, start + 2.
    pub bounds: [f64; 3],
}

impl KinkJump {
    /// The largest bound in units of the error norm's weights, for the states' values `a`
    /// and `b` at a step's ends: max_j bounds_j / (atol_j + rtol·max(|a_j|, |b_j|)).
    pub fn scaled(&self, tol: &Tolerances, a: &[f64], b: &[f64]) -> f64 {
        (self.bounds.iter().enumerate())
            .map(|(j, bound)| {
                let i = self.start + j;
                bound / tol.weight(i, a[i], b[i])
            })
            .fold(0.0, f64::max)
    }
}

/// Absolute tolerance: one value, or one per state.
#[derive(Clone, Debug, PartialEq)]
pub enum Atol {
    /// The same for every state.
    Scalar(f64),
    /// One per state.
    PerState(Vec<f64>),
}

impl Atol {
    /// The tolerance of state `i`.
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Atol::Scalar(a) => *a,
            Atol::PerState(v) => v[i],
        }
    }
}

/// Error tolerances: a step is accepted when the weighted RMS of its error estimate,
/// with weights atol_i + rtol·max(|y_i|, |ŷ_i|), is at most 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: Atol,
}

impl Default for Tolerances {
    /// rtol = 1e-6, atol = 1e-9 (the CLI defaults).
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: Atol::Scalar(1e-9),
        }
    }
}

impl Tolerances {
    /// Scalar tolerances.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol: Atol::Scalar(atol),
        }
    }

    /// The weight of state `i` in the error norm, atol_i + rtol·max(|a|, |b|), for its
    /// values a and b at a step's ends.
    #[inline]
    pub fn weight(&self, i: usize, a: f64, b: f64) -> f64 {
        self.atol.get(i) + self.rtol * a.abs().max(b.abs())
    }

    /// Checks that the tolerances are usable for a state of length `dim`.
    pub fn validate(&self, dim: usize) -> Result<()> {
        use crate::error::Error;
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return Err(Error::invalid(
                "rtol",
                format!("must be in (0, 1), got {}", self.rtol),
            ));
        }
        let ok = |a: f64| a.is_finite() && a >= 0.0;
        match &self.atol {
            Atol::Scalar(a) if !ok(*a) => {
                Err(Error::invalid("atol", format!("must be >= 0, got {a}")))
            }
            Atol::PerState(v) if v.len() != dim => Err(Error::invalid(
                "atol",
                format!("need {dim} values (one per state), got {}", v.len()),
            )),
            Atol::PerState(v) if !v.iter().all(|a| ok(*a)) => {
                Err(Error::invalid("atol", "every value must be >= 0"))
            }
            _ => Ok(()),
        }
    }
}

/// Work counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jac_evals: usize,
    /// Matrix factorisations.
    pub factorisations: usize,
    /// Linear solves (back-substitutions).
    pub linear_solves: usize,
    /// Steps that crossed a kink: located and stepped onto, or kept whole when within
    /// their tolerance ([`StepSettings::kink_error`], [`StepSettings::kink_redo_error`]).
    pub kink_events: usize,
    /// Switches between explicit and implicit integration (automatic method choice).
    pub method_switches: usize,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Self) {
        self.steps += o.steps;
        self.rejected += o.rejected;
        self.rhs_evals += o.rhs_evals;
        self.jac_evals += o.jac_evals;
        self.factorisations += o.factorisations;
        self.linear_solves += o.linear_solves;
        self.kink_events += o.kink_events;
        self.method_switches += o.method_switches;
    }
}

/// One accepted step with its continuous extension.
pub trait DenseOutput {
    /// Start of the step.
    fn t_prev(&self) -> f64;
    /// End of the step.
    fn t(&self) -> f64;
    /// State at the start.
    fn y_prev(&self) -> &[f64];
    /// State at the end.
    fn y(&self) -> &[f64];
    /// The state at `t` in [t_prev, t] into `out`; a shorter `out` gets the leading
    /// components only (cheap when only the platform states are wanted).
    fn interpolate(&self, t: f64, out: &mut [f64]);
    /// The time derivative of the interpolant at `t` (leading components, as for
    /// [`DenseOutput::interpolate`]).
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]);
    /// Component `k` of the interpolant over the whole step as a polynomial in Bernstein
    /// form, whose coefficients enclose it ([`Bernstein::range`]); `None` (the default)
    /// when the method does not offer one.
    fn bernstein(&self, _k: usize) -> Option<Bernstein> {
        None
    }
    /// Components `ks` of the interpolant in Bernstein form into `out` (as
    /// [`DenseOutput::bernstein`] gives them, in one call; an override gives the same);
    /// false when the method does not offer one for each, and `out` is then partly written.
    fn bernstein_each(&self, ks: &[usize], out: &mut [Bernstein]) -> bool {
        debug_assert_eq!(ks.len(), out.len(), "one enclosure per component");
        for (k, b) in ks.iter().zip(out) {
            match self.bernstein(*k) {
                Some(e) => *b = e,
                None => return false,
            }
        }
        true
    }
    /// The components `range` of the state at `t` into `out[range]` (by default through
    /// [`DenseOutput::interpolate`] of the leading components up to the range's end).
    fn interpolate_range(&self, t: f64, range: Range<usize>, out: &mut [f64]) {
        self.interpolate(t, &mut out[..range.end]);
    }
    /// Copies the step's interpolant of the leading `m` components into `into`, for an
    /// observer to evaluate after the integrator has moved on (its buffers are reused:
    /// keeping steps does not allocate once they have grown); false (the default) where
    /// the method cannot, and `into` is then unchanged.
    fn keep(&self, _m: usize, _into: &mut KeptStep) -> bool {
        false
    }
}

/// Receives the start of an integration and each accepted step.
pub trait Observer {
    /// Called once with the initial state.
    fn start(&mut self, _t0: f64, _y0: &[f64]) {}
    /// Called after each accepted step; `Break` ends the integration early.
    fn step(&mut self, step: &dyn DenseOutput) -> ControlFlow<()>;
    /// How many leading components of each step's interpolant [`Observer::step`] reads
    /// (default all): a method may leave the others unbuilt until the driver needs them.
    fn dense_components(&self) -> usize {
        usize::MAX
    }
}

/// An observer that ignores everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn step(&mut self, _: &dyn DenseOutput) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
    fn dense_components(&self) -> usize {
        0
    }
}

impl<A: Observer, B: Observer> Observer for (A, B) {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        self.0.start(t0, y0);
        self.1.start(t0, y0);
    }
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        let a = self.0.step(s);
        let b = self.1.step(s);
        if a.is_break() || b.is_break() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
    fn dense_components(&self) -> usize {
        self.0.dense_components().max(self.1.dense_components())
    }
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        (**self).start(t0, y0);
    }
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        (**self).step(s)
    }
    fn dense_components(&self) -> usize {
        (**self).dense_components()
    }
}

/// How an integration ended (a failure is an `Err`).
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Work done.
    pub stats: Stats,
    /// Time reached (t_end unless an observer stopped early).
    pub t: f64,
    /// State at `t`.
    pub y: Vec<f64>,
}

/// A time integrator.
pub trait Integrator {
    /// The method's name as reported in outputs.
    fn name(&self) -> &'static str;
    /// Integrates from (t0, y0) to t_end, handing each accepted step to `observer`.
    fn integrate<P: OdeProblem + ?Sized, O: Observer + ?Sized>(
        &mut self,
        problem: &P,
        t0: f64,
        y0: &[f64],
        t_end: f64,
        observer: &mut O,
    ) -> Result<Outcome>;
}

/// The weighted RMS norm used by the error controls: sqrt(mean((e_i / (atol_i + rtol·max(|a_i|, |b_i|)))²)).
#[inline]
pub fn error_norm(err: &[f64], a: &[f64], b: &[f64], tol: &Tolerances) -> f64 {
    let n = err.len();
    let (a, b) = (&a[..n], &b[..n]);
    let scaled = |i: usize, atol: f64| err[i] / (atol + tol.rtol * a[i].abs().max(b[i].abs()));
    let mut s = 0.0;
    match &tol.atol {
        Atol::Scalar(atol) => {
            for i in 0..n {
                let q = scaled(i, *atol);
                s += q * q;
            }
        }
        Atol::PerState(atol) => {
            for i in 0..n {
                let q = scaled(i, atol[i]);
                s += q * q;
            }
        }
    }
    (s / n as f64).sqrt()
}

/// [`error_norm`], scaling `err` in place first: the divisions then run in vector lanes
/// apart from the sum, which adds in the same order and so gives the same bits.
#[inline]
pub fn error_norm_scaling(err: &mut [f64], a: &[f64], b: &[f64], tol: &Tolerances) -> f64 {
    let n = err.len();
    let (a, b) = (&a[..n], &b[..n]);
    let rtol = tol.rtol;
    match &tol.atol {
        Atol::Scalar(atol) => {
            for i in 0..n {
                err[i] /= atol + rtol * a[i].abs().max(b[i].abs());
            }
        }
        Atol::PerState(atol) => {
            let atol = &atol[..n];
            for i in 0..n {
                err[i] /= atol[i] + rtol * a[i].abs().max(b[i].abs());
            }
        }
    }
    let mut s = 0.0;
    for q in err.iter() {
        s += q * q;
    }
    (s / n as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_norm_scaled_in_place_is_the_norm_to_the_bit() {
        // irrational-looking values of every sign and scale, NaN-free
        let v = |i: usize, s: f64| (i as f64 * 0.618_034 + s).sin() * 10f64.powi(i as i32 % 7 - 3);
        for n in [1, 3, 14, 18, 42, 43] {
            let err: Vec<f64> = (0..n).map(|i| 1e-7 * v(i, 0.1)).collect();
            let a: Vec<f64> = (0..n).map(|i| v(i, 1.3)).collect();
            let b: Vec<f64> = (0..n).map(|i| v(i, 2.9)).collect();
            let per_state = Tolerances {
                rtol: 1e-5,
                atol: Atol::PerState((0..n).map(|i| 1e-9 * (1.0 + i as f64)).collect()),
            };
            for tol in [Tolerances::new(1e-6, 1e-9), per_state] {
                let want = error_norm(&err, &a, &b, &tol);
                let mut scaled = err.clone();
                let got = error_norm_scaling(&mut scaled, &a, &b, &tol);
                assert_eq!(got.to_bits(), want.to_bits(), "n = {n}");
            }
        }
    }
}

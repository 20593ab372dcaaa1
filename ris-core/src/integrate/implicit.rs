//! What the implicit methods share: the Jacobian (analytic, or forward differences when the
//! problem has none), the first step, and their settings.

use super::{OdeProblem, Stats, StepSettings, Tolerances};
use crate::linalg::SolverKind;
use nalgebra::DMatrix;

/// Settings of the implicit methods ([`super::Radau5`], [`super::Rodas4`], and
/// [`super::Auto`], whose explicit method takes the same [`StepSettings`]), with defaults.
#[derive(Clone, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct ImplicitSettings {
    /// What every method shares (default [`StepSettings::default`]).
    pub step: StepSettings,
    /// The linear solver for the Newton matrices (default [`SolverKind::Auto`]: chosen from
    /// the problem's declared Jacobian structure; block-arrow on a problem that does not
    /// declare the RIS structure is an error).
    pub solver: SolverKind,
}

impl ImplicitSettings {
    /// These common settings, with the default solver choice.
    pub fn new(step: StepSettings) -> Self {
        Self {
            step,
            solver: SolverKind::Auto,
        }
    }

    /// With this linear solver.
    pub fn with_solver(mut self, solver: SolverKind) -> Self {
        self.solver = solver;
        self
    }
}

/// ∂f/∂y at (t, y) into `jac`: the problem's own Jacobian, or forward differences
/// (`f0` = f(t, y), `work` a scratch vector) when it has none.
pub(crate) fn jacobian<P: OdeProblem + ?Sized>(
    p: &P,
    t: f64,
    y: &[f64],
    f0: &[f64],
    jac: &mut DMatrix<f64>,
    y_work: &mut Vec<f64>,
    f_work: &mut Vec<f64>,
    stats: &mut Stats,
) {
    stats.jac_evals += 1;
    if p.jacobian(t, y, jac) {
        return;
    }
    let n = y.len();
    y_work.clear();
    y_work.extend_from_slice(y);
    f_work.resize(n, 0.0);
    for j in 0..n {
        let d = (f64::EPSILON * y[j].abs().max(1e-5)).sqrt();
        y_work[j] = y[j] + d;
        p.rhs(t, y_work, f_work);
        for i in 0..n {
            jac[(i, j)] = (f_work[i] - f0[i]) / d;
        }
        y_work[j] = y[j];
    }
    stats.rhs_evals += n;
}

/// A first step from the size of f (as Hairer's hinit, for a method of `order`).
pub(crate) fn first_step<P: OdeProblem + ?Sized>(
    p: &P,
    t0: f64,
    y0: &[f64],
    f0: &[f64],
    tol: &Tolerances,
    order: f64,
    h_max: f64,
    work: &mut Vec<f64>,
    f1: &mut Vec<f64>,
    stats: &mut Stats,
) -> f64 {
    let n = y0.len();
    let (mut dnf, mut dny) = (0.0, 0.0);
    for i in 0..n {
        let sk = tol.atol.get(i) + tol.rtol * y0[i].abs();
        dnf += (f0[i] / sk).powi(2);
        dny += (y0[i] / sk).powi(2);
    }
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    h = h.min(h_max);
    work.clear();
    work.extend(y0.iter().zip(f0).map(|(y, f)| y + h * f));
    f1.resize(n, 0.0);
    p.rhs(t0 + h, work, f1);
    stats.rhs_evals += 1;
    let mut der2 = 0.0;
    for i in 0..n {
        let sk = tol.atol.get(i) + tol.rtol * y0[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der12 = (der2.sqrt() / h).max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / (order + 1.0))
    };
    (100.0 * h).min(h1).min(h_max)
}

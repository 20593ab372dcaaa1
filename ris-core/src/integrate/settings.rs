//! The settings every integration method shares: tolerances, the first, largest and fixed
//! step, the step budget, kinks and the controller's safety factor. Each method's settings
//! embed one [`StepSettings`], and [`super::drive`] reads its loop's settings from it.

use super::Tolerances;

/// Steps every run may take whatever its span ([`StepSettings::step_budget`]).
pub const BUDGET_FLOOR: f64 = 100_000.0;
/// Steps per simulated second in the default budget ([`StepSettings::step_budget`]).
pub const BUDGET_PER_SECOND: f64 = 100_000.0;

/// The default [`StepSettings::kink_redo_error`]: every step that ran across a kink is redone
/// to end on it. Dormand–Prince's error estimate does not see all of a kink's effect: kept
/// steps cost about 1e-4 to 1e-3 relative in the peaks at 100-200 Hz records whatever the
/// tolerance (docs/integrators.md), so keeping them is a choice for loose tolerances.
pub const KINK_REDO_ERROR: f64 = 0.0;

/// The default [`StepSettings::kink_error`]: a kink's bounded contribution to a step's error
/// may be a tenth of the tolerance.
pub const KINK_ERROR: f64 = 0.1;

/// Settings common to every method, with documented defaults.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct StepSettings {
    /// Error tolerances (default rtol 1e-6, atol 1e-9).
    pub tol: Tolerances,
    /// Initial step; `None` lets the method estimate one (default).
    pub h_init: Option<f64>,
    /// Largest step (default: unbounded).
    pub h_max: f64,
    /// Step budget, accepted and rejected steps together; `None` (default) scales it with
    /// the span integrated ([`StepSettings::step_budget`]).
    pub max_steps: Option<usize>,
    /// Fixed steps of this size with no error control, for convergence studies (default
    /// `None`).
    pub fixed_step: Option<f64>,
    /// End steps on the problem's kinks (default true).
    pub kinks: bool,
    /// How far within its tolerance a step that ran across a mild kink
    /// ([`super::OdeProblem::kink_is_mild`]) must be for the explicit method to keep it
    /// whole instead of redoing it to end on the kink: the step is kept when its scaled
    /// error estimate is at most this. Default [`KINK_REDO_ERROR`], 0: no step is kept,
    /// every step across a kink is redone (every kink exact).
    pub kink_redo_error: f64,
    /// How much of its tolerance a step may spend on kinks it runs across without ending
    /// on them, by the problem's bound ([`super::OdeProblem::kink_jump`]). A step of size h
    /// whose stages run past kink k, from g_k(t₀) to g_k(t₁), is off by at most about
    ///
    /// |δy_j| ≤ h · |[∂f_j/∂g_k]| · min(|g_k(t₀)| W₋(φ), |g_k(t₁)| W₊(φ))
    ///
    /// (f differs from its smooth continuation across the kink by at most the jump times the
    /// distance in g; W₋ and W₊ are the method's quadrature weights on either side of the
    /// crossing at φ, [`super::driver::Stepper::kink_weights`]; the jump is taken at the
    /// step's end, or at its start when predicting). The explicit method keeps the step
    /// whole when the sum of these over the kinks it crossed, each weighted as in the
    /// error norm (largest over components), is at most `kink_error`; otherwise it redoes
    /// the step to end on the earliest kink. It also aims its steps at the first kink it
    /// predicts, from the last step's interpolant, to cost more than its share at the step's
    /// start, so that most crossings fall within a hair of a step's end and are kept. Not
    /// with fixed steps. Default [`KINK_ERROR`], 0.1; 0 locates every
    /// kink exactly.
    pub kink_error: f64,
    /// Safety factor of the step-size controller (default 0.9).
    pub safety: f64,
}

impl Default for StepSettings {
    fn default() -> Self {
        Self::new(Tolerances::default())
    }
}

impl StepSettings {
    /// The defaults with these tolerances.
    pub fn new(tol: Tolerances) -> Self {
        Self {
            tol,
            h_init: None,
            h_max: f64::INFINITY,
            max_steps: None,
            fixed_step: None,
            kinks: true,
            kink_redo_error: KINK_REDO_ERROR,
            kink_error: KINK_ERROR,
            safety: 0.9,
        }
    }

    /// With these tolerances.
    pub fn with_tol(mut self, tol: Tolerances) -> Self {
        self.tol = tol;
        self
    }

    /// With this initial step (`None`: estimated).
    pub fn with_h_init(mut self, h_init: Option<f64>) -> Self {
        self.h_init = h_init;
        self
    }

    /// With this largest step.
    pub fn with_h_max(mut self, h_max: f64) -> Self {
        self.h_max = h_max;
        self
    }

    /// With this step budget (`None`: scaled with the span, [`StepSettings::step_budget`]).
    pub fn with_max_steps(mut self, max_steps: Option<usize>) -> Self {
        self.max_steps = max_steps;
        self
    }

    /// The step budget for integrating over `span` seconds through `breakpoints` times
    /// where steps must end (a record's samples): the one set, or by default
    ///
    /// budget = 100 000 + 100 000 · span + 2 · breakpoints + 2 · span / h_min,
    ///
    /// where h_min is the fixed step or the largest step when either is set (the last term
    /// is absent otherwise). A run at tight tolerance takes a few thousand steps per
    /// simulated second beyond those its breakpoints force, so the default never stops a
    /// sound run, and a run whose steps have collapsed fails within seconds instead of
    /// grinding through millions of steps.
    pub fn step_budget(&self, span: f64, breakpoints: usize) -> usize {
        if let Some(n) = self.max_steps {
            return n;
        }
        let span = span.max(0.0);
        let h_min = self.fixed_step.unwrap_or(f64::INFINITY).min(self.h_max);
        let forced = if h_min.is_finite() && h_min > 0.0 {
            2.0 * span / h_min
        } else {
            0.0
        };
        let budget = BUDGET_FLOOR + BUDGET_PER_SECOND * span + 2.0 * breakpoints as f64 + forced;
        // saturating: an absurd span or step is caught by the driver's other checks
        budget.min(usize::MAX as f64 / 2.0) as usize
    }

    /// With fixed steps of this size (`None`: error control).
    pub fn with_fixed_step(mut self, fixed_step: Option<f64>) -> Self {
        self.fixed_step = fixed_step;
        self
    }

    /// With steps ending on the problem's kinks, or not.
    pub fn with_kinks(mut self, kinks: bool) -> Self {
        self.kinks = kinks;
        self
    }

    /// With this error estimate below which a step across a kink is kept whole (0: every
    /// kink exact).
    pub fn with_kink_redo_error(mut self, kink_redo_error: f64) -> Self {
        self.kink_redo_error = kink_redo_error;
        self
    }

    /// With this share of the tolerance that kinks a step runs across may take (0: every
    /// kink located exactly).
    pub fn with_kink_error(mut self, kink_error: f64) -> Self {
        self.kink_error = kink_error;
        self
    }

    /// With this safety factor.
    pub fn with_safety(mut self, safety: f64) -> Self {
        self.safety = safety;
        self
    }
}

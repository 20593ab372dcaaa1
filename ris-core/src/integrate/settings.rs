//! The settings every integration method shares: tolerances, the first, largest and fixed
//! step, the step budget, kinks and the controller's safety factor. Each method's settings
//! embed one [`StepSettings`], and [`super::drive`] reads its loop's settings from it.

use super::Tolerances;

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
    /// Step budget, accepted and rejected steps together (default 10 000 000).
    pub max_steps: usize,
    /// Fixed steps of this size with no error control, for convergence studies (default
    /// `None`).
    pub fixed_step: Option<f64>,
    /// End steps on the problem's kinks (default true).
    pub kinks: bool,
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
            max_steps: 10_000_000,
            fixed_step: None,
            kinks: true,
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

    /// With this step budget.
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.max_steps = max_steps;
        self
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

    /// With this safety factor.
    pub fn with_safety(mut self, safety: f64) -> Self {
        self.safety = safety;
        self
    }
}

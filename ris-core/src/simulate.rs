//! One simulation: a model, a ground motion, an integrator, the peaks and the statistics.

use crate::error::Result;
use crate::integrate::{
    Auto, Dopri5, Dopri5Settings, ImplicitSettings, Integrator, Observer, Radau5, Rodas4, Stats,
    StepSettings,
};
use crate::linalg::SolverKind;
use crate::model::{Forced, Model};
use crate::record::GroundMotion;
use crate::response::{PeakSampling, PeakTracker, Peaks};
use serde::Serialize;
use std::str::FromStr;
use std::time::Instant;

/// The integration methods available.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Method {
    /// Dormand–Prince 5(4) (explicit; the ode45 equivalent).
    #[default]
    Dopri5,
    /// RADAU5, the 3-stage Radau IIA method of order 5 (implicit).
    Radau5,
    /// Rodas4, a stiffly accurate Rosenbrock method of order 4 (linearly implicit).
    Rodas,
    /// Dormand–Prince while not stiff, Rodas4 while stiff, switched automatically.
    Auto,
}

impl Method {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Dopri5 => "dopri5",
            Method::Radau5 => "radau5",
            Method::Rodas => "rodas",
            Method::Auto => "auto",
        }
    }

    /// The method's full name, as reported in outputs.
    pub fn full_name(&self) -> &'static str {
        match self {
            Method::Dopri5 => "dopri5",
            Method::Radau5 => "radau5",
            Method::Rodas => "rodas4",
            Method::Auto => "auto(dopri5+rodas4)",
        }
    }

    /// All methods, in the order reports list them.
    pub const ALL: [Method; 4] = [Method::Dopri5, Method::Radau5, Method::Rodas, Method::Auto];
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "dopri5" | "dp5" | "ode45" => Ok(Method::Dopri5),
            "radau5" | "radau" => Ok(Method::Radau5),
            "rodas" | "rodas4" => Ok(Method::Rodas),
            "auto" => Ok(Method::Auto),
            other => Err(format!(
                "unknown method '{other}': expected dopri5, radau5, rodas or auto"
            )),
        }
    }
}

/// Options of one simulation, with defaults.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct SimOptions {
    /// Integration method (default dopri5).
    pub method: Method,
    /// The integrator's common settings: tolerances, step limits, step budget, kinks
    /// (default [`StepSettings::default`]: rtol 1e-6, atol 1e-9, kinks on, 10 000 000 steps).
    pub step: StepSettings,
    /// End time (s).
    pub duration: f64,
    /// Largest spacing of the samples the peaks are taken over (default 1 ms).
    pub peak_interval: f64,
    /// Initial state (default zero).
    pub x0: Option<Vec<f64>>,
    /// Linear solver of the implicit methods (default [`SolverKind::Auto`]: block-arrow,
    /// which the RIS models declare).
    pub solver: SolverKind,
    /// How the peaks' accelerations are sampled (default: from the dense output).
    pub peak_sampling: PeakSampling,
}

impl SimOptions {
    /// Defaults for a run of `duration` seconds.
    pub fn new(duration: f64) -> Self {
        Self {
            method: Method::Dopri5,
            step: StepSettings::default(),
            duration,
            peak_interval: 1e-3,
            x0: None,
            solver: SolverKind::Auto,
            peak_sampling: PeakSampling::Dense,
        }
    }

    /// With this method.
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }

    /// With these common integrator settings.
    pub fn with_step(mut self, step: StepSettings) -> Self {
        self.step = step;
        self
    }

    /// With this end time (s).
    pub fn with_duration(mut self, duration: f64) -> Self {
        self.duration = duration;
        self
    }

    /// With this largest spacing of the peaks' samples (s).
    pub fn with_peak_interval(mut self, peak_interval: f64) -> Self {
        self.peak_interval = peak_interval;
        self
    }

    /// With this initial state (`None`: zero).
    pub fn with_x0(mut self, x0: Option<Vec<f64>>) -> Self {
        self.x0 = x0;
        self
    }

    /// With this linear solver for the implicit methods.
    pub fn with_solver(mut self, solver: SolverKind) -> Self {
        self.solver = solver;
        self
    }

    /// With this sampling of the peaks' accelerations.
    pub fn with_peak_sampling(mut self, peak_sampling: PeakSampling) -> Self {
        self.peak_sampling = peak_sampling;
        self
    }
}

/// The result of one simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct SimResult {
    /// The method used.
    pub method: Method,
    /// Peaks (Eqs. 18-20).
    pub peaks: Peaks,
    /// Work done.
    pub stats: Stats,
    /// Time reached (s).
    pub t_end: f64,
    /// Final state.
    pub final_state: Vec<f64>,
    /// Wall-clock time of the integration (s).
    pub wall_s: f64,
}

/// Integrates `model` under `ground` and takes the peaks; `observer` sees every step too.
pub fn simulate<M: Model, G: GroundMotion, O: Observer + ?Sized>(
    model: &M,
    ground: &G,
    opts: &SimOptions,
    observer: &mut O,
) -> Result<SimResult> {
    let n = model.n_states();
    let x0 = match &opts.x0 {
        Some(x) if x.len() != n => {
            return Err(crate::Error::invalid(
                "x0",
                format!("need {n} values (6 + 2 per bearing), got {}", x.len()),
            ));
        }
        Some(x) => x.clone(),
        None => vec![0.0; n],
    };
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return Err(crate::Error::invalid(
            "duration",
            format!("must be positive, got {}", opts.duration),
        ));
    }
    if !(opts.peak_interval >= 1e-6 && opts.peak_interval.is_finite()) {
        return Err(crate::Error::invalid(
            "peak_interval",
            format!("must be at least 1e-6 s, got {}", opts.peak_interval),
        ));
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(crate::Error::invalid(
            "x0",
            format!("value {} is not finite", i + 1),
        ));
    }
    let problem = Forced::new(model, ground);
    let mut tracker = PeakTracker::new(model, ground, opts.peak_interval, opts.peak_sampling);
    let start = Instant::now();
    let mut obs = (&mut tracker, observer);
    let implicit = ImplicitSettings::new(opts.step.clone()).with_solver(opts.solver);
    let (t0, t1) = (0.0, opts.duration);
    let outcome = match opts.method {
        Method::Dopri5 => {
            let mut solver = Dopri5::new(Dopri5Settings::new(opts.step.clone()));
            solver.integrate(&problem, t0, &x0, t1, &mut obs)
        }
        Method::Radau5 => Radau5::new(implicit).integrate(&problem, t0, &x0, t1, &mut obs),
        Method::Rodas => Rodas4::new(implicit).integrate(&problem, t0, &x0, t1, &mut obs),
        Method::Auto => Auto::new(implicit).integrate(&problem, t0, &x0, t1, &mut obs),
    }?;
    let peaks = tracker.finish();
    Ok(SimResult {
        method: opts.method,
        peaks,
        stats: outcome.stats,
        t_end: outcome.t,
        final_state: outcome.y,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

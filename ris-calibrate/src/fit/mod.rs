//! The fit: a bounded trust-region Gauss–Newton (Levenberg–Marquardt) method whose every
//! step is a conic program solved by clarabel, started from the record and continued over
//! the time horizon.
//!
//! A free response is an oscillation, and the least-squares cost of an oscillation over
//! many cycles is riddled with local minima: a slope 5% off puts the model's tenth cycle
//! half a period out of phase. The fit therefore
//! 1. reads a start from the record (`start`): the slope from the measured half periods
//!    at their amplitudes, the damping scale by a line search over the first cycles;
//! 2. fits the first cycles, then doubles the window and fits again from there, until the
//!    whole record is in (`stages`); each stage starts inside the basin of the next;
//! 3. stops when the Gauss–Newton step is a negligible fraction of a standard error
//!    (the relative offset, `gauss_newton`), a test that does not depend on the
//!    record's length;
//! 4. reports standard errors from J = QR at the solution scaled by the residual variance,
//!    95% intervals as ±1.96 σ (`covariance`), and warnings: a misfit, and how far the
//!    estimates move when the input is interpolated the other way (`report`).

mod covariance;
mod evaluate;
mod gauss_newton;
mod report;
mod stages;
mod start;
mod step;

pub use report::{Report, StageReport};

use crate::error::{Error, Result};
use crate::params::{Kind, Param, value};
use crate::record::{Channel, FreeResponseRecord, estimate_noise};
use crate::residuals::respond_input;
use evaluate::{Target, scale_of};
use ris_core::System;
use ris_core::integrate::Tolerances;
use ris_core::record::{Interpolated, Interpolation};
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Where the residual Jacobian comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum JacobianSource {
    /// Forward sensitivity equations with the generated Jacobians.
    Sensitivity,
    /// Central differences of whole runs.
    FiniteDifference,
}

/// How a fit ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Status {
    /// The relative offset fell to the tolerance (or below the floor, with a trial step
    /// that did not lower the cost): the estimates are at the minimum to a small fraction
    /// of their standard errors.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No further progress: twelve trial steps in a row were rejected, the trust region
    /// shrank to nothing, or the step subproblem failed.
    Stalled,
}

/// Where the fit starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum StartFrom {
    /// The slope read from the record's half periods and the damping scale from a line
    /// search over its first cycles (where those are fitted); the rest from the system.
    Record,
    /// Every parameter at its value in the problem's system.
    System,
}

pub use crate::residuals::DEFAULT_INTERPOLATION;

/// Settings of a fit, with defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// Iteration limit of the final stage (default 40).
    pub max_iterations: usize,
    /// Converged when the relative offset is at or below this (default 1e-3).
    pub offset_tol: f64,
    /// Converged also when a trial step fails to lower the cost and the relative offset is
    /// at or below this (default 0.05): the simulations cannot resolve a better minimum.
    pub offset_floor: f64,
    /// Stalled when the trust radius shrinks below this (scaled; default 1e-9).
    pub xtol: f64,
    /// Initial trust radius in scaled units (default 0.5).
    pub initial_radius: f64,
    /// Integration tolerances (default rtol 1e-9, atol 1e-12).
    pub tol: Tolerances,
    /// Where J comes from (default: sensitivities).
    pub jacobian: JacobianSource,
    /// Where the fit starts (default: from the record).
    pub start: StartFrom,
    /// Fit the first cycles first and extend the window stage by stage (default true).
    pub continuation: bool,
    /// Estimate how far the result moves under the other input interpolation (default
    /// true; one extra run per record).
    pub input_sensitivity: bool,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            offset_tol: 1e-3,
            offset_floor: 0.05,
            xtol: 1e-9,
            initial_radius: 0.5,
            tol: Tolerances::new(1e-9, 1e-12),
            jacobian: JacobianSource::Sensitivity,
            start: StartFrom::Record,
            continuation: true,
            input_sensitivity: true,
        }
    }
}

/// One record in a fit: the record, its system, its channels' noise levels, the samples
/// fitted and how its input is interpolated.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The record.
    pub record: FreeResponseRecord,
    /// The system it was measured on (the fitted parameters start from its values).
    pub system: System,
    /// Noise σ per channel (estimated from the record where not given).
    pub noise: BTreeMap<Channel, f64>,
    /// Sample range [first, last) in the fit.
    pub window: (usize, usize),
    /// The record's input, joined as the record declares (else [`DEFAULT_INTERPOLATION`];
    /// set it with [`Problem::with_interpolation`]), built once for every run of the fit
    /// from the record's input as it was when the problem was made.
    input: Arc<Interpolated>,
}

impl Problem {
    /// A problem over `window` seconds (None: all), with noise levels given or estimated.
    pub fn new(
        record: FreeResponseRecord,
        system: System,
        window: Option<(f64, f64)>,
        given: &BTreeMap<Channel, f64>,
    ) -> Result<Self> {
        let t = &record.time;
        let (i0, i1) = match window {
            Some((a, b)) => (
                t.partition_point(|x| *x < a),
                t.partition_point(|x| *x <= b),
            ),
            None => (0, t.len()),
        };
        if i1 <= i0 + 4 {
            return Err(Error::invalid(
                "window",
                format!(
                    "the window holds {} samples of {}",
                    i1.saturating_sub(i0),
                    record.name
                ),
            ));
        }
        let mut noise = BTreeMap::new();
        for (c, v) in &record.channels {
            let s = given
                .get(c)
                .copied()
                .unwrap_or_else(|| estimate_noise(&v[i0..i1]));
            if !(s > 0.0 && s.is_finite()) {
                let why = if given.contains_key(c) {
                    "expected a positive σ".to_string()
                } else if i1 - i0 < 8 {
                    format!(
                        "cannot be estimated from {} samples: give the channel's σ",
                        i1 - i0
                    )
                } else {
                    "estimated as zero (a channel without noise?): give the channel's σ".to_string()
                };
                return Err(Error::invalid(
                    "noise",
                    format!("{} of {}: noise level {s} {why}", c.column(), record.name),
                ));
            }
            noise.insert(*c, s);
        }
        let interpolation = record.input_interpolation.unwrap_or(DEFAULT_INTERPOLATION);
        let input = Arc::new(Interpolated::new(record.input.clone(), interpolation));
        Ok(Self {
            record,
            system,
            noise,
            window: (i0, i1),
            input,
        })
    }

    /// How the record's input samples are joined.
    pub fn interpolation(&self) -> Interpolation {
        self.input.interpolation()
    }

    /// The same problem with its input interpolated by `interpolation`.
    pub fn with_interpolation(mut self, interpolation: Interpolation) -> Self {
        if interpolation != self.interpolation() {
            self.input = Arc::new(Interpolated::new(self.record.input.clone(), interpolation));
        }
        self
    }
}

/// Checks the request before any run.
fn validate(problems: &[Problem], params: &[Param], s: &FitSettings) -> Result<()> {
    let positive = [
        ("offset_tol", s.offset_tol),
        ("offset_floor", s.offset_floor),
        ("initial_radius", s.initial_radius),
    ];
    if let Some((name, v)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        return Err(Error::invalid(
            *name,
            format!("{v}: expected a positive number"),
        ));
    }
    if problems.is_empty() {
        return Err(Error::invalid("problems", "give at least one record"));
    }
    for q in params {
        if !(q.lower <= q.upper) {
            return Err(Error::invalid(
                &q.name,
                format!("bounds [{}, {}] are not an interval", q.lower, q.upper),
            ));
        }
    }
    for pr in problems {
        let (i0, i1) = pr.window;
        if i0 >= i1 || i1 > pr.record.time.len() {
            return Err(Error::invalid(
                "window",
                format!("no samples of {} in the window", pr.record.name),
            ));
        }
        if let Some((c, _)) = pr
            .record
            .channels
            .iter()
            .find(|(c, _)| !pr.noise.get(c).is_some_and(|s| *s > 0.0 && s.is_finite()))
        {
            return Err(Error::invalid(
                "noise",
                format!(
                    "{} of {} has no positive noise level",
                    c.column(),
                    pr.record.name
                ),
            ));
        }
    }
    let planks = problems[0].system.cabinets + 1;
    if params
        .iter()
        .any(|q| matches!(q.kind, Kind::DampingPlank(_)))
        && problems.iter().any(|p| p.system.cabinets + 1 != planks)
    {
        return Err(Error::invalid(
            "params",
            "damping_plank needs every record to have the same number of planks",
        ));
    }
    Ok(())
}

/// The parameters' starting values in the first problem's system, within their bounds.
fn system_start(problems: &[Problem], params: &[Param]) -> Result<Vec<f64>> {
    params
        .iter()
        .map(|q| Ok(value(&problems[0].system, q)?.clamp(q.lower, q.upper)))
        .collect()
}

/// Fits `params` to the problems' records.
pub fn fit(problems: &[Problem], params: &[Param], settings: &FitSettings) -> Result<Report> {
    validate(problems, params, settings)?;
    let windows: Vec<(usize, usize)> = problems.iter().map(|p| p.window).collect();
    let full = Target {
        problems,
        windows: &windows,
        params,
        tol: &settings.tol,
    };
    let m = full.residuals();
    if m <= params.len() {
        return Err(Error::invalid(
            "window",
            format!(
                "{m} residuals cannot determine {} parameters: widen the window or add channels",
                params.len()
            ),
        ));
    }
    let mut evals = 0;
    let oscillation = start::oscillation(&full);
    let plan = if settings.continuation {
        stages::plan(problems, &oscillation)
    } else {
        vec![windows.clone()]
    };
    let mut p = system_start(problems, params)?;
    if settings.start == StartFrom::Record {
        read_start(&full, &plan[0], &oscillation, &mut p, &mut evals);
    }
    let d: Vec<f64> = params
        .iter()
        .zip(&p)
        .map(|(q, v)| 1.0 / scale_of(q, *v))
        .collect();
    let start_values = p.clone();
    let (outcome, stage_reports) = stages::run(&full, &plan, p, &d, settings, &mut evals)?;
    let sensitivity = settings
        .input_sensitivity
        .then(|| input_sensitivity(&full, &outcome, &mut evals));
    Ok(report::build(report::Parts {
        target: &full,
        outcome,
        start: start_values,
        stages: stage_reports,
        input_sensitivity: sensitivity,
        evaluations: evals,
        jacobian: settings.jacobian,
    }))
}

/// The start read from the record: the slope from its half periods, then the damping
/// scale by a line search over the first stage's samples.
fn read_start(
    full: &Target,
    first: &[(usize, usize)],
    oscillation: &start::Oscillation,
    p: &mut [f64],
    evals: &mut usize,
) {
    let params = full.params;
    if let Some(k) = params.iter().position(|q| q.kind == Kind::Slope) {
        let mut sys = full.problems[0].system.clone();
        if let Some(r) = params.iter().position(|q| q.kind == Kind::Radius) {
            sys.bowl.radius_m = p[r];
        }
        let bounds = (params[k].lower, params[k].upper);
        if let Some(s) = start::slope_from_periods(&sys, oscillation, bounds) {
            p[k] = s.clamp(params[k].lower, params[k].upper);
        }
    }
    if let Some(k) = params.iter().position(|q| q.kind == Kind::DampingScale) {
        let first_stage = Target {
            windows: first,
            ..*full
        };
        p[k] = start::damping_by_line_search(&first_stage, p, k, evals);
    }
}

/// How far each estimate moves, in standard errors, when every record's input is
/// interpolated the other way (the cubic ENO interpolant for linear and spline inputs,
/// linear for cubic: the alternatives that differ most at a pulse's corners): one
/// Gauss–Newton step from the solution with the other
/// input's residuals (first order in the change of input). A run that fails with the other
/// input gives the failure instead.
fn input_sensitivity(
    full: &Target,
    outcome: &gauss_newton::Outcome,
    evals: &mut usize,
) -> std::result::Result<report::InputSensitivity, String> {
    let other = |i: Interpolation| match i {
        Interpolation::Cubic => Interpolation::Linear,
        _ => Interpolation::Cubic,
    };
    let flipped: Vec<Problem> = full
        .problems
        .iter()
        .map(|p| p.clone().with_interpolation(other(p.interpolation())))
        .collect();
    let alt = Target {
        problems: &flipped,
        ..*full
    };
    let (r_alt, _) = alt
        .evaluate(&outcome.p, None, evals)
        .map_err(|e| e.to_string())?;
    let shift = covariance::gauss_newton_step(&outcome.j, &r_alt);
    let first = flipped[0].interpolation();
    let same = flipped.iter().all(|p| p.interpolation() == first);
    Ok(report::InputSensitivity {
        description: if same {
            first.name().to_string()
        } else {
            "the other way".to_string()
        },
        shift,
    })
}

/// A run's channels with their samples.
pub type Channels = Vec<(Channel, Vec<f64>)>;

/// The fitted model's channels for each problem (for plots).
pub fn fitted_channels(
    problems: &[Problem],
    params: &[Param],
    report: &Report,
    tol: &Tolerances,
) -> Result<Vec<Channels>> {
    let p: Vec<f64> = params.iter().map(|q| report.fitted[&q.name]).collect();
    problems
        .iter()
        .map(|pr| {
            let r = respond_input(
                &pr.system, &pr.record, &pr.input, params, &p, pr.window, false, tol,
            )?;
            Ok(r.values)
        })
        .collect()
}

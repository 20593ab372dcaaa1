//! `ris.simulate`: one run, as `ris simulate` makes it, with its history in memory.

use crate::error::{Error, Result, guard, value};
use crate::record::{PyRecord, Source};
use crate::system::PySystem;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ris::report::{FREE_RESPONSE_DURATION_S, SimReport};
use ris_core::integrate::{NoObserver, Tolerances};
use ris_core::model::{AnyModel, ModelChoice};
use ris_core::record::{Excitation, Signal};
use ris_core::response::{HistoryWriter, PeakSampling};
use ris_core::{Method, SimOptions, simulate as run_sim};

/// What a run needs besides the model and the ground.
pub struct RunArgs {
    /// Integration options (the duration set).
    pub opts: SimOptions,
    /// Incidence angle (degrees).
    pub angle: f64,
    /// Scaling.
    pub scale: f64,
    /// Output interval of the history (s), if one is kept.
    pub history_dt: Option<f64>,
}

/// The report as JSON text and the history as CSV text, if kept.
type Outcome = (String, Option<String>);

/// Runs `ground` on `model`; the history, when asked for, is the CSV `--history` writes.
fn run_on<S: Signal>(
    model: &AnyModel,
    ground: Excitation<S>,
    record: &str,
    warnings: Vec<String>,
    a: &RunArgs,
) -> Result<Outcome> {
    let (result, history) = match a.history_dt {
        Some(dt) => {
            let mut hist = HistoryWriter::new(model, &ground, dt, Vec::new());
            let r = run_sim(model, &ground, &a.opts, &mut hist)?;
            let bytes = hist.finish().map_err(|e| value(format!("history: {e}")))?;
            (r, Some(String::from_utf8_lossy(&bytes).into_owned()))
        }
        None => (run_sim(model, &ground, &a.opts, &mut NoObserver)?, None),
    };
    let report = SimReport::new(model, &result, &a.opts, record, a.angle, a.scale, warnings);
    Ok((report.to_json().to_string(), history))
}

/// The run of `rec` on `model` with `a` (the duration defaulting as the CLI's).
fn run(model: &AnyModel, rec: &Source, mut a: RunArgs, duration: Option<f64>) -> Result<Outcome> {
    match rec {
        Source::Sampled(r) => {
            a.opts.duration = duration.unwrap_or(r.duration());
            let ground = Excitation::new(r, a.scale, a.angle);
            run_on(model, ground, &r.name, r.warnings.clone(), &a)
        }
        Source::Pulse(p) => {
            a.opts.duration = duration.unwrap_or(FREE_RESPONSE_DURATION_S);
            let ground = Excitation::new(p, a.scale, a.angle);
            run_on(model, ground, p.name(), Vec::new(), &a)
        }
    }
}

/// A keyword's value must be a finite number.
fn finite(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(value(format!("{name} {v}: expected a finite number")))
    }
}

/// Parses a choice with the library's own parser, naming the keyword.
pub fn choice<T: std::str::FromStr<Err = String>>(name: &str, s: &str) -> Result<T> {
    s.parse().map_err(|e: String| value(format!("{name}: {e}")))
}

/// Tolerances as the CLI checks them.
pub fn tolerances(rtol: f64, atol: f64) -> Result<Tolerances> {
    if !(atol > 0.0 && atol.is_finite()) {
        return Err(value(format!(
            "atol {atol}: expected a positive number (the run starts from rest, where only atol bounds the error)"
        )));
    }
    Ok(Tolerances::new(rtol, atol))
}

/// The history CSV as a dict of numpy arrays keyed by its header.
fn history_dict<'py>(py: Python<'py>, csv: &str) -> PyResult<Bound<'py, PyDict>> {
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for l in lines {
        for (c, f) in cols.iter_mut().zip(l.split(',')) {
            c.push(f.parse().map_err(|_| value(format!("history: '{f}'")))?);
        }
    }
    let d = PyDict::new(py);
    for (n, c) in names.into_iter().zip(cols) {
        d.set_item(n, PyArray1::from_vec(py, c))?;
    }
    Ok(d)
}

/// One run: the JSON line of `ris simulate` (as text) and the history (a dict of arrays,
/// or None).
#[pyfunction]
#[pyo3(signature = (system, record, scale, angle, method, rtol, atol, duration, kinks, kink_redo_error, kink_error, model, history_dt, peak_dt, peaks, max_steps))]
pub fn simulate<'py>(
    py: Python<'py>,
    system: PyRef<'py, PySystem>,
    record: PyRef<'py, PyRecord>,
    scale: f64,
    angle: f64,
    method: &str,
    rtol: f64,
    atol: f64,
    duration: Option<f64>,
    kinks: bool,
    kink_redo_error: f64,
    kink_error: f64,
    model: Option<&str>,
    history_dt: Option<f64>,
    peak_dt: f64,
    peaks: &str,
    max_steps: Option<usize>,
) -> PyResult<(String, Option<Bound<'py, PyDict>>)> {
    finite("scale", scale)?;
    finite("angle", angle)?;
    if let Some(dt) = history_dt
        && !(dt.is_finite() && dt >= 1e-6)
    {
        return Err(value(format!("history_dt {dt}: expected at least 1e-6 s")).into());
    }
    let mut opts = SimOptions::new(0.0);
    opts.method = choice::<Method>("method", method)?;
    opts.step.tol = tolerances(rtol, atol)?;
    opts.step.kinks = kinks;
    opts.step.kink_redo_error = kink_redo_error;
    opts.step.kink_error = kink_error;
    opts.peak_interval = peak_dt;
    opts.peak_sampling = choice::<PeakSampling>("peaks", peaks)?;
    opts.step.max_steps = max_steps;
    let choice = match model {
        Some(m) => choice::<ModelChoice>("model", m)?,
        None => ModelChoice::default(),
    };
    let sys = system.inner.clone();
    let source = record.source.clone();
    let a = RunArgs {
        opts,
        angle,
        scale,
        history_dt,
    };
    let (json, hist) = py.detach(move || {
        guard(|| {
            let m = AnyModel::with_choice(&sys, choice).map_err(Error::from)?;
            run(&m, &source, a, duration)
        })
    })?;
    let hist = hist.map(|h| history_dict(py, &h)).transpose()?;
    Ok((json, hist))
}

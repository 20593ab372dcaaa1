//! `ris.calibrate`: a fit of the bowl and damping to free-response records, as `ris
//! calibrate` runs it with its default settings.

use crate::error::{Error, Result, guard, value};
use crate::system::PySystem;
use pyo3::prelude::*;
use ris::calibration::{record_system, report_json};
use ris_calibrate::params::{apply_bounds, parse_fit};
use ris_calibrate::record::DEFAULT_INPUT_CUTOFF_HZ;
use ris_calibrate::{FitSettings, FreeResponseRecord, Problem, fit};
use ris_core::integrate::Tolerances;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// The bounds as the command line's spec (`name=lo:hi,...`; Rust's `{}` prints each
/// number so that it parses back to itself).
fn bounds_spec(bounds: &BTreeMap<String, (Option<f64>, Option<f64>)>) -> String {
    let side = |v: &Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    bounds
        .iter()
        .map(|(k, (lo, hi))| format!("{k}={}:{}", side(lo), side(hi)))
        .collect::<Vec<_>>()
        .join(",")
}

/// Each record's problem, on the system it says (else `cabinets`, `ey`).
fn problems(
    paths: &[PathBuf],
    base: &ris_core::System,
    cabinets: Option<usize>,
    ey: Option<f64>,
    window: Option<(f64, f64)>,
) -> Result<Vec<Problem>> {
    let given = BTreeMap::new();
    paths
        .iter()
        .map(|path| {
            let rec = FreeResponseRecord::from_file_with_cutoff(path, DEFAULT_INPUT_CUTOFF_HZ)?;
            let sys = record_system(base, &rec, cabinets, ey).map_err(|e| match e {
                ris::Error::Invalid { field, message } => {
                    let arg = match field.as_str() {
                        "ey_m" => "ey".to_string(),
                        "cabinets" => "cabinets".to_string(),
                        other => format!("{}: {other}", path.display()),
                    };
                    value(format!("{arg}: {message}"))
                }
                other => value(other.to_string()),
            })?;
            sys.validate()
                .map_err(|e| value(format!("system for {}: {e}", path.display())))?;
            Ok(Problem::new(rec, sys, window, &given)?)
        })
        .collect()
}

/// Fits `fit` (parameter names) to the records; returns the JSON `ris calibrate` prints.
#[pyfunction]
#[pyo3(signature = (records, fit_params, cabinets, ey, bounds, window, system, rtol, max_iterations))]
pub fn calibrate(
    py: Python<'_>,
    records: Vec<PathBuf>,
    fit_params: Vec<String>,
    cabinets: Option<usize>,
    ey: Option<f64>,
    bounds: BTreeMap<String, (Option<f64>, Option<f64>)>,
    window: Option<(f64, f64)>,
    system: Option<PyRef<'_, PySystem>>,
    rtol: f64,
    max_iterations: usize,
) -> PyResult<String> {
    if records.is_empty() {
        return Err(value("records: give at least one free-response record").into());
    }
    if let Some((t0, t1)) = window
        && !(t0 < t1)
    {
        return Err(value(format!("window ({t0}, {t1}): T0 must be below T1")).into());
    }
    let base = system.map(|s| s.inner.clone()).unwrap_or_default();
    let spec = bounds_spec(&bounds);
    let list = fit_params.join(",");
    let out = py.detach(move || {
        guard(|| {
            let start = Instant::now();
            let problems = problems(&records, &base, cabinets, ey, window)?;
            let planks = problems[0].system.cabinets + 1;
            let mut params = parse_fit(&list, planks).map_err(Error::from)?;
            apply_bounds(&mut params, &spec).map_err(Error::from)?;
            let settings = FitSettings {
                max_iterations,
                tol: Tolerances::new(rtol, rtol * 1e-3),
                ..FitSettings::default()
            };
            let report = fit(&problems, &params, &settings)?;
            let wall = start.elapsed().as_secs_f64();
            Ok(report_json(&report, &problems, &records, wall).to_string())
        })
    })?;
    Ok(out)
}

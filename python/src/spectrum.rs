//! `ris.spectrum`: the pseudo-acceleration response spectrum of a record's x component.

use crate::error::{Result, value};
use crate::record::PyRecord;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::prelude::*;
use ris_core::spectrum::response_spectrum;
use ris_core::system::G;

/// Periods and spectral accelerations.
type Arrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Checks the damping ratio and periods as `ris spectrum` does.
fn check(damping: f64, periods: &[f64]) -> Result<()> {
    if !(0.0..1.0).contains(&damping) {
        return Err(value(format!("damping must be in [0, 1), got {damping}")));
    }
    if periods.is_empty() || !periods.iter().all(|p| *p > 0.0 && p.is_finite()) {
        return Err(value(
            "periods: expected one or more positive, finite periods (s)",
        ));
    }
    Ok(())
}

/// The periods (s) and the pseudo-spectral acceleration (g) at each, of the record's x
/// (or only) component, exact for its piecewise-linear samples.
#[pyfunction]
#[pyo3(signature = (record, damping, periods))]
pub fn spectrum<'py>(
    py: Python<'py>,
    record: PyRef<'py, PyRecord>,
    damping: f64,
    periods: PyArrayLike1<'py, f64, AllowTypeChange>,
) -> PyResult<Arrays<'py>> {
    let periods = periods.as_array().to_vec();
    check(damping, &periods)?;
    let rec = record.sampled("spectrum")?.clone();
    let sp = py.detach(|| response_spectrum(&rec, 0, damping, &periods));
    let psa: Vec<f64> = sp.iter().map(|p| p.psa_m_per_s2 / G).collect();
    Ok((PyArray1::from_vec(py, periods), PyArray1::from_vec(py, psa)))
}

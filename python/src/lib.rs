//! The native module of the `ris` Python package (`ris._native`): thin bindings over the
//! `ris-core`, `ris` and `ris-calibrate` libraries. The physics, the studies and the fits
//! are the libraries'; this crate converts arguments and results, maps errors to Python
//! exceptions, and runs long calls with the interpreter released.

mod calibrate;
mod error;
mod record;
mod simulate;
mod spectrum;
mod study;
mod system;

use pyo3::prelude::*;

/// The module `ris._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<system::PySystem>()?;
    m.add_class::<record::PyRecord>()?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(study::ida, m)?)?;
    m.add_function(wrap_pyfunction!(spectrum::spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::calibrate, m)?)?;
    m.add("SolverError", m.py().get_type::<error::SolverError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

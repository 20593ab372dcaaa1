//! `ris.Record`: a floor motion, read from a file, made from numpy arrays, the built-in
//! one, or the free-response table pulse.

use crate::error::{Error, Result, value};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::prelude::*;
use ris_core::record::{Record, Signal, TablePulse, builtin};
use std::path::PathBuf;

/// The spacing (s) at which the analytic table pulse is sampled for `t`, `agx`, `agy`
/// (the runs use the pulse itself).
const PULSE_SAMPLE_DT_S: f64 = 1e-4;

/// What a record holds.
#[derive(Clone)]
pub enum Source {
    /// Samples, linear between them.
    Sampled(Record),
    /// The analytic free-response table pulse.
    Pulse(TablePulse),
}

/// A floor-motion record (accelerations in m/s², times in s).
#[pyclass(name = "Record", module = "ris", frozen)]
pub struct PyRecord {
    /// The motion.
    pub source: Source,
}

impl PyRecord {
    /// The sampled record, or an error naming `what` needs one (the pulse is analytic).
    pub fn sampled(&self, what: &str) -> Result<&Record> {
        match &self.source {
            Source::Sampled(r) => Ok(r),
            Source::Pulse(_) => Err(value(format!(
                "{what}: the free-response pulse is not a sampled record; give a record (Record.read, Record.builtin, Record(t, ag=...))"
            ))),
        }
    }

    /// Times and both components (m/s²).
    fn samples(&self) -> (Vec<f64>, Vec<[f64; 2]>) {
        match &self.source {
            Source::Sampled(r) => (r.time.clone(), r.accel.clone()),
            Source::Pulse(p) => {
                let n = (p.duration() / PULSE_SAMPLE_DT_S).ceil() as usize;
                let t: Vec<f64> = (0..=n).map(|k| k as f64 * PULSE_SAMPLE_DT_S).collect();
                let a = t.iter().map(|&t| p.sample(t)).collect();
                (t, a)
            }
        }
    }
}

/// Samples from numpy arrays: `ag` alone (one component) or `agx` and `agy`.
fn from_arrays(
    name: &str,
    t: Vec<f64>,
    ag: Option<Vec<f64>>,
    agx: Option<Vec<f64>>,
    agy: Option<Vec<f64>>,
) -> Result<Record> {
    let same = |n: usize, what: &str| {
        if n == t.len() {
            Ok(())
        } else {
            Err(value(format!(
                "Record: {what} has {n} samples and t has {}",
                t.len()
            )))
        }
    };
    let (accel, biaxial): (Vec<[f64; 2]>, bool) = match (ag, agx, agy) {
        (Some(a), None, None) => {
            same(a.len(), "ag")?;
            (a.iter().map(|&v| [v, 0.0]).collect(), false)
        }
        (None, Some(x), Some(y)) => {
            same(x.len(), "agx")?;
            same(y.len(), "agy")?;
            (x.iter().zip(&y).map(|(&a, &b)| [a, b]).collect(), true)
        }
        _ => {
            return Err(value(
                "Record: give ag= (one component) or agx= and agy= (two), in m/s^2",
            ));
        }
    };
    Ok(Record::new(name, t, accel, biaxial)?)
}

/// A numpy array of `v`.
fn array<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// An optional array-like argument as a vector.
fn vec_of(a: Option<PyArrayLike1<'_, f64, AllowTypeChange>>) -> Option<Vec<f64>> {
    a.map(|a| a.as_array().to_vec())
}

#[pymethods]
impl PyRecord {
    /// A record from samples: times `t` (s, increasing) and `ag` (m/s², one component)
    /// or `agx` and `agy` (two).
    #[new]
    #[pyo3(signature = (t, ag=None, *, agx=None, agy=None, name="array"))]
    fn new(
        t: PyArrayLike1<'_, f64, AllowTypeChange>,
        ag: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        agx: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        agy: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        name: &str,
    ) -> PyResult<Self> {
        let t = t.as_array().to_vec();
        let rec = from_arrays(name, t, vec_of(ag), vec_of(agx), vec_of(agy))?;
        Ok(Self {
            source: Source::Sampled(rec),
        })
    }

    /// Reads a PEER .AT2 (values in g) or a CSV record, as the command line does.
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Self> {
        let rec = Record::from_file(&path).map_err(Error::from)?;
        Ok(Self {
            source: Source::Sampled(rec),
        })
    }

    /// The built-in floor motion (the default record of `ris ida`).
    #[staticmethod]
    fn builtin() -> Self {
        Self {
            source: Source::Sampled(builtin::surrogate()),
        }
    }

    /// The free-response table pulse (`ris simulate --free-response`).
    #[staticmethod]
    fn free_response() -> Self {
        Self {
            source: Source::Pulse(TablePulse::default()),
        }
    }

    /// Sample times (s); the pulse is sampled every 0.1 ms.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.samples().0)
    }

    /// The x (or only) component (m/s²).
    #[getter]
    fn agx<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.samples().1.iter().map(|a| a[0]).collect())
    }

    /// The y component (m/s²); zeros for a one-component record.
    #[getter]
    fn agy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.samples().1.iter().map(|a| a[1]).collect())
    }

    /// Its name (the file it came from).
    #[getter]
    fn name(&self) -> String {
        match &self.source {
            Source::Sampled(r) => r.name.clone(),
            Source::Pulse(p) => p.name().to_string(),
        }
    }

    /// Whether it has two components.
    #[getter]
    fn biaxial(&self) -> bool {
        matches!(&self.source, Source::Sampled(r) if r.biaxial)
    }

    /// Its length (s).
    #[getter]
    fn duration(&self) -> f64 {
        match &self.source {
            Source::Sampled(r) => r.duration(),
            Source::Pulse(p) => p.duration(),
        }
    }

    /// What reading it warned about.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        match &self.source {
            Source::Sampled(r) => r.warnings.clone(),
            Source::Pulse(_) => Vec::new(),
        }
    }

    /// Records are equal when their samples are (names aside).
    fn __eq__(&self, other: &Self) -> bool {
        self.biaxial() == other.biaxial() && self.samples() == other.samples()
    }

    fn __len__(&self) -> usize {
        self.samples().0.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "ris.Record(name='{}', samples={}, duration={} s, biaxial={})",
            self.name(),
            self.__len__(),
            self.duration(),
            self.biaxial()
        )
    }
}

//! `ris.System`: the array, with the fields `ris system` writes as flat keywords.

use crate::error::{Result, value};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ris_core::System;
use serde_json::Value;

/// Keyword aliases: the command line's flag names for the most-used fields.
const ALIASES: [(&str, &str); 3] = [("ex", "ex_m"), ("ey", "ey_m"), ("so", "lip_slope")];

/// The sections of the TOML file and the prefix their fields take as flat keywords.
const SECTIONS: [(&[&str], &str); 4] = [
    (&["bowl"], ""),
    (&["damping", "law"], "damping_law_"),
    (&["damping"], "damping_"),
    (&["balls"], "ball_"),
];

/// The array of cabinets, planks, bowls and balls (SI units; the paper's defaults).
#[pyclass(name = "System", module = "ris", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PySystem {
    /// The described system (validated).
    pub inner: System,
}

/// A Python value as JSON (numbers, strings, booleans, lists of numbers, and lists of
/// dicts of numbers for `cabinet`).
fn to_json(v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if let Ok(tables) = v.extract::<Vec<std::collections::BTreeMap<String, f64>>>()
        && !tables.is_empty()
    {
        return Ok(serde_json::to_value(tables).unwrap_or_default());
    }
    if let Ok(b) = v.extract::<bool>() {
        return Ok(Value::Bool(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(Value::from(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(Value::String(s));
    }
    let list: Vec<f64> = v.extract()?;
    Ok(Value::from(list))
}

/// The slot a flat keyword names in the system's JSON form.
fn slot<'a>(tree: &'a mut Value, key: &str) -> Option<&'a mut Value> {
    let key = ALIASES
        .iter()
        .find(|(a, _)| *a == key)
        .map_or(key, |(_, k)| *k);
    if tree.get(key).is_some_and(|v| !v.is_object()) {
        return tree.get_mut(key);
    }
    for (path, prefix) in SECTIONS {
        let Some(field) = key.strip_prefix(prefix) else {
            continue;
        };
        let mut node = &*tree;
        for p in path {
            node = node.get(p)?;
        }
        if node.get(field).is_some_and(|v| !v.is_object()) {
            let mut node = tree;
            for p in path {
                node = node.get_mut(p)?;
            }
            return node.get_mut(field);
        }
    }
    None
}

/// `tree` with the flat keyword `k` set to `v`, checked to be of the field's type.
fn set(tree: &mut Value, k: &str, v: &Value) -> Result<()> {
    if k == "cabinet" {
        return set_cabinet_list(tree, v);
    }
    let Some(s) = slot(tree, k) else {
        return Err(unknown(k));
    };
    *s = v.clone();
    // each field alone against the defaults, so that the message names the keyword
    let mut alone = serde_json::to_value(System::default()).map_err(|e| value(e.to_string()))?;
    if let Some(s) = slot(&mut alone, k) {
        *s = v.clone();
    }
    serde_json::from_value::<System>(alone).map_err(|e| value(format!("System: {k}={v}: {e}")))?;
    Ok(())
}

/// `tree` with its cabinets listed one by one (`cabinet=[{"mass_kg": ...}, ...]`, the
/// `[[cabinet]]` tables), N from their count unless `cabinets` says otherwise.
fn set_cabinet_list(tree: &mut Value, v: &Value) -> Result<()> {
    let list: Vec<ris_core::Cabinet> = serde_json::from_value(v.clone()).map_err(|e| {
        value(format!(
            "System: cabinet: expected a list of dicts with mass_kg (and ex_m, ey_m): {e}"
        ))
    })?;
    if list.is_empty() {
        return Err(value("System: cabinet: expected at least one cabinet"));
    }
    tree["cabinet"] = v.clone();
    tree["cabinets"] = Value::from(list.len());
    Ok(())
}

/// The error of a keyword that names no field.
fn unknown(k: &str) -> crate::error::Error {
    value(format!(
        "System: unknown field '{k}' (the fields `ris system` writes, flat: cabinets, ex, ey, slope, so, lip, damping_scale, radius_m, lip_radius_m, hertz_k, damping_model, damping_law_quadratic, ball_mass_kg, ...)"
    ))
}

/// The default system with `fields` set, validated.
fn build(fields: &[(String, Value)]) -> Result<System> {
    let mut tree = serde_json::to_value(System::default()).map_err(|e| value(e.to_string()))?;
    // the cabinet list first, so that a `cabinets` given with it is checked against it
    let (list, rest): (Vec<_>, Vec<_>) = fields.iter().partition(|(k, _)| k == "cabinet");
    if !list.is_empty() {
        for k in ["ex", "ey", "ex_m", "ey_m", "cabinet_mass_kg"] {
            if rest.iter().any(|(r, _)| r == k) {
                return Err(value(format!(
                    "System: {k}: the cabinets are listed one by one (cabinet=[...]), each \
                     with its own mass and eccentricity; give them there"
                )));
            }
        }
    }
    for (k, v) in list.into_iter().chain(rest) {
        set(&mut tree, k, v)?;
    }
    let sys: System = serde_json::from_value(tree).map_err(|e| value(format!("System: {e}")))?;
    sys.validate()
        .map_err(|e| value(format!("invalid system: {e}")))?;
    Ok(sys)
}

#[pymethods]
impl PySystem {
    /// The paper's system with the given fields changed.
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut list = Vec::new();
        for (k, v) in fields.into_iter().flat_map(|d| d.iter()) {
            list.push((k.extract::<String>()?, to_json(&v)?));
        }
        Ok(Self {
            inner: build(&list)?,
        })
    }

    /// Reads a TOML system file (as `ris system` writes it).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        let inner = System::from_toml_file(&path).map_err(crate::error::Error::from)?;
        inner
            .validate()
            .map_err(|e| value(format!("invalid system: {e}")))?;
        Ok(Self { inner })
    }

    /// The complete, commented TOML file (what `ris system` prints).
    fn to_toml(&self) -> String {
        self.inner.to_toml_commented().trim_end().to_string() + "\n"
    }

    /// N, the number of cabinets.
    #[getter]
    fn cabinets(&self) -> usize {
        self.inner.cabinets
    }

    /// e_x (m): the cabinets' own, or for cabinets listed one by one the array's centre of
    /// mass about O.
    #[getter]
    fn ex(&self) -> f64 {
        self.inner.centre_of_mass()[0]
    }

    /// e_y (m), as `ex`.
    #[getter]
    fn ey(&self) -> f64 {
        self.inner.centre_of_mass()[1]
    }

    /// Whether the cabinets are listed one by one (`[[cabinet]]` tables, `cabinet=[...]`).
    #[getter]
    fn listed(&self) -> bool {
        self.inner.has_cabinet_list()
    }

    /// Every cabinet's mass and eccentricity, as dicts `{"mass_kg", "ex_m", "ey_m"}` from
    /// the first plank on (a uniform array's repeated N times).
    #[getter]
    fn cabinet_list<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text =
            serde_json::to_string(&self.inner.cabinet_list()).map_err(|e| value(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Every field, nested as in the TOML file.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner).map_err(|e| value(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    fn __repr__(&self) -> String {
        if self.inner.has_cabinet_list() {
            let masses: Vec<f64> = self.inner.per_cabinet.iter().map(|c| c.mass_kg).collect();
            return format!(
                "ris.System(cabinets={}, masses_kg={masses:?}, slope={}, lip='{}')",
                self.inner.cabinets,
                self.inner.bowl.slope,
                self.inner.bowl.lip.name()
            );
        }
        format!(
            "ris.System(cabinets={}, ex={}, ey={}, slope={}, lip='{}')",
            self.inner.cabinets,
            self.inner.ex_m,
            self.inner.ey_m,
            self.inner.bowl.slope,
            self.inner.bowl.lip.name()
        )
    }
}

//! What `ris calibrate` (and the Python package's `ris.calibrate`) shares around the fit
//! of [`ris_calibrate`]: each record's system, and the JSON report of a fit.

use ris_calibrate::{FreeResponseRecord, Problem, Report};
use ris_core::System;
use serde_json::{Value, json};
use std::path::PathBuf;

/// The system a free-response record was measured on: `base`, with the record's own
/// `# cabinets`, `# ey_m` and `# ex_m` lines first, then `cabinets` and `ey_m` where the
/// record does not say (not validated).
pub fn record_system(
    base: &System,
    rec: &FreeResponseRecord,
    cabinets: Option<usize>,
    ey_m: Option<f64>,
) -> System {
    let mut sys = base.clone();
    sys.cabinets = rec.cabinets.or(cabinets).unwrap_or(sys.cabinets);
    sys.ey_m = rec.ey_m.or(ey_m).unwrap_or(sys.ey_m);
    sys.ex_m = rec.ex_m.unwrap_or(sys.ex_m);
    sys
}

/// The report of a fit as `ris calibrate` prints it: the fit's fields, the wall time (s),
/// the record files, each record's configuration and its table input's source.
pub fn report_json(
    report: &Report,
    problems: &[Problem],
    records: &[PathBuf],
    wall_s: f64,
) -> Value {
    // a FitReport is numbers, strings and lists: serialising cannot fail
    let mut out = serde_json::to_value(report).unwrap_or_default();
    out["wall_s"] = json!(wall_s);
    out["records"] = json!(
        records
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
    );
    out["systems"] = json!(
        problems
            .iter()
            .map(|p| json!({"cabinets": p.system.cabinets, "ex_m": p.system.ex_m, "ey_m": p.system.ey_m}))
            .collect::<Vec<_>>()
    );
    out["input"] = json!(
        problems
            .iter()
            .map(|p| p.record.input_source.clone())
            .collect::<Vec<_>>()
    );
    out
}

//! What `ris calibrate` (and the Python package's `ris.calibrate`) shares around the fit
//! of [`ris_calibrate`]: each record's system, and the JSON report of a fit.

use crate::error::{Error, Result};
use ris_calibrate::{FreeResponseRecord, Problem, Report};
use ris_core::System;
use serde_json::{Value, json};
use std::path::PathBuf;

/// The system a free-response record was measured on: `base`, with the record's own
/// `# cabinets`, `# ey_m` and `# ex_m` lines first, then `cabinets` and `ey_m` where the
/// record does not say (not validated).
///
/// A base that lists its cabinets one by one is the array as measured: the record's
/// `# cabinets` must then agree with it, and an eccentricity (the record's lines or
/// `ey_m`) or `cabinets` given for it is refused; the error names the argument or the
/// record's line.
pub fn record_system(
    base: &System,
    rec: &FreeResponseRecord,
    cabinets: Option<usize>,
    ey_m: Option<f64>,
) -> Result<System> {
    if base.has_cabinet_list() {
        return listed_record_system(base, rec, cabinets, ey_m);
    }
    let mut sys = base.clone();
    sys.cabinets = rec.cabinets.or(cabinets).unwrap_or(sys.cabinets);
    sys.ey_m = rec.ey_m.or(ey_m).unwrap_or(sys.ey_m);
    sys.ex_m = rec.ex_m.unwrap_or(sys.ex_m);
    Ok(sys)
}

/// [`record_system`] for a base whose cabinets are listed one by one: the record's lines
/// must agree with it (`# ex_m`, `# ey_m` with every cabinet's), and N and e_y cannot be
/// given for it.
fn listed_record_system(
    base: &System,
    rec: &FreeResponseRecord,
    cabinets: Option<usize>,
    ey_m: Option<f64>,
) -> Result<System> {
    let listed = |what: &str| {
        format!(
            "the system lists its {} cabinets one by one ([[cabinet]] tables), each with its \
             own eccentricity; {what}",
            base.cabinets
        )
    };
    if cabinets.is_some() {
        return Err(Error::invalid(
            "cabinets",
            listed("leave N to the system file"),
        ));
    }
    if ey_m.is_some() {
        return Err(Error::invalid(
            "ey_m",
            listed("leave e_y to the system file"),
        ));
    }
    if let Some(n) = rec.cabinets.filter(|n| *n != base.cabinets) {
        return Err(Error::invalid(
            "record.cabinets",
            listed(&format!("the record's '# cabinets = {n}' line disagrees")),
        ));
    }
    type Line = (&'static str, Option<f64>, fn(&ris_core::Cabinet) -> f64);
    let lines: [Line; 2] = [
        ("ex_m", rec.ex_m, |c| c.ex_m),
        ("ey_m", rec.ey_m, |c| c.ey_m),
    ];
    for (key, value, of) in lines {
        let Some(v) = value else { continue };
        if let Some(j) = base.per_cabinet.iter().position(|c| of(c) != v) {
            return Err(Error::invalid(
                format!("record.{key}"),
                listed(&format!(
                    "the record's '# {key} = {v}' line disagrees with cabinet {}'s {}",
                    j + 1,
                    of(&base.per_cabinet[j])
                )),
            ));
        }
    }
    Ok(base.clone())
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
            .map(|p| {
                let [ex_m, ey_m] = p.system.centre_of_mass();
                json!({"cabinets": p.system.cabinets, "ex_m": ex_m, "ey_m": ey_m})
            })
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

//! The level of a synthetic floor motion: a unit-level synthesis scaled so that a chosen
//! configuration first impacts at a chosen scaling (the paper: N ≥ 2 with e_y = 0 near 70%).

use super::run::first_impact_scale;
use crate::error::{Error, Result};
use ris_core::model::ModelChoice;
use ris_core::record::{Record, Signal};
use ris_core::{SimOptions, System};
use serde::Serialize;

/// How the surrogate's level was set.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Calibration {
    /// N of the configuration calibrated on.
    pub cabinets: usize,
    /// Its e_y (m).
    pub ey_m: f64,
    /// Loading angle (degrees).
    pub angle_deg: f64,
    /// The scaling at which the surrogate should first impact.
    pub target_scale: f64,
    /// The first impacting amplitude of the unit-level motion (A_FLX = 1 g), located to 0.25%.
    pub unit_first_impact: f64,
    /// The factor applied to the unit-level motion: unit_first_impact / target_scale.
    pub factor: f64,
}

/// Scales a unit-level synthesis so that `sys` with N = `cabinets`, e_y = `ey_m`, loaded at
/// `angle_deg`, first impacts at `target_scale` (the paper: N ≥ 2 with e_y = 0 near 70%).
///
/// The first impact is found by a 5% scan of the amplitude, then refined by 0.25% steps
/// between the last amplitude without impact and the first with one.
pub fn set_level(
    unit: &Record,
    sys: &System,
    cabinets: usize,
    ey_m: f64,
    angle_deg: f64,
    target_scale: f64,
    opts: &SimOptions,
) -> Result<(Record, Calibration)> {
    if !(target_scale.is_finite() && target_scale > 0.0) {
        return Err(Error::invalid(
            "target_scale",
            format!("must be a positive number, got {target_scale}"),
        ));
    }
    let mut o = opts.clone();
    o.duration = unit.duration();
    // the first scale in `scales` at which the configuration impacts
    let scan = |scales: &[f64]| {
        first_impact_scale(
            sys,
            ModelChoice::Auto,
            unit,
            cabinets,
            ey_m,
            angle_deg,
            scales,
            &o,
        )
    };
    let coarse: Vec<f64> = (1..=200).map(|k| 0.05 * k as f64).collect();
    let first = scan(&coarse)?
        .ok_or_else(|| Error::invalid("unit", "no impact up to 10× the unit-level motion"))?;
    let lo = first - 0.05;
    let fine: Vec<f64> = (1..=20)
        .map(|k| lo + 0.0025 * k as f64)
        .filter(|x| *x > 0.0)
        .collect();
    let unit_first_impact = scan(&fine)?.unwrap_or(first);
    let factor = unit_first_impact / target_scale;
    Ok((
        unit.scaled(factor),
        Calibration {
            cabinets,
            ey_m,
            angle_deg,
            target_scale,
            unit_first_impact,
            factor,
        },
    ))
}

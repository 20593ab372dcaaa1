//! One run of a study: the base system with a point's N and eccentricity, under the
//! point's record scaled and rotated, on the compiled model where ris has one.

use super::grid::Point;
use super::result::{ACCEL_LIMIT_G, PointResult, ResponseType, RunStatus, record_label};
use crate::error::{Error, Result};
use ris_core::integrate::NoObserver;
use ris_core::model::{AnyModel, ModelChoice};
use ris_core::record::{Excitation, Record};
use ris_core::system::{G, System};
use ris_core::{Model, SimOptions, simulate};

/// Runs `point` on `model` (built for the point's N and eccentricity), under `record`
/// (labelled `label`) scaled and rotated; an integration failure is the result's status.
pub fn run_on<M: Model>(
    model: &M,
    record: &Record,
    label: &str,
    point: &Point,
    opts: &SimOptions,
) -> PointResult {
    let p = point;
    let ground = Excitation::new(record, p.scale, p.angle_deg);
    let base = PointResult {
        record: label.to_string(),
        cabinets: p.cabinets,
        ex_m: p.ex_m,
        ey_m: p.ey_m,
        angle_deg: p.angle_deg,
        scale: p.scale,
        a_max_g: f64::NAN,
        d_max_m: f64::NAN,
        theta_max_rad: f64::NAN,
        impact: false,
        response_type: None,
        first_impact_time_s: None,
        steps: 0,
        rejected: 0,
        rhs_evals: 0,
        kink_events: 0,
        wall_s: 0.0,
        status: RunStatus::Ok,
    };
    let start = std::time::Instant::now();
    match simulate(model, &ground, opts, &mut NoObserver) {
        Ok(r) => {
            let a = r.peaks.a_max_m_per_s2 / G;
            PointResult {
                a_max_g: a,
                d_max_m: r.peaks.d_max_m,
                theta_max_rad: r.peaks.theta_max_rad,
                impact: r.peaks.impact(),
                response_type: Some(ResponseType::classify(a, r.peaks.impact(), ACCEL_LIMIT_G)),
                first_impact_time_s: r.peaks.first_impact_time_s,
                steps: r.stats.steps,
                rejected: r.stats.rejected,
                rhs_evals: r.stats.rhs_evals,
                kink_events: r.stats.kink_events,
                wall_s: start.elapsed().as_secs_f64(),
                ..base
            }
        }
        Err(e) => PointResult {
            wall_s: start.elapsed().as_secs_f64(),
            status: RunStatus::Failed(e.to_string()),
            ..base
        },
    }
}

/// Runs one point: `base` with the point's N and eccentricity, under `record` scaled and
/// rotated. An integration failure is recorded in the result's status, not returned.
pub fn run_point(
    base: &System,
    choice: ModelChoice,
    record: &Record,
    label: &str,
    point: &Point,
    opts: &SimOptions,
) -> Result<PointResult> {
    let sys = point_system(base, point.cabinets, point.ex_m, point.ey_m)?;
    let model = AnyModel::with_choice(&sys, choice)?;
    Ok(run_on(&model, record, label, point, opts))
}

/// `base` with N = `cabinets` and eccentricity (`ex_m`, `ey_m`): a uniform base takes
/// them; a base that lists its cabinets one by one is kept as it is, and must have that N
/// and that centre of mass (its grid is [`ArrayLists::resolve`]'s).
///
/// [`ArrayLists::resolve`]: super::grid::ArrayLists::resolve
pub fn point_system(base: &System, cabinets: usize, ex_m: f64, ey_m: f64) -> Result<System> {
    if !base.has_cabinet_list() {
        let mut sys = base.clone();
        (sys.cabinets, sys.ex_m, sys.ey_m) = (cabinets, ex_m, ey_m);
        return Ok(sys);
    }
    let [ex, ey] = base.centre_of_mass();
    if (cabinets, ex_m, ey_m) != (base.cabinets, ex, ey) {
        return Err(Error::invalid(
            "grid",
            format!(
                "the system lists its {} cabinets one by one (centre of mass e = ({ex} m, {ey} m)), \
                 so a study keeps that array: N = {cabinets}, e = ({ex_m} m, {ey_m} m) is \
                 not it",
                base.cabinets
            ),
        ));
    }
    Ok(base.clone())
}

/// The smallest scale in `scales` (ascending) at which the point first impacts, if any.
pub fn first_impact_scale(
    base: &System,
    choice: ModelChoice,
    record: &Record,
    cabinets: usize,
    ey_m: f64,
    angle_deg: f64,
    scales: &[f64],
    opts: &SimOptions,
) -> Result<Option<f64>> {
    let label = record_label(record);
    for &scale in scales {
        let p = Point {
            record: 0,
            cabinets,
            ex_m: base.centre_of_mass()[0],
            ey_m,
            angle_deg,
            scale,
        };
        let r = run_point(base, choice, record, &label, &p, opts)?;
        if r.impact {
            return Ok(Some(scale));
        }
    }
    Ok(None)
}

//! What one run reports: the JSON object `ris simulate` prints (and the Python package's
//! `run.to_dict()`), built in one place so that every front end gives the same fields.

use ris_core::integrate::Atol;
use ris_core::{AnyModel, Model, SimOptions, SimResult};
use serde::Serialize;

/// The end time of a free-response run when none is given (s).
pub const FREE_RESPONSE_DURATION_S: f64 = 20.0;

/// One run's peaks (Eqs. 18-20), its configuration and the solver's work, as `ris
/// simulate` prints them (accelerations in g, lengths m, angles rad or degrees, times s).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct SimReport {
    /// The model's name.
    pub model: String,
    /// The method's full name.
    pub method: String,
    /// N.
    pub cabinets: usize,
    /// e_x (m): the cabinets' eccentricity, or for cabinets listed one by one the array's
    /// centre of mass about O.
    pub ex_m: f64,
    /// e_y (m), as `ex_m`.
    pub ey_m: f64,
    /// The record's name.
    pub record: String,
    /// Incidence angle (degrees).
    pub angle_deg: f64,
    /// Ground-motion scaling.
    pub scale: f64,
    /// Time reached (s).
    pub duration_s: f64,
    /// Peak total cabinet acceleration (g).
    pub a_max_g: f64,
    /// When it occurred (s).
    pub a_max_time_s: f64,
    /// Which cabinet (1-based).
    pub a_max_cabinet: usize,
    /// Peak bearing displacement (m).
    pub d_max_m: f64,
    /// When it occurred (s).
    pub d_max_time_s: f64,
    /// Which bearing (1-based).
    pub d_max_bearing: usize,
    /// Peak rotation (rad).
    pub theta_max_rad: f64,
    /// When it occurred (s).
    pub theta_max_time_s: f64,
    /// The rotation at which a bearing reaches the lip (rad).
    pub theta_o_rad: f64,
    /// Whether a ball reached the bowl's lip.
    pub impact: bool,
    /// The displacement counted as impact (m).
    pub impact_limit_m: f64,
    /// When the first impact occurred (s), if any.
    pub first_impact_time_s: Option<f64>,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jac_evals: usize,
    /// LU factorisations.
    pub factorisations: usize,
    /// Steps ended on a kink of the bowl.
    pub kink_events: usize,
    /// Switches between explicit and implicit stepping (`auto`).
    pub method_switches: usize,
    /// Whether kinks were located.
    pub kinks: bool,
    /// The error estimate within which a step across a kink was kept whole.
    pub kink_redo_error: f64,
    /// The share of each step's tolerance its kinks could take by their bound.
    pub kink_error: f64,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (one for every state; null when given per state).
    pub atol: Option<f64>,
    /// How the peaks were sampled, in words.
    pub peak_sampling: String,
    /// Wall time of the integration (s).
    pub wall_s: f64,
    /// What reading the record warned about.
    pub warnings: Vec<String>,
}

impl SimReport {
    /// The report of `result`, run on `model` with `opts` under `record` scaled by `scale`
    /// at `angle_deg` degrees; `warnings` are the record's.
    pub fn new(
        model: &AnyModel,
        result: &SimResult,
        opts: &SimOptions,
        record: &str,
        angle_deg: f64,
        scale: f64,
        warnings: Vec<String>,
    ) -> Self {
        let g = model.geometry();
        let p = &result.peaks;
        let s = &result.stats;
        let [ex_m, ey_m] = g.e;
        Self {
            model: model.name().to_string(),
            method: result.method.full_name().to_string(),
            cabinets: g.cabinets,
            ex_m,
            ey_m,
            record: record.to_string(),
            angle_deg,
            scale,
            duration_s: result.t_end,
            a_max_g: p.a_max_g(),
            a_max_time_s: p.a_max_time_s,
            a_max_cabinet: p.a_max_cabinet,
            d_max_m: p.d_max_m,
            d_max_time_s: p.d_max_time_s,
            d_max_bearing: p.d_max_bearing,
            theta_max_rad: p.theta_max_rad,
            theta_max_time_s: p.theta_max_time_s,
            theta_o_rad: g.theta_o,
            impact: p.impact(),
            impact_limit_m: p.impact_limit_m,
            first_impact_time_s: p.first_impact_time_s,
            steps: s.steps,
            rejected: s.rejected,
            rhs_evals: s.rhs_evals,
            jac_evals: s.jac_evals,
            factorisations: s.factorisations,
            kink_events: s.kink_events,
            method_switches: s.method_switches,
            kinks: opts.step.kinks,
            kink_redo_error: opts.step.kink_redo_error,
            kink_error: opts.step.kink_error,
            rtol: opts.step.tol.rtol,
            atol: match opts.step.tol.atol {
                Atol::Scalar(a) => Some(a),
                Atol::PerState(_) => None,
            },
            peak_sampling: format!(
                "{} at every step end and every {} s",
                opts.peak_sampling.source(),
                opts.peak_interval
            ),
            wall_s: result.wall_s,
            warnings,
        }
    }

    /// The report as a JSON value (keys in sorted order, as `ris simulate` prints them).
    pub fn to_json(&self) -> serde_json::Value {
        // every field is a number, string, bool, option or list: serialising cannot fail
        serde_json::to_value(self).unwrap_or_default()
    }
}

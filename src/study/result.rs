//! The result of one run of a study: its peaks, the paper's response type (Section 4.2), its
//! work, and whether it ran.

use ris_core::record::Record;
use serde::{Deserialize, Serialize};

/// The paper's response types (Section 4.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ResponseType {
    /// a_max ≤ 0.3 g: the equipment stays operational.
    I,
    /// a_max > 0.3 g without impact.
    II,
    /// a_max > 0.3 g with impact (d_max ≥ 2 r_o).
    III,
}

impl ResponseType {
    /// Classifies a peak response; `limit_g` is the equipment limit (0.3 g).
    pub fn classify(a_max_g: f64, impact: bool, limit_g: f64) -> Self {
        match (a_max_g > limit_g, impact) {
            (false, _) => ResponseType::I,
            (true, false) => ResponseType::II,
            (true, true) => ResponseType::III,
        }
    }

    /// "I", "II" or "III".
    pub fn name(&self) -> &'static str {
        match self {
            ResponseType::I => "I",
            ResponseType::II => "II",
            ResponseType::III => "III",
        }
    }
}

/// The equipment limit of Section 4.1 (IBM, heavy floor-mounted machines): 0.3 g.
pub const ACCEL_LIMIT_G: f64 = 0.3;

/// The result of one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// The record's name.
    pub record: String,
    /// N.
    pub cabinets: usize,
    /// e_x (m): the cabinets' eccentricity, or for cabinets listed one by one the array's
    /// centre of mass about O.
    pub ex_m: f64,
    /// e_y (m), as `ex_m`.
    pub ey_m: f64,
    /// Loading angle (degrees).
    pub angle_deg: f64,
    /// Scaling.
    pub scale: f64,
    /// a^t_max (g).
    pub a_max_g: f64,
    /// d_max (m).
    pub d_max_m: f64,
    /// θ_max (rad).
    pub theta_max_rad: f64,
    /// d_max ≥ 2 r_o.
    pub impact: bool,
    /// I, II or III (none when the run failed).
    pub response_type: Option<ResponseType>,
    /// When d first reached 2 r_o (s).
    pub first_impact_time_s: Option<f64>,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Kinks located.
    pub kink_events: usize,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// Whether the run integrated to the end, or why not.
    pub status: RunStatus,
}

/// Whether a run integrated to its end. A failed run is a result of the study (recorded,
/// not retried), not an error of it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum RunStatus {
    /// The run reached the end of its record.
    Ok,
    /// The integration failed; the reason, as the integrator gave it.
    Failed(String),
}

impl RunStatus {
    /// Whether the run reached the end of its record.
    pub fn is_ok(&self) -> bool {
        matches!(self, RunStatus::Ok)
    }
}

impl std::fmt::Display for RunStatus {
    /// `ok`, or `failed: ` and the reason.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunStatus::Ok => f.write_str("ok"),
            RunStatus::Failed(why) => write!(f, "failed: {why}"),
        }
    }
}

impl PointResult {
    /// The point's identity: record, N, e_x, e_y, angle, scale (to 1e-9).
    pub fn key(&self) -> String {
        point_key(
            &self.record,
            self.cabinets,
            self.ex_m,
            self.ey_m,
            self.angle_deg,
            self.scale,
        )
    }
}

/// The identity of a point, as used to resume and merge.
pub fn point_key(record: &str, n: usize, ex: f64, ey: f64, angle: f64, scale: f64) -> String {
    format!("{record}|{n}|{ex:.9}|{ey:.9}|{angle:.9}|{scale:.9}")
}

/// A record's name as stored in results: its file name, without commas.
pub fn record_label(rec: &Record) -> String {
    let name = std::path::Path::new(&rec.name)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| rec.name.clone());
    name.replace([',', '|', '\n'], "_")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn response_types_follow_section_4_2() {
        assert_eq!(ResponseType::classify(0.2, false, 0.3), ResponseType::I);
        assert_eq!(ResponseType::classify(0.31, false, 0.3), ResponseType::II);
        assert_eq!(ResponseType::classify(2.0, true, 0.3), ResponseType::III);
    }
}

//! Incremental dynamic analysis (the paper's Section 4): peak responses over a grid of
//! configurations (N, e_x, e_y, loading angle) and ground-motion scalings, on one or more
//! records; the response types of Section 4.2; the performance curves of Fig. 15.
//!
//! A study is a list of points in a fixed order. `--shard k/n` takes every n-th point from
//! the k-th (round robin, so that shards get similar mixes of cheap and costly points);
//! [`store`] appends each finished point to `results.csv` at once, resumes by skipping
//! finished points, and merges shards.

pub mod performance;
pub mod store;

use crate::Model;
use crate::error::{Error, Result};
use crate::model::{ModelChoice, ModelVisitor, with_model};
use crate::record::{Excitation, Record};
use crate::simulate::{SimOptions, simulate};
use crate::system::{G, System};
use serde::{Deserialize, Serialize};

/// The grid of a study. Every combination is one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Numbers of cabinets.
    pub cabinets: Vec<usize>,
    /// e_x values (m).
    pub ex_m: Vec<f64>,
    /// e_y values (m).
    pub ey_m: Vec<f64>,
    /// Loading angles (degrees).
    pub angles_deg: Vec<f64>,
    /// Ground-motion scalings.
    pub scales: Vec<f64>,
}

impl Default for Grid {
    /// The paper's grid: N = 1, 2, 4, 8; e_x = 0; e_y = 0, 0.12, 0.24, 0.36 m; 0° and 90°;
    /// scales 0.05 to 1.0 in steps of 0.05 (640 points).
    fn default() -> Self {
        Self {
            cabinets: vec![1, 2, 4, 8],
            ex_m: vec![0.0],
            ey_m: vec![0.0, 0.12, 0.24, 0.36],
            angles_deg: vec![0.0, 90.0],
            scales: (1..=20).map(|k| k as f64 * 0.05).collect(),
        }
    }
}

/// One point of a study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Index into the study's records.
    pub record: usize,
    /// N.
    pub cabinets: usize,
    /// e_x (m).
    pub ex_m: f64,
    /// e_y (m).
    pub ey_m: f64,
    /// Loading angle (degrees).
    pub angle_deg: f64,
    /// Ground-motion scaling.
    pub scale: f64,
}

impl Grid {
    /// Every point for `n_records` records, in the study's fixed order.
    pub fn points(&self, n_records: usize) -> Vec<Point> {
        let mut out = Vec::new();
        for record in 0..n_records {
            for &cabinets in &self.cabinets {
                for &ex_m in &self.ex_m {
                    for &ey_m in &self.ey_m {
                        for &angle_deg in &self.angles_deg {
                            for &scale in &self.scales {
                                out.push(Point {
                                    record,
                                    cabinets,
                                    ex_m,
                                    ey_m,
                                    angle_deg,
                                    scale,
                                });
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// Checks the grid's values.
    pub fn validate(&self) -> Result<()> {
        if self.cabinets.is_empty()
            || self.ey_m.is_empty()
            || self.ex_m.is_empty()
            || self.angles_deg.is_empty()
            || self.scales.is_empty()
        {
            return Err(Error::invalid(
                "grid",
                "every list (cabinets, ex, ey, angles, scales) needs at least one value",
            ));
        }
        if let Some(s) = self.scales.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(Error::invalid(
                "scales",
                format!("scales must be >= 0, got {s}"),
            ));
        }
        if self.cabinets.contains(&0) {
            return Err(Error::invalid("cabinets", "N must be >= 1"));
        }
        Ok(())
    }
}

/// A shard `k/n` (1 ≤ k ≤ n): the points with index ≡ k − 1 (mod n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 1-based.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Parses "k/n".
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || Error::invalid("shard", format!("expected k/n with 1 <= k <= n, got '{s}'"));
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// Whether point number `i` belongs to this shard.
    pub fn owns(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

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
    /// e_x (m).
    pub ex_m: f64,
    /// e_y (m).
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
    /// "ok", or why the run failed.
    pub status: String,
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

struct RunPoint<'a> {
    record: &'a Record,
    label: &'a str,
    point: &'a Point,
    opts: &'a SimOptions,
}

impl ModelVisitor for RunPoint<'_> {
    type Output = PointResult;
    fn visit<M: Model>(self, model: &M) -> PointResult {
        let p = self.point;
        let ground = Excitation::new(self.record, p.scale, p.angle_deg);
        let base = PointResult {
            record: self.label.to_string(),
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
            status: "ok".into(),
        };
        let start = std::time::Instant::now();
        match simulate(model, &ground, self.opts, &mut crate::integrate::NoObserver) {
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
                status: format!("failed: {e}").replace(',', ";"),
                ..base
            },
        }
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
    let mut sys = base.clone();
    sys.cabinets = point.cabinets;
    sys.ex_m = point.ex_m;
    sys.ey_m = point.ey_m;
    sys.validate()?;
    with_model(
        &sys,
        choice,
        RunPoint {
            record,
            label,
            point,
            opts,
        },
    )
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
            ex_m: base.ex_m,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_grid_has_640_points_and_shards_partition_it() {
        let g = Grid::default();
        let pts = g.points(1);
        assert_eq!(pts.len(), 640);
        let shards: Vec<Shard> = (1..=3).map(|k| Shard { k, n: 3 }).collect();
        let mut seen = vec![0; pts.len()];
        for s in &shards {
            for i in 0..pts.len() {
                if s.owns(i) {
                    seen[i] += 1;
                }
            }
        }
        assert!(seen.iter().all(|c| *c == 1));
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { k: 2, n: 5 });
        assert!(
            Shard::parse("0/5").is_err()
                && Shard::parse("6/5").is_err()
                && Shard::parse("x").is_err()
        );
    }

    #[test]
    fn response_types_follow_section_4_2() {
        assert_eq!(ResponseType::classify(0.2, false, 0.3), ResponseType::I);
        assert_eq!(ResponseType::classify(0.31, false, 0.3), ResponseType::II);
        assert_eq!(ResponseType::classify(2.0, true, 0.3), ResponseType::III);
    }
}

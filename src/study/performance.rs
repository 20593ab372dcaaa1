//! Performance curves (Fig. 15): for each configuration, the limiting scaling — the largest
//! scale below the first one that impacts — and, over several records, its median and
//! spread, the way IDA results are summarised in earthquake engineering.

use super::result::PointResult;
use serde::Serialize;
use std::collections::BTreeMap;

/// The limiting scale of one configuration on one record.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Limit {
    /// Record.
    pub record: String,
    /// N.
    pub cabinets: usize,
    /// e_x (m): the cabinets' eccentricity, or for cabinets listed one by one the array's
    /// centre of mass about O.
    pub ex_m: f64,
    /// e_y (m), as `ex_m`.
    pub ey_m: f64,
    /// Angle (degrees).
    pub angle_deg: f64,
    /// The largest scale below the first impact (the smallest scale if that one impacts
    /// already: 0 then).
    pub limit_scale: f64,
    /// The first scale that impacts, if any in the grid.
    pub first_impact_scale: Option<f64>,
    /// Whether a non-impacting scale lies above the first impact (the chaotic response near
    /// impact: the curve is not monotonic).
    pub non_monotonic: bool,
    /// Whether a scale below the first impact has no result or a failed run (the limit is
    /// then a lower bound).
    pub incomplete: bool,
}

/// The performance curve of every configuration (record, N, e_x, e_y, angle) in the
/// results: walking up the grid's `scales`, the largest scale below the first impact. A
/// scale with no result, or whose run failed, ends the walk: the limit is then only known
/// to be at least the last scale reached, and the row says `incomplete`.
pub fn limits(results: &[PointResult], scales: &[f64]) -> Vec<Limit> {
    let q = |v: f64| (v * 1e6).round() as i64;
    let mut groups: BTreeMap<(String, usize, i64, i64, i64), Vec<&PointResult>> = BTreeMap::new();
    for r in results {
        groups
            .entry((
                r.record.clone(),
                r.cabinets,
                q(r.ex_m),
                q(r.ey_m),
                q(r.angle_deg),
            ))
            .or_default()
            .push(r);
    }
    let mut grid: Vec<f64> = scales.to_vec();
    grid.sort_by(|a, b| a.total_cmp(b));
    grid.dedup();
    groups
        .into_values()
        .map(|g| {
            let at = |s: f64| g.iter().find(|r| q(r.scale) == q(s));
            let mut limit_scale = 0.0;
            let mut first_impact_scale = None;
            let mut incomplete = false;
            for s in &grid {
                match at(*s) {
                    Some(r) if r.status.is_ok() => {
                        if r.impact {
                            first_impact_scale = Some(r.scale);
                            break;
                        }
                        limit_scale = r.scale;
                    }
                    _ => {
                        incomplete = true;
                        break;
                    }
                }
            }
            let non_monotonic = first_impact_scale.is_some_and(|f| {
                g.iter()
                    .any(|r| r.status.is_ok() && !r.impact && q(r.scale) > q(f))
            });
            Limit {
                record: g[0].record.clone(),
                cabinets: g[0].cabinets,
                ex_m: g[0].ex_m,
                ey_m: g[0].ey_m,
                angle_deg: g[0].angle_deg,
                limit_scale,
                first_impact_scale,
                non_monotonic,
                incomplete,
            }
        })
        .collect()
}

/// The performance of one configuration over the records.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// N.
    pub cabinets: usize,
    /// e_x (m): the cabinets' eccentricity, or for cabinets listed one by one the array's
    /// centre of mass about O.
    pub ex_m: f64,
    /// e_y (m), as `ex_m`.
    pub ey_m: f64,
    /// Angle (degrees).
    pub angle_deg: f64,
    /// Records.
    pub records: usize,
    /// Median limiting scale.
    pub median: f64,
    /// 16th percentile.
    pub p16: f64,
    /// 84th percentile.
    pub p84: f64,
    /// Dispersion β, the standard deviation of ln(limit) over records with a positive limit.
    pub beta: f64,
    /// Records whose limit is only a lower bound (see [`Limit::incomplete`]).
    pub incomplete: usize,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.len() == 1 {
        return sorted[0];
    }
    let x = p * (sorted.len() - 1) as f64;
    let i = x.floor() as usize;
    let f = x - i as f64;
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// Median and spread of the limits over records, per configuration.
pub fn summarise(limits: &[Limit]) -> Vec<Summary> {
    let mut groups: BTreeMap<(usize, i64, i64, i64), Vec<&Limit>> = BTreeMap::new();
    let q = |v: f64| (v * 1e6).round() as i64;
    for l in limits {
        groups
            .entry((l.cabinets, q(l.ex_m), q(l.ey_m), q(l.angle_deg)))
            .or_default()
            .push(l);
    }
    groups
        .into_values()
        .map(|g| {
            let mut v: Vec<f64> = g.iter().map(|l| l.limit_scale).collect();
            v.sort_by(|a, b| a.total_cmp(b));
            let logs: Vec<f64> = v.iter().filter(|x| **x > 0.0).map(|x| x.ln()).collect();
            let beta = if logs.len() > 1 {
                let m = logs.iter().sum::<f64>() / logs.len() as f64;
                (logs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (logs.len() - 1) as f64).sqrt()
            } else {
                0.0
            };
            Summary {
                cabinets: g[0].cabinets,
                ex_m: g[0].ex_m,
                ey_m: g[0].ey_m,
                angle_deg: g[0].angle_deg,
                records: v.len(),
                median: percentile(&v, 0.5),
                p16: percentile(&v, 0.16),
                p84: percentile(&v, 0.84),
                beta,
                incomplete: g.iter().filter(|l| l.incomplete).count(),
            }
        })
        .collect()
}

/// performance.csv: one row per record and configuration.
pub fn limits_csv(limits: &[Limit]) -> String {
    let mut s = String::from(
        "record,cabinets,ex_m,ey_m,angle_deg,limit_scale,first_impact_scale,non_monotonic,incomplete\n",
    );
    for l in limits {
        s += &format!(
            "{},{},{},{},{},{},{},{},{}\n",
            l.record,
            l.cabinets,
            l.ex_m,
            l.ey_m,
            l.angle_deg,
            l.limit_scale,
            l.first_impact_scale
                .map(|v| v.to_string())
                .unwrap_or_default(),
            l.non_monotonic,
            l.incomplete
        );
    }
    s
}

/// performance_summary.csv: median and spread over records.
pub fn summary_csv(s: &[Summary]) -> String {
    let mut out = String::from(
        "cabinets,ex_m,ey_m,angle_deg,records,median_limit_scale,p16_limit_scale,p84_limit_scale,beta,incomplete_records\n",
    );
    for r in s {
        out += &format!(
            "{},{},{},{},{},{},{},{},{:.4},{}\n",
            r.cabinets,
            r.ex_m,
            r.ey_m,
            r.angle_deg,
            r.records,
            r.median,
            r.p16,
            r.p84,
            r.beta,
            r.incomplete
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::result::{PointResult, ResponseType, RunStatus};
    use super::*;

    fn r(rec: &str, scale: f64, impact: bool) -> PointResult {
        PointResult {
            record: rec.into(),
            cabinets: 2,
            ex_m: 0.0,
            ey_m: 0.0,
            angle_deg: 0.0,
            scale,
            a_max_g: 0.1,
            d_max_m: if impact { 0.2 } else { 0.1 },
            theta_max_rad: 0.0,
            impact,
            response_type: Some(ResponseType::I),
            first_impact_time_s: None,
            steps: 1,
            rejected: 0,
            rhs_evals: 1,
            kink_events: 0,
            wall_s: 0.0,
            status: RunStatus::Ok,
        }
    }

    #[test]
    fn limit_is_the_scale_below_the_first_impact() {
        let res = vec![
            r("a", 0.6, false),
            r("a", 0.65, false),
            r("a", 0.7, true),
            r("a", 0.75, false),
            r("a", 0.8, true),
        ];
        let grid = [0.6, 0.65, 0.7, 0.75, 0.8];
        let l = limits(&res, &grid);
        assert_eq!(l.len(), 1);
        assert!(!l[0].incomplete);
        assert_eq!(l[0].limit_scale, 0.65);
        assert_eq!(l[0].first_impact_scale, Some(0.7));
        assert!(l[0].non_monotonic);
        let res = vec![r("b", 0.6, false), r("b", 0.65, false)];
        assert_eq!(limits(&res, &[0.6, 0.65])[0].limit_scale, 0.65);
        assert_eq!(limits(&res, &[0.6, 0.65])[0].first_impact_scale, None);
        // a scale missing from the results (a shard's share) or failed ends the curve
        let l = limits(&res, &grid)[0].clone();
        assert_eq!((l.limit_scale, l.incomplete), (0.65, true));
        let mut res = vec![r("c", 0.6, false), r("c", 0.65, false), r("c", 0.7, true)];
        res[1].status = RunStatus::Failed("step size underflow".into());
        let l = limits(&res, &grid)[0].clone();
        assert_eq!((l.limit_scale, l.incomplete), (0.6, true));
        assert_eq!(l.first_impact_scale, None);
    }

    #[test]
    fn summary_gives_median_and_spread() {
        let mut res = Vec::new();
        let grid = [0.5, 0.55, 0.7, 0.75, 0.9, 0.95];
        for (rec, lim) in [("a", 0.5), ("b", 0.7), ("c", 0.9)] {
            for s in grid {
                res.push(r(rec, s, s > lim + 1e-9));
            }
        }
        let s = summarise(&limits(&res, &grid));
        assert_eq!(s.len(), 1);
        assert!((s[0].median - 0.7).abs() < 1e-12);
        assert!(s[0].p16 < 0.7 && s[0].p84 > 0.7 && s[0].beta > 0.0);
    }
}

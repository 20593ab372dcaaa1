//! `ris bench calibrate`: fit time, iterations and evaluations with sensitivity Jacobians
//! against finite differences, on the data/ free-response records; a long record fitted
//! from the paper's values by the default method (start from the record, continuation)
//! beside continuation alone and a single stage; and how well each input interpolation
//! keeps a sampled pulse's velocity; in one run.

use anyhow::{Context, Result};
use ris_calibrate::params::parse_fit;
use ris_calibrate::{FitSettings, FreeResponseRecord, JacobianSource, Problem, Report, fit};
use ris_core::System;
use ris_core::integrate::Tolerances;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

const N1: &str = include_str!("../../data/free_response_N1.csv");
const N2: &str = include_str!("../../data/free_response_N2.csv");

/// Fits slope and damping_scale to each record alone and to all jointly, with the Jacobian
/// from forward sensitivities and from central differences, interleaved, best of
/// --repeats; prints one JSON line per case and a summary.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Records (default: data/free_response_N1.csv and data/free_response_N2.csv, built in).
    #[arg(long = "record", value_name = "FILE")]
    records: Vec<PathBuf>,
    /// Parameters to fit.
    #[arg(long, value_name = "LIST", default_value = "slope,damping_scale")]
    fit: String,
    /// Relative tolerance of the simulations.
    #[arg(long, default_value_t = 1e-8, allow_negative_numbers = true)]
    rtol: f64,
    /// Timed repetitions of each fit (the best is reported).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Length (s) of the long synthetic record (N = 2, e_y = 0.122 m, 1 kHz, the
    /// closed-form pulse, fitted through the cubic input; truth slope 0.106, damping scale
    /// 1.2); 0 skips it.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    long_duration: f64,
    /// Also measure the basin: five synthetic records (N = 1, 2, 4; 20 and 60 s; 256 Hz and
    /// 1 kHz; 30-90°), each fitted from 15 starts (slope ÷1.5 to ×1.5, damping scale ÷3 to
    /// ×3) from the record and from the given values, in parallel (a few minutes).
    #[arg(long)]
    basin: bool,
}

fn problem(rec: FreeResponseRecord) -> Result<Problem> {
    let n = rec
        .cabinets
        .context("a benchmark record must say '# cabinets = N'")?;
    let mut sys = System::with_cabinets(n);
    sys.ey_m = rec.ey_m.unwrap_or(sys.ey_m);
    sys.ex_m = rec.ex_m.unwrap_or(sys.ex_m);
    Ok(Problem::new(rec, sys, None, &BTreeMap::new())?)
}

pub fn run(a: Args) -> Result<()> {
    let records: Vec<FreeResponseRecord> = if a.records.is_empty() {
        vec![
            FreeResponseRecord::parse(N1, "data/free_response_N1.csv")?,
            FreeResponseRecord::parse(N2, "data/free_response_N2.csv")?,
        ]
    } else {
        a.records
            .iter()
            .map(|p| FreeResponseRecord::from_file(p))
            .collect::<Result<_, _>>()?
    };
    let mut cases: Vec<(String, Vec<Problem>)> = Vec::new();
    for r in &records {
        cases.push((r.name.clone(), vec![problem(r.clone())?]));
    }
    if records.len() > 1 {
        let all = records
            .iter()
            .map(|r| problem(r.clone()))
            .collect::<Result<_>>()?;
        cases.push(("joint".into(), all));
    }
    let mut summary = Vec::new();
    'case: for (name, problems) in &cases {
        let planks = problems[0].system.cabinets + 1;
        let params = parse_fit(&a.fit, planks)?;
        let mut best: [Option<(f64, Report)>; 2] = [None, None];
        for _ in 0..a.repeats.max(1) {
            for (k, source) in [
                JacobianSource::Sensitivity,
                JacobianSource::FiniteDifference,
            ]
            .into_iter()
            .enumerate()
            {
                let settings = FitSettings {
                    tol: Tolerances::new(a.rtol, a.rtol * 1e-3),
                    jacobian: source,
                    ..FitSettings::default()
                };
                let t0 = Instant::now();
                let r = match fit(problems, &params, &settings) {
                    Ok(r) => r,
                    Err(e) => {
                        out!("{}", json!({"case": name, "skipped": e.to_string()}));
                        continue 'case;
                    }
                };
                let wall = t0.elapsed().as_secs_f64();
                if best[k].as_ref().is_none_or(|(w, _)| wall < *w) {
                    best[k] = Some((wall, r));
                }
            }
        }
        let [Some((ws, s)), Some((wf, f))] = best else {
            unreachable!("at least one repetition ran")
        };
        let line = json!({
            "case": name,
            "residuals": s.residuals,
            "sensitivity": {"wall_s": ws, "iterations": s.iterations, "evaluations": s.evaluations,
                "wall_per_evaluation_s": ws / s.evaluations as f64, "status": s.status, "fitted": s.fitted, "stderr": s.stderr},
            "fd": {"wall_s": wf, "iterations": f.iterations, "evaluations": f.evaluations,
                "wall_per_evaluation_s": wf / f.evaluations as f64, "status": f.status, "fitted": f.fitted, "stderr": f.stderr},
            "fd_over_sensitivity_wall": wf / ws,
            "fd_over_sensitivity_evaluations": f.evaluations as f64 / s.evaluations as f64,
        });
        out!("{line}");
        summary.push(json!({"case": name, "fd_over_sensitivity_wall": wf / ws}));
    }
    if a.long_duration > 0.0 {
        summary.push(long_record(&a)?);
    }
    summary.push(interpolation_table()?);
    if a.basin {
        summary.push(basin(a.rtol)?);
    }
    out!(
        "{}",
        json!({"summary": summary, "repeats": a.repeats, "rtol": a.rtol, "fit": a.fit})
    );
    Ok(())
}

/// The long record fitted three ways from slope 0.095, damping scale 1; prints one line
/// per method and returns the summary entry.
fn long_record(a: &Args) -> Result<serde_json::Value> {
    use ris_calibrate::StartFrom;
    use ris_calibrate::synth::{SynthSpec, free_response};
    let (slope, damping) = (0.106, 1.2);
    let mut truth = System::with_cabinets(2);
    truth.bowl.slope = slope;
    truth.damping.scale = damping;
    let spec = SynthSpec {
        fs_hz: 1000.0,
        duration_s: a.long_duration,
        noise_disp_m: 2e-4,
        analytic_input: true,
        ..SynthSpec::default()
    };
    let rec = free_response(&truth, &spec)?;
    // the pulse's corners fall on the 1 kHz samples: the cubic ENO input keeps its velocity
    let problem = Problem::new(rec, System::with_cabinets(2), None, &BTreeMap::new())?
        .with_interpolation(ris_core::record::Interpolation::Cubic);
    let params = parse_fit("slope,damping_scale", 3)?;
    let mut rows = Vec::new();
    for (method, start, continuation) in [
        (
            "record start + continuation (default)",
            StartFrom::Record,
            true,
        ),
        (
            "continuation from the given values",
            StartFrom::System,
            true,
        ),
        ("one stage from the given values", StartFrom::System, false),
    ] {
        let settings = FitSettings {
            tol: Tolerances::new(a.rtol, a.rtol * 1e-3),
            start,
            continuation,
            ..FitSettings::default()
        };
        let mut best: Option<(f64, Report)> = None;
        for _ in 0..a.repeats.max(1) {
            let t0 = Instant::now();
            let r = fit(std::slice::from_ref(&problem), &params, &settings)?;
            let wall = t0.elapsed().as_secs_f64();
            if best.as_ref().is_none_or(|(w, _)| wall < *w) {
                best = Some((wall, r));
            }
        }
        let (wall, r) = best.expect("at least one repetition ran");
        let z = |name: &str, v: f64| (r.fitted[name] - v) / r.stderr[name];
        let line = json!({
            "case": format!("N = 2, {} s at 1 kHz from slope 0.095, damping scale 1", a.long_duration),
            "method": method, "wall_s": wall, "iterations": r.iterations,
            "evaluations": r.evaluations, "status": r.status, "fitted": r.fitted,
            "stderr": r.stderr, "chi2_reduced": r.chi2_reduced,
            "slope_error_stderr": z("slope", slope), "damping_scale_error_stderr": z("damping_scale", damping),
        });
        out!("{line}");
        rows.push(json!({"method": method, "wall_s": wall, "status": r.status, "chi2_reduced": r.chi2_reduced}));
    }
    Ok(json!({"case": "long record", "methods": rows}))
}

/// A named one-axis acceleration history (m/s²).
type Signal1<'a> = Box<dyn Fn(f64) -> f64 + 'a>;

/// The velocity each interpolant of a pulse's samples keeps: the error at 0.3 s (after
/// the pulse, before the half-sine's stop) and its largest magnitude on the way, relative
/// to the velocity change (Simpson's rule, 64 panels per sample), for the Section 3.2
/// pulse (20 ms half-sines with corners) and smooth (C∞) bumps of 40 and 80 ms.
fn interpolation_table() -> Result<serde_json::Value> {
    use ris_core::record::{Interpolated, Interpolation, Record, Signal, TablePulse};
    let pulse = TablePulse::default();
    let bump = |width: f64| {
        // exp(−1/(1 − x²)) on |x| < 1, scaled to a velocity change of 0.75 m/s
        let shape = move |t: f64| {
            let x = 2.0 * (t - 0.1) / width - 1.0;
            if x.abs() < 1.0 {
                (-1.0 / (1.0 - x * x)).exp()
            } else {
                0.0
            }
        };
        let area = simpson(&shape, 0.1, 0.1 + width, 20_000);
        move |t: f64| 0.75 * shape(t) / area
    };
    let signals: Vec<(&str, Signal1<'_>)> = vec![
        (
            "half-sine pulse (Section 3.2)",
            Box::new(|t| pulse.sample(t)[0]),
        ),
        ("smooth bump, 40 ms", Box::new(bump(0.04))),
        ("smooth bump, 80 ms", Box::new(bump(0.08))),
    ];
    let mut rows = Vec::new();
    for (name, f) in &signals {
        let exact = simpson(f.as_ref(), 0.0, 0.3, 300_000);
        for fs in [256.0, 512.0, 1000.0, 2000.0] {
            let t: Vec<f64> = (0..=(0.3 * fs) as usize).map(|k| k as f64 / fs).collect();
            let samples = t.iter().map(|x| [f(*x), 0.0]).collect();
            let rec = Record::new("pulse", t, samples, true)?;
            let mut row = json!({"signal": name, "fs_hz": fs});
            for kind in Interpolation::ALL {
                let s = Interpolated::new(rec.clone(), kind);
                let (end, worst) = velocity_errors(f.as_ref(), &|x| s.sample(x)[0], 0.3, fs);
                row[format!("{}_velocity_error", kind.name())] = json!(end / exact);
                row[format!("{}_velocity_history_error", kind.name())] = json!(worst / exact);
            }
            out!(
                "{}",
                json!({"case": "pulse velocity kept by the input interpolant", "row": row})
            );
            rows.push(row);
        }
    }
    Ok(json!({"case": "interpolation", "rows": rows}))
}

/// The error of ∫₀ᵗ g against ∫₀ᵗ f at t = `t1`, and its largest magnitude over [0, t1]
/// (Simpson's rule, 64 panels per sample interval 1/fs).
fn velocity_errors(f: &dyn Fn(f64) -> f64, g: &dyn Fn(f64) -> f64, t1: f64, fs: f64) -> (f64, f64) {
    let n = (t1 * fs) as usize * 64;
    let h = t1 / n as f64;
    let (mut err, mut worst) = (0.0f64, 0.0f64);
    for i in 0..n {
        let (x0, x1) = (i as f64 * h, (i + 1) as f64 * h);
        let d = |x: f64| g(x) - f(x);
        err += h / 6.0 * (d(x0) + 4.0 * d(0.5 * (x0 + x1)) + d(x1));
        worst = worst.max(err.abs());
    }
    (err, worst)
}

/// ∫ f over [a, b] by Simpson's rule on `n` panels.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    (0..n)
        .map(|i| {
            let (x0, x1) = (a + i as f64 * h, a + (i + 1) as f64 * h);
            h / 6.0 * (f(x0) + 4.0 * f(0.5 * (x0 + x1)) + f(x1))
        })
        .sum()
}

/// The basin: every start of the grid on every record, by both starts; one line per record
/// and start, with the largest distance of a fit from the first in standard errors.
fn basin(rtol: f64) -> Result<serde_json::Value> {
    use rayon::prelude::*;
    use ris_calibrate::synth::{SynthSpec, free_response};
    use ris_calibrate::{StartFrom, Status};
    let records = [
        (1, 90.0, 0.122, 20.0, 256.0),
        (2, 90.0, 0.122, 20.0, 1000.0),
        (4, 45.0, 0.2, 20.0, 256.0),
        (2, 60.0, 0.122, 60.0, 256.0),
        (1, 30.0, 0.122, 60.0, 1000.0),
    ];
    let starts: Vec<(f64, f64)> = [0.0707, 0.088, 0.106, 0.127, 0.159]
        .iter()
        .flat_map(|s| [0.4, 1.2, 3.6].map(|d| (*s, d)))
        .collect();
    let mut rows = Vec::new();
    for (n, angle, ey, duration, fs) in records {
        let mut truth = System::with_cabinets(n);
        truth.ey_m = ey;
        truth.bowl.slope = 0.106;
        truth.damping.scale = 1.2;
        let spec = SynthSpec {
            fs_hz: fs,
            duration_s: duration,
            angle_deg: angle,
            seed: 7,
            ..SynthSpec::default()
        };
        let rec = free_response(&truth, &spec)?;
        let mut sys = System::with_cabinets(n);
        sys.ey_m = ey;
        let params = parse_fit("slope,damping_scale", n + 1)?;
        for start in [StartFrom::Record, StartFrom::System] {
            let fits: Vec<(f64, Report)> = starts
                .par_iter()
                .map(|&(s0, d0)| {
                    let mut s = sys.clone();
                    s.bowl.slope = s0;
                    s.damping.scale = d0;
                    let problem = Problem::new(rec.clone(), s, None, &BTreeMap::new())?;
                    let settings = FitSettings {
                        tol: Tolerances::new(rtol, rtol * 1e-3),
                        start,
                        ..FitSettings::default()
                    };
                    let t0 = Instant::now();
                    let r = fit(&[problem], &params, &settings)?;
                    Ok((t0.elapsed().as_secs_f64(), r))
                })
                .collect::<Result<_, ris_calibrate::Error>>()?;
            let first = &fits[0].1;
            let spread = fits
                .iter()
                .flat_map(|(_, r)| {
                    ["slope", "damping_scale"]
                        .map(|k| ((r.fitted[k] - first.fitted[k]) / first.stderr[k]).abs())
                })
                .fold(0.0, f64::max);
            let converged = fits
                .iter()
                .filter(|(_, r)| r.status == Status::Converged)
                .count();
            let range = |f: &dyn Fn(&(f64, Report)) -> f64| {
                let v: Vec<f64> = fits.iter().map(f).collect();
                [
                    v.iter().copied().fold(f64::MAX, f64::min),
                    v.iter().copied().fold(f64::MIN, f64::max),
                ]
            };
            let line = json!({
                "case": "basin", "cabinets": n, "angle_deg": angle, "ey_m": ey,
                "duration_s": duration, "fs_hz": fs, "start": start, "fits": fits.len(),
                "converged": converged, "spread_stderr": spread,
                "iterations": range(&|f| f.1.iterations as f64), "wall_s": range(&|f| f.0),
                "slope": first.fitted["slope"], "slope_stderr": first.stderr["slope"],
                "damping_scale": first.fitted["damping_scale"],
                "damping_scale_stderr": first.stderr["damping_scale"],
            });
            out!("{line}");
            rows.push(line);
        }
    }
    Ok(json!({"case": "basin", "rows": rows.len()}))
}

//! `ris bench calibrate`: fit time, iterations and evaluations with sensitivity Jacobians
//! against finite differences, on the data/ free-response records, in one run.

use anyhow::{Context, Result};
use ris_calibrate::params::parse_fit;
use ris_calibrate::{FitSettings, FreeResponseRecord, JacobianSource, Problem, Report, fit};
use ris_core::System;
use ris_core::integrate::Tolerances;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

const N1: &str = include_str!("../data/free_response_N1.csv");
const N2: &str = include_str!("../data/free_response_N2.csv");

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
    out!(
        "{}",
        json!({"summary": summary, "repeats": a.repeats, "rtol": a.rtol, "fit": a.fit})
    );
    Ok(())
}

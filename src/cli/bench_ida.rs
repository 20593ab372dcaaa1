//! `ris bench ida`: what the paper's 640-run study costs here, and why.

use anyhow::Result;
use rayon::prelude::*;
use ris::study::{Grid, Point, record_label, run_point};
use ris_core::integrate::{NoObserver, Tolerances};
use ris_core::model::{AnyModel, Forced, ModelChoice};
use ris_core::record::{Excitation, Record, Signal, builtin};
use ris_core::{Model, SimOptions, System};
use serde_json::json;
use std::time::Instant;

/// Time the paper's grid (N = 1, 2, 4, 8; e_y = 0, 0.12, 0.24, 0.36 m; 0° and 90°; scales
/// 0.05..1.0) on the built-in surrogate, on all cores; then break the cost down per N.
///
/// Prints one JSON line: the grid's wall time and ms per run; per N the cost of a run, its
/// steps and rhs evaluations, and the shares of time in the rhs, the stepping, the kinks and
/// the peaks (from runs with parts switched off); the peaks' largest error against a
/// reference at --reference-rtol for runs without impact; and the cost against record
/// length (the surrogate repeated).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Relative tolerance of the study.
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    rtol: f64,
    /// Relative tolerance of the reference runs for the accuracy check.
    #[arg(long, default_value_t = 1e-10, allow_negative_numbers = true)]
    reference_rtol: f64,
    /// Integration method.
    #[arg(long, default_value = "dopri5")]
    method: ris_core::Method,
    /// Skip the accuracy and breakdown parts (grid timing only).
    #[arg(long)]
    quick: bool,
}

struct Bare<'a> {
    rec: &'a Record,
    opts: &'a SimOptions,
    peaks: bool,
}

impl Bare<'_> {
    /// Runs on the model `m`.
    fn on(self, m: &AnyModel) -> (f64, usize, usize, usize) {
        let ground = Excitation::new(self.rec, 0.5, 0.0);
        let start = Instant::now();
        let stats = if self.peaks {
            ris_core::simulate(m, &ground, self.opts, &mut NoObserver)
                .map(|r| r.stats)
                .unwrap_or_default()
        } else {
            use ris_core::integrate::{Dopri5, Dopri5Settings, Integrator};
            let mut d = Dopri5::new(Dopri5Settings::new(self.opts.step.clone()));
            d.integrate(
                &Forced::new(m, &ground),
                0.0,
                &vec![0.0; m.n_states()],
                self.opts.duration,
                &mut NoObserver,
            )
            .map(|o| o.stats)
            .unwrap_or_default()
        };
        (
            start.elapsed().as_secs_f64(),
            stats.steps,
            stats.rhs_evals,
            stats.kink_events,
        )
    }
}

/// The model's time per rhs call (ns) over representative states.
fn rhs_ns(sys: &System) -> f64 {
    let Ok(m) = AnyModel::new(sys) else {
        return f64::NAN;
    };
    let states = ris_core::model::representative_states(m.geometry(), 64, 3);
    let mut dx = vec![0.0; m.n_states()];
    let start = Instant::now();
    let mut calls = 0;
    while start.elapsed().as_secs_f64() < 0.2 {
        for x in &states {
            m.rhs(std::hint::black_box(x), [0.3, 0.1], &mut dx);
        }
        calls += states.len();
    }
    start.elapsed().as_secs_f64() * 1e9 / calls as f64
}

fn repeated(rec: &Record, times: usize) -> Record {
    let dt = rec.uniform_dt().unwrap_or(0.01);
    let n = rec.len();
    let mut t = Vec::with_capacity(n * times);
    let mut a = Vec::with_capacity(n * times);
    for k in 0..times {
        for i in 0..n {
            if k > 0 && i == 0 {
                continue;
            }
            t.push(t.len() as f64 * dt);
            a.push(rec.accel[i]);
        }
    }
    Record::new(&format!("{}x{times}", rec.name), t, a, false).expect("repeated record")
}

pub fn run(a: Args) -> Result<()> {
    let rec = builtin::surrogate();
    let label = record_label(&rec);
    let grid = Grid::default();
    let base = System::default();
    let mut opts = SimOptions::new(rec.duration());
    opts.method = a.method;
    opts.step.tol = Tolerances::new(a.rtol, a.rtol * 1e-3);
    faer::set_global_parallelism(faer::Par::Seq);
    let points = grid.points(1);
    let start = Instant::now();
    let results: Vec<_> = points
        .par_iter()
        .map(|p| run_point(&base, ModelChoice::Auto, &rec, &label, p, &opts))
        .collect::<ris::Result<Vec<_>>>()?;
    let wall = start.elapsed().as_secs_f64();
    let mut per_n = Vec::new();
    for n in &grid.cabinets {
        let rs: Vec<_> = results.iter().filter(|r| r.cabinets == *n).collect();
        let ms = 1e3 * rs.iter().map(|r| r.wall_s).sum::<f64>() / rs.len() as f64;
        let steps = rs.iter().map(|r| r.steps).sum::<usize>() / rs.len();
        let evals = rs.iter().map(|r| r.rhs_evals).sum::<usize>() / rs.len();
        per_n.push(json!({"cabinets": n, "bearings": 2 * (n + 1), "ms_per_run": ms, "mean_steps": steps, "mean_rhs_evals": evals}));
    }
    let mut out = json!({
        "grid_points": points.len(),
        "threads": rayon::current_num_threads(),
        "grid_wall_s": wall,
        "ms_per_run_wall": 1e3 * wall / points.len() as f64,
        "method": a.method.full_name(),
        "rtol": a.rtol,
        "impacts": results.iter().filter(|r| r.impact).count(),
        "failed": results.iter().filter(|r| !r.status.is_ok()).count(),
        "per_cabinets": per_n,
    });
    if !a.quick {
        // where the time goes, per N (a scale of 0.5: no impact), single-threaded
        let mut breakdown = Vec::new();
        for n in &grid.cabinets {
            let sys = System {
                cabinets: *n,
                ey_m: 0.12,
                ..System::default()
            };
            let best = |o: &SimOptions, peaks: bool| {
                (0..3)
                    .map(|_| {
                        AnyModel::with_choice(&sys, ModelChoice::Auto)
                            .map(|m| {
                                Bare {
                                    rec: &rec,
                                    opts: o,
                                    peaks,
                                }
                                .on(&m)
                            })
                            .unwrap()
                    })
                    .fold(
                        (f64::INFINITY, 0, 0, 0),
                        |m, x| if x.0 < m.0 { x } else { m },
                    )
            };
            let full = best(&opts, true);
            let integ = best(&opts, false);
            let no_kinks = best(
                &opts.clone().with_step(opts.step.clone().with_kinks(false)),
                false,
            );
            let ns = rhs_ns(&sys);
            let rhs_s = integ.2 as f64 * ns * 1e-9;
            breakdown.push(json!({
                "cabinets": n,
                "run_ms": 1e3 * full.0,
                "rhs_ns": ns,
                "rhs_evals": integ.2,
                "steps": integ.1,
                "kink_events": integ.3,
                "share_rhs": rhs_s / full.0,
                "share_stepping": ((no_kinks.0 - no_kinks.2 as f64 * ns * 1e-9) / full.0).max(0.0),
                "share_kinks": ((integ.0 - no_kinks.0) - (integ.2 as f64 - no_kinks.2 as f64) * ns * 1e-9).max(0.0) / full.0,
                "share_peaks": ((full.0 - integ.0) / full.0).max(0.0),
            }));
        }
        out["breakdown_scale_0p5_ey_0p12"] = json!(breakdown);
        // accuracy: peaks against a tight reference, runs without impact
        let mut ref_opts = opts.clone();
        ref_opts.step.tol = Tolerances::new(a.reference_rtol, a.reference_rtol * 1e-3);
        let sample: Vec<&Point> = points
            .iter()
            .filter(|p| p.scale <= 0.6 && (p.scale * 20.0).round() as i64 % 3 == 0)
            .collect();
        let refs: Vec<_> = sample
            .par_iter()
            .map(|p| run_point(&base, ModelChoice::Auto, &rec, &label, p, &ref_opts))
            .collect::<ris::Result<Vec<_>>>()?;
        let (mut ea, mut ed, mut et) = (0.0f64, 0.0f64, 0.0f64);
        for r in refs.iter().filter(|r| !r.impact) {
            let s = results
                .iter()
                .find(|x| x.key() == r.key())
                .expect("same point");
            ea = ea.max((s.a_max_g - r.a_max_g).abs() / r.a_max_g);
            ed = ed.max((s.d_max_m - r.d_max_m).abs() / r.d_max_m);
            if r.theta_max_rad > 1e-6 {
                et = et.max((s.theta_max_rad - r.theta_max_rad).abs() / r.theta_max_rad);
            }
        }
        out["accuracy_vs_reference"] = json!({
            "reference_rtol": a.reference_rtol,
            "runs_compared": refs.iter().filter(|r| !r.impact).count(),
            "max_rel_error_a_max": ea,
            "max_rel_error_d_max": ed,
            "max_rel_error_theta_max": et,
        });
        // cost against record length: the surrogate repeated
        let mut lengths = Vec::new();
        for times in [1, 2, 4] {
            let r = repeated(&rec, times);
            let o = opts.clone().with_duration(r.duration());
            let sys = System {
                cabinets: 2,
                ey_m: 0.12,
                ..System::default()
            };
            let t = (0..3)
                .map(|_| {
                    AnyModel::with_choice(&sys, ModelChoice::Auto)
                        .map(|m| {
                            Bare {
                                rec: &r,
                                opts: &o,
                                peaks: true,
                            }
                            .on(&m)
                        })
                        .unwrap()
                        .0
                })
                .fold(f64::INFINITY, f64::min);
            lengths.push(json!({"record_s": r.duration(), "run_ms": 1e3 * t}));
        }
        out["cost_vs_record_length_n2"] = json!(lengths);
    }
    out!("{out}");
    Ok(())
}

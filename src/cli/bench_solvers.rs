//! `ris bench solvers`: the work-precision study of the integrators.

use anyhow::{Context, Result};
use ris_core::integrate::{DenseOutput, Observer, StepSettings, Tolerances};
use ris_core::model::{AnyModel, ModelChoice};
use ris_core::record::{Excitation, Record, builtin};
use ris_core::{Method, SimOptions, SimResult, System, simulate};
use serde_json::json;
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::PathBuf;

/// Work-precision study: for N, lip slope s_o, method and kink handling, the error of the
/// peaks (a_max, d_max, θ_max) and of the final state against a reference (Dormand–Prince
/// at rtol 1e-11, kinks located), with the work (rhs evaluations, Jacobians,
/// factorisations, steps, rejections) and wall time, over a range of rtol.
///
/// Input: the built-in surrogate at 90% scaling, 0°, e_y = 0.12 m, over its first 8 s (the
/// first impacts come at 5.7-6.0 s; a longer window lets post-impact chaos swamp every
/// error). Writes DIR/work_precision.csv, work-precision plots (one panel per s_o) and, in
/// the full study, step-size histories through the first impact; prints a JSON summary.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A reduced study (N = 1, 2; s_o = 1e2, 1e4, 1e6; rtol 1e-3, 1e-5, 1e-7) in under a minute.
    #[arg(long)]
    quick: bool,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "bench-solvers")]
    out: PathBuf,
    /// Seconds of the record to integrate.
    #[arg(long, default_value_t = 8.0, allow_negative_numbers = true)]
    duration: f64,
}

/// A run's result and its step history.
type Outcome = (ris_core::Result<SimResult>, Vec<(f64, f64)>);

struct Run<'a> {
    rec: &'a Record,
    opts: &'a SimOptions,
    trace: bool,
}

/// Records (t, h) of each accepted step.
#[derive(Default)]
struct Steps(Vec<(f64, f64)>);
impl Observer for Steps {
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        self.0.push((s.t(), s.t() - s.t_prev()));
        ControlFlow::Continue(())
    }
}

impl Run<'_> {
    /// Runs on the model `m`.
    fn on(self, m: &AnyModel) -> (ris_core::Result<SimResult>, Vec<(f64, f64)>) {
        let g = Excitation::new(self.rec, 0.9, 0.0);
        let mut steps = Steps::default();
        if self.trace {
            let r = simulate(m, &g, self.opts, &mut steps);
            (r, steps.0)
        } else {
            (
                simulate(m, &g, self.opts, &mut ris_core::integrate::NoObserver),
                vec![],
            )
        }
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        a.abs()
    } else {
        (a - b).abs() / b.abs()
    }
}

/// log-log interpolation of the wall time a curve needs for error `e` (None outside it).
fn wall_at(curve: &[(f64, f64)], e: f64) -> Option<f64> {
    let mut c: Vec<(f64, f64)> = curve
        .iter()
        .copied()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .collect();
    c.sort_by(|a, b| b.0.total_cmp(&a.0)); // decreasing error
    for w in c.windows(2) {
        let ((e0, t0), (e1, t1)) = (w[0], w[1]);
        if e <= e0 && e >= e1 {
            if e0 == e1 {
                return Some(t0.min(t1));
            }
            let f = (e.ln() - e0.ln()) / (e1.ln() - e0.ln());
            return Some((t0.ln() + f * (t1.ln() - t0.ln())).exp());
        }
    }
    None
}

pub fn run(a: Args) -> Result<()> {
    let rec = builtin::surrogate();
    let (cabinets, sos, rtols): (Vec<usize>, Vec<f64>, Vec<f64>) = if a.quick {
        (vec![1, 2], vec![1e2, 1e4, 1e6], vec![1e-3, 1e-5, 1e-7])
    } else {
        (
            vec![1, 2, 8],
            vec![1e2, 1e3, 1e4, 1e5, 1e6],
            (3..=10).map(|k| 10f64.powi(-k)).collect(),
        )
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    faer::set_global_parallelism(faer::Par::Seq);
    let mut csv = String::from(
        "cabinets,so,method,kinks,rtol,error,err_a_max,err_d_max,err_theta_max,err_final,rhs_evals,jac_evals,factorisations,steps,rejected,kink_events,method_switches,wall_s,status\n",
    );
    let mut curves: BTreeMap<(usize, u64, String), Vec<(f64, f64)>> = BTreeMap::new();
    let mut step_histories = Vec::new();
    let mut failures = 0;
    for &n in &cabinets {
        for &so in &sos {
            let mut sys = System::with_cabinets(n);
            sys.ey_m = 0.12;
            sys.bowl.lip_slope = so;
            let base = SimOptions::new(a.duration);
            let reference = {
                let o = base
                    .clone()
                    .with_step(StepSettings::new(Tolerances::new(1e-11, 1e-14)));
                AnyModel::with_choice(&sys, ModelChoice::Auto)
                    .map(|m| {
                        Run {
                            rec: &rec,
                            opts: &o,
                            trace: false,
                        }
                        .on(&m)
                    })?
                    .0?
            };
            for kinks in [true, false] {
                for &rtol in &rtols {
                    // three interleaved rounds over the methods, each method's best time kept:
                    // runs take milliseconds, and warm-up and the OS make single timings noisy
                    let mut best: Vec<Option<Outcome>> = Method::ALL.iter().map(|_| None).collect();
                    for _round in 0..3 {
                        for (mi, &method) in Method::ALL.iter().enumerate() {
                            let o = base.clone().with_method(method).with_step(
                                StepSettings::new(Tolerances::new(rtol, rtol * 1e-3))
                                    .with_kinks(kinks),
                            );
                            let trace = !a.quick
                                && so == 1e4
                                && n == 2
                                && rtol == 1e-6
                                && kinks
                                && best[mi].is_none();
                            let (r, steps) =
                                AnyModel::with_choice(&sys, ModelChoice::Auto).map(|m| {
                                    Run {
                                        rec: &rec,
                                        opts: &o,
                                        trace,
                                    }
                                    .on(&m)
                                })?;
                            best[mi] = Some(match best[mi].take() {
                                None => (r, steps),
                                Some((Ok(mut prev), st)) => {
                                    if let Ok(r) = &r {
                                        prev.wall_s = prev.wall_s.min(r.wall_s);
                                    }
                                    (Ok(prev), st)
                                }
                                Some(failed) => failed,
                            });
                        }
                    }
                    for (mi, &method) in Method::ALL.iter().enumerate() {
                        let series = format!(
                            "{}{}",
                            method.name(),
                            if kinks { "" } else { " (kinks off)" }
                        );
                        let (r, steps) = best[mi].take().expect("ran");
                        match r {
                            Ok(r) => {
                                let (pa, pr) = (&r.peaks, &reference.peaks);
                                let ea = rel(pa.a_max_m_per_s2, pr.a_max_m_per_s2);
                                let ed = rel(pa.d_max_m, pr.d_max_m);
                                let et = rel(pa.theta_max_rad, pr.theta_max_rad);
                                let scale = reference
                                    .final_state
                                    .iter()
                                    .fold(0.0f64, |m, v| m.max(v.abs()));
                                let ef = r
                                    .final_state
                                    .iter()
                                    .zip(&reference.final_state)
                                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                                    / scale;
                                let e = ea.max(ed).max(et);
                                let s = &r.stats;
                                csv += &format!(
                                    "{n},{so},{},{kinks},{rtol},{e:.4e},{ea:.4e},{ed:.4e},{et:.4e},{ef:.4e},{},{},{},{},{},{},{},{:.6},ok\n",
                                    method.name(),
                                    s.rhs_evals,
                                    s.jac_evals,
                                    s.factorisations,
                                    s.steps,
                                    s.rejected,
                                    s.kink_events,
                                    s.method_switches,
                                    r.wall_s
                                );
                                curves
                                    .entry((n, so.to_bits(), series.clone()))
                                    .or_default()
                                    .push((e, r.wall_s));
                                if !steps.is_empty() {
                                    step_histories.push((method.full_name().to_string(), steps));
                                }
                            }
                            Err(e) => {
                                failures += 1;
                                csv += &format!(
                                    "{n},{so},{},{kinks},{rtol},,,,,,,,,,,,,,failed: {}\n",
                                    method.name(),
                                    e.to_string().replace(',', ";")
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    std::fs::write(a.out.join("work_precision.csv"), &csv)?;
    // plots: one figure per N, one panel per s_o
    for &n in &cabinets {
        let panels: Vec<(String, ris::plot::Curves)> = sos
            .iter()
            .map(|so| {
                let series = curves
                    .iter()
                    .filter(|((cn, cs, _), _)| *cn == n && *cs == so.to_bits())
                    .map(|((_, _, name), pts)| {
                        (name.clone(), pts.iter().map(|(e, t)| (*t, *e)).collect())
                    })
                    .collect();
                (format!("N = {n}, s_o = {so:e}"), series)
            })
            .collect();
        ris::plot::work_precision_figure(&a.out.join(format!("work_precision_N{n}.svg")), &panels)?;
    }
    if !step_histories.is_empty() {
        ris::plot::step_size_figure(
            &a.out.join("step_sizes_N2_so1e4.svg"),
            &step_histories,
            (4.5, 7.5),
        )?;
    }
    // which method wins where: at each curve's own errors, the fastest series; auto against
    // the faster fixed method at auto's accuracy; the crossover s_o
    let mut wins = Vec::new();
    let mut auto_ratio: f64 = 0.0;
    let mut auto_ratios: Vec<f64> = Vec::new();
    let mut crossover = Vec::new();
    for &n in &cabinets {
        let mut first_implicit_win: Option<f64> = None;
        for &so in &sos {
            let get = |name: &str| {
                curves
                    .get(&(n, so.to_bits(), name.to_string()))
                    .cloned()
                    .unwrap_or_default()
            };
            let (dp, rd, ra, au) = (get("dopri5"), get("rodas"), get("radau5"), get("auto"));
            // compare at the errors DP5 reached
            let targets: Vec<f64> = dp.iter().map(|p| p.0).collect();
            let mut dp_wins = 0;
            let mut imp_wins = 0;
            let mut ratios = Vec::new();
            for e in &targets {
                let t_dp = wall_at(&dp, *e);
                let t_imp = [wall_at(&rd, *e), wall_at(&ra, *e)]
                    .into_iter()
                    .flatten()
                    .fold(f64::INFINITY, f64::min);
                if let Some(t) = t_dp {
                    if t_imp < t {
                        imp_wins += 1;
                    } else {
                        dp_wins += 1;
                    }
                    if t_imp.is_finite() {
                        ratios.push(t / t_imp);
                    }
                }
            }
            // auto against the fastest fixed-method run at least as accurate
            let fixed: Vec<(f64, f64)> = dp.iter().chain(&rd).chain(&ra).copied().collect();
            for (e, t_auto) in &au {
                let best = fixed
                    .iter()
                    .filter(|p| p.0 <= *e)
                    .map(|p| p.1)
                    .fold(f64::INFINITY, f64::min);
                if best.is_finite() {
                    auto_ratio = auto_ratio.max(t_auto / best);
                    auto_ratios.push(t_auto / best);
                }
            }
            let median_ratio = if ratios.is_empty() {
                f64::NAN
            } else {
                ratios.sort_by(|a, b| a.total_cmp(b));
                ratios[ratios.len() / 2]
            };
            if imp_wins > dp_wins && first_implicit_win.is_none() {
                first_implicit_win = Some(so);
            }
            wins.push(json!({"cabinets": n, "so": so, "dopri5_faster_at": dp_wins, "implicit_faster_at": imp_wins, "median_dopri5_over_best_implicit_wall": median_ratio}));
        }
        crossover.push(json!({"cabinets": n, "implicit_beats_dopri5_from_so": first_implicit_win}));
    }
    auto_ratios.sort_by(|a, b| a.total_cmp(b));
    let auto_median = auto_ratios.get(auto_ratios.len() / 2).copied();
    let auto_share =
        auto_ratios.iter().filter(|r| **r <= 1.25).count() as f64 / auto_ratios.len().max(1) as f64;
    out!(
        "{}",
        json!({
            "out": a.out.display().to_string(),
            "runs": csv.lines().count() - 1,
            "failed": failures,
            "reference": "dopri5, rtol 1e-11, atol 1e-14, kinks located",
            "input": "built-in surrogate x 0.9, 0 deg, e_y = 0.12 m, 0-8 s",
            "wins": wins,
            "crossover": crossover,
            "auto_over_fastest_as_accurate_fixed_run": {
                "max": auto_ratio,
                "median": auto_median,
                "share_within_25_percent": auto_share,
            },
        })
    );
    Ok(())
}

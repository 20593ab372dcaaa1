//! The fit: a bounded trust-region Gauss–Newton (Levenberg–Marquardt) method whose every
//! step is a conic program solved by clarabel.
//!
//! With weighted residuals r(p) (model − measurement, divided by each channel's noise) and
//! their Jacobian J, the step δ solves
//! $$\min_{\delta, z}\ \tfrac12 z^\top z \quad\text{s.t.}\quad J\delta - z = -r,\quad
//! l \le p + \delta \le u,\quad \|D\delta\|_2 \le \Delta,$$
//! posed for clarabel as equality rows (zero cone), bound rows (nonnegative cone) and one
//! second-order cone, so JᵀJ is never formed. D scales each parameter by its typical size;
//! Δ grows after good steps and shrinks after poor ones (the ratio of actual to predicted
//! reduction). Standard errors come from the QR factor of J at the solution, scaled by the
//! residual variance; 95% intervals are ±1.96 σ (the sample counts are large).

use crate::error::{Error, Result};
use crate::params::{Param, value};
use crate::record::{Channel, FreeResponseRecord, estimate_noise};
use crate::residuals::respond;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use ris_core::System;
use ris_core::integrate::Tolerances;
use serde::Serialize;
use std::collections::BTreeMap;

/// Where the residual Jacobian comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JacobianSource {
    /// Forward sensitivity equations with the generated Jacobians.
    Sensitivity,
    /// Central differences of whole runs.
    FiniteDifference,
}

/// How a fit ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// A convergence test passed (see the report's reason).
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No further progress: twelve trial steps in a row were rejected, or the step
    /// subproblem failed. (A trust region that shrinks below xtol is `Converged`: no
    /// resolvable step lowers the cost.)
    Stalled,
}

/// Settings of a fit, with defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// Iteration limit (default 40).
    pub max_iterations: usize,
    /// Stop when the relative decrease of the cost is below this (default 1e-10).
    pub ftol: f64,
    /// Stop when the scaled step is below this (default 1e-9).
    pub xtol: f64,
    /// Initial trust radius in scaled units (default 0.5).
    pub initial_radius: f64,
    /// Integration tolerances (default rtol 1e-9, atol 1e-12).
    pub tol: Tolerances,
    /// Where J comes from (default: sensitivities).
    pub jacobian: JacobianSource,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            ftol: 1e-10,
            xtol: 1e-9,
            initial_radius: 0.5,
            tol: Tolerances::new(1e-9, 1e-12),
            jacobian: JacobianSource::Sensitivity,
        }
    }
}

/// One record in a fit: the record, its system and its channels' noise levels.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The record.
    pub record: FreeResponseRecord,
    /// The system it was measured on (the fitted parameters start from its values).
    pub system: System,
    /// Noise σ per channel (estimated from the record where not given).
    pub noise: BTreeMap<Channel, f64>,
    /// Sample range [first, last) in the fit.
    pub window: (usize, usize),
}

impl Problem {
    /// A problem over `window` seconds (None: all), with noise levels given or estimated.
    pub fn new(
        record: FreeResponseRecord,
        system: System,
        window: Option<(f64, f64)>,
        given: &BTreeMap<Channel, f64>,
    ) -> Result<Self> {
        let t = &record.time;
        let (i0, i1) = match window {
            Some((a, b)) => (
                t.partition_point(|x| *x < a),
                t.partition_point(|x| *x <= b),
            ),
            None => (0, t.len()),
        };
        if i1 <= i0 + 4 {
            return Err(Error::invalid(
                "--window",
                format!(
                    "the window holds {} samples of {}",
                    i1.saturating_sub(i0),
                    record.name
                ),
            ));
        }
        let mut noise = BTreeMap::new();
        for (c, v) in &record.channels {
            let s = given
                .get(c)
                .copied()
                .unwrap_or_else(|| estimate_noise(&v[i0..i1]));
            if !(s > 0.0 && s.is_finite()) {
                return Err(Error::invalid(
                    "noise",
                    format!(
                        "{} of {}: noise level {s} (give it with --noise {}=σ)",
                        c.column(),
                        record.name,
                        c.column()
                    ),
                ));
            }
            noise.insert(*c, s);
        }
        Ok(Self {
            record,
            system,
            noise,
            window: (i0, i1),
        })
    }
}

/// The outcome of a fit.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Fitted values.
    pub fitted: BTreeMap<String, f64>,
    /// Standard errors.
    pub stderr: BTreeMap<String, f64>,
    /// 95% confidence intervals [low, high], clipped to the bounds.
    pub ci95: BTreeMap<String, [f64; 2]>,
    /// Correlations between the estimates.
    pub correlation: BTreeMap<String, BTreeMap<String, f64>>,
    /// RMS of the unweighted residual, per record and channel (channel units).
    pub rms: BTreeMap<String, BTreeMap<String, f64>>,
    /// Noise levels used, per record and channel.
    pub noise: BTreeMap<String, BTreeMap<String, f64>>,
    /// Parameters at a bound at the end.
    pub at_bound: Vec<String>,
    /// Gauss–Newton iterations.
    pub iterations: usize,
    /// Model evaluations (runs), counting each run with sensitivities once.
    pub evaluations: usize,
    /// How it ended.
    pub status: Status,
    /// Why.
    pub reason: String,
    /// Final cost ½ Σ r².
    pub cost: f64,
    /// Number of residuals.
    pub residuals: usize,
    /// Σ r² / (residuals − parameters): near 1 when the model explains the record to its
    /// noise and the noise levels are right. The standard errors are scaled by it.
    pub chi2_reduced: f64,
    /// Where J came from.
    pub jacobian: JacobianSource,
}

/// Weighted residuals (and their Jacobian) for all problems.
fn evaluate(
    problems: &[Problem],
    params: &[Param],
    p: &[f64],
    jac: Option<JacobianSource>,
    s: &FitSettings,
    evals: &mut usize,
) -> Result<(DVector<f64>, Option<DMatrix<f64>>)> {
    let mut r = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let with_sens = jac == Some(JacobianSource::Sensitivity);
    for pr in problems {
        *evals += 1;
        let resp = respond(
            &pr.system, &pr.record, params, p, pr.window, with_sens, &s.tol,
        )?;
        for (ci, (c, v)) in resp.values.iter().enumerate() {
            let meas = &pr.record.channel(*c).expect("channel")[pr.window.0..pr.window.1];
            let sigma = pr.noise[c];
            for i in 0..v.len() {
                r.push((v[i] - meas[i]) / sigma);
                if let Some(sens) = &resp.sensitivities {
                    rows.push(
                        (0..params.len())
                            .map(|k| sens[ci][(i, k)] / sigma)
                            .collect(),
                    );
                }
            }
        }
    }
    let r = DVector::from_vec(r);
    let j = match jac {
        Some(JacobianSource::Sensitivity) => {
            Some(DMatrix::from_fn(rows.len(), params.len(), |i, k| {
                rows[i][k]
            }))
        }
        Some(JacobianSource::FiniteDifference) => {
            let mut j = DMatrix::zeros(r.len(), params.len());
            for k in 0..params.len() {
                // central differences balance truncation (h²) against the runs' own
                // error (rtol/h): h ≈ rtol^(1/3) of the parameter's size
                let h = s.tol.rtol.cbrt() * p[k].abs().max(scale_of(&params[k], p[k]) * 1e-2);
                // central where the bounds allow, one-sided against a bound (the model
                // may not be defined beyond it: damping below 0)
                let (hi, lo) = (
                    (p[k] + h).min(params[k].upper),
                    (p[k] - h).max(params[k].lower),
                );
                // a side where the model is invalid (bounds that admit invalid systems,
                // say R sin(atan s) ≥ r_o) falls back to the one-sided difference
                let side = |v: f64, evals: &mut usize| -> (f64, DVector<f64>) {
                    if v == p[k] {
                        return (v, r.clone());
                    }
                    let mut q = p.to_vec();
                    q[k] = v;
                    match evaluate(problems, params, &q, None, s, evals) {
                        Ok((rv, _)) => (v, rv),
                        Err(_) => (p[k], r.clone()),
                    }
                };
                let (hi, rp) = side(hi, evals);
                let (lo, rm) = side(lo, evals);
                if hi == lo {
                    return Err(Error::invalid(
                        &params[k].name,
                        format!(
                            "no finite-difference step around {} gives a valid model",
                            p[k]
                        ),
                    ));
                }
                for i in 0..r.len() {
                    j[(i, k)] = (rp[i] - rm[i]) / (hi - lo);
                }
            }
            Some(j)
        }
        None => None,
    };
    Ok((r, j))
}

fn scale_of(p: &Param, v: f64) -> f64 {
    let width = if p.lower.is_finite() && p.upper.is_finite() {
        0.1 * (p.upper - p.lower)
    } else {
        0.0
    };
    v.abs().max(width).max(1e-6)
}

/// Solves the step subproblem with clarabel; returns δ and the model's predicted ½‖r + Jδ‖².
fn step(
    j: &DMatrix<f64>,
    r: &DVector<f64>,
    p: &[f64],
    params: &[Param],
    d: &[f64],
    radius: f64,
) -> Result<(Vec<f64>, f64)> {
    let (m, np) = (j.nrows(), j.ncols());
    let nv = np + m;
    // P = blockdiag(0, I_m), upper triangle in CSC
    let mut colptr = vec![0usize; nv + 1];
    let mut rowval = Vec::with_capacity(m);
    let mut nzval = Vec::with_capacity(m);
    for c in 0..nv {
        if c >= np {
            rowval.push(c);
            nzval.push(1.0);
        }
        colptr[c + 1] = rowval.len();
    }
    let pm = CscMatrix::new(nv, nv, colptr, rowval, nzval);
    let q = vec![0.0; nv];
    // constraint rows: m equalities, bounds, then the trust-region cone (np + 1 rows)
    let mut bound_rows: Vec<(usize, f64, f64)> = Vec::new(); // (param, sign, rhs)
    for (k, prm) in params.iter().enumerate() {
        if prm.upper.is_finite() {
            bound_rows.push((k, 1.0, prm.upper - p[k]));
        }
        if prm.lower.is_finite() {
            bound_rows.push((k, -1.0, p[k] - prm.lower));
        }
    }
    let nb = bound_rows.len();
    let rows = m + nb + np + 1;
    let mut b = vec![0.0; rows];
    for i in 0..m {
        b[i] = -r[i];
    }
    for (t, (_, _, rhs)) in bound_rows.iter().enumerate() {
        b[m + t] = rhs.max(0.0);
    }
    b[m + nb] = radius;
    // columns of A
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for k in 0..np {
        for i in 0..m {
            if j[(i, k)] != 0.0 {
                rowval.push(i);
                nzval.push(j[(i, k)]);
            }
        }
        for (t, (bk, sign, _)) in bound_rows.iter().enumerate() {
            if *bk == k {
                rowval.push(m + t);
                nzval.push(*sign);
            }
        }
        rowval.push(m + nb + 1 + k);
        nzval.push(-d[k]);
        colptr.push(rowval.len());
    }
    for i in 0..m {
        rowval.push(i);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, nv, colptr, rowval, nzval);
    let mut cones = vec![SupportedConeT::ZeroConeT(m)];
    if nb > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(nb));
    }
    cones.push(SupportedConeT::SecondOrderConeT(np + 1));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| Error::Subproblem(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings)
        .map_err(|e| Error::Subproblem(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(Error::Subproblem(format!("clarabel ended with {other:?}"))),
    }
    let x = &solver.solution.x;
    let delta: Vec<f64> = x[..np]
        .iter()
        .enumerate()
        .map(|(k, v)| v.clamp(params[k].lower - p[k], params[k].upper - p[k]))
        .collect();
    let mut pred = r.clone();
    for k in 0..np {
        for i in 0..m {
            pred[i] += j[(i, k)] * delta[k];
        }
    }
    Ok((delta, 0.5 * pred.norm_squared()))
}

/// Fits `params` to the problems' records.
pub fn fit(problems: &[Problem], params: &[Param], settings: &FitSettings) -> Result<Report> {
    if problems.is_empty() {
        return Err(Error::invalid("--record", "give at least one record"));
    }
    for q in params {
        if !(q.lower <= q.upper) {
            return Err(Error::invalid(
                &q.name,
                format!("bounds [{}, {}] are not an interval", q.lower, q.upper),
            ));
        }
    }
    for pr in problems {
        let (i0, i1) = pr.window;
        if i0 >= i1 || i1 > pr.record.time.len() {
            return Err(Error::invalid(
                "--window",
                format!("no samples of {} in the window", pr.record.name),
            ));
        }
        if let Some((c, _)) = pr
            .record
            .channels
            .iter()
            .find(|(c, _)| !pr.noise.get(c).is_some_and(|s| *s > 0.0 && s.is_finite()))
        {
            return Err(Error::invalid(
                "noise",
                format!(
                    "{} of {} has no positive noise level",
                    c.column(),
                    pr.record.name
                ),
            ));
        }
    }
    let planks = problems[0].system.cabinets + 1;
    if params
        .iter()
        .any(|q| matches!(q.kind, crate::params::Kind::DampingPlank(_)))
        && problems.iter().any(|p| p.system.cabinets + 1 != planks)
    {
        return Err(Error::invalid(
            "--fit",
            "damping_plank needs every record to have the same number of planks",
        ));
    }
    let mut p: Vec<f64> = params
        .iter()
        .map(|q| value(&problems[0].system, q))
        .collect::<Result<_>>()?;
    for (k, q) in params.iter().enumerate() {
        p[k] = p[k].clamp(q.lower, q.upper);
    }
    let d: Vec<f64> = params
        .iter()
        .zip(&p)
        .map(|(q, v)| 1.0 / scale_of(q, *v))
        .collect();
    let mut evals = 0;
    let (mut r, mut j) = evaluate(
        problems,
        params,
        &p,
        Some(settings.jacobian),
        settings,
        &mut evals,
    )?;
    if r.len() <= params.len() {
        return Err(Error::invalid(
            "--window",
            format!(
                "{} residuals cannot determine {} parameters: widen the window or add channels",
                r.len(),
                params.len()
            ),
        ));
    }
    let mut cost = 0.5 * r.norm_squared();
    let mut radius = settings.initial_radius;
    let mut status = Status::MaxIterations;
    let mut reason = format!(
        "{} iterations without meeting a convergence test",
        settings.max_iterations
    );
    let mut iterations = 0;
    let mut rejects = 0;
    let mut last_failure: Option<String> = None;
    while iterations < settings.max_iterations {
        iterations += 1;
        let jm = j.as_ref().expect("Jacobian");
        let (mut delta, mut predicted) = match step(jm, &r, &p, params, &d, radius) {
            Ok(s) => s,
            Err(e) => {
                status = Status::Stalled;
                reason = format!("{e}");
                break;
            }
        };
        let mut dnorm = delta
            .iter()
            .zip(&d)
            .map(|(x, s)| (x * s).powi(2))
            .sum::<f64>()
            .sqrt();
        // clarabel meets the trust constraint to its own tolerance (~1e-8), which matters
        // once the radius is that small: pull the step back inside (p + αδ stays within
        // the bounds for α ≤ 1)
        if dnorm > radius {
            let a = radius / dnorm;
            delta.iter_mut().for_each(|x| *x *= a);
            predicted = 0.5 * (&r + jm * DVector::from_column_slice(&delta)).norm_squared();
            dnorm = radius;
        }
        let pnorm = p
            .iter()
            .zip(&d)
            .map(|(x, s)| (x * s).powi(2))
            .sum::<f64>()
            .sqrt();
        if dnorm <= settings.xtol * (pnorm + settings.xtol) {
            status = Status::Converged;
            reason = format!("step {dnorm:.2e} (scaled) below xtol");
            break;
        }
        if cost - predicted <= settings.ftol * cost {
            status = Status::Converged;
            reason = format!(
                "predicted relative decrease {:.2e} below ftol",
                (cost - predicted) / cost.max(f64::MIN_POSITIVE)
            );
            break;
        }
        let trial: Vec<f64> = p.iter().zip(&delta).map(|(a, b)| a + b).collect();
        // a trial where the model is invalid or the run fails is a rejected step
        let cost_t = match evaluate(problems, params, &trial, None, settings, &mut evals) {
            Ok((rt, _)) => 0.5 * rt.norm_squared(),
            Err(e) => {
                last_failure = Some(e.to_string());
                f64::INFINITY
            }
        };
        let actual = cost - cost_t;
        let pred = cost - predicted;
        let rho = if pred > 0.0 { actual / pred } else { -1.0 };
        if rho < 0.25 {
            radius = 0.25 * dnorm.min(radius);
        } else if rho > 0.75 && dnorm > 0.99 * radius {
            radius *= 2.0;
        }
        if rho > 1e-4 && actual > 0.0 {
            p = trial;
            let rel = actual / cost.max(f64::MIN_POSITIVE);
            let (rn, jn) = evaluate(
                problems,
                params,
                &p,
                Some(settings.jacobian),
                settings,
                &mut evals,
            )?;
            r = rn;
            j = jn;
            cost = 0.5 * r.norm_squared();
            rejects = 0;
            if rel < settings.ftol {
                status = Status::Converged;
                reason = format!("relative cost decrease {rel:.2e} below ftol");
                break;
            }
        } else {
            rejects += 1;
            if radius <= settings.xtol * (pnorm + settings.xtol) {
                status = Status::Converged;
                reason = format!(
                    "no step longer than xtol decreases the cost (trust radius {radius:.2e}; the cost is as precise as the simulations)"
                );
                break;
            }
            if rejects >= 12 {
                status = Status::Stalled;
                reason = format!(
                    "no decrease after {rejects} trial steps (trust radius {radius:.2e}){}",
                    last_failure
                        .as_ref()
                        .map(|e| format!("; last failed trial: {e}"))
                        .unwrap_or_default()
                );
                break;
            }
        }
    }
    // uncertainty from J = QR at the solution, scaled by the residual variance
    let jm = j.expect("Jacobian");
    let (m, np) = (jm.nrows(), jm.ncols());
    let s2 = 2.0 * cost / (m.saturating_sub(np)).max(1) as f64;
    let rmat = jm.clone().qr().r();
    let cov = match rmat.clone().try_inverse() {
        Some(ri) => &ri * ri.transpose() * s2,
        None => DMatrix::from_element(np, np, f64::NAN),
    };
    let mut fitted = BTreeMap::new();
    let mut stderr = BTreeMap::new();
    let mut ci95 = BTreeMap::new();
    let mut correlation = BTreeMap::new();
    for (k, q) in params.iter().enumerate() {
        let se = cov[(k, k)].sqrt();
        fitted.insert(q.name.clone(), p[k]);
        stderr.insert(q.name.clone(), se);
        // the interval within the bounds the fit honoured
        ci95.insert(
            q.name.clone(),
            [
                (p[k] - 1.96 * se).max(q.lower),
                (p[k] + 1.96 * se).min(q.upper),
            ],
        );
        let row: BTreeMap<String, f64> = params
            .iter()
            .enumerate()
            .map(|(l, q2)| (q2.name.clone(), cov[(k, l)] / (se * cov[(l, l)].sqrt())))
            .collect();
        correlation.insert(q.name.clone(), row);
    }
    let at_bound = params
        .iter()
        .zip(&p)
        .filter(|(q, v)| {
            (**v - q.lower).abs() <= 1e-9 * scale_of(q, **v)
                || (**v - q.upper).abs() <= 1e-9 * scale_of(q, **v)
        })
        .map(|(q, _)| q.name.clone())
        .collect();
    // per-channel rms in the channels' own units
    let mut rms = BTreeMap::new();
    let mut noise = BTreeMap::new();
    let mut off = 0;
    for pr in problems {
        let mut chan = BTreeMap::new();
        let mut nz = BTreeMap::new();
        let len = pr.window.1 - pr.window.0;
        for (c, _) in &pr.record.channels {
            let sigma = pr.noise[c];
            let ss: f64 = (0..len).map(|i| (r[off + i] * sigma).powi(2)).sum();
            chan.insert(c.label().to_string(), (ss / len as f64).sqrt());
            nz.insert(c.label().to_string(), sigma);
            off += len;
        }
        rms.insert(pr.record.name.clone(), chan);
        noise.insert(pr.record.name.clone(), nz);
    }
    Ok(Report {
        fitted,
        stderr,
        ci95,
        correlation,
        rms,
        noise,
        at_bound,
        iterations,
        evaluations: evals,
        status,
        reason,
        cost,
        residuals: m,
        chi2_reduced: s2,
        jacobian: settings.jacobian,
    })
}

/// A run's channels with their samples.
pub type Channels = Vec<(Channel, Vec<f64>)>;

/// The fitted model's channels for each problem (for plots).
pub fn fitted_channels(
    problems: &[Problem],
    params: &[Param],
    report: &Report,
    tol: &Tolerances,
) -> Result<Vec<Channels>> {
    let p: Vec<f64> = params.iter().map(|q| report.fitted[&q.name]).collect();
    problems
        .iter()
        .map(|pr| Ok(respond(&pr.system, &pr.record, params, &p, pr.window, false, tol)?.values))
        .collect()
}

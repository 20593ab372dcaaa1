//! Continuation over the time horizon: fit the first cycles, double the window, fit again
//! from there, until the whole record is in.
//!
//! A slope error δs shifts the n-th cycle's phase by about π n δs/s, and Gauss–Newton
//! converges to the right minimum only while that stays well below π/2. A fit of the first
//! 1.5 cycles tolerates a start tens of per cent off; its result is then within a few of
//! that window's standard errors, far inside the basin of a window twice as long.

use super::evaluate::Target;
use super::gauss_newton::{Controls, Outcome, solve};
use super::report::StageReport;
use super::start::Oscillation;
use super::{FitSettings, Problem};
use crate::error::Result;

/// Intermediate stages stop at this relative offset: near their minimum, which is all the
/// next stage needs.
const STAGE_OFFSET_TOL: f64 = 0.1;
/// Intermediate stages' iteration limit.
const STAGE_MAX_ITERATIONS: usize = 12;
/// The first stage ends this many extrema after the first (1.5 cycles).
const FIRST_STAGE_EXTREMA: usize = 3;

/// Sample windows per stage: each problem's window cut at the stage's end time; the last
/// stage is the full windows.
pub(crate) fn plan(problems: &[Problem], osc: &Oscillation) -> Vec<Vec<(usize, usize)>> {
    let full: Vec<(usize, usize)> = problems.iter().map(|p| p.window).collect();
    let Some(first_end) = osc.extrema.get(FIRST_STAGE_EXTREMA).map(|e| e.0) else {
        return vec![full];
    };
    let end_of = |k: usize| problems[k].record.time[full[k].1 - 1];
    let start_of = |k: usize| problems[k].record.time[full[k].0];
    let last = (0..problems.len()).map(end_of).fold(f64::MIN, f64::max);
    let begin = (0..problems.len()).map(start_of).fold(f64::MAX, f64::min);
    let mut out = Vec::new();
    let mut end = first_end;
    // the first extremum lies after the window's start, so each stage doubles a positive span
    while end < last && end > begin {
        let windows: Vec<(usize, usize)> = problems
            .iter()
            .zip(&full)
            .map(|(p, &(i0, i1))| {
                let cut = p.record.time.partition_point(|t| *t <= end).min(i1);
                // every problem keeps a few samples, so each stage sees every record
                (i0, cut.max((i0 + 16).min(i1)))
            })
            .collect();
        if out.last() != Some(&windows) {
            out.push(windows);
        }
        end = begin + 2.0 * (end - begin);
    }
    if out.last() != Some(&full) {
        out.push(full);
    }
    out
}

/// Runs the stages from `p0`; returns the last stage's outcome and every stage's report.
pub(crate) fn run(
    full: &Target,
    plan: &[Vec<(usize, usize)>],
    p0: Vec<f64>,
    d: &[f64],
    s: &FitSettings,
    evals: &mut usize,
) -> Result<(Outcome, Vec<StageReport>)> {
    let mut p = p0;
    let mut reports = Vec::new();
    let mut iterations = 0;
    for (k, windows) in plan.iter().enumerate() {
        let last = k + 1 == plan.len();
        let controls = Controls {
            max_iterations: if last {
                s.max_iterations
            } else {
                STAGE_MAX_ITERATIONS
            },
            offset_tol: if last { s.offset_tol } else { STAGE_OFFSET_TOL },
            offset_floor: s.offset_floor.max(s.offset_tol),
            xtol: s.xtol,
            initial_radius: s.initial_radius,
            jacobian: s.jacobian,
        };
        let target = Target { windows, ..*full };
        let outcome = solve(&target, p, d, &controls, evals)?;
        iterations += outcome.iterations;
        reports.push(StageReport {
            window_s: stage_span(full, windows),
            iterations: outcome.iterations,
            status: outcome.status,
            relative_offset: outcome.offset,
        });
        if last {
            let mut outcome = outcome;
            outcome.iterations = iterations;
            return Ok((outcome, reports));
        }
        p = outcome.p;
    }
    unreachable!("a plan has at least one stage")
}

/// The time span a stage covers (earliest first sample, latest last sample).
fn stage_span(full: &Target, windows: &[(usize, usize)]) -> [f64; 2] {
    let mut span = [f64::MAX, f64::MIN];
    for (p, &(i0, i1)) in full.problems.iter().zip(windows) {
        span[0] = span[0].min(p.record.time[i0]);
        span[1] = span[1].max(p.record.time[i1 - 1]);
    }
    span
}

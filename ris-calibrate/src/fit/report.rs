//! The outcome of a fit: estimates, uncertainties, the fit's quality per channel, how it
//! got there, and warnings a reader should not miss.

use super::covariance::covariance;
use super::evaluate::{Target, scale_of};
use super::gauss_newton::Outcome;
use super::{JacobianSource, Status};
use ris_core::record::Interpolation;
use serde::Serialize;
use std::collections::BTreeMap;

/// χ²/(m − p) above this is reported as a misfit: the model does not explain the record
/// to its noise (or the noise levels are wrong).
pub const MISFIT_CHI2: f64 = 1.5;

/// An estimate moving by more than this many standard errors under the other input
/// interpolation is reported (for records that do not declare their interpolation): the
/// intervals are narrower than the input allows.
pub const INPUT_SENSITIVITY_WARNING: f64 = 1.0;

/// One stage of the continuation.
#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    /// The time span fitted [first, last] (s).
    pub window_s: [f64; 2],
    /// Gauss–Newton iterations in the stage.
    pub iterations: usize,
    /// How the stage ended.
    pub status: Status,
    /// The relative offset at its end.
    pub relative_offset: f64,
}

/// How far the estimates move under the other input interpolation.
#[derive(Clone, Debug)]
pub(crate) struct InputSensitivity {
    /// The other interpolation, as said in warnings ("linear", "cubic", "the other way").
    pub description: String,
    /// The first-order shift of each estimate.
    pub shift: Vec<f64>,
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
    /// Where each parameter started (after reading the record).
    pub start: BTreeMap<String, f64>,
    /// The continuation's stages, first to last.
    pub stages: Vec<StageReport>,
    /// Gauss–Newton iterations over all stages.
    pub iterations: usize,
    /// Model evaluations (runs), counting each run with sensitivities once.
    pub evaluations: usize,
    /// How it ended.
    pub status: Status,
    /// Why.
    pub reason: String,
    /// The relative offset at the end (the convergence test's value).
    pub relative_offset: f64,
    /// Final cost ½ Σ r².
    pub cost: f64,
    /// Number of residuals.
    pub residuals: usize,
    /// Σ r² / (residuals − parameters): near 1 when the model explains the record to its
    /// noise and the noise levels are right. The standard errors are scaled by it.
    pub chi2_reduced: f64,
    /// Where J came from.
    pub jacobian: JacobianSource,
    /// The input interpolation of each record.
    pub input_interpolation: BTreeMap<String, Interpolation>,
    /// Per parameter: how many standard errors the estimate moves when the input is
    /// interpolated the other way (empty when not asked for).
    pub input_sensitivity: BTreeMap<String, f64>,
    /// What a reader should not miss: a misfit, an estimate at a bound, an input that
    /// limits the intervals.
    pub warnings: Vec<String>,
}

/// What a report is built from.
pub(crate) struct Parts<'a> {
    pub target: &'a Target<'a>,
    pub outcome: Outcome,
    pub start: Vec<f64>,
    pub stages: Vec<StageReport>,
    pub input_sensitivity: Option<std::result::Result<InputSensitivity, String>>,
    pub evaluations: usize,
    pub jacobian: JacobianSource,
}

/// Per record and channel: (rms in channel units, noise σ).
type ChannelFit = BTreeMap<String, BTreeMap<String, (f64, f64)>>;

fn channel_fit(t: &Target, o: &Outcome) -> ChannelFit {
    let mut out = BTreeMap::new();
    let mut off = 0;
    for (pr, &(i0, i1)) in t.problems.iter().zip(t.windows) {
        let mut chan = BTreeMap::new();
        let len = i1 - i0;
        for (c, _) in &pr.record.channels {
            let sigma = pr.noise[c];
            let ss: f64 = (0..len).map(|i| (o.r[off + i] * sigma).powi(2)).sum();
            chan.insert(c.label().to_string(), ((ss / len as f64).sqrt(), sigma));
            off += len;
        }
        out.insert(pr.record.name.clone(), chan);
    }
    out
}

/// The misfit warning, if χ²/(m − p) is far above 1: it names the worst channel.
fn misfit_warning(chi2: f64, fits: &ChannelFit) -> Option<String> {
    if !(chi2 > MISFIT_CHI2) {
        return None;
    }
    let mut worst: Option<(f64, String)> = None;
    for (rec, chans) in fits {
        for (c, (rms, sigma)) in chans {
            let ratio = rms / sigma;
            if worst.as_ref().is_none_or(|w| ratio > w.0) {
                worst = Some((
                    ratio,
                    format!("{c} of {rec} (rms {rms:.3e} against noise {sigma:.3e})"),
                ));
            }
        }
    }
    let worst = worst.map(|w| w.1).unwrap_or_default();
    Some(format!(
        "misfit: χ²/(m − p) = {chi2:.4}, far above 1: the model does not explain the record to its noise; worst channel {worst}"
    ))
}

/// Fills in `input_sensitivity` and warns where it exceeds a standard error (for records
/// that do not declare their interpolation).
fn input_warnings(r: &mut Report, t: &Target, sens: &InputSensitivity) {
    // a record that declares its interpolation states how its input is to be read
    let undeclared = t
        .problems
        .iter()
        .any(|p| p.record.input_interpolation.is_none());
    for (k, q) in t.params.iter().enumerate() {
        let z = sens.shift[k] / r.stderr[&q.name];
        r.input_sensitivity.insert(q.name.clone(), z);
        if undeclared && z.abs() > INPUT_SENSITIVITY_WARNING {
            r.warnings.push(format!(
                "input: {} moves by {z:.2} standard errors when the input is interpolated {} instead: the interval is narrower than the sampled input allows",
                q.name, sens.description
            ));
        }
    }
}

/// Builds the report.
pub(crate) fn build(parts: Parts) -> Report {
    let Parts {
        target: t,
        outcome: o,
        start,
        stages,
        input_sensitivity,
        evaluations,
        jacobian,
    } = parts;
    let params = t.params;
    let (m, np) = (o.r.len(), params.len());
    let s2 = 2.0 * o.cost / (m.saturating_sub(np)).max(1) as f64;
    let cov = covariance(&o.j, s2);
    let mut r = Report {
        fitted: BTreeMap::new(),
        stderr: BTreeMap::new(),
        ci95: BTreeMap::new(),
        correlation: BTreeMap::new(),
        rms: BTreeMap::new(),
        noise: BTreeMap::new(),
        at_bound: Vec::new(),
        start: BTreeMap::new(),
        stages,
        iterations: o.iterations,
        evaluations,
        status: o.status,
        reason: o.reason.clone(),
        relative_offset: o.offset,
        cost: o.cost,
        residuals: m,
        chi2_reduced: s2,
        jacobian,
        input_interpolation: t
            .problems
            .iter()
            .map(|p| (p.record.name.clone(), p.interpolation()))
            .collect(),
        input_sensitivity: BTreeMap::new(),
        warnings: Vec::new(),
    };
    for (k, q) in params.iter().enumerate() {
        let (v, se) = (o.p[k], cov[(k, k)].sqrt());
        r.fitted.insert(q.name.clone(), v);
        r.stderr.insert(q.name.clone(), se);
        r.start.insert(q.name.clone(), start[k]);
        // the interval within the bounds the fit honoured
        r.ci95.insert(
            q.name.clone(),
            [(v - 1.96 * se).max(q.lower), (v + 1.96 * se).min(q.upper)],
        );
        let row = params
            .iter()
            .enumerate()
            .map(|(l, q2)| (q2.name.clone(), cov[(k, l)] / (se * cov[(l, l)].sqrt())))
            .collect();
        r.correlation.insert(q.name.clone(), row);
        let tight = |b: f64| (v - b).abs() <= 1e-9 * scale_of(q, v);
        if tight(q.lower) || tight(q.upper) {
            r.at_bound.push(q.name.clone());
            r.warnings.push(format!(
                "at bound: {} = {v} is at a bound of [{}, {}]; its interval is not a confidence interval",
                q.name, q.lower, q.upper
            ));
        }
    }
    let fits = channel_fit(t, &o);
    for (rec, chans) in &fits {
        r.rms.insert(
            rec.clone(),
            chans.iter().map(|(c, v)| (c.clone(), v.0)).collect(),
        );
        r.noise.insert(
            rec.clone(),
            chans.iter().map(|(c, v)| (c.clone(), v.1)).collect(),
        );
    }
    r.warnings.extend(misfit_warning(s2, &fits));
    match &input_sensitivity {
        Some(Ok(sens)) => input_warnings(&mut r, t, sens),
        Some(Err(e)) => r.warnings.push(format!(
            "input: the run with the other input interpolation failed ({e}); no input_sensitivity"
        )),
        None => {}
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misfit_names_the_worst_channel() {
        let fits: ChannelFit = BTreeMap::from([(
            "r.csv".to_string(),
            BTreeMap::from([
                ("ux_m".to_string(), (2e-4, 2e-4)),
                ("uy_m".to_string(), (3e-2, 2e-4)),
            ]),
        )]);
        let w = misfit_warning(5000.0, &fits).unwrap();
        assert!(
            w.contains("misfit") && w.contains("5000") && w.contains("uy_m of r.csv"),
            "{w}"
        );
        assert!(misfit_warning(1.02, &fits).is_none());
        assert!(misfit_warning(f64::NAN, &fits).is_none());
    }
}

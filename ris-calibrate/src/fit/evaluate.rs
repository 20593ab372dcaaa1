//! Weighted residuals r = (model − measurement)/σ over every problem's window, and their
//! Jacobian from forward sensitivities or central differences of whole runs.

use super::{JacobianSource, Problem};
use crate::error::{Error, Result};
use crate::params::Param;
use crate::residuals::respond_input;
use nalgebra::{DMatrix, DVector};
use ris_core::integrate::Tolerances;

/// Residuals, and their Jacobian when asked for.
pub(crate) type Evaluation = (DVector<f64>, Option<DMatrix<f64>>);

/// What an evaluation reads: the problems, the sample windows (one per problem), the
/// parameters and the simulation tolerances.
#[derive(Clone, Copy)]
pub(crate) struct Target<'a> {
    /// The records and their systems.
    pub problems: &'a [Problem],
    /// Sample range [first, last) per problem.
    pub windows: &'a [(usize, usize)],
    /// The fitted parameters.
    pub params: &'a [Param],
    /// Simulation tolerances.
    pub tol: &'a Tolerances,
}

impl Target<'_> {
    /// The number of residuals.
    pub fn residuals(&self) -> usize {
        self.problems
            .iter()
            .zip(self.windows)
            .map(|(p, w)| p.record.channels.len() * (w.1 - w.0))
            .sum()
    }

    /// Residuals at `p` (and J from `jac`), counting runs in `evals`.
    pub fn evaluate(
        &self,
        p: &[f64],
        jac: Option<JacobianSource>,
        evals: &mut usize,
    ) -> Result<Evaluation> {
        let with_sens = jac == Some(JacobianSource::Sensitivity);
        let m = self.residuals();
        let mut r = DVector::zeros(m);
        let mut j = with_sens.then(|| DMatrix::zeros(m, self.params.len()));
        let mut row = 0;
        for (pr, &window) in self.problems.iter().zip(self.windows) {
            *evals += 1;
            let resp = respond_input(
                &pr.system,
                &pr.record,
                &pr.input,
                self.params,
                p,
                window,
                with_sens,
                self.tol,
            )?;
            for (ci, (c, v)) in resp.values.iter().enumerate() {
                let meas = &pr
                    .record
                    .channel(*c)
                    .ok_or_else(|| Error::invalid("record", "a channel vanished"))?
                    [window.0..window.1];
                let sigma = pr.noise[c];
                for i in 0..v.len() {
                    r[row + i] = (v[i] - meas[i]) / sigma;
                }
                if let (Some(j), Some(sens)) = (&mut j, &resp.sensitivities) {
                    for k in 0..self.params.len() {
                        for i in 0..v.len() {
                            j[(row + i, k)] = sens[ci][(i, k)] / sigma;
                        }
                    }
                }
                row += v.len();
            }
        }
        if jac == Some(JacobianSource::FiniteDifference) {
            j = Some(self.finite_difference_jacobian(p, &r, evals)?);
        }
        Ok((r, j))
    }

    /// ½‖r(p)‖², or the reason why not (the model is invalid there or the run fails).
    pub fn cost(&self, p: &[f64], evals: &mut usize) -> std::result::Result<f64, String> {
        match self.evaluate(p, None, evals) {
            Ok((r, _)) => Ok(0.5 * r.norm_squared()),
            Err(e) => Err(e.to_string()),
        }
    }

    /// J by central differences, one-sided against a bound or an invalid model.
    fn finite_difference_jacobian(
        &self,
        p: &[f64],
        r: &DVector<f64>,
        evals: &mut usize,
    ) -> Result<DMatrix<f64>> {
        let params = self.params;
        let mut j = DMatrix::zeros(r.len(), params.len());
        for k in 0..params.len() {
            // central differences balance truncation (h²) against the runs' own error
            // (rtol/h): h ≈ rtol^(1/3) of the parameter's size
            let h = self.tol.rtol.cbrt() * p[k].abs().max(scale_of(&params[k], p[k]) * 1e-2);
            let (hi, lo) = (
                (p[k] + h).min(params[k].upper),
                (p[k] - h).max(params[k].lower),
            );
            // a side where the model is invalid (bounds that admit invalid systems, say
            // R sin(atan s) ≥ r_o) falls back to the one-sided difference
            let mut side = |v: f64| -> (f64, DVector<f64>) {
                if v == p[k] {
                    return (v, r.clone());
                }
                let mut q = p.to_vec();
                q[k] = v;
                match self.evaluate(&q, None, evals) {
                    Ok((rv, _)) => (v, rv),
                    Err(_) => (p[k], r.clone()),
                }
            };
            let (hi, rp) = side(hi);
            let (lo, rm) = side(lo);
            if hi == lo {
                return Err(Error::invalid(
                    &params[k].name,
                    format!(
                        "no finite-difference step around {} gives a valid model",
                        p[k]
                    ),
                ));
            }
            j.set_column(k, &((rp - rm) / (hi - lo)));
        }
        Ok(j)
    }
}

/// A parameter's typical size: its value, or a tenth of its bounded range if larger.
pub(crate) fn scale_of(p: &Param, v: f64) -> f64 {
    let width = if p.lower.is_finite() && p.upper.is_finite() {
        0.1 * (p.upper - p.lower)
    } else {
        0.0
    };
    v.abs().max(width).max(1e-6)
}

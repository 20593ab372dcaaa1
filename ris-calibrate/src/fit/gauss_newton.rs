//! One trust-region Gauss–Newton (Levenberg–Marquardt) solve over a fixed set of samples,
//! stopped by the relative offset of the residual (Bates and Watts).
//!
//! With J = QR over the free parameters (those not held at a bound by the gradient), the
//! test compares the residual's part in the tangent plane with its part orthogonal to it:
//! $$\mathrm{offset} = \sqrt{\frac{\|Q_1^\top r\|^2 / p}{\max\left(1,\ \|Q_2^\top r\|^2/(m-p)\right)}}.$$
//! ‖Q₁ᵀr‖ is the length of the full Gauss–Newton step measured in the metric of the
//! estimates' covariance, so the offset is that step in standard errors (per √p); the
//! floor at 1 compares it with the stated noise when the model fits better than the noise
//! levels say (noise-free records). The test does not depend on the number of samples.
//!
//! The sensitivities are exact only to the simulations' tolerance, and with hundreds of
//! thousands of residuals a Jacobian error ε puts a floor of about ε√(m/p) under the
//! offset. A solve whose trial step fails to lower the cost while the offset is already
//! below a looser floor (a few hundredths of a standard error) has found the minimum as
//! well as the simulations can tell, and says so.

use super::evaluate::Target;
use super::step::{scaled_norm, step};
use super::{JacobianSource, Status};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};

/// What one solve may do.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Controls {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Converged when the relative offset is at or below this.
    pub offset_tol: f64,
    /// Converged too when a trial step fails to lower the cost and the relative offset is
    /// at or below this: the minimum is found to the precision of the simulations and
    /// their sensitivities.
    pub offset_floor: f64,
    /// Stalled when the trust radius shrinks below this (scaled).
    pub xtol: f64,
    /// Initial trust radius (scaled units).
    pub initial_radius: f64,
    /// Where J comes from.
    pub jacobian: JacobianSource,
}

/// Where a solve ended.
#[derive(Clone, Debug)]
pub(crate) struct Outcome {
    /// The parameters.
    pub p: Vec<f64>,
    /// Weighted residuals there.
    pub r: DVector<f64>,
    /// Their Jacobian there.
    pub j: DMatrix<f64>,
    /// ½‖r‖².
    pub cost: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// How it ended.
    pub status: Status,
    /// Why.
    pub reason: String,
    /// The relative offset at the end.
    pub offset: f64,
}

/// The relative offset of `r` from the tangent plane of J over the free parameters.
pub(crate) fn relative_offset(j: &DMatrix<f64>, r: &DVector<f64>, p: &[f64], t: &Target) -> f64 {
    let g = j.transpose() * r;
    let free: Vec<usize> = (0..p.len())
        .filter(|&k| {
            let q = &t.params[k];
            let tight = |b: f64| b.is_finite() && (p[k] - b).abs() <= 1e-12 * (1.0 + b.abs());
            // held at a bound when the descent direction −g points outside it
            !(tight(q.lower) && g[k] > 0.0 || tight(q.upper) && g[k] < 0.0)
        })
        .collect();
    let (m, nf) = (r.len(), free.len());
    if nf == 0 {
        return 0.0;
    }
    if m <= nf {
        // no residual variance to compare with: never converged by this test
        return f64::INFINITY;
    }
    let jf = DMatrix::from_fn(m, nf, |i, c| j[(i, free[c])]);
    let mut qtr = r.clone();
    jf.qr().q_tr_mul(&mut qtr);
    let tangent = qtr.rows(0, nf).norm_squared();
    let normal = qtr.rows(nf, m - nf).norm_squared();
    ((tangent / nf as f64) / (normal / (m - nf) as f64).max(1.0)).sqrt()
}

/// A point of the solve: parameters, residuals, their Jacobian and the cost.
struct Point {
    p: Vec<f64>,
    r: DVector<f64>,
    j: DMatrix<f64>,
    cost: f64,
}

impl Point {
    /// Evaluates residuals and Jacobian at `p`.
    fn at(t: &Target, p: Vec<f64>, c: &Controls, evals: &mut usize) -> Result<Self> {
        let (r, j) = t.evaluate(&p, Some(c.jacobian), evals)?;
        let j = j.ok_or_else(|| Error::invalid("jacobian", "no Jacobian was computed"))?;
        let cost = 0.5 * r.norm_squared();
        Ok(Self { p, r, j, cost })
    }

    /// The solve's outcome at this point.
    fn outcome(self, status: Status, reason: String, iterations: usize, offset: f64) -> Outcome {
        Outcome {
            p: self.p,
            r: self.r,
            j: self.j,
            cost: self.cost,
            iterations,
            status,
            reason,
            offset,
        }
    }
}

/// The cost at a trial point; a trial where the model is invalid, the run fails or the
/// cost is not finite is a rejected step (infinite cost), its reason kept in `failure`.
fn trial_cost(t: &Target, trial: &[f64], evals: &mut usize, failure: &mut Option<String>) -> f64 {
    match t.cost(trial, evals) {
        Ok(c) if c.is_finite() => c,
        Ok(c) => {
            *failure = Some(format!("the cost is {c}"));
            f64::INFINITY
        }
        Err(e) => {
            *failure = Some(e);
            f64::INFINITY
        }
    }
}

/// Minimises ½‖r‖² over `t` from `p0` (scales `d`), within the parameters' bounds.
pub(crate) fn solve(
    t: &Target,
    p0: Vec<f64>,
    d: &[f64],
    c: &Controls,
    evals: &mut usize,
) -> Result<Outcome> {
    let mut x = Point::at(t, p0, c, evals)?;
    let mut radius = c.initial_radius;
    let (mut iterations, mut rejects) = (0, 0);
    let mut last_failure: Option<String> = None;
    loop {
        let offset = relative_offset(&x.j, &x.r, &x.p, t);
        if offset <= c.offset_tol {
            let reason = format!(
                "relative offset {offset:.2e} at or below {:.0e}",
                c.offset_tol
            );
            return Ok(x.outcome(Status::Converged, reason, iterations, offset));
        }
        if iterations >= c.max_iterations {
            let reason = format!(
                "{iterations} iterations without meeting the convergence test (relative offset {offset:.2e})"
            );
            return Ok(x.outcome(Status::MaxIterations, reason, iterations, offset));
        }
        iterations += 1;
        let s = match step(&x.j, &x.r, &x.p, t.params, d, radius) {
            Ok(s) => s,
            Err(e) => return Ok(x.outcome(Status::Stalled, e.to_string(), iterations, offset)),
        };
        let dnorm = scaled_norm(&s.delta, d);
        let trial: Vec<f64> = x.p.iter().zip(&s.delta).map(|(a, b)| a + b).collect();
        let cost_t = trial_cost(t, &trial, evals, &mut last_failure);
        let (actual, pred) = (x.cost - cost_t, x.cost - s.predicted);
        let rho = if pred > 0.0 { actual / pred } else { -1.0 };
        if rho < 0.25 {
            radius = 0.25 * dnorm.min(radius);
        } else if rho > 0.75 && dnorm > 0.99 * radius {
            radius *= 2.0;
        }
        if rho > 1e-4 && actual > 0.0 {
            x = Point::at(t, trial, c, evals)?;
            rejects = 0;
            continue;
        }
        rejects += 1;
        if offset <= c.offset_floor {
            let reason = format!(
                "relative offset {offset:.2e}, at or below {:.0e}, and the trial step does not lower the cost: the minimum to the precision of the simulations",
                c.offset_floor
            );
            return Ok(x.outcome(Status::Converged, reason, iterations, offset));
        }
        if radius <= c.xtol * (scaled_norm(&x.p, d) + c.xtol) || rejects >= 12 {
            let reason = format!(
                "no decrease after {rejects} trial steps (trust radius {radius:.2e}, relative offset {offset:.2e}: the cost is no more precise than the simulations){}",
                last_failure
                    .as_ref()
                    .map(|e| format!("; last failed trial: {e}"))
                    .unwrap_or_default()
            );
            return Ok(x.outcome(Status::Stalled, reason, iterations, offset));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::parse_fit;
    use ris_core::integrate::Tolerances;

    /// J (m × 2) and a residual J a + e with e orthogonal to J's columns, ‖e‖² = (m − 2) σ².
    fn linear_case(a: [f64; 2], sigma: f64) -> (DMatrix<f64>, DVector<f64>) {
        let m = 40;
        let j = DMatrix::from_fn(
            m,
            2,
            |i, k| if k == 0 { 1.0 } else { (i as f64 * 0.37).sin() },
        );
        let mut e = DVector::from_fn(
            m,
            |i, _| if i % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + 0.1 * i as f64),
        );
        let qr = j.clone().qr();
        let q = qr.q();
        let proj = &q * (q.transpose() * &e);
        e -= proj;
        e *= sigma * ((m - 2) as f64).sqrt() / e.norm();
        (j.clone(), &j * DVector::from_row_slice(&a) + e)
    }

    #[test]
    fn the_offset_is_the_step_in_standard_errors() {
        let params = parse_fit("slope,damping_scale", 2).unwrap();
        let tol = Tolerances::new(1e-8, 1e-11);
        let t = Target {
            problems: &[],
            windows: &[],
            params: &params,
            tol: &tol,
        };
        let p = [0.1, 1.0];
        // at the least-squares minimum the offset vanishes
        let (j, r) = linear_case([0.0, 0.0], 2.0);
        assert!(relative_offset(&j, &r, &p, &t) < 1e-12);
        // off it: ‖J a‖/√p over the residual's σ (2), the same for any number of samples
        let (j, r) = linear_case([0.3, -0.2], 2.0);
        let want = (&j * DVector::from_row_slice(&[0.3, -0.2])).norm() / 2f64.sqrt() / 2.0;
        let got = relative_offset(&j, &r, &p, &t);
        assert!((got / want - 1.0).abs() < 1e-10, "{got} vs {want}");
        // a residual smaller than the stated noise is compared with the noise (σ = 1)
        let (j, r) = linear_case([0.3, -0.2], 0.01);
        let want = (&j * DVector::from_row_slice(&[0.3, -0.2])).norm() / 2f64.sqrt();
        let got = relative_offset(&j, &r, &p, &t);
        assert!((got / want - 1.0).abs() < 1e-10, "{got} vs {want}");
        // a parameter held at its lower bound by the gradient does not count
        let (j, r) = linear_case([0.0, 0.0], 2.0);
        let mut r = r;
        r += j.column(0) * 0.5; // pushes parameter 0 down, against its bound
        let at_bound = [params[0].lower, 1.0];
        assert!(relative_offset(&j, &r, &at_bound, &t) < 0.5 * relative_offset(&j, &r, &p, &t));
    }
}

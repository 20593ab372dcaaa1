//! The trust-region step: a conic program solved by clarabel.
//!
//! With weighted residuals r and their Jacobian J at p, the step δ solves
//! $$\min_{\delta, z}\ \tfrac12 z^\top z \quad\text{s.t.}\quad J\delta - z = -r,\quad
//! l \le p + \delta \le u,\quad \|D\delta\|_2 \le \Delta,$$
//! posed as equality rows (zero cone), bound rows (nonnegative cone) and one second-order
//! cone, so JᵀJ is never formed. D scales each parameter by its typical size.

use crate::error::{Error, Result};
use crate::params::Param;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

/// A step and the model's predicted cost ½‖r + Jδ‖² after it.
pub(crate) struct Step {
    /// δ, within the bounds.
    pub delta: Vec<f64>,
    /// ½‖r + Jδ‖².
    pub predicted: f64,
}

/// The bound rows of the subproblem: (parameter, sign, right-hand side).
fn bound_rows(params: &[Param], p: &[f64]) -> Vec<(usize, f64, f64)> {
    let mut rows = Vec::new();
    for (k, prm) in params.iter().enumerate() {
        if prm.upper.is_finite() {
            rows.push((k, 1.0, prm.upper - p[k]));
        }
        if prm.lower.is_finite() {
            rows.push((k, -1.0, p[k] - prm.lower));
        }
    }
    rows
}

/// P = blockdiag(0, I_m) in upper-triangular CSC form.
fn objective(np: usize, m: usize) -> CscMatrix<f64> {
    let nv = np + m;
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
    CscMatrix::new(nv, nv, colptr, rowval, nzval)
}

/// The constraint matrix: [J −I; bound rows 0; 0 0; −D 0] by columns.
fn constraints(j: &DMatrix<f64>, bounds: &[(usize, f64, f64)], d: &[f64]) -> CscMatrix<f64> {
    let (m, np) = (j.nrows(), j.ncols());
    let nb = bounds.len();
    let rows = m + nb + np + 1;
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
        for (t, (bk, sign, _)) in bounds.iter().enumerate() {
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
    CscMatrix::new(rows, np + m, colptr, rowval, nzval)
}

/// Solves the step subproblem at radius `radius` (scaled units).
pub(crate) fn step(
    j: &DMatrix<f64>,
    r: &DVector<f64>,
    p: &[f64],
    params: &[Param],
    d: &[f64],
    radius: f64,
) -> Result<Step> {
    let (m, np) = (j.nrows(), j.ncols());
    let bounds = bound_rows(params, p);
    let nb = bounds.len();
    let mut b = vec![0.0; m + nb + np + 1];
    for i in 0..m {
        b[i] = -r[i];
    }
    for (t, (_, _, rhs)) in bounds.iter().enumerate() {
        b[m + t] = rhs.max(0.0);
    }
    b[m + nb] = radius;
    let mut cones = vec![SupportedConeT::ZeroConeT(m)];
    if nb > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(nb));
    }
    cones.push(SupportedConeT::SecondOrderConeT(np + 1));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| Error::Subproblem(format!("{e:?}")))?;
    let q = vec![0.0; np + m];
    let a = constraints(j, &bounds, d);
    let mut solver = DefaultSolver::new(&objective(np, m), &q, &a, &b, &cones, settings)
        .map_err(|e| Error::Subproblem(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(Error::Subproblem(format!("clarabel ended with {other:?}"))),
    }
    let mut delta: Vec<f64> = solver.solution.x[..np]
        .iter()
        .enumerate()
        .map(|(k, v)| v.clamp(params[k].lower - p[k], params[k].upper - p[k]))
        .collect();
    // clarabel meets the trust constraint to its own tolerance (~1e-8), which matters once
    // the radius is that small: pull the step back inside (p + αδ stays within the bounds
    // for α ≤ 1)
    let norm = scaled_norm(&delta, d);
    if norm > radius {
        delta.iter_mut().for_each(|x| *x *= radius / norm);
    }
    let predicted = 0.5 * (r + j * DVector::from_column_slice(&delta)).norm_squared();
    Ok(Step { delta, predicted })
}

/// ‖Dv‖₂.
pub(crate) fn scaled_norm(v: &[f64], d: &[f64]) -> f64 {
    v.iter()
        .zip(d)
        .map(|(x, s)| (x * s).powi(2))
        .sum::<f64>()
        .sqrt()
}

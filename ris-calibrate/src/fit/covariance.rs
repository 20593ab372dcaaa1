//! Uncertainty at the solution: with J = QR, cov = s² (RᵀR)⁻¹, s² = ‖r‖²/(m − p).

use nalgebra::{DMatrix, DVector};

/// The estimates' covariance from J and the residual variance `s2`.
pub(crate) fn covariance(j: &DMatrix<f64>, s2: f64) -> DMatrix<f64> {
    let np = j.ncols();
    let r = j.clone().qr().r();
    match r.try_inverse() {
        Some(ri) => &ri * ri.transpose() * s2,
        None => DMatrix::from_element(np, np, f64::NAN),
    }
}

/// The least-squares step δ = argmin ‖r + Jδ‖ (NaN where J is rank deficient).
pub(crate) fn gauss_newton_step(j: &DMatrix<f64>, r: &DVector<f64>) -> Vec<f64> {
    let np = j.ncols();
    let qr = j.clone().qr();
    let mut qtr = r.clone();
    qr.q_tr_mul(&mut qtr);
    let rhs = -qtr.rows(0, np).into_owned();
    match qr.r().solve_upper_triangular(&rhs) {
        Some(x) => x.iter().copied().collect(),
        None => vec![f64::NAN; np],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_and_covariance_are_those_of_linear_least_squares() {
        // y = a + b x with known data: the normal equations by hand
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 3.1, 4.9, 7.2];
        let j = DMatrix::from_fn(4, 2, |i, k| if k == 0 { 1.0 } else { x[i] });
        let r = DVector::from_fn(4, |i, _| -y[i]);
        let d = gauss_newton_step(&j, &r);
        let jtj = j.transpose() * &j;
        let want = jtj.clone().try_inverse().unwrap() * j.transpose() * DVector::from_row_slice(&y);
        assert!((d[0] - want[0]).abs() < 1e-12 && (d[1] - want[1]).abs() < 1e-12);
        let c = covariance(&j, 2.0);
        let inv = jtj.try_inverse().unwrap() * 2.0;
        assert!((c - inv).abs().max() < 1e-12);
    }
}

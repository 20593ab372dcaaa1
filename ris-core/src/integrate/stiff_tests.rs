//! The implicit methods on problems with known solutions and on classical stiff problems
//! with published reference values (the IVP test set of Mazzia and Magherini).

use super::*;
use nalgebra::DMatrix;

/// y' = −y + sin t … a linear nonautonomous problem: y = (sin t − cos t)/2 + 1.5 e^{−t}
/// for y(0) = 1; and a rotating component: z'' = −z.
struct Known;
impl OdeProblem for Known {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -y[0] + t.sin();
        dy[1] = y[2];
        dy[2] = -y[1];
    }
}
fn known_exact(t: f64) -> [f64; 3] {
    [
        0.5 * (t.sin() - t.cos()) + 1.5 * (-t).exp(),
        t.sin(),
        t.cos(),
    ]
}

/// Van der Pol in the IVP test set's scaling: y1' = y2, y2' = ((1 − y1²) y2 − y1)/ε, ε = 1e-6.
struct VanDerPol;
impl OdeProblem for VanDerPol {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / 1e-6;
    }
    fn jacobian(&self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> bool {
        j[(0, 0)] = 0.0;
        j[(0, 1)] = 1.0;
        j[(1, 0)] = (-2.0 * y[0] * y[1] - 1.0) / 1e-6;
        j[(1, 1)] = (1.0 - y[0] * y[0]) / 1e-6;
        true
    }
}
const VDP_REF: [f64; 2] = [1.706167732170483, -0.8928097010247975];

/// Robertson's chemical kinetics. (Its forward-difference Jacobian is poor: y₂ ≈ 1e-13 is
/// far below the perturbation √(ε·1e-5), and a Rosenbrock method needs the exact one.)
struct Robertson;
impl OdeProblem for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
        dy[2] = 3e7 * y[1] * y[1];
        dy[1] = -dy[0] - dy[2];
    }
    fn jacobian(&self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> bool {
        let r = [[-0.04, 1e4 * y[2], 1e4 * y[1]], [0.0, 6e7 * y[1], 0.0]];
        for c in 0..3 {
            j[(0, c)] = r[0][c];
            j[(2, c)] = r[1][c];
            j[(1, c)] = -r[0][c] - r[1][c];
        }
        true
    }
}
const ROBER_REF: [f64; 3] = [
    0.2083340149701255e-07,
    0.8333360770334713e-13,
    0.9999999791665050,
];

fn fixed_errors<I: Integrator>(make: impl Fn(f64) -> I, hs: [f64; 3], t_end: f64) -> Vec<f64> {
    hs.iter()
        .map(|h| {
            let out = make(*h)
                .integrate(&Known, 0.0, &[1.0, 0.0, 1.0], t_end, &mut NoObserver)
                .unwrap();
            let e = known_exact(t_end);
            (0..3).map(|k| (out.y[k] - e[k]).abs()).fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn rodas4_has_order_four() {
    let errs = fixed_errors(
        |h| {
            Rodas4::new(ImplicitSettings::new(
                StepSettings::default().with_fixed_step(Some(h)),
            ))
        },
        [0.1, 0.05, 0.025],
        5.0,
    );
    let o1 = (errs[0] / errs[1]).log2();
    let o2 = (errs[1] / errs[2]).log2();
    assert!(
        (o2 - 4.0).abs() < 0.3 && (o1 - 4.0).abs() < 0.5,
        "orders {o1} {o2} ({errs:?})"
    );
}

#[test]
fn rodas4_solves_van_der_pol_to_the_reference() {
    for rtol in [1e-4, 1e-7] {
        let mut r = Rodas4::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
            rtol, rtol,
        ))));
        let out = r
            .integrate(&VanDerPol, 0.0, &[2.0, 0.0], 2.0, &mut NoObserver)
            .unwrap();
        let e = (0..2)
            .map(|k| ((out.y[k] - VDP_REF[k]) / VDP_REF[k]).abs())
            .fold(0.0, f64::max);
        assert!(
            e < 200.0 * rtol,
            "rtol {rtol}: relative error {e:e}, {:?}",
            out.stats
        );
        assert!(out.stats.steps < 5000, "{:?}", out.stats);
    }
}

#[test]
fn rodas4_solves_robertson_to_the_reference() {
    let tol = Tolerances::new(1e-7, 1e-13);
    let mut r = Rodas4::new(
        ImplicitSettings::new(StepSettings::new(tol)).with_solver(crate::linalg::SolverKind::Dense),
    );
    let out = r
        .integrate(&Robertson, 0.0, &[1.0, 0.0, 0.0], 1e11, &mut NoObserver)
        .unwrap();
    for k in 0..3 {
        let rel = ((out.y[k] - ROBER_REF[k]) / ROBER_REF[k]).abs();
        assert!(
            rel < 1e-5,
            "component {k}: {} vs {} ({rel:e})",
            out.y[k],
            ROBER_REF[k]
        );
    }
    assert!(out.stats.steps < 2000, "{:?}", out.stats);
}

#[test]
fn radau5_has_order_five() {
    let errs = fixed_errors(
        |h| {
            Radau5::new(ImplicitSettings::new(
                StepSettings::default().with_fixed_step(Some(h)),
            ))
        },
        [0.2, 0.1, 0.05],
        5.0,
    );
    let o1 = (errs[0] / errs[1]).log2();
    let o2 = (errs[1] / errs[2]).log2();
    assert!(
        (o2 - 5.0).abs() < 0.4 && (o1 - 5.0).abs() < 0.6,
        "orders {o1} {o2} ({errs:?})"
    );
}

#[test]
fn radau5_solves_van_der_pol_to_the_reference() {
    for rtol in [1e-4, 1e-7] {
        let mut r = Radau5::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
            rtol, rtol,
        ))));
        let out = r
            .integrate(&VanDerPol, 0.0, &[2.0, 0.0], 2.0, &mut NoObserver)
            .unwrap();
        let e = (0..2)
            .map(|k| ((out.y[k] - VDP_REF[k]) / VDP_REF[k]).abs())
            .fold(0.0, f64::max);
        assert!(
            e < 200.0 * rtol,
            "rtol {rtol}: relative error {e:e}, {:?}",
            out.stats
        );
        assert!(out.stats.steps < 2000, "{:?}", out.stats);
        eprintln!("radau5 vdp rtol {rtol}: {e:e} {:?}", out.stats);
    }
}

#[test]
fn radau5_solves_robertson_to_the_reference() {
    let mut r = Radau5::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
        1e-7, 1e-13,
    ))));
    let out = r
        .integrate(&Robertson, 0.0, &[1.0, 0.0, 0.0], 1e11, &mut NoObserver)
        .unwrap();
    for k in 0..3 {
        let rel = ((out.y[k] - ROBER_REF[k]) / ROBER_REF[k]).abs();
        assert!(
            rel < 1e-5,
            "component {k}: {} vs {} ({rel:e})",
            out.y[k],
            ROBER_REF[k]
        );
    }
    assert!(out.stats.steps < 2000, "{:?}", out.stats);
    eprintln!("radau5 robertson: {:?}", out.stats);
}

#[test]
fn auto_switches_to_implicit_on_a_stiff_problem_and_matches_the_reference() {
    let mut a = Auto::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
        1e-6, 1e-6,
    ))));
    let out = a
        .integrate(&VanDerPol, 0.0, &[2.0, 0.0], 2.0, &mut NoObserver)
        .unwrap();
    let e = (0..2)
        .map(|k| ((out.y[k] - VDP_REF[k]) / VDP_REF[k]).abs())
        .fold(0.0, f64::max);
    assert!(e < 1e-4, "relative error {e:e}, {:?}", out.stats);
    assert!(out.stats.method_switches >= 1, "{:?}", out.stats);
    // explicit alone needs far more work on this problem: more than the default budget's
    // 300 000 steps for 2 s, so it gets a budget of its own
    let mut d = Dopri5::new(Dopri5Settings::new(
        StepSettings::new(Tolerances::new(1e-6, 1e-6)).with_max_steps(Some(10_000_000)),
    ));
    let ex = d
        .integrate(&VanDerPol, 0.0, &[2.0, 0.0], 2.0, &mut NoObserver)
        .unwrap();
    assert!(
        ex.stats.rhs_evals > 5 * out.stats.rhs_evals,
        "auto {:?} vs dopri5 {:?}",
        out.stats,
        ex.stats
    );
}

#[test]
fn auto_stays_explicit_on_a_non_stiff_problem() {
    let mut a = Auto::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
        1e-8, 1e-10,
    ))));
    let out = a
        .integrate(&Known, 0.0, &[1.0, 0.0, 1.0], 20.0, &mut NoObserver)
        .unwrap();
    assert_eq!(out.stats.method_switches, 0, "{:?}", out.stats);
    assert_eq!(out.stats.jac_evals, 0);
    let e = known_exact(20.0);
    assert!((0..3).all(|k| (out.y[k] - e[k]).abs() < 1e-6));
}

/// Checks every method's dense output and its derivative against the exact solution.
struct DenseCheck {
    worst: f64,
    worst_d: f64,
}
impl Observer for DenseCheck {
    fn step(&mut self, s: &dyn DenseOutput) -> std::ops::ControlFlow<()> {
        let mut y = [0.0; 3];
        let mut d = [0.0; 3];
        for k in 0..=8 {
            let t = s.t_prev() + (s.t() - s.t_prev()) * k as f64 / 8.0;
            s.interpolate(t, &mut y);
            s.interpolate_derivative(t, &mut d);
            let e = known_exact(t);
            let mut f = [0.0; 3];
            Known.rhs(t, &e, &mut f);
            for i in 0..3 {
                self.worst = self.worst.max((y[i] - e[i]).abs());
                self.worst_d = self.worst_d.max((d[i] - f[i]).abs());
            }
        }
        std::ops::ControlFlow::Continue(())
    }
}

#[test]
fn dense_output_and_its_derivative_are_accurate_for_every_method() {
    let tol = Tolerances::new(1e-8, 1e-10);
    let mut c = DenseCheck {
        worst: 0.0,
        worst_d: 0.0,
    };
    Dopri5::new(Dopri5Settings::new(StepSettings::new(tol.clone())))
        .integrate(&Known, 0.0, &[1.0, 0.0, 1.0], 10.0, &mut c)
        .unwrap();
    assert!(
        c.worst < 1e-6 && c.worst_d < 1e-5,
        "dopri5 {} {}",
        c.worst,
        c.worst_d
    );
    let mut c = DenseCheck {
        worst: 0.0,
        worst_d: 0.0,
    };
    Rodas4::new(ImplicitSettings::new(StepSettings::new(tol.clone())))
        .integrate(&Known, 0.0, &[1.0, 0.0, 1.0], 10.0, &mut c)
        .unwrap();
    assert!(
        c.worst < 1e-6 && c.worst_d < 1e-5,
        "rodas4 {} {}",
        c.worst,
        c.worst_d
    );
    let mut c = DenseCheck {
        worst: 0.0,
        worst_d: 0.0,
    };
    Radau5::new(ImplicitSettings::new(StepSettings::new(tol)))
        .integrate(&Known, 0.0, &[1.0, 0.0, 1.0], 10.0, &mut c)
        .unwrap();
    // RADAU5 maps rtol 1e-8 to 2e-7 internally, and its dense output is of order 3
    assert!(
        c.worst < 1e-6 && c.worst_d < 5e-5,
        "radau5 {} {}",
        c.worst,
        c.worst_d
    );
}

/// y' = A y with A = V diag(−λ) V⁻¹: a dense, stiff linear system (λ from 1 to 1e6,
/// log-spaced; V = I plus a dense perturbation of norm ≤ 0.5), so that
/// y(t) = V exp(−λt) V⁻¹ y0 is known. It declares no Jacobian structure: its ball-shaped
/// blocks (states 6–7, 8–9, …) couple to each other, so it is not a block arrow.
struct DenseLinear {
    a: DMatrix<f64>,
    v: DMatrix<f64>,
    v_inv: DMatrix<f64>,
    lambda: Vec<f64>,
}

impl DenseLinear {
    fn new(n: usize) -> Self {
        let lambda: Vec<f64> = (0..n)
            .map(|i| 10f64.powf(6.0 * i as f64 / (n - 1) as f64))
            .collect();
        let v = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { 1.0 } else { 0.0 };
            d + 0.5 / n as f64 * (1.3 * i as f64 + 0.7 * j as f64 + 0.5).sin()
        });
        let v_inv = v.clone().try_inverse().expect("V is well conditioned");
        let l = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            n,
            lambda.iter().map(|l| -l),
        ));
        let a = &v * l * &v_inv;
        Self {
            a,
            v,
            v_inv,
            lambda,
        }
    }

    fn exact(&self, t: f64, y0: &[f64]) -> Vec<f64> {
        let c = &self.v_inv * nalgebra::DVector::from_column_slice(y0);
        let e = nalgebra::DVector::from_iterator(
            c.len(),
            c.iter().zip(&self.lambda).map(|(c, l)| c * (-l * t).exp()),
        );
        (&self.v * e).as_slice().to_vec()
    }
}

impl OdeProblem for DenseLinear {
    fn dim(&self) -> usize {
        self.a.nrows()
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.dim();
        for i in 0..n {
            dy[i] = (0..n).map(|j| self.a[(i, j)] * y[j]).sum();
        }
    }
    fn jacobian(&self, _t: f64, _y: &[f64], j: &mut DMatrix<f64>) -> bool {
        j.copy_from(&self.a);
        true
    }
}

/// The largest error against the exact solution, relative to max |y0|, of RADAU5 and
/// Rodas4 with default settings on [`DenseLinear`] with `n` states, at t = 2.
fn dense_linear_errors(n: usize) -> [(f64, Stats); 2] {
    let p = DenseLinear::new(n);
    let y0: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64).cos()).collect();
    let scale = y0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let exact = p.exact(2.0, &y0);
    let err = |out: Outcome| {
        let e = (0..n)
            .map(|i| (out.y[i] - exact[i]).abs())
            .fold(0.0, f64::max);
        (e / scale, out.stats)
    };
    let radau = Radau5::new(ImplicitSettings::default())
        .integrate(&p, 0.0, &y0, 2.0, &mut NoObserver)
        .unwrap();
    let rodas = Rodas4::new(ImplicitSettings::default())
        .integrate(&p, 0.0, &y0, 2.0, &mut NoObserver)
        .unwrap();
    [err(radau), err(rodas)]
}

#[test]
fn a_dense_stiff_problem_shaped_like_an_ris_state_is_solved_densely() {
    use crate::linalg::{BlockArrow, SolverKind};
    // 8 = 6 + 2 and 10 = 6 + 2·2 states: the sizes of RIS models with one and two balls
    for n in [8, 10] {
        let p = DenseLinear::new(n);
        assert_eq!(p.jacobian_structure(), JacobianStructure::Dense);
        if n > 8 {
            // with two or more 2-state blocks the coupling between them is nonzero
            assert!(!BlockArrow::fits(&p.a));
        }
        // measured: errors 1e-9 to 8e-9 in 180 to 330 steps. Solving this problem's
        // Newton matrices with the block-arrow solver (which drops the coupling between the
        // blocks) took RADAU5 2065 steps and 5203 rejections, and Rodas4 206 490 steps to an
        // error of 1.6e-5, at n = 10.
        let [(e_radau, s_radau), (e_rodas, s_rodas)] = dense_linear_errors(n);
        assert!(
            e_radau < 1e-7,
            "n = {n}: radau5 error {e_radau:e} {s_radau:?}"
        );
        assert!(
            e_rodas < 1e-7,
            "n = {n}: rodas4 error {e_rodas:e} {s_rodas:?}"
        );
        for s in [s_radau, s_rodas] {
            assert!(s.steps + s.rejected < 1000, "n = {n}: {s:?}");
        }
        // asking for the block-arrow solver on it is an error naming the setting
        let settings = ImplicitSettings::default().with_solver(SolverKind::BlockArrow);
        let y0 = vec![1.0; n];
        let e = Radau5::new(settings.clone())
            .integrate(&p, 0.0, &y0, 2.0, &mut NoObserver)
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid solver"), "{e}");
        let e = Rodas4::new(settings)
            .integrate(&p, 0.0, &y0, 2.0, &mut NoObserver)
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid solver"), "{e}");
    }
}

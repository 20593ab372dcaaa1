//! RADAU5: the 3-stage Radau IIA collocation method of order 5 (Hairer and Wanner, Solving
//! ODEs II, §IV.8), as in Hairer's Fortran code.
//!
//! Each step solves the collocation equations by simplified Newton iteration. The 3n × 3n
//! Newton matrix is block-diagonalised by the eigenvectors T of the Butcher matrix into one
//! real n × n system, (γ/h) I − J, and one complex one, ((α + iβ)/h) I − J, each factored
//! once per Jacobian and step size (and reused while Newton converges fast and the step
//! size barely changes). The step size follows Gustafsson's predictive controller; the
//! dense output is the collocation polynomial. Tolerances are mapped as in RADAU5
//! (rtol' = 0.1 rtol^{2/3}, atol' = rtol' atol/rtol).

use super::driver::{Attempt, Stepper, drive};
use super::implicit::{ImplicitSettings, first_step, jacobian};
use super::{Atol, DenseOutput, Integrator, Observer, OdeProblem, Outcome, Stats, Tolerances};
use crate::error::Result;
use crate::linalg::{C64, DenseLu, LinearSolver, make_solver};
use nalgebra::DMatrix;

const SQ6: f64 = 2.449_489_742_783_178;
const C1: f64 = (4.0 - SQ6) / 10.0;
const C2: f64 = (4.0 + SQ6) / 10.0;
const C1M1: f64 = C1 - 1.0;
const C2M1: f64 = C2 - 1.0;
const C1MC2: f64 = C1 - C2;
const DD1: f64 = -(13.0 + 7.0 * SQ6) / 3.0;
const DD2: f64 = (-13.0 + 7.0 * SQ6) / 3.0;
const DD3: f64 = -1.0 / 3.0;
const T11: f64 = 9.123_239_487_089_294_279_2e-02;
const T12: f64 = -0.141_255_295_020_954_208_43;
const T13: f64 = -3.002_919_410_514_742_449_2e-02;
const T21: f64 = 0.241_717_932_707_107_018_96;
const T22: f64 = 0.204_129_352_293_799_931_99;
const T23: f64 = 0.382_942_112_757_261_937_79;
const T31: f64 = 0.966_048_182_615_092_936_19;
const TI11: f64 = 4.325_579_890_063_155_351_0;
const TI12: f64 = 0.339_199_251_815_809_869_54;
const TI13: f64 = 0.541_770_539_935_874_871_19;
const TI21: f64 = -4.178_718_591_551_904_727_3;
const TI22: f64 = -0.327_682_820_761_062_387_08;
const TI23: f64 = 0.476_623_554_500_550_451_96;
const TI31: f64 = -0.502_872_634_945_786_875_95;
const TI32: f64 = 2.571_926_949_855_605_429_2;
const TI33: f64 = -0.596_039_204_828_224_924_97;

/// The eigenvalues of the inverse Butcher matrix: γ (real) and α ± iβ.
fn eigen() -> (f64, f64, f64) {
    let c81 = 81f64.powf(1.0 / 3.0);
    let c9 = 9f64.powf(1.0 / 3.0);
    let u1 = (6.0 + c81 - c9) / 30.0;
    let alph = (12.0 - c81 + c9) / 60.0;
    let beta = (c81 + c9) * 3f64.sqrt() / 60.0;
    let cno = alph * alph + beta * beta;
    (1.0 / u1, alph / cno, beta / cno)
}

/// The collocation polynomial of the last step, in s = (t − t₁)/h ∈ [−1, 0]:
/// y = y₁ + s (c₁ + (s − c₂ + 1)(c₂' + (s − c₁ + 1) c₃)).
#[derive(Clone, Debug, Default)]
struct Dense {
    t0: f64,
    t1: f64,
    y0: Vec<f64>,
    y1: Vec<f64>,
    c: [Vec<f64>; 3],
}

impl DenseOutput for Dense {
    fn t_prev(&self) -> f64 {
        self.t0
    }
    fn t(&self) -> f64 {
        self.t1
    }
    fn y_prev(&self) -> &[f64] {
        &self.y0
    }
    fn y(&self) -> &[f64] {
        &self.y1
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        let s = (t - self.t1) / (self.t1 - self.t0);
        let [a, b, c] = &self.c;
        for i in 0..out.len() {
            out[i] = self.y1[i] + s * (a[i] + (s - C2M1) * (b[i] + (s - C1M1) * c[i]));
        }
    }
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
        let h = self.t1 - self.t0;
        let s = (t - self.t1) / h;
        let [a, b, c] = &self.c;
        for i in 0..out.len() {
            let inner = b[i] + (s - C1M1) * c[i];
            let mid = a[i] + (s - C2M1) * inner;
            let d = mid + s * (inner + (s - C2M1) * c[i]);
            out[i] = d / h;
        }
    }
}

/// The RADAU5 integrator.
pub struct Radau5 {
    /// The settings.
    pub settings: ImplicitSettings,
    /// Newton iterations allowed per step (default 7).
    pub max_newton: usize,
    /// Keep the Jacobian when Newton's contraction rate θ is below this (default 0.001).
    pub theta_reuse: f64,
    /// Keep the factorisations when h_new/h lies in this range (default 1 to 1.2).
    pub keep_h: (f64, f64),
    /// the solvers of the real and the complex Newton system (dense LU until
    /// [`Stepper::prepare`] chooses them from the problem's structure)
    real: Box<dyn LinearSolver<f64>>,
    complex: Box<dyn LinearSolver<C64>>,
    jac: DMatrix<f64>,
    e1: DMatrix<f64>,
    e2: DMatrix<C64>,
    y: Vec<f64>,
    y_trial: Vec<f64>,
    f0: Vec<f64>,
    z: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    cont: Vec<f64>,
    zc: Vec<C64>,
    scal: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
    dense: Dense,
    tol: Tolerances,
    t: f64,
    /// the Jacobian in `jac` belongs to the current point
    jac_current: bool,
    /// the Jacobian may be reused (Newton converged fast on the last step)
    jac_reusable: bool,
    /// the step size the matrices were factored for
    factored_h: f64,
    first: bool,
    have_cont: bool,
    last_rejected: bool,
    faccon: f64,
    theta: f64,
    h_acc: f64,
    err_acc: f64,
    fnewt: f64,
    failure: Option<&'static str>,
}

impl Radau5 {
    /// A RADAU5 integrator with these settings.
    pub fn new(settings: ImplicitSettings) -> Self {
        Self {
            settings,
            max_newton: 7,
            theta_reuse: 0.001,
            keep_h: (1.0, 1.2),
            real: Box::new(DenseLu::new()),
            complex: Box::new(DenseLu::new()),
            jac: DMatrix::zeros(0, 0),
            e1: DMatrix::zeros(0, 0),
            e2: DMatrix::zeros(0, 0),
            y: vec![],
            y_trial: vec![],
            f0: vec![],
            z: Default::default(),
            w: Default::default(),
            cont: vec![],
            zc: vec![],
            scal: vec![],
            work: vec![],
            work2: vec![],
            dense: Dense::default(),
            tol: Tolerances::default(),
            t: 0.0,
            jac_current: false,
            jac_reusable: false,
            factored_h: f64::NAN,
            first: true,
            have_cont: false,
            last_rejected: false,
            faccon: 1.0,
            theta: 0.0,
            h_acc: 0.0,
            err_acc: 0.0,
            fnewt: 0.0,
            failure: None,
        }
    }

    /// A step rejected because Newton failed. As in Hairer's code, the retry keeps the
    /// Jacobian only if it was computed at this point (a stale one is recomputed), and
    /// there is no trial end state: `trial_state` then returns the current state, so the
    /// driver does not aim the retry at a kink the step never reached.
    fn newton_rejected(&mut self, why: &'static str, h_next: f64) -> Attempt {
        self.failure = Some(why);
        self.jac_reusable = self.jac_current;
        self.y_trial.copy_from_slice(&self.y);
        Attempt::Rejected { h_next }
    }

    fn rms(&self, v: &[f64]) -> f64 {
        let s: f64 = v
            .iter()
            .zip(&self.scal)
            .map(|(x, sc)| (x / sc).powi(2))
            .sum();
        (s / v.len() as f64).sqrt()
    }

    /// Solves the transformed Newton systems for the right-hand sides in z (as f values).
    fn solve_newton(&mut self, h: f64, stats: &mut Stats) {
        let n = self.y.len();
        let (gam, alph, beta) = eigen();
        let (fac1, alphn, betan) = (gam / h, alph / h, beta / h);
        for i in 0..n {
            let (a, b, c) = (self.z[0][i], self.z[1][i], self.z[2][i]);
            let s1 = TI11 * a + TI12 * b + TI13 * c;
            let s2 = TI21 * a + TI22 * b + TI23 * c;
            let s3 = TI31 * a + TI32 * b + TI33 * c;
            self.z[0][i] = s1 - self.w[0][i] * fac1;
            let r2 = s2 - self.w[1][i] * alphn + self.w[2][i] * betan;
            let r3 = s3 - self.w[2][i] * alphn - self.w[1][i] * betan;
            self.zc[i] = C64::new(r2, r3);
        }
        self.real.solve(&mut self.z[0]);
        self.complex.solve(&mut self.zc);
        for i in 0..n {
            self.z[1][i] = self.zc[i].re;
            self.z[2][i] = self.zc[i].im;
        }
        stats.linear_solves += 2;
    }
}

impl Stepper for Radau5 {
    fn method_name(&self) -> &'static str {
        "radau5"
    }

    fn prepare<P: OdeProblem + ?Sized>(&mut self, p: &P) -> Result<()> {
        let (n, structure) = (p.dim(), p.jacobian_structure());
        self.real = make_solver(self.settings.solver, structure, n)?;
        self.complex = make_solver(self.settings.solver, structure, n)?;
        Ok(())
    }

    fn begin<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        stats: &mut Stats,
    ) -> f64 {
        let n = y0.len();
        self.jac = DMatrix::zeros(n, n);
        self.e1 = DMatrix::zeros(n, n);
        self.e2 = DMatrix::from_element(n, n, C64::new(0.0, 0.0));
        for v in [
            &mut self.y_trial,
            &mut self.f0,
            &mut self.cont,
            &mut self.scal,
        ]
        .into_iter()
        .chain(self.z.iter_mut())
        .chain(self.w.iter_mut())
        .chain([&mut self.dense.y0, &mut self.dense.y1])
        .chain(self.dense.c.iter_mut())
        {
            v.clear();
            v.resize(n, 0.0);
        }
        self.zc = vec![C64::new(0.0, 0.0); n];
        self.y = y0.to_vec();
        self.t = t0;
        // RADAU5's mapping of the tolerances
        let s = &self.settings.step;
        let rtol = 0.1 * s.tol.rtol.powf(2.0 / 3.0);
        let quot = rtol / s.tol.rtol;
        self.tol = Tolerances {
            rtol,
            atol: match &s.tol.atol {
                Atol::Scalar(a) => Atol::Scalar(a * quot),
                Atol::PerState(v) => Atol::PerState(v.iter().map(|a| a * quot).collect()),
            },
        };
        self.fnewt = (10.0 * f64::EPSILON / rtol).max(0.03f64.min(rtol.sqrt()));
        self.jac_current = false;
        self.jac_reusable = false;
        self.factored_h = f64::NAN;
        self.first = true;
        self.have_cont = false;
        self.last_rejected = false;
        self.faccon = 1.0;
        self.theta = 0.0;
        self.failure = None;
        p.rhs(t0, &self.y, &mut self.f0);
        stats.rhs_evals += 1;
        match (s.fixed_step, s.h_init) {
            (Some(h), _) | (None, Some(h)) => h,
            _ => first_step(
                p,
                t0,
                &self.y,
                &self.f0,
                &s.tol,
                5.0,
                s.h_max,
                &mut self.work,
                &mut self.work2,
                stats,
            ),
        }
    }

    fn attempt<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        h: f64,
        t_new: f64,
        stats: &mut Stats,
    ) -> Attempt {
        let n = self.y.len();
        let t = self.t;
        let nit = self.max_newton;
        let safe = self.settings.step.safety;
        let fixed = self.settings.step.fixed_step.is_some();
        // Jacobian (kept while Newton converges fast), matrices (kept while h is unchanged)
        let mut new_jac = false;
        if !(self.jac_current || self.jac_reusable) {
            jacobian(
                p,
                t,
                &self.y,
                &self.f0,
                &mut self.jac,
                &mut self.work,
                &mut self.work2,
                stats,
            );
            self.jac_current = true;
            new_jac = true;
        }
        if new_jac || self.factored_h != h {
            let (gam, alph, beta) = eigen();
            let (fac1, zn) = (gam / h, C64::new(alph / h, beta / h));
            for j in 0..n {
                for i in 0..n {
                    let jv = self.jac[(i, j)];
                    self.e1[(i, j)] = -jv;
                    self.e2[(i, j)] = C64::new(-jv, 0.0);
                }
                self.e1[(j, j)] += fac1;
                self.e2[(j, j)] += zn;
            }
            stats.factorisations += 2;
            let ok1 = self.real.factor(&self.e1);
            let ok2 = self.complex.factor(&self.e2);
            self.factored_h = if ok1 && ok2 { h } else { f64::NAN };
            if !(ok1 && ok2) {
                return self.newton_rejected("singular Newton matrix", 0.5 * h);
            }
        }
        for i in 0..n {
            self.scal[i] = self.tol.atol.get(i) + self.tol.rtol * self.y[i].abs();
        }
        // starting values: extrapolate the last collocation polynomial, or zero
        if self.first || !self.have_cont {
            for k in 0..3 {
                self.z[k].fill(0.0);
                self.w[k].fill(0.0);
            }
        } else {
            let hold = self.dense.t1 - self.dense.t0;
            let c3q = h / hold;
            let (c1q, c2q) = (C1 * c3q, C2 * c3q);
            let [a1, a2, a3] = &self.dense.c;
            for i in 0..n {
                let z1 = c1q * (a1[i] + (c1q - C2M1) * (a2[i] + (c1q - C1M1) * a3[i]));
                let z2 = c2q * (a1[i] + (c2q - C2M1) * (a2[i] + (c2q - C1M1) * a3[i]));
                let z3 = c3q * (a1[i] + (c3q - C2M1) * (a2[i] + (c3q - C1M1) * a3[i]));
                self.z[0][i] = z1;
                self.z[1][i] = z2;
                self.z[2][i] = z3;
                self.w[0][i] = TI11 * z1 + TI12 * z2 + TI13 * z3;
                self.w[1][i] = TI21 * z1 + TI22 * z2 + TI23 * z3;
                self.w[2][i] = TI31 * z1 + TI32 * z2 + TI33 * z3;
            }
        }
        // simplified Newton
        self.faccon = self.faccon.max(f64::EPSILON).powf(0.8);
        self.theta = self.theta_reuse;
        let mut newt = 0;
        let (mut dynold, mut thqold) = (0.0f64, 0.0f64);
        loop {
            if newt >= nit {
                return self.newton_rejected("Newton iteration did not converge", 0.5 * h);
            }
            for (k, c) in [C1, C2, 1.0].iter().enumerate() {
                for i in 0..n {
                    self.cont[i] = self.y[i] + self.z[k][i];
                }
                let tc = if k == 2 { t_new } else { t + c * h };
                p.rhs(tc, &self.cont, &mut self.z[k]);
            }
            stats.rhs_evals += 3;
            if !self.z.iter().all(|z| z.iter().all(|v| v.is_finite())) {
                return self.newton_rejected("non-finite stage values", 0.5 * h);
            }
            self.solve_newton(h, stats);
            newt += 1;
            let dyno = {
                let s: f64 = (0..n)
                    .map(|i| {
                        (self.z[0][i] / self.scal[i]).powi(2)
                            + (self.z[1][i] / self.scal[i]).powi(2)
                            + (self.z[2][i] / self.scal[i]).powi(2)
                    })
                    .sum();
                (s / (3 * n) as f64).sqrt()
            };
            if newt > 1 && newt < nit {
                let thq = dyno / dynold;
                self.theta = if newt == 2 {
                    thq
                } else {
                    (thq * thqold).sqrt()
                };
                thqold = thq;
                if self.theta < 0.99 {
                    self.faccon = self.theta / (1.0 - self.theta);
                    let dyth =
                        self.faccon * dyno * self.theta.powi((nit - 1 - newt) as i32) / self.fnewt;
                    if dyth >= 1.0 && !fixed {
                        // converging too slowly for this step size: shrink it
                        let qnewt = dyth.clamp(1e-4, 20.0);
                        let hhfac = 0.8 * qnewt.powf(-1.0 / (4.0 + nit as f64 - 1.0 - newt as f64));
                        let why = "Newton iteration converging too slowly";
                        return self.newton_rejected(why, hhfac * h);
                    }
                } else {
                    return self.newton_rejected("Newton iteration diverged", 0.5 * h);
                }
            }
            dynold = dyno.max(f64::EPSILON);
            for i in 0..n {
                let (f1, f2, f3) = (
                    self.w[0][i] + self.z[0][i],
                    self.w[1][i] + self.z[1][i],
                    self.w[2][i] + self.z[2][i],
                );
                self.w[0][i] = f1;
                self.w[1][i] = f2;
                self.w[2][i] = f3;
                self.z[0][i] = T11 * f1 + T12 * f2 + T13 * f3;
                self.z[1][i] = T21 * f1 + T22 * f2 + T23 * f3;
                self.z[2][i] = T31 * f1 + f2;
            }
            if self.faccon * dyno <= self.fnewt {
                break;
            }
        }
        // error estimate
        let (hee1, hee2, hee3) = (DD1 / h, DD2 / h, DD3 / h);
        for i in 0..n {
            self.work2.resize(n, 0.0);
            self.work2[i] = hee1 * self.z[0][i] + hee2 * self.z[1][i] + hee3 * self.z[2][i];
            self.cont[i] = self.work2[i] + self.f0[i];
        }
        self.real.solve(&mut self.cont);
        stats.linear_solves += 1;
        let mut err = self.rms(&self.cont).max(1e-10);
        if err >= 1.0 && (self.first || self.last_rejected) {
            for i in 0..n {
                self.y_trial[i] = self.y[i] + self.cont[i];
            }
            self.work.resize(n, 0.0);
            p.rhs(t, &self.y_trial, &mut self.work);
            stats.rhs_evals += 1;
            for i in 0..n {
                self.cont[i] = self.work[i] + self.work2[i];
            }
            self.real.solve(&mut self.cont);
            stats.linear_solves += 1;
            err = self.rms(&self.cont).max(1e-10);
        }
        for i in 0..n {
            self.y_trial[i] = self.y[i] + self.z[2][i];
        }
        // step size: Hairer's controller with Gustafsson's prediction
        let cfac = safe * (1.0 + 2.0 * nit as f64);
        let fac = safe.min(cfac / (newt as f64 + 2.0 * nit as f64));
        let (facl, facr) = (5.0, 0.125);
        let mut quot = (err.powf(0.25) / fac).clamp(facr, facl);
        let mut h_new = h / quot;
        if fixed || err < 1.0 {
            if !self.first && !fixed {
                let facgus = ((self.h_acc / h) * (err * err / self.err_acc).powf(0.25) / safe)
                    .clamp(facr, facl);
                quot = quot.max(facgus);
                h_new = h / quot;
            }
            self.h_acc = h;
            self.err_acc = err.max(1e-2);
            self.first = false;
            // dense output from the stage values
            let d = &mut self.dense;
            d.t0 = t;
            d.t1 = t_new;
            d.y0.copy_from_slice(&self.y);
            for i in 0..n {
                let (z1, z2, z3) = (self.z[0][i], self.z[1][i], self.z[2][i]);
                let c1 = (z2 - z3) / C2M1;
                let ak = (z1 - z2) / C1MC2;
                let acont3 = (ak - z1 / C1) / C2;
                let c2 = (ak - c1) / C1M1;
                d.c[0][i] = c1;
                d.c[1][i] = c2;
                d.c[2][i] = c2 - acont3;
            }
            self.have_cont = true;
            std::mem::swap(&mut self.y, &mut self.y_trial);
            self.dense.y1.copy_from_slice(&self.y);
            self.t = t_new;
            p.rhs(t_new, &self.y, &mut self.f0);
            stats.rhs_evals += 1;
            if self.last_rejected {
                h_new = h_new.min(h);
            }
            self.last_rejected = false;
            self.failure = None;
            self.jac_current = false;
            self.jac_reusable = self.theta <= self.theta_reuse;
            if let Some(hf) = self.settings.step.fixed_step {
                return Attempt::Accepted { h_next: hf };
            }
            let qt = h_new / h;
            if self.jac_reusable && qt >= self.keep_h.0 && qt <= self.keep_h.1 {
                h_new = h;
            }
            Attempt::Accepted { h_next: h_new }
        } else {
            self.last_rejected = true;
            self.failure = Some("error test failed");
            // a rejected step keeps the Jacobian only if it was computed for this point
            self.jac_reusable = self.jac_current;
            let h_next = if self.first { 0.1 * h } else { h_new };
            Attempt::Rejected { h_next }
        }
    }

    fn dense(&self) -> &dyn DenseOutput {
        &self.dense
    }

    fn restart_at<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, y: &[f64], stats: &mut Stats) {
        self.y.copy_from_slice(y);
        self.t = t;
        p.rhs(t, &self.y, &mut self.f0);
        stats.rhs_evals += 1;
        self.have_cont = false;
        self.jac_current = false;
    }

    fn kink_crossed(&mut self) {
        self.jac_reusable = false;
        self.jac_current = false;
    }

    fn trial_state(&self) -> &[f64] {
        &self.y_trial
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }
}

impl Radau5 {
    /// Why the last step was rejected, if it was.
    pub fn last_failure(&self) -> Option<&'static str> {
        self.failure
    }
}

impl Integrator for Radau5 {
    fn name(&self) -> &'static str {
        "radau5"
    }

    fn integrate<P: OdeProblem + ?Sized, O: Observer + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        t_end: f64,
        observer: &mut O,
    ) -> Result<Outcome> {
        let params = self.settings.step.clone();
        let r = drive(self, p, t0, y0, t_end, &params, observer);
        match (r, self.failure) {
            (Err(e), Some(why)) => Err(e.with_detail(&format!("last rejection: {why}"))),
            (r, _) => r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::StepSettings;
    use crate::integrate::driver::Stepper;

    /// y' = −k y³: a step far beyond the solution's time scale defeats simplified Newton
    /// with the Jacobian of the start point.
    struct Cubic;
    impl OdeProblem for Cubic {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = -1e4 * y[0].powi(3);
            dy[1] = -y[1];
        }
    }

    #[test]
    fn a_newton_failure_leaves_no_stale_trial_state() {
        let mut r = Radau5::new(ImplicitSettings::new(StepSettings::new(Tolerances::new(
            1e-6, 1e-9,
        ))));
        let mut stats = Stats::default();
        let y0 = [1.0, 1.0];
        r.begin(&Cubic, 0.0, &y0, &mut stats);
        let a = r.attempt(&Cubic, 50.0, 50.0, &mut stats);
        assert!(matches!(a, Attempt::Rejected { .. }));
        let why = r.failure.expect("a reason");
        assert!(why.contains("Newton"), "{why}");
        // the Jacobian was computed at this point: the retry keeps it
        assert!(r.jac_reusable);
        assert_eq!(r.trial_state(), &y0);
    }
}

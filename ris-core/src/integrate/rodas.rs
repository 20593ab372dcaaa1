//! Rodas4: a stiffly accurate Rosenbrock method of order 4 with an embedded order-3 error
//! estimate and a stiffly accurate order-3 dense output (Hairer and Wanner, Solving ODEs
//! II, §VI.4; coefficients of Hairer's RODAS, method 1).
//!
//! Each step solves six linear systems with one matrix W = I/(γh) − J, J the exact
//! Jacobian at the step's start (the compiled models' generated one, or forward
//! differences):
//! $$W k_i = f\Big(t + c_i h,\ y + \sum_{j<i} a_{ij} k_j\Big) + d_i h\,\partial_t f + \sum_{j<i} \frac{C_{ij}}{h} k_j,
//! \qquad y_{n+1} = y + \sum_{j=1}^{5} a_{6j} k_j + k_6,$$
//! with k_6 the error estimate. No Newton iteration, so nothing to fail to converge.

use super::driver::{Attempt, Stepper, drive};
use super::implicit::{ImplicitSettings, first_step, jacobian};
use super::{DenseOutput, Integrator, Observer, OdeProblem, Outcome, Stats, error_norm};
use crate::error::Result;
use crate::linalg::{DenseLu, LinearSolver, make_solver};
use nalgebra::DMatrix;

const GAMMA: f64 = 0.25;
const A21: f64 = 1.544;
const A31: f64 = 0.9466785280815826;
const A32: f64 = 0.2557011698983284;
const A41: f64 = 3.314825187068521;
const A42: f64 = 2.896124015972201;
const A43: f64 = 0.9986419139977817;
const A51: f64 = 1.221224509226641;
const A52: f64 = 6.019134481288629;
const A53: f64 = 12.53708332932087;
const A54: f64 = -0.6878860361058950;
const C21: f64 = -5.6688;
const C31: f64 = -2.430093356833875;
const C32: f64 = -0.2063599157091915;
const C41: f64 = -0.1073529058151375;
const C42: f64 = -9.594562251023355;
const C43: f64 = -20.47028614809616;
const C51: f64 = 7.496443313967647;
const C52: f64 = -10.24680431464352;
const C53: f64 = -33.99990352819905;
const C54: f64 = 11.70890893206160;
const C61: f64 = 8.083246795921522;
const C62: f64 = -7.981132988064893;
const C63: f64 = -31.52159432874371;
const C64: f64 = 16.31930543123136;
const C65: f64 = -6.058818238834054;
const CC2: f64 = 0.386;
const CC3: f64 = 0.21;
const CC4: f64 = 0.63;
const D1: f64 = 0.25;
const D2: f64 = -0.1043;
const D3: f64 = 0.1035;
const D4: f64 = -0.03620000000000023;
const H21: f64 = 10.12623508344586;
const H22: f64 = -7.487995877610167;
const H23: f64 = -34.80091861555747;
const H24: f64 = -7.992771707568823;
const H25: f64 = 1.025137723295662;
const H31: f64 = -0.6762803392801253;
const H32: f64 = 6.087714651680015;
const H33: f64 = 16.43084320892478;
const H34: f64 = 24.76722511418386;
const H35: f64 = -6.594389125716872;

/// The Rodas4 integrator.
pub struct Rodas4 {
    /// The settings.
    pub settings: ImplicitSettings,
    /// the solver of W = I/(γh) − J (dense LU until [`Stepper::prepare`] chooses it from
    /// the problem's structure)
    solver: Box<dyn LinearSolver<f64>>,
    jac: DMatrix<f64>,
    w: DMatrix<f64>,
    y: Vec<f64>,
    y_new: Vec<f64>,
    f0: Vec<f64>,
    dfdt: Vec<f64>,
    k: [Vec<f64>; 6],
    u: Vec<f64>,
    du: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
    dense: Dense,
    t: f64,
    last_rejected: bool,
}

/// y(θ) = (1−θ) y₀ + θ (y₁ + (1−θ)(κ₁ + θ κ₂)).
#[derive(Clone, Debug, Default)]
struct Dense {
    t0: f64,
    t1: f64,
    y0: Vec<f64>,
    y1: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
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
        let th = (t - self.t0) / (self.t1 - self.t0);
        let th1 = 1.0 - th;
        for i in 0..out.len() {
            out[i] = th1 * self.y0[i] + th * (self.y1[i] + th1 * (self.k1[i] + th * self.k2[i]));
        }
    }
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
        let h = self.t1 - self.t0;
        let th = (t - self.t0) / h;
        let th1 = 1.0 - th;
        for i in 0..out.len() {
            let inner = self.k1[i] + th * self.k2[i];
            let d = -self.y0[i] + self.y1[i] + th1 * inner + th * (-inner + th1 * self.k2[i]);
            out[i] = d / h;
        }
    }
}

impl Rodas4 {
    /// A Rodas4 integrator with these settings.
    pub fn new(settings: ImplicitSettings) -> Self {
        Self {
            settings,
            solver: Box::new(DenseLu::new()),
            jac: DMatrix::zeros(0, 0),
            w: DMatrix::zeros(0, 0),
            y: vec![],
            y_new: vec![],
            f0: vec![],
            dfdt: vec![],
            k: Default::default(),
            u: vec![],
            du: vec![],
            work: vec![],
            work2: vec![],
            dense: Dense::default(),
            t: 0.0,
            last_rejected: false,
        }
    }

    fn stage_rhs(&mut self, i: usize, coef_d: f64, c: &[f64], h: f64) {
        // du + d_i h ∂f/∂t + Σ C_ij/h k_j, solved with W
        let n = self.y.len();
        for r in 0..n {
            let mut v = self.du[r] + coef_d * h * self.dfdt[r];
            for (j, cj) in c.iter().enumerate() {
                v += cj / h * self.k[j][r];
            }
            self.k[i][r] = v;
        }
        self.solver.solve(&mut self.k[i]);
    }
}

impl Rodas4 {
    /// An estimate of the spectral radius of the last Jacobian (eight power iterations):
    /// h ρ(J) tells whether an explicit method would be limited by stability.
    pub fn spectral_radius(&mut self) -> f64 {
        let n = self.jac.nrows();
        if n == 0 {
            return 0.0;
        }
        let mut v: Vec<f64> = (0..n).map(|i| 1.0 + 0.1 * (i as f64).sin()).collect();
        let mut w = vec![0.0; n];
        let norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
        let mut nv = norm(&v);
        let mut growth = 0.0;
        for k in 0..8 {
            for i in 0..n {
                w[i] = (0..n).map(|j| self.jac[(i, j)] * v[j]).sum();
            }
            let nw = norm(&w);
            if nw == 0.0 || !nw.is_finite() {
                return if nw == 0.0 { 0.0 } else { f64::INFINITY };
            }
            if k >= 4 {
                growth += (nw / nv).ln();
            }
            for i in 0..n {
                v[i] = w[i] / nw;
            }
            nv = 1.0;
        }
        (growth / 4.0).exp()
    }
}

impl Stepper for Rodas4 {
    fn method_name(&self) -> &'static str {
        "rodas4"
    }

    fn prepare<P: OdeProblem + ?Sized>(&mut self, p: &P) -> Result<()> {
        self.solver = make_solver(self.settings.solver, p.jacobian_structure(), p.dim())?;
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
        self.w = DMatrix::zeros(n, n);
        for v in [
            &mut self.y_new,
            &mut self.f0,
            &mut self.dfdt,
            &mut self.u,
            &mut self.du,
        ]
        .into_iter()
        .chain(self.k.iter_mut())
        .chain([
            &mut self.dense.y0,
            &mut self.dense.y1,
            &mut self.dense.k1,
            &mut self.dense.k2,
        ]) {
            v.clear();
            v.resize(n, 0.0);
        }
        self.y = y0.to_vec();
        self.t = t0;
        self.last_rejected = false;
        p.rhs(t0, &self.y, &mut self.f0);
        stats.rhs_evals += 1;
        let s = &self.settings.step;
        match (s.fixed_step, s.h_init) {
            (Some(h), _) | (None, Some(h)) => h,
            _ => first_step(
                p,
                t0,
                &self.y,
                &self.f0,
                &s.tol,
                4.0,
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
        // Jacobian and ∂f/∂t (one-sided, inside the step: the input is smooth there)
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
        let dt = (f64::EPSILON.sqrt() * t.abs().max(1.0)).min(0.5 * h);
        p.rhs(t + dt, &self.y, &mut self.du);
        stats.rhs_evals += 1;
        for i in 0..n {
            self.dfdt[i] = (self.du[i] - self.f0[i]) / dt;
        }
        let inv = 1.0 / (GAMMA * h);
        for j in 0..n {
            for i in 0..n {
                self.w[(i, j)] = -self.jac[(i, j)];
            }
            self.w[(j, j)] += inv;
        }
        stats.factorisations += 1;
        if !self.solver.factor(&self.w) {
            return Attempt::Rejected { h_next: 0.5 * h };
        }
        let stage = |this: &mut Self, coef: [f64; 5]| {
            for r in 0..n {
                let mut v = this.y[r];
                for (j, a) in coef.iter().enumerate() {
                    if *a != 0.0 {
                        v += a * this.k[j][r];
                    }
                }
                this.u[r] = v;
            }
        };
        self.du.copy_from_slice(&self.f0);
        self.stage_rhs(0, D1, &[], h);
        stage(self, [A21, 0.0, 0.0, 0.0, 0.0]);
        p.rhs(t + CC2 * h, &self.u, &mut self.du);
        self.stage_rhs(1, D2, &[C21], h);
        stage(self, [A31, A32, 0.0, 0.0, 0.0]);
        p.rhs(t + CC3 * h, &self.u, &mut self.du);
        self.stage_rhs(2, D3, &[C31, C32], h);
        stage(self, [A41, A42, A43, 0.0, 0.0]);
        p.rhs(t + CC4 * h, &self.u, &mut self.du);
        self.stage_rhs(3, D4, &[C41, C42, C43], h);
        stage(self, [A51, A52, A53, A54, 0.0]);
        p.rhs(t_new, &self.u, &mut self.du);
        self.stage_rhs(4, 0.0, &[C51, C52, C53, C54], h);
        for r in 0..n {
            self.u[r] += self.k[4][r];
        }
        p.rhs(t_new, &self.u, &mut self.du);
        self.stage_rhs(5, 0.0, &[C61, C62, C63, C64, C65], h);
        for r in 0..n {
            self.y_new[r] = self.u[r] + self.k[5][r];
        }
        stats.rhs_evals += 5;
        stats.linear_solves += 6;
        let err = error_norm(&self.k[5], &self.y, &self.y_new, &self.settings.step.tol);
        let safety = self.settings.step.safety;
        if self.settings.step.fixed_step.is_some() || err <= 1.0 {
            let d = &mut self.dense;
            d.t0 = t;
            d.t1 = t_new;
            d.y0.copy_from_slice(&self.y);
            d.y1.copy_from_slice(&self.y_new);
            for r in 0..n {
                let k = [
                    self.k[0][r],
                    self.k[1][r],
                    self.k[2][r],
                    self.k[3][r],
                    self.k[4][r],
                ];
                d.k1[r] = H21 * k[0] + H22 * k[1] + H23 * k[2] + H24 * k[3] + H25 * k[4];
                d.k2[r] = H31 * k[0] + H32 * k[1] + H33 * k[2] + H34 * k[3] + H35 * k[4];
            }
            std::mem::swap(&mut self.y, &mut self.y_new);
            self.t = t_new;
            p.rhs(t_new, &self.y, &mut self.f0);
            stats.rhs_evals += 1;
            if let Some(hf) = self.settings.step.fixed_step {
                return Attempt::Accepted { h_next: hf };
            }
            let mut fac = (safety * err.max(1e-10).powf(-0.25)).clamp(0.2, 6.0);
            if self.last_rejected {
                fac = fac.min(1.0);
            }
            self.last_rejected = false;
            Attempt::Accepted { h_next: h * fac }
        } else {
            self.last_rejected = true;
            let fac = if err.is_finite() {
                (safety * err.powf(-0.25)).clamp(0.2, 1.0)
            } else {
                0.25
            };
            Attempt::Rejected { h_next: h * fac }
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
    }

    fn trial_state(&self) -> &[f64] {
        &self.y_new
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }
}

impl Integrator for Rodas4 {
    fn name(&self) -> &'static str {
        "rodas4"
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
        drive(self, p, t0, y0, t_end, &params, observer)
    }
}

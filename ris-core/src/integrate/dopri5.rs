//! Dormand–Prince 5(4) with PI step-size control and Hairer's fourth-order dense output:
//! the method behind MATLAB's `ode45`, which the paper used.
//!
//! The step-size controller follows Hairer, Nørsett and Wanner (Solving ODEs I, II.4 and
//! IV.2): $h_{new} = h \cdot \mathrm{clamp}(\text{safe}^{-1}\,err^{-\alpha}\,err_{old}^{\beta})$
//! with α = 0.2 − 0.75β, β = 0.04. Steps end exactly on the problem's breakpoints (the
//! sample times of a piecewise-linear record) and, with kinks on, on the bowl's kinks. The
//! right-hand side is continuous there, so the first-same-as-last stage stays valid and
//! costs no extra evaluation. Hairer's stiffness test (h|λ| from the last two stages)
//! runs on every step when [`Dopri5Settings::stiffness_detection`] is on (the automatic
//! method turns it on); [`Dopri5::stiffness`] reports it.

use super::driver::{Attempt, Stepper, drive};
use super::{
    Bernstein, DenseOutput, Integrator, Observer, OdeProblem, Outcome, Stats, StepSettings,
    error_norm_scaling,
};
use crate::error::Result;
use std::ops::Range;

/// Settings of [`Dopri5`], with documented defaults.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Dopri5Settings {
    /// What every method shares (default [`StepSettings::default`]; without `h_init`, the
    /// first step is Hairer's `hinit`).
    pub step: StepSettings,
    /// PI controller's β (default 0.04; 0 gives the classical I controller).
    pub beta: f64,
    /// Bounds on h_new/h (default 0.2, 10).
    pub factor_bounds: (f64, f64),
    /// Whether each accepted step measures [`Dopri5::stiffness`] (default off: it costs two
    /// passes over the state a step, and only a method switch reads it).
    pub stiffness_detection: bool,
}

impl Default for Dopri5Settings {
    fn default() -> Self {
        Self::new(StepSettings::default())
    }
}

impl Dopri5Settings {
    /// These common settings, with the default controller.
    pub fn new(step: StepSettings) -> Self {
        Self {
            step,
            beta: 0.04,
            factor_bounds: (0.2, 10.0),
            stiffness_detection: false,
        }
    }

    /// With this PI controller β.
    pub fn with_beta(mut self, beta: f64) -> Self {
        self.beta = beta;
        self
    }

    /// With these bounds on h_new/h.
    pub fn with_factor_bounds(mut self, factor_bounds: (f64, f64)) -> Self {
        self.factor_bounds = factor_bounds;
        self
    }

    /// With stiffness detection on or off.
    pub fn with_stiffness_detection(mut self, on: bool) -> Self {
        self.stiffness_detection = on;
        self
    }
}

/// The Dormand–Prince 5(4) integrator. Its work vectors are kept between runs.
#[derive(Clone, Debug, Default)]
pub struct Dopri5 {
    /// The settings.
    pub settings: Dopri5Settings,
    k: [Vec<f64>; 7],
    /// the stages of the last accepted step, from which the rest of its interpolant is
    /// built on demand ([`Stepper::complete_dense`]); attempts after it write `k`
    k_accepted: [Vec<f64>; 7],
    /// how many leading components each step's interpolant is built for (None: all)
    dense_limit: Option<usize>,
    y: Vec<f64>,
    y_new: Vec<f64>,
    y_stage: Vec<f64>,
    err: Vec<f64>,
    dense: Dense,
    t: f64,
    err_old: f64,
    err_last: f64,
    last_rejected: bool,
    stiff_h_lambda: f64,
}

// Butcher tableau (Dormand & Prince 1980).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// error coefficients b − b̂
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// dense output (Hairer's dopri5 contd5)
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The continuous extension of one step: y(t₀ + θh) = r₁ + θ(r₂ + (1−θ)(r₃ + θ(r₄ + (1−θ) r₅))).
#[derive(Clone, Debug, Default)]
struct Dense {
    t0: f64,
    t1: f64,
    h: f64,
    y0: Vec<f64>,
    y1: Vec<f64>,
    r: [Vec<f64>; 5],
    /// the leading components r holds for this step (the others are stale)
    built: usize,
}

impl Dense {
    /// Component `k` of the interpolant in Bernstein form ([`DenseOutput::bernstein`]).
    #[inline(always)]
    fn enclosure(&self, k: usize) -> Bernstein {
        // r₁ + s r₂ + s(1−s) r₃ + s²(1−s) r₄ + s²(1−s)² r₅, each term in the quartic
        // Bernstein basis: s = (0, ¼, ½, ¾, 1), s(1−s) = (0, ¼, ⅓, ¼, 0),
        // s²(1−s) = (0, 0, ⅙, ¼, 0), s²(1−s)² = (0, 0, ⅙, 0, 0)
        debug_assert!(k < self.built, "component {k} not built");
        let [r1, r2, r3, r4, r5] = &self.r;
        let (r1, r2, r3, r4, r5) = (r1[k], r2[k], r3[k], r4[k], r5[k]);
        let b = [
            r1,
            r1 + 0.25 * (r2 + r3),
            r1 + 0.5 * r2 + r3 / 3.0 + (r4 + r5) / 6.0,
            r1 + 0.75 * r2 + 0.25 * (r3 + r4),
            r1 + r2,
        ];
        let scale = r1.abs() + r2.abs() + r3.abs() + r4.abs() + r5.abs();
        Bernstein::new(b, 4, scale, [self.t0, self.t1])
    }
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
        self.interpolate_range(t, 0..out.len(), out);
    }
    fn interpolate_range(&self, t: f64, range: Range<usize>, out: &mut [f64]) {
        debug_assert!(
            range.end <= self.built,
            "component {} not built",
            range.end - 1
        );
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        // every row cut to the range: the loop runs without bounds checks, and vectorises
        let [r1, r2, r3, r4, r5] = &self.r;
        let (r1, r2, r3, r4, r5) = (
            &r1[range.clone()],
            &r2[range.clone()],
            &r3[range.clone()],
            &r4[range.clone()],
            &r5[range.clone()],
        );
        let out = &mut out[range];
        let n = out.len();
        let (r1, r2, r3, r4, r5) = (&r1[..n], &r2[..n], &r3[..n], &r4[..n], &r5[..n]);
        for i in 0..n {
            out[i] = r1[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        }
    }
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
        debug_assert!(
            out.len() <= self.built,
            "component {} not built",
            out.len() - 1
        );
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let n = out.len();
        let [_, r2, r3, r4, r5] = &self.r;
        let (r2, r3, r4, r5) = (&r2[..n], &r3[..n], &r4[..n], &r5[..n]);
        for i in 0..n {
            let p = r3[i] + th * (r4[i] + th1 * r5[i]);
            let dp = r4[i] + (1.0 - 2.0 * th) * r5[i];
            let q = r2[i] + th1 * p;
            let dq = -p + th1 * dp;
            out[i] = (q + th * dq) / self.h;
        }
    }
    fn bernstein(&self, k: usize) -> Option<Bernstein> {
        Some(self.enclosure(k))
    }
    fn bernstein_each(&self, ks: &[usize], out: &mut [Bernstein]) -> bool {
        debug_assert_eq!(ks.len(), out.len(), "one enclosure per component");
        for (k, b) in ks.iter().zip(out) {
            *b = self.enclosure(*k);
        }
        true
    }
    fn keep(&self, m: usize, into: &mut KeptStep) -> bool {
        let m = m.min(self.y0.len());
        debug_assert!(m <= self.built, "component {} not built", m - 1);
        let d = &mut into.dense;
        (d.t0, d.t1, d.h, d.built) = (self.t0, self.t1, self.h, m);
        let copy = |to: &mut Vec<f64>, from: &[f64]| {
            to.clear();
            to.extend_from_slice(&from[..m]);
        };
        copy(&mut d.y0, &self.y0);
        copy(&mut d.y1, &self.y1);
        for (to, from) in d.r.iter_mut().zip(&self.r) {
            copy(to, from);
        }
        true
    }
}

/// A copy of a Dormand–Prince step's interpolant (its leading components), kept after the
/// integrator has moved on ([`DenseOutput::keep`]); it interpolates exactly as the step
/// did.
#[derive(Clone, Debug, Default)]
pub struct KeptStep {
    dense: Dense,
}

impl DenseOutput for KeptStep {
    fn t_prev(&self) -> f64 {
        self.dense.t0
    }
    fn t(&self) -> f64 {
        self.dense.t1
    }
    fn y_prev(&self) -> &[f64] {
        &self.dense.y0
    }
    fn y(&self) -> &[f64] {
        &self.dense.y1
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        self.dense.interpolate(t, out);
    }
    fn interpolate_range(&self, t: f64, range: Range<usize>, out: &mut [f64]) {
        self.dense.interpolate_range(t, range, out);
    }
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
        self.dense.interpolate_derivative(t, out);
    }
    fn bernstein(&self, k: usize) -> Option<Bernstein> {
        self.dense.bernstein(k)
    }
    fn bernstein_each(&self, ks: &[usize], out: &mut [Bernstein]) -> bool {
        self.dense.bernstein_each(ks, out)
    }
    fn keep(&self, m: usize, into: &mut KeptStep) -> bool {
        self.dense.keep(m, into)
    }
}

impl Dopri5 {
    /// A Dormand–Prince integrator with these settings.
    pub fn new(settings: Dopri5Settings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Hairer's stiffness measure h|λ| of the last accepted step (above ≈ 3.3 the step is
    /// limited by stability, not accuracy); 0 unless
    /// [`Dopri5Settings::stiffness_detection`] is on.
    pub fn stiffness(&self) -> f64 {
        self.stiff_h_lambda
    }

    fn resize(&mut self, n: usize) {
        for v in self
            .k
            .iter_mut()
            .chain(self.k_accepted.iter_mut())
            .chain([
                &mut self.y,
                &mut self.y_new,
                &mut self.y_stage,
                &mut self.err,
            ])
            .chain(self.dense.r.iter_mut())
            .chain([&mut self.dense.y0, &mut self.dense.y1])
        {
            v.clear();
            v.resize(n, 0.0);
        }
        self.dense.built = 0;
    }

    /// Hairer's initial step guess from f(t0, y0) in `k[0]`.
    fn initial_step<P: OdeProblem + ?Sized>(&mut self, p: &P, t0: f64, stats: &mut Stats) -> f64 {
        let tol = &self.settings.step.tol;
        let n = self.y.len();
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..n {
            let sk = tol.atol.get(i) + tol.rtol * self.y[i].abs();
            dnf += (self.k[0][i] / sk).powi(2);
            dny += (self.y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(self.settings.step.h_max);
        for i in 0..n {
            self.y_stage[i] = self.y[i] + h * self.k[0][i];
        }
        p.rhs(t0 + h, &self.y_stage, &mut self.k[1]);
        stats.rhs_evals += 1;
        let mut der2 = 0.0;
        for i in 0..n {
            let sk = tol.atol.get(i) + tol.rtol * self.y[i].abs();
            der2 += ((self.k[1][i] - self.k[0][i]) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.settings.step.h_max)
    }

    /// The six stages after k[0] for a step h from (t, y); returns the error norm.
    fn stages<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, h: f64, t_new: f64) -> f64 {
        let n = self.y.len();
        let (y, ys) = (&self.y[..n], &mut self.y_stage[..n]);
        let [k0, k1, k2, k3, k4, k5, k6] = &mut self.k;
        // h·A21·k₁ is rounded as (h·A21)·k₁: the product with 1 keeps it so
        combine(ys, Some(y), 1.0, [h * A21], [k0]);
        p.rhs(t + C2 * h, ys, k1);
        combine(ys, Some(y), h, [A31, A32], [k0, k1]);
        p.rhs(t + C3 * h, ys, k2);
        combine(ys, Some(y), h, [A41, A42, A43], [k0, k1, k2]);
        p.rhs(t + C4 * h, ys, k3);
        combine(ys, Some(y), h, [A51, A52, A53, A54], [k0, k1, k2, k3]);
        p.rhs(t + C5 * h, ys, k4);
        let a6 = [A61, A62, A63, A64, A65];
        combine(ys, Some(y), h, a6, [k0, k1, k2, k3, k4]);
        p.rhs(t_new, ys, k5);
        let yn = &mut self.y_new[..n];
        combine(
            yn,
            Some(y),
            h,
            [A71, A73, A74, A75, A76],
            [k0, k2, k3, k4, k5],
        );
        p.rhs(t_new, yn, k6);
        let err = &mut self.err[..n];
        let e = [E1, E3, E4, E5, E6, E7];
        combine(err, None, h, e, [k0, k2, k3, k4, k5, k6]);
        error_norm_scaling(err, y, yn, &self.settings.step.tol)
    }

    /// Hairer's stiffness detection on the step h just computed: h|λ| ≈ h ‖k7 − k6‖ /
    /// ‖y_new − y_stage6‖.
    fn detect_stiffness(&mut self, h: f64) {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..self.y.len() {
            num += (self.k[6][i] - self.k[5][i]).powi(2);
            den += (self.y_new[i] - self.y_stage[i]).powi(2);
        }
        self.stiff_h_lambda = if den > 0.0 {
            h * (num / den).sqrt()
        } else {
            0.0
        };
    }

    /// Starts the interpolant of the step just accepted (its stages in `k_accepted`), built
    /// for the leading components the observer reads ([`Stepper::limit_dense`]).
    fn build_dense(&mut self, t: f64, t_new: f64, h: f64) {
        let n = self.y.len();
        let d = &mut self.dense;
        d.t0 = t;
        d.t1 = t_new;
        d.h = h;
        d.y0.copy_from_slice(&self.y);
        d.y1.copy_from_slice(&self.y_new);
        d.built = 0;
        let m = self.dense_limit.map_or(n, |m| m.min(n));
        Self::dense_rows(d, &self.k_accepted, m);
    }

    /// Builds the interpolant's coefficients from `d.built` up to component `m` from the
    /// step's stages `k`.
    fn dense_rows(d: &mut Dense, k: &[Vec<f64>; 7], m: usize) {
        let r = d.built..m;
        let [r0, r1, r2, r3, r4] = &mut d.r;
        let [k0, _, k2, k3, k4, k5, k6] = k;
        let ks = [k0, k2, k3, k4, k5, k6].map(|k| &k[r.clone()]);
        interpolant_rows(
            d.h,
            [&d.y0[r.clone()], &d.y1[r.clone()]],
            ks,
            &mut r0[r.clone()],
            &mut r1[r.clone()],
            &mut r2[r.clone()],
            &mut r3[r.clone()],
            &mut r4[r.clone()],
        );
        d.built = d.built.max(m);
    }
}

/// out = base + h·(a₁k₁ + a₂k₂ + …), the sum taken left to right (h·(…) alone without a
/// base), component by component. `out` is an argument of its own so that the compiler
/// knows it overlaps none of the others: the loop vectorises without run-time overlap
/// checks.
#[inline]
fn combine<const S: usize>(
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    a: [f64; S],
    k: [&[f64]; S],
) {
    let n = out.len();
    let k: [&[f64]; S] = std::array::from_fn(|j| &k[j][..n]);
    let sum = |i: usize| {
        let mut sum = a[0] * k[0][i];
        for j in 1..S {
            sum += a[j] * k[j][i];
        }
        sum
    };
    match base {
        Some(y) => {
            let y = &y[..n];
            for i in 0..n {
                out[i] = y[i] + h * sum(i);
            }
        }
        None => {
            for i in 0..n {
                out[i] = h * sum(i);
            }
        }
    }
}

/// One step's interpolant coefficients r₁..r₅ (Hairer's continuous extension of
/// Dormand–Prince) from its ends y, y₁ and stages k₁, k₃..k₇, component by component. The
/// rows are separate arguments so that the compiler knows they do not overlap: the loop
/// vectorises without run-time overlap checks.
#[allow(clippy::too_many_arguments)]
fn interpolant_rows(
    h: f64,
    [y, yn]: [&[f64]; 2],
    [k0, k2, k3, k4, k5, k6]: [&[f64]; 6],
    r0: &mut [f64],
    r1: &mut [f64],
    r2: &mut [f64],
    r3: &mut [f64],
    r4: &mut [f64],
) {
    let n = r0.len();
    let (y, yn, k0, k2, k3) = (&y[..n], &yn[..n], &k0[..n], &k2[..n], &k3[..n]);
    let (k4, k5, k6) = (&k4[..n], &k5[..n], &k6[..n]);
    let (r1, r2, r3, r4) = (&mut r1[..n], &mut r2[..n], &mut r3[..n], &mut r4[..n]);
    for i in 0..n {
        let dy = yn[i] - y[i];
        let bspl = h * k0[i] - dy;
        r0[i] = y[i];
        r1[i] = dy;
        r2[i] = bspl;
        r3[i] = dy - h * k6[i] - bspl;
        r4[i] = h * (D1 * k0[i] + D3 * k2[i] + D4 * k3[i] + D5 * k4[i] + D6 * k5[i] + D7 * k6[i]);
    }
}

impl Stepper for Dopri5 {
    fn method_name(&self) -> &'static str {
        "dopri5"
    }

    fn redo_at_kinks(&self) -> bool {
        true
    }

    fn kink_weights(&self, frac: f64) -> [f64; 2] {
        // (c_i, b_i) of the seven stages (the seventh, FSAL, has b_7 = 0)
        const STAGES: [(f64, f64); 7] = [
            (0.0, A71),
            (C2, 0.0),
            (C3, A73),
            (C4, A74),
            (C5, A75),
            (1.0, A76),
            (1.0, 0.0),
        ];
        let mut w = [0.5 * frac, 0.5 * (1.0 - frac)];
        for (c, b) in STAGES {
            if c <= frac {
                w[0] += b.abs();
            }
            if c >= frac {
                w[1] += b.abs();
            }
        }
        w
    }

    fn begin<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        stats: &mut Stats,
    ) -> f64 {
        self.resize(y0.len());
        self.y.copy_from_slice(y0);
        self.t = t0;
        self.err_old = 1e-4;
        self.last_rejected = false;
        self.stiff_h_lambda = 0.0;
        p.rhs(t0, &self.y, &mut self.k[0]);
        stats.rhs_evals += 1;
        match (self.settings.step.fixed_step, self.settings.step.h_init) {
            (Some(h), _) | (None, Some(h)) => h,
            (None, None) => self.initial_step(p, t0, stats),
        }
    }

    fn attempt<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        h: f64,
        t_new: f64,
        stats: &mut Stats,
    ) -> Attempt {
        let s = &self.settings;
        let (safety, beta, (fmin, fmax)) = (s.step.safety, s.beta, s.factor_bounds);
        let fixed = s.step.fixed_step;
        let err = self.stages(p, self.t, h, t_new);
        stats.rhs_evals += 6;
        let expo = 0.2 - 0.75 * beta;
        if fixed.is_some() || err <= 1.0 {
            if self.settings.stiffness_detection {
                self.detect_stiffness(h);
            }
            // the step's stages stay for its interpolant; the last is the next step's first
            std::mem::swap(&mut self.k, &mut self.k_accepted);
            self.k[0].copy_from_slice(&self.k_accepted[6]);
            self.build_dense(self.t, t_new, h);
            std::mem::swap(&mut self.y, &mut self.y_new);
            self.t = t_new;
            if let Some(hf) = fixed {
                return Attempt::Accepted { h_next: hf };
            }
            let fac11 = err.powf(expo);
            let fac = (fac11 / self.err_old.powf(beta) / safety).clamp(1.0 / fmax, 1.0 / fmin);
            let mut h_new = h / fac;
            if self.last_rejected {
                h_new = h_new.min(h);
            }
            self.err_old = err.max(1e-4);
            self.err_last = err;
            self.last_rejected = false;
            Attempt::Accepted { h_next: h_new }
        } else {
            self.last_rejected = true;
            let h_next = if err.is_finite() {
                h / (1.0 / fmin).min(err.powf(expo) / safety)
            } else {
                0.25 * h
            };
            Attempt::Rejected { h_next }
        }
    }

    fn dense(&self) -> &dyn DenseOutput {
        &self.dense
    }

    fn limit_dense(&mut self, m: usize) {
        self.dense_limit = Some(m);
    }

    fn complete_dense(&mut self) {
        let n = self.dense.y0.len();
        if self.dense.built < n {
            Self::dense_rows(&mut self.dense, &self.k_accepted, n);
        }
    }

    fn restart_at<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, y: &[f64], stats: &mut Stats) {
        self.y.copy_from_slice(y);
        self.t = t;
        p.rhs(t, &self.y, &mut self.k[0]);
        stats.rhs_evals += 1;
    }

    fn last_error(&self) -> f64 {
        self.err_last
    }

    fn trial_state(&self) -> &[f64] {
        // after an acceptance y_new holds the previous state (swapped); only rejections ask
        &self.y_new
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }
}

impl Integrator for Dopri5 {
    fn name(&self) -> &'static str {
        "dopri5"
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
#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{NoObserver, Tolerances};

    /// y'' = −y, y(0) = 0, y'(0) = 1: y = sin t.
    struct Harmonic;
    impl OdeProblem for Harmonic {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
    }

    /// y' = y cos t, y(0) = 1: y = exp(sin t) (nonautonomous).
    struct ExpSin;
    impl OdeProblem for ExpSin {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[0] * t.cos();
        }
    }

    fn fixed(h: f64) -> Dopri5 {
        Dopri5::new(Dopri5Settings::new(
            StepSettings::default().with_fixed_step(Some(h)),
        ))
    }

    fn observed_orders<P: OdeProblem>(
        p: &P,
        y0: &[f64],
        t_end: f64,
        exact: f64,
        hs: [f64; 3],
    ) -> [f64; 2] {
        let errs: Vec<f64> = hs
            .iter()
            .map(|h| {
                let out = fixed(*h)
                    .integrate(p, 0.0, y0, t_end, &mut NoObserver)
                    .unwrap();
                (out.y[0] - exact).abs()
            })
            .collect();
        [(errs[0] / errs[1]).log2(), (errs[1] / errs[2]).log2()]
    }

    #[test]
    fn convergence_order_is_five() {
        // the observed order tends to 5 as h shrinks
        let o = observed_orders(
            &Harmonic,
            &[0.0, 1.0],
            10.0,
            10.0f64.sin(),
            [0.1, 0.05, 0.025],
        );
        assert!(
            (o[1] - 5.0).abs() < 0.2 && (o[0] - 5.0).abs() < 0.4,
            "orders {o:?}"
        );
        let o = observed_orders(
            &ExpSin,
            &[1.0],
            10.0,
            10.0f64.sin().exp(),
            [0.1, 0.05, 0.025],
        );
        assert!(
            (o[1] - 5.0).abs() < 0.2 && (o[0] - 5.0).abs() < 0.4,
            "orders {o:?}"
        );
    }

    #[test]
    fn adaptive_meets_tolerance_and_error_scales_with_it() {
        let mut last = f64::INFINITY;
        for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
                rtol,
                rtol * 1e-3,
            ))));
            let out = d
                .integrate(&ExpSin, 0.0, &[1.0], 10.0, &mut NoObserver)
                .unwrap();
            let e = (out.y[0] - 10.0f64.sin().exp()).abs();
            assert!(e < 50.0 * rtol, "rtol {rtol}: {e}");
            assert!(e < last);
            last = e;
            assert_eq!(
                out.stats.rhs_evals,
                2 + 6 * (out.stats.steps + out.stats.rejected)
            );
        }
    }

    /// ẏ = a piecewise-linear function of t with kinks at k/7 (like a sampled record).
    struct Stepped(Vec<f64>);
    fn zigzag(k: usize) -> f64 {
        [0.0, 3.0, -1.0, 2.0][k % 4]
    }
    impl OdeProblem for Stepped {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, t: f64, _y: &[f64], dy: &mut [f64]) {
            let k = ((t * 7.0).floor() as usize).min(13);
            let w = t * 7.0 - k as f64;
            dy[0] = zigzag(k) + w * (zigzag(k + 1) - zigzag(k));
        }
        fn breakpoints(&self) -> &[f64] {
            &self.0
        }
    }

    struct Ends(Vec<f64>);
    impl Observer for Ends {
        fn step(&mut self, s: &dyn DenseOutput) -> std::ops::ControlFlow<()> {
            self.0.push(s.t());
            std::ops::ControlFlow::Continue(())
        }
    }

    #[test]
    fn steps_land_on_breakpoints() {
        let bps: Vec<f64> = (0..=14).map(|k| k as f64 / 7.0).collect();
        let mut ends = Ends(vec![]);
        let mut d = Dopri5::new(Dopri5Settings::default());
        let out = d
            .integrate(&Stepped(bps.clone()), 0.0, &[0.0], 2.0, &mut ends)
            .unwrap();
        for b in &bps[1..] {
            assert!(ends.0.iter().any(|t| t == b), "breakpoint {b} not hit");
        }
        // the integrand is linear between breakpoints, so the result is exact (trapezoids)
        let exact: f64 = (0..14)
            .map(|k| 0.5 * (zigzag(k) + zigzag(k + 1)) / 7.0)
            .sum();
        assert!((out.y[0] - exact).abs() < 1e-12, "{} vs {exact}", out.y[0]);
    }

    struct Check {
        max_err: f64,
    }
    impl Observer for Check {
        fn step(&mut self, s: &dyn DenseOutput) -> std::ops::ControlFlow<()> {
            let mut y = [0.0; 2];
            for k in 0..=10 {
                let t = s.t_prev() + (s.t() - s.t_prev()) * k as f64 / 10.0;
                s.interpolate(t, &mut y);
                self.max_err = self
                    .max_err
                    .max((y[0] - t.sin()).abs())
                    .max((y[1] - t.cos()).abs());
            }
            let mut y1 = [0.0; 2];
            s.interpolate(s.t(), &mut y1);
            assert!((y1[0] - s.y()[0]).abs() < 1e-14);
            std::ops::ControlFlow::Continue(())
        }
    }

    #[test]
    fn dense_output_is_accurate_between_steps() {
        let mut c = Check { max_err: 0.0 };
        let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
            1e-8, 1e-10,
        ))));
        d.integrate(&Harmonic, 0.0, &[0.0, 1.0], 20.0, &mut c)
            .unwrap();
        assert!(c.max_err < 1e-6, "{}", c.max_err);
    }

    struct Blowup;
    impl OdeProblem for Blowup {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[0] * y[0];
        }
        fn describe(&self, _t: f64, y: &[f64]) -> String {
            format!("y = {:.3e}", y[0])
        }
    }

    #[test]
    fn finite_time_blowup_is_a_clear_error() {
        let mut d = Dopri5::new(Dopri5Settings::default());
        let e = d
            .integrate(&Blowup, 0.0, &[1.0], 2.0, &mut NoObserver)
            .unwrap_err();
        let t = e.failure_time().unwrap();
        assert!((t - 1.0).abs() < 1e-2, "{e}");
        assert!(
            e.to_string().contains("dopri5") && e.to_string().contains("y = "),
            "{e}"
        );
    }

    /// Checks each step's Bernstein enclosure against the interpolant it encloses.
    struct EnclosureCheck {
        steps: usize,
    }
    impl Observer for EnclosureCheck {
        fn step(&mut self, s: &dyn DenseOutput) -> std::ops::ControlFlow<()> {
            let (mut y, mut dy) = ([0.0; 2], [0.0; 2]);
            for k in 0..2 {
                let b = s.bernstein(k).unwrap();
                assert_eq!(b.span(), [s.t_prev(), s.t()]);
                let (d, [lo, hi], [dlo, dhi]) = (b.derivative(), b.range(), b.derivative().range());
                for j in 0..=50 {
                    let sigma = j as f64 / 50.0;
                    let t = s.t_prev() + (s.t() - s.t_prev()) * sigma;
                    s.interpolate(t, &mut y);
                    s.interpolate_derivative(t, &mut dy);
                    assert!(
                        (b.eval(sigma) - y[k]).abs() <= 1e-14,
                        "{} {}",
                        b.eval(sigma),
                        y[k]
                    );
                    // the derivative's rounding grows as 1/h (the last step is short)
                    let scale: f64 = b.coeffs().iter().map(|c| c.abs()).sum();
                    assert!(
                        (d.eval(sigma) - dy[k]).abs() <= 1e-13 * scale / (s.t() - s.t_prev()),
                        "{} {}",
                        d.eval(sigma),
                        dy[k]
                    );
                    assert!(lo <= y[k] && y[k] <= hi && dlo <= dy[k] && dy[k] <= dhi);
                }
            }
            self.steps += 1;
            std::ops::ControlFlow::Continue(())
        }
    }

    #[test]
    fn the_bernstein_enclosure_is_the_interpolant_and_bounds_it() {
        let mut c = EnclosureCheck { steps: 0 };
        let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
            1e-4, 1e-8,
        ))));
        d.integrate(&Harmonic, 0.0, &[0.0, 1.0], 20.0, &mut c)
            .unwrap();
        assert!(c.steps > 10);
    }

    /// Two uncoupled oscillators, ω = 1 and 3: four components.
    struct TwoOscillators;
    impl OdeProblem for TwoOscillators {
        fn dim(&self) -> usize {
            4
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0];
            dy[2] = y[3];
            dy[3] = -9.0 * y[2];
        }
    }

    #[test]
    fn an_interpolant_completed_on_demand_is_the_one_built_whole() {
        let p = TwoOscillators;
        let y0 = [0.0, 1.0, 1.0, 0.0];
        let settings = Dopri5Settings::new(StepSettings::new(Tolerances::new(1e-6, 1e-9)));
        let (mut whole, mut part) = (Dopri5::new(settings.clone()), Dopri5::new(settings));
        part.limit_dense(2);
        let mut stats = Stats::default();
        whole.begin(&p, 0.0, &y0, &mut stats);
        part.begin(&p, 0.0, &y0, &mut stats);
        let h = 0.01;
        let mut t = 0.0;
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        for step in 0..20 {
            let accepted = |s: &mut Dopri5| match s.attempt(&p, h, t + h, &mut Stats::default()) {
                Attempt::Accepted { .. } => true,
                Attempt::Rejected { .. } => false,
            };
            assert!(accepted(&mut whole) && accepted(&mut part));
            t += h;
            // the leading components are built; a rejected attempt in between leaves the
            // step's stages for the rest
            part.dense().interpolate(t - 0.3 * h, &mut b[..2]);
            if step % 2 == 1 {
                let big = 1.0;
                assert!(matches!(
                    part.attempt(&p, big, t + big, &mut stats),
                    Attempt::Rejected { .. }
                ));
            }
            part.complete_dense();
            for frac in [0.0, 0.3, 0.7, 1.0] {
                let ti = t - frac * h;
                whole.dense().interpolate(ti, &mut a);
                part.dense().interpolate(ti, &mut b);
                assert_eq!(a, b, "step {step} at {ti}");
                whole.dense().interpolate_derivative(ti, &mut a);
                part.dense().interpolate_derivative(ti, &mut b);
                assert_eq!(a, b, "step {step} at {ti}: derivative");
            }
        }
    }

    #[test]
    fn enclosures_in_one_call_are_each_enclosure_and_hold_the_interpolant() {
        let p = TwoOscillators;
        let settings = Dopri5Settings::new(StepSettings::new(Tolerances::new(1e-6, 1e-9)));
        let mut s = Dopri5::new(settings);
        let mut stats = Stats::default();
        s.begin(&p, 0.0, &[0.3, 1.0, 1.0, -0.2], &mut stats);
        let empty = Bernstein::new([0.0; 5], 0, 0.0, [0.0; 2]);
        let mut t = 0.0;
        for _ in 0..10 {
            let h = 0.05;
            assert!(matches!(
                s.attempt(&p, h, t + h, &mut stats),
                Attempt::Accepted { .. }
            ));
            t += h;
            let d = s.dense();
            let ks = [3, 0, 2, 1];
            let mut each = [empty; 4];
            assert!(d.bernstein_each(&ks, &mut each));
            let mut x = [0.0; 4];
            for (k, e) in ks.iter().zip(&each) {
                assert_eq!(Some(*e), d.bernstein(*k), "component {k}");
                let [lo, hi] = e.range();
                for frac in [0.0, 0.1, 0.5, 0.93, 1.0] {
                    d.interpolate(t - h + frac * h, &mut x);
                    assert!(lo <= x[*k] && x[*k] <= hi, "component {k} at {frac}");
                }
            }
        }
    }

    #[test]
    fn stage_sums_are_the_formulas_written_out_to_the_bit() {
        let v =
            |s: f64| -> Vec<f64> { (0..11).map(|i| (1.7 * i as f64 + s).sin() * 3.1).collect() };
        let (y, k0, k1, k2, k3, k4, k5) = (v(0.1), v(0.2), v(0.3), v(0.4), v(0.5), v(0.6), v(0.7));
        let h = 0.013_7;
        let mut out = vec![0.0; 11];
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let written = |f: &dyn Fn(usize) -> f64| bits(&(0..11).map(f).collect::<Vec<_>>());
        combine(&mut out, Some(&y), 1.0, [h * A21], [&k0]);
        assert_eq!(bits(&out), written(&|i| y[i] + h * A21 * k0[i]));
        combine(&mut out, Some(&y), h, [A41, A42, A43], [&k0, &k1, &k2]);
        assert_eq!(
            bits(&out),
            written(&|i| y[i] + h * (A41 * k0[i] + A42 * k1[i] + A43 * k2[i]))
        );
        let ks = [&k0, &k1, &k2, &k3, &k4, &k5];
        combine(
            &mut out,
            None,
            h,
            [E1, E3, E4, E5, E6, E7],
            ks.map(|k| k.as_slice()),
        );
        assert_eq!(
            bits(&out),
            written(&|i| h
                * (E1 * k0[i] + E3 * k1[i] + E4 * k2[i] + E5 * k3[i] + E6 * k4[i] + E7 * k5[i]))
        );
    }
}

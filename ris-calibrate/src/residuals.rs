//! Model responses at a record's sample times, with their parameter sensitivities.
//!
//! Forward sensitivities integrate S = ∂x/∂p with the state: Ṡ = (∂f/∂x) S + (∂f/∂θ) C,
//! where ∂f/∂x and ∂f/∂θ are the compiled model's generated Jacobians (θ the model's
//! parameters R, s, r_o, lip stiffness, c_i) and C = ∂θ/∂p the fit's chain rule. The
//! channels' sensitivities follow: rows of S for u_x, u_y, θ, and the derivative of the
//! interpolant (Ṡ) for the accelerations. Finite differences of whole runs are the
//! fallback (models without Jacobians) and the cross-check.

use crate::error::{Error, Result};
use crate::params::{Param, apply, chain};
use crate::record::{Channel, FreeResponseRecord, GRAVITY};
use nalgebra::DMatrix;
use ris_core::integrate::{
    DenseOutput, Dopri5, Dopri5Settings, Integrator, Observer, OdeProblem, StepSettings, Tolerances,
};
use ris_core::model::{AnyModel, ModelChoice, kink_functions};
use ris_core::record::{Excitation, GroundMotion, Interpolated, Interpolation, Record};
use ris_core::{Model, System};
use std::cell::RefCell;
use std::ops::ControlFlow;

/// The input interpolation calibration uses unless a record or the caller says otherwise:
/// the natural cubic spline, which keeps a smooth table motion's velocity change as
/// exactly as straight lines do and follows its velocity far better in between.
pub const DEFAULT_INTERPOLATION: Interpolation = Interpolation::Spline;

/// Channel samples of one run (and, with sensitivities, one matrix per channel).
#[derive(Clone, Debug)]
pub struct Response {
    /// Per channel present in the record: the model's samples.
    pub values: Vec<(Channel, Vec<f64>)>,
    /// Per channel: rows = samples, columns = fitted parameters.
    pub sensitivities: Option<Vec<DMatrix<f64>>>,
}

/// The state and its sensitivities as one ODE problem.
struct Sensitive<'a, M: Model, G: GroundMotion> {
    model: &'a M,
    ground: &'a G,
    chain: &'a DMatrix<f64>,
    n: usize,
    p: usize,
    scratch: RefCell<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)>,
}

impl<M: Model, G: GroundMotion> OdeProblem for Sensitive<'_, M, G> {
    fn dim(&self) -> usize {
        self.n * (1 + self.p)
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.n;
        let ag = self.ground.accel(t);
        let x = &y[..n];
        self.model.rhs(x, ag, &mut dy[..n]);
        let mut guard = self.scratch.borrow_mut();
        let (jx, jp, jpc) = &mut *guard;
        self.model.jacobian(x, ag, jx);
        self.model.param_jacobian(x, ag, jp);
        jp.mul_to(self.chain, jpc);
        for k in 0..self.p {
            let s = &y[n * (1 + k)..n * (2 + k)];
            let out = &mut dy[n * (1 + k)..n * (2 + k)];
            for i in 0..n {
                let mut v = jpc[(i, k)];
                for j in 0..n {
                    v += jx[(i, j)] * s[j];
                }
                out[i] = v;
            }
        }
    }
    fn breakpoints(&self) -> &[f64] {
        self.ground.breakpoints()
    }
    fn n_kinks(&self) -> usize {
        4 * self.model.geometry().bearings
    }
    fn kinks(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        kink_functions(self.model.geometry(), &y[..self.n], g);
    }
    fn describe(&self, _t: f64, y: &[f64]) -> String {
        ris_core::model::describe_state(self.model.geometry(), &y[..self.n])
    }
}

/// Integrates and fills in the derivatives at the samples at or before `t0`, which the
/// integrator never steps over (there the state is `y0` and its derivative f(t0, y0)).
fn run<P: OdeProblem>(
    d: &mut Dopri5,
    prob: &P,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    sampler: &mut Sampler<'_>,
) -> Result<()> {
    d.integrate(prob, t0, y0, t_end, sampler)?;
    let mut dy0 = vec![0.0; y0.len()];
    prob.rhs(t0, y0, &mut dy0);
    for (t, dy) in sampler.times.iter().zip(&mut sampler.dy) {
        if *t > t0 {
            break;
        }
        dy.copy_from_slice(&dy0[..sampler.m]);
    }
    Ok(())
}

/// Samples the first `m` components of the (augmented) state and their derivatives at the
/// record's times.
pub(crate) struct Sampler<'a> {
    times: &'a [f64],
    next: usize,
    pub(crate) y: Vec<Vec<f64>>,
    pub(crate) dy: Vec<Vec<f64>>,
    m: usize,
}

impl<'a> Sampler<'a> {
    /// A sampler of `m` components at `times` (increasing).
    pub(crate) fn new(times: &'a [f64], m: usize) -> Self {
        Self {
            times,
            next: 0,
            y: Vec::with_capacity(times.len()),
            dy: Vec::with_capacity(times.len()),
            m,
        }
    }
}

impl Observer for Sampler<'_> {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        while self.next < self.times.len() && self.times[self.next] <= t0 {
            self.y.push(y0[..self.m].to_vec());
            self.dy.push(vec![0.0; self.m]);
            self.next += 1;
        }
    }
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        while self.next < self.times.len() && self.times[self.next] <= s.t() {
            let t = self.times[self.next];
            let mut y = vec![0.0; self.m];
            let mut dy = vec![0.0; self.m];
            s.interpolate(t, &mut y);
            s.interpolate_derivative(t, &mut dy);
            self.y.push(y);
            self.dy.push(dy);
            self.next += 1;
        }
        ControlFlow::Continue(())
    }
}

struct Simulate<'a> {
    rec: &'a FreeResponseRecord,
    input: &'a Interpolated,
    window: (usize, usize),
    chain: Option<&'a DMatrix<f64>>,
    p: usize,
    tol: &'a Tolerances,
}

impl Simulate<'_> {
    /// Integrates the record's window on `model`, with the sensitivities when asked.
    fn on<M: Model>(self, model: &M) -> Result<Response> {
        let n = model.n_states();
        let ground = Excitation::new(self.input, 1.0, 0.0);
        let times = &self.rec.time[self.window.0..self.window.1];
        let Some(&t_end) = times.last() else {
            return Err(Error::invalid("window", "the window holds no samples"));
        };
        // the array is at rest on the bowls' centres at the record's first sample
        let t0 = self.rec.time[0];
        let settings = Dopri5Settings::new(StepSettings::new(self.tol.clone()));
        let p = if self.chain.is_some() { self.p } else { 0 };
        let m = n * (1 + p);
        let mut sampler = Sampler::new(times, m);
        let mut d = Dopri5::new(settings);
        match self.chain {
            Some(c) => {
                let names = model.param_names();
                if names.is_empty() {
                    return Err(Error::invalid(
                        "jacobian",
                        format!(
                            "the {} model has no parameter Jacobian; use finite differences",
                            model.name()
                        ),
                    ));
                }
                let prob = Sensitive {
                    model,
                    ground: &ground,
                    chain: c,
                    n,
                    p,
                    scratch: RefCell::new((
                        DMatrix::zeros(n, n),
                        DMatrix::zeros(n, names.len()),
                        DMatrix::zeros(n, p),
                    )),
                };
                run(&mut d, &prob, t0, &vec![0.0; m], t_end, &mut sampler)?;
            }
            None => {
                let prob = ris_core::model::Forced::new(model, &ground);
                run(&mut d, &prob, t0, &vec![0.0; n], t_end, &mut sampler)?;
            }
        }
        let idx = |c: Channel| match c {
            Channel::Ux => 0,
            Channel::Uy => 1,
            Channel::Theta => 2,
            Channel::AxG => 3,
            Channel::AyG => 4,
        };
        let mut values = Vec::new();
        let mut sens = Vec::new();
        for (c, _) in &self.rec.channels {
            let k = idx(*c);
            let accel = k >= 3;
            // total acceleration at the centroid O: ü_g + ü (s = 0 in Eq. 17)
            let v: Vec<f64> = (0..times.len())
                .map(|i| {
                    if accel {
                        (ground.accel(times[i])[k - 3] + sampler.dy[i][k]) / GRAVITY
                    } else {
                        sampler.y[i][k]
                    }
                })
                .collect();
            values.push((*c, v));
            if p > 0 {
                let mut s = DMatrix::zeros(times.len(), p);
                for i in 0..times.len() {
                    for j in 0..p {
                        s[(i, j)] = if accel {
                            sampler.dy[i][n * (1 + j) + k] / GRAVITY
                        } else {
                            sampler.y[i][n * (1 + j) + k]
                        };
                    }
                }
                sens.push(s);
            }
        }
        Ok(Response {
            values,
            sensitivities: (p > 0).then_some(sens),
        })
    }
}

/// The model's channels for `rec` with the parameters at `values` over the sample window,
/// with sensitivities if `with_sens`; the input interpolated as the record declares (else
/// [`DEFAULT_INTERPOLATION`]).
pub fn respond(
    base: &System,
    rec: &FreeResponseRecord,
    params: &[Param],
    values: &[f64],
    window: (usize, usize),
    with_sens: bool,
    tol: &Tolerances,
) -> Result<Response> {
    let interpolation = rec.input_interpolation.unwrap_or(DEFAULT_INTERPOLATION);
    let input = Interpolated::new(rec.input.clone(), interpolation);
    respond_input(base, rec, &input, params, values, window, with_sens, tol)
}

/// [`respond`] driven by `input` (the record's input, interpolated once for many runs).
pub(crate) fn respond_input(
    base: &System,
    rec: &FreeResponseRecord,
    input: &Interpolated,
    params: &[Param],
    values: &[f64],
    window: (usize, usize),
    with_sens: bool,
    tol: &Tolerances,
) -> Result<Response> {
    let sys = apply(base, params, values)?;
    let c = if with_sens {
        Some(chain(&sys, params)?)
    } else {
        None
    };
    let choice = if with_sens {
        if !ris_core::model::compiled_cabinets().contains(&sys.cabinets) {
            return Err(Error::invalid(
                "jacobian",
                format!(
                    "sensitivities need the parameter Jacobian of an unrolled compiled model, which this ris-core has for N = {:?} only (this record has N = {}); use finite differences",
                    ris_core::model::compiled_cabinets(),
                    sys.cabinets
                ),
            ));
        }
        ModelChoice::Compiled
    } else {
        ModelChoice::Auto
    };
    let model = AnyModel::with_choice(&sys, choice)?;
    Simulate {
        rec,
        input,
        window,
        chain: c.as_ref(),
        p: params.len(),
        tol,
    }
    .on(&model)
}

/// The record's ground motion for the model (a helper for synthesis).
pub fn input_of(rec: &FreeResponseRecord) -> &Record {
    &rec.input
}

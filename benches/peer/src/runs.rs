//! One run of each side through the same floor record: ris's own `simulate` (compiled
//! model, dopri5, kinks, dense peaks) and the peer (hand-written rhs, diffsol's Tsit45
//! stopping at every record sample, peaks on a 1 ms grid of its dense output).

use crate::peer::PeerModel;
use anyhow::{Context, Result, bail};
use diffsol::{
    NalgebraMat, NalgebraVec, OdeBuilder, OdeEquations, OdeSolverMethod, OdeSolverStopReason,
    Vector,
};
use ris_core::integrate::{NoObserver, Tolerances};
use ris_core::record::{Excitation, Record};
use ris_core::{AnyModel, SimOptions, System, simulate};
use std::cell::Cell;
use std::path::Path;
use std::time::Instant;

/// The absolute tolerance of both sides (ris's default).
pub const ATOL: f64 = 1e-9;

/// The spacing of the peer's peak samples (s), as ris's default peak interval.
pub const PEAK_INTERVAL: f64 = 1e-3;

/// The benchmark's system: `System::with_cabinets(n)` with e_y = 0.12 m.
pub fn system(n: usize) -> System {
    let mut sys = System::with_cabinets(n);
    sys.ey_m = 0.12;
    sys
}

/// The floor record, as ris reads it, and the peer's own linear interpolation of it.
#[derive(Clone, Debug)]
pub struct Floor {
    /// The record as ris reads it (m/s²).
    pub record: Record,
    times: Vec<f64>,
    accel: Vec<[f64; 2]>,
    inv_dt: f64,
}

impl Floor {
    /// Reads a record CSV (as `ris synth floor` writes it); it must be uniformly sampled.
    pub fn from_file(path: &Path) -> Result<Self> {
        let record =
            Record::from_file(path).with_context(|| format!("reading {}", path.display()))?;
        Self::from_record(record)
    }

    /// The floor of a record; it must be uniformly sampled.
    pub fn from_record(record: Record) -> Result<Self> {
        let Some(dt) = record.uniform_dt() else {
            bail!("{}: the record is not uniformly sampled", record.name);
        };
        Ok(Self {
            times: record.time.clone(),
            accel: record.accel.clone(),
            inv_dt: 1.0 / dt,
            record,
        })
    }

    /// The sample times (from t = 0 or later): each after t = 0 is a stop of the peer (the
    /// input has a kink there).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The record's end (s).
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// ü_g(t), linear between samples, zero outside the record (m/s²).
    #[inline]
    pub fn accel(&self, t: f64) -> [f64; 2] {
        let last = self.times.len() - 1;
        if !(t >= self.times[0] && t <= self.times[last]) {
            return [0.0, 0.0];
        }
        let mut k = (((t - self.times[0]) * self.inv_dt) as usize).min(last - 1);
        if t < self.times[k] && k > 0 {
            k -= 1;
        }
        let w = (t - self.times[k]) / (self.times[k + 1] - self.times[k]);
        let (a, b) = (self.accel[k], self.accel[k + 1]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }
}

/// What one run gives: the peaks, the work and the wall time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// d_max = max |p_i| (m).
    pub d_max: f64,
    /// θ_max = max |θ| (rad).
    pub theta_max: f64,
    /// a_max = max |a_j| (m/s²).
    pub a_max: f64,
    /// Right-hand-side evaluations.
    pub rhs: usize,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Kinks located (ris only).
    pub kinks: usize,
    /// Wall time of the whole run (s).
    pub wall_s: f64,
}

impl Outcome {
    /// max(|d_max − d_ref|/d_ref, |θ_max − θ_ref|/θ_ref).
    pub fn error(&self, reference: &Outcome) -> f64 {
        let d = (self.d_max - reference.d_max).abs() / reference.d_max;
        let t = (self.theta_max - reference.theta_max).abs() / reference.theta_max;
        d.max(t)
    }
}

/// `kink_redo_error` for ris's runs other than the reference (`--kink-redo-error`; unset:
/// ris's default).
pub static KINK_REDO_ERROR: std::sync::OnceLock<f64> = std::sync::OnceLock::new();

/// `kink_error` for ris's runs other than the reference (`--kink-error`; unset: ris's
/// default). The reference locates every kink (0).
pub static KINK_ERROR: std::sync::OnceLock<f64> = std::sync::OnceLock::new();

/// One ris run at `rtol` (and `atol`): `simulate` with its defaults otherwise.
pub fn run_ris(model: &AnyModel, floor: &Floor, rtol: f64, atol: f64) -> Result<Outcome> {
    run_ris_kinks(model, floor, (rtol, atol), true)
}

/// [`run_ris`] with kink location on or off.
pub fn run_ris_kinks(
    model: &AnyModel,
    floor: &Floor,
    (rtol, atol): (f64, f64),
    kinks: bool,
) -> Result<Outcome> {
    let start = Instant::now();
    let ground = Excitation::new(&floor.record, 1.0, 0.0);
    let mut opts = SimOptions::new(floor.duration());
    opts.step.tol = Tolerances::new(rtol, atol);
    opts.step.kinks = kinks;
    if let Some(e) = KINK_REDO_ERROR.get()
        && rtol > crate::bench::REFERENCE_TOL.0
    {
        opts.step.kink_redo_error = *e;
    }
    if rtol > crate::bench::REFERENCE_TOL.0 {
        if let Some(k) = KINK_ERROR.get() {
            opts.step.kink_error = *k;
        }
    } else {
        opts.step.kink_error = 0.0;
    }
    let r = simulate(model, &ground, &opts, &mut NoObserver)?;
    let wall_s = start.elapsed().as_secs_f64();
    Ok(Outcome {
        d_max: r.peaks.d_max_m,
        theta_max: r.peaks.theta_max_rad,
        a_max: r.peaks.a_max_m_per_s2,
        rhs: r.stats.rhs_evals,
        steps: r.stats.steps,
        rejected: r.stats.rejected,
        kinks: r.stats.kink_events,
        wall_s,
    })
}

/// The peaks the peer reads off its solution.
struct PeerPeaks<'m> {
    model: &'m PeerModel,
    floor: &'m Floor,
    d_max: f64,
    theta_max: f64,
    a_max: f64,
}

impl PeerPeaks<'_> {
    /// Takes the peaks at the state `x` with derivative `dx` at time `t`.
    fn sample(&mut self, t: f64, x: &[f64], dx: &[f64]) {
        let m = self.model;
        self.d_max = self.d_max.max(m.max_bearing_displacement(x));
        self.theta_max = self.theta_max.max(x[2].abs());
        let a = m.max_cabinet_acceleration(x, dx, self.floor.accel(t));
        self.a_max = self.a_max.max(a);
    }
}

/// The peer's sampling grid and its interpolation buffers.
struct Grid {
    interval: f64,
    next: usize,
    y: NalgebraVec<f64>,
    dy: NalgebraVec<f64>,
}

impl Grid {
    fn new(interval: f64, n: usize) -> Self {
        Self {
            interval,
            next: 1,
            y: NalgebraVec::zeros(n, Default::default()),
            dy: NalgebraVec::zeros(n, Default::default()),
        }
    }

    /// Samples the grid points inside the step just taken (interpolated), then its end.
    fn after_step<'a, Eqn, S>(&mut self, solver: &S, peaks: &mut PeerPeaks) -> Result<()>
    where
        Eqn: OdeEquations<V = NalgebraVec<f64>, T = f64> + 'a,
        S: OdeSolverMethod<'a, Eqn>,
    {
        let t = solver.state().t;
        while (self.next as f64) * self.interval < t {
            let tg = self.next as f64 * self.interval;
            solver.interpolate_inplace(tg, &mut self.y)?;
            solver.interpolate_dy_inplace(tg, &mut self.dy)?;
            peaks.sample(tg, self.y.batch_as_slice(0), self.dy.batch_as_slice(0));
            self.next += 1;
        }
        let s = solver.state();
        peaks.sample(t, s.y.batch_as_slice(0), s.dy.batch_as_slice(0));
        Ok(())
    }
}

/// One peer run at `rtol` (and `atol`): Tsit45 from rest, a stop at every record sample,
/// the peaks at every step end and on a [`PEAK_INTERVAL`] grid of the dense output.
pub fn run_peer(model: &PeerModel, floor: &Floor, rtol: f64, atol: f64) -> Result<Outcome> {
    run_peer_sampled(model, floor, (rtol, atol), PEAK_INTERVAL)
}

/// [`run_peer`] with the peaks sampled every `interval` seconds (and at every step end).
pub fn run_peer_sampled(
    model: &PeerModel,
    floor: &Floor,
    (rtol, atol): (f64, f64),
    interval: f64,
) -> Result<Outcome> {
    let start = Instant::now();
    let calls = Cell::new(0usize);
    let problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol([atol])
        .rhs(|x, _p, t, dx| {
            calls.set(calls.get() + 1);
            model.rhs(x, floor.accel(t), dx);
        })
        .init(|_p, _t, y| y.fill(0.0), model.n_states())
        .build()?;
    let mut solver = problem.tsit45()?;
    solver.config_mut().maximum_number_timesteps = usize::MAX;
    let mut peaks = PeerPeaks {
        model,
        floor,
        d_max: 0.0,
        theta_max: 0.0,
        a_max: 0.0,
    };
    let mut grid = Grid::new(interval, model.n_states());
    for &stop in floor.times().iter().filter(|t| **t > 0.0) {
        solver.set_stop_time(stop)?;
        loop {
            let reason = solver.step()?;
            grid.after_step(&solver, &mut peaks)?;
            if matches!(reason, OdeSolverStopReason::TstopReached) {
                break;
            }
        }
    }
    let stats = solver.get_statistics();
    Ok(Outcome {
        d_max: peaks.d_max,
        theta_max: peaks.theta_max,
        a_max: peaks.a_max,
        rhs: calls.get(),
        steps: stats.number_of_steps,
        rejected: stats.number_of_error_test_failures,
        kinks: 0,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ris_core::record::Signal;

    /// A 1 s record sampled at 200 Hz from `t0`.
    fn floor_from(t0: f64) -> Floor {
        let t: Vec<f64> = (0..=200).map(|k| t0 + k as f64 * 0.005).collect();
        let a: Vec<[f64; 2]> = t.iter().map(|t| [(7.0 * t).sin(), 0.0]).collect();
        Floor::from_record(Record::new("test", t, a, false).unwrap()).unwrap()
    }

    fn floor() -> Floor {
        floor_from(0.0)
    }

    #[test]
    fn the_peer_interpolates_the_floor_as_ris_does() {
        for f in [floor(), floor_from(0.1)] {
            for k in 0..4000 {
                let t = k as f64 * 3.3e-4 - 0.01;
                let (a, b) = (f.accel(t), f.record.sample(t));
                assert!((a[0] - b[0]).abs() < 1e-14, "t = {t}: {a:?} {b:?}");
            }
        }
    }

    #[test]
    fn a_record_sampled_unevenly_is_refused() {
        let t = vec![0.0, 0.005, 0.011, 0.015];
        let rec = Record::new("uneven", t, vec![[0.0; 2]; 4], false).unwrap();
        assert!(Floor::from_record(rec).is_err());
    }

    #[test]
    fn peer_and_ris_agree_on_a_short_record() {
        let f = floor();
        let sys = system(2);
        let (peer, ris) = (PeerModel::new(&sys).unwrap(), AnyModel::new(&sys).unwrap());
        let reference = run_ris(&ris, &f, 1e-10, 1e-12).unwrap();
        let p = run_peer(&peer, &f, 1e-8, 1e-12).unwrap();
        assert!(p.error(&reference) < 1e-4, "{p:?} vs {reference:?}");
        assert!(p.steps >= 200 && p.rhs > 6 * p.steps / 2);
    }
}

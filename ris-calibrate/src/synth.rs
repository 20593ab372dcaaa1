//! Synthetic free-response records: the table pulse of Section 3.2 through a model with known
//! parameters, sampled like a test rig, with sensor noise.

use crate::error::{Error, Result};
use crate::record::{Channel, FreeResponseRecord, GRAVITY};
use crate::residuals::Sampler;
use ris_core::integrate::{Dopri5, Dopri5Settings, Integrator, StepSettings, Tolerances};
use ris_core::model::{AnyModel, Forced};
use ris_core::record::{Excitation, GroundMotion, Interpolation, Record, TablePulse};
use ris_core::{Model, System};
use serde::Serialize;

/// How a record is made.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SynthSpec {
    /// Sampling rate (Hz) (default 256).
    pub fs_hz: f64,
    /// Length (s) (default 20).
    pub duration_s: f64,
    /// Pulse direction (degrees; 90 = Y, as in the paper's test).
    pub angle_deg: f64,
    /// String-potentiometer noise on u_x, u_y (m, 1σ) (default 0.5 mm).
    pub noise_disp_m: f64,
    /// Noise on θ from the string potentiometers (rad, 1σ) (default 2e-4).
    pub noise_rot_rad: f64,
    /// Accelerometer noise on the acceleration channels (g, 1σ) (default 0.005 g).
    pub noise_acc_g: f64,
    /// Noise on the table input (g, 1σ) (default 0: the table motion as its controller
    /// logs it). Input noise drives the isolator near its resonance and biases a fit
    /// (errors in variables); it is an option for studying that.
    pub noise_input_g: f64,
    /// Drive the model with the closed-form pulse instead of the sampled table input
    /// (default false). A fit sees only the samples, interpolated linearly; at 256 Hz a
    /// 20 ms half-sine spans five samples, so the two inputs differ and the fit is biased.
    /// `false` makes the logged input the truth, as a test rig's controller log is.
    pub analytic_input: bool,
    /// The table's coasting velocity V (m/s) (default 0.75, the pulse of Section 3.2; a
    /// larger pulse drives the balls onto the lip).
    pub pulse_velocity_m_s: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SynthSpec {
    fn default() -> Self {
        Self {
            fs_hz: 256.0,
            duration_s: 20.0,
            angle_deg: 90.0,
            noise_disp_m: 5e-4,
            noise_rot_rad: 2e-4,
            noise_acc_g: 5e-3,
            noise_input_g: 0.0,
            analytic_input: false,
            pulse_velocity_m_s: 0.75,
            seed: 1,
        }
    }
}

struct Gauss(u64);
impl Gauss {
    fn next(&mut self) -> f64 {
        let mut u = || {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

struct Run<'a, G> {
    spec: &'a SynthSpec,
    times: &'a [f64],
    ground: G,
}

type Histories = (Vec<Vec<f64>>, Vec<Vec<f64>>);

impl<G: GroundMotion> Run<'_, G> {
    /// The platform's states and rates at the record's times, integrated on `m`.
    fn on<M: Model>(self, m: &M) -> Result<Histories> {
        let mut obs = Sampler::new(self.times, 6);
        let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
            1e-11, 1e-14,
        ))));
        d.integrate(
            &Forced::new(m, &self.ground),
            0.0,
            &vec![0.0; m.n_states()],
            self.spec.duration_s,
            &mut obs,
        )?;
        Ok((obs.y, obs.dy))
    }
}

/// The pulse's samples as the logger records them: each half-sine is scaled so that the
/// linear interpolant of its samples (the input a fit sees) reaches exactly V and stops
/// exactly. Raw samples of a 20 ms pulse at 256 Hz miss V by up to ~2% and would leave
/// the table drifting.
fn logged_pulse(p: &TablePulse, times: &[f64], mut a: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let b2 = p.start + p.pulse + p.coast;
    let windows = [(p.start, p.start + p.pulse), (b2, b2 + p.pulse)];
    let dt = if times.len() > 1 {
        times[1] - times[0]
    } else {
        0.0
    };
    for (lo, hi) in windows {
        let inside: Vec<usize> = (0..times.len())
            .filter(|&k| times[k] > lo && times[k] < hi)
            .collect();
        // the samples either side are zero, so the trapezoid area is dt·Σ|a|
        let area: f64 = inside.iter().map(|&k| a[k][0].hypot(a[k][1])).sum::<f64>() * dt;
        if area > 0.0 {
            let f = p.velocity / area;
            for &k in &inside {
                a[k] = [a[k][0] * f, a[k][1] * f];
            }
        }
    }
    a
}

/// A free-response record of `sys` under the table pulse, sampled at `spec.fs_hz` with
/// sensor noise on the channels (and on the input if `noise_input_g` > 0).
pub fn free_response(sys: &System, spec: &SynthSpec) -> Result<FreeResponseRecord> {
    // at least two samples inside each 20 ms half-sine, at most ~10⁸ samples
    if !(spec.fs_hz.is_finite() && spec.fs_hz >= 100.0) {
        return Err(Error::invalid(
            "fs_hz",
            format!(
                "sampling rate {} Hz: expected at least 100 Hz (the pulse's half-sines last 20 ms)",
                spec.fs_hz
            ),
        ));
    }
    if !(spec.duration_s > 0.0 && spec.duration_s * spec.fs_hz <= 1e8) {
        return Err(Error::invalid(
            "duration_s",
            format!(
                "{} s at {} Hz: expected a positive length of at most 1e8 samples",
                spec.duration_s, spec.fs_hz
            ),
        ));
    }
    let noises = [
        ("noise_disp_m", spec.noise_disp_m),
        ("noise_rot_rad", spec.noise_rot_rad),
        ("noise_acc_g", spec.noise_acc_g),
        ("noise_input_g", spec.noise_input_g),
    ];
    if let Some((flag, v)) = noises.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        return Err(Error::invalid(
            *flag,
            format!("noise level {v}: expected a finite σ ≥ 0"),
        ));
    }
    let n = (spec.duration_s * spec.fs_hz).round() as usize + 1;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / spec.fs_hz).collect();
    if !(spec.pulse_velocity_m_s.is_finite() && spec.pulse_velocity_m_s > 0.0) {
        return Err(Error::invalid(
            "pulse_velocity_m_s",
            format!("{}: expected a positive velocity", spec.pulse_velocity_m_s),
        ));
    }
    let d = TablePulse::default();
    let shape = TablePulse::new(d.start, spec.pulse_velocity_m_s, d.pulse, d.coast);
    let pulse = Excitation::new(shape.clone(), 1.0, spec.angle_deg);
    let raw: Vec<[f64; 2]> = times.iter().map(|t| pulse.accel(*t)).collect();
    let samples = if spec.analytic_input {
        raw
    } else {
        logged_pulse(&shape, &times, raw)
    };
    let logged = Record::new("table", times.clone(), samples, true)?;
    let sampled = Excitation::new(&logged, 1.0, 0.0);
    let ground: &dyn GroundMotion = if spec.analytic_input {
        &pulse
    } else {
        &sampled
    };
    let run = Run {
        spec,
        times: &times,
        ground,
    };
    let (y, dy) = run.on(&AnyModel::new(sys)?)?;
    let mut g = Gauss(spec.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x5DEE_CE66);
    let mut noisy = |v: f64, sd: f64| v + sd * g.next();
    let input: Vec<[f64; 2]> = times
        .iter()
        .map(|t| {
            let a = ground.accel(*t);
            [
                noisy(a[0], spec.noise_input_g * GRAVITY),
                noisy(a[1], spec.noise_input_g * GRAVITY),
            ]
        })
        .collect();
    let ux: Vec<f64> = y.iter().map(|s| noisy(s[0], spec.noise_disp_m)).collect();
    let uy: Vec<f64> = y.iter().map(|s| noisy(s[1], spec.noise_disp_m)).collect();
    let th: Vec<f64> = y.iter().map(|s| noisy(s[2], spec.noise_rot_rad)).collect();
    let ax: Vec<f64> = times
        .iter()
        .zip(&dy)
        .map(|(t, d)| noisy((ground.accel(*t)[0] + d[3]) / GRAVITY, spec.noise_acc_g))
        .collect();
    let ay: Vec<f64> = times
        .iter()
        .zip(&dy)
        .map(|(t, d)| noisy((ground.accel(*t)[1] + d[4]) / GRAVITY, spec.noise_acc_g))
        .collect();
    let rec = Record::new("synthetic", times.clone(), input, true)?;
    Ok(FreeResponseRecord {
        name: "synthetic".into(),
        time: times,
        input: rec,
        input_source: "measured table acceleration (agx, agy)".into(),
        channels: vec![
            (Channel::Ux, ux),
            (Channel::Uy, uy),
            (Channel::Theta, th),
            (Channel::AxG, ax),
            (Channel::AyG, ay),
        ],
        cabinets: Some(sys.cabinets),
        // a listed array's eccentricities are in its system file, not in one line
        ex_m: (!sys.has_cabinet_list()).then_some(sys.ex_m),
        ey_m: (!sys.has_cabinet_list()).then_some(sys.ey_m),
        // a logged input is the truth between its samples only as straight lines
        input_interpolation: (!spec.analytic_input).then_some(Interpolation::Linear),
    })
}

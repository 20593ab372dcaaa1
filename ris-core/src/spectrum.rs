//! Response spectra of ground motions: the peak response of a damped single-degree-of-
//! freedom oscillator ü + 2ζωu̇ + ω²u = −a(t), as pseudo-acceleration PSA = ω² max|u|.
//!
//! Exact for piecewise-linear input: over each sample interval the oscillator's state
//! advances by the exact propagator of the linear system with a linear forcing, computed
//! once per (ω, ζ, Δt) as the exponential of the augmented matrix
//! $$M = \begin{bmatrix} 0 & 1 & 0 & 0\\ -\omega^2 & -2\zeta\omega & -1 & 0\\ 0&0&0&1\\0&0&0&0 \end{bmatrix},$$
//! whose last two states carry the forcing level and slope (Van Loan's construction; the
//! same map as Nigam and Jennings' recurrence). Peaks are taken at the record's samples.

use crate::record::Record;
use nalgebra::Matrix4;
use serde::Serialize;

/// One point of a response spectrum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SpectralPoint {
    /// Oscillator period (s).
    pub period_s: f64,
    /// Spectral displacement max|u| (m).
    pub sd_m: f64,
    /// Pseudo-velocity ω SD (m/s).
    pub psv_m_per_s: f64,
    /// Pseudo-acceleration ω² SD (m/s²).
    pub psa_m_per_s2: f64,
}

/// The exact one-interval propagator: z₁ = Φ z₀ + p a₀ + q (a₁ − a₀)/Δt.
#[derive(Clone, Copy, Debug)]
struct Propagator {
    phi: [[f64; 2]; 2],
    p: [f64; 2],
    q: [f64; 2],
}

impl Propagator {
    fn new(omega: f64, zeta: f64, dt: f64) -> Self {
        #[rustfmt::skip]
        let m = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -omega * omega, -2.0 * zeta * omega, -1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, 0.0, 0.0,
        ) * dt;
        let e = m.exp();
        Self {
            phi: [[e[(0, 0)], e[(0, 1)]], [e[(1, 0)], e[(1, 1)]]],
            p: [e[(0, 2)], e[(1, 2)]],
            q: [e[(0, 3)], e[(1, 3)]],
        }
    }

    #[inline]
    fn step(&self, z: [f64; 2], a0: f64, slope: f64) -> [f64; 2] {
        [
            self.phi[0][0] * z[0] + self.phi[0][1] * z[1] + self.p[0] * a0 + self.q[0] * slope,
            self.phi[1][0] * z[0] + self.phi[1][1] * z[1] + self.p[1] * a0 + self.q[1] * slope,
        ]
    }
}

/// max|u| of the oscillator (ω, ζ) under the samples `a` (m/s²) at times `t`.
pub fn peak_displacement(t: &[f64], a: &[f64], omega: f64, zeta: f64) -> f64 {
    let mut peak: f64 = 0.0;
    propagate(t, a, omega, zeta, |u| peak = peak.max(u.abs()));
    peak
}

/// Steps the oscillator (ω, ζ), at rest at t[0], exactly through the piecewise-linear
/// samples, handing `f` the displacement at t[1], t[2], … (one propagator per distinct
/// sample interval).
fn propagate(t: &[f64], a: &[f64], omega: f64, zeta: f64, mut f: impl FnMut(f64)) {
    let mut z = [0.0, 0.0];
    let mut cached: Option<(f64, Propagator)> = None;
    for k in 0..t.len().saturating_sub(1) {
        let dt = t[k + 1] - t[k];
        let prop = match cached {
            Some((d, p)) if (d - dt).abs() <= 1e-12 * dt => p,
            _ => {
                let p = Propagator::new(omega, zeta, dt);
                cached = Some((dt, p));
                p
            }
        };
        z = prop.step(z, a[k], (a[k + 1] - a[k]) / dt);
        f(z[0]);
    }
}

/// The response spectrum of one component (`component` 0 or 1 of the record) at `periods`.
pub fn response_spectrum(
    rec: &Record,
    component: usize,
    zeta: f64,
    periods: &[f64],
) -> Vec<SpectralPoint> {
    let a: Vec<f64> = rec.accel.iter().map(|v| v[component]).collect();
    spectrum_of(&rec.time, &a, zeta, periods)
}

/// The response spectrum of samples `a` at times `t`.
pub fn spectrum_of(t: &[f64], a: &[f64], zeta: f64, periods: &[f64]) -> Vec<SpectralPoint> {
    periods
        .iter()
        .map(|&tp| {
            let w = std::f64::consts::TAU / tp;
            let sd = peak_displacement(t, a, w, zeta);
            SpectralPoint {
                period_s: tp,
                sd_m: sd,
                psv_m_per_s: w * sd,
                psa_m_per_s2: w * w * sd,
            }
        })
        .collect()
}

/// RotD50 (Boore 2010): for each period, the median over rotation angles 0°..180° (1° steps)
/// of the peak response to the rotated pair of horizontal components, as PSA (m/s²).
pub fn rotd50(t: &[f64], a1: &[f64], a2: &[f64], zeta: f64, periods: &[f64]) -> Vec<f64> {
    periods
        .iter()
        .map(|&tp| {
            let w = std::f64::consts::TAU / tp;
            // the response is linear: rotate the two response histories, not the inputs
            let u1 = displacement_history(t, a1, w, zeta);
            let u2 = displacement_history(t, a2, w, zeta);
            let mut peaks: Vec<f64> = (0..180)
                .map(|deg| {
                    let (s, c) = (deg as f64).to_radians().sin_cos();
                    u1.iter()
                        .zip(&u2)
                        .fold(0.0f64, |m, (x, y)| m.max((c * x + s * y).abs()))
                })
                .collect();
            peaks.sort_by(|a, b| a.total_cmp(b));
            w * w * 0.5 * (peaks[89] + peaks[90])
        })
        .collect()
}

fn displacement_history(t: &[f64], a: &[f64], omega: f64, zeta: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    out.push(0.0);
    propagate(t, a, omega, zeta, |u| out.push(u));
    out
}

/// `n` periods spaced logarithmically from `lo` to `hi` seconds.
pub fn log_periods(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1).max(1) as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn propagator_matches_the_closed_form_free_vibration() {
        let (w, z, dt) = (2.0 * PI, 0.05, 0.013);
        let p = Propagator::new(w, z, dt);
        let wd = w * (1.0f64 - z * z).sqrt();
        let e = (-z * w * dt).exp();
        let a11 = e * ((wd * dt).cos() + z * w / wd * (wd * dt).sin());
        let a12 = e * (wd * dt).sin() / wd;
        assert!((p.phi[0][0] - a11).abs() < 1e-13 && (p.phi[0][1] - a12).abs() < 1e-13);
    }

    #[test]
    fn a_step_of_acceleration_gives_the_closed_form_peak() {
        // a(t) = a0 from t = 0 (from rest): u = −(a0/ω²)(1 − e^{−ζωt}(cos ω_d t + …)), whose
        // first peak is (a0/ω²)(1 + exp(−ζπ/√(1−ζ²)))
        let a0 = 1.7;
        let t: Vec<f64> = (0..=40000).map(|k| k as f64 * 1e-3).collect();
        let a: Vec<f64> = t.iter().map(|_| a0).collect();
        for zeta in [0.0, 0.02, 0.05] {
            for tp in [0.2, 1.0, 3.0] {
                let w = 2.0 * PI / tp;
                let sd = peak_displacement(&t, &a, w, zeta);
                let exact =
                    a0 / (w * w) * (1.0 + (-zeta * PI / (1.0f64 - zeta * zeta).sqrt()).exp());
                assert!(
                    (sd - exact).abs() < 2e-5 * exact,
                    "ζ={zeta} T={tp}: {sd} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn piecewise_linear_input_is_integrated_exactly_whatever_the_sampling() {
        // the same ramp-hold input sampled coarsely and finely at its kinks gives the same
        // response at common times (the propagator is exact between samples)
        let coarse_t = vec![0.0, 0.5, 2.0, 6.0];
        let coarse_a = vec![0.0, 1.0, 1.0, -0.5];
        let fine_t: Vec<f64> = (0..=600).map(|k| k as f64 * 0.01).collect();
        let interp = |x: f64| {
            let k = coarse_t.partition_point(|v| *v <= x).clamp(1, 3) - 1;
            let w = (x - coarse_t[k]) / (coarse_t[k + 1] - coarse_t[k]);
            coarse_a[k] + w * (coarse_a[k + 1] - coarse_a[k])
        };
        let fine_a: Vec<f64> = fine_t.iter().map(|x| interp(*x)).collect();
        let w = 2.0 * PI / 0.7;
        let uc = displacement_history(&coarse_t, &coarse_a, w, 0.02);
        let uf = displacement_history(&fine_t, &fine_a, w, 0.02);
        assert!(
            (uc[3] - uf[600]).abs() < 1e-12 * uf[600].abs().max(1e-6),
            "{} vs {}",
            uc[3],
            uf[600]
        );
    }

    #[test]
    fn harmonic_resonance_grows_to_the_steady_amplitude() {
        // a = sin ωt at resonance: steady amplitude 1/(2ζω²)
        let (tp, zeta) = (0.5, 0.05);
        let w = 2.0 * PI / tp;
        let t: Vec<f64> = (0..=200_000).map(|k| k as f64 * 5e-4).collect();
        let a: Vec<f64> = t.iter().map(|x| (w * x).sin()).collect();
        let sd = peak_displacement(&t, &a, w, zeta);
        let steady = 1.0 / (2.0 * zeta * w * w);
        assert!((sd - steady).abs() < 1e-3 * steady, "{sd} vs {steady}");
    }
}

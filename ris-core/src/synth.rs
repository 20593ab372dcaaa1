//! Spectrum-compatible synthetic floor motions, after SIMQKE (Gasparini and Vanmarcke,
//! 1976): a sum of sinusoids with random phases under an envelope, whose amplitudes are
//! iterated until the 2%-damped response spectrum matches a target, then baseline-corrected
//! so that the floor's velocity and displacement end at zero.
//!
//! The target used for ris's built-in surrogate is the shape of the ICC-ES AC156 required
//! response spectrum for shake-table testing of nonstructural components (roof level:
//! A_FLX = 1.6 S_DS flat from 1.3 to 8.3 Hz, falling linearly to A_RIG = 1.2 S_DS at
//! 33.3 Hz), extended below 1.3 Hz at constant pseudo-velocity (PSA ∝ f) down to 0.1 Hz,
//! applied as a 2%-damped target as the paper's Fig. 7d is. The paper's own record,
//! VERTEQ-II (Telcordia GR-63-CORE, Zone 4), is not public; the surrogate stands in for it.

use crate::error::{Error, Result};
use crate::record::Record;
use crate::spectrum::spectrum_of;
use crate::system::G;
use serde::Serialize;

/// A target pseudo-acceleration spectrum, log-log interpolated between corner points.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TargetSpectrum {
    /// A name for reports.
    pub name: String,
    /// Damping ratio the target is meant for.
    pub damping: f64,
    /// (frequency in Hz, PSA in g), increasing in frequency.
    pub corners: Vec<(f64, f64)>,
}

impl TargetSpectrum {
    /// The AC156 roof-level shape with A_FLX = `a_flex_g`, extended below 1.3 Hz at constant
    /// pseudo-velocity, at 2% damping.
    pub fn ac156(a_flex_g: f64) -> Self {
        let a_rig = a_flex_g * 1.2 / 1.6;
        Self {
            name: format!(
                "ICC-ES AC156 shape (A_FLX = {a_flex_g} g, roof), constant PSV below 1.3 Hz, 2% damping"
            ),
            damping: 0.02,
            corners: vec![
                (0.1, a_flex_g * 0.1 / 1.3),
                (1.3, a_flex_g),
                (8.3, a_flex_g),
                (33.3, a_rig),
                (50.0, a_rig),
            ],
        }
    }

    /// PSA (g) at frequency `f` Hz.
    pub fn psa_g(&self, f: f64) -> f64 {
        let c = &self.corners;
        if f <= c[0].0 {
            return c[0].1 * f / c[0].0;
        }
        for w in c.windows(2) {
            let ((f0, a0), (f1, a1)) = (w[0], w[1]);
            if f <= f1 {
                if (f0 - 1.3).abs() < 1e-12 && (f1 - 8.3).abs() < 1e-12 || a0 == a1 {
                    return a0 + (a1 - a0) * (f - f0) / (f1 - f0);
                }
                // straight lines on log-log axes, except AC156's linear fall from 8.3 Hz
                if (f0 - 8.3).abs() < 1e-12 {
                    return a0 + (a1 - a0) * (f - f0) / (f1 - f0);
                }
                let s = (a1 / a0).ln() / (f1 / f0).ln();
                return a0 * (f / f0).powf(s);
            }
        }
        c[c.len() - 1].1
    }
}

/// Settings of the generator, with defaults.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SynthSettings {
    /// Seed of the random phases.
    pub seed: u64,
    /// Record length (s) (default 30).
    pub duration_s: f64,
    /// Sample interval (s) (default 0.01).
    pub dt_s: f64,
    /// End of the quadratic rise of the envelope (s) (default 2.5).
    pub rise_s: f64,
    /// End of the strong motion (s) (default 15).
    pub strong_end_s: f64,
    /// Envelope at the end of the record, after exponential decay (default 0.05).
    pub final_envelope: f64,
    /// Number of sinusoids, log-spaced from 0.1 to 25 Hz (default 180).
    pub components: usize,
    /// Spectrum-matching iterations (default 40).
    pub iterations: usize,
}

impl Default for SynthSettings {
    fn default() -> Self {
        Self {
            seed: 2026,
            duration_s: 30.0,
            dt_s: 0.01,
            rise_s: 2.5,
            strong_end_s: 15.0,
            final_envelope: 0.05,
            components: 180,
            iterations: 40,
        }
    }
}

/// A generated motion and how well it matches its target.
#[derive(Clone, Debug)]
pub struct Synthesis {
    /// The record (uniaxial, m/s²).
    pub record: Record,
    /// (period s, target PSA g, achieved PSA g) at the matching frequencies.
    pub match_table: Vec<(f64, f64, f64)>,
    /// Largest |achieved/target − 1| over periods 0.05-3 s (the RIS responds at 1-2.5 s).
    pub worst_mismatch: f64,
}

/// A small, portable, reproducible generator (SplitMix64).
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn envelope(s: &SynthSettings, t: f64) -> f64 {
    if t < s.rise_s {
        (t / s.rise_s).powi(2)
    } else if t <= s.strong_end_s {
        1.0
    } else {
        let c = -s.final_envelope.ln() / (s.duration_s - s.strong_end_s);
        (-c * (t - s.strong_end_s)).exp()
    }
}

/// Velocity and displacement at the end of samples `a` (exact for piecewise-linear a).
fn end_motion(a: &[f64], dt: f64) -> (f64, f64) {
    let (mut v, mut d) = (0.0, 0.0);
    for k in 0..a.len() - 1 {
        d += v * dt + (2.0 * a[k] + a[k + 1]) * dt * dt / 6.0;
        v += 0.5 * (a[k] + a[k + 1]) * dt;
    }
    (v, d)
}

/// Subtracts I(t)(c₀ + c₁ t/T) with c₀, c₁ chosen so that velocity and displacement end at zero.
pub fn baseline_correct(a: &mut [f64], env: &[f64], dt: f64) {
    let n = a.len();
    let tt = (n - 1) as f64 * dt;
    let b0: Vec<f64> = env.to_vec();
    let b1: Vec<f64> = env
        .iter()
        .enumerate()
        .map(|(k, e)| e * k as f64 * dt / tt)
        .collect();
    let (v, d) = end_motion(a, dt);
    let (v0, d0) = end_motion(&b0, dt);
    let (v1, d1) = end_motion(&b1, dt);
    let det = v0 * d1 - v1 * d0;
    let c0 = (v * d1 - v1 * d) / det;
    let c1 = (v0 * d - v * d0) / det;
    for k in 0..n {
        a[k] -= c0 * b0[k] + c1 * b1[k];
    }
}

/// Generates a motion whose 2%-damped spectrum matches `target`.
pub fn simqke(target: &TargetSpectrum, s: &SynthSettings) -> Result<Synthesis> {
    if !(s.dt_s > 0.0 && s.duration_s > 10.0 * s.dt_s && s.components >= 4) {
        return Err(Error::invalid(
            "synth",
            "need dt > 0, a duration of at least 10 samples and 4 or more components",
        ));
    }
    let n = (s.duration_s / s.dt_s).round() as usize + 1;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * s.dt_s).collect();
    let env: Vec<f64> = t.iter().map(|x| envelope(s, *x)).collect();
    let (f_lo, f_hi) = (0.1f64, 25.0f64.min(0.4 / s.dt_s));
    let freqs: Vec<f64> = (0..s.components)
        .map(|k| f_lo * (f_hi / f_lo).powf(k as f64 / (s.components - 1) as f64))
        .collect();
    let mut rng = SplitMix(s.seed);
    let phases: Vec<f64> = freqs
        .iter()
        .map(|_| std::f64::consts::TAU * rng.next())
        .collect();
    // start from amplitudes ∝ Sa sqrt(Δω/ω), then iterate on the spectrum ratio
    let mut amp: Vec<f64> = freqs
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let df = if k + 1 < freqs.len() {
                freqs[k + 1] - f
            } else {
                f - freqs[k - 1]
            };
            target.psa_g(*f) * G * (df / f).sqrt()
        })
        .collect();
    let periods: Vec<f64> = freqs.iter().map(|f| 1.0 / f).collect();
    let synth = |amp: &[f64]| -> Vec<f64> {
        let mut a: Vec<f64> = t
            .iter()
            .zip(&env)
            .map(|(x, e)| {
                let sum: f64 = freqs
                    .iter()
                    .zip(amp)
                    .zip(&phases)
                    .map(|((f, a), p)| a * (std::f64::consts::TAU * f * x + p).sin())
                    .sum();
                e * sum
            })
            .collect();
        baseline_correct(&mut a, &env, s.dt_s);
        a
    };
    // relaxed updates (closely spaced sinusoids interact at 2% damping); keep the best iterate
    let measure = |a: &[f64]| {
        let sp = spectrum_of(&t, a, target.damping, &periods);
        let worst = sp
            .iter()
            .zip(&freqs)
            .filter(|(p, _)| (0.05..=3.0).contains(&p.period_s))
            .map(|(p, f)| (p.psa_m_per_s2 / (target.psa_g(*f) * G) - 1.0).abs())
            .fold(0.0, f64::max);
        (sp, worst)
    };
    let mut a = synth(&amp);
    let (mut sp, mut worst) = measure(&a);
    let mut best = (worst, a.clone(), sp.clone());
    for _ in 0..s.iterations {
        for (k, p) in sp.iter().enumerate() {
            let ratio = target.psa_g(freqs[k]) * G / p.psa_m_per_s2;
            amp[k] *= ratio.powf(0.6);
        }
        a = synth(&amp);
        (sp, worst) = measure(&a);
        if worst < best.0 {
            best = (worst, a.clone(), sp.clone());
        }
    }
    let (worst_mismatch, a, sp) = best;
    let match_table: Vec<(f64, f64, f64)> = sp
        .iter()
        .zip(&freqs)
        .map(|(p, f)| (p.period_s, target.psa_g(*f), p.psa_m_per_s2 / G))
        .collect();
    let record = Record::new("surrogate", t, a.iter().map(|v| [*v, 0.0]).collect(), false)?;
    Ok(Synthesis {
        record,
        match_table,
        worst_mismatch,
    })
}

/// The CSV of a surrogate: `#` lines that say what it is and how it was made, then `t,ag_g`.
pub fn surrogate_csv(rec: &Record, header: &[String]) -> String {
    let mut s = String::new();
    for h in header {
        s += &format!("# {h}\n");
    }
    s += "t,ag_g\n";
    for (t, a) in rec.time.iter().zip(&rec.accel) {
        s += &format!("{t:.3},{:.9e}\n", a[0] / G);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_shape_is_ac156_with_a_constant_velocity_tail() {
        let t = TargetSpectrum::ac156(1.0);
        assert!((t.psa_g(1.3) - 1.0).abs() < 1e-12 && (t.psa_g(5.0) - 1.0).abs() < 1e-12);
        assert!((t.psa_g(33.3) - 0.75).abs() < 1e-12);
        assert!((t.psa_g(0.65) - 0.5).abs() < 1e-12, "{}", t.psa_g(0.65));
        let mid = t.psa_g(0.5 * (8.3 + 33.3));
        assert!((mid - 0.875).abs() < 1e-12);
    }

    #[test]
    fn baseline_correction_zeroes_final_velocity_and_displacement() {
        let n = 1001;
        let dt = 0.01;
        let env: Vec<f64> = (0..n).map(|k| (k as f64 * dt / 2.0).min(1.0)).collect();
        let mut a: Vec<f64> = (0..n).map(|k| 0.3 + (k as f64 * 0.05).sin()).collect();
        baseline_correct(&mut a, &env, dt);
        let (v, d) = end_motion(&a, dt);
        assert!(v.abs() < 1e-12 && d.abs() < 1e-12, "{v} {d}");
    }

    #[test]
    fn synthesis_matches_its_target_and_is_reproducible() {
        let target = TargetSpectrum::ac156(1.0);
        let s = SynthSettings {
            duration_s: 20.0,
            components: 100,
            iterations: 20,
            ..SynthSettings::default()
        };
        let a = simqke(&target, &s).unwrap();
        assert!(
            a.worst_mismatch < 0.3,
            "worst mismatch {}",
            a.worst_mismatch
        );
        let b = simqke(&target, &s).unwrap();
        assert_eq!(a.record.accel, b.record.accel);
        let c = simqke(&target, &SynthSettings { seed: 7, ..s }).unwrap();
        assert_ne!(a.record.accel, c.record.accel);
        let acc: Vec<f64> = a.record.accel.iter().map(|v| v[0]).collect();
        let (v, d) = end_motion(&acc, 0.01);
        assert!(v.abs() < 1e-9 && d.abs() < 1e-9);
    }
}

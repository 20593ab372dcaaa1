//! A record's samples read through a chosen interpolant: linear (the convention for
//! earthquake records) or a cubic that does not smear the corners of a table pulse.
//!
//! The cubic is Harten's essentially non-oscillatory (ENO) interpolant: on each sample
//! interval [t_k, t_{k+1}] it is the cubic through four samples, the stencil grown from
//! {k, k+1} one sample at a time toward the side whose divided difference is smaller in
//! magnitude. A stencil therefore does not reach across a corner of the signal (the start
//! or end of a half-sine pulse) when a smooth side exists, and the interpolant is
//! fourth-order accurate on every interval that holds no corner. A 20 ms half-sine pulse
//! sampled at 1 kHz keeps its velocity change to 9e-6 (the linear interpolant loses 2e-3
//! of it, the natural cubic spline as much: both integrate like the trapezoid rule).
//! Where a corner falls between two samples no interpolant of the samples can place it,
//! and the error is set by the sampling (see docs/calibration.md for the measured table).
//!
//! Both interpolants pass through every sample and are continuous; their slope may jump
//! at a sample, and those samples (and only those) are the signal's breakpoints, so an
//! integrator steps freely where the samples lie exactly on one line or cubic (a logged
//! input at rest); a noisy input has a breakpoint at every sample.

use super::{Record, Signal};
use serde::{Deserialize, Serialize};

/// How the samples of an input record are joined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Interpolation {
    /// Straight lines between samples (the convention for earthquake records).
    #[default]
    Linear,
    /// Harten's cubic ENO interpolant (four samples per interval, chosen so that no piece
    /// spans a corner of the signal).
    Cubic,
}

impl Interpolation {
    /// The name used in files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Interpolation::Linear => "linear",
            Interpolation::Cubic => "cubic",
        }
    }

    /// Parses a name ("linear" or "cubic").
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "linear" => Some(Interpolation::Linear),
            "cubic" => Some(Interpolation::Cubic),
            _ => None,
        }
    }
}

/// A record read through an [`Interpolation`]: per sample interval and axis, the cubic
/// c0 + c1 s + c2 s² + c3 s³ in s = t − t_k.
#[derive(Clone, Debug, PartialEq)]
pub struct Interpolated {
    record: Record,
    kind: Interpolation,
    coefficients: Vec<[[f64; 4]; 2]>,
    breakpoints: Vec<f64>,
}

impl Interpolated {
    /// `record` read through `kind`.
    pub fn new(record: Record, kind: Interpolation) -> Self {
        let coefficients: Vec<[[f64; 4]; 2]> = (0..record.len() - 1)
            .map(|k| {
                let axis = |a: usize| match kind {
                    Interpolation::Linear => {
                        let (y0, y1) = (record.accel[k][a], record.accel[k + 1][a]);
                        [y0, (y1 - y0) * record.inv_span[k], 0.0, 0.0]
                    }
                    Interpolation::Cubic => eno_cubic(&record.time, &record.accel, a, k),
                };
                [axis(0), axis(1)]
            })
            .collect();
        let breakpoints = slope_jumps(&record.time, &coefficients);
        Self {
            record,
            kind,
            coefficients,
            breakpoints,
        }
    }

    /// The underlying record.
    pub fn record(&self) -> &Record {
        &self.record
    }

    /// The interpolant.
    pub fn interpolation(&self) -> Interpolation {
        self.kind
    }
}

impl Signal for Interpolated {
    #[inline]
    fn sample(&self, t: f64) -> [f64; 2] {
        let time = &self.record.time;
        if t < time[0] || t > time[time.len() - 1] {
            return [0.0, 0.0];
        }
        let k = self.record.segment(t);
        let s = t - time[k];
        let horner = |c: &[f64; 4]| c[0] + s * (c[1] + s * (c[2] + s * c[3]));
        let c = &self.coefficients[k];
        [horner(&c[0]), horner(&c[1])]
    }
    fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }
    fn duration(&self) -> f64 {
        self.record.duration()
    }
    fn name(&self) -> &str {
        &self.record.name
    }
}

/// The ENO stencil of interval k: four consecutive sample indices [lo, lo + 4).
fn eno_stencil(time: &[f64], accel: &[[f64; 2]], a: usize, k: usize) -> usize {
    let n = time.len();
    if n < 4 {
        return 0;
    }
    let (mut lo, mut hi) = (k, k + 1);
    while hi - lo < 3 {
        let left = (lo > 0).then(|| divided_difference(time, accel, a, lo - 1, hi).abs());
        let right = (hi + 1 < n).then(|| divided_difference(time, accel, a, lo, hi + 1).abs());
        match (left, right) {
            // ties go right: a pulse's first interval then reaches into the pulse, whose
            // samples describe it, and the quiet side's zeros pick the quiet stencil anyway
            (Some(l), Some(r)) if l < r => lo -= 1,
            (Some(_), None) => lo -= 1,
            _ => hi += 1,
        }
    }
    lo
}

/// The divided difference of samples lo..=hi (at most four) of axis `a`.
fn divided_difference(time: &[f64], accel: &[[f64; 2]], a: usize, lo: usize, hi: usize) -> f64 {
    let len = hi - lo + 1;
    let mut d = [0.0; 4];
    for (i, v) in d.iter_mut().take(len).enumerate() {
        *v = accel[lo + i][a];
    }
    for order in 1..len {
        for i in (order..len).rev() {
            d[i] = (d[i] - d[i - 1]) / (time[lo + i] - time[lo + i - order]);
        }
    }
    d[len - 1]
}

/// The cubic through the ENO stencil of interval k, as coefficients in s = t − t_k.
fn eno_cubic(time: &[f64], accel: &[[f64; 2]], a: usize, k: usize) -> [f64; 4] {
    let n = time.len().min(4);
    let lo = eno_stencil(time, accel, a, k);
    // Newton form on nodes x_j = t_{lo+j} − t_k, expanded into powers of s
    let (mut x, mut d) = ([0.0; 4], [0.0; 4]);
    for j in 0..n {
        x[j] = time[lo + j] - time[k];
        d[j] = accel[lo + j][a];
    }
    for order in 1..n {
        for i in (order..n).rev() {
            d[i] = (d[i] - d[i - 1]) / (x[i] - x[i - order]);
        }
    }
    // p(s) = d0 + (s − x0)(d1 + (s − x1)(d2 + (s − x2) d3)), by Horner on polynomials
    let mut c = [0.0; 4];
    c[0] = d[n - 1];
    for i in (0..n - 1).rev() {
        // c ← c·(s − x_i) + d_i
        let mut next = [0.0; 4];
        for p in 0..3 {
            next[p + 1] += c[p];
            next[p] -= x[i] * c[p];
        }
        next[0] += d[i];
        c = next;
    }
    c
}

/// The first and last sample, and every sample where the interpolant's slope jumps.
fn slope_jumps(time: &[f64], coefficients: &[[[f64; 4]; 2]]) -> Vec<f64> {
    let n = time.len();
    let mut out = vec![time[0]];
    for k in 1..n - 1 {
        let s = time[k] - time[k - 1];
        let jumps = (0..2).any(|a| {
            let l = &coefficients[k - 1][a];
            let left = l[1] + s * (2.0 * l[2] + s * 3.0 * l[3]);
            left != coefficients[k][a][1]
        });
        if jumps {
            out.push(time[k]);
        }
    }
    out.push(time[n - 1]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::TablePulse;

    fn pulse_record(fs: f64) -> Record {
        let p = TablePulse::default();
        let t: Vec<f64> = (0..(0.5 * fs) as usize + 1)
            .map(|k| k as f64 / fs)
            .collect();
        let a = t.iter().map(|t| p.sample(*t)).collect();
        Record::new("pulse", t, a, true).unwrap()
    }

    /// The velocity the interpolant gives at the end of the first pulse's coast, relative
    /// to the pulse's velocity change (Simpson's rule on a fine grid).
    fn velocity_error(r: &Interpolated, fs: f64) -> f64 {
        let p = TablePulse::default();
        let (t1, m) = (0.2, 64);
        let steps = (t1 * fs) as usize * m;
        let h = t1 / steps as f64;
        let mut v = 0.0;
        for i in 0..steps {
            let (a, b) = (i as f64 * h, (i + 1) as f64 * h);
            let f = |t: f64| r.sample(t)[0];
            v += h / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b));
        }
        (v - p.motion(t1).0) / p.velocity
    }

    #[test]
    fn linear_is_the_records_own_interpolant() {
        let r = pulse_record(256.0);
        let lin = Interpolated::new(r.clone(), Interpolation::Linear);
        for i in 0..2000 {
            let t = i as f64 * 2.7e-4;
            let (a, b) = (lin.sample(t), r.sample(t));
            assert!((a[0] - b[0]).abs() <= 1e-12 * (1.0 + b[0].abs()), "{t}");
        }
    }

    #[test]
    fn both_interpolants_pass_through_the_samples_and_are_continuous() {
        let r = pulse_record(256.0);
        for kind in [Interpolation::Linear, Interpolation::Cubic] {
            let s = Interpolated::new(r.clone(), kind);
            for (t, a) in r.time.iter().zip(&r.accel) {
                let v = s.sample(*t);
                assert!(
                    (v[0] - a[0]).abs() <= 1e-9 * (1.0 + a[0].abs()),
                    "{kind:?} {t}"
                );
                let left = s.sample(t - 1e-12)[0];
                assert!(
                    (left - a[0]).abs() < 1e-6 * (1.0 + a[0].abs()),
                    "{kind:?} {t}"
                );
            }
        }
    }

    #[test]
    fn cubic_is_exact_for_cubics_and_keeps_a_pulse_velocity() {
        let t: Vec<f64> = (0..40)
            .map(|k| k as f64 * 0.01 + 0.003 * (k % 3) as f64)
            .collect();
        let a = t
            .iter()
            .map(|x| [1.0 + x - 2.0 * x * x + 0.5 * x * x * x, 0.0])
            .collect();
        let r = Record::new("c", t, a, true).unwrap();
        let c = Interpolated::new(r, Interpolation::Cubic);
        for i in 0..=390 {
            let x = i as f64 * 0.001;
            let e = 1.0 + x - 2.0 * x * x + 0.5 * x * x * x;
            assert!((c.sample(x)[0] - e).abs() < 1e-11, "{x}");
        }
        // the MODEL-NOTES pulse at 1 kHz: its corners fall on samples
        let lin = Interpolated::new(pulse_record(1000.0), Interpolation::Linear);
        let cub = Interpolated::new(pulse_record(1000.0), Interpolation::Cubic);
        let (el, ec) = (velocity_error(&lin, 1000.0), velocity_error(&cub, 1000.0));
        assert!(el.abs() > 1e-3, "linear {el:e}");
        assert!(ec.abs() < 2e-5, "cubic {ec:e}");
    }

    #[test]
    fn breakpoints_are_only_where_the_slope_jumps() {
        let r = pulse_record(1000.0);
        for kind in [Interpolation::Linear, Interpolation::Cubic] {
            let s = Interpolated::new(r.clone(), kind);
            let b = s.breakpoints();
            // the half-sines lie in [0.1, 0.12] and [0.3, 0.32]: nothing else but the ends
            assert!(b.len() < 60, "{kind:?}: {}", b.len());
            let pulse = |t: &f64| (0.09..0.13).contains(t) || (0.29..0.33).contains(t);
            assert!(
                b.iter().all(|t| *t == 0.0 || *t == 0.5 || pulse(t)),
                "{kind:?}"
            );
            assert!(b.iter().any(|t| (*t - 0.1).abs() < 1e-12), "{kind:?}");
        }
    }
}

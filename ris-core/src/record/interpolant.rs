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
//! The natural cubic spline is the third choice, for smooth band-limited motions: it keeps
//! a smooth pulse's velocity change exactly as the linear interpolant does (both integrate
//! like the trapezoid rule, which is spectrally accurate for a smooth pulse) and follows
//! its velocity in between far better.
//!
//! Every interpolant passes through every sample and is continuous. The samples where one
//! of its derivatives jumps (and only those) are the signal's breakpoints, so an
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
    /// The natural cubic spline (C², zero curvature at the record's ends): for smooth,
    /// band-limited motions.
    Spline,
}

impl Interpolation {
    /// Every interpolant.
    pub const ALL: [Interpolation; 3] = [
        Interpolation::Linear,
        Interpolation::Cubic,
        Interpolation::Spline,
    ];

    /// The name used in files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Interpolation::Linear => "linear",
            Interpolation::Cubic => "cubic",
            Interpolation::Spline => "spline",
        }
    }

    /// Parses a name ("linear", "cubic" or "spline").
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "linear" => Some(Interpolation::Linear),
            "cubic" => Some(Interpolation::Cubic),
            "spline" => Some(Interpolation::Spline),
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
        // the spline's second derivatives per axis (a global solve; the others are local)
        let curvatures: [Vec<f64>; 2] = match kind {
            Interpolation::Spline => {
                [0, 1].map(|a| spline_curvatures(&record.time, &record.accel, a))
            }
            _ => Default::default(),
        };
        let coefficients: Vec<[[f64; 4]; 2]> = (0..record.len() - 1)
            .map(|k| {
                let axis = |a: usize| match kind {
                    Interpolation::Linear => {
                        let (y0, y1) = (record.accel[k][a], record.accel[k + 1][a]);
                        [y0, (y1 - y0) * record.inv_span(k), 0.0, 0.0]
                    }
                    Interpolation::Cubic => eno_cubic(&record.time, &record.accel, a, k),
                    Interpolation::Spline => spline_piece(&record, &curvatures[a], a, k),
                };
                [axis(0), axis(1)]
            })
            .collect();
        let breakpoints = derivative_jumps(&record.time, &coefficients);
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

/// The Newton divided-difference table of the first `n` (at most four) nodes `x` and
/// values `y`, in place: y[i] becomes f[x_0, …, x_i].
fn newton_table(x: &[f64; 4], y: &mut [f64; 4], n: usize) {
    for order in 1..n {
        for i in (order..n).rev() {
            y[i] = (y[i] - y[i - 1]) / (x[i] - x[i - order]);
        }
    }
}

/// The nodes t_{lo+j} − origin and values of axis `a` of the `n` samples from `lo`.
fn nodes(
    time: &[f64],
    accel: &[[f64; 2]],
    a: usize,
    lo: usize,
    n: usize,
    origin: f64,
) -> ([f64; 4], [f64; 4]) {
    let (mut x, mut y) = ([0.0; 4], [0.0; 4]);
    for j in 0..n {
        x[j] = time[lo + j] - origin;
        y[j] = accel[lo + j][a];
    }
    (x, y)
}

/// The divided difference of samples lo..=hi (at most four) of axis `a`.
fn divided_difference(time: &[f64], accel: &[[f64; 2]], a: usize, lo: usize, hi: usize) -> f64 {
    let n = hi - lo + 1;
    let (x, mut d) = nodes(time, accel, a, lo, n, 0.0);
    newton_table(&x, &mut d, n);
    d[n - 1]
}

/// The cubic through the ENO stencil of interval k, as coefficients in s = t − t_k.
fn eno_cubic(time: &[f64], accel: &[[f64; 2]], a: usize, k: usize) -> [f64; 4] {
    let n = time.len().min(4);
    let lo = eno_stencil(time, accel, a, k);
    // Newton form on nodes x_j = t_{lo+j} − t_k, expanded into powers of s
    let (x, mut d) = nodes(time, accel, a, lo, n, time[k]);
    newton_table(&x, &mut d, n);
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

/// The natural spline's second derivatives M_k at the samples of axis `a` (M = 0 at the
/// ends), by the tridiagonal (Thomas) solve of
/// h_{k−1} M_{k−1} + 2(h_{k−1} + h_k) M_k + h_k M_{k+1} = 6 (Δ_k − Δ_{k−1}), Δ_k the slopes.
fn spline_curvatures(time: &[f64], accel: &[[f64; 2]], a: usize) -> Vec<f64> {
    let n = time.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    let h: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    let slope = |k: usize| (accel[k + 1][a] - accel[k][a]) / h[k];
    // forward sweep over the interior unknowns 1..n−1
    let (mut diag, mut rhs) = (vec![0.0; n], vec![0.0; n]);
    for k in 1..n - 1 {
        diag[k] = 2.0 * (h[k - 1] + h[k]);
        rhs[k] = 6.0 * (slope(k) - slope(k - 1));
        if k > 1 {
            let f = h[k - 1] / diag[k - 1];
            diag[k] -= f * h[k - 1];
            rhs[k] -= f * rhs[k - 1];
        }
    }
    for k in (1..n - 1).rev() {
        m[k] = (rhs[k] - if k + 2 < n { h[k] * m[k + 1] } else { 0.0 }) / diag[k];
    }
    m
}

/// The spline on interval k as coefficients in s = t − t_k.
fn spline_piece(record: &Record, m: &[f64], a: usize, k: usize) -> [f64; 4] {
    let h = record.time[k + 1] - record.time[k];
    let (y0, y1) = (record.accel[k][a], record.accel[k + 1][a]);
    [
        y0,
        (y1 - y0) / h - h * (2.0 * m[k] + m[k + 1]) / 6.0,
        0.5 * m[k],
        (m[k + 1] - m[k]) / (6.0 * h),
    ]
}

/// The first and last sample, and every sample where a derivative of the interpolant
/// jumps by more than 1e-9 of that derivative's largest value over the record (a spline's
/// ringing dies away geometrically; an exact line or cubic has no jumps at all).
fn derivative_jumps(time: &[f64], coefficients: &[[[f64; 4]; 2]]) -> Vec<f64> {
    let n = time.len();
    // derivatives 1-3 at the start of a piece, and at the end of the piece before a knot
    let start = |c: &[f64; 4]| [c[1], 2.0 * c[2], 6.0 * c[3]];
    let end = |c: &[f64; 4], s: f64| {
        [
            c[1] + s * (2.0 * c[2] + s * 3.0 * c[3]),
            2.0 * c[2] + 6.0 * c[3] * s,
            6.0 * c[3],
        ]
    };
    let mut scale = [[0.0f64; 3]; 2];
    for piece in coefficients {
        for a in 0..2 {
            for (d, v) in start(&piece[a]).iter().enumerate() {
                scale[a][d] = scale[a][d].max(v.abs());
            }
        }
    }
    let mut out = vec![time[0]];
    for k in 1..n - 1 {
        let s = time[k] - time[k - 1];
        let jumps = (0..2).any(|a| {
            let (l, r) = (end(&coefficients[k - 1][a], s), start(&coefficients[k][a]));
            (0..3).any(|d| (l[d] - r[d]).abs() > 1e-9 * scale[a][d])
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
    fn every_interpolant_passes_through_the_samples_and_is_continuous() {
        let r = pulse_record(256.0);
        for kind in Interpolation::ALL {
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
        // the free-response pulse at 1 kHz: its corners fall on samples
        let lin = Interpolated::new(pulse_record(1000.0), Interpolation::Linear);
        let cub = Interpolated::new(pulse_record(1000.0), Interpolation::Cubic);
        let (el, ec) = (velocity_error(&lin, 1000.0), velocity_error(&cub, 1000.0));
        assert!(el.abs() > 1e-3, "linear {el:e}");
        assert!(ec.abs() < 2e-5, "cubic {ec:e}");
    }

    #[test]
    fn the_spline_is_a_natural_c2_spline() {
        // non-uniform samples of a smooth signal: interpolates, C² at the knots, natural
        // ends, and fourth-order accurate
        let t: Vec<f64> = (0..60)
            .map(|k| k as f64 * 0.01 + 0.002 * (k % 2) as f64)
            .collect();
        let f = |x: f64| (3.0 * x).sin() + 0.5 * x;
        let a = t.iter().map(|x| [f(*x), 0.0]).collect();
        let s = Interpolated::new(
            Record::new("s", t.clone(), a, true).unwrap(),
            Interpolation::Spline,
        );
        for k in 1..t.len() - 1 {
            let (l, r) = (&s.coefficients[k - 1][0], &s.coefficients[k][0]);
            let h = t[k] - t[k - 1];
            let lv = l[0] + h * (l[1] + h * (l[2] + h * l[3]));
            let ld = l[1] + h * (2.0 * l[2] + h * 3.0 * l[3]);
            let lc = 2.0 * l[2] + 6.0 * l[3] * h;
            assert!(
                (lv - r[0]).abs() < 1e-12
                    && (ld - r[1]).abs() < 1e-9
                    && (lc - 2.0 * r[2]).abs() < 1e-6,
                "knot {k}"
            );
        }
        assert_eq!(s.coefficients[0][0][2], 0.0, "natural start");
        for i in 100..500 {
            let x = i as f64 * 0.001;
            assert!((s.sample(x)[0] - f(x)).abs() < 2e-6, "{x}");
        }
    }

    #[test]
    fn breakpoints_are_only_where_a_derivative_jumps() {
        let r = pulse_record(1000.0);
        for kind in Interpolation::ALL {
            let s = Interpolated::new(r.clone(), kind);
            let b = s.breakpoints();
            // the half-sines lie in [0.1, 0.12] and [0.3, 0.32]: nothing else but the ends
            // (and the spline's ringing, which dies away within a few tens of samples)
            assert!(b.len() < 150, "{kind:?}: {}", b.len());
            let pulse = |t: &f64| (0.05..0.17).contains(t) || (0.25..0.37).contains(t);
            assert!(
                b.iter().all(|t| *t == 0.0 || *t == 0.5 || pulse(t)),
                "{kind:?}"
            );
            assert!(b.iter().any(|t| (*t - 0.1).abs() < 1e-12), "{kind:?}");
        }
    }
}

//! Ground motions: sampled records (CSV, PEER AT2), the free-response table pulse, and
//! the scaled, rotated excitation the models see.
//!
//! A uniaxial record ü_g(t) at incidence α loads the array with
//! (ü_g cos α, ü_g sin α) (docs/model.md: 0° is side-to-side X, 90° front-to-back Y); a
//! biaxial record (ü_gx, ü_gy) is rotated by α. Between samples the record is linear;
//! after its last sample it is zero.

pub mod at2;
pub mod builtin;
pub mod csv;
pub mod interpolant;
pub mod pulse;
pub mod table;

pub use interpolant::{Interpolated, Interpolation};
pub use pulse::TablePulse;

use crate::error::{Error, Result};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A source of table acceleration before scaling and rotation (m/s², record axes).
pub trait Signal: Send + Sync {
    /// The acceleration at t (m/s²).
    fn sample(&self, t: f64) -> [f64; 2];
    /// Sorted times where the signal is not smooth.
    fn breakpoints(&self) -> &[f64];
    /// The signal's natural length (s).
    fn duration(&self) -> f64;
    /// A name for outputs.
    fn name(&self) -> &str;
    /// Whether the signal is a straight line over [t0, t1] (default: not known to be).
    fn linear_on(&self, _t0: f64, _t1: f64) -> bool {
        false
    }
    /// [`Signal::sample`], the look-up starting from where the last one through `hint`
    /// ended (the same value; by default the hint is ignored).
    fn sample_from(&self, t: f64, _hint: &LookupHint) -> [f64; 2] {
        self.sample(t)
    }
}

/// What a model is driven by: the floor acceleration ü_g(t) in m/s², bottom-frame axes.
pub trait GroundMotion: Send + Sync {
    /// ü_g(t) (m/s²).
    fn accel(&self, t: f64) -> [f64; 2];
    /// Sorted times where ü_g is not smooth (integrators end steps on them).
    fn breakpoints(&self) -> &[f64];
    /// The natural length (s).
    fn duration(&self) -> f64;
    /// Whether ü_g is a straight line over [t0, t1] (default: not known to be).
    fn linear_on(&self, _t0: f64, _t1: f64) -> bool {
        false
    }
}

/// A sampled ground-motion record, linear between samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Where it came from (a file name).
    pub name: String,
    /// Free text (for AT2, the event and station line).
    pub description: String,
    /// Sample times (s), strictly increasing. (Read-only in effect: [`Record::new`] builds
    /// the lookup tables from them; make a new record for other times.)
    pub time: Vec<f64>,
    /// Accelerations (m/s²); for a uniaxial record the second component is zero.
    /// (Read-only in effect, as `time`: [`Record::scaled`] scales a record.)
    pub accel: Vec<[f64; 2]>,
    /// Whether the record has two components.
    pub biaxial: bool,
    /// Problems found while reading that did not stop it (for example, a count that
    /// disagrees with the header).
    pub warnings: Vec<String>,
    uniform_dt: Option<f64>,
    /// 1/dt for a uniform record: the segment index by a multiplication
    inv_dt: f64,
    /// The segments between samples, each with its ends and 1/(t_{k+1} − t_k): a look-up
    /// reads one of them, and weighs without a division (the integrators and the peak
    /// sampling look the record up several times per step)
    segments: Vec<Segment>,
}

/// Where a signal's last look-up ended, for the next to start from
/// ([`Signal::sample_from`]): one per integration, held by its [`Excitation`]. The
/// stages of a step all lie in one segment of a record, but for the one at the step's end
/// (steps end on samples), so most look-ups find it at once. A cache, not data: clones
/// start afresh, and it takes no part in equality. (A relaxed atomic keeps its holder
/// `Sync` at the cost of plain loads and stores; one shared by several threads would make
/// them contend for it, hence one per integration.)
#[derive(Debug, Default)]
pub struct LookupHint(AtomicUsize);

impl LookupHint {
    #[inline]
    fn get(&self) -> usize {
        self.0.load(Ordering::Relaxed)
    }
    #[inline]
    fn set(&self, k: usize) {
        self.0.store(k, Ordering::Relaxed);
    }
}

impl Clone for LookupHint {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for LookupHint {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The segments between consecutive samples.
fn segments_of(time: &[f64], accel: &[[f64; 2]]) -> Vec<Segment> {
    (time.windows(2).zip(accel.windows(2)))
        .map(|(t, a)| Segment {
            t0: t[0],
            t1: t[1],
            inv_span: 1.0 / (t[1] - t[0]),
            a0: a[0],
            a1: a[1],
        })
        .collect()
}

/// The straight line of a record between samples k and k + 1.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    t0: f64,
    t1: f64,
    inv_span: f64,
    a0: [f64; 2],
    a1: [f64; 2],
}

impl Record {
    /// A record from samples; checks lengths, finiteness and strictly increasing time.
    pub fn new(name: &str, time: Vec<f64>, accel: Vec<[f64; 2]>, biaxial: bool) -> Result<Self> {
        if time.len() != accel.len() {
            return Err(Error::invalid(name, "time and acceleration lengths differ"));
        }
        if time.len() < 2 {
            return Err(Error::parse(
                name,
                0,
                "data",
                "a record needs at least two samples",
            ));
        }
        let finite = |(t, a): (&f64, &[f64; 2])| t.is_finite() && a.iter().all(|v| v.is_finite());
        if let Some(k) = time.iter().zip(&accel).position(|s| !finite(s)) {
            return Err(Error::invalid(
                name,
                format!(
                    "sample {} is not finite ({}, {:?})",
                    k + 1,
                    time[k],
                    accel[k]
                ),
            ));
        }
        if let Some(k) = time.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(Error::invalid(
                name,
                format!("time must increase strictly (sample {})", k + 2),
            ));
        }
        check_segments(name, &time, &accel)?;
        // the array starts at rest at t = 0: a record that begins earlier (pre-event
        // samples at negative times) is shifted to begin there, and says so
        let mut warnings = Vec::new();
        let mut time = time;
        if time[0] < 0.0 {
            let t0 = time[0];
            time.iter_mut().for_each(|t| *t -= t0);
            warnings.push(format!(
                "{name}: times begin at {t0} s; shifted by {} s so that the record begins at t = 0",
                -t0
            ));
        }
        if let Some(w) = implausible_peak(name, &time, &accel) {
            warnings.push(w);
        }
        let dt = (time[time.len() - 1] - time[0]) / (time.len() - 1) as f64;
        let uniform = time
            .iter()
            .enumerate()
            .all(|(k, t)| (t - (time[0] + k as f64 * dt)).abs() <= 1e-9 * dt);
        let segments = segments_of(&time, &accel);
        Ok(Self {
            name: name.to_string(),
            description: String::new(),
            time,
            accel,
            biaxial,
            warnings,
            uniform_dt: uniform.then_some(dt),
            inv_dt: 1.0 / dt,
            segments,
        })
    }

    /// Reads a record, choosing the reader by extension: `.at2` → PEER AT2, else CSV.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses a record's text, choosing the reader by the extension of `name` (which names
    /// the file in errors): `.at2` → PEER AT2, else CSV.
    pub fn parse(text: &str, name: &str) -> Result<Self> {
        let is_at2 = Path::new(name)
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("at2"));
        if is_at2 {
            at2::parse(text, name)
        } else {
            csv::parse(text, name)
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the record has no samples (never, for a constructed record).
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The record with every acceleration multiplied by `factor` (its look-up table
    /// rebuilt).
    pub fn scaled(&self, factor: f64) -> Self {
        let mut r = self.clone();
        for a in r.accel.iter_mut() {
            a[0] *= factor;
            a[1] *= factor;
        }
        r.segments = segments_of(&r.time, &r.accel);
        r
    }

    /// The sample interval if uniform.
    pub fn uniform_dt(&self) -> Option<f64> {
        self.uniform_dt
    }

    /// The index k with time[k] <= t < time[k+1] (t inside the record).
    #[inline]
    fn segment(&self, t: f64) -> usize {
        let segs = &self.segments;
        let last = segs.len() - 1;
        let k = match self.uniform_dt {
            Some(_) => {
                let mut k = ((t - segs[0].t0) * self.inv_dt) as usize;
                k = k.min(last);
                // guard the rounding of the division
                if segs[k].t0 > t {
                    k -= 1;
                } else if segs[k].t1 <= t && k < last {
                    k += 1;
                }
                k
            }
            None => self.time.partition_point(|x| *x <= t).saturating_sub(1),
        };
        k.min(last)
    }

    /// The segment holding t (inside the record): the one `hint` names if it holds t
    /// (t₀ ≤ t < t₁, as [`Record::segment`] finds), else the one `segment` finds, which
    /// `hint` then names.
    #[inline]
    fn segment_from(&self, t: f64, hint: &LookupHint) -> &Segment {
        let segs = &self.segments;
        let guess = &segs[hint.get().min(segs.len() - 1)];
        if guess.t0 <= t && t < guess.t1 {
            return guess;
        }
        let k = self.segment(t);
        hint.set(k);
        &segs[k]
    }

    /// The record's straight line at t (zero outside it), in segment `seg`.
    #[inline]
    fn value_on(seg: &Segment, t: f64) -> [f64; 2] {
        let w = (t - seg.t0) * seg.inv_span;
        let (a, b) = (seg.a0, seg.a1);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// Whether t lies inside the record (the ends from the segments, which the look-up
    /// reads anyway).
    #[inline]
    fn holds(&self, t: f64) -> bool {
        let segs = &self.segments;
        !(t < segs[0].t0 || t > segs[segs.len() - 1].t1)
    }

    /// 1/(t_{k+1} − t_k) of segment k.
    pub(crate) fn inv_span(&self, k: usize) -> f64 {
        self.segments[k].inv_span
    }

    /// The peak of |ü_g| over the record (m/s²) and its time.
    pub fn peak(&self) -> (f64, f64) {
        self.accel
            .iter()
            .zip(&self.time)
            .map(|(a, t)| (a[0].hypot(a[1]), *t))
            .fold((0.0, 0.0), |m, x| if x.0 > m.0 { x } else { m })
    }
}

/// Checks what interpolating between samples needs, on the times as [`Record::new`] shifts
/// them to begin at t = 0 at the latest: each still finite and strictly after the one
/// before, at a spacing whose reciprocal is finite, and neighbouring accelerations whose
/// difference is finite.
fn check_segments(name: &str, time: &[f64], accel: &[[f64; 2]]) -> Result<()> {
    let t0 = time[0].min(0.0);
    for (k, (t, a)) in time.windows(2).zip(accel.windows(2)).enumerate() {
        let (a_t, b_t) = (t[0] - t0, t[1] - t0);
        let span = b_t - a_t;
        if !(b_t.is_finite() && span > 0.0 && (1.0 / span).is_finite()) {
            return Err(Error::invalid(
                name,
                format!(
                    "samples {} and {} (t = {} s and {} s) cannot be told apart in floating \
                     point once the record begins at t = 0",
                    k + 1,
                    k + 2,
                    t[0],
                    t[1]
                ),
            ));
        }
        if !(a[1][0] - a[0][0]).is_finite() || !(a[1][1] - a[0][1]).is_finite() {
            return Err(Error::invalid(
                name,
                format!(
                    "samples {} and {}: accelerations {:?} and {:?} m/s² differ by more than \
                     floating point holds",
                    k + 1,
                    k + 2,
                    a[0],
                    a[1]
                ),
            ));
        }
    }
    Ok(())
}

/// The largest floor acceleration a record is taken at face value with (20 g): stronger
/// shaking than any floor sees usually means the values are in other units (cm/s², mm/s²).
pub const PLAUSIBLE_PEAK_G: f64 = 20.0;

/// A warning naming the peak when a record's |ü_g| exceeds [`PLAUSIBLE_PEAK_G`].
fn implausible_peak(name: &str, time: &[f64], accel: &[[f64; 2]]) -> Option<String> {
    let (peak, k) = accel
        .iter()
        .map(|a| a[0].hypot(a[1]))
        .enumerate()
        .fold((0.0, 0), |m, (k, a)| if a > m.0 { (a, k) } else { m });
    let g = peak / crate::system::G;
    (g > PLAUSIBLE_PEAK_G).then(|| {
        format!(
            "{name}: sample {} (t = {} s) has |ü_g| = {peak:.4e} m/s² = {g:.4e} g, beyond the \
             {PLAUSIBLE_PEAK_G} g a floor sees; are the values in m/s²?",
            k + 1,
            time[k]
        )
    })
}

impl Signal for Record {
    #[inline]
    fn sample(&self, t: f64) -> [f64; 2] {
        if !self.holds(t) {
            return [0.0, 0.0];
        }
        Self::value_on(&self.segments[self.segment(t)], t)
    }
    #[inline]
    fn sample_from(&self, t: f64, hint: &LookupHint) -> [f64; 2] {
        if !self.holds(t) {
            return [0.0, 0.0];
        }
        Self::value_on(self.segment_from(t, hint), t)
    }
    fn breakpoints(&self) -> &[f64] {
        &self.time
    }
    fn duration(&self) -> f64 {
        self.time[self.time.len() - 1]
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn linear_on(&self, t0: f64, t1: f64) -> bool {
        let n = self.time.len();
        if !(t0 >= self.time[0] && t1 <= self.time[n - 1] && t0 <= t1) {
            return false;
        }
        // one segment holds both ends: no sample strictly between them
        t1 <= self.segments[self.segment(t0)].t1
    }
}

/// A signal scaled by a factor and applied at an incidence angle.
#[derive(Clone, Debug)]
pub struct Excitation<S> {
    /// The unscaled signal.
    pub signal: S,
    /// "GM scaling": the factor on the signal.
    pub scale: f64,
    /// Incidence angle α (rad).
    pub angle: f64,
    cs: [f64; 2],
    /// where this excitation's last look-up in the signal ended
    hint: LookupHint,
}

impl<S: Signal> Excitation<S> {
    /// `signal` × `scale` at incidence `angle_deg` degrees.
    /// Multiples of 90° are exact (cos 90° is 0, not 6e-17), so that symmetric loadings
    /// stay exactly symmetric.
    pub fn new(signal: S, scale: f64, angle_deg: f64) -> Self {
        let a = angle_deg.to_radians();
        let quarter = angle_deg / 90.0;
        let (c, s) = if quarter.fract() == 0.0 {
            match (quarter as i64).rem_euclid(4) {
                0 => (1.0, 0.0),
                1 => (0.0, 1.0),
                2 => (-1.0, 0.0),
                _ => (0.0, -1.0),
            }
        } else {
            (a.cos(), a.sin())
        };
        Self {
            signal,
            scale,
            angle: a,
            cs: [scale * c, scale * s],
            hint: LookupHint::default(),
        }
    }
}

impl<S: Signal> GroundMotion for Excitation<S> {
    #[inline]
    fn accel(&self, t: f64) -> [f64; 2] {
        let [x, y] = self.signal.sample_from(t, &self.hint);
        let [c, s] = self.cs;
        [c * x - s * y, s * x + c * y]
    }
    fn breakpoints(&self) -> &[f64] {
        self.signal.breakpoints()
    }
    fn duration(&self) -> f64 {
        self.signal.duration()
    }
    fn linear_on(&self, t0: f64, t1: f64) -> bool {
        self.signal.linear_on(t0, t1)
    }
}

impl<G: GroundMotion + ?Sized> GroundMotion for &G {
    fn accel(&self, t: f64) -> [f64; 2] {
        (**self).accel(t)
    }
    fn breakpoints(&self) -> &[f64] {
        (**self).breakpoints()
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
    fn linear_on(&self, t0: f64, t1: f64) -> bool {
        (**self).linear_on(t0, t1)
    }
}

impl<S: Signal + ?Sized> Signal for &S {
    fn sample(&self, t: f64) -> [f64; 2] {
        (**self).sample(t)
    }
    fn breakpoints(&self) -> &[f64] {
        (**self).breakpoints()
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
    fn name(&self) -> &str {
        (**self).name()
    }
    fn linear_on(&self, t0: f64, t1: f64) -> bool {
        (**self).linear_on(t0, t1)
    }
    fn sample_from(&self, t: f64, hint: &LookupHint) -> [f64; 2] {
        (**self).sample_from(t, hint)
    }
}

/// No ground motion (free vibration from an initial state).
#[derive(Clone, Copy, Debug, Default)]
pub struct Still;

impl GroundMotion for Still {
    fn accel(&self, _t: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
    fn duration(&self) -> f64 {
        0.0
    }
    fn linear_on(&self, _t0: f64, _t1: f64) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scaled_record_samples_the_scaled_motion() {
        let t: Vec<f64> = (0..11).map(|k| k as f64 * 0.01).collect();
        let a: Vec<[f64; 2]> = t.iter().map(|t| [t.sin(), -t]).collect();
        let r = Record::new("u", t, a, true).unwrap();
        let s = r.scaled(2.5);
        for k in 0..=40 {
            let t = 0.0025 * k as f64;
            let (x, y) = (r.sample(t), s.sample(t));
            assert!((y[0] - 2.5 * x[0]).abs() < 1e-15 && (y[1] - 2.5 * x[1]).abs() < 1e-15);
        }
        assert_eq!(s.accel[3], [2.5 * r.accel[3][0], 2.5 * r.accel[3][1]]);
    }

    #[test]
    fn look_ups_from_a_hint_find_the_segment_a_search_finds() {
        let uniform: Vec<f64> = (0..41).map(|k| k as f64 * 0.005).collect();
        let mut uneven = uniform.clone();
        uneven[7] += 0.002;
        for time in [uniform, uneven] {
            let a: Vec<[f64; 2]> = time.iter().map(|t| [(9.0 * t).sin(), t * t]).collect();
            let r = Record::new("r", time.clone(), a, true).unwrap();
            let hint = LookupHint::default();
            // samples, points between them, the ends and outside, forwards, backwards and
            // jumping about, through one hint that changes with each look-up
            let mut ts: Vec<f64> = time.clone();
            ts.extend(time.windows(2).map(|w| w[0] + 0.3 * (w[1] - w[0])));
            ts.extend([-0.01, 0.2, 0.2 + 1e-12, 0.25]);
            let n = ts.len();
            let order = (0..n)
                .chain((0..n).rev())
                .chain((0..n).map(|k| (k * 17) % n));
            for t in order.map(|k| ts[k]) {
                assert_eq!(r.sample_from(t, &hint), r.sample(t), "t = {t}");
                if r.holds(t) {
                    let by_search = &r.segments[r.segment(t)];
                    assert!(std::ptr::eq(r.segment_from(t, &hint), by_search), "t = {t}");
                }
            }
        }
    }

    #[test]
    fn interpolation_uniform_and_not() {
        let t: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let a: Vec<[f64; 2]> = t.iter().map(|t| [t * t, -t]).collect();
        let r = Record::new("u", t.clone(), a.clone(), true).unwrap();
        assert!(r.uniform_dt().is_some());
        let mut t2 = t.clone();
        t2[50] += 0.001;
        let r2 = Record::new("n", t2, a, true).unwrap();
        assert!(r2.uniform_dt().is_none());
        for k in 0..1000 {
            let x = k as f64 * 0.001 + 0.0003;
            let v = r.sample(x);
            let k0 = ((x / 0.01) as usize).min(99);
            let (t0, t1) = (k0 as f64 * 0.01, (k0 + 1) as f64 * 0.01);
            let w = (x - t0) / (t1 - t0);
            let exp = t0 * t0 + w * (t1 * t1 - t0 * t0);
            assert!((v[0] - exp).abs() < 1e-12, "{x}");
            assert!((v[1] + x).abs() < 1e-12);
            if !(0.49..=0.52).contains(&x) {
                assert!((r2.sample(x)[0] - exp).abs() < 1e-12, "{x}");
            }
        }
        // exactly on samples, and outside the record
        for k in 0..=100 {
            assert_eq!(r.sample(t[k])[1], -t[k]);
        }
        assert_eq!(r.sample(1.5), [0.0, 0.0]);
        assert_eq!(r.sample(-0.1), [0.0, 0.0]);
    }

    #[test]
    fn samples_floating_point_cannot_interpolate_between_are_errors() {
        let r = |t: Vec<f64>, a: Vec<[f64; 2]>| Record::new("r", t, a, false).unwrap_err();
        let e = r(vec![0.0, 1e-310], vec![[0.0; 2]; 2]).to_string();
        assert!(e.starts_with("invalid r: samples 1 and 2"), "{e}");
        // shifted to begin at 0, the last two samples become one, or leave floating point
        let e = r(vec![-1e20, 0.0, 1.0], vec![[0.0; 2]; 3]).to_string();
        assert!(e.contains("samples 2 and 3"), "{e}");
        assert!(
            r(vec![-1e308, 1e308], vec![[0.0; 2]; 2])
                .to_string()
                .contains("t = 0")
        );
        let e = r(vec![0.0, 1.0], vec![[1e308, 0.0], [-1e308, 0.0]]).to_string();
        assert!(
            e.contains("differ by more than floating point holds"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_samples_are_errors_naming_the_sample() {
        let t = vec![0.0, 0.01, 0.02];
        for bad in [f64::NAN, f64::INFINITY] {
            let a = vec![[0.0, 0.0], [bad, 0.0], [0.0, 0.0]];
            let e = Record::new("r.csv", t.clone(), a, false).unwrap_err();
            assert!(
                e.to_string().contains("r.csv: sample 2 is not finite"),
                "{e}"
            );
            let e =
                Record::new("r.csv", vec![0.0, bad, 0.02], vec![[0.0; 2]; 3], false).unwrap_err();
            assert!(e.to_string().contains("sample 2 is not finite"), "{e}");
        }
    }

    #[test]
    fn a_peak_beyond_twenty_g_is_a_warning_naming_it() {
        let t = vec![0.0, 0.01, 0.02];
        let r = Record::new(
            "r.csv",
            t.clone(),
            vec![[0.0, 0.0], [1e9, 0.0], [0.0, 0.0]],
            false,
        )
        .unwrap();
        assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
        let w = &r.warnings[0];
        assert!(
            w.starts_with("r.csv: sample 2 (t = 0.01 s) has |ü_g| = 1.0000e9 m/s² = 1.0194e8 g"),
            "{w}"
        );
        // 19 g is a strong floor, not a mistake; 21 g in two components is
        let a19 = 19.0 * crate::system::G;
        let r = Record::new("r", t.clone(), vec![[a19, 0.0]; 3], false).unwrap();
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        let c = 21.0 * crate::system::G / 2f64.sqrt();
        let r = Record::new("r", t, vec![[c, -c]; 3], true).unwrap();
        assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    }

    #[test]
    fn scale_and_angle() {
        let r = Record::new("u", vec![0.0, 1.0], vec![[2.0, 0.0], [2.0, 0.0]], false).unwrap();
        let e = Excitation::new(&r, 0.5, 90.0);
        let a = e.accel(0.3);
        assert!(a[0] == 0.0 && (a[1] - 1.0).abs() < 1e-15);
        assert_eq!(Excitation::new(&r, 1.0, -90.0).accel(0.0), [0.0, -2.0]);
        assert_eq!(Excitation::new(&r, 1.0, 180.0).accel(0.0), [-2.0, 0.0]);
        let e = Excitation::new(&r, 1.0, 30.0);
        let a = e.accel(0.3);
        assert!((a[0] - 2.0 * 30f64.to_radians().cos()).abs() < 1e-15);
        assert!((a[1] - 2.0 * 30f64.to_radians().sin()).abs() < 1e-15);
        // biaxial records rotate as vectors
        let b = Record::new("b", vec![0.0, 1.0], vec![[1.0, 2.0], [1.0, 2.0]], true).unwrap();
        let a = Excitation::new(&b, 1.0, 90.0).accel(0.5);
        assert!((a[0] + 2.0).abs() < 1e-15 && (a[1] - 1.0).abs() < 1e-15);
    }
}

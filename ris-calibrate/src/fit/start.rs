//! A start read from the record itself: the slope from the period of the free
//! oscillation at its measured amplitude, the damping by a line search on the first
//! cycles, and the length of those first cycles for the continuation's first stage.
//!
//! In pure translation the platform of an RIS rides on balls at r = u/2 between two equal
//! bowls, so it rises 2η(u/2) and obeys ü = −g η'(u/2). A half cycle of amplitude A then
//! lasts
//! $$T_{1/2}(A; s) = 2\int_0^A \frac{du}{\sqrt{2\,(V(A) - V(u))}},\qquad V(u) = 2g\,\eta(u/2),$$
//! which in the cone alone is the familiar T = 4√(2A/(g s)). Each measured half cycle
//! (between successive extrema of the displacement along its principal direction, at
//! their mean amplitude) gives one slope by inverting T_{1/2} with the system's own R and
//! r_o; the estimate is the median over the first five half cycles (later the motion
//! shares its energy with rotation and no longer swings like one platform). Damping
//! shortens the half cycles a little (the amplitude falls within each): the estimate lands
//! within a few per cent, well inside the basin of a fit of the first cycles.

use super::Problem;
use super::evaluate::Target;
use crate::params::{Kind, Param};
use crate::record::{Channel, GRAVITY};
use ris_core::System;

/// Alternating extrema (time, value) of a channel, found with hysteresis.
#[derive(Clone, Debug, Default)]
pub(crate) struct Oscillation {
    /// The channel they were read from (the nearer of the pair, for a projection).
    pub channel: Option<Channel>,
    /// Times and values of the extrema, alternating in sign of the swing.
    pub extrema: Vec<(f64, f64)>,
    /// The last time the table input exceeds a tenth of its peak (s): before it, total
    /// accelerations carry the table's own.
    pub input_active_until: f64,
}

/// A centred moving average over `w` samples (edges averaged over what exists).
fn smooth(y: &[f64], w: usize) -> Vec<f64> {
    let h = w / 2;
    let mut prefix = vec![0.0; y.len() + 1];
    for (i, v) in y.iter().enumerate() {
        prefix[i + 1] = prefix[i] + v;
    }
    (0..y.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h + 1).min(y.len()));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// Extrema of `y` (times `t`) that stand out of the noise: a maximum is taken once the
/// signal has fallen `band` below it, and so on alternately.
fn extrema(t: &[f64], y: &[f64], band: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    // the first swing away from the starting value sets the direction
    let Some(first) = y.iter().position(|v| (v - y[0]).abs() > band) else {
        return out;
    };
    let mut rising = y[first] > y[0];
    let mut best = (t[first], y[first]);
    for (&ti, &yi) in t.iter().zip(y).skip(first) {
        if rising && yi > best.1 || !rising && yi < best.1 {
            best = (ti, yi);
        } else if (yi - best.1).abs() > band {
            out.push(best);
            rising = !rising;
            best = (ti, yi);
        }
    }
    out
}

/// A problem's motion along its principal direction: the pair (ux, uy), else (ax_g, ay_g),
/// projected on the direction it moves most (a pulse at an angle moves the array along
/// that angle, and one component alone would show a fraction of the amplitude), with the
/// pair's noise σ. None without channels.
fn principal_motion(pr: &Problem, window: (usize, usize)) -> Option<(Channel, Vec<f64>, f64)> {
    let (i0, i1) = window;
    for (cx, cy) in [(Channel::Ux, Channel::Uy), (Channel::AxG, Channel::AyG)] {
        let (x, y) = (pr.record.channel(cx), pr.record.channel(cy));
        let (x, y, sigma) = match (x, y) {
            (Some(x), Some(y)) => (&x[i0..i1], &y[i0..i1], pr.noise[&cx].max(pr.noise[&cy])),
            (Some(x), None) => (&x[i0..i1], &x[i0..i1][..0], pr.noise[&cx]),
            (None, Some(y)) => (&y[i0..i1][..0], &y[i0..i1], pr.noise[&cy]),
            (None, None) => continue,
        };
        if y.is_empty() {
            return Some((cx, x.to_vec(), sigma));
        }
        if x.is_empty() {
            return Some((cy, y.to_vec(), sigma));
        }
        // the principal axis of the (x, y) cloud about the rest position
        let (sxx, syy, sxy) = x.iter().zip(y).fold((0.0, 0.0, 0.0), |(a, b, c), (u, v)| {
            (a + u * u, b + v * v, c + u * v)
        });
        let phi = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let (c, s) = (phi.cos(), phi.sin());
        let along = x.iter().zip(y).map(|(u, v)| c * u + s * v).collect();
        return Some((if c.abs() >= s.abs() { cx } else { cy }, along, sigma));
    }
    None
}

/// The oscillation of the record that moves most, along its principal direction.
pub(crate) fn oscillation(t: &Target) -> Oscillation {
    let mut best: Option<(f64, usize, Channel, Vec<f64>, f64)> = None;
    for (k, pr) in t.problems.iter().enumerate() {
        let Some((c, y, sigma)) = principal_motion(pr, t.windows[k]) else {
            continue;
        };
        let range = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let disp = matches!(c, Channel::Ux | Channel::Uy);
        let score = range / sigma + if disp { 1e12 } else { 0.0 };
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, k, c, y, sigma));
        }
    }
    let Some((_, k, c, y, sigma)) = best else {
        return Oscillation::default();
    };
    let time = &t.problems[k].record.time[t.windows[k].0..t.windows[k].1];
    if time.len() < 8 {
        return Oscillation::default();
    }
    let dt = (time[time.len() - 1] - time[0]) / (time.len() - 1) as f64;
    let w = ((0.01 / dt).round() as usize).max(1);
    let ys = smooth(&y, w);
    let peak = ys.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let band = (6.0 * sigma / (w as f64).sqrt()).max(0.02 * peak);
    let input = &t.problems[k].record.input;
    let peak_input = input
        .accel
        .iter()
        .fold(0.0f64, |m, a| m.max(a[0].hypot(a[1])));
    let input_active_until = input
        .accel
        .iter()
        .rposition(|a| a[0].hypot(a[1]) > 0.1 * peak_input)
        .map_or(0.0, |i| input.time[i]);
    Oscillation {
        channel: Some(c),
        extrema: extrema(time, &ys, band),
        input_active_until,
    }
}

/// The half period of the two-bowl translation at amplitude `a` (m), Eq. above.
pub(crate) fn half_period(sys: &System, a: f64) -> f64 {
    let bowl = sys.bowl.bowl();
    let v = |u: f64| 2.0 * GRAVITY * bowl.height(0.5 * u);
    let va = v(a);
    // u = A(1 − w²) removes the end singularity; midpoint rule in w
    let n = 400;
    let mut sum = 0.0;
    for i in 0..n {
        let w = (i as f64 + 0.5) / n as f64;
        let u = a * (1.0 - w * w);
        sum += 2.0 * a * w / (2.0 * (va - v(u))).max(f64::MIN_POSITIVE).sqrt();
    }
    2.0 * sum / n as f64
}

/// The slope whose half period at amplitude `a` is `half`, within [lo, hi].
fn invert_half_period(sys: &System, a: f64, half: f64, lo: f64, hi: f64) -> f64 {
    let mut s = sys.clone();
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        s.bowl.slope = mid;
        // steeper cones swing faster
        if half_period(&s, a) > half {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// How many half cycles the slope is read from.
const FIRST_HALF_CYCLES: usize = 5;

/// The slope read from the record's first half cycles, if it has any in the cone.
pub(crate) fn slope_from_periods(
    sys: &System,
    osc: &Oscillation,
    bounds: (f64, f64),
) -> Option<f64> {
    let channel = osc.channel?;
    let (lo, hi) = (bounds.0.max(1e-3), bounds.1.min(1.0));
    if !(lo < hi) {
        return None;
    }
    let mut slopes: Vec<f64> = match channel {
        // the first half cycles: later the motion shares its energy with rotation and
        // the other bearings' modes, and no longer swings like one platform
        Channel::Ux | Channel::Uy => osc
            .extrema
            .windows(2)
            .take(FIRST_HALF_CYCLES)
            .filter_map(|w| {
                let a = 0.5 * (w[0].1.abs() + w[1].1.abs());
                // beyond the lip the half cycle holds impacts; near the centre, noise
                let within = a < 2.0 * sys.bowl.lip_radius_m && a > 0.2 * sys.bowl.lip_radius_m;
                within.then(|| invert_half_period(sys, a, w[1].0 - w[0].0, lo, hi))
            })
            .collect(),
        // accelerations: the cone's plateau |a| ≈ g s/√(1 + s²) at the swings' extremes
        _ => osc
            .extrema
            .iter()
            .filter(|e| e.0 > osc.input_active_until)
            .take(FIRST_HALF_CYCLES)
            .map(|e| {
                let a = e.1.abs().min(0.99);
                (a / (1.0 - a * a).sqrt()).clamp(lo, hi)
            })
            .collect(),
    };
    if slopes.is_empty() {
        return None;
    }
    slopes.sort_by(|a, b| a.total_cmp(b));
    Some(slopes[slopes.len() / 2])
}

/// The damping scale minimising the cost over `t` with the other parameters at `p`, by
/// golden-section search in log(scale) over a factor of ten either side of `p[k]`, to about
/// ±10% (a start needs no more).
pub(crate) fn damping_by_line_search(t: &Target, p: &[f64], k: usize, evals: &mut usize) -> f64 {
    let q: &Param = &t.params[k];
    debug_assert_eq!(q.kind, Kind::DampingScale);
    let d0 = p[k].max(1e-3);
    let lo = (d0 / 10.0).max(q.lower).max(1e-6).ln();
    let hi = (d0 * 10.0).min(q.upper).ln();
    if !(lo < hi) {
        return p[k];
    }
    let mut cost = |x: f64| {
        let mut trial = p.to_vec();
        trial[k] = x.exp();
        t.cost(&trial, evals).unwrap_or(f64::INFINITY)
    };
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let (mut x1, mut x2) = (b - phi * (b - a), a + phi * (b - a));
    let (mut f1, mut f2) = (cost(x1), cost(x2));
    for _ in 0..8 {
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - phi * (b - a);
            f1 = cost(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + phi * (b - a);
            f2 = cost(x2);
        }
    }
    (if f1 <= f2 { x1 } else { x2 }).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_half_period_is_the_cones_far_from_the_centre_and_the_spheres_near_it() {
        let sys = System::with_cabinets(1);
        let s = sys.bowl.slope;
        // deep in the cone: 4√(2A/(g s)) / 2, longer by the time spent in the sphere
        let a = 0.15;
        let cone = 2.0 * (2.0 * a / (GRAVITY * s)).sqrt();
        let h = half_period(&sys, a);
        assert!(h > cone && h < 1.06 * cone, "{h} vs {cone}");
        // small amplitude: the sphere's 2π√(2R/g) / 2
        let sphere = std::f64::consts::PI * (2.0 * sys.bowl.radius_m / GRAVITY).sqrt();
        let h = half_period(&sys, 1e-3);
        assert!((h / sphere - 1.0).abs() < 1e-3, "{h} vs {sphere}");
        // and inverting gives the slope back
        let got = invert_half_period(&sys, 0.1, half_period(&sys, 0.1), 0.02, 0.3);
        assert!((got / s - 1.0).abs() < 1e-9, "{got}");
    }

    #[test]
    fn extrema_alternate_and_ignore_noise() {
        let t: Vec<f64> = (0..4000).map(|k| k as f64 * 0.005).collect();
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, x)| {
                (-0.1 * x).exp() * (std::f64::consts::PI * x).cos()
                    + 0.01 * ((k * 7919 % 13) as f64 / 13.0 - 0.5)
            })
            .collect();
        let e = extrema(&t, &smooth(&y, 3), 0.05);
        assert!(e.len() >= 18, "{}", e.len());
        for w in e.windows(2) {
            assert!(w[0].1.signum() != w[1].1.signum(), "{w:?}");
            // the noise moves a flat top by up to √(2δ/(Aπ²)) ≈ 0.06
            assert!((w[1].0 - w[0].0 - 1.0).abs() < 0.1, "{w:?}");
        }
    }
}

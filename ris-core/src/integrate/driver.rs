//! The integration loop every method shares: steps end on breakpoints and on the bowl's
//! kinks, observers see each accepted step, failures say where and why.
//!
//! Kinks: the problem's kink functions g_k(y) change sign where the right-hand side's
//! derivative jumps (for the RIS, where a ball crosses r = R sin(atan s) or r = r_o). After
//! each accepted step the driver checks their signs against the last ones; on a change it
//! locates the earliest root t* on the step's dense output (Illinois) and restarts the
//! method there, so that the next step begins on the kink and none continues across it.
//! Explicit methods redo the step from t₀ to end exactly on t* (their interpolant is
//! inaccurate inside a step whose stages straddle the kink), unless the kinks it crossed
//! cost at most [`StepSettings::kink_error`] of its tolerance by the problem's bound on
//! their jump ([`OdeProblem::kink_jump`], [`Stepper::kink_weights`]), or the step's error
//! estimate is within [`StepSettings::kink_redo_error`] of its tolerance: the step is then
//! kept whole without locating the root. With bounded kinks, each step is also aimed at
//! the earliest crossing the last step's interpolant predicts inside it, so that the
//! crossing lands within a hair of its end. Implicit methods keep the step up to t* on their interpolant (observers see
//! [t₀, t*]). When a
//! step is rejected and its trial end lies across a kink, the retry is aimed at the
//! crossing predicted by linear interpolation of g, instead of shrinking blindly. A
//! function whose root lies at the very start of a step is treated as already crossed (a
//! ball resting on a boundary does not stall the integration).

use super::{Bernstein, DenseOutput, Observer, OdeProblem, Outcome, Stats, StepSettings};
use crate::error::{Error, Result};

/// What one attempted step came to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Attempt {
    /// Accepted; the stepper now stands at the step's end. `h_next` is the proposed size.
    Accepted {
        /// Proposed next step size.
        h_next: f64,
    },
    /// Rejected; the stepper has not moved. `h_next` is the size to retry with.
    Rejected {
        /// Step size to retry with.
        h_next: f64,
    },
}

/// One integration method, stepping under the control of [`drive`].
pub trait Stepper {
    /// The method's full name, as reported in outputs.
    fn method_name(&self) -> &'static str;
    /// Checks the settings against the problem and sets up what depends on its declared
    /// structure (the implicit methods' linear solvers); [`drive`] calls it once, before
    /// [`Stepper::begin`]. Without it the implicit methods solve with dense LU.
    fn prepare<P: OdeProblem + ?Sized>(&mut self, _p: &P) -> Result<()> {
        Ok(())
    }
    /// Begins at (t0, y0); returns the first step size to try.
    fn begin<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        stats: &mut Stats,
    ) -> f64;
    /// Attempts one step of size h ending at t_new (= t + h, given exactly so that steps
    /// land on breakpoints).
    fn attempt<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        h: f64,
        t_new: f64,
        stats: &mut Stats,
    ) -> Attempt;
    /// The last accepted step.
    fn dense(&self) -> &dyn DenseOutput;
    /// Builds each accepted step's interpolant for its leading `m` components only (what
    /// the observer reads, [`Observer::dense_components`]); [`drive`] asks for the rest
    /// with [`Stepper::complete_dense`] before it reads them. By default every component
    /// is built.
    fn limit_dense(&mut self, _m: usize) {}
    /// Builds the rest of the last accepted step's interpolant ([`Stepper::limit_dense`]).
    fn complete_dense(&mut self) {}
    /// Restarts at (t, y) inside the last accepted step (after a kink located there): the
    /// method's memory of the step beyond t is dropped.
    fn restart_at<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, y: &[f64], stats: &mut Stats);
    /// The end state of the last attempt, accepted or not (used to see whether a rejected
    /// step crossed a kink).
    fn trial_state(&self) -> &[f64];
    /// The right-hand side's derivative jumped at the current point (a kink was crossed):
    /// stale Jacobians and factorisations must go.
    fn kink_crossed(&mut self) {}
    /// Whether a step that ran across a kink is redone to end on it (true), or kept up to
    /// the kink on its own interpolant (false). An explicit Runge–Kutta interpolant is
    /// inaccurate inside a step whose stages straddle a kink (Dormand–Prince's d_max was off
    /// by 1e-4 relative at rtol 1e-6); collocation and Rosenbrock interpolants are not.
    fn redo_at_kinks(&self) -> bool {
        false
    }
    /// How much of a step's quadrature can see the right-hand side's other branch when a
    /// kink lies at `frac` of it (0 its start, 1 its end): [before, after], the sums of
    /// |b_i| over the stages at or before the kink and at or after it, each plus the share
    /// of the exact integral on that side (½ frac, ½ (1 − frac)). Asked only of methods
    /// that [redo steps at kinks](Stepper::redo_at_kinks), for
    /// [`StepSettings::kink_error`]; by default [3, 3], more than the sum of |b_i| plus ½
    /// of any explicit Runge–Kutta pair ris ships (Dormand–Prince's largest is 2.14).
    fn kink_weights(&self, _frac: f64) -> [f64; 2] {
        [3.0, 3.0]
    }
    /// The scaled error estimate of the last accepted step (at most 1 when accepted; by
    /// default infinite, unknown), against which [`StepSettings::kink_redo_error`] decides
    /// whether a step across a kink is redone.
    fn last_error(&self) -> f64 {
        f64::INFINITY
    }
    /// The current time.
    fn t(&self) -> f64;
    /// The current state.
    fn y(&self) -> &[f64];
}

/// The side of its root a kink function's value is on: 1, −1, or 0 on the root (and for
/// NaN). Sides are kept as floats, so that the loops over every function compare without
/// conversions and vectorise.
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Whether a kink function on reference side `r` (0: none yet) went from `g0`, not across,
/// to `g1`, strictly across: `r ≠ 0`, sign(g1) = −r and sign(g0) ≠ −r, without branches
/// (every step asks it of every function).
#[inline]
fn crossed_against(r: f64, g0: f64, g1: f64) -> bool {
    (r * g1 < 0.0) & !(r * g0 < 0.0)
}

/// Integrates from (t0, y0) to t_end with stepper `s`, under the tolerances' check, step
/// limit, step budget and kink setting of `params` (the method's own [`StepSettings`]).
pub fn drive<S, P, O>(
    s: &mut S,
    p: &P,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    params: &StepSettings,
    observer: &mut O,
) -> Result<Outcome>
where
    S: Stepper + ?Sized,
    P: OdeProblem + ?Sized,
    O: Observer + ?Sized,
{
    let n = p.dim();
    params.tol.validate(n)?;
    if !(params.kink_redo_error >= 0.0 && params.kink_redo_error.is_finite()) {
        return Err(Error::invalid(
            "kink_redo_error",
            format!(
                "must be finite and at least 0, got {}",
                params.kink_redo_error
            ),
        ));
    }
    if !(params.kink_error >= 0.0 && params.kink_error.is_finite()) {
        return Err(Error::invalid(
            "kink_error",
            format!("must be finite and at least 0, got {}", params.kink_error),
        ));
    }
    if y0.len() != n {
        return Err(Error::invalid(
            "initial state",
            format!("need {n} values, got {}", y0.len()),
        ));
    }
    s.prepare(p)?;
    s.limit_dense(observer.dense_components());
    let method = s.method_name();
    let mut stats = Stats::default();
    observer.start(t0, y0);
    if t_end <= t0 {
        return Ok(Outcome {
            stats,
            t: t0,
            y: y0.to_vec(),
        });
    }
    let fail = |e: Error, t: f64, y: &[f64]| {
        let d = p.describe(t, y);
        if d.is_empty() { e } else { e.with_detail(&d) }
    };
    let mut h = s.begin(p, t0, y0, &mut stats).min(params.h_max);
    let mut kinks = Kinks::new(p, if params.kinks { p.n_kinks() } else { 0 }, t0, y0);
    // kinks with a bound on their jump may be run across by explicit steps (asked again
    // each step: the automatic method switches between explicit and implicit)
    let bounded_kinks = params.kinks && params.kink_error > 0.0 && params.fixed_step.is_none();
    let mut y_buf = vec![0.0; n];
    let mut y_start = vec![0.0; n];
    let mut t = t0;
    let bps = p.breakpoints();
    let in_span = bps.partition_point(|b| *b <= t_end) - bps.partition_point(|b| *b <= t0);
    let max_steps = params.step_budget(t_end - t0, in_span);
    let mut next_bp = bps.partition_point(|b| *b <= t0);
    let mut progress = Progress::new(t0, t_end);
    while t < t_end {
        let attempts = stats.steps + stats.rejected;
        if attempts >= max_steps {
            return Err(fail(
                Error::TooManySteps {
                    method: method.into(),
                    t,
                    max_steps,
                    detail: String::new(),
                },
                t,
                s.y(),
            ));
        }
        if let Some(advanced) = progress.stalled(attempts, t) {
            return Err(fail(
                Error::NoProgress {
                    method: method.into(),
                    t,
                    attempts: Progress::WINDOW,
                    advanced,
                    h,
                    detail: String::new(),
                },
                t,
                s.y(),
            ));
        }
        // a breakpoint within a hair of the current time is behind it (a step that short
        // would underflow), and one within a hair of the end is the end
        while next_bp < bps.len() && bps[next_bp] <= t + hair(t) {
            next_bp += 1;
        }
        let limit = match bps.get(next_bp) {
            Some(&b) if b < t_end - hair(t_end) => b,
            _ => t_end,
        };
        let h_wanted = h.min(params.h_max);
        let (h_step, hits) = if t + 1.01 * h_wanted >= limit {
            (limit - t, true)
        } else {
            (h_wanted, false)
        };
        if !(h_step > hair(t)) {
            return Err(fail(
                Error::StepSizeUnderflow {
                    method: method.into(),
                    t,
                    h: h_step,
                    detail: String::new(),
                },
                t,
                s.y(),
            ));
        }
        // aim the step at a bounded kink predicted inside it, so that it ends within a
        // hair of the crossing and is kept
        let aimed = if bounded_kinks
            && s.redo_at_kinks()
            && stats.steps > 0
            && s.dense().t() == t
            && kinks.near(h_step)
        {
            s.complete_dense();
            kinks.predict(
                p,
                |frac| s.kink_weights(frac),
                s.dense(),
                h_step,
                &params.tol,
                params.kink_error,
                &mut y_buf,
            )
        } else {
            None
        };
        // an aimed end too close to the start or to the planned end would leave a sliver
        let planned_end = if hits { limit } else { t + h_step };
        let aimed = aimed.filter(|ta| {
            ta - t > 1e3 * hair(t) && planned_end - ta > (0.01 * h_step).max(1e3 * hair(*ta))
        });
        let (h_step, hits, t_new) = match aimed {
            Some(ta) => (ta - t, true, ta),
            None => (h_step, hits, if hits { limit } else { t + h_step }),
        };
        match s.attempt(p, h_step, t_new, &mut stats) {
            Attempt::Rejected { h_next } => {
                stats.rejected += 1;
                h = kinks.aim_retry(p, t_new, s.trial_state(), h_step, h_next);
            }
            Attempt::Accepted { h_next } => {
                if !s.y().iter().all(|v| v.is_finite()) {
                    return Err(fail(
                        Error::NonFinite {
                            method: method.into(),
                            t: t_new,
                            detail: String::new(),
                        },
                        t,
                        s.dense().y_prev(),
                    ));
                }
                if let Some(detail) = p.leaves_domain(t_new, s.y()) {
                    return Err(Error::OutsideDomain {
                        method: method.into(),
                        t: t_new,
                        detail,
                    });
                }
                stats.steps += 1;
                kinks.measure(p, t_new, s.y());
                // a step well within its tolerance is kept whole across mild kinks when the
                // settings allow: locating and redoing them would only add work
                let kept = (params.kink_redo_error > 0.0
                    && s.redo_at_kinks()
                    && s.last_error() <= params.kink_redo_error)
                    .then(|| kinks.crossed(p))
                    .filter(|c| *c != Crossed::Strong);
                if kept == Some(Crossed::Mild) {
                    stats.kink_events += 1;
                }
                // a step whose crossings cost little by their bounds is kept whole too
                let kept = kept.or_else(|| {
                    let d = s.dense();
                    let keep = bounded_kinks
                        && s.redo_at_kinks()
                        && kinks.bounded_crossings(
                            p,
                            |frac| s.kink_weights(frac),
                            d.y_prev(),
                            d.y(),
                            h_step,
                            &params.tol,
                            params.kink_error,
                        );
                    keep.then(|| {
                        stats.kink_events += 1;
                        Crossed::Mild
                    })
                });
                let crossing = match kept {
                    Some(_) => None,
                    None if kinks.any_crossed => {
                        s.complete_dense();
                        kinks.earliest_crossing(p, s.dense(), &mut y_buf)
                    }
                    None => None,
                };
                let (flow, t_reached, h_next) = match crossing {
                    Some(tk) if tk < t_new && s.redo_at_kinks() => {
                        // the step's stages ran past the kink: redo it from its start so
                        // that it ends exactly on the kink
                        let t_start = t;
                        y_start.copy_from_slice(s.dense().y_prev());
                        s.restart_at(p, t_start, &y_start, &mut stats);
                        stats.steps -= 1;
                        stats.rejected += 1;
                        match s.attempt(p, tk - t_start, tk, &mut stats) {
                            Attempt::Accepted { .. } => {
                                stats.steps += 1;
                                let flow = observer.step(s.dense());
                                kinks.cross(p, tk, s.y());
                                stats.kink_events += 1;
                                // the redone step ends on the kink: no restart needed (f is
                                // continuous there, only its derivative jumps)
                                s.kink_crossed();
                                // the discarded full step measured the solution's scale; the
                                // redo, often short, would only shrink the next step
                                (flow, tk, h_next)
                            }
                            Attempt::Rejected { h_next } => {
                                // rare: go on from the step's start with a shorter step
                                stats.rejected += 1;
                                h = h_next.min(0.5 * (tk - t_start));
                                continue;
                            }
                        }
                    }
                    Some(tk) if tk < t_new => {
                        // keep the step up to the kink and start again there
                        s.dense().interpolate(tk, &mut y_buf);
                        let flow = observer.step(&Truncated {
                            inner: s.dense(),
                            t: tk,
                            y: &y_buf,
                        });
                        kinks.cross(p, tk, &y_buf);
                        stats.kink_events += 1;
                        s.restart_at(p, tk, &y_buf, &mut stats);
                        s.kink_crossed();
                        (flow, tk, h_next)
                    }
                    _ => {
                        let flow = observer.step(s.dense());
                        kinks.advance(t_new);
                        (flow, t_new, h_next)
                    }
                };
                t = t_reached;
                if flow.is_break() {
                    break;
                }
                // a step shortened to land on a limit says little about the next one
                h = if hits && t_reached == t_new {
                    h_next.max(h_wanted.min(10.0 * h_next))
                } else {
                    h_next
                };
            }
        }
    }
    Ok(Outcome {
        stats,
        t,
        y: s.y().to_vec(),
    })
}

/// The shortest step that can be taken at time t: shorter ones underflow (t + h rounds to
/// t, or nearly).
fn hair(t: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(1e-300)
}

/// Watches for a step size that has collapsed without reaching underflow: every
/// [`Progress::WINDOW`] attempts, time must have advanced by at least
/// [`Progress::MIN_ADVANCE`] of the span. A sound run, even through a stiff impact,
/// advances by many orders of magnitude more; a collapsed one is stopped within
/// milliseconds instead of at the step budget.
struct Progress {
    min_advance: f64,
    window_attempts: usize,
    window_t: f64,
}

impl Progress {
    /// Attempts (accepted and rejected steps) per check.
    const WINDOW: usize = 10_000;
    /// The least advance per window, as a fraction of the span.
    const MIN_ADVANCE: f64 = 1e-8;

    fn new(t0: f64, t_end: f64) -> Self {
        Self {
            min_advance: Self::MIN_ADVANCE * (t_end - t0),
            window_attempts: 0,
            window_t: t0,
        }
    }

    /// At `attempts` attempts and time `t`: the advance over the last window when it fell
    /// short.
    fn stalled(&mut self, attempts: usize, t: f64) -> Option<f64> {
        if attempts < self.window_attempts + Self::WINDOW {
            return None;
        }
        let advanced = t - self.window_t;
        if advanced < self.min_advance {
            return Some(advanced);
        }
        self.window_attempts = attempts;
        self.window_t = t;
        None
    }
}

/// An accepted step cut short at a kink: observers see it end at `t`.
struct Truncated<'a> {
    inner: &'a dyn DenseOutput,
    t: f64,
    y: &'a [f64],
}

impl DenseOutput for Truncated<'_> {
    fn t_prev(&self) -> f64 {
        self.inner.t_prev()
    }
    fn t(&self) -> f64 {
        self.t
    }
    fn y_prev(&self) -> &[f64] {
        self.inner.y_prev()
    }
    fn y(&self) -> &[f64] {
        self.y
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        self.inner.interpolate(t, out);
    }
    fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
        self.inner.interpolate_derivative(t, out);
    }
    fn interpolate_range(&self, t: f64, range: std::ops::Range<usize>, out: &mut [f64]) {
        self.inner.interpolate_range(t, range, out);
    }
    fn bernstein(&self, k: usize) -> Option<Bernstein> {
        // the whole step's enclosure encloses the part kept
        self.inner.bernstein(k)
    }
    fn bernstein_each(&self, ks: &[usize], out: &mut [Bernstein]) -> bool {
        self.inner.bernstein_each(ks, out)
    }
}

/// The side each kink function is on after a step, from its values `g` there, into the
/// reference signs `sides`: kept where it is on its root. (Two selects, not a branch, and
/// `sides` an argument of its own, apart from `g`: the loop vectorises without run-time
/// overlap checks.)
fn take_sides(sides: &mut [f64], g: &[f64]) {
    for (r, v) in sides.iter_mut().zip(g) {
        let kept = if *v > 0.0 { 1.0 } else { *r };
        *r = if *v < 0.0 { -1.0 } else { kept };
    }
}

/// Which kinks a step crossed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Crossed {
    /// None.
    None,
    /// Only mild ones ([`OdeProblem::kink_is_mild`]).
    Mild,
    /// At least one that is not mild.
    Strong,
}

/// The kink functions' reference signs (the side of each kink the state is on) and values,
/// with the scratch for locating their roots, all sized once: following the kinks does not
/// allocate. With no kink functions every method is a no-op.
struct Kinks {
    /// Reference sign per function (0 until the state leaves its root).
    g_ref: Vec<f64>,
    /// Values at the current point.
    g_start: Vec<f64>,
    /// Values at the end of the last accepted step (or at the kink it was cut at).
    g_end: Vec<f64>,
    /// Values at a rejected trial's end, or at a step's predicted end.
    g_trial: Vec<f64>,
    /// Values at the point before the current one, and the times of both: the chord
    /// [`Self::predict`] filters with.
    g_prev: Vec<f64>,
    t_prev: f64,
    t_start: f64,
    /// Whether the measured step crossed any function against its reference sign.
    any_crossed: bool,
    roots: Vec<(f64, usize)>,
    /// the crossed functions in the order their roots are solved for
    order: Vec<(f64, usize)>,
    crossed: Vec<usize>,
    before: Vec<f64>,
    /// Kinks crossed at a step's start that [`Self::earliest_crossing`] passes over, with
    /// their costs ([`Self::bounded_crossings`]).
    at_start: Vec<(usize, f64)>,
}

impl Kinks {
    fn new<P: OdeProblem + ?Sized>(p: &P, nk: usize, t0: f64, y0: &[f64]) -> Self {
        let mut k = Self {
            g_ref: vec![0.0; nk],
            g_start: vec![0.0; nk],
            g_end: vec![0.0; nk],
            g_trial: vec![0.0; nk],
            g_prev: vec![0.0; nk],
            t_prev: t0,
            t_start: t0,
            any_crossed: false,
            roots: Vec::with_capacity(nk),
            order: Vec::with_capacity(nk),
            crossed: Vec::with_capacity(nk),
            before: Vec::with_capacity(nk),
            at_start: Vec::with_capacity(nk),
        };
        if nk > 0 {
            p.kinks(t0, y0, &mut k.g_start);
            for (r, g) in k.g_ref.iter_mut().zip(&k.g_start) {
                *r = sign(*g);
            }
        }
        k
    }

    /// `h_next` after a rejected step, shortened to aim the retry at a kink the trial
    /// (ending at `t_new` in `trial`) ran across, as linear interpolation of g predicts.
    fn aim_retry<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        t_new: f64,
        trial: &[f64],
        h_step: f64,
        mut h_next: f64,
    ) -> f64 {
        if self.g_ref.is_empty() {
            return h_next;
        }
        p.kinks(t_new, trial, &mut self.g_trial);
        for k in 0..self.g_ref.len() {
            let (g0, g1, r) = (self.g_start[k], self.g_trial[k], self.g_ref[k]);
            if crossed_against(r, g0, g1) && g0 != g1 {
                let frac = (g0 / (g0 - g1)).clamp(0.0, 1.0);
                let aim = 1.02 * frac * h_step;
                if aim > 1e-3 * h_step {
                    h_next = h_next.min(aim);
                }
            }
        }
        h_next
    }

    /// The kink functions at the end (`t_end`, `y_end`) of the step just accepted, which
    /// [`Self::crossed`], [`Self::earliest_crossing`] and [`Self::advance`] compare with
    /// their values at its start.
    fn measure<P: OdeProblem + ?Sized>(&mut self, p: &P, t_end: f64, y_end: &[f64]) {
        self.at_start.clear();
        if !self.g_ref.is_empty() {
            p.kinks(t_end, y_end, &mut self.g_end);
        }
        self.any_crossed = (self.g_ref.iter().zip(&self.g_start).zip(&self.g_end))
            .fold(false, |any, ((r, g0), g1)| {
                any | crossed_against(*r, *g0, *g1)
            });
    }

    /// Which kink functions crossed zero against their reference signs in the measured
    /// step, without locating where.
    fn crossed<P: OdeProblem + ?Sized>(&self, p: &P) -> Crossed {
        // the measure found none (the same test on the same values): most steps
        if !self.any_crossed {
            return Crossed::None;
        }
        let mut crossed = Crossed::None;
        for k in 0..self.g_ref.len() {
            let (r, g0, g1) = (self.g_ref[k], self.g_start[k], self.g_end[k]);
            if crossed_against(r, g0, g1) {
                if !p.kink_is_mild(k) {
                    return Crossed::Strong;
                }
                crossed = Crossed::Mild;
            }
        }
        crossed
    }

    /// After an accepted step, [measured](Self::measure), with dense output `d`: the
    /// earliest time t* in it where kink functions cross zero against their reference
    /// signs, with every function whose root lies within a hair of t* kept for
    /// [`Self::cross`]. A root at the very start of the step is ignored (the function is
    /// treated as already across), and so are the kinks [`Self::bounded_crossings`] passed
    /// over. Roots are found by the Illinois method on the dense
    /// output, evaluating only the function concerned, to 1e-10 of the step; `y` is
    /// scratch for the interpolated state.
    fn earliest_crossing<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        d: &dyn DenseOutput,
        y: &mut [f64],
    ) -> Option<f64> {
        if !self.any_crossed {
            return None;
        }
        let (g_ref, g_start, g_end) = (&self.g_ref, &self.g_start, &self.g_end);
        let (a, b) = (d.t_prev(), d.t());
        let tol = 1e-10 * (b - a) + 2.0 * f64::EPSILON * b.abs();
        self.roots.clear();
        self.crossed.clear();
        // the functions that crossed, earliest first by linear interpolation of g: the
        // earliest root is then usually solved for first, and each later one is dismissed
        // by one evaluation at it
        self.order.clear();
        for k in 0..g_ref.len() {
            let s = g_ref[k];
            let passed = self.at_start.iter().any(|(j, _)| *j == k);
            if crossed_against(s, g_start[k], g_end[k]) && !passed {
                let (g0, g1) = (g_start[k], g_end[k]);
                let frac = if g0 != g1 { g0 / (g0 - g1) } else { 0.0 };
                self.order.push((frac, k));
            }
        }
        self.order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let mut best = b;
        for &(_, k) in &self.order {
            let s = g_ref[k];
            let (lo, mut hi) = (a, b);
            let (g_lo, mut g_hi) = (g_start[k], g_end[k]);
            // only roots no later than the earliest so far matter
            let inputs = p.kink_inputs(k);
            let at = |t: f64, y: &mut [f64]| {
                for r in inputs.clone() {
                    d.interpolate_range(t, r, y);
                }
                p.kink(k, t, y)
            };
            if best < b {
                let gb = at(best, y);
                if sign(gb) == s {
                    continue;
                }
                hi = best;
                g_hi = gb;
            }
            let hi = illinois(at, lo, hi, g_lo, g_hi, s, tol, y);
            if hi - a > 1e-9 * (b - a) + 4.0 * f64::EPSILON * a.abs() {
                self.roots.push((hi, k));
                best = best.min(hi);
            }
        }
        if self.roots.is_empty() {
            return None;
        }
        let near = 1e-8 * (b - a);
        let roots = &self.roots;
        self.crossed
            .extend(roots.iter().filter(|r| r.0 - best <= near).map(|r| r.1));
        Some(best)
    }

    /// After a step of size `h` from y₀ to y₁, [measured](Self::measure): whether it
    /// crossed kinks, each with a bound ([`OdeProblem::kink_jump`]) and together
    /// they cost at most `budget` of the tolerance `tol` ([`StepSettings::kink_error`]),
    /// each kink placed where g's chord crosses zero, with the method's `weights` there
    /// ([`Stepper::kink_weights`]); false when none crossed, when one has no bound or when
    /// they cost more. In the last case the kinks crossed within the step's first
    /// hundredth at a cost of at most `budget` / (kinks crossed) each are kept for
    /// [`Self::earliest_crossing`] to pass over: a redo that ends on a later kink keeps
    /// them near its start, at no more than 1.2 times that cost (its step is shorter, and
    /// unless it is under a twentieth of this one they stay before the second stage).
    #[allow(clippy::too_many_arguments)]
    fn bounded_crossings<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        weights: impl Fn(f64) -> [f64; 2],
        y0: &[f64],
        y1: &[f64],
        h: f64,
        tol: &super::Tolerances,
        budget: f64,
    ) -> bool {
        self.at_start.clear();
        if !self.any_crossed {
            return false;
        }
        let mut count = 0;
        let mut spent = 0.0;
        let mut bounded = true;
        for k in 0..self.g_ref.len() {
            let (r, g0, g1) = (self.g_ref[k], self.g_start[k], self.g_end[k]);
            if !crossed_against(r, g0, g1) {
                continue;
            }
            count += 1;
            let Some(jump) = p.kink_jump(k, y1) else {
                bounded = false;
                continue;
            };
            let worst = jump.scaled(tol, y0, y1);
            let frac = g0 / (g0 - g1);
            let [before, after] = weights(frac);
            let cost_before = h * g0.abs() * before * worst;
            spent += cost_before.min(h * g1.abs() * after * worst);
            if frac < 0.01 {
                self.at_start.push((k, cost_before));
            }
        }
        if bounded && count > 0 && spent <= budget {
            return true;
        }
        let share = budget / count.max(1) as f64;
        self.at_start.retain(|(_, cost)| *cost <= share);
        false
    }

    /// Whether a kink may cross within a step of size `h` from the end of the last one, as
    /// far as the chords of the kink functions through the last two points tell: false
    /// when none crosses within two steps (no kink is near enough to extrapolate for).
    fn near(&self, h: f64) -> bool {
        if !(self.t_prev < self.t_start) {
            return true;
        }
        let reach = 2.0 * h / (self.t_start - self.t_prev);
        // the vectors cut to one length: the loop runs without bounds checks, and vectorises
        let n = self.g_ref.len();
        let (g_ref, g_start, g_prev) = (&self.g_ref[..n], &self.g_start[..n], &self.g_prev[..n]);
        (0..n).fold(false, |near, k| {
            let (s, g0) = (g_ref[k], g_start[k]);
            let ahead = g0 + (g0 - g_prev[k]) * reach;
            // on the reference side (or on the root) now, and not ahead
            near | ((s != 0.0) & !(s * g0 < 0.0) & !(s * ahead > 0.0))
        })
    }

    /// Before a step of size `h` from the end of the last one, `d`, with a kink
    /// [near](Self::near): where to end it so that
    /// the kinks it runs across stay within `budget` of the tolerance `tol`, or `None` to
    /// take it whole. The kinks predicted to cross inside it, by `d`'s interpolant
    /// extrapolated over the step, are taken in the order of their chords' roots; those
    /// whose cost at the step's start (with the method's `weights`) is at most `budget` per
    /// predicted crossing would be kept or passed over, and the first that is not becomes
    /// the step's end, at its root on the extrapolated interpolant. Kinks without a bound
    /// are not aimed at: they are located whatever the step. `y` is scratch.
    #[allow(clippy::too_many_arguments)]
    fn predict<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        weights: impl Fn(f64) -> [f64; 2],
        d: &dyn DenseOutput,
        h: f64,
        tol: &super::Tolerances,
        budget: f64,
        y: &mut [f64],
    ) -> Option<f64> {
        let (a, b) = (d.t(), d.t() + h);
        d.interpolate(b, y);
        p.kinks(b, y, &mut self.g_trial);
        self.order.clear();
        for k in 0..self.g_ref.len() {
            let (s, g0, g1) = (self.g_ref[k], self.g_start[k], self.g_trial[k]);
            if crossed_against(s, g0, g1) {
                self.order.push((g0 / (g0 - g1), k));
            }
        }
        if self.order.is_empty() {
            return None;
        }
        self.order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let share = budget / self.order.len() as f64;
        let y0 = d.y();
        for &(frac, k) in &self.order {
            let Some(jump) = p.kink_jump(k, y0) else {
                continue;
            };
            let worst = jump.scaled(tol, y0, y0);
            let (g0, g1) = (self.g_start[k], self.g_trial[k]);
            if h * g0.abs() * weights(frac)[0] * worst <= share {
                continue;
            }
            let inputs = p.kink_inputs(k);
            let at = |t: f64, y: &mut [f64]| {
                for r in inputs.clone() {
                    d.interpolate_range(t, r, y);
                }
                p.kink(k, t, y)
            };
            let root = illinois(at, a, b, g0, g1, self.g_ref[k], 1e-9 * h, y);
            return (root < b && root - a > 1e-6 * h).then_some(root);
        }
        None
    }

    /// The state (t, y) is on the kink found by [`Self::earliest_crossing`]: it becomes the
    /// current point, and the crossed functions take the far side even if the state lies
    /// a hair short of their root.
    fn cross<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, y: &[f64]) {
        self.before.clear();
        self.before
            .extend(self.crossed.iter().map(|k| self.g_ref[*k]));
        p.kinks(t, y, &mut self.g_end);
        self.advance(t);
        for (k, b) in self.crossed.iter().zip(&self.before) {
            self.g_ref[*k] = -b;
        }
    }

    /// The end of the last step, at `t` (no kink in it, or kinks kept), becomes the
    /// current point.
    fn advance(&mut self, t: f64) {
        take_sides(&mut self.g_ref, &self.g_end);
        std::mem::swap(&mut self.g_prev, &mut self.g_start);
        self.g_start.copy_from_slice(&self.g_end);
        (self.t_prev, self.t_start) = (self.t_start, t);
    }
}

/// The root of g in [lo, hi], where g(lo) = `g_lo` is on the reference side `s` and
/// g(hi) = `g_hi` is not, to within `tol`: the end of the final bracket off the reference
/// side. Illinois: regula falsi that halves the stale end's value. `g` evaluates the
/// function at a time, with `y` as its scratch.
#[allow(clippy::too_many_arguments)]
fn illinois(
    g: impl Fn(f64, &mut [f64]) -> f64,
    mut lo: f64,
    mut hi: f64,
    mut g_lo: f64,
    mut g_hi: f64,
    s: f64,
    tol: f64,
    y: &mut [f64],
) -> f64 {
    let mut side = 0;
    for _ in 0..60 {
        if hi - lo <= tol {
            break;
        }
        let mut tm = hi - g_hi * (hi - lo) / (g_hi - g_lo);
        if !(tm > lo && tm < hi) {
            tm = 0.5 * (lo + hi);
        }
        let gm = g(tm, y);
        if sign(gm) != s {
            hi = tm;
            g_hi = gm;
            if side == -1 {
                g_lo *= 0.5;
            }
            side = -1;
        } else {
            lo = tm;
            g_lo = gm;
            if side == 1 {
                g_hi *= 0.5;
            }
            side = 1;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::super::{Dopri5, Dopri5Settings, Integrator, NoObserver};
    use super::*;

    /// y' = 1, with breakpoints `spacing` apart for the first `count` of them: each ends a
    /// step, as a record's samples do.
    struct DenseBreakpoints {
        breakpoints: Vec<f64>,
    }

    impl DenseBreakpoints {
        fn new(spacing: f64, count: usize) -> Self {
            Self {
                breakpoints: (1..=count).map(|k| k as f64 * spacing).collect(),
            }
        }
    }

    impl OdeProblem for DenseBreakpoints {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, _y: &[f64], dy: &mut [f64]) {
            dy[0] = 1.0;
        }
        fn breakpoints(&self) -> &[f64] {
            &self.breakpoints
        }
    }

    fn dopri5(step: StepSettings) -> Dopri5 {
        Dopri5::new(Dopri5Settings::new(step))
    }

    #[test]
    fn the_default_budget_scales_with_the_span_and_the_forced_step() {
        let s = StepSettings::default();
        assert_eq!(s.step_budget(0.05, 0), 105_000);
        assert_eq!(s.step_budget(30.0, 0), 3_100_000);
        assert_eq!(s.step_budget(30.0, 6000), 3_112_000);
        assert_eq!(s.clone().with_h_max(1e-4).step_budget(1.0, 0), 220_000);
        assert_eq!(
            s.clone().with_fixed_step(Some(1e-5)).step_budget(1.0, 0),
            400_000
        );
        assert_eq!(s.with_max_steps(Some(7)).step_budget(30.0, 0), 7);
    }

    #[test]
    fn the_default_budget_covers_the_steps_breakpoints_force() {
        // 0.2 s sampled at 1 MHz: 200 000 forced steps, more than 100 000 + 100 000 · 0.2
        let p = DenseBreakpoints::new(1e-6, 200_000);
        let out = dopri5(StepSettings::default())
            .integrate(&p, 0.0, &[0.0], 0.2, &mut NoObserver)
            .unwrap();
        assert!(out.stats.steps >= 199_999, "{}", out.stats.steps);
    }

    #[test]
    fn a_run_past_its_default_budget_fails_saying_so() {
        // 0.05 s at h_max = 1e-7 needs 500 000 steps; the default budget is 105 000 + 1 000 000
        // for the forced step, so this passes, and a budget set by hand stops it
        let p = DenseBreakpoints::new(1.0, 0);
        let step = StepSettings::default().with_h_max(1e-7);
        let out = dopri5(step.clone())
            .integrate(&p, 0.0, &[0.0], 0.05, &mut NoObserver)
            .unwrap();
        assert!((out.y[0] - 0.05).abs() < 1e-12);
        let err = dopri5(step.with_max_steps(Some(1000)))
            .integrate(&p, 0.0, &[0.0], 0.05, &mut NoObserver)
            .unwrap_err();
        assert!(
            matches!(
                err,
                Error::TooManySteps {
                    max_steps: 1000,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn a_collapsed_step_stops_the_run_within_one_window() {
        // 20 000 breakpoints 1e-13 s apart: 10 000 steps advance 1e-9 s of a 1 s span
        let p = DenseBreakpoints::new(1e-13, 20_000);
        let err = dopri5(StepSettings::default())
            .integrate(&p, 0.0, &[0.0], 1.0, &mut NoObserver)
            .unwrap_err();
        let Error::NoProgress {
            t,
            attempts,
            advanced,
            ..
        } = err
        else {
            panic!("expected NoProgress, got {err}");
        };
        assert_eq!(attempts, Progress::WINDOW);
        assert!(
            advanced < 1.1e-9 && t < 1.1e-9,
            "t {t}, advanced {advanced}"
        );
        assert!(err.to_string().contains("the step size collapsed"), "{err}");
    }

    #[test]
    fn short_steps_that_make_progress_are_not_a_collapse() {
        // 20 000 breakpoints 1e-6 s apart, then free steps: 10 000 steps advance 1e-2 s
        let p = DenseBreakpoints::new(1e-6, 20_000);
        let out = dopri5(StepSettings::default())
            .integrate(&p, 0.0, &[0.0], 1.0, &mut NoObserver)
            .unwrap();
        assert!(out.stats.steps > 20_000);
        assert!((out.y[0] - 1.0).abs() < 1e-9);
    }
}

//! What the array does: bearing displacements, the cabinets' total accelerations
//! (Eq. 17), the energy, the peaks of Eqs. (18)-(20) taken from the dense output, and
//! state histories.

pub use crate::energy::{Energy, energy};
use crate::geometry::Geometry;
use crate::integrate::{Bernstein, DenseOutput, KeptStep, Observer};
use crate::kinematics::Rotation;
use crate::kinematics::max_bearing_displacement_sq_at;
pub use crate::kinematics::{
    ball_radii, bearing_displacement_vector, max_bearing_displacement, max_bearing_displacement_sq,
};
use crate::model::Model;
use crate::record::GroundMotion;
use crate::state::{BALLS, OMEGA, THETA, UX, UY, VX, VY};
use crate::system::G;
use std::io::Write;
use std::ops::ControlFlow;

/// Eq. (17): a_j = ü_g + ü + θ̈ R'_θ s_j + θ̇² R''_θ s_j for each cabinet (m/s²).
pub fn cabinet_accelerations(
    g: &Geometry,
    x: &[f64],
    dx: &[f64],
    ag: [f64; 2],
    out: &mut [[f64; 2]],
) {
    cabinet_accelerations_at(g, x, dx, ag, &Rotation::of_state(x), out);
}

/// [`cabinet_accelerations`] given (sin θ, cos θ).
#[inline]
fn cabinet_accelerations_at(
    g: &Geometry,
    x: &[f64],
    dx: &[f64],
    ag: [f64; 2],
    rot: &Rotation<f64>,
    out: &mut [[f64; 2]],
) {
    let (alpha, om2) = (dx[OMEGA], x[OMEGA] * x[OMEGA]);
    for (a, sj) in out.iter_mut().zip(&g.output_points) {
        let rs = rot.apply(*sj);
        // R' s = D R s = (−(Rs)_y, (Rs)_x); R'' s = −R s
        a[0] = ag[0] + dx[VX] - alpha * rs[1] - om2 * rs[0];
        a[1] = ag[1] + dx[VY] + alpha * rs[0] - om2 * rs[1];
    }
}

/// Peak responses, Eqs. (18)-(20), with when and where they occur.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Peaks {
    /// a^t_max = max_j max_t |a_j(t)| (m/s²).
    pub a_max_m_per_s2: f64,
    /// When a^t_max occurs (s).
    pub a_max_time_s: f64,
    /// Which cabinet (1-based).
    pub a_max_cabinet: usize,
    /// d_max = max_i max_t |p_i(t)| (m).
    pub d_max_m: f64,
    /// When d_max occurs (s).
    pub d_max_time_s: f64,
    /// Which bearing (1-based).
    pub d_max_bearing: usize,
    /// θ_max = max_t |θ(t)| (rad).
    pub theta_max_rad: f64,
    /// When θ_max occurs (s).
    pub theta_max_time_s: f64,
    /// The first time d reaches 2 r_o (s), located on the dense output.
    pub first_impact_time_s: Option<f64>,
    /// The impact limit 2 r_o (m).
    pub impact_limit_m: f64,
    /// Number of sample points the peaks were taken over.
    pub samples: usize,
    /// The largest spacing between samples (s).
    pub sample_interval_s: f64,
}

impl Peaks {
    /// Whether an impact occurred: d_max ≥ 2 r_o.
    pub fn impact(&self) -> bool {
        self.d_max_m >= self.impact_limit_m
    }

    /// a^t_max in g (g = 9.81 m/s²).
    pub fn a_max_g(&self) -> f64 {
        self.a_max_m_per_s2 / G
    }
}

/// How the peaks' samples get the platform's accelerations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum PeakSampling {
    /// From the derivative of the integrator's interpolant (six platform components per
    /// sample: cheap).
    #[default]
    Dense,
    /// From the model's right-hand side at the interpolated state (one rhs per sample).
    Model,
}

impl std::str::FromStr for PeakSampling {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "dense" => Ok(Self::Dense),
            "model" => Ok(Self::Model),
            o => Err(format!(
                "unknown peak sampling '{o}': expected dense or model"
            )),
        }
    }
}

impl PeakSampling {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            PeakSampling::Dense => "dense",
            PeakSampling::Model => "model",
        }
    }

    /// What the accelerations are computed from, in words.
    pub fn source(&self) -> &'static str {
        match self {
            PeakSampling::Dense => "interpolant and its derivative",
            PeakSampling::Model => "interpolated state and the model's rhs",
        }
    }
}

/// Tracks the peaks over the dense output: at every step end and on a fixed grid of
/// spacing `interval` between them, the state is interpolated and the accelerations taken
/// as [`PeakSampling`] says.
pub struct PeakTracker<'a, M: Model, Gm: GroundMotion> {
    model: &'a M,
    ground: &'a Gm,
    interval: f64,
    sampling: PeakSampling,
    next: f64,
    t0: f64,
    last_t: f64,
    /// the largest |ξ_x|, |ξ_y| of the corner bearings and |s_j| of the output points
    reach: Reach,
    /// whether steps are bounded before they are sampled (off only to test that the
    /// bounds change nothing)
    use_bounds: bool,
    /// (quantity, step) pairs the bounds spared sampling
    skipped: usize,
    /// the current step's bounds on (a, d, θ) (infinite where there are none)
    bound: [f64; 3],
    x: Vec<f64>,
    /// the sampled state, held while a refinement put off runs in the middle of a sample
    x_hold: Vec<f64>,
    dx: Vec<f64>,
    buf: Vec<f64>,
    acc: Vec<[f64; 2]>,
    /// times in the current step where a new maximum of (a, d, θ) was sampled
    new_max: [Option<f64>; 3],
    /// maxima sampled at the end of the last step, whose peak may lie in this one
    carried: [bool; 3],
    /// refinements of such maxima over the end of the step they were sampled in, put off
    /// until a later sample shows whether they could matter, with the steps kept for them
    pending: [Option<Pending>; 3],
    kept: [KeptStep; 3],
    /// refinements put off, those of them dropped, and those that found a new maximum
    put_off: usize,
    dropped: usize,
    settled_higher: usize,
    /// The peaks so far (refinements still pending are settled by
    /// [`PeakTracker::finish`]).
    peaks: Peaks,
}

/// A refinement put off ([`PeakTracker::refine`]): the window and the sampled maximum's
/// time in the kept step, and the step's bound on the quantity.
#[derive(Clone, Copy, Debug)]
struct Pending {
    window: (f64, f64),
    tc: f64,
    bound: f64,
}

impl<'a, M: Model, Gm: GroundMotion> PeakTracker<'a, M, Gm> {
    /// A tracker sampling at least every `interval` seconds (docs/model.md: at most 1 ms).
    pub fn new(model: &'a M, ground: &'a Gm, interval: f64, sampling: PeakSampling) -> Self {
        let n = model.n_states();
        let g = model.geometry();
        Self {
            model,
            ground,
            interval,
            sampling,
            next: 0.0,
            t0: 0.0,
            last_t: 0.0,
            reach: Reach::of(g),
            use_bounds: true,
            skipped: 0,
            bound: [f64::INFINITY; 3],
            x: vec![0.0; n],
            x_hold: vec![0.0; n],
            dx: vec![0.0; n],
            buf: vec![0.0; n],
            new_max: [None; 3],
            carried: [false; 3],
            pending: [None; 3],
            kept: Default::default(),
            put_off: 0,
            dropped: 0,
            settled_higher: 0,
            acc: vec![[0.0; 2]; g.cabinets],
            peaks: Peaks {
                a_max_m_per_s2: 0.0,
                a_max_time_s: 0.0,
                a_max_cabinet: 1,
                d_max_m: 0.0,
                d_max_time_s: 0.0,
                d_max_bearing: 1,
                theta_max_rad: 0.0,
                theta_max_time_s: 0.0,
                first_impact_time_s: None,
                impact_limit_m: 2.0 * g.bowl.lip_radius,
                samples: 0,
                sample_interval_s: 0.0,
            },
        }
    }

    /// Samples the quantities `live` says may beat their maxima at t (x holds the
    /// interpolated state: the platform's, with dense sampling).
    fn sample(&mut self, t: f64, step: Option<&dyn DenseOutput>, live: Live) {
        // one rotation for both (θ is interpolated before either reads it)
        let rot = (live[A] || live[D]).then(|| Rotation::of_state(&self.x));
        if let (true, Some(rot)) = (live[A], &rot) {
            self.sample_acceleration(t, step, rot);
        }
        if let (true, Some(rot)) = (live[D], &rot) {
            self.sample_displacement(t, step, rot);
        }
        if live[TH] {
            let p = &mut self.peaks;
            let th = self.x[THETA].abs();
            if th > p.theta_max_rad {
                p.theta_max_rad = th;
                p.theta_max_time_s = t;
                self.new_max[TH] = Some(t);
            }
        }
        self.count(t);
    }

    fn sample_acceleration(&mut self, t: f64, step: Option<&dyn DenseOutput>, rot: &Rotation<f64>) {
        let ag = self.ground.accel(t);
        match (self.sampling, step) {
            (PeakSampling::Dense, Some(s)) => s.interpolate_derivative(t, &mut self.dx[..BALLS]),
            _ => self.model.rhs(&self.x, ag, &mut self.dx),
        }
        let (a2, j) = self.largest_acceleration_sq(ag, rot);
        let p = &mut self.peaks;
        // squared magnitudes are compared; a square root only when a maximum is beaten
        if a2 > p.a_max_m_per_s2 * p.a_max_m_per_s2 {
            p.a_max_m_per_s2 = a2.sqrt();
            p.a_max_time_s = t;
            p.a_max_cabinet = j + 1;
            self.new_max[A] = Some(t);
        }
    }

    /// The largest |a_j|² of Eq. (17) and its cabinet (the first, on a tie), from the state
    /// in x and its rate in dx under the floor acceleration `ag`.
    fn largest_acceleration_sq(&mut self, ag: [f64; 2], rot: &Rotation<f64>) -> (f64, usize) {
        let g = self.model.geometry();
        cabinet_accelerations_at(g, &self.x, &self.dx, ag, rot, &mut self.acc);
        (self.acc.iter().enumerate())
            .map(|(j, a)| (a[0] * a[0] + a[1] * a[1], j))
            .fold((f64::NEG_INFINITY, 0), |m, x| if x.0 > m.0 { x } else { m })
    }

    fn sample_displacement(&mut self, t: f64, step: Option<&dyn DenseOutput>, rot: &Rotation<f64>) {
        let g = self.model.geometry();
        let (d2, i) = max_bearing_displacement_sq_at(g, &self.x, rot);
        let d = d2.sqrt();
        let limit = self.peaks.impact_limit_m;
        // a refinement put off lies earlier and may find a grazing impact before this
        // sample's: it is settled first, against the maximum before this sample, as it
        // would have run (the sample's state is held over the search, which interpolates
        // into x)
        if self.peaks.first_impact_time_s.is_none()
            && d >= limit
            && self.pending[D].is_some_and(|w| w.bound >= limit)
        {
            std::mem::swap(&mut self.x, &mut self.x_hold);
            self.settle(D);
            std::mem::swap(&mut self.x, &mut self.x_hold);
        }
        let p = &mut self.peaks;
        if d > p.d_max_m {
            p.d_max_m = d;
            p.d_max_time_s = t;
            p.d_max_bearing = i + 1;
            self.new_max[D] = Some(t);
        }
        if p.first_impact_time_s.is_none() && d >= limit {
            p.first_impact_time_s = Some(match step {
                Some(s) => locate_crossing(g, s, self.last_t, t, p.impact_limit_m, &mut self.buf),
                None => t,
            });
        }
    }

    /// Counts the grid points before t1 as samples covered by a step's bounds, as
    /// [`PeakTracker::sample`] would with nothing live (without its per-point work), and
    /// moves to the first grid point at or after t1. Grid point k is t₀ + k·interval.
    fn count_grid_before(&mut self, t1: f64) {
        let (t0, dt) = (self.t0, self.interval);
        let mut k = ((self.next - t0) / dt).round();
        let mut t = self.next;
        while t < t1 {
            self.count(t);
            k += 1.0;
            t = t0 + k * dt;
        }
        self.next = t;
    }

    /// Counts a sample at t (taken, or covered by a step's bounds).
    fn count(&mut self, t: f64) {
        let p = &mut self.peaks;
        if p.samples > 0 {
            p.sample_interval_s = p.sample_interval_s.max(t - self.last_t);
        }
        p.samples += 1;
        self.last_t = t;
    }
}

impl<M: Model, Gm: GroundMotion> PeakTracker<'_, M, Gm> {
    /// Quantity `q` at t on the step: the largest |a_j| and its cabinet, the largest |p_i|
    /// and its bearing, or |θ|. Only what `q` needs is interpolated.
    fn quantity(&mut self, s: &dyn DenseOutput, t: f64, q: usize) -> (f64, usize) {
        let g = self.model.geometry();
        if q != A {
            s.interpolate(t, &mut self.x[..=THETA]);
            if q == TH {
                return (self.x[THETA].abs(), 0);
            }
            let rot = Rotation::of_state(&self.x);
            let (d2, i) = max_bearing_displacement_sq_at(g, &self.x, &rot);
            return (d2.sqrt(), i);
        }
        let ag = self.ground.accel(t);
        match self.sampling {
            PeakSampling::Dense => {
                s.interpolate(t, &mut self.x[..BALLS]);
                s.interpolate_derivative(t, &mut self.dx[..BALLS]);
            }
            PeakSampling::Model => {
                s.interpolate(t, &mut self.x);
                self.model.rhs(&self.x, ag, &mut self.dx);
            }
        }
        let (a2, j) = self.largest_acceleration_sq(ag, &Rotation::of_state(&self.x));
        (a2.sqrt(), j)
    }

    /// Locates the maxima sampled in this step on the dense output (Brent's method over one
    /// sample interval each side, within the step), so that short spikes (an
    /// impact through a stiff lip lasts about a millisecond) are not under-read. A maximum
    /// sampled at the step's end is searched for again over the first sample interval of
    /// the next step, where its peak may lie, unless that step samples a larger value. A
    /// quantity that cannot beat its maximum in the step (`live`) is not searched.
    ///
    /// A maximum sampled at the step's end is usually a rise that goes on into the next
    /// step, where the search over this step's end finds nothing more. That search is put
    /// off ([`Pending`], with a copy of the step) until the next step's samples: if they
    /// reach this step's bound it could not matter and is dropped, else it runs then. A
    /// step that cannot be kept is searched at once.
    fn refine(&mut self, s: &dyn DenseOutput, live: Live) {
        for q in 0..3 {
            self.settle(q);
            let carried = std::mem::take(&mut self.carried[q]);
            if !live[q] {
                continue;
            }
            if carried && self.new_max[q].is_none() {
                self.new_max[q] = Some(s.t_prev());
            }
            let Some(tc) = self.new_max[q].take() else {
                continue;
            };
            self.carried[q] = tc >= s.t();
            // the step's bound leaves nothing to find: typically a maximum at its end,
            // reached by a rise that goes on into the next step (but a grazing impact
            // the refinement might see is always looked for)
            let p = &self.peaks;
            let impact_open =
                q == D && p.first_impact_time_s.is_none() && self.bound[D] >= p.impact_limit_m;
            if !impact_open && self.bound[q] <= self.max(q) * (1.0 + REFINE_GAIN) {
                continue;
            }
            let window = (
                (tc - self.interval).max(s.t_prev()),
                (tc + self.interval).min(s.t()),
            );
            if !(window.1 > window.0) {
                continue;
            }
            // a kept step holds what the samples read
            let m = self.dense_components();
            if self.carried[q] && s.keep(m, &mut self.kept[q]) {
                let bound = self.bound[q];
                self.pending[q] = Some(Pending { window, tc, bound });
                self.put_off += 1;
                continue;
            }
            let (best, tb) = self.brent_maximum(s, q, window, tc);
            self.improve(s, q, best, tb, window.0);
        }
    }

    /// The maximum of quantity `q` so far.
    fn max(&self, q: usize) -> f64 {
        let p = &self.peaks;
        [p.a_max_m_per_s2, p.d_max_m, p.theta_max_rad][q]
    }

    /// Settles the refinement of quantity `q` put off, if any ([`Self::run_pending`]).
    #[inline]
    fn settle(&mut self, q: usize) {
        // checked here, inlined: most steps have nothing put off
        if self.pending[q].is_some() {
            self.run_pending(q);
        }
    }

    /// Runs the refinement of quantity `q` put off, unless the maximum has reached its
    /// bound since. Where it finds a new maximum, every sample taken since lies below it:
    /// had it run at once, none of them would have been a new maximum, so none is.
    fn run_pending(&mut self, q: usize) {
        let Some(Pending { window, tc, bound }) = self.pending[q].take() else {
            return;
        };
        if self.max(q) >= bound {
            self.dropped += 1;
            return;
        }
        let kept = std::mem::take(&mut self.kept[q]);
        let (best, tb) = self.brent_maximum(&kept, q, window, tc);
        if self.improve(&kept, q, best, tb, window.0) {
            self.new_max[q] = None;
            self.settled_higher += 1;
        }
        self.kept[q] = kept;
    }

    /// The peaks, once the refinements still put off have run.
    pub fn finish(mut self) -> Peaks {
        for q in 0..3 {
            self.settle(q);
        }
        self.peaks
    }

    /// The largest value of quantity `q` on [lo, hi] near `tc`, and where: Brent's method
    /// (parabolic steps, golden sections where a parabola does not help), to 1e-4 of the
    /// bracket. A smooth maximum's value is then exact to rounding; a kinked one (the
    /// largest of several bearings' or cabinets' values) to the bracket's tolerance.
    fn brent_maximum(
        &mut self,
        s: &dyn DenseOutput,
        q: usize,
        (mut lo, mut hi): (f64, f64),
        tc: f64,
    ) -> ((f64, usize), f64) {
        const GOLDEN: f64 = 0.381_966_011_250_105_1;
        let tol = 1e-4 * (hi - lo);
        let mut x = tc.clamp(lo, hi);
        let mut fx = self.quantity(s, x, q);
        let (mut w, mut v, mut fw, mut fv) = (x, x, fx.0, fx.0);
        let (mut d, mut e) = (0.0f64, 0.0f64);
        for _ in 0..40 {
            let xm = 0.5 * (lo + hi);
            if (x - xm).abs() <= 2.0 * tol - 0.5 * (hi - lo) {
                break;
            }
            let mut golden = true;
            if e.abs() > tol {
                // the parabola through (x, w, v), on −f
                let r = (x - w) * (fv - fx.0);
                let mut qq = (x - v) * (fw - fx.0);
                let mut p = (x - v) * qq - (x - w) * r;
                qq = 2.0 * (qq - r);
                if qq > 0.0 {
                    p = -p;
                }
                qq = qq.abs();
                if p.abs() < (0.5 * qq * e).abs() && p > qq * (lo - x) && p < qq * (hi - x) {
                    e = d;
                    d = p / qq;
                    let u = x + d;
                    if u - lo < 2.0 * tol || hi - u < 2.0 * tol {
                        d = tol.copysign(xm - x);
                    }
                    golden = false;
                }
            }
            if golden {
                e = if x >= xm { lo - x } else { hi - x };
                d = GOLDEN * e;
            }
            let u = if d.abs() >= tol {
                x + d
            } else {
                x + tol.copysign(d)
            };
            let fu = self.quantity(s, u, q);
            if fu.0 >= fx.0 {
                if u >= x {
                    lo = x
                } else {
                    hi = x
                }
                (v, fv, w, fw) = (w, fw, x, fx.0);
                (x, fx) = (u, fu);
            } else {
                if u < x {
                    lo = u
                } else {
                    hi = u
                }
                if fu.0 >= fw || w == x {
                    (v, fv, w, fw) = (w, fw, u, fu.0);
                } else if fu.0 >= fv || v == x || v == w {
                    (v, fv) = (u, fu.0);
                }
            }
        }
        (fx, x)
    }

    /// Takes a refined value of quantity `q` found at `tb` if it beats the maximum, and
    /// says whether it did.
    fn improve(
        &mut self,
        s: &dyn DenseOutput,
        q: usize,
        best: (f64, usize),
        tb: f64,
        lo0: f64,
    ) -> bool {
        let p = &mut self.peaks;
        match q {
            A if best.0 > p.a_max_m_per_s2 => {
                p.a_max_m_per_s2 = best.0;
                p.a_max_time_s = tb;
                p.a_max_cabinet = best.1 + 1;
            }
            D if best.0 > p.d_max_m => {
                p.d_max_m = best.0;
                p.d_max_time_s = tb;
                p.d_max_bearing = best.1 + 1;
                // a grazing impact that only the refinement sees: locate it too
                if p.first_impact_time_s.is_none() && best.0 >= p.impact_limit_m {
                    let limit = p.impact_limit_m;
                    let g = self.model.geometry();
                    let ti = locate_crossing(g, s, lo0, tb, limit, &mut self.buf);
                    self.peaks.first_impact_time_s = Some(ti);
                }
            }
            TH if best.0 > p.theta_max_rad => {
                p.theta_max_rad = best.0;
                p.theta_max_time_s = tb;
            }
            _ => return false,
        }
        true
    }
}

impl<M: Model, Gm: GroundMotion> PeakTracker<'_, M, Gm> {
    /// Which of (a, d, θ) may beat its maximum so far somewhere in the step, by the step's
    /// bounds (all of them where there are none); the others' samples and refinement
    /// could change nothing. The bound on a holds for the interpolant's derivative, not
    /// for the model's right-hand side.
    fn live(&mut self, s: &dyn DenseOutput) -> Live {
        self.bound = [f64::INFINITY; 3];
        if !self.use_bounds {
            return [true; 3];
        }
        let Some(bound) = step_bounds(s, self.ground, &self.reach) else {
            return [true; 3];
        };
        self.bound = bound;
        // the bound holds for the interpolant's derivative, not for the rhs
        if self.sampling == PeakSampling::Model {
            self.bound[A] = f64::INFINITY;
        }
        let p = &self.peaks;
        let max = [p.a_max_m_per_s2, p.d_max_m, p.theta_max_rad];
        let mut live = [0, 1, 2].map(|q| bound[q] > max[q]);
        live[A] |= self.sampling == PeakSampling::Model;
        live
    }
}

/// The relative gain below which a maximum is not refined: where the step's bound is
/// within it of the maximum sampled, refining could change the peak by no more.
const REFINE_GAIN: f64 = 3e-12;

/// Which of the peak quantities (a, d, θ) a step's samples must look at.
type Live = [bool; 3];
/// The quantities' indices in [`Live`] and the refinement.
const A: usize = 0;
const D: usize = 1;
const TH: usize = 2;

/// How far from O the points the peaks are taken at reach.
#[derive(Clone, Copy, Debug)]
struct Reach {
    /// The largest |ξ_x| and |ξ_y| of the bearings.
    xi: [f64; 2],
    /// The largest |s_j| of the cabinets' output points.
    s: f64,
}

impl Reach {
    fn of(g: &Geometry) -> Self {
        let xi = g.xi.iter().fold([0.0f64; 2], |m, x| {
            [m[0].max(x[0].abs()), m[1].max(x[1].abs())]
        });
        let s = (g.output_points.iter()).fold(0.0f64, |m, p| m.max(p[0].hypot(p[1])));
        Self { xi, s }
    }
}

/// Upper bounds of (max_j |a_j|, max_i |p_i|, |θ|) over a step, from the enclosures of its
/// interpolant (None where the method offers none). With |θ| ≤ Θ < π/2 over the step,
/// p_i = u + (R_θ − I)ξ_i gives |p_ix| ≤ |u_x| + (1 − cos Θ)|ξ_x| + sin Θ |ξ_y| (and
/// likewise for y), and Eq. (17) gives |a_j| ≤ |ü_g + u̇̇| + (|θ̈| + θ̇²)|s_j|, where ü_g + u̇̇ is
/// a polynomial over the step when the floor motion is a straight line over it (a record
/// between two samples); otherwise the acceleration is not bounded.
fn step_bounds<Gm: GroundMotion>(
    s: &dyn DenseOutput,
    ground: &Gm,
    reach: &Reach,
) -> Option<[f64; 3]> {
    let mut e = [Bernstein::new([0.0; 5], 0, 0.0, [0.0; 2]); 6];
    if !s.bernstein_each(&[UX, UY, THETA, VX, VY, OMEGA], &mut e) {
        return None;
    }
    let [ux, uy, th, vx, vy, om] = &e;
    let theta = th.max_abs();
    if !(theta < std::f64::consts::FRAC_PI_2) {
        return None;
    }
    let (sin, one_minus_cos) = (theta.sin(), 1.0 - theta.cos());
    let [x, y] = reach.xi;
    let px = ux.max_abs() + one_minus_cos * x + sin * y;
    let py = uy.max_abs() + sin * x + one_minus_cos * y;
    let d = px.hypot(py);
    let [t0, t1] = th.span();
    let a = if ground.linear_on(t0, t1) {
        let (g0, g1) = (ground.accel(t0), ground.accel(t1));
        let total = |v: &Bernstein, c: usize| v.derivative().plus_linear(g0[c], g1[c]).max_abs();
        let w = om.max_abs();
        total(vx, 0).hypot(total(vy, 1)) + (om.derivative().max_abs() + w * w) * reach.s
    } else {
        f64::INFINITY
    };
    // the samples' own rounding
    Some([a, d, theta].map(|v| v * (1.0 + 1e-12)))
}

/// Bisects for the first time in [a, b] where the largest bearing displacement reaches `limit`.
fn locate_crossing(
    g: &Geometry,
    s: &dyn DenseOutput,
    a: f64,
    b: f64,
    limit: f64,
    buf: &mut [f64],
) -> f64 {
    let (mut lo, mut hi) = (a.max(s.t_prev()), b);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        s.interpolate(mid, &mut buf[..BALLS]);
        if max_bearing_displacement(g, buf).0 >= limit {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

impl<M: Model, Gm: GroundMotion> Observer for PeakTracker<'_, M, Gm> {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        self.t0 = t0;
        self.next = t0 + self.interval;
        self.x.copy_from_slice(y0);
        self.sample(t0, None, [true; 3]);
    }

    fn dense_components(&self) -> usize {
        match self.sampling {
            PeakSampling::Dense => BALLS,
            PeakSampling::Model => self.x.len(),
        }
    }

    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        let t1 = s.t();
        let live = self.live(s);
        self.skipped += live.iter().filter(|l| !**l).count();
        // with dense sampling only the platform states are interpolated, and of them only
        // u and θ when the accelerations cannot beat their maximum
        let m = match (self.sampling, live[A]) {
            (PeakSampling::Model, _) => self.x.len(),
            (PeakSampling::Dense, true) => BALLS,
            (PeakSampling::Dense, false) => THETA + 1,
        };
        // grid points strictly inside the step (only counted where nothing is live), then
        // the step end
        if live.contains(&true) {
            while self.next < t1 {
                let t = self.next;
                let mut x = std::mem::take(&mut self.x);
                s.interpolate(t, &mut x[..m]);
                self.x = x;
                self.sample(t, Some(s), live);
                let k = ((t - self.t0) / self.interval).round() + 1.0;
                self.next = self.t0 + k * self.interval;
            }
        } else {
            self.count_grid_before(t1);
        }
        self.x[..m].copy_from_slice(&s.y()[..m]);
        self.sample(t1, Some(s), live);
        self.refine(s, live);
        if self.next <= t1 {
            let k = ((t1 - self.t0) / self.interval).floor() + 1.0;
            self.next = self.t0 + k * self.interval;
        }
        ControlFlow::Continue(())
    }
}

/// Writes a CSV history at a fixed output interval: t, the state, each cabinet's total
/// acceleration components in g. The header names every column with its unit.
pub struct HistoryWriter<'a, M: Model, Gm: GroundMotion, W: Write> {
    model: &'a M,
    ground: &'a Gm,
    out: W,
    interval: f64,
    t0: f64,
    k: u64,
    x: Vec<f64>,
    dx: Vec<f64>,
    acc: Vec<[f64; 2]>,
    line: String,
    /// The first write error, if any (writing stops there).
    pub error: Option<std::io::Error>,
    /// Rows written.
    pub rows: usize,
}

/// The column names of a history file for a geometry.
pub fn history_header(g: &Geometry) -> Vec<String> {
    let mut h: Vec<String> = [
        "t_s",
        "ux_m",
        "uy_m",
        "theta_rad",
        "vx_m_per_s",
        "vy_m_per_s",
        "omega_rad_per_s",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 1..=g.bearings {
        h.push(format!("r{i}x_m"));
        h.push(format!("r{i}y_m"));
    }
    for j in 1..=g.cabinets {
        h.push(format!("a{j}x_g"));
        h.push(format!("a{j}y_g"));
    }
    h
}

impl<'a, M: Model, Gm: GroundMotion, W: Write> HistoryWriter<'a, M, Gm, W> {
    /// A writer sampling every `interval` seconds into `out`.
    pub fn new(model: &'a M, ground: &'a Gm, interval: f64, out: W) -> Self {
        let n = model.n_states();
        Self {
            model,
            ground,
            out,
            interval,
            t0: 0.0,
            k: 0,
            x: vec![0.0; n],
            dx: vec![0.0; n],
            acc: vec![[0.0; 2]; model.geometry().cabinets],
            line: String::new(),
            error: None,
            rows: 0,
        }
    }

    /// The underlying writer (flushed).
    pub fn finish(mut self) -> std::io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }

    fn row(&mut self, t: f64) {
        use std::fmt::Write as _;
        let ag = self.ground.accel(t);
        self.model.rhs(&self.x, ag, &mut self.dx);
        cabinet_accelerations(self.model.geometry(), &self.x, &self.dx, ag, &mut self.acc);
        self.line.clear();
        let _ = write!(self.line, "{t:.6}");
        for v in &self.x {
            let _ = write!(self.line, ",{v:.9e}");
        }
        for a in &self.acc {
            let _ = write!(self.line, ",{:.9e},{:.9e}", a[0] / G, a[1] / G);
        }
        self.line.push('\n');
        if let Err(e) = self.out.write_all(self.line.as_bytes()) {
            self.error = Some(e);
        }
        self.rows += 1;
    }
}

impl<M: Model, Gm: GroundMotion, W: Write> Observer for HistoryWriter<'_, M, Gm, W> {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        let header = history_header(self.model.geometry()).join(",");
        if let Err(e) = writeln!(self.out, "{header}") {
            self.error = Some(e);
        }
        self.t0 = t0;
        self.k = 0;
        self.x.copy_from_slice(y0);
        self.row(t0);
        self.k = 1;
    }

    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        if self.error.is_some() {
            return ControlFlow::Break(());
        }
        loop {
            let t = self.t0 + self.k as f64 * self.interval;
            if t > s.t() + 1e-12 * self.interval {
                break;
            }
            let mut x = std::mem::take(&mut self.x);
            s.interpolate(t.min(s.t()), &mut x);
            self.x = x;
            self.row(t);
            self.k += 1;
        }
        ControlFlow::Continue(())
    }
}

/// Keeps the state at a fixed interval in memory (for analyses and tests).
#[derive(Clone, Debug, Default)]
pub struct Sampler {
    /// Output interval (s).
    pub interval: f64,
    /// Sample times (s).
    pub times: Vec<f64>,
    /// States at those times.
    pub states: Vec<Vec<f64>>,
    t0: f64,
}

impl Sampler {
    /// A sampler every `interval` seconds.
    pub fn new(interval: f64) -> Self {
        Self {
            interval,
            ..Self::default()
        }
    }

    /// Component `k` of every sample.
    pub fn component(&self, k: usize) -> Vec<f64> {
        self.states.iter().map(|x| x[k]).collect()
    }
}

impl Observer for Sampler {
    fn start(&mut self, t0: f64, y0: &[f64]) {
        self.t0 = t0;
        self.times = vec![t0];
        self.states = vec![y0.to_vec()];
    }
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        loop {
            let t = self.t0 + self.times.len() as f64 * self.interval;
            if t > s.t() + 1e-12 * self.interval {
                break;
            }
            let mut x = vec![0.0; s.y().len()];
            s.interpolate(t.min(s.t()), &mut x);
            self.times.push(t);
            self.states.push(x);
        }
        ControlFlow::Continue(())
    }
}

/// One half cycle of an oscillation, between successive extrema.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HalfCycle {
    /// Time of the extremum that ends the half cycle (s).
    pub t_s: f64,
    /// The extremum's value.
    pub peak: f64,
    /// Half the swing from the previous extremum: the amplitude of this half cycle.
    pub amplitude: f64,
    /// Twice the time since the previous extremum: the period this half cycle implies (s).
    pub period_s: f64,
}

/// The extrema of a sampled oscillation (refined by a parabola through the three samples
/// around each), as half cycles. Extrema smaller than `min_swing` apart are ignored.
pub fn half_cycles(t: &[f64], y: &[f64], min_swing: f64) -> Vec<HalfCycle> {
    let mut ext: Vec<(f64, f64)> = Vec::new();
    for k in 1..y.len().saturating_sub(1) {
        let (a, b, c) = (y[k - 1], y[k], y[k + 1]);
        let is_max = b > a && b >= c;
        let is_min = b < a && b <= c;
        if !(is_max || is_min) {
            continue;
        }
        let h = t[k + 1] - t[k];
        let den = a - 2.0 * b + c;
        let (dt, v) = if den != 0.0 {
            let d = 0.5 * (a - c) / den;
            (d * h, b - 0.25 * (a - c) * d)
        } else {
            (0.0, b)
        };
        let e = (t[k] + dt, v);
        let ripple = ext
            .last()
            .is_some_and(|&(_, pv)| (pv - v).abs() < min_swing);
        if !ripple {
            ext.push(e);
        } else if let Some(last) = ext.last_mut()
            && ((is_max && v > last.1) || (is_min && v < last.1))
        {
            // a ripple: keep the more extreme of the two
            *last = e;
        }
    }
    ext.windows(2)
        .map(|w| HalfCycle {
            t_s: w[1].0,
            peak: w[1].1,
            amplitude: 0.5 * (w[1].1 - w[0].1).abs(),
            period_s: 2.0 * (w[1].0 - w[0].0),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::GenericModel;
    use crate::system::System;

    #[test]
    fn corner_maximum_equals_the_maximum_over_all_bearings() {
        let g = Geometry::new(&System::with_cabinets(4)).unwrap();
        let mut x = vec![0.0; g.n_states()];
        for k in 0..200 {
            let a = k as f64 * 0.37;
            x[0] = 0.1 * a.sin();
            x[1] = 0.08 * (1.3 * a).cos();
            x[2] = 0.2 * (0.7 * a).sin();
            let all = (0..g.bearings)
                .map(|i| {
                    let p = bearing_displacement_vector(&g, &x, i);
                    p[0].hypot(p[1])
                })
                .fold(0.0, f64::max);
            assert!((max_bearing_displacement(&g, &x).0 - all).abs() < 1e-15);
        }
    }

    #[test]
    fn accelerations_of_a_rigid_rotation() {
        // a pure spin about O: a_j = θ̈ R' s_j + θ̇² R'' s_j
        let g = Geometry::new(&System::with_cabinets(4)).unwrap();
        let mut x = vec![0.0; g.n_states()];
        x[THETA] = 0.3;
        x[OMEGA] = 2.0;
        let mut dx = vec![0.0; g.n_states()];
        dx[OMEGA] = 5.0;
        let mut out = vec![[0.0; 2]; 4];
        cabinet_accelerations(&g, &x, &dx, [0.0, 0.0], &mut out);
        for (a, s) in out.iter().zip(&g.output_points) {
            let rad = s[0].hypot(s[1]);
            // tangential 5 r, centripetal 4 r
            assert!((a[0].hypot(a[1]) - rad * (25.0f64 + 16.0).sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn half_cycles_of_a_decaying_sine() {
        let t: Vec<f64> = (0..20001).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| (-0.1 * t).exp() * (2.0 * std::f64::consts::PI * t / 1.25).cos())
            .collect();
        let hc = half_cycles(&t, &y, 1e-3);
        assert!(hc.len() >= 30);
        for c in &hc {
            assert!((c.period_s - 1.25).abs() < 2e-3, "{c:?}");
            let expect = (-0.1 * c.t_s).exp() * (0.5 + 0.5 * (0.1f64 * 0.625).exp());
            assert!(
                (c.amplitude - expect).abs() < 2e-3 * expect,
                "{c:?} {expect}"
            );
        }
    }

    /// A dense output of θ(t) = A cos(ω (t − t*)) alone, over [t_prev, t].
    struct Rocking {
        span: (f64, f64),
        peak: f64,
        ends: [Vec<f64>; 2],
    }

    impl Rocking {
        const A: f64 = 0.01;
        const OMEGA: f64 = 30.0;
        fn new(n: usize, span: (f64, f64), peak: f64) -> Self {
            let mut ends = [vec![0.0; n], vec![0.0; n]];
            ends[0][THETA] = Self::theta(span.0, peak);
            ends[1][THETA] = Self::theta(span.1, peak);
            Self { span, peak, ends }
        }
        fn theta(t: f64, peak: f64) -> f64 {
            Self::A * (Self::OMEGA * (t - peak)).cos()
        }
    }

    impl DenseOutput for Rocking {
        fn t_prev(&self) -> f64 {
            self.span.0
        }
        fn t(&self) -> f64 {
            self.span.1
        }
        fn y_prev(&self) -> &[f64] {
            &self.ends[0]
        }
        fn y(&self) -> &[f64] {
            &self.ends[1]
        }
        fn interpolate(&self, t: f64, out: &mut [f64]) {
            out.fill(0.0);
            out[THETA] = Self::theta(t, self.peak);
        }
        fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
            out.fill(0.0);
            out[THETA] = -Self::A * Self::OMEGA * (Self::OMEGA * (t - self.peak)).sin();
        }
    }

    #[test]
    fn a_peak_just_after_a_step_end_is_refined_in_the_next_step() {
        let m = GenericModel::new(&System::with_cabinets(1)).unwrap();
        let n = m.n_states();
        let still = crate::record::Still;
        // the largest sample is the first step's end (0.2 ms before the peak); the next
        // step's first grid point is 0.7 ms past it
        let peak = 0.0103;
        for split in [0.0101, 0.0103, 0.0105] {
            let mut tr = PeakTracker::new(&m, &still, 1e-3, PeakSampling::Dense);
            tr.start(0.0, &Rocking::new(n, (0.0, 0.0), peak).ends[0]);
            let _ = tr.step(&Rocking::new(n, (0.0, split), peak));
            let _ = tr.step(&Rocking::new(n, (split, 0.02), peak));
            let p = &tr.finish();
            assert!(
                (p.theta_max_rad - Rocking::A).abs() < 1e-10,
                "split {split}: θ_max {} vs {}",
                p.theta_max_rad,
                Rocking::A
            );
            assert!(
                (p.theta_max_time_s - peak).abs() < 1e-5,
                "{}",
                p.theta_max_time_s
            );
        }
    }

    #[test]
    fn energy_is_zero_at_rest_and_positive_otherwise() {
        let m = GenericModel::new(&System::with_cabinets(2)).unwrap();
        let g = m.geometry();
        let mut x = vec![0.0; g.n_states()];
        assert_eq!(energy(g, &x).total(), 0.0);
        x[0] = 0.02;
        x[5] = 0.1;
        assert!(energy(g, &x).potential > 0.0 && energy(g, &x).kinetic > 0.0);
    }

    /// The tracker that samples every step (no bounds) and the one that skips the steps
    /// its bounds cover, driven by the same integration, find the same peaks to within
    /// [`REFINE_GAIN`] (the refinements the bounds show pointless), at the same times to
    /// 10 µs, over the same sample count and first impact. Both the
    /// built-in floor (steps between samples: a bounded) and the free-response pulse (not
    /// a straight line: only d and θ bounded) are checked, for N = 1 and 4 and both
    /// samplings.
    #[test]
    fn bounded_steps_change_no_peak() {
        use crate::integrate::{Dopri5, Dopri5Settings, Integrator, StepSettings, Tolerances};
        use crate::model::{Forced, GenericModel};
        use crate::record::{Excitation, TablePulse, builtin};
        use crate::system::System;
        let floor = Excitation::new(builtin::surrogate(), 0.9, 0.0);
        let pulse = Excitation::new(TablePulse::default(), 1.0, 30.0);
        for n in [1, 4] {
            let mut sys = System::with_cabinets(n);
            sys.ex_m = 0.05;
            let model = GenericModel::new(&sys).unwrap();
            for sampling in [PeakSampling::Dense, PeakSampling::Model] {
                let grounds: [&dyn GroundMotion; 2] = [&floor, &pulse];
                for (g, span) in grounds.into_iter().zip([12.0, 4.0]) {
                    let mut bounded = PeakTracker::new(&model, &g, 1e-3, sampling);
                    let mut every = PeakTracker::new(&model, &g, 1e-3, sampling);
                    every.use_bounds = false;
                    let problem = Forced::new(&model, &g);
                    let tol = StepSettings::new(Tolerances::new(1e-6, 1e-9));
                    let x0 = vec![0.0; model.n_states()];
                    let mut both = (&mut bounded, &mut every);
                    Dopri5::new(Dopri5Settings::new(tol))
                        .integrate(&problem, 0.0, &x0, span, &mut both)
                        .unwrap();
                    let skipped = bounded.skipped;
                    let (b, e) = (&bounded.finish(), &every.finish());
                    let what = format!("N = {n}, {sampling:?}: {b:?} against {e:?}");
                    // the bounds skip refinements that could add at most REFINE_GAIN
                    let pairs = [
                        (
                            b.a_max_m_per_s2,
                            e.a_max_m_per_s2,
                            b.a_max_time_s,
                            e.a_max_time_s,
                        ),
                        (b.d_max_m, e.d_max_m, b.d_max_time_s, e.d_max_time_s),
                        (
                            b.theta_max_rad,
                            e.theta_max_rad,
                            b.theta_max_time_s,
                            e.theta_max_time_s,
                        ),
                    ];
                    for (vb, ve, tb, te) in pairs {
                        assert!(vb <= ve && ve - vb <= REFINE_GAIN * ve, "{what}");
                        assert!((tb - te).abs() < 1e-5, "{what}");
                    }
                    assert_eq!(
                        (
                            b.a_max_cabinet,
                            b.d_max_bearing,
                            b.samples,
                            b.first_impact_time_s
                        ),
                        (
                            e.a_max_cabinet,
                            e.d_max_bearing,
                            e.samples,
                            e.first_impact_time_s
                        ),
                        "{what}"
                    );
                    assert_eq!(b.sample_interval_s, e.sample_interval_s, "{what}");
                    assert!(skipped > 0, "N = {n}, {sampling:?}: nothing skipped");
                }
            }
        }
    }

    /// A step seen through this wrapper cannot be kept: its refinements run at once.
    struct Unkept<'a>(&'a dyn DenseOutput);

    impl DenseOutput for Unkept<'_> {
        fn t_prev(&self) -> f64 {
            self.0.t_prev()
        }
        fn t(&self) -> f64 {
            self.0.t()
        }
        fn y_prev(&self) -> &[f64] {
            self.0.y_prev()
        }
        fn y(&self) -> &[f64] {
            self.0.y()
        }
        fn interpolate(&self, t: f64, out: &mut [f64]) {
            self.0.interpolate(t, out)
        }
        fn interpolate_derivative(&self, t: f64, out: &mut [f64]) {
            self.0.interpolate_derivative(t, out)
        }
        fn bernstein(&self, k: usize) -> Option<Bernstein> {
            self.0.bernstein(k)
        }
    }

    /// Passes each step to the second tracker unkept.
    struct KeptAndUnkept<'t, 'm, M: Model, Gm: GroundMotion>(
        &'t mut PeakTracker<'m, M, Gm>,
        &'t mut PeakTracker<'m, M, Gm>,
    );

    impl<M: Model, Gm: GroundMotion> Observer for KeptAndUnkept<'_, '_, M, Gm> {
        fn start(&mut self, t0: f64, y0: &[f64]) {
            self.0.start(t0, y0);
            self.1.start(t0, y0);
        }
        fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
            let _ = self.0.step(s);
            self.1.step(&Unkept(s))
        }
    }

    /// Refinements put off until the next step (and dropped where its samples reach the
    /// bound) find the same peaks, to the bit, as refinements run at once, on the built-in
    /// floor with impacts (scale 1.5: a first impact is located) and without, for N = 1
    /// and 4 and both samplings; and they do put some off, drop some, and find new
    /// maxima with some of those they run.
    #[test]
    fn refinements_put_off_change_no_peak() {
        let mut higher = 0;
        use crate::integrate::{Dopri5, Dopri5Settings, Integrator, StepSettings, Tolerances};
        use crate::model::{Forced, GenericModel};
        use crate::record::{Excitation, builtin};
        use crate::system::System;
        for scale in [0.6, 1.5] {
            let floor = Excitation::new(builtin::surrogate(), scale, 30.0);
            for n in [1, 4] {
                let mut sys = System::with_cabinets(n);
                sys.ey_m = 0.12;
                let model = GenericModel::new(&sys).unwrap();
                for sampling in [PeakSampling::Dense, PeakSampling::Model] {
                    let mut kept = PeakTracker::new(&model, &floor, 1e-3, sampling);
                    let mut unkept = PeakTracker::new(&model, &floor, 1e-3, sampling);
                    let problem = Forced::new(&model, &floor);
                    let tol = StepSettings::new(Tolerances::new(1e-6, 1e-9));
                    let x0 = vec![0.0; model.n_states()];
                    let mut both = KeptAndUnkept(&mut kept, &mut unkept);
                    Dopri5::new(Dopri5Settings::new(tol))
                        .integrate(&problem, 0.0, &x0, 15.0, &mut both)
                        .unwrap();
                    let (put_off, dropped) = (kept.put_off, kept.dropped);
                    higher += kept.settled_higher;
                    let what = format!("scale {scale}, N = {n}, {sampling:?}");
                    assert!(put_off > 0 && dropped > 0, "{what}: {put_off} {dropped}");
                    assert_eq!(unkept.put_off, 0, "{what}");
                    let (k, u) = (kept.finish(), unkept.finish());
                    assert_eq!(k, u, "{what}");
                    assert_eq!(k.impact(), scale > 1.0, "{what}");
                }
            }
        }
        assert!(higher > 0, "no refinement put off found a new maximum");
    }
}

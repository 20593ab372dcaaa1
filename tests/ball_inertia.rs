//! Models with massive balls (`ball_inertia = true`), generated here by `ris_model!` for N
//! = 1 and 3 as a user crate would (ris-core ships neither): their energy is the platform's
//! plus each ball's translation, rolling and height; it is conserved without damping or
//! input; the response converges linearly to the massless model as the ball mass goes to
//! zero; and the small-amplitude period matches one derived by hand from the energies.

use ris_core::damping::DampingModel;
use ris_core::integrate::{
    DenseOutput, Dopri5, Dopri5Settings, Integrator, NoObserver, Observer, StepSettings, Tolerances,
};
use ris_core::model::Forced;
use ris_core::record::{Excitation, Still, TablePulse};
use ris_core::response::{Sampler, bearing_displacement_vector};
use ris_core::state::BALLS;
use ris_core::{Geometry, Model, SimOptions, System, simulate};
use std::f64::consts::PI;
use std::ops::ControlFlow;

ris_macros::ris_model! {
    /// One cabinet on massive balls.
    struct Ball1;
    cabinets = 1;
    ball_inertia = true;
}

ris_macros::ris_model! {
    /// Three cabinets on massive balls.
    struct Ball3;
    cabinets = 3;
    ball_inertia = true;
}

ris_macros::ris_model! {
    /// Two cabinets on massive balls: six bearings, so the AVX2 rhs has a half group.
    struct Ball2;
    cabinets = 2;
    ball_inertia = true;
}

ris_macros::ris_model! {
    /// Three cabinets on massless balls, as in the paper.
    struct Plain3;
    cabinets = 3;
}

/// The paper's system with N cabinets and balls of `ball_kg` each.
fn system(n: usize, ball_kg: f64) -> System {
    let mut s = System::with_cabinets(n);
    s.balls.mass_kg = ball_kg;
    s
}

/// Without damping, and with the eccentricity (e_x, e_y).
fn undamped(n: usize, ball_kg: f64, e: [f64; 2]) -> System {
    let mut s = system(n, ball_kg);
    s.ex_m = e[0];
    s.ey_m = e[1];
    s.damping.model = DampingModel::None;
    s
}

/// A state displaced by `u`, rotated by θ, moving with (u̇, θ̇), balls halfway across each
/// bearing (where the rolling constraint keeps them in pure translation).
fn displaced(g: &Geometry, u: [f64; 2], theta: f64, v: [f64; 3]) -> Vec<f64> {
    let mut x = vec![0.0; g.n_states()];
    x[..3].copy_from_slice(&[u[0], u[1], theta]);
    x[3..6].copy_from_slice(&v);
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x, i);
        x[BALLS + 2 * i] = 0.5 * p[0];
        x[BALLS + 2 * i + 1] = 0.5 * p[1];
    }
    x
}

fn free_run<M: Model, O: Observer>(model: &M, x0: &[f64], t_end: f64, rtol: f64, obs: &mut O) {
    let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
        rtol,
        rtol * 1e-3,
    ))));
    d.integrate(&Forced::new(model, Still), 0.0, x0, t_end, obs)
        .unwrap();
}

/// The balls' share of the energy, computed here from the state and the rolling
/// constraint, independently of the macro: each ball translates at ṙ_i (Eq. 2) and rolls
/// at |ṙ_i|/ρ_b, T_b = ½ m_b |ṙ|² + ½ (2/5 m_b ρ_b²)(|ṙ|/ρ_b)² = 7/10 m_b |ṙ|², and its
/// centre stands η(|r_i|) above the bottom of its lower bowl.
fn ball_energy(g: &Geometry, sys: &System, x: &[f64]) -> (f64, f64) {
    let mb = sys.balls.mass_kg;
    let (u, om) = ([x[0], x[1]], x[5]);
    let (mut t, mut v) = (0.0, 0.0);
    for i in 0..g.bearings {
        let r = [x[BALLS + 2 * i], x[BALLS + 2 * i + 1]];
        let w = [g.xi[i][0] + r[0] - u[0], g.xi[i][1] + r[1] - u[1]];
        let rd = [0.5 * (x[3] - om * w[1]), 0.5 * (x[4] + om * w[0])];
        t += 0.7 * mb * (rd[0] * rd[0] + rd[1] * rd[1]);
        v += mb * g.gravity * g.bowl.height(r[0].hypot(r[1]));
    }
    (t, v)
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

// --- 1. energy

fn energy_is_conserved<M: Model>(make: fn(&System) -> ris_core::Result<M>, n: usize) {
    for ball_kg in [2.0, 20.0] {
        let sys = undamped(n, ball_kg, [0.05, 0.122]);
        let model = make(&sys).unwrap();
        let g = model.geometry();
        // displaced into the cone, rotated, moving and spinning
        let x0 = displaced(g, [0.06, -0.04], 0.02, [0.1, 0.2, -0.05]);

        // the derived energy is the platform's (the reference energy of the massless model)
        // plus the balls', on the initial state and on a state with the balls off-centre
        let mut skewed = x0.clone();
        for (k, v) in skewed[BALLS..].iter_mut().enumerate() {
            *v += 0.004 * ((k as f64) * 1.7).sin();
        }
        for x in [&x0, &skewed] {
            let e = model.energy(x);
            let platform = ris_core::response::energy(g, x);
            let (tb, vb) = ball_energy(g, &sys, x);
            assert!(tb > 0.0 && vb > 0.0);
            let (ek, ep) = (platform.kinetic + tb, platform.potential + vb);
            assert!(
                (e.kinetic - ek).abs() < 1e-12 * ek,
                "N = {n}, m_b = {ball_kg}: T = {} vs {ek}",
                e.kinetic
            );
            assert!(
                (e.potential - ep).abs() < 1e-12 * ep,
                "N = {n}, m_b = {ball_kg}: V = {} vs {ep}",
                e.potential
            );
        }

        let e0 = model.energy(&x0).total();
        let mut samp = Sampler::new(0.01);
        free_run(&model, &x0, 20.0, 1e-10, &mut samp);
        let worst = samp
            .states
            .iter()
            .map(|x| ((model.energy(x).total() - e0) / e0).abs())
            .fold(0.0, f64::max);
        eprintln!("N = {n}, m_b = {ball_kg} kg: relative energy drift over 20 s {worst:.2e}");
        assert!(
            worst < 1e-6,
            "N = {n}, m_b = {ball_kg}: relative energy drift {worst:e}"
        );
        // the motion is not trivial: energy moves between T and V, the array turns, and
        // the balls' share of the kinetic energy is what their mass makes it
        let kmax = samp
            .states
            .iter()
            .map(|x| model.energy(x).kinetic)
            .fold(0.0, f64::max);
        assert!(kmax > 0.3 * e0, "N = {n}");
        assert!(
            max_abs(&samp.component(2)) > 0.01,
            "N = {n}: θ stays near zero"
        );
        let ball_share = samp
            .states
            .iter()
            .map(|x| ball_energy(g, &sys, x).0)
            .fold(0.0, f64::max);
        assert!(ball_share > 0.1 * ball_kg / g.total_mass * kmax, "N = {n}");
    }
}

#[test]
fn energy_is_conserved_n1() {
    energy_is_conserved(Ball1::new, 1);
}

#[test]
fn energy_is_conserved_n3() {
    energy_is_conserved(Ball3::new, 3);
}

// --- 2. the massless limit

struct Rng(u64);
impl Rng {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[test]
fn massless_balls_give_the_plain_model_exactly() {
    let mut rng = Rng(2024);
    let mut worst = 0.0f64;
    for e in [[0.0, 0.0], [0.05, 0.122], [-0.14, 0.36]] {
        let mut sys = system(3, 0.0);
        sys.ex_m = e[0];
        sys.ey_m = e[1];
        let ball = Ball3::new(&sys).unwrap();
        let plain = Plain3::new(&sys).unwrap();
        let g = plain.geometry();
        // the spherical centre, the cone and the lip
        for amp in [0.02, 0.15, 0.2] {
            for _ in 0..100 {
                let x = random_state(g, &mut rng, amp);
                let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
                let mut a = vec![0.0; x.len()];
                let mut b = vec![0.0; x.len()];
                ball.rhs(&x, ag, &mut a);
                plain.rhs(&x, ag, &mut b);
                let scale = max_abs(&b);
                let d = a
                    .iter()
                    .zip(&b)
                    .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(d <= 1e-12 * scale, "e = {e:?}: {d:e}\n{a:?}\n{b:?}");
                worst = worst.max(d / scale);
                let (ea, eb) = (ball.energy(&x), plain.energy(&x));
                assert!((ea.total() - eb.total()).abs() <= 1e-12 * eb.total());
            }
        }
    }
    eprintln!("m_b = 0: worst normwise relative rhs difference {worst:.1e}");
    // and the massless model refuses massive balls rather than ignoring them
    assert!(Plain3::new(&system(3, 1.0)).is_err());
}

/// The AVX2 lane code (`rhs` and `jacobian`, where the CPU has AVX2) and the scalar code
/// agree with massive balls, whose mass-matrix terms are summed over the lanes (and masked out of the
/// half group's padding lanes for N = 2).
macro_rules! lanes_agree {
    ($model:ty, $n:expr) => {{
        let mut rng = Rng(31 + $n);
        let mut sys = system($n, 4.0);
        sys.ex_m = 0.05;
        let m = <$model>::new(&sys).unwrap();
        for amp in [0.02, 0.15, 0.2] {
            for _ in 0..100 {
                let x = random_state(m.geometry(), &mut rng, amp);
                let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
                let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                m.rhs(&x, ag, &mut a);
                m.rhs_portable(
                    x.as_slice().try_into().unwrap(),
                    ag,
                    b.as_mut_slice().try_into().unwrap(),
                );
                let d = a
                    .iter()
                    .zip(&b)
                    .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(d <= 1e-13 * max_abs(&b), "N = {}: {d:e}", $n);
                // the state Jacobian too, column by column
                let ns = x.len();
                let mut jac = ris_core::nalgebra::DMatrix::zeros(ns, ns);
                let mut js = vec![0.0; ns * ns];
                m.jacobian(&x, ag, &mut jac);
                m.jacobian_portable(
                    x.as_slice().try_into().unwrap(),
                    ag,
                    js.as_mut_slice().try_into().unwrap(),
                );
                for (p, q) in jac.as_slice().chunks(ns).zip(js.chunks(ns)) {
                    let d = p
                        .iter()
                        .zip(q)
                        .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
                    assert!(d <= 1e-11 * max_abs(q).max(1e-300), "N = {}: {d:e}", $n);
                }
            }
        }
    }};
}

#[test]
fn ball_models_lane_code_agrees_with_the_scalar_code() {
    lanes_agree!(Ball1, 1);
    lanes_agree!(Ball2, 2);
    lanes_agree!(Ball3, 3);
}

/// A random state with the balls in the spherical centre, the cone or the lip.
fn random_state(g: &Geometry, rng: &mut Rng, amp: f64) -> Vec<f64> {
    let ang = rng.range(0.0, 2.0 * PI);
    let rad = amp * rng.range(0.5, 1.0);
    let mut x = vec![0.0; g.n_states()];
    x[0] = rad * ang.cos();
    x[1] = rad * ang.sin();
    x[2] = rng.range(-0.05, 0.05);
    for v in &mut x[3..6] {
        *v = rng.range(-0.8, 0.8);
    }
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x, i);
        let split = rng.range(0.3, 0.7);
        x[BALLS + 2 * i] = split * p[0] + rng.range(-0.01, 0.01);
        x[BALLS + 2 * i + 1] = split * p[1] + rng.range(-0.01, 0.01);
    }
    x
}

#[test]
fn ball_parameters_reach_the_model_and_the_ball_radius_drops_out() {
    const { assert!(Ball3::BALL_INERTIA && !Plain3::BALL_INERTIA) };
    assert_eq!(Ball3::CABINETS, 3);
    assert_eq!(Ball3::N_STATES, 22);
    assert_eq!(Ball3::PARAMETERS.len(), Plain3::PARAMETERS.len() + 2);
    assert_eq!(
        Ball3::PARAMETERS[Ball3::PARAMETERS.len() - 2..],
        ["mb", "rb"]
    );
    let mut sys = system(3, 7.5);
    sys.balls.radius_m = 0.03;
    let model = Ball3::new(&sys).unwrap();
    assert_eq!(model.params()[Ball3::PARAMETERS.len() - 2..], [7.5, 0.03]);
    // I_b = 2/5 m_b ρ_b² and ω_b = |ṙ|/ρ_b: the rolling energy 1/5 m_b |ṙ|² does not depend on
    // ρ_b, and neither does the motion
    let mut big = sys.clone();
    big.balls.radius_m = 0.1;
    let other = Ball3::new(&big).unwrap();
    let mut rng = Rng(77);
    let g = model.geometry();
    for amp in [0.02, 0.15, 0.2] {
        for _ in 0..50 {
            let x = random_state(g, &mut rng, amp);
            let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
            let mut a = vec![0.0; x.len()];
            let mut b = vec![0.0; x.len()];
            model.rhs(&x, ag, &mut a);
            other.rhs(&x, ag, &mut b);
            let d = a
                .iter()
                .zip(&b)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            assert!(d <= 1e-12 * max_abs(&b), "{d:e}");
        }
    }
}

#[test]
fn ball_model_jacobian_agrees_with_central_differences() {
    let mut rng = Rng(31);
    for mb in [2.0, 20.0] {
        let mut sys = system(3, mb);
        sys.ex_m = 0.05;
        let model = Ball3::new(&sys).unwrap();
        let g = model.geometry();
        let dim = model.n_states();
        let pattern: std::collections::HashSet<(usize, usize)> = Ball3::JACOBIAN_SPARSITY
            .iter()
            .map(|(r, c)| (*r as usize, *c as usize))
            .collect();
        let mut jac = ris_core::nalgebra::DMatrix::zeros(dim, dim);
        let (mut fp, mut fm) = (vec![0.0; dim], vec![0.0; dim]);
        for amp in [0.02, 0.15, 0.2] {
            for _ in 0..5 {
                let x = random_state(g, &mut rng, amp);
                let ag = [rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)];
                assert!(model.jacobian(&x, ag, &mut jac));
                let scale = jac.amax();
                for j in 0..dim {
                    let col = (0..dim).fold(0.0f64, |m, i| m.max(jac[(i, j)].abs()));
                    let h = 1e-7 * (1.0 + x[j].abs());
                    let (mut xp, mut xm) = (x.clone(), x.clone());
                    xp[j] += h;
                    xm[j] -= h;
                    model.rhs(&xp, ag, &mut fp);
                    model.rhs(&xm, ag, &mut fm);
                    for i in 0..dim {
                        let fd = (fp[i] - fm[i]) / (2.0 * h);
                        assert!(
                            (fd - jac[(i, j)]).abs() <= 1e-6 * col + 1e-12 * scale,
                            "m_b = {mb}, amp {amp}: ({i},{j}) {} vs FD {fd}",
                            jac[(i, j)]
                        );
                        if fd.abs() > 1e-9 * scale {
                            assert!(pattern.contains(&(i, j)), "({i},{j}) outside the pattern");
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn the_response_converges_linearly_to_the_massless_model() {
    let pulse = Excitation::new(TablePulse::default(), 1.0, 90.0);
    let mut opts = SimOptions::new(8.0);
    opts.step.tol = Tolerances::new(1e-11, 1e-14);
    let plain = simulate(
        &Plain3::new(&system(3, 0.0)).unwrap(),
        &pulse,
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    assert!(plain.peaks.d_max_m > 0.1, "the pulse moved the array");
    let masses = [1.0, 0.1, 0.01, 0.001];
    let mut d_diff = Vec::new();
    let mut x_diff = Vec::new();
    for mb in masses {
        let r = simulate(
            &Ball3::new(&system(3, mb)).unwrap(),
            &pulse,
            &opts,
            &mut NoObserver,
        )
        .unwrap();
        d_diff.push((r.peaks.d_max_m - plain.peaks.d_max_m).abs());
        let dx: Vec<f64> = r
            .final_state
            .iter()
            .zip(&plain.final_state)
            .map(|(a, b)| a - b)
            .collect();
        x_diff.push(max_abs(&dx) / max_abs(&plain.final_state));
    }
    for k in 0..masses.len() {
        eprintln!(
            "m_b = {:>5} kg: |Δd_max| = {:.3e} m ({:.3e} m/kg), final state {:.3e} ({:.3e} /kg)",
            masses[k],
            d_diff[k],
            d_diff[k] / masses[k],
            x_diff[k],
            x_diff[k] / masses[k]
        );
    }
    // first order in m_b: each tenfold reduction of the mass divides the difference by ~10
    for k in 0..masses.len() - 1 {
        for (what, diff) in [("d_max", &d_diff), ("final state", &x_diff)] {
            let ratio = diff[k] / diff[k + 1];
            assert!(
                (7.0..14.0).contains(&ratio),
                "{what}: m_b {} -> {}: difference shrank {ratio:.2} times",
                masses[k],
                masses[k + 1]
            );
        }
    }
    assert!(d_diff[masses.len() - 1] < 1e-5 * plain.peaks.d_max_m);
}

// --- 3. the small-amplitude period

/// Times at which `x[k]` crosses zero upwards, located on the dense output by bisection.
struct UpCrossings {
    k: usize,
    times: Vec<f64>,
    buf: Vec<f64>,
}

impl Observer for UpCrossings {
    fn step(&mut self, s: &dyn DenseOutput) -> ControlFlow<()> {
        let (a, b) = (s.y_prev()[self.k], s.y()[self.k]);
        if a < 0.0 && b >= 0.0 {
            self.buf.resize(s.y().len(), 0.0);
            let (mut lo, mut hi) = (s.t_prev(), s.t());
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                s.interpolate(mid, &mut self.buf);
                if self.buf[self.k] < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            self.times.push(0.5 * (lo + hi));
        }
        ControlFlow::Continue(())
    }
}

/// The measured period of pure translation along X from u_x = `amp` at rest.
fn measured_period<M: Model>(model: &M, amp: f64) -> f64 {
    let x0 = displaced(model.geometry(), [amp, 0.0], 0.0, [0.0; 3]);
    let mut obs = UpCrossings {
        k: 0,
        times: Vec::new(),
        buf: Vec::new(),
    };
    let mut samp = Sampler::new(0.01);
    free_run(model, &x0, 12.0, 1e-12, &mut (&mut obs, &mut samp));
    // it stays a pure translation in X
    for k in [1, 2, 4, 5] {
        assert!(max_abs(&samp.component(k)) < 1e-12 * amp, "state {k} moved");
    }
    let t = &obs.times;
    assert!(t.len() >= 10, "{} crossings", t.len());
    (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
}

/// The period derived by hand. In pure translation u(t) along X with θ = 0, every ball
/// sits halfway, r = q = u/2, moving at u̇/2 and rolling at |u̇|/(2ρ_b). The platform (mass
/// M = N m) has T = ½ M u̇²; each of the n balls ½ m_b (u̇/2)² + ½ (2/5 m_b ρ_b²)(u̇/(2ρ_b))²
/// = 7/10 m_b (u̇/2)²: T = ½ (M + 7/20 n m_b) u̇². The platform stands η(r) + η(q) = 2η(u/2)
/// above its rest height, each ball's centre η(u/2): V = (2M + n m_b) g η(u/2). So the motion
/// is that of a mass M_eff = M + 7/20 n m_b in the potential V(u).
///
/// Small amplitude: η(r) ≈ r²/(2R), V ≈ ½ (2M + n m_b) g/(4R) u², so
/// ω² = g/(2R) · (M + n m_b/2)/(M + 7/20 n m_b), T = 2π sqrt(2R/g) sqrt((M + 0.35 n m_b)/(M + 0.5 n m_b)).
fn linear_period(g: &Geometry, mb: f64) -> f64 {
    let (m, n) = (g.total_mass, g.bearings as f64);
    2.0 * PI
        * (2.0 * g.bowl.radius / g.gravity).sqrt()
        * ((m + 0.35 * n * mb) / (m + 0.5 * n * mb)).sqrt()
}

/// The same at amplitude A (within the spherical centre), from energy conservation:
/// T = 4 ∫₀^A du / u̇(u), with ½ M_eff u̇² = c (η(a) − η(u/2)), c = (2M + n m_b) g, a = A/2.
/// With S(r) = sqrt(R² − r²), η(a) − η(r) = (a² − r²)/(S(r) + S(a)), and u = A sin φ turns
/// the integral into the smooth T = 8 ∫₀^{π/2} sqrt(M_eff (S(a sin φ) + S(a)) / (2c)) dφ.
fn exact_period(g: &Geometry, mb: f64, amp: f64) -> f64 {
    let (m, n, rr) = (g.total_mass, g.bearings as f64, g.bowl.radius);
    let m_eff = m + 0.35 * n * mb;
    let c = (2.0 * m + n * mb) * g.gravity;
    let a = 0.5 * amp;
    assert!(a < g.bowl.sphere_radius());
    let s = |r: f64| (rr * rr - r * r).sqrt();
    let f = |phi: f64| (m_eff * (s(a * f64::sin(phi)) + s(a)) / (2.0 * c)).sqrt();
    // Simpson's rule: the integrand is smooth and periodic-like, 400 panels is exact here
    let k = 400;
    let h = 0.5 * PI / k as f64;
    let sum: f64 = (0..=k)
        .map(|i| {
            let w = if i == 0 || i == k {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * f(i as f64 * h)
        })
        .sum();
    8.0 * sum * h / 3.0
}

fn period_matches_the_hand_derivation<M: Model>(
    make: fn(&System) -> ris_core::Result<M>,
    n: usize,
) {
    for mb in [0.0, 20.0, 200.0] {
        let model = make(&undamped(n, mb, [0.0, 0.0])).unwrap();
        let g = model.geometry();
        let massless = linear_period(g, 0.0);
        // small amplitude: u = 0.5 mm, r = 0.25 mm; the linear formula neglects a relative
        // -(3/16)(r/R)² ≈ -7e-7 (the exact period below includes it)
        let t_small = measured_period(&model, 5e-4);
        let lin = linear_period(g, mb);
        // within the spherical centre: u = 20 mm, r = 10 mm (r_1 = 12 mm)
        let t_large = measured_period(&model, 0.02);
        let exact = exact_period(g, mb, 0.02);
        eprintln!(
            "N = {n}, m_b = {mb:>5} kg: T(0.5 mm) = {t_small:.9} s, derived {lin:.9} s \
             (massless {massless:.9} s, correction {:+.3e}, error {:.1e}); \
             T(20 mm) = {t_large:.9} s, derived {exact:.9} s (error {:.1e})",
            lin / massless - 1.0,
            t_small / lin - 1.0,
            t_large / exact - 1.0,
        );
        assert!(
            (t_small / lin - 1.0).abs() < 2e-6,
            "N = {n}, m_b = {mb}: small-amplitude period {t_small} vs derived {lin}"
        );
        assert!(
            (t_large / exact - 1.0).abs() < 1e-7,
            "N = {n}, m_b = {mb}: period at 20 mm {t_large} vs derived {exact}"
        );
        if mb > 0.0 {
            // the correction is resolved: it is far larger than the tolerance
            assert!((lin / massless - 1.0).abs() > 1000.0 * 2e-6);
        }
    }
}

#[test]
fn period_matches_the_hand_derivation_n1() {
    period_matches_the_hand_derivation(Ball1::new, 1);
}

#[test]
fn period_matches_the_hand_derivation_n3() {
    period_matches_the_hand_derivation(Ball3::new, 3);
}

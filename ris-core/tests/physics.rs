//! Physical invariants of the generic model, integrated with Dormand–Prince: energy
//! conservation, symmetry, and the known periods. Each fails if the physics is wrong.

use ris_core::damping::DampingModel;
use ris_core::integrate::{Dopri5, Dopri5Settings, Integrator, Observer, StepSettings, Tolerances};
use ris_core::model::Forced;
use ris_core::record::{Excitation, Still, TablePulse};
use ris_core::response::{Sampler, bearing_displacement_vector, energy, half_cycles};
use ris_core::state::BALLS;
use ris_core::{GenericModel, Geometry, Model, System};
use std::f64::consts::PI;

fn undamped(n: usize, ey: f64) -> System {
    let mut s = System::with_cabinets(n);
    s.ey_m = ey;
    s.damping.model = DampingModel::None;
    s
}

/// A state displaced by `u`, rotated by θ, balls halfway across each bearing, at rest.
fn displaced(g: &Geometry, u: [f64; 2], theta: f64, v: [f64; 3]) -> Vec<f64> {
    let mut x = vec![0.0; g.n_states()];
    x[0] = u[0];
    x[1] = u[1];
    x[2] = theta;
    x[3] = v[0];
    x[4] = v[1];
    x[5] = v[2];
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x, i);
        x[BALLS + 2 * i] = 0.5 * p[0];
        x[BALLS + 2 * i + 1] = 0.5 * p[1];
    }
    x
}

fn run<O: Observer>(
    model: &GenericModel,
    x0: &[f64],
    t_end: f64,
    rtol: f64,
    obs: &mut O,
) -> Vec<f64> {
    let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(Tolerances::new(
        rtol,
        rtol * 1e-3,
    ))));
    d.integrate(&Forced::new(model, Still), 0.0, x0, t_end, obs)
        .unwrap()
        .y
}

#[test]
fn energy_is_conserved_without_damping_or_input() {
    for n in [1, 4] {
        let mut s = undamped(n, 0.122);
        s.ex_m = 0.05;
        let model = GenericModel::new(&s).unwrap();
        let g = model.geometry();
        // displaced into the cone, rotated, moving and spinning
        let x0 = displaced(g, [0.06, -0.04], 0.02, [0.1, 0.2, -0.05]);
        let e0 = energy(g, &x0).total();
        let mut samp = Sampler::new(0.05);
        run(&model, &x0, 20.0, 1e-10, &mut samp);
        let worst = samp
            .states
            .iter()
            .map(|x| ((energy(g, x).total() - e0) / e0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "N = {n}: relative energy drift {worst:e}");
        // the motion is not trivial: the kinetic energy varies and the balls cross kinks
        let kmax = samp
            .states
            .iter()
            .map(|x| energy(g, x).kinetic)
            .fold(0.0, f64::max);
        assert!(kmax > 0.3 * e0, "N = {n}");
        let theta_range = samp.component(2).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(theta_range > 0.01, "N = {n}: θ stays near zero");
    }
}

#[test]
fn damping_dissipates_energy_monotonically() {
    let model = GenericModel::new(&System::with_cabinets(2)).unwrap();
    let g = model.geometry();
    let x0 = displaced(g, [0.0, 0.08], 0.0, [0.0, 0.0, 0.0]);
    let mut samp = Sampler::new(0.05);
    run(&model, &x0, 10.0, 1e-9, &mut samp);
    let e: Vec<f64> = samp.states.iter().map(|x| energy(g, x).total()).collect();
    for w in e.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-9),
            "energy rose: {} -> {}",
            w[0],
            w[1]
        );
    }
    assert!(e[e.len() - 1] < 0.7 * e[0]);
}

#[test]
fn symmetric_loading_stays_symmetric() {
    // e = 0 loaded at 90°: θ ≡ 0 and u_x ≡ 0
    for n in [1, 2, 4] {
        let mut s = System::with_cabinets(n);
        s.ey_m = 0.0;
        let model = GenericModel::new(&s).unwrap();
        let pulse = Excitation::new(TablePulse::default(), 1.0, 90.0);
        let mut samp = Sampler::new(0.01);
        let mut d = Dopri5::new(Dopri5Settings::default());
        d.integrate(
            &Forced::new(&model, &pulse),
            0.0,
            &vec![0.0; model.n_states()],
            20.0,
            &mut samp,
        )
        .unwrap();
        let uy = samp.component(1).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(uy > 0.05, "the pulse moved the platform");
        for k in [0, 2, 3, 5] {
            let worst = samp.component(k).iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(worst < 1e-12, "N = {n}: state {k} reached {worst:e}");
        }
    }
}

#[test]
fn small_amplitude_period_is_that_of_the_spherical_centre() {
    // pure translation in the spherical region: ü = −g u / (2R), T = 2π sqrt(2R/g) ≈ 1.011 s
    let model = GenericModel::new(&undamped(2, 0.0)).unwrap();
    let g = model.geometry();
    let x0 = displaced(g, [0.002, 0.0], 0.0, [0.0; 3]);
    let mut samp = Sampler::new(1e-3);
    run(&model, &x0, 10.0, 1e-10, &mut samp);
    let hc = half_cycles(&samp.times, &samp.component(0), 1e-5);
    assert!(hc.len() > 15);
    let mean: f64 = hc.iter().map(|c| c.period_s).sum::<f64>() / hc.len() as f64;
    let exact = 2.0 * PI * (2.0 * g.bowl.radius / g.gravity).sqrt();
    assert!((exact - 1.011).abs() < 5e-4);
    assert!(
        (mean - exact).abs() < 1e-4 * exact,
        "period {mean} vs {exact}"
    );
}

#[test]
fn cone_period_follows_the_constant_restoring_force() {
    // On the cone the restoring acceleration is g s, so a swing of amplitude A takes
    // T ≈ 4 sqrt(2A/(g s)); the spherical centre, where the force is weaker, lengthens it a
    // little.
    let model = GenericModel::new(&undamped(2, 0.0)).unwrap();
    let g = model.geometry();
    for a in [0.08, 0.13] {
        let x0 = displaced(g, [0.0, a], 0.0, [0.0; 3]);
        let mut samp = Sampler::new(1e-3);
        run(&model, &x0, 8.0, 1e-10, &mut samp);
        let hc = half_cycles(&samp.times, &samp.component(1), 1e-4);
        let t = hc[0].period_s;
        let cone = 4.0 * (2.0 * a / (g.gravity * g.bowl.slope)).sqrt();
        assert!(
            t > cone && t < 1.03 * cone,
            "A = {a}: T = {t}, cone estimate {cone}"
        );
        assert!(
            (hc[0].amplitude - a).abs() < 1e-4,
            "undamped amplitude kept"
        );
    }
}

//! The kink policies of Dormand–Prince: a step that ran across kinks is kept whole when
//! their bounded cost is within `kink_error` of its tolerance (default 0.1), or when it ran
//! across a mild kink with an error estimate within `kink_redo_error` (default 0), and is
//! redone to end on the earliest kink otherwise; both 0 step onto every kink. The bound
//! itself, `kink_jump`, is checked against one-sided differences of the generic model.

use ris_core::integrate::{NoObserver, StepSettings, Tolerances};
use ris_core::record::{Excitation, builtin};
use ris_core::{GenericModel, SimOptions, SimResult, System, simulate};

/// A setting that keeps steps within 1% of their tolerance across mild kinks.
const KEPT: f64 = 0.01;

/// N = 2 through 10 s of the built-in floor at scale 0.9 (impacts included), every kink
/// located but those `kink_redo_error` keeps.
fn run(rtol: f64, kink_redo_error: f64) -> SimResult {
    run_with(2, rtol, kink_redo_error, 0.0)
}

fn run_with(cabinets: usize, rtol: f64, kink_redo_error: f64, kink_error: f64) -> SimResult {
    let model = GenericModel::new(&System::with_cabinets(cabinets)).unwrap();
    let floor = Excitation::new(builtin::surrogate(), 0.9, 0.0);
    let step = StepSettings::new(Tolerances::new(rtol, 1e-9))
        .with_kink_redo_error(kink_redo_error)
        .with_kink_error(kink_error);
    let opts = SimOptions::new(10.0).with_step(step);
    simulate(&model, &floor, &opts, &mut NoObserver).unwrap()
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The largest relative difference of the three peaks.
fn peak_difference(a: &SimResult, b: &SimResult) -> f64 {
    let (p, q) = (&a.peaks, &b.peaks);
    relative(p.a_max_m_per_s2, q.a_max_m_per_s2)
        .max(relative(p.d_max_m, q.d_max_m))
        .max(relative(p.theta_max_rad, q.theta_max_rad))
}

#[test]
fn kept_steps_save_work_within_the_tolerance_and_zero_keeps_every_kink_exact() {
    let reference = run(1e-10, 0.0);
    assert_eq!(ris_core::integrate::settings::KINK_REDO_ERROR, 0.0);
    let exact = run(1e-4, 0.0);
    let kept = run(1e-4, KEPT);
    // every crossing redone costs a step; keeping most of them saves those steps
    assert!(
        kept.stats.rhs_evals < exact.stats.rhs_evals,
        "{:?} {:?}",
        kept.stats,
        exact.stats
    );
    assert!(kept.stats.rejected < exact.stats.rejected);
    // exact kinks: far more accurate than asked; kept steps: within the tolerance asked
    let (e_exact, e_kept) = (
        peak_difference(&exact, &reference),
        peak_difference(&kept, &reference),
    );
    assert!(e_exact < 1e-5, "{e_exact:e}");
    assert!(e_kept < 1e-3, "{e_kept:e}");
    // at a tight tolerance the steps are too close to it to be kept: kinks are located,
    // and the peaks are as exact as with every kink located (both within the reference's
    // own error, about 1e-8)
    let tight = run(1e-9, KEPT);
    let tight_exact = run(1e-9, 0.0);
    assert!(peak_difference(&tight, &reference) < 1e-7);
    assert!(peak_difference(&tight_exact, &reference) < 1e-7);
}

#[test]
fn negative_or_infinite_kink_settings_are_refused_naming_them() {
    let model = GenericModel::new(&System::with_cabinets(1)).unwrap();
    let floor = Excitation::new(builtin::surrogate(), 0.5, 0.0);
    let base = StepSettings::default;
    let cases = [
        ("kink_redo_error", base().with_kink_redo_error(-1.0)),
        ("kink_error", base().with_kink_error(-0.1)),
        ("kink_error", base().with_kink_error(f64::INFINITY)),
        ("kink_error", base().with_kink_error(f64::NAN)),
    ];
    for (field, step) in cases {
        let opts = SimOptions::new(1.0).with_step(step);
        let e = simulate(&model, &floor, &opts, &mut NoObserver).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
}

#[test]
fn bounded_kinks_save_most_redone_steps_and_stay_within_the_tolerance() {
    assert_eq!(ris_core::integrate::settings::KINK_ERROR, 0.1);
    for cabinets in [2, 8] {
        let reference = run_with(cabinets, 1e-10, 0.0, 0.0);
        for rtol in [1e-4, 1e-6, 1e-8] {
            let exact = run_with(cabinets, rtol, 0.0, 0.0);
            let bounded = run_with(cabinets, rtol, 0.0, 0.1);
            // fewer redone steps, fewer right-hand sides
            assert!(
                bounded.stats.rejected * 2 < exact.stats.rejected,
                "N = {cabinets}, rtol {rtol:e}: {:?} against {:?}",
                bounded.stats,
                exact.stats
            );
            assert!(bounded.stats.rhs_evals < exact.stats.rhs_evals);
            // the peaks stay within the tolerance asked for: a kink may take a tenth of a
            // step's tolerance, and steps aimed at kinks are as long as the tolerance allows
            // (measured: 1.5e-6 to 1.4e-5 at N = 8, where θ_max is 2.7 mrad and its error
            // is set by atol; 1e-7 to 1.5e-6 at N = 2)
            let e = peak_difference(&bounded, &reference);
            assert!(
                e < 20.0 * rtol.max(1e-6),
                "N = {cabinets}, rtol {rtol:e}: {e:e}"
            );
        }
    }
}

/// A state of N = 1 with ball `i` on the bowl at radius `radius`, along `dir`, the rest
/// moving and rotated.
fn state_with_ball_at(g: &ris_core::Geometry, i: usize, radius: f64, dir: [f64; 2]) -> Vec<f64> {
    use ris_core::state::{BALLS, OMEGA, THETA, UX, UY, VX, VY};
    let mut x = vec![0.0; g.n_states()];
    x[UX] = 0.03;
    x[UY] = -0.02;
    x[THETA] = 0.01;
    x[VX] = 0.3;
    x[VY] = -0.1;
    x[OMEGA] = 0.05;
    for b in 0..g.bearings {
        x[BALLS + 2 * b] = 0.01;
        x[BALLS + 2 * b + 1] = 0.004;
    }
    let n = dir[0].hypot(dir[1]);
    x[BALLS + 2 * i] = radius * dir[0] / n;
    x[BALLS + 2 * i + 1] = radius * dir[1] / n;
    x
}

#[test]
fn the_kink_jump_is_the_jump_of_the_models_derivative_across_the_edge_and_the_lip() {
    use ris_core::model::{Model, kink_jump};
    use ris_core::state::VX;
    let model = GenericModel::new(&System::with_cabinets(1)).unwrap();
    let g = model.geometry().clone();
    let [r1, ro] = g.bowl.kinks();
    for i in [0, 3] {
        for (k, edge) in [(4 * i, r1), (4 * i + 1, ro)] {
            let dir = [0.6, -0.8];
            let x = state_with_ball_at(&g, i, edge, dir);
            let jump = kink_jump(&g, &x, k).unwrap();
            assert_eq!(jump.start, VX);
            // one-sided derivatives of ẍ along the ball's radius, on each side of the kink,
            // in ρ = |r|² (dρ = 2 r dr)
            let h = 1e-7 * edge;
            let accel = |radius: f64| {
                let y = state_with_ball_at(&g, i, radius, dir);
                let mut dy = vec![0.0; y.len()];
                model.rhs(&y, [0.0, 0.0], &mut dy);
                [dy[VX], dy[VX + 1], dy[VX + 2]]
            };
            let (a0, am, ap) = (accel(edge), accel(edge - h), accel(edge + h));
            for j in 0..3 {
                let outside = (ap[j] - a0[j]) / h / (2.0 * edge);
                let inside = (a0[j] - am[j]) / h / (2.0 * edge);
                let measured = (outside - inside).abs();
                let scale = jump.bounds.iter().cloned().fold(0.0, f64::max);
                assert!(
                    (measured - jump.bounds[j]).abs() < 1e-4 * scale,
                    "bearing {i}, kink {k}, component {j}: measured {measured:e}, bound {:e}",
                    jump.bounds[j]
                );
            }
        }
    }
}

#[test]
fn the_hertzian_lip_has_no_bound_and_is_always_located() {
    use ris_core::model::kink_jump;
    let mut sys = System::with_cabinets(1);
    sys.bowl.lip = ris_core::system::LipKind::Hertz;
    let g = ris_core::Geometry::new(&sys).unwrap();
    let x = state_with_ball_at(&g, 0, g.bowl.kinks()[1], [1.0, 0.0]);
    assert!(kink_jump(&g, &x, 1).is_none());
    assert!(kink_jump(&g, &x, 0).is_some());
}

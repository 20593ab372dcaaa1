//! The kink policy of Dormand–Prince: a step that ran across a mild kink is kept whole when
//! its error estimate is within `kink_redo_error` of the tolerance, and redone to end on the
//! kink otherwise; 0 (the default) steps onto every kink.

use ris_core::integrate::{NoObserver, StepSettings, Tolerances};
use ris_core::record::{Excitation, builtin};
use ris_core::{GenericModel, SimOptions, SimResult, System, simulate};

/// A setting that keeps steps within 1% of their tolerance across mild kinks.
const KEPT: f64 = 0.01;

fn run(rtol: f64, kink_redo_error: f64) -> SimResult {
    let model = GenericModel::new(&System::with_cabinets(2)).unwrap();
    let floor = Excitation::new(builtin::surrogate(), 0.9, 0.0);
    let step = StepSettings::new(Tolerances::new(rtol, 1e-9)).with_kink_redo_error(kink_redo_error);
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
fn a_negative_kink_redo_error_is_refused_naming_it() {
    let model = GenericModel::new(&System::with_cabinets(1)).unwrap();
    let floor = Excitation::new(builtin::surrogate(), 0.5, 0.0);
    let step = StepSettings::default().with_kink_redo_error(-1.0);
    let e = simulate(
        &model,
        &floor,
        &SimOptions::new(1.0).with_step(step),
        &mut NoObserver,
    )
    .unwrap_err();
    assert!(e.to_string().contains("kink_redo_error"), "{e}");
}

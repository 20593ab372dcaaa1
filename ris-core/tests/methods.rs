//! The integration methods on the RIS model: they agree through impacts within their
//! tolerances, `auto` succeeds wherever a fixed method does, and failures say where.

use ris_core::integrate::{StepSettings, Tolerances};
use ris_core::model::compiled::{Compiled1, Compiled2, Compiled8};
use ris_core::record::{Excitation, builtin};
use ris_core::{Method, Model, SimOptions, SimResult, System, simulate};

fn run<M: Model>(
    m: &M,
    scale: f64,
    duration: f64,
    method: Method,
    rtol: f64,
) -> ris_core::Result<SimResult> {
    let rec = builtin::surrogate();
    let g = Excitation::new(&rec, scale, 0.0);
    let opts = SimOptions::new(duration)
        .with_method(method)
        .with_step(StepSettings::new(Tolerances::new(rtol, rtol * 1e-3)));
    simulate(m, &g, &opts, &mut ris_core::integrate::NoObserver)
}

fn sys(n: usize, so: f64) -> System {
    let mut s = System::with_cabinets(n);
    s.ey_m = 0.12;
    s.bowl.lip_slope = so;
    s
}

#[test]
fn methods_agree_through_impacts_within_their_tolerances() {
    for so in [1e2, 1e4] {
        let m = Compiled2::new(&sys(2, so)).unwrap();
        let reference = run(&m, 0.9, 7.0, Method::Dopri5, 1e-11).unwrap();
        assert!(
            reference.peaks.impact(),
            "the window must include an impact"
        );
        for method in Method::ALL {
            let r = run(&m, 0.9, 7.0, method, 1e-8).unwrap();
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            let (p, q) = (&r.peaks, &reference.peaks);
            assert!(
                rel(p.d_max_m, q.d_max_m) < 1e-4,
                "{} s_o={so}: d_max {} vs {}",
                method.name(),
                p.d_max_m,
                q.d_max_m
            );
            assert!(
                rel(p.a_max_m_per_s2, q.a_max_m_per_s2) < 1e-3,
                "{} s_o={so}: a_max {} vs {}",
                method.name(),
                p.a_max_m_per_s2,
                q.a_max_m_per_s2
            );
            let (ti, tr) = (
                p.first_impact_time_s.unwrap(),
                q.first_impact_time_s.unwrap(),
            );
            assert!(
                (ti - tr).abs() < 1e-5,
                "{} s_o={so}: first impact {ti} vs {tr}",
                method.name()
            );
        }
    }
}

#[test]
fn auto_succeeds_wherever_a_fixed_method_does() {
    for (n, so) in [(1, 1e2), (1, 1e6), (8, 1e2), (8, 1e6)] {
        for rtol in [1e-4, 1e-8] {
            let s = sys(n, so);
            let ok = |method| match n {
                1 => run(&Compiled1::new(&s).unwrap(), 0.9, 8.0, method, rtol).is_ok(),
                _ => run(&Compiled8::new(&s).unwrap(), 0.9, 8.0, method, rtol).is_ok(),
            };
            let fixed = [Method::Dopri5, Method::Radau5, Method::Rodas]
                .into_iter()
                .any(ok);
            if fixed {
                assert!(
                    ok(Method::Auto),
                    "auto failed at N={n} s_o={so} rtol={rtol} where a fixed method succeeded"
                );
            }
        }
    }
}

#[test]
fn a_failure_names_the_time_the_method_and_the_bearing_in_the_impact_region() {
    let m = Compiled2::new(&sys(2, 1e6)).unwrap();
    let rec = builtin::surrogate();
    let g = Excitation::new(&rec, 1.0, 0.0);
    for method in Method::ALL {
        let opts = SimOptions::new(30.0)
            .with_method(method)
            .with_step(StepSettings::default().with_max_steps(Some(3500)));
        let e = simulate(&m, &g, &opts, &mut ris_core::integrate::NoObserver)
            .unwrap_err()
            .to_string();
        let t = e
            .split("t = ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse::<f64>().ok());
        assert!(t.is_some_and(|t| t > 0.0 && t < 30.0), "{e}");
        assert!(
            e.contains(method.full_name().split('(').next().unwrap()),
            "{e}"
        );
        assert!(e.contains("bearing"), "{e}");
    }
}

#[test]
fn locating_kinks_makes_dormand_prince_more_accurate_not_less() {
    // the free response crosses the sphere-cone kink dozens of times; a step whose stages
    // straddle a kink must not hand its (inaccurate) interior state on
    let m = Compiled2::new(&System::with_cabinets(2)).unwrap();
    let pulse = Excitation::new(ris_core::record::TablePulse::default(), 1.0, 90.0);
    let go = |rtol: f64, kinks: bool| {
        let opts = SimOptions::new(20.0)
            .with_step(StepSettings::new(Tolerances::new(rtol, rtol * 1e-3)).with_kinks(kinks));
        simulate(&m, &pulse, &opts, &mut ris_core::integrate::NoObserver).unwrap()
    };
    let reference = go(1e-11, true).peaks;
    let err = |r: &SimResult| (r.peaks.d_max_m / reference.d_max_m - 1.0).abs();
    let (on, off) = (go(1e-6, true), go(1e-6, false));
    assert!(on.stats.kink_events > 10, "{}", on.stats.kink_events);
    assert!(
        err(&on) < 1e-6,
        "d_max error {:.2e} with kinks located",
        err(&on)
    );
    assert!(
        err(&on) < 0.1 * err(&off),
        "{:.2e} vs {:.2e}",
        err(&on),
        err(&off)
    );
}

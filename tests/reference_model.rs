//! Every Rust model against an independent Python implementation of the paper's equations
//! (tests/reference/: 106 states across N, eccentricity and bowl region, 20 of them with
//! cabinets of their own masses and eccentricities).

use ris_core::model::compiled::{Compiled1, Compiled2, Compiled4, Compiled8, CompiledAny};
use ris_core::{Cabinet, GenericModel, Model, System};
use serde_json::Value;

fn cases() -> Vec<Value> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/reference/cases.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn system_of(c: &Value) -> System {
    if let Some(list) = c["cabinet"].as_array() {
        let cabinets = list
            .iter()
            .map(|row| {
                let v = floats(row);
                Cabinet {
                    mass_kg: v[0],
                    ex_m: v[1],
                    ey_m: v[2],
                }
            })
            .collect();
        return System::with_cabinet_list(cabinets);
    }
    let mut s = System::with_cabinets(c["cabinets"].as_u64().unwrap() as usize);
    s.ex_m = c["ex_m"].as_f64().unwrap();
    s.ey_m = c["ey_m"].as_f64().unwrap();
    s
}

/// max_k |a_k − b_k| / max_k |b_k|
fn normwise(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn check_model<M: Model>(make: impl Fn(&System) -> Option<M>, tol: f64) -> usize {
    let mut checked = 0;
    for c in cases() {
        let sys = system_of(&c);
        let Some(model) = make(&sys) else { continue };
        let x = floats(&c["state"]);
        let ag = floats(&c["ag"]);
        let expect = floats(&c["xdot"]);
        let mut dx = vec![0.0; x.len()];
        model.rhs(&x, [ag[0], ag[1]], &mut dx);
        let err = normwise(&dx, &expect);
        assert!(
            err < tol,
            "{} N={} {}: relative error {err:e}",
            model.name(),
            sys.cabinets,
            c["kind"]
        );
        checked += 1;
    }
    checked
}

#[test]
fn generic_model_agrees_with_the_independent_reference() {
    let n = check_model(|s| GenericModel::new(s).ok(), 1e-10);
    assert_eq!(n, 106);
}

#[test]
fn compiled_models_agree_with_the_independent_reference() {
    let mut n = 0;
    n += check_model(|s| Compiled1::new(s).ok(), 1e-10);
    n += check_model(|s| Compiled2::new(s).ok(), 1e-10);
    n += check_model(|s| Compiled4::new(s).ok(), 1e-10);
    n += check_model(|s| Compiled8::new(s).ok(), 1e-10);
    // N = 3 has no unrolled model: every other case is covered
    assert_eq!(n, 106 - 20, "{n}");
}

#[test]
fn the_any_n_model_agrees_with_the_independent_reference() {
    // every case whose balls are massless, N = 3 too
    let massless = cases()
        .iter()
        .filter(|c| system_of(c).balls.mass_kg == 0.0)
        .count();
    let n = check_model(|s| CompiledAny::new(s).ok(), 1e-10);
    assert_eq!(n, massless);
    assert!(n >= 80, "{n}");
}

//! A user crate generates a model for an N that ris-core does not ship unrolled (N = 3)
//! with the re-exported `ris_model!`, and an any-N model, and uses them through the
//! `Model` trait and the inherent fixed-size methods: the generated code needs nothing of
//! ris-core but its public `__private` contract, and agrees with the generic model.

use ris_core::{GenericModel, Model};

ris_core::ris_model! {
    /// A three-cabinet array, generated in the user's crate.
    pub struct Array3;
    cabinets = 3;
}

ris_core::ris_model! {
    /// An array of any N, generated in the user's crate.
    pub struct AnyArray;
    cabinets = any;
}

#[test]
fn an_any_n_model_generated_outside_ris_core_agrees_with_the_generic_one() {
    for n in [3, 6] {
        let mut sys = ris_core::System::with_cabinets(n);
        sys.ex_m = 0.05;
        let model = AnyArray::new(&sys).unwrap();
        let generic = GenericModel::new(&sys).unwrap();
        let mut x = vec![0.0; model.n_states()];
        for (i, v) in x.iter_mut().enumerate() {
            *v = 0.01 * ((i * 7 % 11) as f64 - 5.0);
        }
        let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        model.rhs(&x, [0.4, -0.3], &mut a);
        generic.rhs(&x, [0.4, -0.3], &mut b);
        for (p, q) in a.iter().zip(&b) {
            assert!(
                (p - q).abs() <= 1e-12 * (1.0 + q.abs()),
                "N = {n}: {p} vs {q}"
            );
        }
    }
}

// the paper's balls: no rolling inertia unless asked for
const _: () = assert!(!Array3::BALL_INERTIA);

#[test]
fn a_model_generated_outside_ris_core_compiles_and_runs() {
    let sys = ris_core::System::with_cabinets(3);
    let model = Array3::new(&sys).expect("the paper's system with N = 3");
    assert_eq!(Array3::CABINETS, 3);
    assert_eq!(Array3::N_STATES, 6 + 4 * (3 + 1));
    assert_eq!(model.n_states(), Array3::N_STATES);
    assert!(!Array3::JACOBIAN_SPARSITY.is_empty());
    assert!(Array3::PARAMETERS.contains(&"m3") && Array3::PARAMETERS.contains(&"ey3"));

    // at rest in the bowl centres nothing moves
    let x = [0.0; Array3::N_STATES];
    let mut dx = [1.0; Array3::N_STATES];
    model.rhs_fixed(&x, [0.0, 0.0], &mut dx);
    assert!(dx.iter().all(|v| *v == 0.0), "{dx:?}");

    // a floor acceleration pushes the platform the other way
    let mut dx = vec![0.0; model.n_states()];
    model.rhs(&x, [1.0, 0.0], &mut dx);
    assert!(dx[3] < 0.0, "{dx:?}");

    // the energy of a displaced state is potential only
    let mut x = [0.0; Array3::N_STATES];
    x[0] = 0.01;
    for i in 0..8 {
        x[6 + 2 * i] = 0.005;
    }
    let e = model.energy(&x);
    assert_eq!(e.kinetic, 0.0);
    assert!(e.potential > 0.0);
    let [k, p] = model.energy_fixed(&x);
    assert_eq!((k, p), (e.kinetic, e.potential));

    // a system with the wrong N is refused
    assert!(Array3::new(&ris_core::System::with_cabinets(2)).is_err());
}

#[test]
fn the_user_crates_model_agrees_with_the_generic_one() {
    let mut sys = ris_core::System::with_cabinets(3);
    sys.ey_m = 0.2;
    let model = Array3::new(&sys).unwrap();
    let generic = GenericModel::new(&sys).unwrap();
    // a state with every ball displaced and moving, the platform rotated
    let x: Vec<f64> = (0..Array3::N_STATES)
        .map(|k| 0.01 * ((k as f64 * 0.7).sin() + 0.3))
        .collect();
    let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    model.rhs(&x, [0.8, -0.3], &mut a);
    generic.rhs(&x, [0.8, -0.3], &mut b);
    for (k, (u, v)) in a.iter().zip(&b).enumerate() {
        assert!(
            (u - v).abs() <= 1e-12 * (1.0 + v.abs()),
            "state {k}: {u} vs {v}"
        );
    }
}

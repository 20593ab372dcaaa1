// A user crate generates a model for an N that ris-core does not ship (N = 3) and uses it
// through the `Model` trait and the inherent fixed-size methods.

use ris_core::Model;

ris_macros::ris_model! {
    /// A three-cabinet array, generated in the user's crate.
    pub struct Array3;
    cabinets = 3;
}

fn main() {
    let sys = ris_core::System::with_cabinets(3);
    let model = Array3::new(&sys).expect("the paper's system with N = 3");
    assert_eq!(Array3::CABINETS, 3);
    assert_eq!(Array3::N_STATES, 6 + 4 * (3 + 1));
    assert_eq!(model.n_states(), Array3::N_STATES);
    assert!(!Array3::BALL_INERTIA);
    assert!(!Array3::JACOBIAN_SPARSITY.is_empty());
    assert!(Array3::PARAMETERS.contains(&"m"));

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

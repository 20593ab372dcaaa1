//! Arrays whose cabinets each have their own mass and eccentricity (`[[cabinet]]` tables):
//! equal cabinets listed one by one are the uniform array, an undamped array keeps its
//! energy, and an array and its mirror image give mirrored responses.

use ris_core::damping::DampingModel;
use ris_core::integrate::{Dopri5, Dopri5Settings, Integrator, StepSettings, Tolerances};
use ris_core::model::{AnyModel, Forced};
use ris_core::record::{Excitation, Still, TablePulse};
use ris_core::response::{Sampler, bearing_displacement_vector, energy};
use ris_core::state::BALLS;
use ris_core::{Cabinet, GenericModel, Model, SimOptions, System, simulate};

/// A row of `n` cabinets from 400 to 1 100 kg, their centres of mass scattered.
fn row(n: usize) -> System {
    let cabinets = (0..n)
        .map(|j| {
            let k = (5 * j + 2) % 7;
            Cabinet {
                mass_kg: 400.0 + 700.0 * k as f64 / 6.0,
                ex_m: 0.04 * (k as f64 - 3.0),
                ey_m: 0.09 * ((3 * j + 1) % 9) as f64 - 0.36,
            }
        })
        .collect();
    System::with_cabinet_list(cabinets)
}

/// A deterministic state with the balls inside the bowls, the platform moving.
fn state(m: &dyn Model, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let g = m.geometry();
    let mut x = vec![0.0; m.n_states()];
    for (k, scale) in [0.08, 0.08, 0.03, 0.4, 0.4, 0.1].iter().enumerate() {
        x[k] = scale * next();
    }
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x, i);
        let f = 0.5 + 0.3 * next();
        x[BALLS + 2 * i] = f * p[0];
        x[BALLS + 2 * i + 1] = f * p[1];
    }
    x
}

fn normwise(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

#[test]
fn equal_cabinets_listed_one_by_one_are_the_uniform_array() {
    for n in 1..=9 {
        let mut uniform = System::with_cabinets(n);
        uniform.ex_m = 0.04;
        let listed = System::with_cabinet_list(uniform.cabinet_list());
        let (a, b) = (
            AnyModel::new(&uniform).unwrap(),
            AnyModel::new(&listed).unwrap(),
        );
        let (ga, gb) = (
            GenericModel::new(&uniform).unwrap(),
            GenericModel::new(&listed).unwrap(),
        );
        for seed in 1..20 {
            let x = state(&a, seed);
            let ag = [0.7, -1.3];
            let mut f = [vec![0.0; x.len()], vec![0.0; x.len()]];
            a.rhs(&x, ag, &mut f[0]);
            b.rhs(&x, ag, &mut f[1]);
            // the compiled models take each cabinet's parameters: the same numbers
            if !matches!(a, AnyModel::Generic(_)) {
                assert_eq!(f[0], f[1], "N = {n}");
            }
            assert!(normwise(&f[1], &f[0]) < 1e-12, "N = {n}");
            ga.rhs(&x, ag, &mut f[0]);
            gb.rhs(&x, ag, &mut f[1]);
            assert!(normwise(&f[1], &f[0]) < 1e-12, "N = {n} generic");
        }
    }
}

/// An undamped row from a displaced, moving state (turning at `omega`, rotated by
/// `theta`): its states every 0.05 s over 20 s, and its geometry's energy at each.
fn free_motion(n: usize, theta: f64, omega: f64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut sys = row(n);
    sys.damping.model = DampingModel::None;
    let model = AnyModel::new(&sys).unwrap();
    let g = model.geometry();
    let mut x0 = vec![0.0; model.n_states()];
    (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]) = (0.06, -0.04, theta, 0.1, 0.2, omega);
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x0, i);
        x0[BALLS + 2 * i] = 0.5 * p[0];
        x0[BALLS + 2 * i + 1] = 0.5 * p[1];
    }
    let mut samples = Sampler::new(0.05);
    let tol = Tolerances::new(1e-10, 1e-13);
    let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(tol)));
    d.integrate(&Forced::new(&model, Still), 0.0, &x0, 20.0, &mut samples)
        .unwrap();
    let e = samples
        .states
        .iter()
        .map(|x| energy(g, x).total())
        .collect();
    (samples.states, e)
}

#[test]
fn an_undamped_row_keeps_its_energy() {
    for n in [2, 3, 4] {
        let (states, e) = free_motion(n, 0.02, -0.05);
        let drift = e
            .iter()
            .fold(0.0f64, |m, v| m.max(((v - e[0]) / e[0]).abs()));
        assert!(drift < 1e-6, "N = {n}: relative energy drift {drift:e}");
        let turned = states
            .iter()
            .fold(0.0f64, |m, x| m.max((x[2] - 0.02).abs()));
        assert!(turned > 0.01, "N = {n}: θ stays near its start");
    }
}

#[test]
fn an_undamped_row_started_without_turning_never_turns() {
    // each bearing's weight is its share of the cabinets' mass (Eq. 6), so the bowls'
    // restoring forces act at the centre of mass: a translation stays one, however
    // unequal the cabinets (Eq. 14's damping, not proportional to mass, would turn it)
    for n in [2, 3, 4] {
        let (states, _) = free_motion(n, 0.0, 0.0);
        let theta = states.iter().fold(0.0f64, |m, x| m.max(x[2].abs()));
        let travel = states.iter().fold(0.0f64, |m, x| m.max(x[0].hypot(x[1])));
        assert!(
            theta < 1e-12 && travel > 0.05,
            "N = {n}: θ {theta:e}, travel {travel}"
        );
    }
}

/// How a state maps to its mirror image's.
type StateMap = Box<dyn Fn(&[f64]) -> Vec<f64>>;

/// A mirror image of an array: its system, the floor angle it sees, and the map of states.
struct Mirror {
    system: System,
    angle_deg: f64,
    map: StateMap,
}

/// The mirror image of `sys` about the x axis (y → −y): each cabinet's e_y negated, the
/// floor at −α, u_y and θ negated, and each plank's two bearings swapped.
fn mirror_about_x(sys: &System, angle_deg: f64) -> Mirror {
    let mut system = sys.clone();
    for c in &mut system.per_cabinet {
        c.ey_m = -c.ey_m;
    }
    let n = sys.bearings();
    let map = move |x: &[f64]| {
        let mut y = x.to_vec();
        for k in [1, 2, 4, 5] {
            y[k] = -x[k];
        }
        for i in 0..n {
            let j = i ^ 1;
            y[BALLS + 2 * i] = x[BALLS + 2 * j];
            y[BALLS + 2 * i + 1] = -x[BALLS + 2 * j + 1];
        }
        y
    };
    Mirror {
        system,
        angle_deg: -angle_deg,
        map: Box::new(map),
    }
}

/// The mirror image of `sys` about the y axis (x → −x): the cabinets in reverse order with
/// e_x negated, the floor at 180° − α, u_x and θ negated, and the planks reversed.
fn mirror_about_y(sys: &System, angle_deg: f64) -> Mirror {
    let mut system = sys.clone();
    system.per_cabinet.reverse();
    for c in &mut system.per_cabinet {
        c.ex_m = -c.ex_m;
    }
    let planks = sys.cabinets + 1;
    let map = move |x: &[f64]| {
        let mut y = x.to_vec();
        for k in [0, 2, 3, 5] {
            y[k] = -x[k];
        }
        for p in 0..planks {
            for side in 0..2 {
                let (i, j) = (2 * p + side, 2 * (planks - 1 - p) + side);
                y[BALLS + 2 * i] = -x[BALLS + 2 * j];
                y[BALLS + 2 * i + 1] = x[BALLS + 2 * j + 1];
            }
        }
        y
    };
    Mirror {
        system,
        angle_deg: 180.0 - angle_deg,
        map: Box::new(map),
    }
}

/// The states of `sys` every 0.02 s under the table pulse at `angle_deg`.
fn history(sys: &System, angle_deg: f64) -> Vec<Vec<f64>> {
    let model = AnyModel::new(sys).unwrap();
    let pulse = Excitation::new(TablePulse::default(), 1.5, angle_deg);
    let mut samples = Sampler::new(0.02);
    let tol = Tolerances::new(1e-10, 1e-13);
    let mut d = Dopri5::new(Dopri5Settings::new(StepSettings::new(tol)));
    let x0 = vec![0.0; model.n_states()];
    d.integrate(&Forced::new(&model, &pulse), 0.0, &x0, 10.0, &mut samples)
        .unwrap();
    samples.states
}

#[test]
fn a_row_and_its_mirror_image_respond_as_mirror_images() {
    let angle = 30.0;
    for n in [2, 3, 4] {
        let sys = row(n);
        let original = history(&sys, angle);
        let scale = original
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for (axis, mirror) in [
            ("x", mirror_about_x(&sys, angle)),
            ("y", mirror_about_y(&sys, angle)),
        ] {
            let image = history(&mirror.system, mirror.angle_deg);
            assert_eq!(image.len(), original.len());
            let worst = original
                .iter()
                .zip(&image)
                .map(|(x, y)| {
                    let mapped = (mirror.map)(x);
                    let d = mapped
                        .iter()
                        .zip(y)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    d / scale
                })
                .fold(0.0, f64::max);
            assert!(worst < 1e-6, "N = {n}, about {axis}: {worst:e}");
            // the peaks, through the whole pipeline
            let opts = SimOptions::new(10.0);
            let run = |s: &System, a: f64| {
                let model = AnyModel::new(s).unwrap();
                let pulse = Excitation::new(TablePulse::default(), 1.5, a);
                simulate(&model, &pulse, &opts, &mut ris_core::integrate::NoObserver)
                    .unwrap()
                    .peaks
            };
            let (p, q) = (run(&sys, angle), run(&mirror.system, mirror.angle_deg));
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            assert!(rel(p.d_max_m, q.d_max_m) < 1e-5, "N = {n} about {axis}");
            assert!(rel(p.theta_max_rad, q.theta_max_rad) < 1e-5, "N = {n}");
            assert!(rel(p.a_max_m_per_s2, q.a_max_m_per_s2) < 1e-5, "N = {n}");
            // 1-based
            let cabinet = if axis == "y" {
                n + 1 - p.a_max_cabinet
            } else {
                p.a_max_cabinet
            };
            assert_eq!(cabinet, q.a_max_cabinet, "N = {n} about {axis}");
        }
    }
}

#[test]
fn the_mirror_test_sees_a_cabinet_out_of_place() {
    // swapping two unequal cabinets is not a mirror image: the test above would fail
    let sys = row(3);
    let mirror = mirror_about_y(&sys, 30.0);
    let mut wrong = mirror.system.clone();
    wrong.per_cabinet.swap(0, 1);
    let (original, image) = (history(&sys, 30.0), history(&wrong, mirror.angle_deg));
    let scale = original
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let worst = original
        .iter()
        .zip(&image)
        .map(|(x, y)| {
            normwise(&(mirror.map)(x), y) * y.iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale
        })
        .fold(0.0, f64::max);
    assert!(worst > 1e-3, "{worst:e}");
}

#[test]
fn a_row_symmetric_about_y_loaded_front_to_back_does_not_turn() {
    // e_x = 0 (or mirrored cabinets) and the floor along y: θ and u_x stay exactly 0 on the
    // compiled models (N = 1, 2, 4; to rounding at N = 8), through impacts with the lip
    let mirrored = |n: usize| {
        let mut sys = row(n);
        for j in 0..n / 2 {
            let c = sys.per_cabinet[j];
            sys.per_cabinet[n - 1 - j] = Cabinet { ex_m: -c.ex_m, ..c };
        }
        if n % 2 == 1 {
            sys.per_cabinet[n / 2].ex_m = 0.0;
        }
        sys
    };
    for n in [1, 2, 4, 8] {
        let mut uniform = System::with_cabinets(n);
        uniform.ey_m = 0.12;
        for sys in [uniform, mirrored(n)] {
            let model = AnyModel::new(&sys).unwrap();
            let pulse = Excitation::new(TablePulse::default(), 3.0, 90.0);
            let mut samples = Sampler::new(0.01);
            let mut d = Dopri5::new(Dopri5Settings::default());
            let x0 = vec![0.0; model.n_states()];
            d.integrate(&Forced::new(&model, &pulse), 0.0, &x0, 10.0, &mut samples)
                .unwrap();
            let largest = |k: usize| {
                samples
                    .component(k)
                    .iter()
                    .fold(0.0f64, |m, v| m.max(v.abs()))
            };
            assert!(!matches!(model, AnyModel::Generic(_)));
            if n == 8 {
                // 18 bearings in lanes of four: the sums run in an order that is not
                // mirror-symmetric, so the symmetry holds to rounding
                assert!(largest(2) < 1e-9 && largest(0) < 1e-9, "N = {n}");
                continue;
            }
            assert_eq!(largest(2), 0.0, "N = {n}: θ");
            assert_eq!(largest(0), 0.0, "N = {n}: u_x");
            assert!(largest(1) > 0.05, "N = {n}: the row moves");
        }
    }
}

//! The compiled (macro-generated) models against the generic reference: ẋ on thousands of
//! random states per N, ∂f/∂x against dual numbers and central differences, ∂f/∂p against
//! central differences, the derived energy against the reference energy, and whole
//! simulations.

use ris_core::integrate::NoObserver;
use ris_core::model::LaneCode;
use ris_core::model::compiled::{Compiled1, Compiled2, Compiled4, Compiled8, CompiledAny};
use ris_core::nalgebra::DMatrix;
use ris_core::record::{Excitation, TablePulse};
use ris_core::response::bearing_displacement_vector;
use ris_core::system::LipKind;
use ris_core::{Cabinet, GenericModel, Model, SimOptions, System, simulate};

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

#[derive(Clone, Copy, Debug)]
enum Where {
    Centre,
    NearZero,
    Cone,
    Lip,
}

/// A random state with the balls in the chosen region of the bowls.
fn random_state(m: &dyn Model, rng: &mut Rng, region: Where) -> Vec<f64> {
    let g = m.geometry();
    let mut x = vec![0.0; g.n_states()];
    let (amp, th) = match region {
        Where::Centre => (0.02, 0.003),
        Where::NearZero => (1e-9, 1e-10),
        Where::Cone => (0.15, 0.02),
        Where::Lip => (0.2, 0.1),
    };
    let ang = rng.range(0.0, std::f64::consts::TAU);
    let rad = amp * rng.range(0.5, 1.0);
    x[0] = rad * ang.cos();
    x[1] = rad * ang.sin();
    x[2] = rng.range(-th, th);
    x[3] = rng.range(-0.8, 0.8);
    x[4] = rng.range(-0.8, 0.8);
    x[5] = rng.range(-0.5, 0.5);
    for i in 0..g.bearings {
        let p = bearing_displacement_vector(g, &x, i);
        let split = rng.range(0.3, 0.7);
        x[6 + 2 * i] = split * p[0] + rng.range(-0.1, 0.1) * amp;
        x[7 + 2 * i] = split * p[1] + rng.range(-0.1, 0.1) * amp;
    }
    x
}

/// `n` cabinets of unequal masses (400 to 1 100 kg) and eccentricities, listed one by one.
fn unequal(n: usize, shift: usize) -> System {
    let cabinets = (0..n)
        .map(|j| {
            let k = (7 * j + 3 * shift) % 8;
            Cabinet {
                mass_kg: 400.0 + 100.0 * k as f64,
                ex_m: 0.06 * (k as f64 - 3.5),
                ey_m: 0.12 * ((5 * j + shift) % 8) as f64 - 0.42,
            }
        })
        .collect();
    System::with_cabinet_list(cabinets)
}

fn systems(n: usize) -> Vec<System> {
    let mut out = Vec::new();
    for (ex, ey) in [(0.0, 0.0), (0.0, 0.122), (0.05, -0.2), (-0.14, 0.36)] {
        for lip in [LipKind::Linear, LipKind::Hertz] {
            let mut s = System::with_cabinets(n);
            s.ex_m = ex;
            s.ey_m = ey;
            s.bowl.lip = lip;
            out.push(s);
        }
    }
    for (shift, lip) in [
        (0, LipKind::Linear),
        (1, LipKind::Hertz),
        (2, LipKind::Linear),
    ] {
        let mut s = unequal(n, shift);
        s.bowl.lip = lip;
        out.push(s);
    }
    out
}

fn normwise(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn agree_on_rhs<M: Model>(make: fn(&System) -> ris_core::Result<M>, n: usize) {
    let mut rng = Rng(n as u64 * 7919);
    let mut worst: f64 = 0.0;
    let mut count = 0;
    for sys in systems(n) {
        let fast = make(&sys).unwrap();
        let reference = GenericModel::new(&sys).unwrap();
        for region in [Where::Centre, Where::NearZero, Where::Cone, Where::Lip] {
            for _ in 0..150 {
                let x = random_state(&fast, &mut rng, region);
                let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
                let mut a = vec![0.0; x.len()];
                let mut b = vec![0.0; x.len()];
                fast.rhs(&x, ag, &mut a);
                reference.rhs(&x, ag, &mut b);
                let e = normwise(&a, &b);
                assert!(
                    e < 1e-12,
                    "N={n} {region:?} {:?}: {e:e}\n{a:?}\n{b:?}",
                    sys.cabinet_list()
                );
                worst = worst.max(e);
                count += 1;
            }
        }
    }
    assert!(count >= 4000);
    eprintln!("N = {n}: {count} states, worst normwise relative difference {worst:e}");
}

#[test]
fn compiled_rhs_agrees_with_generic_n1() {
    agree_on_rhs(Compiled1::new, 1);
}
#[test]
fn compiled_rhs_agrees_with_generic_n2() {
    agree_on_rhs(Compiled2::new, 2);
}
#[test]
fn compiled_rhs_agrees_with_generic_n4() {
    agree_on_rhs(Compiled4::new, 4);
}
#[test]
fn compiled_rhs_agrees_with_generic_n8() {
    agree_on_rhs(Compiled8::new, 8);
}

/// The scalar rhs (`rhs_portable`, what CPUs without AVX2 run) against the generic model
/// and against `rhs` (the AVX2 lane code where the CPU has it), on the same states.
macro_rules! portable_rhs_agrees {
    ($model:ty, $n:expr) => {{
        let mut rng = Rng($n as u64 * 4271);
        for sys in systems($n) {
            let fast = <$model>::new(&sys).unwrap();
            let reference = GenericModel::new(&sys).unwrap();
            for region in [Where::Centre, Where::NearZero, Where::Cone, Where::Lip] {
                for _ in 0..40 {
                    let x = random_state(&fast, &mut rng, region);
                    let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
                    let (mut a, mut b, mut c) =
                        (vec![0.0; x.len()], vec![0.0; x.len()], vec![0.0; x.len()]);
                    fast.rhs_portable(
                        x.as_slice().try_into().unwrap(),
                        ag,
                        a.as_mut_slice().try_into().unwrap(),
                    );
                    reference.rhs(&x, ag, &mut b);
                    fast.rhs(&x, ag, &mut c);
                    let (e, l) = (normwise(&a, &b), normwise(&c, &a));
                    assert!(e < 1e-12 && l < 1e-12, "N={} {region:?}: {e:e} {l:e}", $n);
                }
            }
            eprintln!("N = {}: rhs runs {}", $n, fast.lane_code().name());
        }
    }};
}

#[test]
fn portable_rhs_agrees_with_generic_and_with_the_lane_code() {
    portable_rhs_agrees!(Compiled1, 1);
    portable_rhs_agrees!(Compiled2, 2);
    portable_rhs_agrees!(Compiled4, 4);
    portable_rhs_agrees!(Compiled8, 8);
}

fn agree_on_jacobian<M: Model>(make: fn(&System) -> ris_core::Result<M>, n: usize) {
    agree_on_jacobian_within(make, n, Some(sparsity(n)));
}

/// [`agree_on_jacobian`], checking that `pattern` (if given) covers every nonzero.
fn agree_on_jacobian_within<M: Model>(
    make: fn(&System) -> ris_core::Result<M>,
    n: usize,
    pattern: Option<Vec<(usize, usize)>>,
) {
    let mut rng = Rng(n as u64 * 104729);
    let (mut entries, mut across_kinks) = (0usize, 0usize);
    for sys in systems(n).into_iter().step_by(3) {
        let fast = make(&sys).unwrap();
        let reference = GenericModel::new(&sys).unwrap();
        let dim = fast.n_states();
        let mut jf = DMatrix::zeros(dim, dim);
        let mut jd = DMatrix::zeros(dim, dim);
        for region in [Where::Centre, Where::Cone, Where::Lip] {
            for _ in 0..10 {
                let x = random_state(&fast, &mut rng, region);
                let ag = [rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)];
                assert!(fast.jacobian(&x, ag, &mut jf));
                reference.jacobian(&x, ag, &mut jd);
                let scale = jd.amax();
                for i in 0..dim {
                    for j in 0..dim {
                        let (a, b) = (jf[(i, j)], jd[(i, j)]);
                        assert!(
                            (a - b).abs() <= 1e-10 * scale,
                            "N={n} {region:?} ({i},{j}): {a} vs dual {b}"
                        );
                    }
                }
                // the sparsity pattern covers every nonzero
                let pattern: std::collections::HashSet<(usize, usize)> =
                    pattern.iter().flatten().copied().collect();
                for i in 0..dim {
                    for j in 0..dim {
                        if jd[(i, j)] != 0.0 && !pattern.is_empty() {
                            assert!(
                                pattern.contains(&(i, j)),
                                "N={n}: ({i},{j}) = {} outside the pattern",
                                jd[(i, j)]
                            );
                        }
                    }
                }
                // and central differences, to 1e-6 relative to each column's size, where
                // they converge: a difference over a bowl kink (the cone's edge, the lip)
                // is not a derivative, and is told by a quarter step disagreeing
                let mut fp = vec![0.0; dim];
                let mut fm = vec![0.0; dim];
                let mut quarter = vec![0.0; dim];
                for j in 0..dim {
                    let col = (0..dim).fold(0.0f64, |m, i| m.max(jf[(i, j)].abs()));
                    let h = 1e-7 * (1.0 + x[j].abs());
                    central(&fast, &x, ag, (j, h), (&mut fp, &mut fm), &mut quarter);
                    for i in 0..dim {
                        let fd = (fp[i] - fm[i]) / (2.0 * h);
                        // truncation, and the rounding of f itself over 2h
                        let rounding = 4.0 * f64::EPSILON * fp[i].abs().max(fm[i].abs()) / h;
                        let tol = 1e-6 * col + 1e-12 * scale + rounding;
                        entries += 1;
                        if (fd - quarter[i]).abs() > tol {
                            across_kinks += 1;
                            continue;
                        }
                        assert!(
                            (fd - jf[(i, j)]).abs() <= tol,
                            "N={n} {region:?} ({i},{j}): {} vs FD {fd}",
                            jf[(i, j)]
                        );
                    }
                }
            }
        }
    }
    eprintln!("N = {n}: {across_kinks} of {entries} differences across kinks");
    // a few states sit within 1e-7 of a kink, not many
    assert!(
        across_kinks * 100 < entries,
        "N={n}: {across_kinks} of {entries} across kinks"
    );
}

/// Central differences of `m`'s rhs in state `j` with step `h` into `fp`, `fm`, and the
/// quotient with step h/4 into `quarter`.
fn central<M: Model>(
    m: &M,
    x: &[f64],
    ag: [f64; 2],
    (j, h): (usize, f64),
    (fp, fm): (&mut [f64], &mut [f64]),
    quarter: &mut [f64],
) {
    let mut xs = x.to_vec();
    let mut difference = |step: f64, up: &mut [f64], down: &mut [f64]| {
        xs[j] = x[j] + step;
        m.rhs(&xs, ag, up);
        xs[j] = x[j] - step;
        m.rhs(&xs, ag, down);
    };
    difference(h / 4.0, fp, fm);
    for (q, (p, m)) in quarter.iter_mut().zip(fp.iter().zip(fm.iter())) {
        *q = (p - m) / (0.5 * h);
    }
    difference(h, fp, fm);
}

fn sparsity(n: usize) -> Vec<(usize, usize)> {
    let p: &[(u16, u16)] = match n {
        1 => &Compiled1::JACOBIAN_SPARSITY,
        2 => &Compiled2::JACOBIAN_SPARSITY,
        4 => &Compiled4::JACOBIAN_SPARSITY,
        _ => &Compiled8::JACOBIAN_SPARSITY,
    };
    p.iter().map(|(r, c)| (*r as usize, *c as usize)).collect()
}

#[test]
fn compiled_jacobian_agrees_with_duals_and_differences() {
    agree_on_jacobian(Compiled1::new, 1);
    agree_on_jacobian(Compiled2::new, 2);
    agree_on_jacobian(Compiled4::new, 4);
    agree_on_jacobian(Compiled8::new, 8);
}

#[test]
fn parameter_jacobian_agrees_with_differences() {
    let mut rng = Rng(99);
    for (lip, listed) in [
        (LipKind::Linear, false),
        (LipKind::Hertz, false),
        (LipKind::Linear, true),
    ] {
        let mut sys = if listed {
            unequal(2, 1)
        } else {
            System::with_cabinets(2)
        };
        sys.bowl.lip = lip;
        if !listed {
            sys.ex_m = 0.03;
        }
        let model = Compiled2::new(&sys).unwrap();
        let names = model.param_names();
        assert_eq!(names.len(), 4 + 6);
        let dim = model.n_states();
        let mut pj = DMatrix::zeros(dim, names.len());
        for region in [Where::Centre, Where::Cone, Where::Lip] {
            let x = random_state(&model, &mut rng, region);
            let ag = [1.0, -0.5];
            assert!(model.param_jacobian(&x, ag, &mut pj));
            for (k, name) in names.iter().enumerate() {
                let perturbed = |h: f64| {
                    let mut s = sys.clone();
                    match k {
                        0 => s.bowl.radius_m += h,
                        1 => s.bowl.slope += h,
                        2 => s.bowl.lip_radius_m += h,
                        3 => match lip {
                            LipKind::Linear => s.bowl.lip_slope += h,
                            LipKind::Hertz => s.bowl.hertz_k += h,
                            other => unreachable!("no lip stiffness for {other:?}"),
                        },
                        _ => {
                            let g = ris_core::Geometry::new(&s).unwrap();
                            s.damping.model = ris_core::damping::DampingModel::PerBearing;
                            s.damping.per_bearing_ns_per_m = g.damping.clone();
                            s.damping.per_bearing_ns_per_m[k - 4] += h;
                        }
                    }
                    let m = Compiled2::new(&s).unwrap();
                    let mut f = vec![0.0; dim];
                    m.rhs(&x, ag, &mut f);
                    f
                };
                let h = 1e-6 * [0.127, 0.095, 0.09, 100.0, 100.0][k.min(4)];
                let (fp, fm) = (perturbed(h), perturbed(-h));
                for i in 0..dim {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    let an = pj[(i, k)];
                    assert!(
                        (fd - an).abs() <= 1e-6 * an.abs() + 1e-9,
                        "{lip:?} {region:?} ∂f{i}/∂{name}: {an} vs FD {fd}"
                    );
                }
            }
        }
    }
}

#[test]
fn derived_energy_equals_the_reference_energy() {
    let mut rng = Rng(5);
    for sys in systems(4) {
        let model = Compiled4::new(&sys).unwrap();
        for region in [Where::Centre, Where::Cone, Where::Lip] {
            let x = random_state(&model, &mut rng, region);
            let a = model.energy(&x);
            let b = ris_core::response::energy(model.geometry(), &x);
            assert!((a.kinetic - b.kinetic).abs() < 1e-12 * b.kinetic.abs().max(1.0));
            assert!((a.potential - b.potential).abs() < 1e-12 * b.potential.abs().max(1.0));
        }
    }
}

#[test]
fn whole_simulations_agree_to_the_integrators_tolerance() {
    let pulse = Excitation::new(TablePulse::default(), 1.0, 30.0);
    let mut opts = SimOptions::new(8.0);
    opts.step.tol = ris_core::integrate::Tolerances::new(1e-9, 1e-12);
    // accelerations from each model's own rhs at the samples (the interpolant's derivative
    // would compare the two runs' interpolation errors)
    opts.peak_sampling = ris_core::response::PeakSampling::Model;
    for (n, sys) in [1, 2, 4, 8]
        .into_iter()
        .flat_map(|n| [(n, System::with_cabinets(n)), (n, unequal(n, 1))])
    {
        let generic = GenericModel::new(&sys).unwrap();
        let a = simulate(&generic, &pulse, &opts, &mut NoObserver).unwrap();
        let b = match n {
            1 => simulate(
                &Compiled1::new(&sys).unwrap(),
                &pulse,
                &opts,
                &mut NoObserver,
            ),
            2 => simulate(
                &Compiled2::new(&sys).unwrap(),
                &pulse,
                &opts,
                &mut NoObserver,
            ),
            4 => simulate(
                &Compiled4::new(&sys).unwrap(),
                &pulse,
                &opts,
                &mut NoObserver,
            ),
            _ => simulate(
                &Compiled8::new(&sys).unwrap(),
                &pulse,
                &opts,
                &mut NoObserver,
            ),
        }
        .unwrap();
        runs_agree(&a, &b, n);
    }
}

/// Two runs of one system, by the generic model (`a`) and a compiled one (`b`), agree.
///
/// Two runs at rtol 1e-9 whose right-hand sides differ in the last bits take different
/// steps; through 8 s of rotating motion their states drift apart (measured ~1e-10 with
/// the AVX2 lane code; the thresholds leave room for the portable code). With the
/// accelerations sampled from the interpolant's derivative instead of the rhs, a_max
/// would differ by up to 6e-5 at N = 1: its peak sits on a bowl kink, where the two runs'
/// interpolants differ by their interpolation errors.
fn runs_agree(a: &ris_core::SimResult, b: &ris_core::SimResult, n: usize) {
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    eprintln!(
        "N={n}: d {:e} a {:e} θ {:e} x {:e}",
        rel(b.peaks.d_max_m, a.peaks.d_max_m),
        rel(b.peaks.a_max_m_per_s2, a.peaks.a_max_m_per_s2),
        rel(b.peaks.theta_max_rad, a.peaks.theta_max_rad),
        normwise(&b.final_state, &a.final_state)
    );
    assert!(rel(b.peaks.d_max_m, a.peaks.d_max_m) < 1e-6, "N={n}");
    assert!(
        rel(b.peaks.a_max_m_per_s2, a.peaks.a_max_m_per_s2) < 1e-6,
        "N={n}"
    );
    assert!(
        rel(b.peaks.theta_max_rad, a.peaks.theta_max_rad) < 1e-5,
        "N={n}"
    );
    assert!(normwise(&b.final_state, &a.final_state) < 1e-5, "N={n}");
}

#[test]
fn wrong_n_is_a_clear_error() {
    let e = Compiled4::new(&System::with_cabinets(3))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("compiled for N = 4") && e.contains("N = 3"),
        "{e}"
    );
}

/// The any-N model for every N it serves in ris (1 to 12): ẋ against the generic model on
/// thousands of states per N, uniform and unequal arrays.
#[test]
fn any_n_rhs_agrees_with_generic_for_every_n_to_12() {
    for n in 1..=12 {
        agree_on_rhs(CompiledAny::new, n);
    }
}

/// The any-N model's state Jacobian against dual numbers and central differences, every
/// N from 1 to 12 (odd N have a half group of bearings).
#[test]
fn any_n_jacobian_agrees_with_duals_and_differences_for_every_n_to_12() {
    for n in 1..=12 {
        let pattern = [1, 2, 4, 8].contains(&n).then(|| sparsity(n));
        agree_on_jacobian_within(CompiledAny::new, n, pattern);
    }
}

/// The loop over groups computes what the unrolled lane code computes: the same template
/// and sums in the same order, its statics from `Geometry` instead of the parameters'
/// expressions (equal to rounding).
#[test]
fn any_n_agrees_with_the_unrolled_models() {
    fn check<M: Model>(fixed: &M, any: &CompiledAny, seed: u64) {
        let n = fixed.geometry().cabinets;
        let mut rng = Rng(31 * seed);
        let dim = fixed.n_states();
        let (mut a, mut b) = (vec![0.0; dim], vec![0.0; dim]);
        let (mut ja, mut jb) = (DMatrix::zeros(dim, dim), DMatrix::zeros(dim, dim));
        let mut worst = [0.0f64; 2];
        for region in [Where::Centre, Where::NearZero, Where::Cone, Where::Lip] {
            for _ in 0..100 {
                let x = random_state(fixed, &mut rng, region);
                let ag = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
                fixed.rhs(&x, ag, &mut a);
                any.rhs(&x, ag, &mut b);
                worst[0] = worst[0].max(normwise(&b, &a));
                fixed.jacobian(&x, ag, &mut ja);
                any.jacobian(&x, ag, &mut jb);
                worst[1] = worst[1].max(normwise(jb.as_slice(), ja.as_slice()));
                for (p, q) in ja.iter().zip(jb.iter()) {
                    assert_eq!(*p == 0.0, *q == 0.0, "N = {n}: the same zeros");
                }
            }
        }
        eprintln!(
            "N = {n}: any-N vs unrolled, rhs {:.1e}, Jacobian {:.1e}",
            worst[0], worst[1]
        );
        assert!(worst[0] < 1e-13 && worst[1] < 1e-12, "N = {n}: {worst:?}");
    }
    for (k, sys) in [1, 2, 4, 8]
        .into_iter()
        .flat_map(|n| [System::with_cabinets(n), unequal(n, 2)])
        .enumerate()
    {
        let n = sys.cabinets;
        let any = CompiledAny::new(&sys).unwrap();
        match n {
            1 => check(&Compiled1::new(&sys).unwrap(), &any, k as u64),
            2 => check(&Compiled2::new(&sys).unwrap(), &any, k as u64),
            4 => check(&Compiled4::new(&sys).unwrap(), &any, k as u64),
            _ => check(&Compiled8::new(&sys).unwrap(), &any, k as u64),
        }
    }
}

/// Without the lane code (CPUs without AVX2 and FMA) the any-N model is the generic model.
#[test]
fn any_n_without_lanes_runs_the_generic_code() {
    let sys = unequal(5, 1);
    let any = CompiledAny::new(&sys)
        .unwrap()
        .with_lane_code(LaneCode::Portable)
        .unwrap();
    assert_eq!(any.lane_code(), LaneCode::Portable);
    let generic = GenericModel::new(&sys).unwrap();
    let mut rng = Rng(5);
    let dim = any.n_states();
    let (mut a, mut b) = (vec![0.0; dim], vec![0.0; dim]);
    let (mut ja, mut jb) = (DMatrix::zeros(dim, dim), DMatrix::zeros(dim, dim));
    for _ in 0..50 {
        let x = random_state(&generic, &mut rng, Where::Cone);
        any.rhs(&x, [0.3, -0.2], &mut a);
        generic.rhs(&x, [0.3, -0.2], &mut b);
        assert_eq!(a, b);
        assert!(any.jacobian(&x, [0.3, -0.2], &mut ja));
        generic.jacobian(&x, [0.3, -0.2], &mut jb);
        assert_eq!(ja, jb);
    }
}

/// Whole simulations of arrays ris has no unrolled model for, against the generic model.
#[test]
fn any_n_simulations_agree_with_generic() {
    let pulse = Excitation::new(TablePulse::default(), 1.0, 30.0);
    let mut opts = SimOptions::new(8.0);
    opts.step.tol = ris_core::integrate::Tolerances::new(1e-9, 1e-12);
    opts.peak_sampling = ris_core::response::PeakSampling::Model;
    for sys in [System::with_cabinets(3), unequal(5, 1), unequal(10, 0)] {
        let n = sys.cabinets;
        let a = simulate(
            &GenericModel::new(&sys).unwrap(),
            &pulse,
            &opts,
            &mut NoObserver,
        )
        .unwrap();
        let b = simulate(
            &CompiledAny::new(&sys).unwrap(),
            &pulse,
            &opts,
            &mut NoObserver,
        )
        .unwrap();
        runs_agree(&a, &b, n);
    }
}

#[test]
fn any_n_refuses_what_it_does_not_model() {
    let mut sys = System::with_cabinets(3);
    sys.balls.mass_kg = 0.5;
    let e = CompiledAny::new(&sys).unwrap_err().to_string();
    assert!(e.contains("balls.mass_kg") && e.contains("massless"), "{e}");
    let e = CompiledAny::new(&System::with_cabinets(CompiledAny::MAX_CABINETS + 1));
    assert!(e.unwrap_err().to_string().contains("cabinets"));
}

//! Time per call of the right-hand side ẋ = f(x, ü_g) and of the state Jacobian ∂f/∂x,
//! compiled (`ris_model!`) against generic, for N = 1 to 12.
//!
//! Each iteration is one pass over the same 96 states from
//! `ris_core::model::representative_states` (spread over the spherical centre, the cone and
//! the lip, moving and rotated), so the time criterion reports per iteration is the time of
//! 96 calls; the throughput (`Throughput::Elements(96)`) is calls per second. The generic
//! Jacobian is by dual numbers, one column per pass (the reference, not the fast path);
//! `compiled` runs the best code the CPU has (`LaneCode`: the bearings four at a time in
//! AVX2 lanes, compiled with AVX-512VL's 32 registers where the CPU has them);
//! `compiled-avx2` is the AVX2 copy of the same lane code (timed on AVX-512 CPUs only);
//! `compiled-portable` the scalar code CPUs without AVX2 run; `compiled-any` the any-N
//! model (`CompiledAny`, the same lane code looped over the bearings; where the CPU runs
//! it), the compiled model of N = 3, 5-7 and 9-12.
//!
//! Groups `rhs/N=<N>` and `jacobian/N=<N>`, functions `compiled`, `compiled-avx2`,
//! `compiled-portable`, `compiled-any` and `generic`:
//!
//! ```sh
//! cargo bench --bench rhs
//! cargo bench --bench rhs -- 'rhs/N=8'
//! ```

#![allow(missing_docs)]

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use ris_core::model::compiled::{Compiled1, Compiled2, Compiled4, Compiled8, CompiledAny};
use ris_core::model::{LaneCode, representative_states};
use ris_core::nalgebra::DMatrix;
use ris_core::{GenericModel, Geometry, Model, System};
use std::hint::black_box;
use std::time::Duration;

/// States per iteration.
const STATES: usize = 96;
/// The floor acceleration (m/s²) every call sees (the same as `ris bench rhs`).
const AG: [f64; 2] = [0.7, -0.4];

fn configure(g: &mut BenchmarkGroup<'_, WallTime>) {
    g.throughput(Throughput::Elements(STATES as u64))
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
}

/// One pass of `m.rhs` over all the states.
fn bench_rhs<M: Model>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    m: &M,
    states: &[Vec<f64>],
) {
    let mut dx = vec![0.0; m.n_states()];
    g.bench_function(name, |b| {
        b.iter(|| {
            for x in states {
                m.rhs(black_box(x), black_box(AG), &mut dx);
                black_box(&dx);
            }
        })
    });
}

/// One pass of `m.jacobian` over all the states.
fn bench_jacobian<M: Model>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    m: &M,
    states: &[Vec<f64>],
) {
    let n = m.n_states();
    let mut jac = DMatrix::zeros(n, n);
    assert!(
        m.jacobian(&states[0], AG, &mut jac),
        "the {} model has no state Jacobian",
        m.name()
    );
    g.bench_function(name, |b| {
        b.iter(|| {
            for x in states {
                black_box(m.jacobian(black_box(x), black_box(AG), &mut jac));
                black_box(&jac);
            }
        })
    });
}

/// Both quantities for one N, compiled model `compiled` against the generic one; also by
/// `portable_rhs` and `portable`, the compiled code without AVX2 (what CPUs without it run).
fn bench_n<M: Model>(
    c: &mut Criterion,
    sys: &System,
    compiled: &M,
    avx2: Option<&M>,
    portable_rhs: impl Fn(&[f64], &mut [f64]),
    portable: impl Fn(&[f64], &mut [f64]),
) {
    let n = sys.cabinets;
    let generic = GenericModel::new(sys).expect("the default system is valid");
    let geom = Geometry::new(sys).expect("the default system is valid");
    let states = representative_states(&geom, STATES, 1);
    assert_eq!(compiled.n_states(), generic.n_states());

    let mut g = c.benchmark_group(format!("rhs/N={n}"));
    configure(&mut g);
    bench_rhs(&mut g, "compiled", compiled, &states);
    if let Some(m) = avx2 {
        bench_rhs(&mut g, "compiled-avx2", m, &states);
    }
    let mut dx = vec![0.0; compiled.n_states()];
    g.bench_function("compiled-portable", |b| {
        b.iter(|| {
            for x in &states {
                portable_rhs(black_box(x), &mut dx);
                black_box(&dx);
            }
        })
    });
    let any = any_n(sys);
    if let Some(m) = &any {
        bench_rhs(&mut g, "compiled-any", m, &states);
    }
    bench_rhs(&mut g, "generic", &generic, &states);
    g.finish();

    let mut g = c.benchmark_group(format!("jacobian/N={n}"));
    configure(&mut g);
    bench_jacobian(&mut g, "compiled", compiled, &states);
    if let Some(m) = avx2 {
        bench_jacobian(&mut g, "compiled-avx2", m, &states);
    }
    let mut js = vec![0.0; compiled.n_states().pow(2)];
    g.bench_function("compiled-portable", |b| {
        b.iter(|| {
            for x in &states {
                portable(black_box(x), &mut js);
                black_box(&js);
            }
        })
    });
    if let Some(m) = &any {
        bench_jacobian(&mut g, "compiled-any", m, &states);
    }
    bench_jacobian(&mut g, "generic", &generic, &states);
    g.finish();
}

/// The any-N model of `sys`, where the CPU runs its lane code.
fn any_n(sys: &System) -> Option<CompiledAny> {
    let m = CompiledAny::new(sys).expect("the default system is valid");
    (m.lane_code() != LaneCode::Portable).then_some(m)
}

/// The N without an unrolled model: the any-N model against the generic one.
fn any_n_models(c: &mut Criterion) {
    for n in [3, 5, 6, 7, 9, 10, 11, 12] {
        let sys = System::with_cabinets(n);
        let generic = GenericModel::new(&sys).expect("the default system is valid");
        let geom = Geometry::new(&sys).expect("the default system is valid");
        let states = representative_states(&geom, STATES, 1);
        let any = any_n(&sys);
        let mut g = c.benchmark_group(format!("rhs/N={n}"));
        configure(&mut g);
        if let Some(m) = &any {
            bench_rhs(&mut g, "compiled-any", m, &states);
        }
        bench_rhs(&mut g, "generic", &generic, &states);
        g.finish();
        let mut g = c.benchmark_group(format!("jacobian/N={n}"));
        configure(&mut g);
        if let Some(m) = &any {
            bench_jacobian(&mut g, "compiled-any", m, &states);
        }
        bench_jacobian(&mut g, "generic", &generic, &states);
        g.finish();
    }
}

fn models(c: &mut Criterion) {
    let sys = |n| System::with_cabinets(n);
    let valid = "the default system is valid";
    macro_rules! bench {
        ($model:ty, $n:expr) => {{
            let m = <$model>::new(&sys($n)).expect(valid);
            let r = |x: &[f64], dx: &mut [f64]| {
                m.rhs_portable(x.try_into().unwrap(), AG, dx.try_into().unwrap())
            };
            let p = |x: &[f64], js: &mut [f64]| {
                m.jacobian_portable(x.try_into().unwrap(), AG, js.try_into().unwrap())
            };
            // the AVX2 copy of the lane code, where the CPU runs the AVX-512VL one
            let avx2 = (m.lane_code() == LaneCode::Avx512)
                .then(|| m.clone().with_lane_code(LaneCode::Avx2))
                .flatten();
            bench_n(c, &sys($n), &m, avx2.as_ref(), r, p);
        }};
    }
    bench!(Compiled1, 1);
    bench!(Compiled2, 2);
    bench!(Compiled4, 4);
    bench!(Compiled8, 8);
}

criterion_group!(benches, models, any_n_models);
criterion_main!(benches);

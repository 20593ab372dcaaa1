//! `ris bench`: measured work and time, printed as one JSON line.

use super::args::SystemArgs;
use anyhow::Result;
use ris_core::Model;
use ris_core::kinematics::{Rotation, ball_and_contact};
use ris_core::model::{
    ANY_N_MAX_CABINETS, LaneCode, ModelChoice, ModelVisitor, representative_states, with_model,
};
use ris_core::nalgebra::DMatrix;
use ris_core::state::THETA;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;

/// Benchmarks.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Time per call of the right-hand side and the state Jacobian, compiled against generic, in one run.
    Rhs(RhsArgs),
    /// The paper's IDA grid timed on all cores, with per-N cost, where the time goes,
    /// accuracy against a tight reference and the growth with record length.
    Ida(super::bench_ida::Args),
    /// Work-precision study of the integrators (methods × kink handling × tolerances × s_o × N).
    Solvers(super::bench_solvers::Args),
    /// Calibration with sensitivity Jacobians against finite differences on the data/ records.
    Calibrate(super::bench_calibrate::Args),
}

/// Time the compiled and generic right-hand sides and Jacobians on the same states.
///
/// Prints nanoseconds per call (`compiled_rhs_ns`, `generic_rhs_ns`, `compiled_jacobian_ns`,
/// `generic_jacobian_ns`; the generic Jacobian is by dual numbers, one column per pass) and
/// their ratios; `compiled_code`, which code the compiled rhs and state Jacobian run on this
/// CPU (`avx512`: the AVX2 lanes compiled with AVX-512VL's 32 registers, `avx2`, or
/// `portable`, the scalar code); `compiled_portable_rhs_ns`, the scalar rhs (what CPUs
/// without AVX2 run), and on AVX-512 CPUs `compiled_avx2_rhs_ns` and
/// `compiled_avx2_jacobian_ns`, the AVX2 copy, timed alongside. States are spread over the spherical centre, the cone and the lip.
///
/// Also `bowl_kernel_floor_ns`: the time of only the bowl gradients every exact rhs must
/// evaluate (k(ρ) = η'(r)/r at the 2n ball–bowl contacts, each a square root and a
/// division, plus one `sin_cos` of θ), one contact at a time, on the same states;
/// `generic_rhs_ns` over it (`scalar_rhs_speedup_bound`) bounds the speed-up of any scalar
/// implementation of the same physics (the AVX2 lanes take four contacts at a time).
#[derive(clap::Args, Debug)]
pub struct RhsArgs {
    #[command(flatten)]
    system: SystemArgs,
    /// Seconds to spend timing each of the four quantities.
    #[arg(
        long,
        value_name = "SEC",
        default_value_t = 0.5,
        allow_negative_numbers = true
    )]
    seconds: f64,
    /// Number of distinct states cycled through (more states, more cache traffic).
    #[arg(long, value_name = "K", default_value_t = 96, value_parser = clap::value_parser!(u32).range(1..))]
    states: u32,
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Rhs(a) => rhs(a),
        Command::Ida(a) => super::bench_ida::run(a),
        Command::Solvers(a) => super::bench_solvers::run(a),
        Command::Calibrate(a) => super::bench_calibrate::run(a),
    }
}

struct Timer<'a> {
    states: &'a [Vec<f64>],
    seconds: f64,
}

/// ns per call of `f` over the states, repeated until `seconds` have passed.
fn time_per_call(states: &[Vec<f64>], seconds: f64, mut f: impl FnMut(&[f64])) -> f64 {
    for x in states {
        f(x);
    }
    let mut calls = 0u64;
    let start = Instant::now();
    loop {
        for x in states {
            f(black_box(x));
        }
        calls += states.len() as u64;
        let el = start.elapsed().as_secs_f64();
        if el >= seconds {
            return el * 1e9 / calls as f64;
        }
    }
}

impl ModelVisitor for Timer<'_> {
    type Output = (f64, f64, &'static str);
    fn visit<M: Model>(self, m: &M) -> (f64, f64, &'static str) {
        let n = m.n_states();
        let mut dx = vec![0.0; n];
        let mut jac = DMatrix::zeros(n, n);
        let ag = [0.7, -0.4];
        let rhs = time_per_call(self.states, self.seconds, |x| {
            m.rhs(x, ag, &mut dx);
            black_box(&dx);
        });
        let jacobian = time_per_call(self.states, self.seconds, |x| {
            m.jacobian(x, ag, &mut jac);
            black_box(&jac);
        });
        (rhs, jacobian, m.name())
    }
}

/// ns per state of the bowl-gradient evaluations alone (see [`RhsArgs`]).
fn kernel_floor(geom: &ris_core::Geometry, states: &[Vec<f64>], seconds: f64) -> f64 {
    let kern = geom.bowl.kernel();
    // θ, then |r_i|² and |q_i|² for every bearing, computed outside the timed loop
    let inputs: Vec<Vec<f64>> = states
        .iter()
        .map(|x| {
            let rot = Rotation::of_state(x);
            let mut v = vec![x[THETA]];
            for (i, xi) in geom.xi.iter().enumerate() {
                let (r, q) = ball_and_contact(x, &rot, i, *xi);
                v.push(r[0] * r[0] + r[1] * r[1]);
                v.push(q[0] * q[0] + q[1] * q[1]);
            }
            v
        })
        .collect();
    time_per_call(&inputs, seconds, |v| {
        let (s, c) = v[0].sin_cos();
        let mut acc = s + c;
        for rho in &v[1..] {
            acc += kern.k(*rho);
        }
        black_box(acc);
    })
}

/// What [`other_rhs_codes`] measures.
/// Per-call times (ns) of the compiled any-N model's rhs and Jacobian, where it runs its
/// lane code, and of the unrolled model's where ris ships one: measured in alternating
/// rounds, so that the two see the same machine; the fastest round of each, and the
/// median over the rounds of the ratio any-N / unrolled.
#[derive(Clone, Copy, Debug)]
struct AnyN {
    rhs: f64,
    jacobian: f64,
    unrolled: Option<(f64, f64)>,
    ratio: Option<(f64, f64)>,
}

fn any_n_times(sys: &ris_core::System, states: &[Vec<f64>], seconds: f64) -> Result<Option<AnyN>> {
    use ris_core::model::compiled::CompiledAny;
    if sys.cabinets > ANY_N_MAX_CABINETS || LaneCode::detect() == LaneCode::Portable {
        return Ok(None);
    }
    let any = ris_core::AnyModel::CompiledAny(CompiledAny::new(sys)?);
    let unrolled = ris_core::AnyModel::with_choice(sys, ModelChoice::Compiled)?;
    let unrolled = (unrolled.name() == "compiled").then_some(unrolled);
    const ROUNDS: usize = 21;
    let round = seconds / ROUNDS as f64;
    let timer = || Timer {
        states,
        seconds: round,
    };
    let (mut times, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        let (r, j, _) = any.visit(timer());
        times.push((r, j));
        if let Some(u) = &unrolled {
            let (ur, uj, _) = u.visit(timer());
            ratios.push((r, j, ur, uj));
        }
    }
    let fastest = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::MAX, f64::min);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let has_unrolled = !ratios.is_empty();
    Ok(Some(AnyN {
        rhs: fastest(&mut times.iter().map(|t| t.0)),
        jacobian: fastest(&mut times.iter().map(|t| t.1)),
        unrolled: has_unrolled.then(|| {
            (
                fastest(&mut ratios.iter().map(|t| t.2)),
                fastest(&mut ratios.iter().map(|t| t.3)),
            )
        }),
        ratio: has_unrolled.then(|| {
            (
                median(ratios.iter().map(|t| t.0 / t.2).collect()),
                median(ratios.iter().map(|t| t.1 / t.3).collect()),
            )
        }),
    }))
}

#[derive(Clone, Copy, Debug)]
struct OtherCodes {
    /// ns per call of the scalar rhs.
    portable_rhs: f64,
    /// ns per call of the AVX2 copy's rhs and state Jacobian, on AVX-512 CPUs.
    avx2: Option<(f64, f64)>,
    /// The lane code the model runs.
    code: LaneCode,
}

/// ns per call of the compiled model's scalar rhs and, where the CPU runs the AVX-512VL
/// copy of the lane code, of the AVX2 copy; and which lane code its `rhs` runs (`None`
/// without a compiled model for N).
fn other_rhs_codes(
    sys: &ris_core::System,
    states: &[Vec<f64>],
    seconds: f64,
) -> Result<Option<OtherCodes>> {
    use ris_core::model::compiled::{Compiled1, Compiled2, Compiled4, Compiled8};
    macro_rules! time {
        ($model:ty) => {{
            let m = <$model>::new(sys)?;
            let mut dx = [0.0; <$model>::N_STATES];
            let portable = time_per_call(states, seconds, |x| {
                m.rhs_portable(x.try_into().expect("state length"), [0.7, -0.4], &mut dx);
                black_box(&dx);
            });
            let code = m.lane_code();
            let avx2 = match code {
                LaneCode::Avx512 => m.clone().with_lane_code(LaneCode::Avx2).map(|m| {
                    let n = <$model>::N_STATES;
                    let (mut dx, mut jac) = (vec![0.0; n], DMatrix::zeros(n, n));
                    let rhs = time_per_call(states, seconds, |x| {
                        m.rhs(x, [0.7, -0.4], &mut dx);
                        black_box(&dx);
                    });
                    let jacobian = time_per_call(states, seconds, |x| {
                        m.jacobian(x, [0.7, -0.4], &mut jac);
                        black_box(&jac);
                    });
                    (rhs, jacobian)
                }),
                _ => None,
            };
            Some(OtherCodes {
                portable_rhs: portable,
                avx2,
                code,
            })
        }};
    }
    Ok(match sys.cabinets {
        1 => time!(Compiled1),
        2 => time!(Compiled2),
        4 => time!(Compiled4),
        8 => time!(Compiled8),
        _ => None,
    })
}

fn rhs(a: RhsArgs) -> Result<()> {
    let sys = a.system.build()?;
    let geom = ris_core::Geometry::new(&sys)?;
    let states = representative_states(&geom, a.states as usize, 1);
    let floor = kernel_floor(&geom, &states, a.seconds);
    let timer = || Timer {
        states: &states,
        seconds: a.seconds,
    };
    let (g_rhs, g_jac, _) = with_model(&sys, ModelChoice::Generic, timer())?;
    let compiled = if sys.cabinets <= ANY_N_MAX_CABINETS {
        Some(with_model(&sys, ModelChoice::Compiled, timer())?)
    } else {
        None
    };
    let (c_rhs, c_jac) = compiled.map_or((None, None), |(r, j, _)| (Some(r), Some(j)));
    let any_n = any_n_times(&sys, &states, a.seconds)?;
    let any_vs_unrolled = any_n.and_then(|a| a.ratio);
    let others = other_rhs_codes(&sys, &states, a.seconds)?;
    let portable_rhs = others.map(|o| o.portable_rhs);
    let avx2 = others.and_then(|o| o.avx2);
    let code = others.map(|o| o.code.name());
    let out = json!({
        "cabinets": sys.cabinets,
        "n_states": geom.n_states(),
        "compiled_rhs_ns": c_rhs,
        "generic_rhs_ns": g_rhs,
        "compiled_jacobian_ns": c_jac,
        "generic_jacobian_ns": g_jac,
        "rhs_speedup": c_rhs.map(|c| g_rhs / c),
        "jacobian_speedup": c_jac.map(|c| g_jac / c),
        "compiled_jacobian_in_rhs_calls": c_jac.zip(c_rhs).map(|(j, r)| j / r),
        "generic_jacobian": "dual numbers, one column per pass",
        "compiled_code": code,
        "compiled_model": compiled.map(|(_, _, name)| name),
        "any_n_rhs_ns": any_n.map(|a| a.rhs),
        "any_n_jacobian_ns": any_n.map(|a| a.jacobian),
        "unrolled_rhs_ns_alternating": any_n.and_then(|a| a.unrolled.map(|u| u.0)),
        "unrolled_jacobian_ns_alternating": any_n.and_then(|a| a.unrolled.map(|u| u.1)),
        "any_n_over_unrolled_rhs": any_vs_unrolled.map(|r| r.0),
        "any_n_over_unrolled_jacobian": any_vs_unrolled.map(|r| r.1),
        "compiled_portable_rhs_ns": portable_rhs,
        "compiled_avx2_rhs_ns": avx2.map(|a| a.0),
        "compiled_avx2_jacobian_ns": avx2.map(|a| a.1),
        "bowl_kernel_floor_ns": floor,
        "scalar_rhs_speedup_bound": g_rhs / floor,
        "states": states.len(),
    });
    out!("{out}");
    Ok(())
}

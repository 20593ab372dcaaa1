//! Expansion time of `ris_model!` per N: the whole pipeline after parsing
//! (`model::expand`: derivation, plan, emission), for N = 1, 2, 4, 8 without ball inertia.
//!
//! A proc-macro crate cannot export its internals, so the macro's modules are included by
//! path. Parsing the invocation (negligible) and the conversion into the compiler's
//! `proc_macro::TokenStream` (only possible inside a macro invocation) are not timed.
//! Before timing, one line per N gives the size of the generated code: the
//! `model::Sizes` fields, and the byte length, line count and `;` count of the token
//! stream's string (`to_string()` puts everything on very few lines, so the `;` count is
//! the better measure of statements).
//!
//! ```sh
//! cargo bench -p ris-macros --bench expansion
//! ```

#![allow(missing_docs)]

// The macro's modules, included as they are. Cargo compiles this target with `cfg(test)`
// but without the test harness, so their `#[cfg(test)]` modules are present with their
// `#[test]` functions stripped: their imports go unused, as do items only the macro uses.

#[allow(dead_code, unused_imports)]
#[path = "../src/any_n.rs"]
mod any_n;
#[allow(dead_code, unused_imports)]
#[path = "../src/emit/mod.rs"]
mod emit;
#[allow(dead_code, unused_imports)]
#[path = "../src/expr/mod.rs"]
mod expr;
#[allow(dead_code, unused_imports)]
#[path = "../src/mechanics.rs"]
mod mechanics;
#[allow(dead_code, unused_imports)]
#[path = "../src/model.rs"]
mod model;
#[allow(dead_code, unused_imports)]
#[path = "../src/parameters.rs"]
mod parameters;
#[allow(dead_code, unused_imports)]
#[path = "../src/plan.rs"]
mod plan;
#[allow(dead_code, unused_imports)]
#[path = "../src/spec.rs"]
mod spec;

use criterion::{BenchmarkId, Criterion, SamplingMode, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};

const CABINETS: [usize; 4] = [1, 2, 4, 8];

fn spec_for(n: usize) -> spec::Spec {
    syn::parse_str(&format!("pub struct Bench{n}; cabinets = {n};")).expect("the invocation parses")
}

/// What the macro does between parsing its input and returning its output.
fn expand(spec: &spec::Spec) -> (proc_macro2::TokenStream, model::Sizes) {
    model::expand(spec)
}

/// One line per N: what is generated, and how long one expansion took.
fn print_sizes() {
    for n in CABINETS {
        let spec = spec_for(n);
        let t = Instant::now();
        let (ts, s) = expand(&spec);
        let once = t.elapsed();
        let text = ts.to_string();
        println!(
            "expansion N={n}: graph_nodes={} rhs_lets={} jacobian_lets={} precomputed={} \
             jacobian_nonzeros={} lane_group_lets={:?} bytes={} lines={} semicolons={} \
             (one expansion {:.1} ms)",
            s.graph_nodes,
            s.rhs_lets,
            s.jacobian_lets,
            s.precomputed,
            s.jacobian_nonzeros,
            s.lane_group_lets,
            text.len(),
            text.lines().count(),
            text.matches(';').count(),
            once.as_secs_f64() * 1e3,
        );
    }
}

fn expansion(c: &mut Criterion) {
    print_sizes();
    let mut g = c.benchmark_group("expansion");
    g.sample_size(20)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for n in CABINETS {
        let spec = spec_for(n);
        g.bench_with_input(BenchmarkId::new("N", n), &spec, |b, spec| {
            b.iter(|| expand(black_box(spec)))
        });
    }
    g.finish();
}

criterion_group!(benches, expansion);
criterion_main!(benches);

//! `ris-peer`: the work-precision benchmark of ris against a diffsol Tsit45 peer.
//!
//! ```text
//! cargo run --release --manifest-path benches/peer/Cargo.toml -- [--quick] [--out DIR]
//!     [--cabinets LIST] [--record FILE] [--ris PATH] [--kink-redo-error E] [--kink-error K]
//! ```
//!
//! `--record` names the 12 s floor record CSV; without it the record is
//! `DIR/floor_12s_200hz.csv`, made once by `ris synth floor --duration 12 --dt 0.005` with
//! the ris binary at `--ris` (default: the checkout's `target/release/ris`).

use anyhow::{Context, Result, bail};
use ris_peer::bench::{
    self, Breakdown, Budget, Cell, EqualAccuracy, Pair, RhsCost, SamplingCheck, TABLE_RTOLS,
};
use ris_peer::check::{self, CABINETS, RHS_TOLERANCE};
use ris_peer::report::{self, RunInfo};
use ris_peer::runs::Floor;
use ris_peer::sysinfo;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The command line.
struct Args {
    quick: bool,
    cabinets: Vec<usize>,
    out: PathBuf,
    record: Option<PathBuf>,
    ris: PathBuf,
}

const USAGE: &str = "usage: ris-peer [--quick] [--cabinets LIST] [--out DIR] [--record FILE] [--ris PATH] [--kink-redo-error E] [--kink-error K]";

fn parse_args() -> Result<Args> {
    let mut a = Args {
        quick: false,
        cabinets: CABINETS.to_vec(),
        out: PathBuf::from("peer-out"),
        record: None,
        ris: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/release/ris"),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || {
            it.next()
                .with_context(|| format!("{flag} needs a value\n{USAGE}"))
        };
        match flag.as_str() {
            "--quick" => a.quick = true,
            "--cabinets" => {
                a.cabinets = value()?
                    .split(',')
                    .map(|v| v.trim().parse::<usize>())
                    .collect::<std::result::Result<_, _>>()
                    .context("--cabinets: expected a comma list of N, e.g. 3,5,12")?;
                if a.cabinets.is_empty() || a.cabinets.iter().any(|n| !(1..=12).contains(n)) {
                    bail!("--cabinets: each N must be 1 to 12\n{USAGE}");
                }
            }
            "--out" => a.out = value()?.into(),
            "--record" => a.record = Some(value()?.into()),
            "--ris" => a.ris = value()?.into(),
            "--kink-error" => {
                let k: f64 = value()?.parse().context("--kink-error")?;
                ris_peer::runs::KINK_ERROR
                    .set(k)
                    .map_err(|_| anyhow::anyhow!("--kink-error given twice"))?;
            }
            "--kink-redo-error" => {
                let e: f64 = value()?.parse().context("--kink-redo-error")?;
                ris_peer::runs::KINK_REDO_ERROR
                    .set(e)
                    .map_err(|_| anyhow::anyhow!("--kink-redo-error given twice"))?;
            }
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => bail!("unknown argument '{other}'\n{USAGE}"),
        }
    }
    Ok(a)
}

/// The record: the given file, or the one in the output folder, made if missing.
fn floor(a: &Args) -> Result<(Floor, PathBuf)> {
    let path = match &a.record {
        Some(p) => p.clone(),
        None => a.out.join("floor_12s_200hz.csv"),
    };
    if a.record.is_none() && !path.exists() {
        println!(
            "making the record: {} synth floor --duration 12 --dt 0.005",
            a.ris.display()
        );
        let status = Command::new(&a.ris)
            .args([
                "synth",
                "floor",
                "--duration",
                "12",
                "--dt",
                "0.005",
                "--out",
            ])
            .arg(&path)
            .status()
            .with_context(|| {
                format!(
                    "running {} (build it, or give --ris or --record)",
                    a.ris.display()
                )
            })?;
        if !status.success() {
            bail!("`ris synth floor` failed ({status})");
        }
    }
    Ok((Floor::from_file(&path)?, path))
}

/// The rhs check, printed; an error if it fails.
fn rhs_check(cabinets: &[usize], quick: bool) -> Result<f64> {
    let samples = if quick { 2_000 } else { 20_000 };
    let worst = check::check_all(cabinets, samples)?;
    println!(
        "rhs check: peer vs ris generic model, N = {cabinets:?}, {samples} random states each \
         (balls on sphere, cone and lip): worst relative difference {worst:.2e} (limit {RHS_TOLERANCE:e})"
    );
    Ok(worst)
}

/// Everything measured.
#[derive(Default)]
struct Measured {
    cells: Vec<Cell>,
    equal: Vec<EqualAccuracy>,
    sampling: Vec<SamplingCheck>,
    breakdown: Vec<Breakdown>,
    rhs: Vec<RhsCost>,
}

/// Prints one timed cell as it is measured.
fn progress(c: &Cell) {
    println!(
        "  rtol {:.0e}: ris {:.3} ms ({} steps, {} rejected, {} kinks), peer {:.3} ms ({} steps, {} rejected), {} runs each",
        c.ris_rtol,
        c.ris_ms,
        c.ris.steps,
        c.ris.rejected,
        c.ris.kinks,
        c.peer_ms,
        c.peer.steps,
        c.peer.rejected,
        c.reps
    );
}

/// The measurements of one array size, added to `m`.
fn measure_one(n: usize, floor: &Floor, budget: Budget, m: &mut Measured) -> Result<()> {
    let pair = Pair::new(n)?;
    let reference = bench::reference(&pair, floor)?;
    println!(
        "N = {n}: reference (ris rtol 1e-11, atol 1e-13): d_max {:.9} m, theta_max {:.9e} rad, a_max {:.6} g, {} rhs, {} kinks",
        reference.d_max,
        reference.theta_max,
        reference.a_max / ris_core::system::G,
        reference.rhs,
        reference.kinks
    );
    let start = m.cells.len();
    for rtol in TABLE_RTOLS {
        let c = bench::time_cell(&pair, floor, &reference, (rtol, rtol), budget)?;
        progress(&c);
        m.cells.push(c);
    }
    let table = &m.cells[start..];
    m.equal.push(bench::equal_accuracy(
        &pair, floor, &reference, table, budget,
    )?);
    m.sampling
        .push(bench::sampling_check(&pair, floor, &reference)?);
    m.breakdown
        .push(bench::breakdown(&pair, floor, &reference, budget)?);
    m.rhs.push(bench::rhs_cost(&pair, budget.min_reps));
    Ok(())
}

/// Prints the Markdown tables.
fn print_tables(m: &Measured) {
    println!(
        "\n## Work-precision\n\n{}",
        report::markdown_table(&m.cells)
    );
    println!("## Equal accuracy\n\n{}", report::markdown_equal(&m.equal));
    print!("{}", report::scan_lines(&m.equal));
    let sampling = report::markdown_sampling(&m.sampling);
    println!("\n## Where the peer's error comes from\n\n{sampling}");
    let breakdown = report::markdown_breakdown(&m.breakdown);
    println!("## Where the time goes (rtol 1e-4)\n\n{breakdown}");
    println!("## One right-hand side\n\n{}", report::markdown_rhs(&m.rhs));
}

fn main() -> Result<()> {
    let a = parse_args()?;
    let (machine, date) = (sysinfo::machine(), sysinfo::date_utc());
    println!("# ris vs diffsol Tsit45 peer\n\nmachine: {machine}\ndate: {date}\n");
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let worst = rhs_check(&a.cabinets, a.quick)?;
    let (floor, path) = floor(&a)?;
    println!(
        "record: {} ({} samples, {} s), scale 1, angle 0 deg; e_y = 0.12 m; atol {:e}\n",
        path.display(),
        floor.times().len(),
        floor.duration(),
        ris_peer::runs::ATOL
    );
    let mut m = Measured::default();
    for &n in &a.cabinets {
        measure_one(n, &floor, Budget::new(a.quick), &mut m)?;
    }
    print_tables(&m);
    let csv_path = a.out.join("work_precision.csv");
    std::fs::write(&csv_path, report::csv(&m.cells))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    println!("\nwrote {}", csv_path.display());
    let info = RunInfo {
        machine,
        date,
        quick: a.quick,
        rhs_check_worst: worst,
    };
    let Measured {
        cells,
        equal,
        sampling,
        breakdown,
        rhs,
    } = &m;
    println!(
        "{}",
        report::summary(&info, cells, equal, sampling, breakdown, rhs)
    );
    Ok(())
}

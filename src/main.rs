//! `ris`: rolling isolation system arrays from the command line.
//!
//! Subcommands parse arguments and print results; the physics lives in `ris-core`.

/// `println!` that returns a closed stdout (`ris ... | head`) as an error instead of
/// panicking; `main` then exits quietly.
macro_rules! out {
    ($($t:tt)*) => {
        $crate::cli::output::print_line(format_args!($($t)*))?
    };
}

mod cli;

use clap::{Parser, Subcommand};
use cli::{bench, calibrate, ida, output, rhs, simulate, spectrum, synth, system};

/// Rolling isolation system (RIS) arrays: simulate, cross-check, and describe systems.
///
/// Units are SI throughout (m, s, rad, kg) except accelerations reported in g
/// (g = 9.81 m/s²), always named in the output fields (`a_max_g`, `d_max_m`, ...).
#[derive(Parser, Debug)]
#[command(name = "ris", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Integrate an array through a floor motion or the free-response pulse; print peaks as one JSON line.
    Simulate(simulate::Args),
    /// Evaluate the state derivative ẋ = f(x, ü_g) at one point; print it as a JSON array (SI units).
    Rhs(rhs::Args),
    /// Print a complete, commented TOML description of a system (defaults are the paper's).
    System(system::Args),
    /// Incremental dynamic analysis over N, e_x, e_y, angle and scale; `ris ida merge` combines shards.
    Ida(ida::Args),
    /// Fit bowl slope and damping to free-response records (least squares on clarabel).
    Calibrate(calibrate::Args),
    /// The response spectrum of a record (CSV table; --plot for a Fig. 7-style overview).
    Spectrum(spectrum::Args),
    /// Make synthetic inputs (the built-in surrogate floor motion, and more like it).
    #[command(subcommand)]
    Synth(synth::Command),
    /// Benchmarks that print their work and time as one JSON line.
    #[command(subcommand)]
    Bench(bench::Command),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Rhs(a) => rhs::run(a),
        Command::System(a) => system::run(a),
        Command::Bench(c) => bench::run(c),
        Command::Ida(a) => ida::run(a),
        Command::Synth(c) => synth::run(c),
        Command::Spectrum(a) => spectrum::run(a),
        Command::Calibrate(a) => calibrate::run(a),
    };
    if let Err(e) = result {
        if output::is_closed_stdout(&e) {
            return;
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

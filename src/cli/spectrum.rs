//! `ris spectrum`: the response spectrum of a record, and a Fig. 7-style overview plot.

use anyhow::{Context, Result};
use ris_core::record::{Record, builtin};
use ris_core::spectrum::{log_periods, response_spectrum};
use ris_core::system::G;
use std::io::Write;
use std::path::PathBuf;

/// The pseudo-acceleration response spectrum of a record (exact for its piecewise-linear
/// samples), as a CSV table: period_s, psa_g, psv_m_per_s, sd_m.
///
/// `--plot` draws the record's displacement, velocity and acceleration and the spectrum,
/// like the paper's Fig. 7.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The record (CSV or AT2); `builtin` for the built-in surrogate.
    #[arg(value_name = "RECORD")]
    record: String,
    /// Damping ratio (0.02 = 2%).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    damping: f64,
    /// Shortest and longest period (s).
    #[arg(long, value_name = "LO,HI", default_value = "0.02,10", value_parser = super::args::parse_pair)]
    periods: [f64; 2],
    /// Number of periods (log-spaced).
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// For a biaxial record: which component (x or y).
    #[arg(long, default_value = "x", value_parser = ["x", "y"])]
    component: String,
    /// Write the table here instead of to standard output.
    #[arg(long, value_name = "OUT.csv")]
    out: Option<PathBuf>,
    /// Draw the overview (SVG).
    #[arg(long, value_name = "FIG.svg")]
    plot: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let rec = if a.record == "builtin" {
        builtin::surrogate()
    } else {
        Record::from_file(std::path::Path::new(&a.record))?
    };
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    if !(a.damping >= 0.0 && a.damping < 1.0) {
        anyhow::bail!("--damping must be in [0, 1), got {}", a.damping);
    }
    if !(a.periods[0] > 0.0 && a.periods[1] > a.periods[0] && (2..=100_000).contains(&a.count)) {
        anyhow::bail!("--periods LO,HI needs 0 < LO < HI, and --count 2 to 100000 periods");
    }
    let comp = usize::from(a.component == "y");
    if comp == 1 && !rec.biaxial {
        anyhow::bail!(
            "--component y: {} has one component (its motion is x; rotate it with --angle in simulate)",
            rec.name
        );
    }
    let periods = log_periods(a.periods[0], a.periods[1], a.count);
    let sp = response_spectrum(&rec, comp, a.damping, &periods);
    let mut table = String::from("period_s,psa_g,psv_m_per_s,sd_m\n");
    for p in &sp {
        table += &format!(
            "{:.6},{:.6e},{:.6e},{:.6e}\n",
            p.period_s,
            p.psa_m_per_s2 / G,
            p.psv_m_per_s,
            p.sd_m
        );
    }
    match &a.out {
        Some(path) => std::fs::write(path, &table)
            .with_context(|| format!("cannot write {}", path.display()))?,
        None => std::io::stdout().write_all(table.as_bytes())?,
    }
    if let Some(path) = &a.plot {
        // velocity and displacement, exact for the piecewise-linear acceleration
        let a_ms: Vec<f64> = rec.accel.iter().map(|v| v[comp]).collect();
        let (mut v, mut d) = (vec![0.0; a_ms.len()], vec![0.0; a_ms.len()]);
        for k in 0..a_ms.len() - 1 {
            let dt = rec.time[k + 1] - rec.time[k];
            d[k + 1] = d[k] + v[k] * dt + (2.0 * a_ms[k] + a_ms[k + 1]) * dt * dt / 6.0;
            v[k + 1] = v[k] + 0.5 * (a_ms[k] + a_ms[k + 1]) * dt;
        }
        let a_g: Vec<f64> = a_ms.iter().map(|x| x / G).collect();
        let spec: Vec<(f64, f64)> = sp
            .iter()
            .map(|p| (p.period_s, p.psa_m_per_s2 / G))
            .collect();
        ris::plot::record_figure(path, &rec.time, &a_g, &v, &d, &spec, a.damping, &rec.name)?;
    }
    Ok(())
}

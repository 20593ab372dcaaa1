//! `ris ida`: the paper's incremental dynamic analysis over a grid, in parallel, resumable,
//! shardable; and `ris ida merge`.

use super::args::{BaseSystemArgs, parse_list, parse_scales, parse_usize_list};
use anyhow::Result;
use anyhow::bail;
use indicatif::{ProgressBar, ProgressStyle};
use ris::study::{ArrayLists, Grid, Progress, RunStatus, Shard, Study, merge_dirs, record_label};
use ris_core::Method;
use ris_core::model::ModelChoice;
use ris_core::record::Record;
use serde_json::json;
use std::path::{Path, PathBuf};

/// Incremental dynamic analysis: peak responses over N, e_x, e_y, angle and scale.
///
/// Each result is appended to DIR/results.csv as it finishes (a rerun resumes and skips
/// finished points; an interrupted run loses nothing that finished). At the end come
/// DIR/performance.csv (per record: the largest scale below the first impact),
/// DIR/performance_summary.csv (median and spread over records) and the plots.
/// Units: scales are factors on the record; ex, ey in m; angles in degrees.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    merge: Option<Sub>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Combine shard directories into one result set (results, performance tables, plots),
    /// checking that no point is missing or duplicated.
    Merge(MergeArgs),
}

#[derive(clap::Args, Debug)]
struct MergeArgs {
    /// Shard output directories.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// The merged output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Floor-motion records (CSV or AT2); repeat for several. Default: the built-in surrogate.
    #[arg(long = "record", value_name = "FILE")]
    records: Vec<PathBuf>,
    #[command(flatten)]
    system: BaseSystemArgs,
    /// Numbers of cabinets (comma list) [default: 1,2,4,8; a system with [[cabinet]]
    /// tables: its own, and the list is refused].
    #[arg(long, value_name = "LIST", value_parser = parse_usize_list)]
    cabinets: Option<std::vec::Vec<usize>>,
    /// e_x values in m (comma list) [default: 0; refused with [[cabinet]] tables].
    #[arg(long, value_name = "LIST", value_parser = parse_list, allow_hyphen_values = true)]
    ex: Option<std::vec::Vec<f64>>,
    /// e_y values in m (comma list) [default: 0,0.12,0.24,0.36; refused with [[cabinet]]
    /// tables].
    #[arg(long, value_name = "LIST", value_parser = parse_list, allow_hyphen_values = true)]
    ey: Option<std::vec::Vec<f64>>,
    /// Loading angles in degrees (comma list): 0 side-to-side, 90 front-to-back.
    #[arg(long, value_name = "LIST", default_value = "0,90", value_parser = parse_list, allow_hyphen_values = true)]
    angles: std::vec::Vec<f64>,
    /// Ground-motion scalings: a comma list or start:stop:step.
    #[arg(long, value_name = "LIST", default_value = "0.05:1.0:0.05", value_parser = parse_scales)]
    scales: std::vec::Vec<f64>,
    /// Integration method (dopri5, radau5, rodas, auto).
    #[arg(long, default_value = "dopri5")]
    method: Method,
    #[command(flatten)]
    tol: super::args::ToleranceArgs,
    #[command(flatten)]
    kink_args: super::args::KinkArgs,
    /// Step budget per run (accepted and rejected steps); a run beyond it fails, is recorded
    /// with its reason, and is not retried by a rerun. Default: 100 000 + 100 000 per
    /// simulated second (+ 2 per forced step).
    #[arg(long, value_name = "N")]
    max_steps: Option<usize>,
    /// Which model: compiled (N = 1, 2, 4, 8) or generic. Default: compiled where available.
    #[arg(long, value_name = "KIND")]
    model: Option<ModelChoice>,
    /// Run a deterministic slice k/n of the grid (for cluster array jobs).
    #[arg(long, value_name = "k/n")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    no_plots: bool,
}

pub fn run(a: Args) -> Result<()> {
    match a.merge {
        Some(Sub::Merge(m)) => merge(m),
        None => study(a.run),
    }
}

fn load_records(paths: &[PathBuf]) -> Result<Vec<Record>> {
    if paths.is_empty() {
        return Ok(vec![ris_core::record::builtin::surrogate()]);
    }
    paths
        .iter()
        .map(|p| {
            let r = Record::from_file(p)?;
            for w in &r.warnings {
                eprintln!("warning: {w}");
            }
            Ok(r)
        })
        .collect()
}

fn study(a: RunArgs) -> Result<()> {
    let Some(out) = a.out.clone() else {
        bail!("--out DIR is required")
    };
    let system = a.system.build_unchecked()?;
    let lists = ArrayLists {
        cabinets: a.cabinets.clone(),
        ex_m: a.ex.clone(),
        ey_m: a.ey.clone(),
    };
    let (cabinets, ex_m, ey_m) = lists.resolve(&system).map_err(with_flags)?;
    let grid = Grid {
        cabinets,
        ex_m,
        ey_m,
        angles_deg: a.angles.clone(),
        scales: a.scales.clone(),
    };
    let mut study = Study::new(grid, load_records(&a.records)?, system);
    study.options.method = a.method;
    study.options.step.tol = a.tol.tolerances()?;
    a.kink_args.apply(&mut study.options.step);
    study.options.step.max_steps = a.max_steps;
    study.model = a.model.unwrap_or_default();
    study.shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(with_flags)?,
        None => Shard::ALL,
    };
    study.threads = a.threads;
    study.plots = !a.no_plots;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {pos}/{len} points [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .unwrap_or(ProgressStyle::default_bar()),
    );
    let progress = |p: Progress<'_>| match p {
        Progress::Started { runs } => bar.set_length(runs as u64),
        Progress::Finished(r) => {
            if let RunStatus::Failed(why) = &r.status {
                bar.suspend(|| {
                    eprintln!(
                        "warning: N={} ey={} angle={} scale={}: failed: {why}",
                        r.cabinets, r.ey_m, r.angle_deg, r.scale
                    )
                });
            }
            bar.inc(1);
        }
        _ => {}
    };
    let done = study.run(&out, &progress).map_err(with_flags);
    bar.finish_and_clear();
    let done = done?;
    for w in &done.warnings {
        eprintln!("warning: {w}");
    }
    let labels: Vec<String> = study.records.iter().map(record_label).collect();
    let mut summary = done.summary();
    summary.insert("out".into(), out.display().to_string().into());
    summary.insert("records".into(), labels.into());
    summary.insert("method".into(), a.method.full_name().into());
    out!("{}", serde_json::Value::Object(summary));
    failed_runs(done.failed, done.points_run, "runs", &out)
}

/// The study library's errors in the words of this command's flags.
fn with_flags(e: ris::Error) -> anyhow::Error {
    match e {
        ris::Error::DifferentStudy { dir, what } => anyhow::anyhow!(
            "{} holds a different study ({what} differ); use another --out",
            dir.display()
        ),
        ris::Error::Invalid { field, message } => {
            let flag = match field.as_str() {
                "shard" => "--shard",
                "records" => "--record",
                "threads" => "--threads",
                "dirs" => "DIR",
                "scales" => "--scales",
                "cabinets" => "--cabinets",
                "ex" => "--ex",
                "ey" => "--ey",
                "grid" => "the grid",
                other => other,
            };
            anyhow::anyhow!("invalid {flag}: {message}")
        }
        other => other.into(),
    }
}

/// Once everything is written: an error (so a nonzero exit status, which a batch system
/// sees) when some of the `total` runs failed.
fn failed_runs(failed: usize, total: usize, what: &str, out: &Path) -> Result<()> {
    if failed > 0 {
        bail!(
            "{failed} of {total} {what} failed (each row's status in {} says why; the performance curves end, marked incomplete, at them)",
            out.join("results.csv").display()
        );
    }
    Ok(())
}

fn merge(m: MergeArgs) -> Result<()> {
    let done = merge_dirs(&m.dirs, &m.out).map_err(with_flags)?;
    for t in &done.torn {
        eprintln!(
            "warning: {} ends mid-line (a shard cut short): its whole lines were merged",
            t.display()
        );
    }
    out!(
        "{}",
        json!({"out": m.out.display().to_string(), "shards": done.shards, "points": done.points, "missing": done.missing.len(), "failed": done.failed, "performance_rows": done.performance_rows, "summary_rows": done.summary_rows})
    );
    if !done.is_complete() {
        const SHOWN: usize = 10;
        let mut list = done.missing[..done.missing.len().min(SHOWN)].join("\n  ");
        if done.missing.len() > SHOWN {
            list += &format!("\n  ... and {} more", done.missing.len() - SHOWN);
        }
        bail!(
            "{} of {} points are missing; {} holds the {} merged and the study file, so `ris ida --out {}` with the study's flags runs just the missing ones:\n  {list}",
            done.missing.len(),
            done.points + done.missing.len(),
            m.out.display(),
            done.points,
            m.out.display()
        );
    }
    failed_runs(done.failed, done.points, "merged runs", &m.out)
}

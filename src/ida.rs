//! `ris ida`: the paper's incremental dynamic analysis over a grid, in parallel, resumable,
//! shardable; and `ris ida merge`.

use crate::args::{BaseSystemArgs, parse_list, parse_scales, parse_usize_list};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use ris_core::ida::performance::{limits, limits_csv, summarise, summary_csv};
use ris_core::ida::store::{self, ResultsFile};
use ris_core::ida::{Grid, PointResult, Shard, point_key, record_label, run_point};
use ris_core::model::ModelChoice;
use ris_core::record::Record;
use ris_core::{Method, SimOptions};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// Numbers of cabinets (comma list).
    #[arg(long, value_name = "LIST", default_value = "1,2,4,8", value_parser = parse_usize_list)]
    cabinets: std::vec::Vec<usize>,
    /// e_x values in m (comma list).
    #[arg(long, value_name = "LIST", default_value = "0", value_parser = parse_list, allow_hyphen_values = true)]
    ex: std::vec::Vec<f64>,
    /// e_y values in m (comma list).
    #[arg(long, value_name = "LIST", default_value = "0,0.12,0.24,0.36", value_parser = parse_list, allow_hyphen_values = true)]
    ey: std::vec::Vec<f64>,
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
    tol: crate::args::ToleranceArgs,
    /// Locate the bowl's kinks: on or off.
    #[arg(long, value_name = "on|off", default_value = "on", value_parser = ["on", "off"])]
    kinks: String,
    /// Step budget per run (accepted and rejected steps); a run beyond it fails, is recorded
    /// with its reason, and is not retried by a rerun.
    #[arg(long, value_name = "N", default_value_t = 10_000_000)]
    max_steps: usize,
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

/// What a study directory holds, so that a rerun continues the same study and shards merge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct StudySpec {
    grid: Grid,
    records: Vec<String>,
    method: String,
    rtol: f64,
    atol: f64,
    kinks: bool,
    model: String,
    shard: Shard,
    /// The base system (bowl, damping, masses...) as TOML: a rerun or a shard with other
    /// physics is a different study.
    #[serde(default)]
    system: String,
    /// A digest of each record's samples (its name alone does not identify it).
    #[serde(default)]
    record_digests: Vec<String>,
}

/// FNV-1a over a record's times and accelerations, as hex.
fn record_digest(r: &Record) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: f64| {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (t, a) in r.time.iter().zip(&r.accel) {
        eat(*t);
        eat(a[0]);
        eat(a[1]);
    }
    format!("{h:016x}")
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
    let base = a.system.build_unchecked()?;
    let tol = a.tol.tolerances()?;
    let records = load_records(&a.records)?;
    let labels: Vec<String> = records.iter().map(record_label).collect();
    if labels.iter().collect::<HashSet<_>>().len() != labels.len() {
        bail!("two records share a file name ({labels:?}); results are keyed by it");
    }
    let grid = Grid {
        cabinets: a.cabinets.clone(),
        ex_m: a.ex.clone(),
        ey_m: a.ey.clone(),
        angles_deg: a.angles.clone(),
        scales: a.scales.clone(),
    };
    grid.validate()?;
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let spec = StudySpec {
        grid: grid.clone(),
        records: labels.clone(),
        method: a.method.name().into(),
        rtol: a.tol.rtol,
        atol: a.tol.atol,
        kinks: a.kinks == "on",
        model: format!("{:?}", a.model.unwrap_or_default()).to_lowercase(),
        shard,
        system: base.to_toml_commented(),
        record_digests: records.iter().map(record_digest).collect(),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let spec_path = out.join("study.json");
    if spec_path.exists() {
        let old: StudySpec = serde_json::from_str(
            &std::fs::read_to_string(&spec_path)
                .with_context(|| format!("cannot read {}", spec_path.display()))?,
        )
        .with_context(|| format!("{} is not a ris study file", spec_path.display()))?;
        if old != spec {
            bail!(
                "{} holds a different study (grid, records, system or options differ); use another --out",
                out.display()
            );
        }
    } else {
        write_atomic(&spec_path, &serde_json::to_string_pretty(&spec)?)?;
    }
    let (file, existing) = ResultsFile::open(&out)?;
    let done: HashSet<String> = existing.iter().map(|r| r.key()).collect();
    let all = grid.points(records.len());
    let todo: Vec<_> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| shard.owns(*i))
        .map(|(_, p)| p)
        .filter(|p| {
            !done.contains(&point_key(
                &labels[p.record],
                p.cabinets,
                p.ex_m,
                p.ey_m,
                p.angle_deg,
                p.scale,
            ))
        })
        .collect();
    let mine = all
        .iter()
        .enumerate()
        .filter(|(i, _)| shard.owns(*i))
        .count();
    let mut opts = SimOptions::new(0.0);
    opts.method = a.method;
    opts.step.tol = tol;
    opts.step.kinks = a.kinks == "on";
    opts.step.max_steps = a.max_steps;
    let choice = a.model.unwrap_or_default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    faer::set_global_parallelism(faer::Par::Seq);
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {pos}/{len} points [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .unwrap_or(ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let failures = std::sync::atomic::AtomicUsize::new(0);
    let outcome: Result<Vec<()>> = pool.install(|| {
        todo.par_iter()
            .map(|p| {
                let rec = &records[p.record];
                let mut o = opts.clone();
                o.duration = ris_core::record::Signal::duration(rec);
                let r = run_point(&base, choice, rec, &labels[p.record], p, &o)?;
                if r.status != "ok" {
                    failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    bar.suspend(|| {
                        eprintln!(
                            "warning: N={} ey={} angle={} scale={}: {}",
                            r.cabinets, r.ey_m, r.angle_deg, r.scale, r.status
                        )
                    });
                }
                file.append(&r)?;
                bar.inc(1);
                Ok(())
            })
            .collect()
    });
    bar.finish_and_clear();
    outcome?;
    let wall = start.elapsed().as_secs_f64();
    drop(file);
    let (results, _) = store::read(&out.join("results.csv"))?;
    // a shard holds a slice of every performance curve: its table would be wrong, so the
    // performance outputs wait for `ris ida merge`
    let (n_lim, n_sum) = if shard.n > 1 {
        (0, 0)
    } else {
        write_outputs(&out, &results, &grid.scales, !a.no_plots)?
    };
    let failed = failures.load(std::sync::atomic::Ordering::Relaxed);
    out!(
        "{}",
        json!({
            "out": out.display().to_string(),
            "points_in_shard": mine,
            "points_run": todo.len(),
            "points_resumed": mine - todo.len(),
            "failed": failed,
            "wall_s": wall,
            "ms_per_point": if todo.is_empty() { 0.0 } else { 1e3 * wall / todo.len() as f64 },
            "threads": pool.current_num_threads(),
            "records": labels,
            "method": a.method.full_name(),
            "performance_rows": n_lim,
            "summary_rows": n_sum,
        })
    );
    failed_runs(failed, todo.len(), "runs", &out)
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

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".part");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot rename to {}", path.display()))?;
    Ok(())
}

/// Writes performance.csv, performance_summary.csv and the plots for a result set.
fn write_outputs(
    out: &Path,
    results: &[PointResult],
    scales: &[f64],
    plots: bool,
) -> Result<(usize, usize)> {
    let lim = limits(results, scales);
    let sum = summarise(&lim);
    write_atomic(&out.join("performance.csv"), &limits_csv(&lim))?;
    write_atomic(&out.join("performance_summary.csv"), &summary_csv(&sum))?;
    if plots {
        ris_core::plot::ida_plots(out, results, &lim, &sum)?;
    }
    Ok((lim.len(), sum.len()))
}

fn merge(m: MergeArgs) -> Result<()> {
    let mut specs: Vec<StudySpec> = Vec::new();
    let mut sets = Vec::new();
    for d in &m.dirs {
        let path = d.join("study.json");
        let spec: StudySpec = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .with_context(|| format!("{} has no study.json", d.display()))?,
        )
        .with_context(|| format!("{} is not a ris study file", path.display()))?;
        specs.push(spec);
        sets.push(store::read(&d.join("results.csv"))?.0);
    }
    let first = &specs[0];
    for (s, d) in specs.iter().zip(&m.dirs) {
        let same = StudySpec {
            shard: first.shard,
            ..s.clone()
        } == *first;
        if !same {
            bail!(
                "{} belongs to a different study than {}",
                d.display(),
                m.dirs[0].display()
            );
        }
    }
    let merged = store::merge(sets)?;
    // every point of the grid exactly once
    let all = first.grid.points(first.records.len());
    let have: HashSet<String> = merged.iter().map(|r| r.key()).collect();
    let missing: Vec<String> = all
        .iter()
        .map(|p| {
            point_key(
                &first.records[p.record],
                p.cabinets,
                p.ex_m,
                p.ey_m,
                p.angle_deg,
                p.scale,
            )
        })
        .filter(|k| !have.contains(k))
        .collect();
    if !missing.is_empty() {
        bail!(
            "{} of {} points are missing, e.g. {}",
            missing.len(),
            all.len(),
            missing[0]
        );
    }
    if merged.len() != all.len() {
        bail!(
            "{} results for {} grid points: some do not belong to the grid",
            merged.len(),
            all.len()
        );
    }
    std::fs::create_dir_all(&m.out)?;
    let spec = StudySpec {
        shard: Shard::ALL,
        ..first.clone()
    };
    write_atomic(
        &m.out.join("study.json"),
        &serde_json::to_string_pretty(&spec)?,
    )?;
    let mut text = format!("{}\n", store::HEADER);
    for r in &merged {
        text += &store::format_row(r);
        text.push('\n');
    }
    write_atomic(&m.out.join("results.csv"), &text)?;
    let (n_lim, n_sum) = write_outputs(&m.out, &merged, &first.grid.scales, true)?;
    let failed = merged.iter().filter(|r| r.status != "ok").count();
    out!(
        "{}",
        json!({"out": m.out.display().to_string(), "shards": m.dirs.len(), "points": merged.len(), "failed": failed, "performance_rows": n_lim, "summary_rows": n_sum})
    );
    failed_runs(failed, merged.len(), "merged runs", &m.out)
}

//! A whole study: its identity ([`StudySpec`], written to `study.json` so that a rerun
//! continues the same study and shards merge), the parallel loop over its points, and the
//! outputs written at the end (performance tables and figures).

use super::grid::{Grid, Shard};
use super::performance::{limits, limits_csv, summarise, summary_csv};
use super::result::{PointResult, point_key, record_label};
use super::run::{point_system, run_point};
use super::store::{self, ResultsFile};
use crate::error::{Error, Result};
use rayon::prelude::*;
use ris_core::integrate::Atol;
use ris_core::model::ModelChoice;
use ris_core::record::{Record, Signal};
use ris_core::{SimOptions, System};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What a study directory holds, so that a rerun continues the same study and shards merge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    /// The grid.
    pub grid: Grid,
    /// The records' labels ([`record_label`]).
    pub records: Vec<String>,
    /// The integration method's name.
    pub method: String,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Whether the bowl's kinks are located.
    pub kinks: bool,
    /// The error estimate within which a step across a kink is kept whole (0: every kink
    /// exact; a study file without it was run so).
    #[serde(default)]
    pub kink_redo_error: f64,
    /// The share of each step's tolerance its kinks may take by their bound (0: every kink
    /// exact; a study file without it was run so).
    #[serde(default)]
    pub kink_error: f64,
    /// Which model: `auto`, `compiled` or `generic`.
    pub model: String,
    /// The slice of the grid this directory holds.
    pub shard: Shard,
    /// The base system (bowl, damping, masses...) as TOML: a rerun or a shard with other
    /// physics is a different study.
    #[serde(default)]
    pub system: String,
    /// A digest of each record's samples (its name alone does not identify it).
    #[serde(default)]
    pub record_digests: Vec<String>,
    /// The step budget of each run, when set (otherwise scaled with each run's duration).
    #[serde(default)]
    pub max_steps: Option<usize>,
    /// The largest step (s), when bounded.
    #[serde(default)]
    pub h_max_s: Option<f64>,
    /// The fixed step (s), when the runs take one.
    #[serde(default)]
    pub fixed_step_s: Option<f64>,
    /// The largest spacing of the peaks' samples (s).
    #[serde(default = "default_peak_interval")]
    pub peak_interval_s: f64,
    /// How the peaks' accelerations are sampled (`dense` or `model`).
    #[serde(default = "default_peak_sampling")]
    pub peak_sampling: String,
}

/// The peak sampling interval a study file without one was run with.
fn default_peak_interval() -> f64 {
    SimOptions::new(0.0).peak_interval
}

/// The peak sampling a study file without one was run with.
fn default_peak_sampling() -> String {
    SimOptions::new(0.0).peak_sampling.name().into()
}

impl StudySpec {
    /// Reads `dir/study.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("study.json");
        let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses the text of a `study.json`; `name` names it in errors.
    pub fn parse(text: &str, name: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| {
            Error::parse(
                name,
                e.line(),
                "study.json",
                format!("not a ris study file: {e}"),
            )
        })
    }

    /// Writes `dir/study.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid("spec", e.to_string()))?;
        write_atomic(&dir.join("study.json"), &text)
    }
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

/// A study to run: a grid over records, around a base system, with the options of every run.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct Study {
    /// The grid (default: the paper's 640 points per record).
    pub grid: Grid,
    /// The floor-motion records, each run over its whole duration.
    pub records: Vec<Record>,
    /// The base system: each point sets its N, e_x and e_y (one listing its cabinets one
    /// by one is kept as it is, see [`ArrayLists`](super::grid::ArrayLists)).
    pub system: System,
    /// The options of each run (the duration is each record's).
    pub options: SimOptions,
    /// Which model (default: compiled where ris has one).
    pub model: ModelChoice,
    /// The slice of the grid to run (default: all of it).
    pub shard: Shard,
    /// Worker threads (default `None`: all cores).
    pub threads: Option<usize>,
    /// Whether to draw the figures at the end (default true).
    pub plots: bool,
    /// Set from outside (another thread, a signal handler) to stop the study: no run
    /// starts after it is set, the runs under way finish and are stored, and
    /// [`Study::run`] returns [`Error::Cancelled`] (default `None`: runs to the end).
    pub cancel: Option<Arc<AtomicBool>>,
}

/// What a finished [`Study::run`] did.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct StudyRun {
    /// Points of the grid in this shard.
    pub points_in_shard: usize,
    /// Points run now.
    pub points_run: usize,
    /// Points found finished in the directory and skipped.
    pub points_resumed: usize,
    /// Runs that failed to integrate (each row's status says why).
    pub failed: usize,
    /// Wall time of the runs (s).
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Rows of performance.csv (0 for a shard of a larger study: its curves wait for the merge).
    pub performance_rows: usize,
    /// Rows of performance_summary.csv.
    pub summary_rows: usize,
    /// What the caller should know (for example, that the directory could not be locked).
    pub warnings: Vec<String>,
}

impl StudyRun {
    /// Its fields and [`StudyRun::ms_per_point`], as the JSON object `ris ida` prints
    /// (which adds the directory, the records and the method).
    pub fn summary(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        };
        m.insert("ms_per_point".into(), self.ms_per_point().into());
        m
    }

    /// The wall time per run (ms; 0 when nothing ran), as `ris ida` reports it.
    pub fn ms_per_point(&self) -> f64 {
        if self.points_run == 0 {
            0.0
        } else {
            1e3 * self.wall_s / self.points_run as f64
        }
    }
}

impl Study {
    /// A study of `grid` over `records` around `system`, with default options.
    pub fn new(grid: Grid, records: Vec<Record>, system: System) -> Self {
        Self {
            grid,
            records,
            system,
            options: SimOptions::new(0.0),
            model: ModelChoice::default(),
            shard: Shard::ALL,
            threads: None,
            plots: true,
            cancel: None,
        }
    }

    /// The records' labels, checked to be distinct (results are keyed by them).
    fn labels(&self) -> Result<Vec<String>> {
        let labels: Vec<String> = self.records.iter().map(record_label).collect();
        if self.records.is_empty() {
            return Err(Error::invalid(
                "records",
                "a study needs at least one record",
            ));
        }
        if labels.iter().collect::<HashSet<_>>().len() != labels.len() {
            return Err(Error::invalid(
                "records",
                format!("two records share a file name ({labels:?}); results are keyed by it"),
            ));
        }
        Ok(labels)
    }

    /// The study's identity, as written to `study.json`.
    pub fn spec(&self) -> Result<StudySpec> {
        // the points vary N, so one absolute tolerance must serve every state length
        let Atol::Scalar(atol) = self.options.step.tol.atol else {
            return Err(Error::invalid(
                "options.step.tol.atol",
                "a study's runs vary N: give one absolute tolerance for every state",
            ));
        };
        Ok(StudySpec {
            grid: self.grid.clone(),
            records: self.labels()?,
            method: self.options.method.name().into(),
            rtol: self.options.step.tol.rtol,
            atol,
            kinks: self.options.step.kinks,
            kink_redo_error: self.options.step.kink_redo_error,
            kink_error: self.options.step.kink_error,
            model: self.model.name().into(),
            shard: self.shard,
            system: self.system.to_toml_commented(),
            record_digests: self.records.iter().map(record_digest).collect(),
            max_steps: self.options.step.max_steps,
            h_max_s: Some(self.options.step.h_max).filter(|h| h.is_finite()),
            fixed_step_s: self.options.step.fixed_step,
            peak_interval_s: self.options.peak_interval,
            peak_sampling: self.options.peak_sampling.name().into(),
        })
    }

    /// Writes `dir/study.json`, or checks that the one there is this study's.
    fn claim(&self, dir: &Path) -> Result<StudySpec> {
        let spec = self.spec()?;
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
        if dir.join("study.json").exists() {
            if StudySpec::read(dir)? != spec {
                return Err(Error::DifferentStudy {
                    dir: dir.to_path_buf(),
                    what: "grid, records, system or options".into(),
                });
            }
        } else {
            spec.write(dir)?;
        }
        Ok(spec)
    }

    /// Runs the study's points not yet in `dir` in parallel, appending each run to
    /// `dir/results.csv` as it finishes, then writes the performance tables and figures
    /// (for the whole study, not a shard). `progress` sees each finished run (from worker
    /// threads), after it is stored.
    ///
    /// The runs are the parallel work, so this sets faer's global parallelism to sequential
    /// for the dense solvers inside them (a process-wide setting it leaves so).
    pub fn run(&self, dir: &Path, progress: &(dyn Fn(Progress<'_>) + Sync)) -> Result<StudyRun> {
        self.check()?;
        // the lock first, held until the outputs are written: one writer owns the directory
        let (file, existing) = ResultsFile::open(dir)?;
        let spec = self.claim(dir)?;
        let done: HashSet<String> = existing.iter().map(PointResult::key).collect();
        let all = self.grid.points(self.records.len());
        let mine: Vec<_> = all
            .iter()
            .enumerate()
            .filter(|(i, _)| self.shard.owns(*i))
            .map(|(_, p)| p)
            .collect();
        let todo: Vec<_> = mine
            .iter()
            .filter(|p| !done.contains(&spec_key(&spec, p)))
            .collect();
        progress(Progress::Started { runs: todo.len() });
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.threads.unwrap_or(0))
            .build()
            .map_err(|e| Error::invalid("threads", e.to_string()))?;
        // the runs are the parallel work: the dense solvers inside them stay sequential
        faer::set_global_parallelism(faer::Par::Seq);
        let start = Instant::now();
        let failures = std::sync::atomic::AtomicUsize::new(0);
        pool.install(|| {
            todo.par_iter().try_for_each(|p| -> Result<()> {
                if self.cancelled() {
                    return Err(Error::Cancelled {
                        dir: dir.to_path_buf(),
                    });
                }
                let rec = &self.records[p.record];
                let mut o = self.options.clone();
                o.duration = rec.duration();
                let r = run_point(
                    &self.system,
                    self.model,
                    rec,
                    &spec.records[p.record],
                    p,
                    &o,
                )?;
                if !r.status.is_ok() {
                    failures.fetch_add(1, Ordering::Relaxed);
                }
                file.append(&r)?;
                progress(Progress::Finished(&r));
                Ok(())
            })
        })?;
        let wall_s = start.elapsed().as_secs_f64();
        let (results, _) = store::read(&dir.join("results.csv"))?;
        // a shard holds a slice of every performance curve: its table would be wrong, so
        // the performance outputs wait for the merge
        let (performance_rows, summary_rows) = if self.shard.n > 1 {
            (0, 0)
        } else {
            write_outputs(dir, &results, &self.grid.scales, self.plots)?
        };
        let warnings = file.warnings();
        drop(file);
        Ok(StudyRun {
            points_in_shard: mine.len(),
            points_run: todo.len(),
            points_resumed: mine.len() - todo.len(),
            failed: failures.into_inner(),
            wall_s,
            threads: pool.current_num_threads(),
            performance_rows,
            summary_rows,
            warnings,
        })
    }

    /// Whether [`Study::cancel`] has been set.
    fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// What can be checked before the directory is touched: the grid, the shard, the
    /// options, and the base system with every point's N and eccentricity (so that a bad
    /// system does not leave a study file behind for the corrected rerun to be refused by).
    fn check(&self) -> Result<()> {
        self.grid.validate()?;
        self.shard.validate()?;
        if self.options.x0.is_some() {
            return Err(Error::invalid(
                "options.x0",
                "a study's runs start from rest (its points vary N and the state's length)",
            ));
        }
        for &cabinets in &self.grid.cabinets {
            for &ex_m in &self.grid.ex_m {
                for &ey_m in &self.grid.ey_m {
                    point_system(&self.system, cabinets, ex_m, ey_m)?.validate()?;
                }
            }
        }
        Ok(())
    }
}

/// What [`Study::run`] tells its progress callback.
#[derive(Clone, Copy, Debug)]
#[non_exhaustive]
pub enum Progress<'a> {
    /// The runs are about to start: this many remain.
    Started {
        /// Runs to do.
        runs: usize,
    },
    /// A run finished and is stored.
    Finished(&'a PointResult),
}

/// The key of point `p` of the study `spec`.
fn spec_key(spec: &StudySpec, p: &super::grid::Point) -> String {
    point_key(
        &spec.records[p.record],
        p.cabinets,
        p.ex_m,
        p.ey_m,
        p.angle_deg,
        p.scale,
    )
}

/// Writes `text` to `path` through a temporary file and a rename, so that a reader never
/// sees half of it.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".part");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(Error::io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(Error::io(path))
}

/// Writes performance.csv, performance_summary.csv and (with `plots`) the figures for a
/// result set into `dir`; returns the two tables' row counts.
pub fn write_outputs(
    dir: &Path,
    results: &[PointResult],
    scales: &[f64],
    plots: bool,
) -> Result<(usize, usize)> {
    let lim = limits(results, scales);
    let sum = summarise(&lim);
    write_atomic(&dir.join("performance.csv"), &limits_csv(&lim))?;
    write_atomic(&dir.join("performance_summary.csv"), &summary_csv(&sum))?;
    if plots {
        super::figures::ida_plots(dir, results, &sum)?;
    }
    Ok((lim.len(), sum.len()))
}

/// What [`merge_dirs`] made.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct Merged {
    /// Shard directories merged.
    pub shards: usize,
    /// Points in the merged study.
    pub points: usize,
    /// Runs that had failed.
    pub failed: usize,
    /// Rows of performance.csv.
    pub performance_rows: usize,
    /// Rows of performance_summary.csv.
    pub summary_rows: usize,
    /// The grid's points no shard holds (as "record N ex ey angle scale"); when any are,
    /// `out` holds the merged results.csv and study.json but no performance tables or
    /// figures, and `ris ida --out OUT` with the study's flags runs just these.
    pub missing: Vec<String>,
    /// Shards whose results.csv ended mid-line (its whole lines were merged).
    pub torn: Vec<PathBuf>,
}

impl Merged {
    /// Whether every point of the grid was merged.
    pub fn is_complete(&self) -> bool {
        self.missing.is_empty()
    }
}

/// Combines the shard directories `dirs` of one study into `out`, checking that they
/// belong to one study and hold no point twice with different values. With every point of
/// the grid present it writes the results, performance tables and figures; with some
/// missing (a shard not finished, or cut short mid-line) it writes the whole results it
/// has and the study file, so that the study resumes there, and names what is missing.
pub fn merge_dirs(dirs: &[PathBuf], out: &Path) -> Result<Merged> {
    let Some(first_dir) = dirs.first() else {
        return Err(Error::invalid("dirs", "no shard directories to merge"));
    };
    let mut specs = Vec::new();
    let mut sets = Vec::new();
    let mut torn = Vec::new();
    for d in dirs {
        specs.push(StudySpec::read(d)?);
        let (rows, cut) = store::read(&d.join("results.csv"))?;
        sets.push(rows);
        if cut {
            torn.push(d.join("results.csv"));
        }
    }
    let first = specs[0].clone();
    for (s, d) in specs.iter().zip(dirs) {
        let same = StudySpec {
            shard: first.shard,
            ..s.clone()
        } == first;
        if !same {
            return Err(Error::invalid(
                "dirs",
                format!(
                    "{} belongs to a different study than {}",
                    d.display(),
                    first_dir.display()
                ),
            ));
        }
    }
    let merged = store::merge(sets)?;
    let missing = missing_points(&first, &merged)?;
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    StudySpec {
        shard: Shard::ALL,
        ..first.clone()
    }
    .write(out)?;
    let mut text = format!("{}\n", store::HEADER);
    for r in &merged {
        text += &store::format_row(r);
        text.push('\n');
    }
    write_atomic(&out.join("results.csv"), &text)?;
    let (performance_rows, summary_rows) = if missing.is_empty() {
        write_outputs(out, &merged, &first.grid.scales, true)?
    } else {
        (0, 0)
    };
    Ok(Merged {
        shards: dirs.len(),
        points: merged.len(),
        failed: merged.iter().filter(|r| !r.status.is_ok()).count(),
        performance_rows,
        summary_rows,
        missing,
        torn,
    })
}

/// The points of `spec`'s grid that `merged` lacks, described; an error if `merged` holds
/// results that are not the grid's.
fn missing_points(spec: &StudySpec, merged: &[PointResult]) -> Result<Vec<String>> {
    let all = spec.grid.points(spec.records.len());
    let have: HashSet<String> = merged.iter().map(PointResult::key).collect();
    let missing: Vec<String> = all
        .iter()
        .filter(|p| !have.contains(&spec_key(spec, p)))
        .map(|p| {
            format!(
                "{} N = {} ex = {} m ey = {} m angle = {}° scale = {}",
                spec.records[p.record], p.cabinets, p.ex_m, p.ey_m, p.angle_deg, p.scale
            )
        })
        .collect();
    if merged.len() + missing.len() != all.len() {
        return Err(Error::invalid(
            "dirs",
            format!(
                "{} results for {} grid points: some do not belong to the grid",
                merged.len(),
                all.len()
            ),
        ));
    }
    Ok(missing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ris_core::record::builtin;

    /// A four-run study on the built-in record, one thread, no figures.
    fn small_study() -> Study {
        let grid = Grid {
            cabinets: vec![1],
            ex_m: vec![0.0],
            ey_m: vec![0.0],
            angles_deg: vec![0.0],
            scales: vec![0.2, 0.4, 0.6, 0.8],
        };
        let mut s = Study::new(grid, vec![builtin::surrogate()], System::default());
        s.threads = Some(1);
        s.plots = false;
        s
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ris-cancel-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn stored(dir: &Path) -> usize {
        store::read(&dir.join("results.csv")).unwrap().0.len()
    }

    #[test]
    fn a_cancelled_study_stops_keeps_its_finished_runs_and_resumes() {
        let dir = tmp("mid");
        let flag = Arc::new(AtomicBool::new(false));
        let mut study = small_study();
        study.cancel = Some(flag.clone());
        // stop after the first run: one thread, so no other run is under way
        let err = study
            .run(&dir, &|p| {
                if let Progress::Finished(_) = p {
                    flag.store(true, Ordering::Relaxed);
                }
            })
            .unwrap_err();
        assert!(matches!(err, Error::Cancelled { .. }), "{err}");
        assert!(err.to_string().contains("results.csv"), "{err}");
        assert_eq!(stored(&dir), 1);
        flag.store(false, Ordering::Relaxed);
        let done = study.run(&dir, &|_| {}).unwrap();
        assert_eq!((done.points_resumed, done.points_run), (1, 3));
        assert_eq!(stored(&dir), 4);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_study_cancelled_before_it_starts_runs_nothing() {
        let dir = tmp("before");
        let mut study = small_study();
        study.cancel = Some(Arc::new(AtomicBool::new(true)));
        assert!(matches!(
            study.run(&dir, &|_| {}),
            Err(Error::Cancelled { .. })
        ));
        assert_eq!(stored(&dir), 0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

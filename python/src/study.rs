//! `ris.ida`: a study through [`ris::study::Study`], on a worker thread with the
//! interpreter released, stopped by Ctrl-C through the study's cancel flag.

use crate::error::{Error, Result, guard, panic_message, value};
use crate::record::PyRecord;
use crate::simulate::{choice, tolerances};
use crate::system::PySystem;
use pyo3::prelude::*;
use ris::study::{ArrayLists, Grid, Progress, Study};
use ris_core::Method;
use ris_core::model::ModelChoice;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often the calling thread wakes to look for Ctrl-C and report progress.
const POLL: Duration = Duration::from_millis(100);

/// Runs and the runs finished, as the worker reports them.
#[derive(Default)]
struct Counts {
    total: AtomicUsize,
    done: AtomicUsize,
}

/// Runs `study` into `dir` on a worker thread; every [`POLL`] the calling thread checks for
/// signals (a `KeyboardInterrupt` sets the cancel flag and waits for the runs under way,
/// which are stored) and calls `progress(done, total)`.
fn run_polled(
    py: Python<'_>,
    mut study: Study,
    dir: PathBuf,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let cancel = Arc::new(AtomicBool::new(false));
    study.cancel = Some(cancel.clone());
    let counts = Arc::new(Counts::default());
    let c = counts.clone();
    let (tx, rx) = mpsc::channel();
    // shared by the waits below, each with the interpreter released (a Receiver is not Sync)
    let rx = Mutex::new(rx);
    let worker = std::thread::spawn(move || {
        let r = guard(|| {
            let done = study.run(&dir, &|p| match p {
                Progress::Started { runs } => c.total.store(runs, Ordering::Relaxed),
                Progress::Finished(_) => {
                    c.done.fetch_add(1, Ordering::Relaxed);
                }
                _ => {}
            })?;
            Ok(summary(&done))
        });
        // the receiver is gone only when the caller stopped waiting
        let _ = tx.send(r);
    });
    let stop = |e: PyErr| -> PyErr {
        cancel.store(true, Ordering::Relaxed);
        let _ = py.detach(|| worker_join(&rx));
        e
    };
    loop {
        let got = py.detach(|| lock(&rx).recv_timeout(POLL));
        if let Some(cb) = progress {
            let (d, t) = (
                counts.done.load(Ordering::Relaxed),
                counts.total.load(Ordering::Relaxed),
            );
            cb.call1((d, t)).map_err(stop)?;
        }
        match got {
            Ok(r) => {
                let _ = worker.join();
                return Ok(r?);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals().map_err(stop)?,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let why = worker.join().err().map(|p| panic_message(p.as_ref()));
                return Err(
                    Error::Panic(why.unwrap_or_else(|| "the study's thread ended".into())).into(),
                );
            }
        }
    }
}

/// The worker's result channel.
type Results = Mutex<mpsc::Receiver<Result<String>>>;

/// The receiver (a panic while holding the lock leaves it usable).
fn lock(rx: &Results) -> std::sync::MutexGuard<'_, mpsc::Receiver<Result<String>>> {
    rx.lock().unwrap_or_else(|p| p.into_inner())
}

/// Waits for the worker's result after a cancel (the runs under way finish first).
fn worker_join(rx: &Results) -> Option<Result<String>> {
    lock(rx).recv().ok()
}

/// The summary `ris ida` prints, as JSON text.
fn summary(done: &ris::study::StudyRun) -> String {
    serde_json::Value::Object(done.summary()).to_string()
}

/// The study's records, each a sampled one.
fn records(recs: &[PyRef<'_, PyRecord>]) -> Result<Vec<ris_core::record::Record>> {
    recs.iter().map(|r| r.sampled("records").cloned()).collect()
}

/// Runs a study into `out` (resumable); returns the summary as JSON text. `progress`,
/// when given, is called with (runs finished, runs to do) about every 0.1 s.
#[pyfunction]
#[pyo3(signature = (records, cabinets, ex, ey, angles, scales, system, method, rtol, atol, kinks, kink_redo_error, kink_error, model, max_steps, threads, out, plots, progress))]
pub fn ida(
    py: Python<'_>,
    records: Vec<PyRef<'_, PyRecord>>,
    cabinets: Option<Vec<usize>>,
    ex: Option<Vec<f64>>,
    ey: Option<Vec<f64>>,
    angles: Vec<f64>,
    scales: Vec<f64>,
    system: Option<PyRef<'_, PySystem>>,
    method: &str,
    rtol: f64,
    atol: f64,
    kinks: bool,
    kink_redo_error: f64,
    kink_error: f64,
    model: Option<&str>,
    max_steps: Option<usize>,
    threads: Option<usize>,
    out: PathBuf,
    plots: bool,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let base = system.map(|s| s.inner.clone()).unwrap_or_default();
    let lists = ArrayLists {
        cabinets,
        ex_m: ex,
        ey_m: ey,
    };
    let (cabinets, ex_m, ey_m) = lists.resolve(&base).map_err(|e| match e {
        ris::Error::Invalid { field, message } => value(format!("{field}: {message}")),
        other => value(other.to_string()),
    })?;
    let grid = Grid {
        cabinets,
        ex_m,
        ey_m,
        angles_deg: angles,
        scales,
    };
    let mut study = Study::new(grid, self::records(&records)?, base);
    study.options.method = choice::<Method>("method", method)?;
    study.options.step.tol = tolerances(rtol, atol)?;
    study.options.step.kinks = kinks;
    study.options.step.kink_redo_error = kink_redo_error;
    study.options.step.kink_error = kink_error;
    study.options.step.max_steps = max_steps;
    study.model = match model {
        Some(m) => choice::<ModelChoice>("model", m)?,
        None => ModelChoice::default(),
    };
    if threads == Some(0) {
        return Err(value("threads 0: expected at least 1 (None: all cores)").into());
    }
    study.threads = threads;
    study.plots = plots;
    run_polled(py, study, out, progress.as_ref())
}

//! `ris simulate`: one run through a record or the free-response pulse.

use super::args::{SystemArgs, parse_vector};
use super::output::AtomicFile;
use anyhow::{Context, Result, bail};
use ris::report::{FREE_RESPONSE_DURATION_S, SimReport};
use ris_core::integrate::NoObserver;
use ris_core::model::{AnyModel, ModelChoice};
use ris_core::record::{Excitation, Record, Signal, TablePulse};
use ris_core::response::HistoryWriter;
use ris_core::{Method, Model, SimOptions, simulate};
use std::path::PathBuf;

/// Integrate an array through a floor motion (or the free-response pulse) and print the
/// peaks of Eqs. (18)-(20) and the solver's work as one JSON line.
///
/// Units: displacements m, rotations rad, times s, accelerations in g in the output
/// (records are read in m/s² or g as their columns say). Peaks are taken from the
/// integrator's dense output at every step end and at least every --peak-dt seconds.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    system: SystemArgs,
    /// Floor-motion record: CSV with a header (t plus ag | ag_g | agx,agy | agx_g,agy_g) or PEER .AT2 (values in g).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "free_response",
        conflicts_with = "free_response"
    )]
    record: Option<PathBuf>,
    /// Use the free-response table pulse instead of a record: 0.75 m/s, two 20 ms half-sines, 0.15 m of table travel.
    #[arg(long)]
    free_response: bool,
    /// Incidence angle in degrees: 0 = side-to-side (X), 90 = front-to-back (Y).
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    angle: f64,
    /// Ground-motion scaling: the factor on the record's accelerations.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    scale: f64,
    /// End time in seconds (default: the record's length; 20 s for the free response).
    #[arg(long, value_name = "SEC", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Integration method: dopri5 (explicit), radau5 (implicit Radau IIA), rodas (Rosenbrock Rodas4), or auto (switches by stiffness).
    #[arg(long, default_value = "dopri5")]
    method: Method,
    #[command(flatten)]
    tol: super::args::ToleranceArgs,
    #[command(flatten)]
    kink_args: super::args::KinkArgs,
    /// How peak accelerations are sampled: dense (from the interpolant's derivative; cheap) or model (the rhs at each sample).
    #[arg(long, default_value = "dense")]
    peaks: ris_core::response::PeakSampling,
    /// Step budget (accepted and rejected steps); the run fails, saying where, beyond it.
    /// Default: 100 000 + 100 000 per simulated second (+ 2 per forced step).
    #[arg(long, value_name = "N")]
    max_steps: Option<usize>,
    /// Largest spacing, in seconds, of the dense-output samples the peaks are taken over.
    #[arg(
        long,
        value_name = "SEC",
        default_value_t = 1e-3,
        allow_negative_numbers = true
    )]
    peak_dt: f64,
    /// Write a CSV history (t, the state, each cabinet's total acceleration in g).
    #[arg(long, value_name = "OUT.csv")]
    history: Option<PathBuf>,
    /// Output interval of the history in seconds.
    #[arg(
        long,
        value_name = "SEC",
        default_value_t = 5e-3,
        allow_negative_numbers = true
    )]
    history_dt: f64,
    /// Initial state as a JSON array (default: at rest in the centre).
    #[arg(long, value_name = "JSON", allow_hyphen_values = true)]
    initial_state: Option<String>,
    /// Which model: compiled (N = 1, 2, 4, 8) or generic (any N). Default: compiled where available.
    #[arg(long, value_name = "KIND")]
    model: Option<ModelChoice>,
}

pub fn run(a: Args) -> Result<()> {
    let sys = a.system.build()?;
    let choice = a.model.unwrap_or_default();
    check_finite("--scale", a.scale)?;
    check_finite("--angle", a.angle)?;
    if let Some(h) = &a.history
        && h.is_dir()
    {
        bail!(
            "--history {}: is a directory; give a file name",
            h.display()
        );
    }
    if !(a.history_dt.is_finite() && a.history_dt >= 1e-6) {
        bail!("--history-dt {}: expected at least 1e-6 s", a.history_dt);
    }
    match &a.record {
        Some(path) => {
            let rec = Record::from_file(path)?;
            for w in &rec.warnings {
                eprintln!("warning: {w}");
            }
            let duration = a.duration.unwrap_or(rec.duration());
            let name = rec.name.clone();
            let warnings = rec.warnings.clone();
            let ground = Excitation::new(rec, a.scale, a.angle);
            Run {
                a: &a,
                ground,
                record: &name,
                duration,
                warnings,
            }
            .on(&AnyModel::with_choice(&sys, choice)?)
        }
        None => {
            let pulse = TablePulse::default();
            let name = pulse.name().to_string();
            let duration = a.duration.unwrap_or(FREE_RESPONSE_DURATION_S);
            let ground = Excitation::new(pulse, a.scale, a.angle);
            Run {
                a: &a,
                ground,
                record: &name,
                duration,
                warnings: vec![],
            }
            .on(&AnyModel::with_choice(&sys, choice)?)
        }
    }
}

struct Run<'a, S> {
    a: &'a Args,
    ground: Excitation<S>,
    record: &'a str,
    duration: f64,
    warnings: Vec<String>,
}

impl<S: Signal> Run<'_, S> {
    /// Runs on `model` and prints the result.
    fn on(self, model: &AnyModel) -> Result<()> {
        let Run {
            a,
            ground,
            record,
            duration,
            warnings,
        } = self;
        let mut opts = SimOptions::new(duration);
        opts.method = a.method;
        opts.step.tol = a.tol.tolerances()?;
        opts.peak_interval = a.peak_dt;
        a.kink_args.apply(&mut opts.step);
        opts.peak_sampling = a.peaks;
        opts.step.max_steps = a.max_steps;
        if let Some(s) = &a.initial_state {
            let x0 = parse_vector(s, "initial_state")?;
            if x0.len() != model.n_states() {
                bail!(
                    "--initial-state: N = {} needs {} values (6 + 2 per bearing), got {}",
                    model.geometry().cabinets,
                    model.n_states(),
                    x0.len()
                );
            }
            opts.x0 = Some(x0);
        }
        let result = match &a.history {
            Some(path) => {
                let (file, w) = AtomicFile::create(path)?;
                let mut hist = HistoryWriter::new(model, &ground, a.history_dt, w);
                let r = simulate(model, &ground, &opts, &mut hist);
                let rows = hist.rows;
                hist.finish()
                    .with_context(|| format!("writing {}", path.display()))?;
                // the history computed so far is kept even when the run fails
                file.commit()?;
                r.with_context(|| {
                    format!(
                        "history up to the failure is in {} ({rows} rows)",
                        path.display()
                    )
                })?
            }
            None => simulate(model, &ground, &opts, &mut NoObserver)?,
        };
        let out =
            SimReport::new(model, &result, &opts, record, a.angle, a.scale, warnings).to_json();
        out!("{out}");
        Ok(())
    }
}

/// A flag's value must be a finite number.
fn check_finite(flag: &str, v: f64) -> Result<()> {
    if !v.is_finite() {
        bail!("{flag} {v}: expected a finite number");
    }
    Ok(())
}

//! `ris calibrate`: fit bowl and damping parameters to free-response records.

use super::args::BaseSystemArgs;
use anyhow::{Context, Result};
use ris::calibration::{record_system, report_json};
use ris_calibrate::params::{apply_bounds, parse_fit, parse_noise, parse_window};
use ris_calibrate::{FitSettings, FreeResponseRecord, JacobianSource, Problem, StartFrom, fit};
use ris_core::integrate::Tolerances;
use ris_core::record::Interpolation;
use std::path::PathBuf;
use std::time::Instant;

/// Fit parameters (slope, radius, lip_radius, lip_slope, hertz_k, damping_scale, damping_law,
/// damping_plank) to
/// free-response records by bounded trust-region Gauss–Newton (each step solved by
/// clarabel), with the Jacobian from forward sensitivities.
///
/// Records: CSV with t (s), the table input agx, agy (m/s²) or ugx, ugy (m), and any of
/// ux, uy (m), theta (rad), ax_g, ay_g (g at the top frame's centroid). Comment lines
/// `# cabinets = N`, `# ey_m = M` set a record's configuration (else the flags). Prints
/// one JSON line: fitted, stderr, ci95, correlation, rms per channel, iterations,
/// evaluations, status.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Free-response records (repeat for a joint fit; bowl and damping are shared).
    #[arg(long = "record", value_name = "FILE", required = true)]
    records: Vec<PathBuf>,
    #[command(flatten)]
    system: BaseSystemArgs,
    /// N for records that do not say.
    #[arg(long, value_name = "N")]
    cabinets: Option<usize>,
    /// e_y in m for records that do not say.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    ey: Option<f64>,
    /// Parameters to fit: slope, radius, lip_radius, lip_slope, hertz_k, damping_scale, damping_law, damping_plank.
    #[arg(long, value_name = "LIST", default_value = "slope,damping_scale")]
    fit: String,
    /// Bounds, e.g. slope=0.05:0.2,damping_scale=0:5 (either side may be empty).
    #[arg(long, value_name = "SPEC", default_value = "")]
    bounds: String,
    /// Noise σ per channel, e.g. ux=0.0005,ax_g=0.005 (estimated from the record otherwise).
    #[arg(long, value_name = "SPEC", default_value = "")]
    noise: String,
    /// Fit only the samples in T0:T1 seconds.
    #[arg(long, value_name = "T0:T1")]
    window: Option<String>,
    /// Jacobian: sensitivity (forward sensitivity equations) or fd (central differences).
    #[arg(long, value_enum, default_value_t = Jacobian::Sensitivity)]
    jacobian: Jacobian,
    /// How the table input's samples are joined: spline (natural cubic spline: smooth
    /// motions), cubic (ENO: keeps the velocity of a pulse whose corners fall on samples)
    /// or linear. Default: what the record declares (`# input_interpolation`), else spline.
    #[arg(long, value_enum, value_name = "KIND")]
    input_interpolation: Option<InputInterpolation>,
    /// Where the fit starts: record (slope from the measured half periods, damping by a
    /// line search on the first cycles) or system (the values given by --system and flags).
    #[arg(long, value_enum, default_value_t = Start::Record)]
    start: Start,
    /// Fit the whole window at once instead of the first cycles first, doubling.
    #[arg(long)]
    no_continuation: bool,
    /// Iteration limit of the final stage.
    #[arg(long, default_value_t = 40)]
    max_iterations: usize,
    /// Converged when the relative offset (the Gauss-Newton step in standard errors, per
    /// √p) is at or below this.
    #[arg(
        long,
        value_name = "X",
        default_value_t = 1e-3,
        allow_negative_numbers = true
    )]
    offset_tol: f64,
    /// Relative tolerance of the simulations.
    #[arg(long, default_value_t = 1e-8, allow_negative_numbers = true)]
    rtol: f64,
    /// Smoothing cutoff (Hz) for a displacement input ugx, ugy before it is differentiated.
    #[arg(long, value_name = "HZ", default_value_t = ris_calibrate::record::DEFAULT_INPUT_CUTOFF_HZ, allow_negative_numbers = true)]
    input_cutoff: f64,
    /// Draw measured against fitted histories for every channel (SVG).
    #[arg(long, value_name = "FIG.svg")]
    plot: Option<PathBuf>,
}

/// The Jacobian's source, as a flag.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Jacobian {
    /// Forward sensitivity equations.
    Sensitivity,
    /// Central differences of whole runs.
    Fd,
}

/// The input interpolation, as a flag.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputInterpolation {
    /// Straight lines between samples.
    Linear,
    /// Harten's cubic ENO interpolant.
    Cubic,
    /// The natural cubic spline.
    Spline,
}

/// The start, as a flag.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// Read from the record.
    Record,
    /// The system's values.
    System,
}

/// Names the flag behind a library error's field.
pub fn with_flags(e: ris_calibrate::Error) -> anyhow::Error {
    let ris_calibrate::Error::Invalid { field, message } = &e else {
        return e.into();
    };
    let flag = match field.as_str() {
        "fit" | "params" => "--fit",
        // a parameter's own name (its bounds, the lip it needs) speaks for itself
        "bounds" => "--bounds",
        "window" => "--window",
        "noise" => "--noise",
        "problems" => "--record",
        "jacobian" => return anyhow::anyhow!("--jacobian: {message} (--jacobian fd)"),
        "offset_tol" => "--offset-tol",
        "fs_hz" => "--fs",
        "duration_s" => "--duration",
        "noise_disp_m" => "--noise-disp",
        "noise_rot_rad" => "--noise-rot",
        "noise_acc_g" => "--noise-acc",
        "noise_input_g" => "--noise-input",
        "pulse_velocity_m_s" => "--pulse-velocity",
        _ => return e.into(),
    };
    anyhow::anyhow!("{flag}: {message}")
}

pub fn run(a: Args) -> Result<()> {
    run_inner(a).map_err(|e| match e.downcast::<ris_calibrate::Error>() {
        Ok(e) => with_flags(e),
        Err(e) => e,
    })
}

fn run_inner(a: Args) -> Result<()> {
    let start = Instant::now();
    let base = a.system.build_unchecked()?;
    let given = parse_noise(&a.noise)?;
    let window = a.window.as_deref().map(parse_window).transpose()?;
    let mut problems = Vec::new();
    for path in &a.records {
        let rec = FreeResponseRecord::from_file_with_cutoff(path, a.input_cutoff)?;
        for w in &rec.input.warnings {
            eprintln!("warning: {w}");
        }
        if rec.cabinets.is_none() && a.cabinets.is_none() && a.system.system.is_none() {
            eprintln!(
                "warning: {}: no '# cabinets = N' line and no --cabinets or --system; assuming N = {}",
                path.display(),
                base.cabinets
            );
        }
        let sys = record_system(&base, &rec, a.cabinets, a.ey).map_err(|e| match e {
            ris::Error::Invalid { field, message } => {
                let flag = match field.as_str() {
                    "cabinets" => "--cabinets".to_string(),
                    "ey_m" => "--ey".to_string(),
                    other => format!("{}: {other}", path.display()),
                };
                anyhow::anyhow!("invalid {flag}: {message}")
            }
            other => other.into(),
        })?;
        sys.validate()
            .with_context(|| format!("system for {}", path.display()))?;
        let mut problem = Problem::new(rec, sys, window, &given)?;
        if let Some(i) = a.input_interpolation {
            problem = problem.with_interpolation(match i {
                InputInterpolation::Linear => Interpolation::Linear,
                InputInterpolation::Cubic => Interpolation::Cubic,
                InputInterpolation::Spline => Interpolation::Spline,
            });
        }
        problems.push(problem);
    }
    let planks = problems[0].system.cabinets + 1;
    let mut params = parse_fit(&a.fit, planks)?;
    apply_bounds(&mut params, &a.bounds)?;
    let settings = FitSettings {
        max_iterations: a.max_iterations,
        tol: Tolerances::new(a.rtol, a.rtol * 1e-3),
        jacobian: match a.jacobian {
            Jacobian::Fd => JacobianSource::FiniteDifference,
            Jacobian::Sensitivity => JacobianSource::Sensitivity,
        },
        start: match a.start {
            Start::Record => StartFrom::Record,
            Start::System => StartFrom::System,
        },
        continuation: !a.no_continuation,
        offset_tol: a.offset_tol,
        ..FitSettings::default()
    };
    let report = fit(&problems, &params, &settings)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(path) = &a.plot {
        let fitted =
            ris_calibrate::fit::fitted_channels(&problems, &params, &report, &settings.tol)?;
        let mut panels = Vec::new();
        for (pr, f) in problems.iter().zip(&fitted) {
            let t = &pr.record.time[pr.window.0..pr.window.1];
            for (c, v) in f {
                let meas = &pr.record.channel(*c).expect("channel")[pr.window.0..pr.window.1];
                panels.push((
                    format!(
                        "{} — {}",
                        std::path::Path::new(&pr.record.name)
                            .file_name()
                            .map(|s| s.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        c.label()
                    ),
                    t.iter()
                        .zip(meas)
                        .map(|(a, b)| (*a, *b))
                        .collect::<Vec<_>>(),
                    t.iter().zip(v).map(|(a, b)| (*a, *b)).collect::<Vec<_>>(),
                ));
            }
        }
        ris::plot::fit_figure(path, &panels)?;
    }
    let out = report_json(
        &report,
        &problems,
        &a.records,
        start.elapsed().as_secs_f64(),
    );
    out!("{out}");
    Ok(())
}

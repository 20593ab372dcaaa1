//! `ris synth`: make the inputs ris ships (and more like them).

use anyhow::{Context, Result};
use ris::study::levels::set_level;
use ris_core::integrate::Tolerances;
use ris_core::synth::{SynthSettings, TargetSpectrum, simqke, surrogate_csv};
use ris_core::{SimOptions, System};
use serde_json::json;
use std::path::PathBuf;

/// Synthetic inputs.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// A spectrum-compatible synthetic floor motion (SIMQKE-style), scaled so that the
    /// paper's array first impacts at a chosen scaling; writes the CSV and a JSON sidecar.
    Floor(FloorArgs),
    /// A free-response test record (the table pulse of Section 3.2) with known parameters,
    /// sampled like a test rig, with sensor noise; writes the CSV and a JSON sidecar.
    FreeResponse(FreeArgs),
}

/// Simulate the free-response test on a system with known parameters and write what the
/// sensors would record: table acceleration (agx, agy), ux, uy, theta, ax_g, ay_g.
#[derive(clap::Args, Debug)]
pub struct FreeArgs {
    #[command(flatten)]
    system: super::args::SystemArgs,
    /// Sampling rate (Hz).
    #[arg(long, default_value_t = 256.0, allow_negative_numbers = true)]
    fs: f64,
    /// Length (s).
    #[arg(long, default_value_t = 12.0, allow_negative_numbers = true)]
    duration: f64,
    /// Pulse direction (degrees; 90 = front-to-back, as in the paper's test).
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    angle: f64,
    /// String-potentiometer noise on ux, uy (m, 1σ).
    #[arg(long, default_value_t = 5e-4, allow_negative_numbers = true)]
    noise_disp: f64,
    /// Noise on theta (rad, 1σ).
    #[arg(long, default_value_t = 2e-4, allow_negative_numbers = true)]
    noise_rot: f64,
    /// Accelerometer noise on ax_g, ay_g (g, 1σ).
    #[arg(long, default_value_t = 5e-3, allow_negative_numbers = true)]
    noise_acc: f64,
    /// Noise on the table input agx, agy (g, 1σ); 0 writes the table motion as its controller logs it.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    noise_input: f64,
    /// Drive the model with the closed-form pulse, not the sampled input (a fit then sees
    /// the sampling error of 20 ms pulses at --fs).
    #[arg(long)]
    analytic_input: bool,
    /// The table's coasting velocity (m/s); above about 1 m/s the balls reach the lip.
    #[arg(
        long,
        value_name = "M_PER_S",
        default_value_t = 0.75,
        allow_negative_numbers = true
    )]
    pulse_velocity: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output CSV; the sidecar goes beside it as .json.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

/// Generate a floor motion whose 2%-damped spectrum matches the AC156 shape, then scale it
/// so that N = --calibrate-cabinets, e_y = 0, loaded at 0°, first impacts at --impact-at.
#[derive(clap::Args, Debug)]
pub struct FloorArgs {
    /// Seed of the random phases.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Length in seconds.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    duration: f64,
    /// Sample interval in seconds.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    dt: f64,
    /// The scaling at which the calibration configuration should first impact.
    #[arg(long, default_value_t = 0.675, allow_negative_numbers = true)]
    impact_at: f64,
    /// N of the calibration configuration (e_y = 0, 0°).
    #[arg(long, default_value_t = 2)]
    calibrate_cabinets: usize,
    /// Output CSV (t in s, ag_g in g); the sidecar goes beside it as .json.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Floor(a) => floor(a),
        Command::FreeResponse(a) => free_response(a),
    }
}

fn free_response(a: FreeArgs) -> Result<()> {
    use ris_calibrate::synth::{SynthSpec, free_response};
    let sys = a.system.build()?;
    let spec = SynthSpec {
        fs_hz: a.fs,
        duration_s: a.duration,
        angle_deg: a.angle,
        noise_disp_m: a.noise_disp,
        noise_rot_rad: a.noise_rot,
        noise_acc_g: a.noise_acc,
        noise_input_g: a.noise_input,
        analytic_input: a.analytic_input,
        pulse_velocity_m_s: a.pulse_velocity,
        seed: a.seed,
    };
    let rec = free_response(&sys, &spec).map_err(super::calibrate::with_flags)?;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let command = format!("ris {}", args.join(" "));
    let comments = vec![
        format!(
            "SYNTHETIC free-response record made by ris (the table pulse of Section 3.2: at t = 0.1 s a 20 ms half-sine to {v} m/s, 0.18 s coasting, a 20 ms half-sine stop; {d} m).",
            v = a.pulse_velocity,
            d = a.pulse_velocity * 0.2
        ),
        format!(
            "True parameters: slope = {}, radius_m = {}, lip_radius_m = {}, damping = {} x {}.",
            sys.bowl.slope,
            sys.bowl.radius_m,
            sys.bowl.lip_radius_m,
            sys.damping.scale,
            sys.damping.model.name()
        ),
        format!(
            "Sampled at {} Hz; noise 1 sigma: ux, uy {} m (string potentiometers), theta {} rad, ax_g, ay_g {} g (accelerometers), table input {} g; seed {}.",
            a.fs, a.noise_disp, a.noise_rot, a.noise_acc, a.noise_input, a.seed
        ),
        format!(
            "The model was driven by {}.",
            if a.analytic_input {
                "the closed-form pulse (the agx, agy samples are that pulse sampled)"
            } else {
                "the logged input: agx, agy below (noise-free), linear between samples; each half-sine's samples scaled so that their interpolant reaches the coasting velocity and stops exactly"
            }
        ),
        format!("Made by: {command}"),
    ];
    std::fs::write(&a.out, ris_calibrate::record::to_csv(&rec, &comments))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    let sidecar = a.out.with_extension("json");
    let side = json!({
        "what": "synthetic free-response record",
        "command": command,
        "true_parameters": {"slope": sys.bowl.slope, "radius_m": sys.bowl.radius_m, "lip_radius_m": sys.bowl.lip_radius_m, "damping_scale": sys.damping.scale, "damping_model": sys.damping.model.name()},
        "system": sys,
        "sampling": spec,
    });
    std::fs::write(&sidecar, serde_json::to_string_pretty(&side)?)?;
    out!(
        "{}",
        json!({"out": a.out.display().to_string(), "sidecar": sidecar.display().to_string(), "samples": rec.time.len()})
    );
    Ok(())
}

fn floor(a: FloorArgs) -> Result<()> {
    let target = TargetSpectrum::ac156(1.0);
    let settings = SynthSettings {
        seed: a.seed,
        duration_s: a.duration,
        dt_s: a.dt,
        ..SynthSettings::default()
    };
    let unit = simqke(&target, &settings)?;
    let sys = System {
        ey_m: 0.0,
        ..System::default()
    };
    let mut opts = SimOptions::new(a.duration);
    opts.step.tol = Tolerances::new(1e-8, 1e-11);
    let (rec, cal) = set_level(
        &unit.record,
        &sys,
        a.calibrate_cabinets,
        0.0,
        0.0,
        a.impact_at,
        &opts,
    )?;
    let command = format!(
        "ris synth floor --seed {} --duration {} --dt {} --impact-at {} --calibrate-cabinets {} --out {}",
        a.seed,
        a.duration,
        a.dt,
        a.impact_at,
        a.calibrate_cabinets,
        a.out.display()
    );
    let (pga, t_pga) = rec.peak();
    let header = vec![
        "SURROGATE floor motion made by ris: NOT the paper's VERTEQ-II record (which is not public).".to_string(),
        format!("Target: {}.", target.name),
        format!(
            "SIMQKE-style: {} sinusoids (0.1-25 Hz, random phases, seed {}), envelope rise {} s, strong motion to {} s, exponential decay to {} at {} s, {} spectrum-matching iterations, baseline-corrected (velocity and displacement end at zero).",
            settings.components, settings.seed, settings.rise_s, settings.strong_end_s, settings.final_envelope, settings.duration_s, settings.iterations
        ),
        format!(
            "Scaled by {:.6} so that the paper's array with N = {}, e_y = 0, loaded at 0 deg, first impacts at scaling {} (rtol 1e-8).",
            cal.factor, cal.cabinets, cal.target_scale
        ),
        format!("PGA {:.4} g at {:.2} s; worst spectral mismatch {:.1}% over 0.05-3 s (at the unit level).", pga / ris_core::system::G, t_pga, 100.0 * unit.worst_mismatch),
        format!("Made by: {command}"),
    ];
    std::fs::write(&a.out, surrogate_csv(&rec, &header))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    let sidecar = a.out.with_extension("json");
    let side = json!({
        "what": "surrogate floor motion (not VERTEQ-II)",
        "command": command,
        "target": target,
        "settings": settings,
        "calibration": cal,
        "pga_g": pga / ris_core::system::G,
        "worst_spectral_mismatch_0p05_3s": unit.worst_mismatch,
        "spectrum_match_at_unit_level": unit.match_table.iter().map(|(t, tg, ac)| json!({"period_s": t, "target_psa_g": tg, "psa_g": ac})).collect::<Vec<_>>(),
    });
    std::fs::write(&sidecar, serde_json::to_string_pretty(&side)?)?;
    out!(
        "{}",
        json!({"out": a.out.display().to_string(), "sidecar": sidecar.display().to_string(), "factor": cal.factor, "unit_first_impact": cal.unit_first_impact, "pga_g": pga / ris_core::system::G, "worst_mismatch": unit.worst_mismatch})
    );
    Ok(())
}

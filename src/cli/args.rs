//! Flags shared by subcommands: the system description and its overrides.

use anyhow::{Context, Result};
use ris::values;
use ris_core::System;
use ris_core::system::LipKind;
use std::path::PathBuf;

/// Integration tolerances, shared by every command that integrates.
#[derive(clap::Args, Debug, Clone)]
pub struct ToleranceArgs {
    /// Relative tolerance.
    #[arg(
        long,
        value_name = "R",
        default_value_t = 1e-6,
        allow_negative_numbers = true
    )]
    pub rtol: f64,
    /// Absolute tolerance (state units: m, rad, m/s, rad/s).
    #[arg(
        long,
        value_name = "A",
        default_value_t = 1e-9,
        allow_negative_numbers = true
    )]
    pub atol: f64,
}

impl ToleranceArgs {
    /// The tolerances; atol must be positive, since runs start from rest, where only atol
    /// bounds the error.
    pub fn tolerances(&self) -> Result<ris_core::integrate::Tolerances> {
        if !(self.atol > 0.0 && self.atol.is_finite()) {
            anyhow::bail!(
                "--atol {}: expected a positive number (the run starts from rest, where only atol bounds the error)",
                self.atol
            );
        }
        Ok(ris_core::integrate::Tolerances::new(self.rtol, self.atol))
    }
}

/// The kink flags, shared by every command that integrates.
#[derive(clap::Args, Debug, Clone)]
pub struct KinkArgs {
    /// Locate the bowl's kinks (where η'' jumps) and end steps on them: on or off.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub kinks: Switch,
    /// How much of each step's tolerance the kinks it runs across may take, by their bound,
    /// before the step is redone to end on the earliest (0 locates and steps onto every
    /// kink; see docs/integrators.md).
    #[arg(
        long,
        value_name = "K",
        default_value_t = ris_core::integrate::settings::KINK_ERROR,
        value_parser = parse_non_negative
    )]
    pub kink_error: f64,
    /// Keep a step that ran across a sphere-to-cone edge whole, rather than redo it to end on
    /// the kink, when its error estimate is at most this fraction of the tolerance (0:
    /// never by the estimate).
    #[arg(
        long,
        value_name = "E",
        default_value_t = ris_core::integrate::settings::KINK_REDO_ERROR,
        value_parser = parse_non_negative
    )]
    pub kink_redo_error: f64,
}

impl KinkArgs {
    /// Sets the kink fields of `step` from the flags.
    pub fn apply(&self, step: &mut ris_core::integrate::StepSettings) {
        step.kinks = self.kinks.on();
        step.kink_error = self.kink_error;
        step.kink_redo_error = self.kink_redo_error;
    }
}

/// A feature turned on or off on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Switch {
    /// Turned on.
    On,
    /// Turned off.
    Off,
}

impl Switch {
    /// Whether it is on.
    pub fn on(self) -> bool {
        self == Switch::On
    }
}

/// The lip model beyond r_o, as the command line names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LipArg {
    /// The paper's linear lip (slope s_o).
    Linear,
    /// A Hertzian contact with the lip.
    Hertz,
}

/// The system without its configuration: a TOML file (optional) and overrides of the bowl
/// and damping (for studies that vary N and the eccentricity themselves).
#[derive(clap::Args, Debug, Clone)]
pub struct BaseSystemArgs {
    /// TOML system description (see `ris system`); flags below override its fields.
    #[arg(long, value_name = "F.toml")]
    pub system: Option<PathBuf>,
    /// Cone slope s of the bowls (default 0.095).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub slope: Option<f64>,
    /// Lip slope s_o of the linear lip (default 100).
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub so: Option<f64>,
    /// Lip model beyond r_o: linear (the paper's) or hertz.
    #[arg(long, value_name = "KIND", value_enum)]
    pub lip: Option<LipArg>,
    /// Factor on the damping coefficients (default 1; 0 removes damping).
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub damping_scale: Option<f64>,
}

impl BaseSystemArgs {
    /// The system after reading the file (if any) and applying the overrides (not validated).
    pub fn build_unchecked(&self) -> Result<System> {
        let mut sys = match &self.system {
            Some(p) => System::from_toml_file(p)?,
            None => System::default(),
        };
        if let Some(v) = self.slope {
            sys.bowl.slope = v;
        }
        if let Some(v) = self.so {
            sys.bowl.lip_slope = v;
        }
        if let Some(l) = self.lip {
            sys.bowl.lip = match l {
                LipArg::Hertz => LipKind::Hertz,
                LipArg::Linear => LipKind::Linear,
            };
        }
        if let Some(v) = self.damping_scale {
            sys.damping.scale = v;
        }
        Ok(sys)
    }
}

/// The system: a TOML file (optional) and overrides of its most-used fields.
#[derive(clap::Args, Debug, Clone)]
pub struct SystemArgs {
    #[command(flatten)]
    pub base: BaseSystemArgs,
    /// Number of cabinets N (default 2; N + 1 planks, 2(N + 1) bearings).
    #[arg(long, value_name = "N")]
    pub cabinets: Option<usize>,
    /// Cabinet eccentricity e_x in metres (default 0).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub ex: Option<f64>,
    /// Cabinet eccentricity e_y in metres (default 0.122).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub ey: Option<f64>,
}

impl SystemArgs {
    /// The system after reading the file (if any) and applying the overrides.
    pub fn build(&self) -> Result<System> {
        let mut sys = self.base.build_unchecked()?;
        if sys.has_cabinet_list() {
            let given = [
                ("--cabinets", self.cabinets.is_some()),
                ("--ex", self.ex.is_some()),
                ("--ey", self.ey.is_some()),
            ];
            if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
                anyhow::bail!(
                    "invalid {flag}: the system file lists its {} cabinets one by one \
                     ([[cabinet]] tables); change them there",
                    sys.cabinets
                );
            }
        }
        if let Some(n) = self.cabinets {
            sys.cabinets = n;
        }
        if let Some(v) = self.ex {
            sys.ex_m = v;
        }
        if let Some(v) = self.ey {
            sys.ey_m = v;
        }
        sys.validate().context("invalid system")?;
        Ok(sys)
    }
}

/// The flag behind a library argument's name (`initial_state` → `--initial-state`).
fn flag(name: &str) -> String {
    format!("--{}", name.replace('_', "-"))
}

/// The message of a value parser's error, without the argument's name, for clap (which
/// names the flag itself).
fn message(e: ris::Error) -> String {
    match e {
        ris::Error::Invalid { message, .. } => message,
        other => other.to_string(),
    }
}

/// Parses a JSON array of numbers (for `--state` and `--initial-state`); `name` is the
/// argument's name (`state`), and the error names its flag.
pub fn parse_vector(text: &str, name: &str) -> Result<Vec<f64>> {
    values::vector(text, name).map_err(|e| anyhow::anyhow!("{}: {}", flag(name), message(e)))
}

/// Parses two comma-separated finite numbers ("AX,AY", "LO,HI").
pub fn parse_pair(text: &str) -> std::result::Result<[f64; 2], String> {
    values::pair(text, "pair").map_err(message)
}

/// Parses a comma list of numbers ("0,0.12,0.24").
pub fn parse_list(text: &str) -> std::result::Result<Vec<f64>, String> {
    values::list(text, "list").map_err(message)
}

/// Parses a comma list of integers.
pub fn parse_usize_list(text: &str) -> std::result::Result<Vec<usize>, String> {
    values::usize_list(text, "list").map_err(message)
}

/// Parses scales: a comma list, or a range start:stop:step (stop included).
pub fn parse_scales(text: &str) -> std::result::Result<Vec<f64>, String> {
    values::scales(text, "scales").map_err(message)
}

/// `--kink-redo-error`, `--kink-error`: a finite number of at least 0.
pub fn parse_non_negative(text: &str) -> std::result::Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(e) if e.is_finite() && e >= 0.0 => Ok(e),
        _ => Err(format!("'{text}': expected a finite number of at least 0")),
    }
}

//! Flags shared by subcommands: the system description and its overrides.

use anyhow::{Context, Result};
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

/// Parses a JSON array of numbers (for `--state` and `--initial-state`).
pub fn parse_vector(text: &str, what: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = serde_json::from_str(text).with_context(|| {
        format!("{what}: expected a JSON array of numbers like '[0.01, 0, 0]', got '{text}'")
    })?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        anyhow::bail!("{what}: value {} is not finite", i + 1);
    }
    Ok(v)
}

/// Parses two comma-separated finite numbers ("AX,AY", "LO,HI").
pub fn parse_pair(text: &str) -> std::result::Result<[f64; 2], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    match parts[..] {
        [a, b] => {
            let p = |s: &str| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("'{s}' is not a finite number"))
            };
            Ok([p(a)?, p(b)?])
        }
        _ => Err(format!(
            "expected two comma-separated numbers, got '{text}'"
        )),
    }
}

/// Parses a comma list of numbers ("0,0.12,0.24").
pub fn parse_list(text: &str) -> std::result::Result<Vec<f64>, String> {
    text.split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    format!("'{p}' is not a finite number (expected a comma list like 0,0.12,0.24)")
                })
        })
        .collect()
}

/// Parses a comma list of integers.
pub fn parse_usize_list(text: &str) -> std::result::Result<Vec<usize>, String> {
    text.split(',')
        .map(|p| {
            p.trim().parse::<usize>().map_err(|_| {
                format!("'{p}' is not a whole number (expected a comma list like 1,2,4,8)")
            })
        })
        .collect()
}

/// Parses scales: a comma list, or a range start:stop:step (stop included).
pub fn parse_scales(text: &str) -> std::result::Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    match parts[..] {
        [a, b, c] => {
            let p = |s: &str| {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("'{s}' is not a number in the range '{text}'"))
            };
            let (start, stop, step) = (p(a)?, p(b)?, p(c)?);
            if !(step > 0.0) || stop < start {
                return Err(format!(
                    "range '{text}' needs start <= stop and a positive step"
                ));
            }
            if !(start.is_finite() && stop.is_finite()) {
                return Err(format!("range '{text}' needs finite ends"));
            }
            let count = ((stop - start) / step + 1e-9).floor();
            if count >= 1e6 {
                return Err(format!(
                    "range '{text}' has {count:.0} scales; at most a million are allowed"
                ));
            }
            let n = count as usize;
            // values rounded to the step's decimals so that 0.05·k prints as 0.35, not 0.35000000000000003
            let digits = (-(step.log10().floor())).max(0.0) as i32 + 3;
            let r = 10f64.powi(digits);
            Ok((0..=n)
                .map(|k| ((start + k as f64 * step) * r).round() / r)
                .collect())
        }
        [_] => parse_list(text),
        _ => Err(format!(
            "expected a comma list or start:stop:step, got '{text}'"
        )),
    }
}

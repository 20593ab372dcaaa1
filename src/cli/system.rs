//! `ris system`: print a complete, commented TOML description.

use super::args::SystemArgs;
use anyhow::Result;

/// Print a complete TOML system file with a comment on every field (SI units).
///
/// Start from the paper's system and change what differs:
/// `ris system --cabinets 4 --ey 0.24 > four.toml`, then `ris simulate --system four.toml ...`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    system: SystemArgs,
}

pub fn run(a: Args) -> Result<()> {
    out!("{}", a.system.build()?.to_toml_commented().trim_end());
    Ok(())
}

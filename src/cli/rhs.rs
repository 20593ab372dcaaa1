//! `ris rhs`: one evaluation of ẋ = f(x, ü_g), for cross-checking other implementations.

use super::args::{SystemArgs, parse_pair, parse_vector};
use anyhow::{Result, bail};
use ris_core::Model;
use ris_core::model::{AnyModel, ModelChoice};

/// Evaluate ẋ = f(x, ü_g) at one state and print it as a JSON array (SI units).
///
/// The state is `[u_x, u_y, θ, u̇_x, u̇_y, θ̇, r_1x, r_1y, …, r_nx, r_ny]` (m, rad, m/s,
/// rad/s), length 6 + 4(N + 1). ẋ has the same layout differentiated in time.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    system: SystemArgs,
    /// The state as a JSON array, e.g. '[0.01, 0, 0, 0, 0, 0, ...]'.
    #[arg(long, value_name = "JSON", allow_hyphen_values = true)]
    state: String,
    /// Floor acceleration ü_g = (AX, AY) in m/s² (default 0,0).
    #[arg(long, value_name = "AX,AY", value_parser = parse_pair, allow_hyphen_values = true, default_value = "0,0")]
    ag: [f64; 2],
    /// Print the state Jacobian ∂f/∂x (rows of a JSON array of arrays) instead of ẋ.
    #[arg(long)]
    jacobian: bool,
    /// Which model: compiled (N = 1, 2, 4, 8) or generic (any N). Default: compiled where available.
    #[arg(long, value_name = "KIND")]
    model: Option<ModelChoice>,
}

struct Eval<'a> {
    x: &'a [f64],
    a: &'a Args,
}

impl Eval<'_> {
    /// ẋ or its Jacobian on `model`, as JSON.
    fn on(self, model: &AnyModel) -> Result<String> {
        let n = model.n_states();
        if self.x.len() != n {
            bail!(
                "--state: N = {} needs {n} values (6 + 2 per bearing), got {}",
                model.geometry().cabinets,
                self.x.len()
            );
        }
        Ok(if self.a.jacobian {
            let mut j = nalgebra::DMatrix::zeros(n, n);
            model.jacobian(self.x, self.a.ag, &mut j);
            let rows: Vec<Vec<f64>> = (0..n)
                .map(|i| (0..n).map(|k| j[(i, k)]).collect())
                .collect();
            serde_json::to_string(&rows)?
        } else {
            let mut dx = vec![0.0; n];
            model.rhs(self.x, self.a.ag, &mut dx);
            serde_json::to_string(&dx)?
        })
    }
}

pub fn run(a: Args) -> Result<()> {
    let sys = a.system.build()?;
    let x = parse_vector(&a.state, "state")?;
    let model = AnyModel::with_choice(&sys, a.model.unwrap_or_default())?;
    let out = Eval { x: &x, a: &a }.on(&model)?;
    out!("{out}");
    Ok(())
}

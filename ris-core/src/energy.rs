//! The array's energy relative to the floor (Eqs. 1-8): the check every model answers to
//! without damping and forcing.

use crate::geometry::Geometry;
use crate::kinematics::{Rotation, ball_radii};
use crate::state::{OMEGA, VX, VY};

/// Kinetic and potential energy of the array relative to the floor (J).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energy {
    /// T = ½M|u̇|² + M θ̇ u̇·(R'_θ e) + ½ I_O θ̇².
    pub kinetic: f64,
    /// V = Σ m_i g (η(r_i) + η(q_i)), Eqs. (1), (8).
    pub potential: f64,
}

impl Energy {
    /// T + V.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// The energy of state x.
pub fn energy(g: &Geometry, x: &[f64]) -> Energy {
    let re = Rotation::of_state(x).apply(g.e);
    let dre = [-re[1], re[0]];
    let (vx, vy, om) = (x[VX], x[VY], x[OMEGA]);
    let m = g.total_mass;
    let kinetic = 0.5 * m * (vx * vx + vy * vy)
        + m * om * (vx * dre[0] + vy * dre[1])
        + 0.5 * g.inertia_o * om * om;
    let potential = (0..g.bearings)
        .map(|i| {
            let (r, q) = ball_radii(g, x, i);
            g.bearing_mass[i] * g.gravity * (g.bowl.height(r) + g.bowl.height(q))
        })
        .sum();
    Energy { kinetic, potential }
}

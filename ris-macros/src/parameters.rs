//! The run-time parameters: the one table of their order. The derivation creates their
//! symbols from it, the model's constructor fills `params` from it, and the parameter
//! Jacobian's columns are named from it.
//!
//! `params` holds the platform's parameters, then each cabinet's mass and eccentricity,
//! then each bearing's damping coefficient, then (with ball inertia) the ball's; the bowl's
//! parameters enter only through the kernel's primitives and are not in `params`. The
//! parameter Jacobian's columns are the bowl's parameters, then each bearing's damping.

use crate::expr::BowlParam;

/// The platform's parameters, `params[0..3]`: (symbol, the `Geometry` field holding it).
pub const PLATFORM: [(&str, &str); 3] = [
    ("g", "gravity"),
    ("lx", "plank_spacing"),
    ("ly", "bearing_spacing"),
];

/// Each cabinet's parameters, three per cabinet after the platform's: the symbols' stems
/// (cabinet j's mass is `m{j}`, from 1), from `Geometry::cabinet_masses` and
/// `Geometry::eccentricities`.
pub const CABINET: [&str; 3] = ["m", "ex", "ey"];

/// The symbol of cabinet `j`'s parameter `k` of [`CABINET`] (`j` from 1).
pub fn cabinet_symbol(j: usize, k: usize) -> String {
    format!("{}{j}", CABINET[k])
}

/// The ball's parameters, after the damping when the balls have inertia: (symbol, the
/// field of `System::balls` holding it).
pub const BALL: [(&str, &str); 2] = [("mb", "mass_kg"), ("rb", "radius_m")];

/// The bowl's parameters, the first columns of the parameter Jacobian: (symbol, which
/// parameter, column name).
pub const BOWL: [(&str, BowlParam, &str); 4] = [
    ("bowl_radius", BowlParam::Radius, "radius"),
    ("bowl_slope", BowlParam::Slope, "slope"),
    ("bowl_lip_radius", BowlParam::LipRadius, "lip_radius"),
    (
        "bowl_lip_stiffness",
        BowlParam::LipStiffness,
        "lip_stiffness",
    ),
];

/// The symbol of bearing `i`'s damping coefficient (`i` from 1).
pub fn damping_symbol(i: usize) -> String {
    format!("c{i}")
}

/// The parameter Jacobian's columns for `n` bearings: the bowl's, then each damping.
pub fn jacobian_columns(n: usize) -> Vec<String> {
    BOWL.iter()
        .map(|(_, _, column)| column.to_string())
        .chain((1..=n).map(|i| format!("damping_{i}")))
        .collect()
}

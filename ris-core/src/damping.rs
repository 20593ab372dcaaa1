//! Viscous damping of the balls: the mass-dependent law of Eq. (14) and its variants.
//!
//! The damping force on ball i is $\mathbf f_i^d = c_i\,\dot{\mathbf r}_i$ (docs/model.md:
//! the paper's Section 2.4 prints $c_i\mathbf r_i$; the force acts on the ball velocity).
//! Eq. (14) gives $c_i$ in N·s/m from the bearing's allocated mass $m_i = m\,b_i$ in kg:
//! $$c_i = \begin{cases} q\,(4m_i)^2 + l\,(4m_i), & m_i \le m_b \\ a\,m_i + c_0, & m_i > m_b
//! \end{cases}$$
//! with q = 0.000229, l = 0.02884, a = 1.288, c_0 = −93.80, m_b = 160 kg. The branches
//! meet at 160 kg only to within 0.03 N·s/m (112.26 against 112.28): the paper's
//! coefficients are rounded.

use serde::{Deserialize, Serialize};

/// The coefficients of Eq. (14).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampingLaw {
    /// q, coefficient of (4 m_i)² in the low-mass branch (N·s/m per kg²).
    pub quadratic: f64,
    /// l, coefficient of 4 m_i in the low-mass branch (N·s/m per kg).
    pub linear: f64,
    /// a, slope of the high-mass branch (N·s/m per kg).
    pub slope: f64,
    /// c_0, intercept of the high-mass branch (N·s/m).
    pub intercept: f64,
    /// m_b, the bearing mass where the branches meet (kg).
    pub break_mass_kg: f64,
}

impl Default for DampingLaw {
    fn default() -> Self {
        Self {
            quadratic: 0.000229,
            linear: 0.02884,
            slope: 1.288,
            intercept: -93.80,
            break_mass_kg: 160.0,
        }
    }
}

impl DampingLaw {
    /// c_i (N·s/m) for a bearing carrying `mass_kg`.
    pub fn coefficient(&self, mass_kg: f64) -> f64 {
        if mass_kg <= self.break_mass_kg {
            let m4 = 4.0 * mass_kg;
            self.quadratic * m4 * m4 + self.linear * m4
        } else {
            self.slope * mass_kg + self.intercept
        }
    }

    /// ∂c/∂(q, l, a, c_0) at `mass_kg`, for calibration.
    pub fn coefficient_gradient(&self, mass_kg: f64) -> [f64; 4] {
        if mass_kg <= self.break_mass_kg {
            let m4 = 4.0 * mass_kg;
            [m4 * m4, m4, 0.0, 0.0]
        } else {
            [0.0, 0.0, mass_kg, 1.0]
        }
    }
}

/// How the per-bearing damping coefficients are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum DampingModel {
    /// Eq. (14) from each bearing's mass, times `scale`.
    #[default]
    Eq14,
    /// One coefficient per bearing, given explicitly, times `scale`.
    PerBearing,
    /// No damping.
    None,
}

impl DampingModel {
    /// The name used in TOML files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            DampingModel::Eq14 => "eq14",
            DampingModel::PerBearing => "per_bearing",
            DampingModel::None => "none",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branches_meet_at_160_kg() {
        let law = DampingLaw::default();
        let lo = law.coefficient(160.0);
        let hi = law.slope * 160.0 + law.intercept;
        assert!((lo - 112.2560).abs() < 1e-3, "{lo}");
        assert!((hi - 112.28).abs() < 1e-9, "{hi}");
        assert!((lo - hi).abs() < 0.03);
        // just above the break the high branch applies
        assert!((law.coefficient(160.0 + 1e-9) - hi).abs() < 1e-6);
    }

    #[test]
    fn paper_bearing_masses() {
        let law = DampingLaw::default();
        // m_1 = 137 kg (low branch), m_4 = 431 kg (high branch) from Section 3.1
        let c137 = law.coefficient(137.0);
        assert!((c137 - (0.000229 * 548.0f64.powi(2) + 0.02884 * 548.0)).abs() < 1e-12);
        assert!((law.coefficient(431.0) - (1.288 * 431.0 - 93.8)).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_coefficients() {
        let law = DampingLaw::default();
        for m in [100.0, 300.0] {
            let g = law.coefficient_gradient(m);
            let c =
                g[0] * law.quadratic + g[1] * law.linear + g[2] * law.slope + g[3] * law.intercept;
            assert!((c - law.coefficient(m)).abs() < 1e-9);
        }
    }
}

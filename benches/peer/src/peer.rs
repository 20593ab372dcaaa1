//! The peer model: the RIS array of the paper (massless balls, Eqs. 2, 11 and 12) written
//! by hand, the way a Rust user would write it from the paper, for diffsol's closures.
//!
//! Only the *numbers* come from ris-core (bowl centres, bearing masses, damping, M, e,
//! I_O, the bowl's R, s, r_o and lip slope); the equations are written here. The state is
//! x = (u_x, u_y, θ, u̇_x, u̇_y, θ̇, r_1x, r_1y, …, r_nx, r_ny).

use anyhow::{Result, bail};
use nalgebra::{Matrix3, Vector3};
use ris_core::bowl::Lip;
use ris_core::{Geometry, System};

/// One bearing: where its bowls are and what it carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bearing {
    /// ξ_i, the bowl centre in top-frame coordinates (m).
    pub xi: [f64; 2],
    /// m_i g, the weight it carries (N).
    pub weight: f64,
    /// c_i, the viscous damping on the ball velocity (N·s/m).
    pub damping: f64,
}

/// The bowl profile of Eq. (13) with the paper's linear lip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    /// R, radius of the spherical centre (m).
    pub radius: f64,
    /// s, slope of the cone.
    pub slope: f64,
    /// r_1 = R sin(atan s), where sphere meets cone (m).
    pub r1: f64,
    /// r_o, where the lip begins (m).
    pub lip_radius: f64,
    /// s_o, the lip's slope per metre of penetration.
    pub lip_slope: f64,
}

impl Profile {
    /// η'(r)/r, so that the restoring force η'(r) r̂ is this times the vector r (on the
    /// sphere η'(r)/r = 1/√(R² − r²), which needs no division by r at the centre).
    #[inline]
    pub fn gradient_over_r(&self, r_sq: f64) -> f64 {
        let r = r_sq.sqrt();
        if r <= self.r1 {
            1.0 / (self.radius * self.radius - r_sq).sqrt()
        } else if r <= self.lip_radius {
            self.slope / r
        } else {
            (self.slope + self.lip_slope * (r - self.lip_radius)) / r
        }
    }
}

/// The whole peer model: what its right-hand side needs.
#[derive(Clone, Debug, PartialEq)]
pub struct PeerModel {
    /// The bearings, numbered plank by plank as in the state.
    pub bearings: Vec<Bearing>,
    /// M, the total mass (kg).
    pub mass: f64,
    /// e, the eccentricity of M in the top frame (m).
    pub e: [f64; 2],
    /// I_O, the inertia about the top frame's centroid (kg m²).
    pub inertia_o: f64,
    /// The bowls.
    pub profile: Profile,
    /// Where each cabinet's acceleration is taken (Eq. 17), top frame (m).
    pub output_points: Vec<[f64; 2]>,
    /// The corner bearings, where the largest |p_i| lies (0-based).
    pub corners: [usize; 4],
}

impl PeerModel {
    /// The peer model of `sys`, its numbers taken from ris-core's [`Geometry`].
    pub fn new(sys: &System) -> Result<Self> {
        let g = Geometry::new(sys)?;
        let Lip::Linear { slope: lip_slope } = g.bowl.lip else {
            bail!("the peer model has only the paper's linear lip");
        };
        let bearings = (0..g.bearings)
            .map(|i| Bearing {
                xi: g.xi[i],
                weight: g.bearing_mass[i] * g.gravity,
                damping: g.damping[i],
            })
            .collect();
        let profile = Profile {
            radius: g.bowl.radius,
            slope: g.bowl.slope,
            r1: g.bowl.radius * g.bowl.slope.atan().sin(),
            lip_radius: g.bowl.lip_radius,
            lip_slope,
        };
        Ok(Self {
            bearings,
            mass: g.total_mass,
            e: g.e,
            inertia_o: g.inertia_o,
            profile,
            output_points: g.output_points.clone(),
            corners: g.corners,
        })
    }

    /// 6 + 2n.
    pub fn n_states(&self) -> usize {
        6 + 2 * self.bearings.len()
    }

    /// ẋ = f(x, ü_g) (ü_g in m/s²): Eq. (2) for the balls, Eq. (11) for the platform.
    /// Allocates nothing.
    pub fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
        let (u, theta) = ([x[0], x[1]], x[2]);
        let (v, omega) = ([x[3], x[4]], x[5]);
        let (sin, cos) = theta.sin_cos();
        let mut force = [0.0; 2];
        let mut moment = 0.0;
        for (i, b) in self.bearings.iter().enumerate() {
            let r = [x[6 + 2 * i], x[7 + 2 * i]];
            // w = ξ + r − u; Eq. (2): ṙ = ½ (u̇ + θ̇ D w)
            let w = [b.xi[0] + r[0] - u[0], b.xi[1] + r[1] - u[1]];
            let rdot = [0.5 * (v[0] - omega * w[1]), 0.5 * (v[1] + omega * w[0])];
            dx[6 + 2 * i] = rdot[0];
            dx[7 + 2 * i] = rdot[1];
            // p = u + (R − I) ξ, q = p − r
            let p = [
                u[0] + (cos - 1.0) * b.xi[0] - sin * b.xi[1],
                u[1] + sin * b.xi[0] + (cos - 1.0) * b.xi[1],
            ];
            let q = [p[0] - r[0], p[1] - r[1]];
            // Eq. (12): gravity through both bowls, plus the damping of Eq. (14)
            let kr = self.profile.gradient_over_r(r[0] * r[0] + r[1] * r[1]);
            let kq = self.profile.gradient_over_r(q[0] * q[0] + q[1] * q[1]);
            let f = [
                b.damping * rdot[0] + b.weight * (kr * r[0] + kq * q[0]),
                b.damping * rdot[1] + b.weight * (kr * r[1] + kq * q[1]),
            ];
            force[0] += f[0];
            force[1] += f[1];
            moment += w[0] * f[1] - w[1] * f[0];
        }
        let acc = self.platform_acceleration(sin, cos, omega, ag, force, moment);
        dx[..3].copy_from_slice(&[v[0], v[1], omega]);
        dx[3..6].copy_from_slice(acc.as_slice());
    }

    /// Solves Eq. (11)'s 3×3 system for (ü_x, ü_y, θ̈), given Σ f_i and Σ (D w_i)ᵀ f_i.
    fn platform_acceleration(
        &self,
        sin: f64,
        cos: f64,
        omega: f64,
        ag: [f64; 2],
        force: [f64; 2],
        moment: f64,
    ) -> Vector3<f64> {
        let m = self.mass;
        let re = [
            cos * self.e[0] - sin * self.e[1],
            sin * self.e[0] + cos * self.e[1],
        ];
        let d = [-re[1], re[0]];
        let mass = Matrix3::new(
            m,
            0.0,
            m * d[0],
            0.0,
            m,
            m * d[1],
            m * d[0],
            m * d[1],
            self.inertia_o,
        );
        let rhs = Vector3::new(
            m * omega * omega * re[0] - m * ag[0] - 0.5 * force[0],
            m * omega * omega * re[1] - m * ag[1] - 0.5 * force[1],
            -m * (d[0] * ag[0] + d[1] * ag[1]) - 0.5 * moment,
        );
        // the mass matrix is symmetric positive definite (its Schur complement is I_G > 0)
        match mass.cholesky() {
            Some(c) => c.solve(&rhs),
            None => Vector3::repeat(f64::NAN),
        }
    }

    /// The largest bearing displacement |p_i| (m): at a corner bearing, since p_i is affine
    /// in ξ_i.
    pub fn max_bearing_displacement(&self, x: &[f64]) -> f64 {
        let (sin, cos) = x[2].sin_cos();
        self.corners
            .iter()
            .map(|&i| {
                let xi = self.bearings[i].xi;
                let px = x[0] + (cos - 1.0) * xi[0] - sin * xi[1];
                let py = x[1] + sin * xi[0] + (cos - 1.0) * xi[1];
                px.hypot(py)
            })
            .fold(0.0, f64::max)
    }

    /// The largest cabinet acceleration |a_j| (m/s²), Eq. (17) at the output points:
    /// a_j = ü_g + ü + θ̈ R'_θ s_j + θ̇² R''_θ s_j, from the state and its derivative.
    pub fn max_cabinet_acceleration(&self, x: &[f64], dx: &[f64], ag: [f64; 2]) -> f64 {
        let (sin, cos) = x[2].sin_cos();
        let (alpha, om2) = (dx[5], x[5] * x[5]);
        self.output_points
            .iter()
            .map(|s| {
                let rs = [cos * s[0] - sin * s[1], sin * s[0] + cos * s[1]];
                let ax = ag[0] + dx[3] - alpha * rs[1] - om2 * rs[0];
                let ay = ag[1] + dx[4] + alpha * rs[0] - om2 * rs[1];
                ax.hypot(ay)
            })
            .fold(0.0, f64::max)
    }
}

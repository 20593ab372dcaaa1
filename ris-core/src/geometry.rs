//! The geometry and mass distribution derived from a [`System`]: bowl centres ξ_i, the
//! weights a_1..a_4 (Eq. 6) and b_i (Eq. 8), bearing masses m_i, damping c_i (Eq. 14),
//! the total mass M, its eccentricity e, the inertia I_O (Eq. 16), the cabinets' output
//! points s_j and the permissible rotation θ_o (Eq. 21, as docs/model.md reads it).

use crate::bowl::Bowl;
use crate::error::Result;
use crate::system::{OutputPoint, System};

/// Everything the equations of motion need, derived once from a [`System`].
///
/// Bearings are numbered 0-based here (bearing `i` is the paper's `i + 1`): plank
/// `j = i / 2` sits at `x_j = (j − N/2) l_x`, even `i` at `y = −l_y/2`, odd `i` at `+l_y/2`.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// N, number of cabinets.
    pub cabinets: usize,
    /// n = 2(N + 1), number of bearings.
    pub bearings: usize,
    /// m, mass of one cabinet (kg).
    pub cabinet_mass: f64,
    /// l_x (m).
    pub plank_spacing: f64,
    /// l_y (m).
    pub bearing_spacing: f64,
    /// g (m/s²).
    pub gravity: f64,
    /// (ε_x, ε_y) = (e_x/l_x, e_y/l_y).
    pub epsilon: [f64; 2],
    /// a_1..a_4 of Eq. (6): weights of the corners (x−,y−), (x−,y+), (x+,y−), (x+,y+).
    pub a: [f64; 4],
    /// ξ_i, bowl centres in top-frame coordinates (m).
    pub xi: Vec<[f64; 2]>,
    /// b_i of Eq. (8).
    pub b: Vec<f64>,
    /// m_i = m b_i (kg).
    pub bearing_mass: Vec<f64>,
    /// c_i (N·s/m).
    pub damping: Vec<f64>,
    /// M = N m (kg).
    pub total_mass: f64,
    /// e, the eccentricity of M about O in top-frame coordinates (m).
    pub e: [f64; 2],
    /// I_O = Σ m_i |ξ_i|² (kg m²), Eq. (16).
    pub inertia_o: f64,
    /// s_j, where cabinet j's acceleration is evaluated (top-frame, m).
    pub output_points: Vec<[f64; 2]>,
    /// θ_o = atan(2 r_o / max{l_y/2, N l_x/2}) (rad): Eq. (21) as docs/model.md reads it.
    pub theta_o: f64,
    /// The bowls.
    pub bowl: Bowl,
    /// The four corner bearings (the first and last plank): the largest bearing
    /// displacement |p_i| is always at one of them, since p_i is affine in ξ_i.
    pub corners: [usize; 4],
}

impl Geometry {
    /// Derives the geometry of a validated system.
    pub fn new(sys: &System) -> Result<Self> {
        sys.validate()?;
        let n_cab = sys.cabinets;
        let n = sys.bearings();
        let (lx, ly) = (sys.plank_spacing_m, sys.bearing_spacing_m);
        let xi: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let plank = (i / 2) as f64;
                let y = if i % 2 == 0 { -0.5 * ly } else { 0.5 * ly };
                [(plank - 0.5 * n_cab as f64) * lx, y]
            })
            .collect();
        let [ex, ey] = sys.eccentricity_ratios();
        let a = sys.corner_weights();
        let b = sys.bearing_weights();
        let m = sys.cabinet_mass_kg;
        let bearing_mass: Vec<f64> = b.iter().map(|bi| m * bi).collect();
        let damping = sys.damping_coefficients(&bearing_mass);
        let total_mass = n_cab as f64 * m;
        let inertia_o = xi
            .iter()
            .zip(&bearing_mass)
            .map(|(x, mi)| mi * (x[0] * x[0] + x[1] * x[1]))
            .sum();
        let e = [sys.ex_m, sys.ey_m];
        let output_points = (0..n_cab)
            .map(|j| {
                let x = (j as f64 + 0.5 - 0.5 * n_cab as f64) * lx;
                match sys.output_point {
                    OutputPoint::Footprint => [x, 0.0],
                    OutputPoint::CentreOfMass => [x + e[0], e[1]],
                }
            })
            .collect();
        let bowl = sys.bowl.bowl();
        let theta_o = (2.0 * bowl.lip_radius / (0.5 * ly).max(0.5 * n_cab as f64 * lx)).atan();
        Ok(Self {
            cabinets: n_cab,
            bearings: n,
            cabinet_mass: m,
            plank_spacing: lx,
            bearing_spacing: ly,
            gravity: sys.gravity_m_per_s2,
            epsilon: [ex, ey],
            a,
            xi,
            b,
            bearing_mass,
            damping,
            total_mass,
            e,
            inertia_o,
            output_points,
            theta_o,
            bowl,
            corners: [0, 1, n - 2, n - 1],
        })
    }

    /// 6 + 2n.
    pub fn n_states(&self) -> usize {
        crate::state::n_states(self.bearings)
    }

    /// I_G = I_O − M|e|², the inertia about the centre of mass (docs/model.md, erratum to Eq. 4).
    pub fn inertia_g(&self) -> f64 {
        self.inertia_o - self.total_mass * (self.e[0] * self.e[0] + self.e[1] * self.e[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::damping::DampingModel;

    fn geom(n: usize) -> Geometry {
        Geometry::new(&System::with_cabinets(n)).unwrap()
    }

    #[test]
    fn eq6_weights_for_paper_eccentricity() {
        let g = geom(1);
        // Section 3.1: a1 = a3 = 0.19, a2 = a4 = 0.31 for e_y = 122 mm, l_y = 1.10 m
        let ey = 0.122 / 1.10;
        assert!((g.a[0] - (1.0 - 2.0 * ey) / 4.0).abs() < 1e-15);
        assert!((g.a[0] - 0.19).abs() < 0.005 && (g.a[2] - 0.19).abs() < 0.005);
        assert!((g.a[1] - 0.31).abs() < 0.005 && (g.a[3] - 0.31).abs() < 0.005);
        assert!((g.a.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // the matrix form of Eq. (6)
        let (ex, ey) = (0.07 / 0.57, -0.2 / 1.1);
        let mut s = System::with_cabinets(1);
        s.ex_m = 0.07;
        s.ey_m = -0.2;
        let g = Geometry::new(&s).unwrap();
        let m = [
            [1.0, -2.0, -2.0, 4.0],
            [1.0, -2.0, 2.0, -4.0],
            [1.0, 2.0, -2.0, -4.0],
            [1.0, 2.0, 2.0, 4.0],
        ];
        let v = [1.0, ex, ey, ex * ey];
        for k in 0..4 {
            let ak: f64 = (0..4).map(|c| m[k][c] * v[c]).sum::<f64>() / 4.0;
            assert!((ak - g.a[k]).abs() < 1e-14, "a{} {ak} {}", k + 1, g.a[k]);
        }
    }

    #[test]
    fn bearing_masses_match_section_3_1() {
        let g1 = geom(1);
        let m: Vec<f64> = g1.bearing_mass.clone();
        assert!(
            (m[0] - 137.0).abs() < 0.5 && (m[2] - 137.0).abs() < 0.5,
            "{m:?}"
        );
        assert!(
            (m[1] - 215.0).abs() < 0.5 && (m[3] - 215.0).abs() < 0.5,
            "{m:?}"
        );
        let g2 = geom(2);
        // The paper prints m_3 = 273 kg; its own m_1 = 137 kg gives 2 m_1 = 274.3 kg, which is
        // what Eq. (8) yields (b_3 = a_1 + a_3). The 273 is a rounding slip in the paper.
        assert!((g2.bearing_mass[2] - 2.0 * g1.bearing_mass[0]).abs() < 1e-12);
        assert!(
            (g2.bearing_mass[2] - 273.0).abs() < 1.5,
            "{:?}",
            g2.bearing_mass
        );
        assert!(
            (g2.bearing_mass[3] - 431.0).abs() < 1.0,
            "{:?}",
            g2.bearing_mass
        );
        for g in [geom(1), geom(2), geom(5)] {
            let sum: f64 = g.bearing_mass.iter().sum();
            assert!((sum - g.total_mass).abs() < 1e-9);
        }
    }

    #[test]
    fn interior_planks_carry_twice_the_load() {
        let g = geom(4);
        let n = g.bearings;
        assert_eq!(g.b[0], g.a[0]);
        assert_eq!(g.b[1], g.a[1]);
        assert_eq!(g.b[n - 2], g.a[2]);
        assert_eq!(g.b[n - 1], g.a[3]);
        for i in 2..n - 2 {
            let expect = if i % 2 == 0 {
                g.a[0] + g.a[2]
            } else {
                g.a[1] + g.a[3]
            };
            assert!((g.b[i] - expect).abs() < 1e-15);
        }
    }

    #[test]
    fn inertia_about_centroid() {
        assert!(
            (geom(1).inertia_o - 270.0).abs() < 1.0,
            "{}",
            geom(1).inertia_o
        );
        assert!(
            (geom(2).inertia_o - 655.6).abs() < 0.1,
            "{}",
            geom(2).inertia_o
        );
        for n in [1, 2, 4, 8] {
            assert!(geom(n).inertia_g() > 0.0);
        }
    }

    #[test]
    fn eccentricity_is_the_mass_centre() {
        let mut s = System::with_cabinets(3);
        s.ex_m = 0.05;
        s.ey_m = -0.3;
        let g = Geometry::new(&s).unwrap();
        for c in 0..2 {
            let me: f64 =
                g.xi.iter()
                    .zip(&g.bearing_mass)
                    .map(|(x, m)| m * x[c])
                    .sum();
            assert!((me / g.total_mass - g.e[c]).abs() < 1e-12);
        }
    }

    #[test]
    fn theta_o_reproduces_the_papers_values() {
        for (n, deg) in [(1, 18.1), (2, 17.5), (4, 8.97), (8, 4.51)] {
            let t = geom(n).theta_o.to_degrees();
            assert!((t - deg).abs() < 0.05, "N = {n}: {t}");
        }
    }

    #[test]
    fn bowl_centres_are_symmetric_about_o() {
        for n in [1, 2, 3, 8] {
            let g = geom(n);
            let sx: f64 = g.xi.iter().map(|x| x[0]).sum();
            let sy: f64 = g.xi.iter().map(|x| x[1]).sum();
            assert!(sx.abs() < 1e-12 && sy.abs() < 1e-12);
            assert_eq!(g.xi[1][1], 0.55);
            assert_eq!(g.xi[0][1], -0.55);
            assert!((g.xi[g.bearings - 1][0] - 0.5 * n as f64 * 0.57).abs() < 1e-12);
            let so: f64 = g.output_points.iter().map(|s| s[0]).sum();
            assert!(so.abs() < 1e-12);
        }
    }

    #[test]
    fn damping_follows_eq14_and_its_variants() {
        let g = geom(2);
        let law = crate::damping::DampingLaw::default();
        for i in 0..g.bearings {
            assert_eq!(g.damping[i], law.coefficient(g.bearing_mass[i]));
        }
        let mut s = System::with_cabinets(2);
        s.damping.scale = 2.0;
        let g2 = Geometry::new(&s).unwrap();
        assert!((g2.damping[3] - 2.0 * g.damping[3]).abs() < 1e-12);
        s.damping.model = DampingModel::None;
        assert!(Geometry::new(&s).unwrap().damping.iter().all(|c| *c == 0.0));
    }
}

//! The geometry and mass distribution derived from a [`System`]: bowl centres ξ_i, each
//! cabinet's weights a_1..a_4 (Eq. 6), bearing masses m_i (Eq. 8, summed over the cabinets
//! a bearing carries), damping c_i (Eq. 14), the total mass M, its eccentricity e, the
//! inertia I_O (Eq. 16), the cabinets' output points s_j and the permissible rotation θ_o
//! (Eq. 21, as docs/model.md reads it).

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
    /// m_j, each cabinet's mass (kg).
    pub cabinet_masses: Vec<f64>,
    /// e_j, each cabinet's centre of mass from the centroid of its planks (m).
    pub eccentricities: Vec<[f64; 2]>,
    /// l_x (m).
    pub plank_spacing: f64,
    /// l_y (m).
    pub bearing_spacing: f64,
    /// g (m/s²).
    pub gravity: f64,
    /// a_1..a_4 of Eq. (6) for each cabinet: weights of its corners (x−,y−), (x−,y+),
    /// (x+,y−), (x+,y+).
    pub a: Vec<[f64; 4]>,
    /// ξ_i, bowl centres in top-frame coordinates (m).
    pub xi: Vec<[f64; 2]>,
    /// m_i = Σ_j m_j a_{j,k} over the cabinet corners bearing i carries (kg); m b_i of
    /// Eq. (8) for uniform cabinets.
    pub bearing_mass: Vec<f64>,
    /// c_i (N·s/m).
    pub damping: Vec<f64>,
    /// M = Σ_j m_j (kg).
    pub total_mass: f64,
    /// e = Σ_i m_i ξ_i / M, the centre of mass about O in top-frame coordinates (m); the
    /// cabinets' common e for a uniform array.
    pub e: [f64; 2],
    /// I_O = Σ m_i |ξ_i|² (kg m²), Eq. (16).
    pub inertia_o: f64,
    /// S = M e, the first moment of the cabinets' masses about O (kg m), summed in mirror
    /// pairs ([`System::first_moment`]).
    pub first_moment: [f64; 2],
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
        let cabinets = sys.cabinet_list();
        let a: Vec<[f64; 4]> = cabinets.iter().map(|c| sys.corner_weights(c)).collect();
        let bearing_mass = sys.bearing_masses();
        let damping = sys.damping_coefficients(&bearing_mass);
        let total_mass = sys.total_mass_kg();
        let inertia_o = xi
            .iter()
            .zip(&bearing_mass)
            .map(|(x, mi)| mi * (x[0] * x[0] + x[1] * x[1]))
            .sum();
        let eccentricities: Vec<[f64; 2]> = cabinets.iter().map(|c| [c.ex_m, c.ey_m]).collect();
        let e = sys.centre_of_mass();
        let first_moment = sys.first_moment();
        let output_points = (0..n_cab)
            .map(|j| {
                let x = (j as f64 + 0.5 - 0.5 * n_cab as f64) * lx;
                match sys.output_point {
                    OutputPoint::Footprint => [x, 0.0],
                    OutputPoint::CentreOfMass => [x + eccentricities[j][0], eccentricities[j][1]],
                }
            })
            .collect();
        let bowl = sys.bowl.bowl();
        let theta_o = (2.0 * bowl.lip_radius / (0.5 * ly).max(0.5 * n_cab as f64 * lx)).atan();
        Ok(Self {
            cabinets: n_cab,
            bearings: n,
            cabinet_masses: cabinets.iter().map(|c| c.mass_kg).collect(),
            eccentricities,
            plank_spacing: lx,
            bearing_spacing: ly,
            gravity: sys.gravity_m_per_s2,
            a,
            xi,
            bearing_mass,
            damping,
            total_mass,
            e,
            inertia_o,
            first_moment,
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

    /// [M, S_x, S_y, I_O]: the platform's mass, first moment and inertia about O, the
    /// values of the symbols the compiled models' platform terms are written in.
    pub fn mass_moments(&self) -> [f64; 4] {
        let [sx, sy] = self.first_moment;
        [self.total_mass, sx, sy, self.inertia_o]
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
    use crate::system::Cabinet;

    fn geom(n: usize) -> Geometry {
        Geometry::new(&System::with_cabinets(n)).unwrap()
    }

    #[test]
    fn eq6_weights_for_paper_eccentricity() {
        let g = geom(1);
        // Section 3.1: a1 = a3 = 0.19, a2 = a4 = 0.31 for e_y = 122 mm, l_y = 1.10 m
        let ey = 0.122 / 1.10;
        let a = g.a[0];
        assert!((a[0] - (1.0 - 2.0 * ey) / 4.0).abs() < 1e-15);
        assert!((a[0] - 0.19).abs() < 0.005 && (a[2] - 0.19).abs() < 0.005);
        assert!((a[1] - 0.31).abs() < 0.005 && (a[3] - 0.31).abs() < 0.005);
        assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-15);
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
            assert!(
                (ak - g.a[0][k]).abs() < 1e-14,
                "a{} {ak} {}",
                k + 1,
                g.a[0][k]
            );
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
        let (m, a) = (g.cabinet_masses[0], g.a[0]);
        let b: Vec<f64> = g.bearing_mass.iter().map(|mi| mi / m).collect();
        assert_eq!(b[0], a[0]);
        assert_eq!(b[1], a[1]);
        assert_eq!(b[n - 2], a[2]);
        assert_eq!(b[n - 1], a[3]);
        for (i, bi) in b.iter().enumerate().take(n - 2).skip(2) {
            let expect = if i % 2 == 0 { a[0] + a[2] } else { a[1] + a[3] };
            assert!((bi - expect).abs() < 1e-15);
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

    /// Two unequal cabinets, one by one.
    fn unequal_pair() -> System {
        System::with_cabinet_list(vec![
            Cabinet {
                mass_kg: 1100.0,
                ex_m: 0.05,
                ey_m: -0.20,
            },
            Cabinet {
                mass_kg: 400.0,
                ex_m: -0.10,
                ey_m: 0.15,
            },
        ])
    }

    #[test]
    fn each_cabinet_loads_its_own_bearings() {
        let s = unequal_pair();
        let g = Geometry::new(&s).unwrap();
        assert_eq!(g.total_mass, 1500.0);
        let sum: f64 = g.bearing_mass.iter().sum();
        assert!((sum - 1500.0).abs() < 1e-12);
        // the first plank carries only cabinet 1, the last only cabinet 2, the middle both
        let a = [
            s.corner_weights(&s.per_cabinet[0]),
            s.corner_weights(&s.per_cabinet[1]),
        ];
        assert_eq!(g.bearing_mass[0], 1100.0 * a[0][0]);
        assert_eq!(g.bearing_mass[1], 1100.0 * a[0][1]);
        assert_eq!(g.bearing_mass[2], 1100.0 * a[0][2] + 400.0 * a[1][0]);
        assert_eq!(g.bearing_mass[5], 400.0 * a[1][3]);
        // each cabinet's weights keep its own centre of mass (Eq. 6)
        for (j, c) in s.per_cabinet.iter().enumerate() {
            let (mut mx, mut my) = (0.0, 0.0);
            for k in 0..4 {
                let x = g.xi[2 * j + k];
                mx += a[j][k] * x[0];
                my += a[j][k] * x[1];
            }
            let centre = (j as f64 + 0.5 - 1.0) * s.plank_spacing_m;
            assert!((mx - centre - c.ex_m).abs() < 1e-15 && (my - c.ey_m).abs() < 1e-15);
        }
        // e is the first moment of the bearing masses, I_O their second moment (Eq. 16)
        for c in 0..2 {
            let me: f64 = (g.xi.iter().zip(&g.bearing_mass))
                .map(|(x, m)| m * x[c])
                .sum();
            assert!((me / g.total_mass - g.e[c]).abs() < 1e-15, "{c}");
        }
        assert!(g.inertia_g() > 0.0);
        // damping by Eq. (14) follows each bearing's own mass
        let law = crate::damping::DampingLaw::default();
        for i in 0..g.bearings {
            assert_eq!(g.damping[i], law.coefficient(g.bearing_mass[i]));
        }
        assert_eq!(g.cabinet_masses, vec![1100.0, 400.0]);
        assert_eq!(g.eccentricities[1], [-0.10, 0.15]);
        // accelerations at each cabinet's own centre of mass
        let mut at_com = s.clone();
        at_com.output_point = OutputPoint::CentreOfMass;
        let points = Geometry::new(&at_com).unwrap().output_points;
        assert_eq!(points[0], [-0.285 + 0.05, -0.20]);
        assert_eq!(points[1], [0.285 - 0.10, 0.15]);
        assert_eq!(g.output_points[1], [0.285, 0.0]);
    }

    #[test]
    fn equal_cabinets_one_by_one_are_the_uniform_array() {
        for n in [1, 2, 5] {
            let mut uniform = System::with_cabinets(n);
            uniform.ex_m = 0.03;
            uniform.output_point = OutputPoint::CentreOfMass;
            let mut listed = System::with_cabinet_list(uniform.cabinet_list());
            listed.output_point = OutputPoint::CentreOfMass;
            let (u, l) = (
                Geometry::new(&uniform).unwrap(),
                Geometry::new(&listed).unwrap(),
            );
            assert_eq!(u.bearing_mass, l.bearing_mass);
            assert_eq!(u.damping, l.damping);
            assert_eq!(u.inertia_o, l.inertia_o);
            assert_eq!(u.output_points, l.output_points);
            for c in 0..2 {
                assert!(
                    (u.e[c] - l.e[c]).abs() < 1e-15,
                    "N = {n}: {:?} {:?}",
                    u.e,
                    l.e
                );
            }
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

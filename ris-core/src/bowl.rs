//! The bowl: its gradient η'(r) of Eq. (13), curvature η''(r), height η(r), and the lip.
//!
//! The profile is spherical near the centre, conical beyond
//! $r_1 = R\sin(\arctan s)$, and ends in a stiff lip beyond $r_o$:
//! $$\eta'(r) = \begin{cases} r/\sqrt{R^2-r^2}, & r \le r_1 \\ s, & r_1 < r \le r_o \\
//! s + s_o (r - r_o) & r > r_o \text{ (linear, the paper's Hooke lip)} \\
//! s + k_h (r - r_o)^{3/2} & r > r_o \text{ (Hertz-type lip, an option)} \end{cases}$$
//! The restoring force on a ball acts along $\hat{\mathbf r}$ with magnitude η'(r), so
//! the models use the vector $\eta'(r)\,\hat{\mathbf r} = k(\rho)\,\mathbf r$ with
//! $\rho = r^2$ and $k = \eta'(r)/r$. In the spherical region $k = (R^2-\rho)^{-1/2}$ is
//! smooth at the centre, so nothing divides by $r$ there.
//!
//! η' is continuous at $r_1$ (value s) and at $r_o$; η'' jumps at both (from
//! $R^2/(R^2-r_1^2)^{3/2}$ to 0 at $r_1$, and from 0 to $s_o$ at $r_o$ for the linear lip).

use crate::real::Real;
use serde::{Deserialize, Serialize};

/// The lip beyond $r_o$ that stands in for impact with the bowl's edge.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lip {
    /// The paper's linear (Hooke) lip: η' = s + s_o (r − r_o).
    Linear {
        /// s_o, the lip slope (dimensionless per metre of penetration: η'' = s_o).
        slope: f64,
    },
    /// A Hertz-type lip: η' = s + k_h (r − r_o)^{3/2}.
    Hertz {
        /// k_h in m^(-3/2).
        k: f64,
    },
}

/// Which part of the profile a ball is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// r ≤ R sin(atan s).
    Spherical,
    /// R sin(atan s) < r ≤ r_o.
    Conical,
    /// r > r_o: the impact region.
    Lip,
}

/// An axisymmetric bowl (all bowls of an array are identical).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bowl {
    /// R, radius of curvature of the spherical centre (m).
    pub radius: f64,
    /// s, slope of the conical section.
    pub slope: f64,
    /// r_o, radial distance to the lip (m).
    pub lip_radius: f64,
    /// The lip model beyond r_o.
    pub lip: Lip,
}

/// The partial derivatives of k(ρ) = η'(√ρ)/√ρ with respect to the bowl parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KParamDerivatives {
    /// ∂k/∂R.
    pub radius: f64,
    /// ∂k/∂s.
    pub slope: f64,
    /// ∂k/∂r_o.
    pub lip_radius: f64,
    /// ∂k/∂s_o (linear lip) or ∂k/∂k_h (Hertz lip).
    pub lip_stiffness: f64,
}

impl Bowl {
    /// The paper's bowl: R = 0.127 m, s = 0.095, r_o = 0.09 m, linear lip s_o = 100.
    pub const PAPER: Bowl = Bowl {
        radius: 0.127,
        slope: 0.095,
        lip_radius: 0.09,
        lip: Lip::Linear { slope: 100.0 },
    };

    /// r_1 = R sin(atan s), where the spherical centre meets the cone.
    pub fn sphere_radius(&self) -> f64 {
        self.radius * self.slope / (1.0 + self.slope * self.slope).sqrt()
    }

    /// The region of the profile at radius r.
    pub fn region(&self, r: f64) -> Region {
        if r <= self.sphere_radius() {
            Region::Spherical
        } else if r <= self.lip_radius {
            Region::Conical
        } else {
            Region::Lip
        }
    }

    /// The radii where η'' jumps: r_1 and r_o.
    pub fn kinks(&self) -> [f64; 2] {
        [self.sphere_radius(), self.lip_radius]
    }

    /// η'(r), Eq. (13).
    pub fn gradient(&self, r: f64) -> f64 {
        let r = r.abs();
        match self.region(r) {
            Region::Spherical => r / (self.radius * self.radius - r * r).sqrt(),
            Region::Conical => self.slope,
            Region::Lip => self.slope + self.lip_excess(r - self.lip_radius),
        }
    }

    /// η''(r) (one-sided from below at the kinks).
    pub fn curvature(&self, r: f64) -> f64 {
        let r = r.abs();
        match self.region(r) {
            Region::Spherical => {
                let c = self.radius * self.radius - r * r;
                self.radius * self.radius / (c * c.sqrt())
            }
            Region::Conical => 0.0,
            Region::Lip => match self.lip {
                Lip::Linear { slope } => slope,
                Lip::Hertz { k } => 1.5 * k * (r - self.lip_radius).sqrt(),
            },
        }
    }

    /// η(r) with η(0) = 0: the height of the profile, consistent with [`Bowl::gradient`].
    pub fn height(&self, r: f64) -> f64 {
        let r = r.abs();
        let r1 = self.sphere_radius();
        let rr = self.radius;
        let h1 = rr - (rr * rr - r1 * r1).sqrt();
        match self.region(r) {
            Region::Spherical => rr - (rr * rr - r * r).sqrt(),
            Region::Conical => h1 + self.slope * (r - r1),
            Region::Lip => {
                let d = r - self.lip_radius;
                let ho = h1 + self.slope * (self.lip_radius - r1);
                ho + self.slope * d
                    + match self.lip {
                        Lip::Linear { slope } => 0.5 * slope * d * d,
                        Lip::Hertz { k } => 0.4 * k * d * d * d.abs().sqrt(),
                    }
            }
        }
    }

    fn lip_excess(&self, d: f64) -> f64 {
        match self.lip {
            Lip::Linear { slope } => slope * d,
            Lip::Hertz { k } => k * d * d.sqrt(),
        }
    }

    /// k(ρ) = η'(r)/r with ρ = r², for any [`Real`] scalar: the restoring-force factor, so
    /// that η'(r) r̂ = k(ρ) r. Smooth at ρ = 0.
    #[inline]
    pub fn k<S: Real>(&self, rho: S) -> S {
        let r2 = self.radius * self.radius;
        let r1 = self.sphere_radius();
        let rv = rho.re();
        if rv <= r1 * r1 {
            S::cst(1.0) / (S::cst(r2) - rho).sqrt()
        } else {
            let r = rho.sqrt();
            if rv <= self.lip_radius * self.lip_radius {
                S::cst(self.slope) / r
            } else {
                let d = r - self.lip_radius;
                let excess = match self.lip {
                    Lip::Linear { slope } => d * slope,
                    Lip::Hertz { k } => d.powf(1.5) * k,
                };
                (excess + self.slope) / r
            }
        }
    }

    /// |[dk/dρ]| at the sphere-to-cone edge ρ = r_1²: the jump of k's derivative there,
    /// ½ / (R² − r_1²)^{3/2} on the sphere against −½ s / r_1³ on the cone.
    pub fn edge_dk_jump(&self) -> f64 {
        let r1 = self.sphere_radius();
        let c = self.radius * self.radius - r1 * r1;
        0.5 / (c * c.sqrt()) + 0.5 * self.slope / (r1 * r1 * r1)
    }

    /// |[dk/dρ]| at the lip ρ = r_o², where η'' jumps from 0 on the cone to s_o: s_o / (2 r_o²)
    /// for the linear lip; `None` for the Hertzian lip, whose curvature is continuous there
    /// but whose derivative is not bounded.
    pub fn lip_dk_jump(&self) -> Option<f64> {
        match self.lip {
            Lip::Linear { slope } => Some(0.5 * slope / (self.lip_radius * self.lip_radius)),
            Lip::Hertz { .. } => None,
        }
    }

    /// dk/dρ.
    pub fn dk_drho(&self, rho: f64) -> f64 {
        let r1 = self.sphere_radius();
        if rho <= r1 * r1 {
            let c = self.radius * self.radius - rho;
            0.5 / (c * c.sqrt())
        } else {
            let r = rho.sqrt();
            let r3 = rho * r;
            if r <= self.lip_radius {
                -0.5 * self.slope / r3
            } else {
                // k = η'/r, dk/dρ = (η'' r − η') / (2 r³)
                (self.curvature(r) * r - self.gradient(r)) / (2.0 * r3)
            }
        }
    }

    /// ∂k/∂(R, s, r_o, lip stiffness) at ρ, region by region (the region boundaries move
    /// with the parameters, but k is continuous across them, so these are the derivatives
    /// almost everywhere).
    pub fn dk_dparams(&self, rho: f64) -> KParamDerivatives {
        let r1 = self.sphere_radius();
        if rho <= r1 * r1 {
            let c = self.radius * self.radius - rho;
            KParamDerivatives {
                radius: -self.radius / (c * c.sqrt()),
                ..Default::default()
            }
        } else {
            let r = rho.sqrt();
            if r <= self.lip_radius {
                KParamDerivatives {
                    slope: 1.0 / r,
                    ..Default::default()
                }
            } else {
                let d = r - self.lip_radius;
                let (dro, dstiff) = match self.lip {
                    Lip::Linear { slope } => (-slope / r, d / r),
                    Lip::Hertz { k } => (-1.5 * k * d.sqrt() / r, d * d.sqrt() / r),
                };
                KParamDerivatives {
                    radius: 0.0,
                    slope: 1.0 / r,
                    lip_radius: dro,
                    lip_stiffness: dstiff,
                }
            }
        }
    }

    /// The vector η'(|v|) v̂ = k(|v|²) v.
    #[inline]
    pub fn gradient_vector<S: Real>(&self, v: [S; 2]) -> [S; 2] {
        let k = self.k(v[0] * v[0] + v[1] * v[1]);
        [k * v[0], k * v[1]]
    }

    /// ∂(k(|v|²) v)/∂v = k I + 2 k'(ρ) v vᵀ, as rows.
    pub fn gradient_vector_jacobian(&self, v: [f64; 2]) -> [[f64; 2]; 2] {
        let rho = v[0] * v[0] + v[1] * v[1];
        let k = self.k(rho);
        let kp = 2.0 * self.dk_drho(rho);
        [
            [k + kp * v[0] * v[0], kp * v[0] * v[1]],
            [kp * v[1] * v[0], k + kp * v[1] * v[1]],
        ]
    }
}

/// The bowl with its derived constants precomputed: the form generated code calls, with
/// the same values as [`Bowl`]'s methods (tested against them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BowlKernel {
    bowl: Bowl,
    r_sq: f64,
    r1_sq: f64,
    ro_sq: f64,
}

impl Bowl {
    /// The precomputed kernel of this bowl.
    pub fn kernel(&self) -> BowlKernel {
        let r1 = self.sphere_radius();
        BowlKernel {
            bowl: *self,
            r_sq: self.radius * self.radius,
            r1_sq: r1 * r1,
            ro_sq: self.lip_radius * self.lip_radius,
        }
    }
}

impl BowlKernel {
    /// The bowl it was made from.
    pub fn bowl(&self) -> &Bowl {
        &self.bowl
    }

    /// k(ρ) = η'(√ρ)/√ρ.
    #[inline(always)]
    pub fn k(&self, rho: f64) -> f64 {
        if rho <= self.r1_sq {
            1.0 / (self.r_sq - rho).sqrt()
        } else if rho <= self.ro_sq {
            self.bowl.slope / rho.sqrt()
        } else {
            let r = rho.sqrt();
            let d = r - self.bowl.lip_radius;
            let ex = match self.bowl.lip {
                Lip::Linear { slope } => slope * d,
                Lip::Hertz { k } => k * d * d.sqrt(),
            };
            (self.bowl.slope + ex) / r
        }
    }

    /// dk/dρ.
    #[inline(always)]
    pub fn dk_drho(&self, rho: f64) -> f64 {
        if rho <= self.r1_sq {
            let c = self.r_sq - rho;
            0.5 / (c * c.sqrt())
        } else if rho <= self.ro_sq {
            -0.5 * self.bowl.slope / (rho * rho.sqrt())
        } else {
            self.bowl.dk_drho(rho)
        }
    }

    /// (k(ρ), dk/dρ) together, sharing one square root.
    #[inline(always)]
    pub fn k_dk(&self, rho: f64) -> (f64, f64) {
        if rho <= self.r1_sq {
            let c = self.r_sq - rho;
            let k = 1.0 / c.sqrt();
            (k, 0.5 * k / c)
        } else if rho <= self.ro_sq {
            let k = self.bowl.slope / rho.sqrt();
            (k, -0.5 * k / rho)
        } else {
            (self.k(rho), self.bowl.dk_drho(rho))
        }
    }

    /// H(ρ) = η(√ρ).
    #[inline]
    pub fn height_of_rho(&self, rho: f64) -> f64 {
        self.bowl.height(rho.sqrt())
    }

    /// ∂k/∂R.
    #[inline]
    pub fn dk_dradius(&self, rho: f64) -> f64 {
        self.bowl.dk_dparams(rho).radius
    }

    /// ∂k/∂s.
    #[inline]
    pub fn dk_dslope(&self, rho: f64) -> f64 {
        self.bowl.dk_dparams(rho).slope
    }

    /// ∂k/∂r_o.
    #[inline]
    pub fn dk_dlip_radius(&self, rho: f64) -> f64 {
        self.bowl.dk_dparams(rho).lip_radius
    }

    /// ∂k/∂(s_o or k_h).
    #[inline]
    pub fn dk_dlip_stiffness(&self, rho: f64) -> f64 {
        self.bowl.dk_dparams(rho).lip_stiffness
    }
}

#[cfg(target_arch = "x86_64")]
impl BowlKernel {
    /// [`Self::k`] in the four lanes of an AVX register, for generated code evaluating
    /// several bearings at once: the same bits lane by lane, the region chosen by blends
    /// rather than branches (k = num/√arg with arg = R² − ρ, num = 1 on the sphere and
    /// arg = ρ, num = s + lip excess elsewhere).
    ///
    /// # Safety
    /// Safe to call from code compiled with AVX2 (`#[target_feature(enable = "avx2")]`, as
    /// the generated lane code is); elsewhere only once the CPU is known to have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn k_avx2(&self, rho: core::arch::x86_64::__m256d) -> core::arch::x86_64::__m256d {
        use core::arch::x86_64::*;
        let sphere = _mm256_cmp_pd::<_CMP_LE_OQ>(rho, _mm256_set1_pd(self.r1_sq));
        let arg = _mm256_blendv_pd(rho, _mm256_sub_pd(_mm256_set1_pd(self.r_sq), rho), sphere);
        let root = _mm256_sqrt_pd(arg);
        let beyond = _mm256_sub_pd(root, _mm256_set1_pd(self.bowl.lip_radius));
        let d = _mm256_max_pd(beyond, _mm256_setzero_pd());
        let excess = match self.bowl.lip {
            Lip::Linear { slope } => _mm256_mul_pd(_mm256_set1_pd(slope), d),
            Lip::Hertz { k } => {
                _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(k), d), _mm256_sqrt_pd(d))
            }
        };
        let cone = _mm256_add_pd(_mm256_set1_pd(self.bowl.slope), excess);
        let num = _mm256_blendv_pd(cone, _mm256_set1_pd(1.0), sphere);
        _mm256_div_pd(num, root)
    }

    /// (k(ρ), dk/dρ) in four lanes, sharing the square root: k as [`Self::k_avx2`] (the
    /// same bits as [`Self::k`]); dk/dρ = ½k/(R² − ρ) on the sphere and (η'' − k)/(2ρ)
    /// elsewhere (η'' = 0 on the cone), equal to [`Self::dk_drho`] to rounding.
    ///
    /// # Safety
    /// As [`Self::k_avx2`].
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn k_dk_avx2(
        &self,
        rho: core::arch::x86_64::__m256d,
    ) -> (core::arch::x86_64::__m256d, core::arch::x86_64::__m256d) {
        use core::arch::x86_64::*;
        let sphere = _mm256_cmp_pd::<_CMP_LE_OQ>(rho, _mm256_set1_pd(self.r1_sq));
        let arg = _mm256_blendv_pd(rho, _mm256_sub_pd(_mm256_set1_pd(self.r_sq), rho), sphere);
        let root = _mm256_sqrt_pd(arg);
        let beyond = _mm256_sub_pd(root, _mm256_set1_pd(self.bowl.lip_radius));
        let d = _mm256_max_pd(beyond, _mm256_setzero_pd());
        let (excess, curvature) = match self.bowl.lip {
            Lip::Linear { slope } => {
                let inside = _mm256_cmp_pd::<_CMP_GT_OQ>(beyond, _mm256_setzero_pd());
                let s = _mm256_set1_pd(slope);
                (_mm256_mul_pd(s, d), _mm256_and_pd(inside, s))
            }
            Lip::Hertz { k } => {
                let sd = _mm256_sqrt_pd(d);
                (
                    _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(k), d), sd),
                    _mm256_mul_pd(_mm256_set1_pd(1.5 * k), sd),
                )
            }
        };
        let cone = _mm256_add_pd(_mm256_set1_pd(self.bowl.slope), excess);
        let num = _mm256_blendv_pd(cone, _mm256_set1_pd(1.0), sphere);
        let kv = _mm256_div_pd(num, root);
        let half = _mm256_set1_pd(0.5);
        let off_sphere = _mm256_mul_pd(_mm256_sub_pd(curvature, kv), half);
        let dnum = _mm256_blendv_pd(off_sphere, _mm256_mul_pd(half, kv), sphere);
        // arg is R² − ρ on the sphere and ρ elsewhere: the denominator of both forms
        (kv, _mm256_div_pd(dnum, arg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::Dual;

    fn bowls() -> [Bowl; 2] {
        [
            Bowl::PAPER,
            Bowl {
                lip: Lip::Hertz { k: 1000.0 },
                ..Bowl::PAPER
            },
        ]
    }

    #[test]
    fn gradient_is_continuous_at_both_boundaries() {
        for b in bowls() {
            for r in b.kinks() {
                let lo = b.gradient(r * (1.0 - 1e-12));
                let hi = b.gradient(r * (1.0 + 1e-12));
                assert!((lo - b.slope).abs() < 1e-9, "{lo}");
                assert!((hi - b.slope).abs() < 1e-9, "{hi}");
            }
        }
    }

    #[test]
    fn curvature_jumps_at_the_kinks() {
        let b = Bowl::PAPER;
        let r1 = b.sphere_radius();
        let below = b.curvature(r1 * (1.0 - 1e-9));
        let expect = (1.0 + b.slope * b.slope).powf(1.5) / b.radius;
        assert!(
            (below - expect).abs() < 1e-5 * expect,
            "{below} vs {expect}"
        );
        assert_eq!(b.curvature(r1 * (1.0 + 1e-9)), 0.0);
        assert_eq!(b.curvature(b.lip_radius * (1.0 + 1e-9)), 100.0);
    }

    #[test]
    fn sphere_radius_matches_definition() {
        let b = Bowl::PAPER;
        let r1 = b.radius * (b.slope.atan()).sin();
        assert!((b.sphere_radius() - r1).abs() < 1e-15);
    }

    #[test]
    fn height_derivative_is_gradient_and_gradient_derivative_is_curvature() {
        for b in bowls() {
            for &r in &[
                1e-4, 0.005, 0.0119, 0.0121, 0.05, 0.0899, 0.0901, 0.095, 0.12,
            ] {
                let h = 1e-7;
                let dh = (b.height(r + h) - b.height(r - h)) / (2.0 * h);
                assert!(
                    (dh - b.gradient(r)).abs() < 1e-6,
                    "r={r}: {dh} vs {}",
                    b.gradient(r)
                );
                let r1 = b.sphere_radius();
                if (r - r1).abs() > 1e-5 && (r - b.lip_radius).abs() > 1e-5 {
                    let dg = (b.gradient(r + h) - b.gradient(r - h)) / (2.0 * h);
                    let c = b.curvature(r);
                    assert!((dg - c).abs() < 1e-5 * (1.0 + c), "r={r}: {dg} vs {c}");
                }
            }
        }
    }

    #[test]
    fn k_is_gradient_over_r_and_smooth_at_centre() {
        for b in bowls() {
            for &r in &[1e-3, 0.01, 0.03, 0.1] {
                let k: f64 = b.k(r * r);
                assert!((k * r - b.gradient(r)).abs() < 1e-12);
            }
            let k0: f64 = b.k(0.0);
            assert!((k0 - 1.0 / b.radius).abs() < 1e-12);
        }
    }

    #[test]
    fn k_derivatives_match_duals_and_differences() {
        for b in bowls() {
            for &r in &[0.0, 0.006, 0.03, 0.095, 0.13] {
                let rho = r * r;
                let dual = b.k(Dual::new(rho, 1.0)).d;
                assert!((dual - b.dk_drho(rho)).abs() < 1e-9 * (1.0 + dual.abs()));
                let dp = b.dk_dparams(rho);
                let h = 1e-7;
                let fd = |f: &dyn Fn(&mut Bowl, f64)| {
                    let (mut p, mut m) = (b, b);
                    f(&mut p, h);
                    f(&mut m, -h);
                    (p.k(rho) - m.k(rho)) / (2.0 * h)
                };
                let close = |a: f64, e: f64| (a - e).abs() < 1e-5 * (1.0 + e.abs());
                assert!(close(dp.radius, fd(&|b, h| b.radius += h)));
                if r > 0.02 {
                    assert!(close(dp.slope, fd(&|b, h| b.slope += h)));
                }
                assert!(close(dp.lip_radius, fd(&|b, h| b.lip_radius += h)));
                assert!(close(
                    dp.lip_stiffness,
                    fd(&|b, h| match &mut b.lip {
                        Lip::Linear { slope } => *slope += h,
                        Lip::Hertz { k } => *k += h,
                    })
                ));
            }
        }
    }

    #[test]
    fn vector_jacobian_matches_differences() {
        let b = Bowl::PAPER;
        for v in [[0.003, -0.002], [0.02, 0.01], [-0.08, 0.05], [0.0, 0.0]] {
            let j = b.gradient_vector_jacobian(v);
            for c in 0..2 {
                let h = 1e-8;
                let mut p = v;
                let mut m = v;
                p[c] += h;
                m[c] -= h;
                let gp = b.gradient_vector(p);
                let gm = b.gradient_vector(m);
                for r in 0..2 {
                    let fd = (gp[r] - gm[r]) / (2.0 * h);
                    assert!(
                        (fd - j[r][c]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "{v:?} {r}{c}"
                    );
                }
            }
        }
    }

    #[test]
    fn kernel_agrees_with_the_bowl() {
        for b in bowls() {
            let kern = b.kernel();
            for k in 0..2000 {
                let r = k as f64 * 1e-4;
                let rho = r * r;
                let exact: f64 = b.k(rho);
                assert!(
                    (kern.k(rho) - exact).abs() <= 1e-15 * exact.abs(),
                    "r = {r}"
                );
                assert!(
                    (kern.dk_drho(rho) - b.dk_drho(rho)).abs() <= 1e-12 * b.dk_drho(rho).abs(),
                    "r = {r}"
                );
                assert_eq!(kern.height_of_rho(rho), b.height(r));
            }
        }
    }

    #[test]
    fn regions() {
        let b = Bowl::PAPER;
        assert_eq!(b.region(0.0), Region::Spherical);
        assert_eq!(b.region(0.05), Region::Conical);
        assert_eq!(b.region(0.0901), Region::Lip);
    }

    /// The AVX2 kernel gives the scalar kernel's bits in every region, for both lip laws.
    #[cfg(target_arch = "x86_64")]
    #[test]
    #[allow(unsafe_code)]
    fn avx2_kernel_matches_the_scalar_kernel() {
        use core::arch::x86_64::*;
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        for lip in [Lip::Linear { slope: 100.0 }, Lip::Hertz { k: 3.0e4 }] {
            let bowl = Bowl { lip, ..Bowl::PAPER };
            let kern = bowl.kernel();
            let rho: Vec<f64> = (0..4000).map(|i| (i as f64 * 3.1e-5).powi(2)).collect();
            for quad in rho.chunks(4) {
                let mut out = [0.0f64; 4];
                // SAFETY: AVX2 checked above; `quad` and `out` hold four f64 each
                unsafe {
                    let v = _mm256_loadu_pd(quad.as_ptr());
                    _mm256_storeu_pd(out.as_mut_ptr(), kern.k_avx2(v));
                }
                let (mut k2, mut dk) = ([0.0f64; 4], [0.0f64; 4]);
                // SAFETY: as above
                unsafe {
                    let (a, b) = kern.k_dk_avx2(_mm256_loadu_pd(quad.as_ptr()));
                    _mm256_storeu_pd(k2.as_mut_ptr(), a);
                    _mm256_storeu_pd(dk.as_mut_ptr(), b);
                }
                for (l, (r, k)) in quad.iter().zip(out).enumerate() {
                    assert_eq!(k.to_bits(), kern.k(*r).to_bits(), "ρ = {r}, {lip:?}");
                    assert_eq!(k2[l].to_bits(), k.to_bits());
                    let want = kern.dk_drho(*r);
                    assert!(
                        (dk[l] - want).abs() <= 1e-14 * want.abs(),
                        "ρ = {r}: {} vs {want}",
                        dk[l]
                    );
                }
            }
        }
    }
}

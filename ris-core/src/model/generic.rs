//! The generic reference model, for any N chosen at run time: Eqs. (2), (11) and (12)
//! written out directly, with the 3×3 platform system solved numerically.
//!
//! Clear over clever: this is the model every faster implementation is checked against.
//! It is written once over [`Real`], so the same code gives ẋ (with `f64`) and the exact
//! state Jacobian (with [`Dual`] numbers, one column per pass).
//!
//! With $\mathbf w_i = \boldsymbol\xi_i + \mathbf r_i - \mathbf u$,
//! $\mathbf p_i = \mathbf u + (\mathbf R_\theta - \mathbf I)\boldsymbol\xi_i$ and
//! $\mathbf q_i = \mathbf p_i - \mathbf r_i$:
//! $$\dot{\mathbf r}_i = \tfrac12\{\dot{\mathbf u} + \dot\theta\,\mathbf D\mathbf w_i\}, \qquad
//! \mathbf f_i = c_i\dot{\mathbf r}_i + m g b_i\,[k(r_i^2)\,\mathbf r_i + k(q_i^2)\,\mathbf q_i],$$
//! $$\begin{bmatrix} M\mathbf I & M\mathbf D\mathbf R_\theta\mathbf e \\ M(\mathbf D\mathbf
//! R_\theta\mathbf e)^\top & I_O\end{bmatrix}\begin{Bmatrix}\ddot{\mathbf u}\\ \ddot\theta
//! \end{Bmatrix} = \begin{Bmatrix} M\dot\theta^2\mathbf R_\theta\mathbf e - M\ddot{\mathbf
//! u}_g - \tfrac12\sum_i \mathbf f_i \\ -M(\mathbf D\mathbf R_\theta\mathbf e)^\top\ddot{\mathbf
//! u}_g - \tfrac12\sum_i (\mathbf D\mathbf w_i)^\top\mathbf f_i\end{Bmatrix}.$$
//!
//! (The paper's footnote 2 writes R_θ ξ_i ≡ ξ_i + r_i − u − q_i; it is + q_i. The slip does
//! not reach Eq. (11), because the term it touches, q̂ᵀ D q, vanishes.)

use super::Model;
use crate::error::Result;
use crate::geometry::Geometry;
use crate::kinematics::{Rotation, upper_contact};
use crate::real::{Dual, Real};
use crate::state::BALLS;
use crate::system::System;
use nalgebra::DMatrix;

/// The reference model for any number of cabinets.
#[derive(Clone, Debug, PartialEq)]
pub struct GenericModel {
    geom: Geometry,
}

impl GenericModel {
    /// The model of a system (validated). Its balls must be massless, as in the paper:
    /// ball inertia exists only in models compiled with `ball_inertia = true`.
    pub fn new(sys: &System) -> Result<Self> {
        if sys.balls.mass_kg > 0.0 {
            return Err(crate::Error::invalid(
                "balls.mass_kg",
                format!(
                    "{} kg: the generic model treats the balls as massless (Eq. 11); give them mass with a model compiled by ris_model! with ball_inertia = true",
                    sys.balls.mass_kg
                ),
            ));
        }
        Ok(Self {
            geom: Geometry::new(sys)?,
        })
    }

    /// The model of an already derived geometry.
    pub fn from_geometry(geom: Geometry) -> Self {
        Self { geom }
    }

    /// ẋ for any scalar type: the model itself.
    pub fn eval<S: Real>(&self, x: &[S], ag: [f64; 2], dx: &mut [S]) {
        let g = &self.geom;
        let (ux, uy, th) = (x[0], x[1], x[2]);
        let (vx, vy, om) = (x[3], x[4], x[5]);
        let rot = Rotation::new(th.sin(), th.cos());
        // R e and R' e = D R e
        let re = rot.apply(g.e);
        let dre = [-re[1], re[0]];
        let mut f_sum = [S::cst(0.0), S::cst(0.0)];
        let mut moment = S::cst(0.0);
        for i in 0..g.bearings {
            let xi = g.xi[i];
            let r = [x[BALLS + 2 * i], x[BALLS + 2 * i + 1]];
            let w = [r[0] + xi[0] - ux, r[1] + xi[1] - uy];
            // Eq. (2)
            let rdot = [(vx - om * w[1]) * 0.5, (vy + om * w[0]) * 0.5];
            dx[BALLS + 2 * i] = rdot[0];
            dx[BALLS + 2 * i + 1] = rdot[1];
            // q = p − r, p = u + (R − I)ξ
            let q = upper_contact(rot.bearing_displacement([ux, uy], xi), r);
            let weight = g.bearing_mass[i] * g.gravity;
            // Eq. (12): f^L = m g b η'(r) r̂, f^U = m g b η'(q) q̂, in the smooth vector form
            let fl = g.bowl.gradient_vector(r);
            let fu = g.bowl.gradient_vector(q);
            let ci = g.damping[i];
            let f = [
                rdot[0] * ci + (fl[0] + fu[0]) * weight,
                rdot[1] * ci + (fl[1] + fu[1]) * weight,
            ];
            f_sum[0] += f[0];
            f_sum[1] += f[1];
            // (D w)ᵀ f
            moment += w[0] * f[1] - w[1] * f[0];
        }
        let m = g.total_mass;
        let b_u = [
            re[0] * (om * om * m) - f_sum[0] * 0.5 - ag[0] * m,
            re[1] * (om * om * m) - f_sum[1] * 0.5 - ag[1] * m,
        ];
        let b_t = -(dre[0] * ag[0] + dre[1] * ag[1]) * m - moment * 0.5;
        let [ax, ay, alpha] = solve_platform(m, dre, g.inertia_o, b_u, b_t);
        dx[0] = vx;
        dx[1] = vy;
        dx[2] = om;
        dx[3] = ax;
        dx[4] = ay;
        dx[5] = alpha;
    }

    /// ∂f/∂x by dual numbers, one column per pass (exact to rounding; allocates two
    /// work vectors per call: this is the reference, not the fast path).
    pub fn jacobian_dual(&self, x: &[f64], ag: [f64; 2], jac: &mut DMatrix<f64>) {
        let n = x.len();
        let mut xd: Vec<Dual> = x.iter().map(|v| Dual::new(*v, 0.0)).collect();
        let mut dxd = vec![Dual::default(); n];
        for j in 0..n {
            xd[j].d = 1.0;
            self.eval(&xd, ag, &mut dxd);
            xd[j].d = 0.0;
            for i in 0..n {
                jac[(i, j)] = dxd[i].d;
            }
        }
    }
}

/// Solves [[M I, M d], [M dᵀ, I_O]] [a; α] = [b_u; b_t] for the platform accelerations
/// by eliminating ü (the Schur complement of the M I block, I_O − M|d|² = I_G > 0).
#[inline]
pub(crate) fn solve_platform<S: Real>(
    m: f64,
    d: [S; 2],
    inertia_o: f64,
    b_u: [S; 2],
    b_t: S,
) -> [S; 3] {
    let schur = S::cst(inertia_o) - (d[0] * d[0] + d[1] * d[1]) * m;
    let alpha = (b_t - (d[0] * b_u[0] + d[1] * b_u[1])) / schur;
    [b_u[0] / m - d[0] * alpha, b_u[1] / m - d[1] * alpha, alpha]
}

impl Model for GenericModel {
    fn name(&self) -> &'static str {
        "generic"
    }
    fn geometry(&self) -> &Geometry {
        &self.geom
    }
    fn rhs(&self, x: &[f64], ag: [f64; 2], dx: &mut [f64]) {
        self.eval(x, ag, dx);
    }
    fn jacobian(&self, x: &[f64], ag: [f64; 2], jac: &mut DMatrix<f64>) -> bool {
        self.jacobian_dual(x, ag, jac);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    fn random_state(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
                let mag = match i {
                    2 => 0.05,
                    5 => 0.3,
                    3 | 4 => 0.5,
                    _ => 0.05,
                };
                u * mag * scale
            })
            .collect()
    }

    #[test]
    fn platform_solve_matches_a_dense_3x3_solve() {
        let sys = System::with_cabinets(3);
        let model = GenericModel::new(&sys).unwrap();
        let g = model.geometry();
        for seed in 0..20 {
            let x = random_state(g.n_states(), seed, 1.0);
            let mut dx = vec![0.0; x.len()];
            let ag = [0.7, -1.3];
            model.rhs(&x, ag, &mut dx);
            // rebuild the right-hand side of Eq. (11) independently and solve it densely
            let (c, s) = (x[2].cos(), x[2].sin());
            let re = [c * g.e[0] - s * g.e[1], s * g.e[0] + c * g.e[1]];
            let d = [-re[1], re[0]];
            let m = g.total_mass;
            let mass = Matrix3::new(
                m,
                0.0,
                m * d[0],
                0.0,
                m,
                m * d[1],
                m * d[0],
                m * d[1],
                g.inertia_o,
            );
            let acc = Vector3::new(dx[3], dx[4], dx[5]);
            let lhs = mass * acc;
            let mut forcing = Vector3::new(
                m * x[5] * x[5] * re[0] - m * ag[0],
                m * x[5] * x[5] * re[1] - m * ag[1],
                -m * (d[0] * ag[0] + d[1] * ag[1]),
            );
            for i in 0..g.bearings {
                let xi = g.xi[i];
                let r = [x[6 + 2 * i], x[7 + 2 * i]];
                let w = [xi[0] + r[0] - x[0], xi[1] + r[1] - x[1]];
                let rd = [dx[6 + 2 * i], dx[7 + 2 * i]];
                let p = [
                    x[0] + c * xi[0] - s * xi[1] - xi[0],
                    x[1] + s * xi[0] + c * xi[1] - xi[1],
                ];
                let q = [p[0] - r[0], p[1] - r[1]];
                let w_i = g.bearing_mass[i] * g.gravity;
                let (rn, qn) = (r[0].hypot(r[1]), q[0].hypot(q[1]));
                let fl = [
                    w_i * g.bowl.gradient(rn) * r[0] / rn,
                    w_i * g.bowl.gradient(rn) * r[1] / rn,
                ];
                let fu = [
                    w_i * g.bowl.gradient(qn) * q[0] / qn,
                    w_i * g.bowl.gradient(qn) * q[1] / qn,
                ];
                let f = [
                    g.damping[i] * rd[0] + fl[0] + fu[0],
                    g.damping[i] * rd[1] + fl[1] + fu[1],
                ];
                forcing[0] -= 0.5 * f[0];
                forcing[1] -= 0.5 * f[1];
                // (ξ + r − u)ᵀ Dᵀ f
                forcing[2] -= 0.5 * (w[0] * f[1] - w[1] * f[0]);
            }
            let sol = mass.lu().solve(&forcing).unwrap();
            for k in 0..3 {
                assert!(
                    (lhs[k] - forcing[k]).abs() < 1e-9 * (1.0 + forcing[k].abs()),
                    "seed {seed} row {k}"
                );
                assert!((sol[k] - acc[k]).abs() < 1e-10 * (1.0 + acc[k].abs()));
            }
        }
    }

    #[test]
    fn dual_jacobian_matches_central_differences() {
        for n in [1, 2, 4] {
            let model = GenericModel::new(&System::with_cabinets(n)).unwrap();
            let dim = model.n_states();
            for seed in 0..5 {
                let x = random_state(dim, seed, 1.5);
                let ag = [1.0, 0.5];
                let mut jac = DMatrix::zeros(dim, dim);
                model.jacobian(&x, ag, &mut jac);
                let mut fp = vec![0.0; dim];
                let mut fm = vec![0.0; dim];
                for j in 0..dim {
                    let h = 1e-6;
                    let mut xp = x.clone();
                    let mut xm = x.clone();
                    xp[j] += h;
                    xm[j] -= h;
                    model.rhs(&xp, ag, &mut fp);
                    model.rhs(&xm, ag, &mut fm);
                    for i in 0..dim {
                        let fd = (fp[i] - fm[i]) / (2.0 * h);
                        let scale = 1.0 + jac[(i, j)].abs();
                        assert!(
                            (fd - jac[(i, j)]).abs() < 1e-5 * scale,
                            "N={n} ({i},{j}) {fd} vs {}",
                            jac[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn at_rest_in_the_centre_stays_at_rest() {
        let model = GenericModel::new(&System::with_cabinets(2)).unwrap();
        let x = vec![0.0; model.n_states()];
        let mut dx = vec![1.0; x.len()];
        model.rhs(&x, [0.0, 0.0], &mut dx);
        assert!(dx.iter().all(|v| *v == 0.0), "{dx:?}");
    }

    #[test]
    fn ground_acceleration_drives_relative_motion() {
        // At rest, ü = −ü_g and θ̈ = 0 when e = 0 (the platform is left behind).
        let mut sys = System::with_cabinets(2);
        sys.ey_m = 0.0;
        let model = GenericModel::new(&sys).unwrap();
        let x = vec![0.0; model.n_states()];
        let mut dx = vec![0.0; x.len()];
        model.rhs(&x, [2.0, -1.0], &mut dx);
        assert!((dx[3] + 2.0).abs() < 1e-14 && (dx[4] - 1.0).abs() < 1e-14 && dx[5].abs() < 1e-14);
    }
}

//! The array's kinematics (Section 2): the rotation R_θ of the platform, and for bearing i
//! with plan position ξ_i the displacement across it, p_i = u + (R_θ − I) ξ_i, and the
//! ball's position relative to its upper bowl, q_i = p_i − r_i.
//!
//! Every implementation written by hand (the generic model, the responses, the kink
//! functions) computes them here, in one order of operations, over `f64` or dual numbers.

use crate::geometry::Geometry;
use crate::real::Real;
use crate::state::{BALLS, THETA, UX, UY};

/// The platform's rotation R_θ, held as (sin θ, cos θ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation<S> {
    /// sin θ.
    pub sin: S,
    /// cos θ.
    pub cos: S,
}

impl Rotation<f64> {
    /// R_θ of the state `x`.
    #[inline]
    pub fn of_state(x: &[f64]) -> Self {
        let (sin, cos) = x[THETA].sin_cos();
        Self { sin, cos }
    }
}

impl<S: Real> Rotation<S> {
    /// R_θ from sin θ and cos θ.
    #[inline]
    pub fn new(sin: S, cos: S) -> Self {
        Self { sin, cos }
    }

    /// R_θ v.
    #[inline]
    pub fn apply(&self, v: [f64; 2]) -> [S; 2] {
        [
            self.cos * v[0] - self.sin * v[1],
            self.sin * v[0] + self.cos * v[1],
        ]
    }

    /// p = u + (R_θ − I) ξ: the displacement across the bearing at ξ.
    #[inline]
    pub fn bearing_displacement(&self, u: [S; 2], xi: [f64; 2]) -> [S; 2] {
        [
            u[0] + (self.cos - 1.0) * xi[0] - self.sin * xi[1],
            u[1] + self.sin * xi[0] + (self.cos - 1.0) * xi[1],
        ]
    }
}

/// q = p − r: the ball's position relative to the upper bowl's centre.
#[inline]
pub fn upper_contact<S: Real>(p: [S; 2], r: [S; 2]) -> [S; 2] {
    [p[0] - r[0], p[1] - r[1]]
}

/// p_i of the state `x` for the bearing at `xi`, given R_θ.
#[inline]
pub fn bearing_displacement(x: &[f64], rot: &Rotation<f64>, xi: [f64; 2]) -> [f64; 2] {
    rot.bearing_displacement([x[UX], x[UY]], xi)
}

/// r_i and q_i of bearing `i` (at `xi`) of the state `x`, given R_θ.
#[inline]
pub fn ball_and_contact(
    x: &[f64],
    rot: &Rotation<f64>,
    i: usize,
    xi: [f64; 2],
) -> ([f64; 2], [f64; 2]) {
    let r = [x[BALLS + 2 * i], x[BALLS + 2 * i + 1]];
    (r, upper_contact(bearing_displacement(x, rot, xi), r))
}

/// |r_i| and |q_i| of bearing i: the ball's distance from the lower and upper bowl centres.
pub fn ball_radii(g: &Geometry, x: &[f64], i: usize) -> (f64, f64) {
    let (r, q) = ball_and_contact(x, &Rotation::of_state(x), i, g.xi[i]);
    (r[0].hypot(r[1]), q[0].hypot(q[1]))
}

/// p_i = u + (R_θ − I) ξ_i, the displacement across bearing i.
#[inline]
pub fn bearing_displacement_vector(g: &Geometry, x: &[f64], i: usize) -> [f64; 2] {
    bearing_displacement(x, &Rotation::of_state(x), g.xi[i])
}

/// The largest |p_i| and its bearing (0-based). p_i is affine in ξ_i, so the maximum of
/// its norm over the bearings lies at a corner of the array: only those four are checked.
#[inline]
pub fn max_bearing_displacement(g: &Geometry, x: &[f64]) -> (f64, usize) {
    let (d2, i) = max_bearing_displacement_sq(g, x);
    (d2.sqrt(), i)
}

/// [`max_bearing_displacement`] squared (no square root).
#[inline]
pub fn max_bearing_displacement_sq(g: &Geometry, x: &[f64]) -> (f64, usize) {
    max_bearing_displacement_sq_at(g, x, &Rotation::of_state(x))
}

/// [`max_bearing_displacement_sq`] given (sin θ, cos θ).
#[inline]
pub(crate) fn max_bearing_displacement_sq_at(
    g: &Geometry,
    x: &[f64],
    rot: &Rotation<f64>,
) -> (f64, usize) {
    let mut best = (f64::NEG_INFINITY, 0);
    for &i in &g.corners {
        let p = bearing_displacement(x, rot, g.xi[i]);
        let d2 = p[0] * p[0] + p[1] * p[1];
        if d2 > best.0 {
            best = (d2, i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotation_about_the_origin_moves_a_corner_bearing_along_its_tangent() {
        let theta = 1e-3_f64;
        let rot = Rotation::new(theta.sin(), theta.cos());
        let xi = [0.6, -0.3];
        let p = rot.bearing_displacement([0.0, 0.0], xi);
        // (R − I) ξ = θ D ξ + O(θ²), D ξ = (−ξ_y, ξ_x): the bearing moves along its tangent
        assert!((p[0] - theta * 0.3).abs() < theta * theta * 0.7);
        assert!((p[1] - theta * 0.6).abs() < theta * theta * 0.7);
        assert!(
            (p[0] - theta * 0.3).abs() > 0.0,
            "the second-order term is there"
        );
        let r = rot.apply(xi);
        assert!(((r[0] - xi[0]) - p[0]).abs() < 1e-15);
        assert_eq!(upper_contact([1.0, 2.0], [0.25, 0.5]), [0.75, 1.5]);
    }
}

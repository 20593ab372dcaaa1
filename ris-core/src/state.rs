//! The state of an array (Eq. 15): `x = [u_x, u_y, θ, u̇_x, u̇_y, θ̇, r_1x, r_1y, …, r_nx, r_ny]`,
//! the platform's displacement, rotation and their rates, then each ball's position in its
//! lower bowl, bearings numbered plank by plank.

/// Index of u_x in the state.
pub const UX: usize = 0;
/// Index of u_y.
pub const UY: usize = 1;
/// Index of θ.
pub const THETA: usize = 2;
/// Index of u̇_x.
pub const VX: usize = 3;
/// Index of u̇_y.
pub const VY: usize = 4;
/// Index of θ̇.
pub const OMEGA: usize = 5;
/// Index of r_1x; ball i (0-based) occupies `BALLS + 2i` and `BALLS + 2i + 1`.
pub const BALLS: usize = 6;

/// The length of the state of an array with `bearings` bearings: 6 + 2n.
pub const fn n_states(bearings: usize) -> usize {
    BALLS + 2 * bearings
}

/// Index of ball `i`'s x coordinate (its y coordinate follows it).
#[inline]
pub const fn ball(i: usize) -> usize {
    BALLS + 2 * i
}

/// A read-only view of a state slice, naming its parts.
#[derive(Clone, Copy, Debug)]
pub struct State<'a> {
    x: &'a [f64],
}

impl<'a> State<'a> {
    /// A view of `x`; `None` unless it is the state of an array (6 + 2n entries, n ≥ 1).
    pub fn new(x: &'a [f64]) -> Option<Self> {
        (x.len() >= n_states(1) && x.len().is_multiple_of(2)).then_some(Self { x })
    }

    /// The slice viewed.
    pub fn as_slice(&self) -> &'a [f64] {
        self.x
    }

    /// The number of bearings n.
    pub fn bearings(&self) -> usize {
        (self.x.len() - BALLS) / 2
    }

    /// The platform's displacement u (m).
    pub fn u(&self) -> [f64; 2] {
        [self.x[UX], self.x[UY]]
    }

    /// The platform's rotation θ (rad).
    pub fn theta(&self) -> f64 {
        self.x[THETA]
    }

    /// The platform's velocity u̇ (m/s).
    pub fn velocity(&self) -> [f64; 2] {
        [self.x[VX], self.x[VY]]
    }

    /// The platform's angular velocity θ̇ (rad/s).
    pub fn omega(&self) -> f64 {
        self.x[OMEGA]
    }

    /// Ball `i`'s position r_i in its lower bowl (m), 0-based.
    pub fn ball(&self, i: usize) -> [f64; 2] {
        [self.x[ball(i)], self.x[ball(i) + 1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_names_the_layout_of_eq_15() {
        let x: Vec<f64> = (0..n_states(4)).map(|k| k as f64).collect();
        let s = State::new(&x).unwrap();
        assert_eq!(s.bearings(), 4);
        assert_eq!((s.u(), s.theta()), ([0.0, 1.0], 2.0));
        assert_eq!((s.velocity(), s.omega()), ([3.0, 4.0], 5.0));
        assert_eq!(s.ball(0), [6.0, 7.0]);
        assert_eq!(s.ball(3), [12.0, 13.0]);
        assert!(State::new(&x[..7]).is_none() && State::new(&x[..6]).is_none());
    }
}

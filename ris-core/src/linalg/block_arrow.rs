//! The block-arrow solver: a 6 × 6 head (the platform states) coupled to 2 × 2 diagonal
//! blocks (one per ball), eliminated through the Schur complement
//! S = A − Σ_i B_i D_i⁻¹ C_i, so that factor and solve cost O(n).
//!
//! ```text
//! [ A   B_1 B_2 … ]   A: 6 × 6, B_i: 6 × 2
//! [ C_1 D_1       ]   C_i: 2 × 6, D_i: 2 × 2
//! [ C_2     D_2   ]   (ball i couples only to the platform and to itself)
//! [ ⋮          ⋱  ]
//! ```

use super::LinearSolver;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, Matrix6, Vector6};

const H: usize = 6;

/// The block-arrow solver for states of length 6 + 2k.
pub struct BlockArrow<T: nalgebra::ComplexField<RealField = f64>> {
    n: usize,
    /// D_i⁻¹ as [a, b, c, d] (row-major)
    dinv: Vec<[T; 4]>,
    /// B_i, 6 × 2, column-major
    b: Vec<[T; 12]>,
    /// W_i = D_i⁻¹ C_i, 2 × 6, row-major
    w: Vec<[T; 12]>,
    schur: Option<nalgebra::LU<T, nalgebra::Const<6>, nalgebra::Const<6>>>,
}

impl<T: nalgebra::ComplexField<RealField = f64> + Copy> BlockArrow<T> {
    /// A solver for n = 6 + 2k states (an error for any other n).
    pub fn new(n: usize) -> Result<Self> {
        if n < H || !(n - H).is_multiple_of(2) {
            return Err(Error::invalid(
                "solver",
                format!("block-arrow needs 6 + 2k states, got {n}"),
            ));
        }
        let k = (n - H) / 2;
        let z = T::zero();
        Ok(Self {
            n,
            dinv: vec![[z; 4]; k],
            b: vec![[z; 12]; k],
            w: vec![[z; 12]; k],
            schur: None,
        })
    }

    /// Whether `a` has the block-arrow pattern (ball blocks not coupled to each other).
    pub fn fits(a: &DMatrix<T>) -> bool {
        let n = a.nrows();
        let z = T::zero();
        (H..n).all(|r| (H..n).all(|c| (r - H) / 2 == (c - H) / 2 || a[(r, c)] == z))
    }
}

impl<T: nalgebra::ComplexField<RealField = f64> + Copy> LinearSolver<T> for BlockArrow<T> {
    fn factor(&mut self, a: &DMatrix<T>) -> bool {
        if a.nrows() != self.n || a.ncols() != self.n {
            return false;
        }
        debug_assert!(Self::fits(a), "matrix is not block-arrow shaped");
        let mut s = Matrix6::<T>::from_fn(|r, c| a[(r, c)]);
        for i in 0..self.dinv.len() {
            let o = H + 2 * i;
            let (d00, d01, d10, d11) = (a[(o, o)], a[(o, o + 1)], a[(o + 1, o)], a[(o + 1, o + 1)]);
            let det = d00 * d11 - d01 * d10;
            if det.modulus() == 0.0 {
                return false;
            }
            let inv = T::one() / det;
            let di = [d11 * inv, -d01 * inv, -d10 * inv, d00 * inv];
            self.dinv[i] = di;
            let bi = &mut self.b[i];
            for r in 0..H {
                bi[r] = a[(r, o)];
                bi[H + r] = a[(r, o + 1)];
            }
            // W_i = D_i⁻¹ C_i
            let wi = &mut self.w[i];
            for c in 0..H {
                let (c0, c1) = (a[(o, c)], a[(o + 1, c)]);
                wi[c] = di[0] * c0 + di[1] * c1;
                wi[H + c] = di[2] * c0 + di[3] * c1;
            }
            // S −= B_i W_i
            for r in 0..H {
                let (b0, b1) = (bi[r], bi[H + r]);
                for c in 0..H {
                    s[(r, c)] -= b0 * wi[c] + b1 * wi[H + c];
                }
            }
        }
        let lu = s.lu();
        let ok = lu.is_invertible();
        self.schur = Some(lu);
        ok
    }

    fn solve(&mut self, x: &mut [T]) {
        // nothing factored yet: the identity
        let Some(lu) = self.schur.as_ref() else {
            return;
        };
        let mut head = Vector6::<T>::from_fn(|r, _| x[r]);
        for i in 0..self.dinv.len() {
            let o = H + 2 * i;
            let di = &self.dinv[i];
            let y0 = di[0] * x[o] + di[1] * x[o + 1];
            let y1 = di[2] * x[o] + di[3] * x[o + 1];
            x[o] = y0;
            x[o + 1] = y1;
            let bi = &self.b[i];
            for r in 0..H {
                head[r] -= bi[r] * y0 + bi[H + r] * y1;
            }
        }
        lu.solve_mut(&mut head);
        for r in 0..H {
            x[r] = head[r];
        }
        for i in 0..self.dinv.len() {
            let o = H + 2 * i;
            let wi = &self.w[i];
            let (mut a0, mut a1) = (T::zero(), T::zero());
            for c in 0..H {
                a0 += wi[c] * head[c];
                a1 += wi[H + c] * head[c];
            }
            x[o] -= a0;
            x[o + 1] -= a1;
        }
    }

    fn name(&self) -> &'static str {
        "block-arrow"
    }
}

//! Dense LU solvers: nalgebra (small systems) and faer (large ones).

use super::{C64, LinearSolver};
use faer::linalg::solvers::Solve;
use nalgebra::{DMatrix, DVector};

/// nalgebra's LU with partial pivoting.
pub struct DenseLu<T: nalgebra::ComplexField> {
    lu: Option<nalgebra::LU<T, nalgebra::Dyn, nalgebra::Dyn>>,
    buf: DVector<T>,
}

impl<T: nalgebra::ComplexField> DenseLu<T> {
    /// An empty solver.
    pub fn new() -> Self {
        Self {
            lu: None,
            buf: DVector::zeros(0),
        }
    }
}

impl<T: nalgebra::ComplexField> Default for DenseLu<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: nalgebra::ComplexField + Copy> LinearSolver<T> for DenseLu<T> {
    fn factor(&mut self, a: &DMatrix<T>) -> bool {
        if !a.is_square() {
            self.lu = None;
            return false;
        }
        let lu = a.clone().lu();
        let ok = lu.is_invertible();
        self.lu = Some(lu);
        self.buf = DVector::zeros(a.nrows());
        ok
    }
    fn solve(&mut self, b: &mut [T]) {
        // nothing factored yet: the identity
        let Some(lu) = self.lu.as_ref() else {
            return;
        };
        self.buf.as_mut_slice().copy_from_slice(b);
        lu.solve_mut(&mut self.buf);
        b.copy_from_slice(self.buf.as_slice());
    }
    fn name(&self) -> &'static str {
        "nalgebra-lu"
    }
}

/// faer's LU with partial pivoting (faer does not report singularity, so the pivots are
/// checked here).
pub struct FaerLu<T: faer::traits::ComplexField> {
    lu: Option<faer::linalg::solvers::PartialPivLu<T>>,
    col: faer::Col<T>,
}

impl<T: faer::traits::ComplexField> FaerLu<T> {
    /// An empty solver.
    pub fn new() -> Self {
        Self {
            lu: None,
            col: faer::Col::zeros(0),
        }
    }
}

impl<T: faer::traits::ComplexField> Default for FaerLu<T> {
    fn default() -> Self {
        Self::new()
    }
}

macro_rules! faer_solver {
    ($t:ty, $abs:expr) => {
        impl LinearSolver<$t> for FaerLu<$t> {
            fn factor(&mut self, a: &DMatrix<$t>) -> bool {
                if !a.is_square() {
                    self.lu = None;
                    return false;
                }
                let n = a.nrows();
                let m = faer::Mat::<$t>::from_fn(n, n, |i, j| a[(i, j)]);
                let lu = m.partial_piv_lu();
                let u = lu.U();
                let scale = (0..n).map(|i| $abs(u[(i, i)])).fold(0.0f64, f64::max);
                let ok = (0..n).all(|i| $abs(u[(i, i)]) > 1e-14 * scale) && scale.is_finite();
                self.lu = Some(lu);
                self.col = faer::Col::zeros(n);
                ok
            }
            fn solve(&mut self, b: &mut [$t]) {
                // nothing factored yet: the identity
                let Some(lu) = self.lu.as_ref() else {
                    return;
                };
                for (i, v) in b.iter().enumerate() {
                    self.col[i] = *v;
                }
                lu.solve_in_place(self.col.as_mat_mut());
                for (i, v) in b.iter_mut().enumerate() {
                    *v = self.col[i];
                }
            }
            fn name(&self) -> &'static str {
                "faer-lu"
            }
        }
    };
}

faer_solver!(f64, |x: f64| x.abs());
faer_solver!(C64, |x: C64| x.norm());

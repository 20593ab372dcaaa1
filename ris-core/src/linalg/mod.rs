//! Linear algebra: the 3×3 platform solve of the models, and the linear-solver trait the
//! implicit integrators factor their Newton matrices with.
//!
//! Three solvers sit behind [`LinearSolver`], so that one is a swap for another:
//! [`DenseLu`] (nalgebra, partial pivoting: small systems), [`FaerLu`] (faer: large
//! systems), and [`BlockArrow`], which exploits the RIS Jacobian's structure — each ball's
//! two states couple only to themselves and to the six platform states — through the Schur
//! complement of the ball blocks, so that a factorisation costs O(n) rather than O(n³).
//!
//! Which one an integrator uses follows from the problem's declared
//! [`JacobianStructure`] and the `solver` setting ([`resolve`]): block-arrow only for a
//! problem that declares the RIS structure, dense LU for any other.

mod block_arrow;
mod dense;

pub use block_arrow::BlockArrow;
pub use dense::{DenseLu, FaerLu};

use crate::error::{Error, Result};
use nalgebra::DMatrix;

/// The complex scalar of the RADAU5 complex Newton system.
pub type C64 = nalgebra::Complex<f64>;

/// A factor-once, solve-many linear solver for n × n systems with scalar `T` (f64 or
/// [`C64`]).
pub trait LinearSolver<T>: Send {
    /// Factors `a`; returns false if it is singular (to working precision), not square, or
    /// not of the size the solver was made for (block-arrow).
    fn factor(&mut self, a: &DMatrix<T>) -> bool;
    /// Overwrites `b` with a⁻¹ b, using the last factorisation (before the first one, or
    /// after a non-square matrix, the solver stands for the identity and leaves `b` as it
    /// is). `b` must have the factored matrix's size (slice copies panic otherwise).
    fn solve(&mut self, b: &mut [T]);
    /// A short name for reports.
    fn name(&self) -> &'static str;
}

/// The structure of a Jacobian ∂f/∂y, as a problem declares it (the integrators' problem
/// trait has `jacobian_structure`): the implicit integrators choose
/// their linear solver from it and never from the state's size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum JacobianStructure {
    /// No structure assumed: any entry may be nonzero (the default).
    #[default]
    Dense,
    /// A block arrow: the first `head` states couple to every state, and the rest form
    /// consecutive diagonal blocks of `block` states, each coupled only to itself and to the
    /// head (the RIS models: a 6-state platform head and one 2-state block per ball).
    BlockArrow {
        /// States in the head (coupled to everything).
        head: usize,
        /// States per diagonal block.
        block: usize,
    },
}

impl JacobianStructure {
    /// The RIS models' structure: the six platform states, then 2 × 2 blocks (one per ball).
    pub const RIS: Self = JacobianStructure::BlockArrow { head: 6, block: 2 };

    /// Checks that the structure can describe an n × n Jacobian.
    pub fn validate(&self, n: usize) -> Result<()> {
        match *self {
            JacobianStructure::Dense => Ok(()),
            JacobianStructure::BlockArrow { head, block } => {
                if block == 0 || n < head || !(n - head).is_multiple_of(block) {
                    Err(Error::invalid(
                        "Jacobian structure",
                        format!(
                            "a block arrow with a head of {head} and blocks of {block} does not \
                             fit {n} states"
                        ),
                    ))
                } else {
                    Ok(())
                }
            }
        }
    }
}

/// Which linear solver an implicit integrator uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SolverKind {
    /// Chosen from the problem's declared Jacobian structure: block-arrow for the RIS
    /// structure (6-state head, 2-state blocks, at least one block), nalgebra dense LU
    /// otherwise.
    #[default]
    Auto,
    /// nalgebra dense LU.
    Dense,
    /// faer dense LU.
    Faer,
    /// The block-arrow Schur-complement solver (the problem must declare
    /// [`JacobianStructure::RIS`]).
    BlockArrow,
}

/// The concrete solver (never [`SolverKind::Auto`]) for an n × n Newton matrix of a
/// problem declaring `structure`; asking for block-arrow on any other structure is an
/// error naming the `solver` setting.
pub fn resolve(kind: SolverKind, structure: JacobianStructure, n: usize) -> Result<SolverKind> {
    structure.validate(n)?;
    let ris = structure == JacobianStructure::RIS;
    match kind {
        SolverKind::Auto if ris && n >= 8 => Ok(SolverKind::BlockArrow),
        SolverKind::Auto => Ok(SolverKind::Dense),
        SolverKind::BlockArrow if ris => Ok(SolverKind::BlockArrow),
        SolverKind::BlockArrow => Err(Error::invalid(
            "solver",
            format!(
                "block-arrow needs a problem that declares the RIS Jacobian structure \
                 (a 6-state head and 2-state blocks); this problem declares {structure:?}: \
                 choose auto, dense or faer"
            ),
        )),
        SolverKind::Dense | SolverKind::Faer => Ok(kind),
    }
}

/// The scalars the solvers work in: f64 and [`C64`].
pub trait Scalar: nalgebra::ComplexField<RealField = f64> + Copy + 'static {
    /// A boxed solver of a concrete kind (as [`resolve`] returns) for n × n systems.
    fn solver(kind: SolverKind, n: usize) -> Result<Box<dyn LinearSolver<Self>>>;
}

macro_rules! scalar {
    ($t:ty) => {
        impl Scalar for $t {
            fn solver(kind: SolverKind, n: usize) -> Result<Box<dyn LinearSolver<Self>>> {
                Ok(match kind {
                    SolverKind::BlockArrow => Box::new(BlockArrow::<$t>::new(n)?),
                    SolverKind::Faer => Box::new(FaerLu::<$t>::new()),
                    SolverKind::Dense | SolverKind::Auto => Box::new(DenseLu::<$t>::new()),
                })
            }
        }
    };
}
scalar!(f64);
scalar!(C64);

/// A boxed solver for scalar `T`, chosen by [`resolve`] from the setting `kind` and the
/// problem's declared `structure`.
pub fn make_solver<T: Scalar>(
    kind: SolverKind,
    structure: JacobianStructure,
    n: usize,
) -> Result<Box<dyn LinearSolver<T>>> {
    T::solver(resolve(kind, structure, n)?, n)
}

/// An LDLᵀ factorisation of a symmetric positive definite 3×3 matrix: the platform mass
/// matrix of Eq. (11), factored once per right-hand side and reused for Jacobian columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spd3 {
    l10: f64,
    l20: f64,
    l21: f64,
    inv_d: [f64; 3],
}

impl Spd3 {
    /// Factors `a` (only the lower triangle is read).
    #[inline(always)]
    pub fn factor(a: [[f64; 3]; 3]) -> Self {
        let d0 = a[0][0];
        let i0 = 1.0 / d0;
        let l10 = a[1][0] * i0;
        let l20 = a[2][0] * i0;
        let d1 = a[1][1] - l10 * a[1][0];
        let i1 = 1.0 / d1;
        let l21 = (a[2][1] - l20 * a[1][0]) * i1;
        let d2 = a[2][2] - l20 * a[2][0] - l21 * l21 * d1;
        Self {
            l10,
            l20,
            l21,
            inv_d: [i0, i1, 1.0 / d2],
        }
    }

    /// Solves A x = b.
    #[inline(always)]
    pub fn solve(&self, b: [f64; 3]) -> [f64; 3] {
        let y1 = b[1] - self.l10 * b[0];
        let y2 = b[2] - self.l20 * b[0] - self.l21 * y1;
        let z = [b[0] * self.inv_d[0], y1 * self.inv_d[1], y2 * self.inv_d[2]];
        let x2 = z[2];
        let x1 = z[1] - self.l21 * x2;
        let x0 = z[0] - self.l10 * x1 - self.l20 * x2;
        [x0, x1, x2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_spd_systems() {
        let a = [[705.0, 0.0, -86.0], [0.0, 705.0, 3.1], [-86.0, 3.1, 270.5]];
        let b = [1.0, -2.0, 3.0];
        let x = Spd3::factor(a).solve(b);
        for r in 0..3 {
            let ax: f64 = (0..3).map(|c| a[r][c] * x[c]).sum();
            assert!((ax - b[r]).abs() < 1e-12, "{ax} {}", b[r]);
        }
    }
}

#[cfg(test)]
mod solver_tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A block-arrow matrix like σI − J of an RIS model with k balls.
    fn arrow(k: usize, seed: u64) -> DMatrix<f64> {
        let n = 6 + 2 * k;
        let mut s = seed;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        DMatrix::from_fn(n, n, |i, j| {
            let ball = |x: usize| if x < 6 { None } else { Some((x - 6) / 2) };
            match (ball(i), ball(j)) {
                (Some(a), Some(b)) if a != b => 0.0,
                _ => r() + if i == j { 8.0 } else { 0.0 },
            }
        })
    }

    fn check<T>(solver: &mut dyn LinearSolver<T>, a: &DMatrix<T>, b: &[T]) -> f64
    where
        T: nalgebra::ComplexField<RealField = f64> + Copy,
    {
        assert!(solver.factor(a));
        let mut x = b.to_vec();
        solver.solve(&mut x);
        let n = b.len();
        (0..n)
            .map(|r| {
                let mut ax = T::zero();
                for c in 0..n {
                    ax += a[(r, c)] * x[c];
                }
                (ax - b[r]).modulus()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn every_solver_solves_real_and_complex_arrow_systems() {
        for k in [2, 6, 18] {
            let a = arrow(k, k as u64);
            let n = a.nrows();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            for kind in [SolverKind::Dense, SolverKind::Faer, SolverKind::BlockArrow] {
                let mut s = make_solver::<f64>(kind, JacobianStructure::RIS, n).unwrap();
                let res = check(s.as_mut(), &a, &b);
                assert!(res < 1e-12, "{} k={k}: residual {res}", s.name());
            }
            let ac = a.map(|v| C64::new(v, 0.3 * v.sin()) + C64::new(0.0, 1.5));
            let ac = DMatrix::from_fn(n, n, |i, j| {
                if a[(i, j)] == 0.0 {
                    C64::new(0.0, 0.0)
                } else {
                    ac[(i, j)]
                }
            });
            let bc: Vec<C64> = b.iter().map(|v| C64::new(*v, -v)).collect();
            for kind in [SolverKind::Dense, SolverKind::Faer, SolverKind::BlockArrow] {
                let mut s = make_solver::<C64>(kind, JacobianStructure::RIS, n).unwrap();
                let res = check(s.as_mut(), &ac, &bc);
                assert!(res < 1e-12, "{} k={k} complex: residual {res}", s.name());
            }
        }
    }

    #[test]
    fn singular_matrices_are_reported() {
        let a = DMatrix::<f64>::zeros(8, 8);
        for kind in [SolverKind::Dense, SolverKind::Faer, SolverKind::BlockArrow] {
            let mut s = make_solver::<f64>(kind, JacobianStructure::RIS, 8).unwrap();
            assert!(!s.factor(&a), "{kind:?}");
        }
    }

    #[test]
    fn the_solver_follows_the_declared_structure() {
        use JacobianStructure::{BlockArrow as Arrow, Dense};
        let ris = JacobianStructure::RIS;
        assert_eq!(
            resolve(SolverKind::Auto, ris, 10).unwrap(),
            SolverKind::BlockArrow
        );
        assert_eq!(
            resolve(SolverKind::Auto, ris, 6).unwrap(),
            SolverKind::Dense
        );
        // a state shaped like an RIS model is not enough: the structure is declared
        for n in [8, 10, 12] {
            assert_eq!(
                resolve(SolverKind::Auto, Dense, n).unwrap(),
                SolverKind::Dense
            );
        }
        let other = Arrow { head: 4, block: 2 };
        assert_eq!(
            resolve(SolverKind::Auto, other, 10).unwrap(),
            SolverKind::Dense
        );
        assert_eq!(
            resolve(SolverKind::Faer, Dense, 10).unwrap(),
            SolverKind::Faer
        );
        for s in [Dense, other] {
            let e = resolve(SolverKind::BlockArrow, s, 10)
                .unwrap_err()
                .to_string();
            assert!(e.contains("invalid solver"), "{e}");
        }
        let e = resolve(SolverKind::Auto, ris, 9).unwrap_err().to_string();
        assert!(e.contains("Jacobian structure"), "{e}");
        assert!(BlockArrow::<f64>::new(7).is_err());
    }

    #[test]
    fn an_unfactored_solver_is_the_identity() {
        for kind in [SolverKind::Dense, SolverKind::Faer, SolverKind::BlockArrow] {
            let mut s = make_solver::<f64>(kind, JacobianStructure::RIS, 8).unwrap();
            let mut b: Vec<f64> = (0..8).map(|i| i as f64).collect();
            s.solve(&mut b);
            assert_eq!(b, (0..8).map(|i| i as f64).collect::<Vec<_>>(), "{kind:?}");
            assert!(!s.factor(&DMatrix::<f64>::identity(8, 7)), "{kind:?}");
        }
    }
}

//! Enclosures of one step's interpolant: a polynomial component of the dense output in
//! Bernstein form over the step. By the convex-hull property its smallest and largest
//! coefficients bound it over the whole step, so an observer can tell without sampling
//! that nothing in a step exceeds a value.
//!
//! On s ∈ [0, 1] (s = (t − t₀)/h), p(s) = Σᵢ bᵢ C(n, i) sⁱ (1 − s)ⁿ⁻ⁱ lies between
//! minᵢ bᵢ and maxᵢ bᵢ; its derivative in t has the coefficients n (bᵢ₊₁ − bᵢ)/h of
//! degree n − 1.

/// The largest degree held (Dormand–Prince's continuous extension is quartic).
pub const MAX_DEGREE: usize = 4;

/// A polynomial over one step in Bernstein form, with a slack that covers the rounding of
/// both its coefficients and of the interpolant's own floating-point evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bernstein {
    coeffs: [f64; MAX_DEGREE + 1],
    degree: usize,
    slack: f64,
    span: [f64; 2],
}

impl Bernstein {
    /// The polynomial of `coeffs[..=degree]` over the times `span`; `scale` is the size of
    /// the terms its evaluation sums (the slack is a small multiple of it).
    #[inline]
    pub fn new(coeffs: [f64; MAX_DEGREE + 1], degree: usize, scale: f64, span: [f64; 2]) -> Self {
        assert!(degree <= MAX_DEGREE, "degree {degree} above {MAX_DEGREE}");
        Self {
            coeffs,
            degree,
            slack: 1e-12 * scale.abs(),
            span,
        }
    }

    /// The times [t₀, t₁] the polynomial is defined over (s = 0 and s = 1).
    #[inline]
    pub fn span(&self) -> [f64; 2] {
        self.span
    }

    /// The degree.
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// The coefficients b₀..bₙ.
    #[inline]
    pub fn coeffs(&self) -> &[f64] {
        &self.coeffs[..=self.degree]
    }

    /// [lo, hi] enclosing every value of the polynomial over the step.
    #[inline]
    pub fn range(&self) -> [f64; 2] {
        // over the whole array, the unused coefficients masked: the loop unrolls
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, c) in self.coeffs.iter().enumerate() {
            if i <= self.degree {
                (lo, hi) = (lo.min(*c), hi.max(*c));
            }
        }
        [lo - self.slack, hi + self.slack]
    }

    /// The largest |value| over the step.
    #[inline]
    pub fn max_abs(&self) -> f64 {
        let [lo, hi] = self.range();
        lo.abs().max(hi.abs())
    }

    /// The derivative in t (degree n − 1; that of a constant is zero).
    #[inline]
    pub fn derivative(&self) -> Self {
        let n = self.degree;
        let mut coeffs = [0.0; MAX_DEGREE + 1];
        if n == 0 {
            return Self::new(coeffs, 0, 0.0, self.span);
        }
        let f = n as f64 / (self.span[1] - self.span[0]);
        for i in 0..MAX_DEGREE {
            if i < n {
                coeffs[i] = f * (self.coeffs[i + 1] - self.coeffs[i]);
            }
        }
        let mut d = Self::new(coeffs, n - 1, 0.0, self.span);
        d.slack = 2.0 * f * self.slack + 1e-12 * f * self.scale_of_coeffs();
        d
    }

    /// The polynomial plus the straight line from `a0` at the span's start to `a1` at its
    /// end (elevated to this degree: coefficient i gains a0 + (i/n)(a1 − a0)).
    #[inline]
    pub fn plus_linear(&self, a0: f64, a1: f64) -> Self {
        let n = self.degree.max(1);
        let mut out = *self;
        if self.degree == 0 {
            // a constant in degree 1
            out.coeffs[1] = out.coeffs[0];
        }
        out.degree = n;
        for (i, c) in out.coeffs.iter_mut().enumerate() {
            if i <= n {
                *c += a0 + FRACTIONS[n][i] * (a1 - a0);
            }
        }
        out.slack += 1e-12 * (a0.abs() + a1.abs());
        out
    }

    /// The value at s ∈ [0, 1] (de Casteljau).
    pub fn eval(&self, s: f64) -> f64 {
        let mut b = self.coeffs;
        for r in 1..=self.degree {
            for i in 0..=self.degree - r {
                b[i] = (1.0 - s) * b[i] + s * b[i + 1];
            }
        }
        b[0]
    }

    #[inline]
    fn scale_of_coeffs(&self) -> f64 {
        let mut sum = 0.0;
        for (i, c) in self.coeffs.iter().enumerate() {
            if i <= self.degree {
                sum += c.abs();
            }
        }
        sum
    }
}

/// i/n for every degree n ≤ [`MAX_DEGREE`] (row 0 unused): the weights that elevate a
/// straight line to degree n, without a division per coefficient.
const FRACTIONS: [[f64; MAX_DEGREE + 1]; MAX_DEGREE + 1] = {
    let mut f = [[0.0; MAX_DEGREE + 1]; MAX_DEGREE + 1];
    let mut n = 1;
    while n <= MAX_DEGREE {
        let mut i = 0;
        while i <= n {
            f[n][i] = i as f64 / n as f64;
            i += 1;
        }
        n += 1;
    }
    f
};

#[cfg(test)]
mod tests {
    use super::*;

    /// p(s) = 1 − 3s + 2s³ as power coefficients, converted by hand to Bernstein form of
    /// degree 3: b = (1, 0, −1, 0).
    fn cubic() -> Bernstein {
        Bernstein::new([1.0, 0.0, -1.0, 0.0, 0.0], 3, 1.0, [2.0, 2.25])
    }

    #[test]
    fn evaluates_the_polynomial_and_encloses_it() {
        let p = cubic();
        let [lo, hi] = p.range();
        for k in 0..=1000 {
            let s = k as f64 / 1000.0;
            let v = 1.0 - 3.0 * s + 2.0 * s * s * s;
            assert!((p.eval(s) - v).abs() < 1e-14, "{s}");
            assert!(lo <= v && v <= hi);
        }
        // the true minimum is 1 − 3/√2 + 2/(2√2) = 1 − √2 ≈ −0.414, the enclosure −1
        assert!(lo <= 1.0 - 2f64.sqrt());
    }

    #[test]
    fn the_derivative_over_a_step_of_length_h() {
        let h = 0.25;
        let d = cubic().derivative();
        assert_eq!(d.degree(), 2);
        for k in 0..=100 {
            let s = k as f64 / 100.0;
            // d/dt = (1/h) d/ds (1 − 3s + 2s³) = (−3 + 6s²)/h
            let v = (-3.0 + 6.0 * s * s) / h;
            assert!((d.eval(s) - v).abs() < 1e-12, "{s}: {} {v}", d.eval(s));
            let [lo, hi] = d.range();
            assert!(lo <= v && v <= hi);
        }
    }

    #[test]
    fn adding_a_line_elevates_a_constant() {
        let c = Bernstein::new([2.0, 0.0, 0.0, 0.0, 0.0], 0, 2.0, [0.0, 1.0]);
        let p = c.plus_linear(1.0, -3.0);
        assert_eq!(p.degree(), 1);
        assert_eq!(p.coeffs(), &[3.0, -1.0]);
        let q = cubic().plus_linear(0.5, 1.5);
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            let want = cubic().eval(s) + 0.5 + s;
            assert!((q.eval(s) - want).abs() < 1e-14);
        }
        assert!(q.max_abs() >= q.eval(0.0).abs());
    }
}

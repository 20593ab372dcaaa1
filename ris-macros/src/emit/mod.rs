//! Code from planned expressions: the scalar backend ([`scalar`], every bearing unrolled,
//! plain `f64`) and the lane backend ([`lanes`], the bearing template four bearings at a
//! time in AVX2 lanes), and the pieces both write: literals, the bowl kernel's method
//! names, and the solution of the platform's 3×3 system A p̈ = b and of its derivatives.

pub mod lanes;
pub mod scalar;

use crate::expr::Prim;
use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

pub use crate::plan::UPPER;

/// The position of A_kl (either triangle) in [`UPPER`].
pub fn upper(k: usize, l: usize) -> usize {
    UPPER
        .iter()
        .position(|e| *e == (k.min(l), k.max(l)))
        .expect("upper triangle")
}

/// A finite constant as an `f64` literal (negative ones parenthesised).
pub fn lit(v: f64) -> TokenStream {
    assert!(v.is_finite(), "non-finite constant in generated code");
    let l = Literal::f64_suffixed(v.abs());
    if v < 0.0 { quote!((-#l)) } else { quote!(#l) }
}

/// A call the generated code makes on the model's `BowlKernel` (`kern`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// One primitive of one ρ.
    Prim(Prim),
    /// k(ρ) and dk/dρ together, sharing the square root.
    KDk,
    /// k of four ρ in AVX2 lanes.
    KLanes,
    /// k and dk/dρ of four ρ in AVX2 lanes.
    KDkLanes,
}

impl Kernel {
    /// The `BowlKernel` method: the one place the generated code's kernel calls are named.
    pub fn method(self) -> Ident {
        let name = match self {
            Kernel::Prim(Prim::Height) => "height_of_rho",
            Kernel::Prim(Prim::K) => "k",
            Kernel::Prim(Prim::DkDrho) => "dk_drho",
            Kernel::Prim(Prim::DkDradius) => "dk_dradius",
            Kernel::Prim(Prim::DkDslope) => "dk_dslope",
            Kernel::Prim(Prim::DkDlipRadius) => "dk_dlip_radius",
            Kernel::Prim(Prim::DkDlipStiffness) => "dk_dlip_stiffness",
            Kernel::KDk => "k_dk",
            Kernel::KLanes => "k_avx2",
            Kernel::KDkLanes => "k_dk_avx2",
        };
        format_ident!("{name}")
    }
}

/// Factors A (its upper triangle, then b: the nine `entries`) into `lu` and solves for
/// `acc` = p̈.
pub fn factor_and_solve(entries: &[TokenStream]) -> TokenStream {
    let [m00, m01, m02, m11, m12, m22, f0, f1, f2] = entries else {
        panic!("A p̈ = b has nine entries")
    };
    quote! {
        let lu = ::ris_core::__private::Spd3::factor([[#m00, #m01, #m02], [#m01, #m11, #m12], [#m02, #m12, #m22]]);
        let acc = lu.solve([#f0, #f1, #f2]);
    }
}

/// The start of a column-major state Jacobian `js` of `ns` states (a literal, or a
/// variable in the any-N code): zero, but for ∂ẋ_k/∂x_{k+3} = 1 (the platform's positions
/// are rates of its velocities).
pub fn jacobian_start(ns: &TokenStream) -> TokenStream {
    quote! {
        js.fill(0.0);
        js[3 * #ns] = 1.0;
        js[1 + 4 * #ns] = 1.0;
        js[2 + 5 * #ns] = 1.0;
    }
}

/// ẋ's platform rows from the state and the solved accelerations `acc`.
pub fn platform_rows() -> TokenStream {
    quote! {
        dx[0] = x[3];
        dx[1] = x[4];
        dx[2] = x[5];
        dx[3] = acc[0];
        dx[4] = acc[1];
        dx[5] = acc[2];
    }
}

/// Where a column of a column-major array starts.
#[derive(Clone, Copy, Debug)]
pub enum Offset {
    /// At a fixed index.
    Fixed(usize),
    /// At column `k` of an array of `ns` rows, `ns` a variable (the any-N code).
    Column(usize),
}

impl Offset {
    /// The index of row `r` of the column.
    fn row(self, r: usize) -> TokenStream {
        match self {
            Offset::Fixed(at) => {
                let i = at + r;
                quote!(#i)
            }
            Offset::Column(k) => quote!(#r + #k * ns),
        }
    }
}

/// One column of the platform rows of a Jacobian: solves A c = ∂b/∂ξ − (∂A/∂ξ) p̈ and
/// stores c in rows 3..6 of the column-major array `out` from `offset`, given the entries
/// of ∂b/∂ξ (`db(k)`, k = 0..3) and of ∂A/∂ξ's upper triangle (`da(e)`, e indexing
/// [`UPPER`]) as code, `None` where zero.
pub fn solve_column(
    db: impl Fn(usize) -> Option<TokenStream>,
    da: impl Fn(usize) -> Option<TokenStream>,
    out: &Ident,
    offset: Offset,
) -> TokenStream {
    let rows: Vec<TokenStream> = (0..3)
        .map(|k| {
            let mut terms: Vec<TokenStream> = db(k).into_iter().collect();
            for l in 0..3 {
                if let Some(a) = da(upper(k, l)) {
                    terms.push(quote!(-((#a) * acc[#l])));
                }
            }
            if terms.is_empty() {
                quote!(0.0f64)
            } else {
                quote!(#(#terms)+*)
            }
        })
        .collect();
    let (r0, r1, r2) = (&rows[0], &rows[1], &rows[2]);
    let (i3, i4, i5) = (offset.row(3), offset.row(4), offset.row(5));
    quote! {
        let c = lu.solve([#r0, #r1, #r2]);
        #out[#i3] = c[0];
        #out[#i4] = c[1];
        #out[#i5] = c[2];
    }
}

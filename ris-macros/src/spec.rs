//! The macro's input: `[attributes] [vis] struct Name; cabinets = N | any;
//! [ball_inertia = bool;]`.

use syn::parse::{Parse, ParseStream};
use syn::{Attribute, Ident, LitBool, LitInt, Token, Visibility};

/// The largest N the macro accepts (the generated code grows with N; beyond this an array
/// of cabinets is better modelled as an isolated floor).
pub const MAX_CABINETS: usize = 64;

/// The N a model is generated for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cabinets {
    /// One N, every bearing's code unrolled.
    Fixed(usize),
    /// Any N up to [`MAX_CABINETS`], chosen when the model is built: the bearing template
    /// in a loop over groups of four bearings.
    Any,
}

/// A parsed invocation.
#[derive(Clone)]
pub struct Spec {
    /// Attributes (doc comments) for the generated type.
    pub attrs: Vec<Attribute>,
    /// Its visibility.
    pub vis: Visibility,
    /// Its name.
    pub name: Ident,
    /// N.
    pub cabinets: Cabinets,
    /// Whether the balls have mass and rotational inertia.
    pub ball_inertia: bool,
}

impl Parse for Spec {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        let _: Token![struct] = input.parse()?;
        let name: Ident = input.parse()?;
        let _: Token![;] = input.parse()?;
        let mut cabinets: Option<(Cabinets, proc_macro2::Span)> = None;
        let mut ball_inertia: Option<bool> = None;
        while !input.is_empty() {
            let key: Ident = input.parse()?;
            let _: Token![=] = input.parse()?;
            match key.to_string().as_str() {
                "cabinets" => {
                    if cabinets.is_some() {
                        return Err(syn::Error::new(key.span(), "`cabinets` is given twice"));
                    }
                    cabinets = Some(parse_cabinets(input)?);
                }
                "ball_inertia" => {
                    let lit: LitBool = input.parse()?;
                    if ball_inertia.is_some() {
                        return Err(syn::Error::new(key.span(), "`ball_inertia` is given twice"));
                    }
                    ball_inertia = Some(lit.value);
                }
                other => {
                    return Err(syn::Error::new(
                        key.span(),
                        format!(
                            "unknown key `{other}`: expected `cabinets = N;` (or `any`) or `ball_inertia = true|false;`"
                        ),
                    ));
                }
            }
            let _: Token![;] = input.parse()?;
        }
        let Some((cabinets, span)) = cabinets else {
            return Err(syn::Error::new(
                name.span(),
                format!("missing `cabinets = N;` after `struct {name};`"),
            ));
        };
        let ball_inertia = ball_inertia.unwrap_or(false);
        if cabinets == Cabinets::Any && ball_inertia {
            return Err(syn::Error::new(
                span,
                "`cabinets = any` generates massless balls only: give `cabinets = N` for a model with ball inertia",
            ));
        }
        Ok(Spec {
            attrs,
            vis,
            name,
            cabinets,
            ball_inertia,
        })
    }
}

/// `N` (1 to [`MAX_CABINETS`]) or `any`, and where it was written.
fn parse_cabinets(input: ParseStream) -> syn::Result<(Cabinets, proc_macro2::Span)> {
    if input.peek(Ident) {
        let word: Ident = input.parse()?;
        if word == "any" {
            return Ok((Cabinets::Any, word.span()));
        }
        return Err(syn::Error::new(
            word.span(),
            format!("expected an integer or `any`, found `{word}`"),
        ));
    }
    let lit: LitInt = input
        .parse()
        .map_err(|e| syn::Error::new(e.span(), "expected an integer or `any`"))?;
    let n: usize = lit.base10_parse()?;
    if n == 0 {
        return Err(syn::Error::new(
            lit.span(),
            "an array needs at least one cabinet: cabinets must be >= 1",
        ));
    }
    if n > MAX_CABINETS {
        return Err(syn::Error::new(
            lit.span(),
            format!(
                "cabinets = {n} is more than {MAX_CABINETS}, the most this macro generates code for"
            ),
        ));
    }
    Ok((Cabinets::Fixed(n), lit.span()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> syn::Result<Spec> {
        syn::parse_str(s)
    }

    #[test]
    fn accepts_the_documented_forms() {
        let s = parse("/// doc\npub struct A4; cabinets = 4;").unwrap();
        assert_eq!(
            (s.name.to_string(), s.cabinets, s.ball_inertia),
            ("A4".to_string(), Cabinets::Fixed(4), false)
        );
        assert_eq!(s.attrs.len(), 1);
        let s = parse("struct B; ball_inertia = true; cabinets = 2;").unwrap();
        assert!(s.ball_inertia && s.cabinets == Cabinets::Fixed(2));
        let s = parse("pub struct C; cabinets = any;").unwrap();
        assert!(!s.ball_inertia && s.cabinets == Cabinets::Any);
    }

    #[test]
    fn rejects_bad_input_with_a_reason() {
        let msg = |s: &str| parse(s).err().unwrap().to_string();
        assert!(msg("struct A; cabinets = 0;").contains("at least one cabinet"));
        assert!(msg("struct A; cabinets = 2; colour = 3;").contains("unknown key `colour`"));
        assert!(msg("struct A;").contains("missing `cabinets = N;`"));
        assert!(msg("struct A; cabinets = 2; cabinets = 3;").contains("given twice"));
        assert!(msg("struct A; cabinets = 1000;").contains("more than"));
        assert!(msg("struct A; cabinets = two;").contains("expected an integer or `any`"));
        assert!(msg("struct A; cabinets = 2.5;").contains("expected an integer or `any`"));
        assert!(msg("struct A; cabinets = any; ball_inertia = true;").contains("massless balls"));
    }
}

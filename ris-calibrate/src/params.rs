//! The parameters a fit can vary, their bounds and defaults, how they set a [`System`], and
//! how they map onto the model's parameter Jacobian (R, s, r_o, lip stiffness, c_1..c_n).

use crate::error::{Error, Result};
use crate::record::Channel;
use ris_core::damping::DampingModel;
use ris_core::system::LipKind;
use ris_core::{Geometry, System};
use serde::Serialize;
use std::collections::BTreeMap;

/// What a parameter is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Kind {
    /// The cone slope s.
    Slope,
    /// The spherical centre's radius R (m).
    Radius,
    /// The lip radius r_o (m).
    LipRadius,
    /// The linear lip's slope s_o (η'' beyond r_o).
    LipSlope,
    /// The Hertz lip's stiffness k_h (m^-1.5).
    HertzStiffness,
    /// One factor on every damping coefficient.
    DampingScale,
    /// A coefficient of Eq. (14): 0 = quadratic, 1 = linear, 2 = slope, 3 = intercept.
    DampingLaw(usize),
    /// The damping coefficient of one plank's two bearings (plank index, 0-based), N·s/m.
    DampingPlank(usize),
}

/// A fitted parameter: name, kind, bounds and typical size (for scaling the steps).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Param {
    /// Its name in reports (`slope`, `damping_law.linear`, `damping_plank.2`, ...).
    pub name: String,
    /// What it is.
    pub kind: Kind,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

const LAW: [&str; 4] = ["quadratic", "linear", "slope", "intercept"];

/// The parameters named in `list` ("slope,damping_scale", "damping_law", "damping_plank")
/// for a system with `planks` planks, with their default bounds.
pub fn parse_fit(list: &str, planks: usize) -> Result<Vec<Param>> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let p = |kind, lower, upper| Param {
            name: name.to_string(),
            kind,
            lower,
            upper,
        };
        match name {
            "slope" => out.push(p(Kind::Slope, 0.02, 0.3)),
            "radius" => out.push(p(Kind::Radius, 0.03, 0.6)),
            "lip_radius" => out.push(p(Kind::LipRadius, 0.02, 0.3)),
            "lip_slope" => out.push(p(Kind::LipSlope, 1.0, 1e4)),
            "hertz_k" => out.push(p(Kind::HertzStiffness, 1.0, 1e7)),
            "damping_scale" => out.push(p(Kind::DampingScale, 0.0, 20.0)),
            "damping_law" => {
                let b = [(-1e-2, 1e-2), (-1.0, 1.0), (0.0, 10.0), (-1000.0, 1000.0)];
                for (k, (lo, hi)) in b.iter().enumerate() {
                    out.push(Param {
                        name: format!("damping_law.{}", LAW[k]),
                        kind: Kind::DampingLaw(k),
                        lower: *lo,
                        upper: *hi,
                    });
                }
            }
            "damping_plank" => {
                for j in 0..planks {
                    out.push(Param {
                        name: format!("damping_plank.{}", j + 1),
                        kind: Kind::DampingPlank(j),
                        lower: 0.0,
                        upper: 5000.0,
                    });
                }
            }
            other => {
                return Err(Error::invalid(
                    "fit",
                    format!(
                        "unknown parameter '{other}': expected slope, radius, lip_radius, lip_slope, hertz_k, damping_scale, damping_law or damping_plank"
                    ),
                ));
            }
        }
    }
    if out.is_empty() {
        return Err(Error::invalid("fit", "name at least one parameter to fit"));
    }
    for (k, p) in out.iter().enumerate() {
        if out[..k].iter().any(|q| q.name == p.name) {
            return Err(Error::invalid(
                "fit",
                format!("'{}' is named twice", p.name),
            ));
        }
    }
    let has = |f: &dyn Fn(&Kind) -> bool| out.iter().filter(|p| f(&p.kind)).count();
    if has(&|k| matches!(k, Kind::DampingScale)) > 0
        && has(&|k| matches!(k, Kind::DampingLaw(_) | Kind::DampingPlank(_))) > 0
        || has(&|k| matches!(k, Kind::DampingLaw(_))) > 0
            && has(&|k| matches!(k, Kind::DampingPlank(_))) > 0
    {
        return Err(Error::invalid(
            "fit",
            "choose one damping description: damping_scale, damping_law or damping_plank",
        ));
    }
    Ok(out)
}

/// Applies "name=lo:hi,..." bounds (either side may be empty for unbounded).
pub fn apply_bounds(params: &mut [Param], spec: &str) -> Result<()> {
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = || Error::invalid("bounds", format!("expected name=lo:hi, got '{item}'"));
        let (name, range) = item.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let parse = |s: &str, inf: f64| {
            if s.trim().is_empty() {
                Ok(inf)
            } else {
                s.trim().parse::<f64>().map_err(|_| bad())
            }
        };
        let (lo, hi) = (parse(lo, f64::NEG_INFINITY)?, parse(hi, f64::INFINITY)?);
        if !(lo < hi) {
            return Err(Error::invalid(
                "bounds",
                format!("{name}: lower bound {lo} must be below the upper bound {hi}"),
            ));
        }
        let matched: Vec<&mut Param> = params
            .iter_mut()
            .filter(|p| p.name == name.trim() || p.name.starts_with(&format!("{}.", name.trim())))
            .collect();
        if matched.is_empty() {
            return Err(Error::invalid(
                "bounds",
                format!("'{name}' is not a fitted parameter"),
            ));
        }
        for p in matched {
            p.lower = lo;
            p.upper = hi;
        }
    }
    Ok(())
}

/// Parses a noise specification "channel=sigma,..." (`ux=0.0005,ax_g=0.005`): each
/// channel's σ in its unit, a positive number. Errors name the argument `noise`.
pub fn parse_noise(spec: &str) -> Result<BTreeMap<Channel, f64>> {
    let mut given = BTreeMap::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (k, v) = item.split_once('=').ok_or_else(|| {
            Error::invalid("noise", format!("expected channel=sigma, got '{item}'"))
        })?;
        let c = Channel::from_column(k.trim()).ok_or_else(|| {
            Error::invalid(
                "noise",
                format!("unknown channel '{k}' (ux, uy, theta, ax_g, ay_g)"),
            )
        })?;
        let s: f64 = v
            .trim()
            .parse()
            .map_err(|_| Error::invalid("noise", format!("'{v}' is not a number")))?;
        if !(s > 0.0 && s.is_finite()) {
            return Err(Error::invalid(
                "noise",
                format!("{}: σ must be a positive number, got {s}", c.column()),
            ));
        }
        given.insert(c, s);
    }
    Ok(given)
}

/// Parses a time window "T0:T1" (s), T0 below T1; an infinite end leaves that side open.
/// Errors name the argument `window`.
pub fn parse_window(spec: &str) -> Result<(f64, f64)> {
    let (x, y) = spec
        .split_once(':')
        .ok_or_else(|| Error::invalid("window", format!("expected T0:T1, got '{spec}'")))?;
    let time = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| Error::invalid("window", format!("'{s}' is not a number in '{spec}'")))
    };
    let (t0, t1) = (time(x)?, time(y)?);
    if !(t0 < t1) {
        return Err(Error::invalid(
            "window",
            format!("T0 must be below T1, got '{spec}'"),
        ));
    }
    Ok((t0, t1))
}

/// The parameter's value in `sys`.
pub fn value(sys: &System, p: &Param) -> Result<f64> {
    Ok(match p.kind {
        Kind::Slope => sys.bowl.slope,
        Kind::Radius => sys.bowl.radius_m,
        Kind::LipRadius => sys.bowl.lip_radius_m,
        Kind::LipSlope => {
            lip_is(sys, LipKind::Linear, p)?;
            sys.bowl.lip_slope
        }
        Kind::HertzStiffness => {
            lip_is(sys, LipKind::Hertz, p)?;
            sys.bowl.hertz_k
        }
        Kind::DampingScale => sys.damping.scale,
        Kind::DampingLaw(k) => [
            sys.damping.law.quadratic,
            sys.damping.law.linear,
            sys.damping.law.slope,
            sys.damping.law.intercept,
        ][k],
        Kind::DampingPlank(j) => {
            let g = Geometry::new(sys)?;
            if 2 * j + 1 >= g.bearings {
                return Err(Error::invalid(
                    "damping_plank",
                    format!("plank {} does not exist for N = {}", j + 1, sys.cabinets),
                ));
            }
            0.5 * (g.damping[2 * j] + g.damping[2 * j + 1])
        }
    })
}

/// An error unless `sys` has the lip that `p` describes.
fn lip_is(sys: &System, kind: LipKind, p: &Param) -> Result<()> {
    if sys.bowl.lip == kind {
        return Ok(());
    }
    let (want, other) = match kind {
        LipKind::Linear => ("linear", "hertz_k"),
        _ => ("hertz", "lip_slope"),
    };
    Err(Error::invalid(
        &p.name,
        format!(
            "the system's lip must be {want} to fit {} (fit {other} for the other lip)",
            p.name
        ),
    ))
}

/// `sys` with the parameters set to `values`.
pub fn apply(sys: &System, params: &[Param], values: &[f64]) -> Result<System> {
    let mut s = sys.clone();
    if params
        .iter()
        .any(|p| matches!(p.kind, Kind::DampingPlank(_)))
    {
        // per-plank damping: one coefficient for both bearings of a plank (the others keep
        // their current values; `value` starts a plank from the mean of its two)
        let g = Geometry::new(sys)?;
        s.damping.model = DampingModel::PerBearing;
        s.damping.scale = 1.0;
        s.damping.per_bearing_ns_per_m = g.damping.clone();
    }
    for (p, v) in params.iter().zip(values) {
        match p.kind {
            Kind::Slope => s.bowl.slope = *v,
            Kind::Radius => s.bowl.radius_m = *v,
            Kind::LipRadius => s.bowl.lip_radius_m = *v,
            Kind::LipSlope => s.bowl.lip_slope = *v,
            Kind::HertzStiffness => s.bowl.hertz_k = *v,
            Kind::DampingScale => s.damping.scale = *v,
            Kind::DampingLaw(0) => s.damping.law.quadratic = *v,
            Kind::DampingLaw(1) => s.damping.law.linear = *v,
            Kind::DampingLaw(2) => s.damping.law.slope = *v,
            Kind::DampingLaw(_) => s.damping.law.intercept = *v,
            Kind::DampingPlank(j) => {
                let c = &mut s.damping.per_bearing_ns_per_m;
                if 2 * j + 1 >= c.len() {
                    return Err(Error::invalid(
                        "damping_plank",
                        format!("plank {} does not exist for N = {}", j + 1, sys.cabinets),
                    ));
                }
                c[2 * j] = *v;
                c[2 * j + 1] = *v;
            }
        }
    }
    s.validate()?;
    Ok(s)
}

/// ∂(model parameters)/∂(fitted parameters): a matrix with one row per model parameter
/// (R, s, r_o, lip stiffness, c_1..c_n) and one column per fitted parameter, at `sys`.
pub fn chain(sys: &System, params: &[Param]) -> Result<nalgebra::DMatrix<f64>> {
    let g = Geometry::new(sys)?;
    let n = g.bearings;
    let mut m = nalgebra::DMatrix::zeros(4 + n, params.len());
    let d = &sys.damping;
    for (k, p) in params.iter().enumerate() {
        match p.kind {
            Kind::Radius => m[(0, k)] = 1.0,
            Kind::Slope => m[(1, k)] = 1.0,
            Kind::LipRadius => m[(2, k)] = 1.0,
            // the model's fourth parameter is the stiffness of whichever lip it has
            Kind::LipSlope => {
                lip_is(sys, LipKind::Linear, p)?;
                m[(3, k)] = 1.0
            }
            Kind::HertzStiffness => {
                lip_is(sys, LipKind::Hertz, p)?;
                m[(3, k)] = 1.0
            }
            Kind::DampingScale => {
                // c_i = scale × base_i
                let base = sys.unscaled_damping_coefficients(&g.bearing_mass);
                for (i, b) in base.into_iter().enumerate().take(n) {
                    m[(4 + i, k)] = b;
                }
            }
            Kind::DampingLaw(c) => {
                if d.model != DampingModel::Eq14 {
                    return Err(Error::invalid(
                        "damping_law",
                        "the system's damping model must be eq14 to fit the law's coefficients",
                    ));
                }
                for i in 0..n {
                    m[(4 + i, k)] = d.scale * d.law.coefficient_gradient(g.bearing_mass[i])[c];
                }
            }
            Kind::DampingPlank(j) => {
                m[(4 + 2 * j, k)] = 1.0;
                m[(4 + 2 * j + 1, k)] = 1.0;
            }
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_lists_and_bounds() {
        let mut p = parse_fit("slope, damping_scale", 3).unwrap();
        assert_eq!(p.len(), 2);
        apply_bounds(&mut p, "slope=0.05:0.2,damping_scale=:3").unwrap();
        assert_eq!((p[0].lower, p[0].upper), (0.05, 0.2));
        assert_eq!(p[1].lower, f64::NEG_INFINITY);
        assert_eq!(parse_fit("damping_plank", 3).unwrap().len(), 3);
        assert_eq!(
            parse_fit("damping_law", 3).unwrap()[1].name,
            "damping_law.linear"
        );
        assert!(
            parse_fit("colour", 2)
                .unwrap_err()
                .to_string()
                .contains("unknown parameter 'colour'")
        );
        assert!(parse_fit("damping_scale,damping_plank", 2).is_err());
        assert!(apply_bounds(&mut p, "slope=0.3:0.1").is_err());
        assert!(apply_bounds(&mut p, "radius=0:1").is_err());
    }

    #[test]
    fn noise_and_window_specifications() {
        let given = parse_noise(" ux=0.0005, ax_g = 5e-3,").unwrap();
        assert_eq!(given[&Channel::Ux], 0.0005);
        assert_eq!(given[&Channel::AxG], 0.005);
        assert!(parse_noise("").unwrap().is_empty());
        for (bad, want) in [
            ("ux", "expected channel=sigma, got 'ux'"),
            ("uz=1", "unknown channel 'uz'"),
            ("ux=x", "'x' is not a number"),
            ("ux=-1", "ux: σ must be a positive number, got -1"),
            ("theta=NaN", "positive number, got NaN"),
        ] {
            let e = parse_noise(bad).unwrap_err().to_string();
            assert!(e.starts_with("noise: ") && e.contains(want), "{bad}: {e}");
        }
        assert_eq!(parse_window("0:6").unwrap(), (0.0, 6.0));
        assert_eq!(parse_window(" 1.5 : inf").unwrap(), (1.5, f64::INFINITY));
        for (bad, want) in [
            ("6", "expected T0:T1, got '6'"),
            ("a:1", "'a' is not a number in 'a:1'"),
            ("3:1", "T0 must be below T1, got '3:1'"),
            ("nan:1", "T0 must be below T1"),
        ] {
            let e = parse_window(bad).unwrap_err().to_string();
            assert!(e.starts_with("window: ") && e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn lip_parameters_need_their_lip_and_map_to_its_stiffness() {
        let mut sys = System::with_cabinets(1);
        let slope = parse_fit("lip_slope", 2).unwrap();
        let hertz = parse_fit("hertz_k", 2).unwrap();
        assert_eq!(value(&sys, &slope[0]).unwrap(), sys.bowl.lip_slope);
        let m = chain(&sys, &slope).unwrap();
        assert_eq!((m[(3, 0)], m.column(0).sum()), (1.0, 1.0));
        assert_eq!(apply(&sys, &slope, &[60.0]).unwrap().bowl.lip_slope, 60.0);
        let e = chain(&sys, &hertz).unwrap_err().to_string();
        assert!(
            e.contains("hertz_k") && e.contains("lip must be hertz"),
            "{e}"
        );
        sys.bowl.lip = LipKind::Hertz;
        assert_eq!(value(&sys, &hertz[0]).unwrap(), sys.bowl.hertz_k);
        assert_eq!(chain(&sys, &hertz).unwrap()[(3, 0)], 1.0);
        assert_eq!(apply(&sys, &hertz, &[500.0]).unwrap().bowl.hertz_k, 500.0);
        assert!(value(&sys, &slope[0]).is_err());
    }

    #[test]
    fn chain_matches_the_damping_it_describes() {
        let sys = System::with_cabinets(2);
        for fit in ["damping_scale", "damping_law", "damping_plank"] {
            let params = parse_fit(fit, 3).unwrap();
            let v: Vec<f64> = params.iter().map(|p| value(&sys, p).unwrap()).collect();
            let m = chain(&sys, &params).unwrap();
            for k in 0..params.len() {
                let h = 1e-6 * v[k].abs().max(1e-3);
                let mut vp = v.clone();
                vp[k] += h;
                let gp = Geometry::new(&apply(&sys, &params, &vp).unwrap()).unwrap();
                let g0 = Geometry::new(&apply(&sys, &params, &v).unwrap()).unwrap();
                for i in 0..g0.bearings {
                    let fd = (gp.damping[i] - g0.damping[i]) / h;
                    assert!(
                        (fd - m[(4 + i, k)]).abs() < 1e-4 * (1.0 + fd.abs()),
                        "{fit} {k} {i}: {fd} vs {}",
                        m[(4 + i, k)]
                    );
                }
            }
        }
    }
}

//! Text forms of values: lists, ranges, pairs and vectors, as the command line writes them.
//! Each parser takes the name of the argument it reads, which its errors name
//! ([`Error::Invalid`]'s field), so that a caller can say which flag was at fault.

use crate::error::{Error, Result};

/// The most values a range may hold: far more scales than any study runs, so that a typo in
/// the step fails at once instead of allocating and rounding for seconds.
pub const MAX_RANGE_VALUES: f64 = 1e5;

/// A comma list of finite numbers ("0,0.12,0.24").
pub fn list(text: &str, name: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|p| {
            finite(p).ok_or_else(|| {
                Error::invalid(
                    name,
                    format!(
                        "'{p}' is not a finite number (expected a comma list like 0,0.12,0.24)"
                    ),
                )
            })
        })
        .collect()
}

/// A comma list of whole numbers ("1,2,4,8").
pub fn usize_list(text: &str, name: &str) -> Result<Vec<usize>> {
    text.split(',')
        .map(|p| {
            p.trim().parse::<usize>().map_err(|_| {
                Error::invalid(
                    name,
                    format!("'{p}' is not a whole number (expected a comma list like 1,2,4,8)"),
                )
            })
        })
        .collect()
}

/// Two comma-separated finite numbers ("AX,AY", "LO,HI").
pub fn pair(text: &str, name: &str) -> Result<[f64; 2]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [a, b] = parts[..] else {
        return Err(Error::invalid(
            name,
            format!("expected two comma-separated numbers, got '{text}'"),
        ));
    };
    let p = |s: &str| {
        finite(s).ok_or_else(|| Error::invalid(name, format!("'{s}' is not a finite number")))
    };
    Ok([p(a)?, p(b)?])
}

/// A JSON array of finite numbers ("[0.01, 0, 0]").
pub fn vector(text: &str, name: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = serde_json::from_str(text).map_err(|e| {
        Error::invalid(
            name,
            format!("expected a JSON array of numbers like '[0.01, 0, 0]', got '{text}': {e}"),
        )
    })?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(
            name,
            format!("value {} is not finite", i + 1),
        ));
    }
    Ok(v)
}

/// Scales: a comma list, or a range start:stop:step (stop included), increasing.
pub fn scales(text: &str, name: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = text.split(':').collect();
    match parts[..] {
        [a, b, c] => range(text, [a, b, c], name),
        [_] => list(text, name),
        _ => Err(Error::invalid(
            name,
            format!("expected a comma list or start:stop:step, got '{text}'"),
        )),
    }
}

/// The values of the range `text` (its parts `start`, `stop`, `step`), each rounded to 15
/// significant digits so that 0.05·k prints as 0.35, not 0.35000000000000003, and distinct.
fn range(text: &str, parts: [&str; 3], name: &str) -> Result<Vec<f64>> {
    let bad = |why: String| Error::invalid(name, why);
    let p = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| bad(format!("'{s}' is not a number in the range '{text}'")))
    };
    let (start, stop, step) = (p(parts[0])?, p(parts[1])?, p(parts[2])?);
    if !(step > 0.0) || stop < start {
        return Err(bad(format!(
            "range '{text}' needs start <= stop and a positive step"
        )));
    }
    if !(start.is_finite() && stop.is_finite()) {
        return Err(bad(format!("range '{text}' needs finite ends")));
    }
    if !step.is_finite() {
        return Err(bad(format!("range '{text}' needs a finite step")));
    }
    let count = ((stop - start) / step + 1e-9).floor();
    if count >= MAX_RANGE_VALUES {
        return Err(bad(format!(
            "range '{text}' has {count:.0} scales; at most {MAX_RANGE_VALUES} are allowed"
        )));
    }
    let values: Vec<f64> = (0..=count as usize)
        .map(|k| round15(start + k as f64 * step))
        .collect();
    // a step below the values' resolution would repeat them (1e17:1e17+10:1)
    if values.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(bad(format!(
            "range '{text}': the step is too small to tell values of this size apart"
        )));
    }
    Ok(values)
}

/// `x` rounded to 15 significant digits (an f64 holds 15 to 17): the value a person wrote
/// when `x` is one that adding steps has blurred in its last digits.
fn round15(x: f64) -> f64 {
    format!("{x:.14e}").parse().unwrap_or(x)
}

/// A finite number, or none.
fn finite(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ranges_and_pairs() {
        assert_eq!(list("0, 0.12,0.24", "ey").unwrap(), vec![0.0, 0.12, 0.24]);
        assert_eq!(usize_list("1,2,4,8", "cabinets").unwrap(), vec![1, 2, 4, 8]);
        assert_eq!(pair("0.02, 10", "periods").unwrap(), [0.02, 10.0]);
        assert_eq!(vector("[1, 2.5]", "state").unwrap(), vec![1.0, 2.5]);
        let s = scales("0.05:1.0:0.05", "scales").unwrap();
        assert_eq!(s.len(), 20);
        assert_eq!(s[6], 0.35);
        assert_eq!(scales("0.5,1", "scales").unwrap(), vec![0.5, 1.0]);
        // the start's digits are kept, and a tiny step does not overflow the rounding
        assert_eq!(
            scales("0.123456:2:1", "s").unwrap(),
            vec![0.123456, 1.123456]
        );
        assert_eq!(scales("0:0:5e-324", "s").unwrap(), vec![0.0]);
        let paper: Vec<f64> = (1..=20)
            .map(|k| (k as f64 * 0.05 * 1e5).round() / 1e5)
            .collect();
        assert_eq!(
            s, paper,
            "the paper's scales, as the step's decimals round them"
        );
    }

    #[test]
    fn errors_name_the_argument() {
        let msg = |e: Error| e.to_string();
        assert!(msg(list("0,x", "ey").unwrap_err()).starts_with("invalid ey: 'x' is not"));
        assert!(msg(list("0,inf", "ey").unwrap_err()).contains("'inf' is not a finite"));
        assert!(msg(usize_list("1,-2", "cabinets").unwrap_err()).contains("cabinets"));
        assert!(msg(pair("1,2,3", "ag").unwrap_err()).contains("invalid ag: expected two"));
        assert!(msg(vector("[1,", "state").unwrap_err()).starts_with("invalid state"));
        for bad in [
            "1:0:0.1",
            "0:1:0",
            "0:1:-1",
            "0:inf:1",
            "0:1:1e-9",
            "0.1:522463:1",
            "a:1:1",
            "1:2",
            "0:1:inf",
            "1e17:100000000000000010:1",
        ] {
            let e = msg(scales(bad, "scales").unwrap_err());
            assert!(e.starts_with("invalid scales:") && e.contains(bad), "{e}");
        }
    }
}

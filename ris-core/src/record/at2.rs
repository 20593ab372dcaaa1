//! PEER NGA `.AT2` acceleration files: four header lines (the second names the event and
//! station, the fourth gives NPTS and DT), then values in g, several per line.
//!
//! Real files disagree with themselves: the NGA-West2 header reads `NPTS=  1999, DT= .0100
//! SEC`, older files read `3000   0.0100   NPTS, DT`, and the count of values can differ
//! from NPTS (RSN960 has 2000 values under NPTS=1999). The values are what is read; a
//! disagreement becomes a warning on the record.

use super::{Record, table::parse_number};
use crate::error::{Error, Result};
use crate::system::G;

/// Parses AT2 text; `path` names the file in errors.
pub fn parse(text: &str, path: &str) -> Result<Record> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    if lines.len() < 4 {
        return Err(Error::parse(
            path,
            lines.len(),
            "header",
            "an AT2 file needs 4 header lines (title, event, units, NPTS/DT) before the values",
        ));
    }
    let units = lines[2].to_ascii_uppercase();
    if units.contains("CM/S") || units.contains("M/S") {
        return Err(Error::parse(
            path,
            3,
            "units",
            format!(
                "expected acceleration in units of g, header says '{}'",
                lines[2].trim()
            ),
        ));
    }
    let (npts, dt) = parse_npts_dt(lines[3]).ok_or_else(|| {
        Error::parse(
            path,
            4,
            "NPTS/DT",
            format!(
                "expected 'NPTS= <n>, DT= <s>' (or '<n> <dt> NPTS, DT'), found '{}'",
                lines[3].trim()
            ),
        )
    })?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::parse(
            path,
            4,
            "DT",
            format!("time step must be positive, got {dt}"),
        ));
    }
    // NPTS is only a claim: never reserve more than the text can hold
    let mut values = Vec::with_capacity(npts.min(text.len() / 2 + 1));
    for (i, line) in lines.iter().enumerate().skip(4) {
        for tok in line.split([' ', '\t', ',']).filter(|s| !s.is_empty()) {
            let v = parse_number(tok).ok_or_else(|| {
                Error::parse(
                    path,
                    i + 1,
                    "value",
                    format!("expected a number (acceleration in g), found '{tok}'"),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::parse(
                    path,
                    i + 1,
                    "value",
                    format!("value is not finite: '{tok}'"),
                ));
            }
            values.push(v * G);
        }
    }
    if values.is_empty() {
        return Err(Error::parse(
            path,
            5,
            "value",
            "no acceleration values after the header",
        ));
    }
    let mut warnings = Vec::new();
    if values.len() != npts {
        warnings.push(format!(
            "{path}: header says NPTS = {npts} but {} values follow; using the {} values",
            values.len(),
            values.len()
        ));
    }
    let times = (0..values.len()).map(|k| k as f64 * dt).collect();
    let name = lines[1].trim();
    let mut r = Record::new(
        path,
        times,
        values.into_iter().map(|a| [a, 0.0]).collect(),
        false,
    )?;
    if !name.is_empty() {
        r.description = name.to_string();
    }
    r.warnings.extend(warnings);
    Ok(r)
}

fn parse_npts_dt(line: &str) -> Option<(usize, f64)> {
    let up = line.to_ascii_uppercase();
    let after = |key: &str| -> Option<f64> {
        let pos = up.find(key)? + key.len();
        let rest = up[pos..].trim_start().trim_start_matches('=').trim_start();
        let num: String = rest
            .chars()
            .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'E' | 'D'))
            .collect();
        parse_number(&num)
    };
    if up.contains("NPTS") && (up.contains("NPTS=") || up.contains("NPTS =")) {
        let n = after("NPTS")?;
        let dt = after("DT")?;
        return (n >= 0.0 && n.fract() == 0.0).then_some((n as usize, dt));
    }
    // older layout: "<npts> <dt> NPTS, DT"
    let nums: Vec<f64> = up
        .split([' ', ',', '\t'])
        .filter_map(parse_number)
        .collect();
    match nums[..] {
        [n, dt, ..] if n >= 0.0 && n.fract() == 0.0 => Some((n as usize, dt)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Signal;

    const HEAD: &str = "PEER NGA STRONG MOTION DATABASE RECORD\nTest, 1/1/2000, Somewhere, 90\nACCELERATION TIME SERIES IN UNITS OF G\n";

    #[test]
    fn reads_both_header_layouts_and_warns_on_count() {
        let t = format!(
            "{HEAD}NPTS=   4, DT=   .0100 SEC,   0 POLE @    30.00000 HZ\n  .1E+00  -.2E+00\n .3000000E+00 4.0D-01 0.5\n"
        );
        let r = parse(&t, "a.AT2").unwrap();
        assert_eq!(r.len(), 5);
        assert_eq!(r.warnings.len(), 1);
        assert!(
            r.warnings[0].contains("NPTS = 4 but 5 values"),
            "{:?}",
            r.warnings
        );
        assert!((r.sample(0.04)[0] - 0.5 * G).abs() < 1e-12);
        assert_eq!(r.description, "Test, 1/1/2000, Somewhere, 90");
        // a Fortran exponent in DT, and an NPTS far beyond the values
        let r = parse(
            &format!("{HEAD}NPTS= 99999999999999, DT= 1.0D-02 SEC\n0.1 0.2\n"),
            "d.AT2",
        )
        .unwrap();
        assert_eq!(r.time, vec![0.0, 0.01]);
        assert_eq!(r.warnings.len(), 1);
        let t = format!("{HEAD}    3    0.0200    NPTS, DT\n0.1 0.2 0.3\n");
        let r = parse(&t, "b.AT2").unwrap();
        assert!(r.warnings.is_empty());
        assert!((r.duration() - 0.04).abs() < 1e-15);
    }

    #[test]
    fn bad_files() {
        let e = parse("x\ny\n", "c.AT2").unwrap_err().to_string();
        assert!(e.contains("4 header lines"), "{e}");
        let e = parse(&format!("{HEAD}no numbers here\n0.1\n"), "c.AT2")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.AT2:4: NPTS/DT"), "{e}");
        let e = parse(&format!("{HEAD}NPTS= 2, DT= 0.01\n0.1 zz\n"), "c.AT2")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "c.AT2:5: value: expected a number (acceleration in g), found 'zz'"
        );
        let e = parse(&format!("{HEAD}NPTS= 2, DT= 0\n0.1 0.2\n"), "c.AT2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("DT"), "{e}");
        let e = parse(&format!("{HEAD}NPTS= 2, DT= 0.01\n"), "c.AT2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no acceleration values"), "{e}");
    }
}

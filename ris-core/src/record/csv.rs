//! Ground motions from CSV files with a header: `t` (s) plus `ag` (m/s²) or `ag_g` (g),
//! or biaxial `agx, agy` (m/s²) or `agx_g, agy_g` (g).

use super::{Record, table};
use crate::error::{Error, Result};
use crate::system::G;

const COLUMNS: [&str; 8] = ["t", "ag", "ag_g", "agx", "agy", "agx_g", "agy_g", "time"];

/// Parses ground-motion CSV text; `path` names the file in errors.
pub fn parse(text: &str, path: &str) -> Result<Record> {
    let (tab, idx) = table::parse(text, path, &COLUMNS)?;
    let has = |k: usize| idx[k].is_some();
    // more than one description of the motion is ambiguous: say so rather than pick one
    let forms = [has(1), has(2), has(3) || has(4), has(5) || has(6)];
    if forms.iter().filter(|f| **f).count() > 1 {
        return Err(Error::parse(
            path,
            tab.header_line,
            "header",
            format!(
                "ambiguous acceleration columns: give one of 'ag', 'ag_g', 'agx'+'agy' or 'agx_g'+'agy_g'; found [{}]",
                tab.columns.join(", ")
            ),
        ));
    }
    if has(0) && has(7) {
        return Err(Error::parse(
            path,
            tab.header_line,
            "header",
            "both 't' and 'time' columns: give one",
        ));
    }
    let t_col = if has(0) {
        0
    } else if has(7) {
        7
    } else {
        return Err(missing(path, &tab, "a time column 't' (s)"));
    };
    // (x column, y column or none, factor to m/s²)
    let (cx, cy, factor) = if has(3) || has(4) {
        if !(has(3) && has(4)) {
            return Err(missing(
                path,
                &tab,
                "both 'agx' and 'agy' (m/s²) for a biaxial record",
            ));
        }
        (3, Some(4), 1.0)
    } else if has(5) || has(6) {
        if !(has(5) && has(6)) {
            return Err(missing(
                path,
                &tab,
                "both 'agx_g' and 'agy_g' (g) for a biaxial record",
            ));
        }
        (5, Some(6), G)
    } else if has(1) {
        (1, None, 1.0)
    } else if has(2) {
        (2, None, G)
    } else {
        return Err(missing(
            path,
            &tab,
            "an acceleration column: 'ag' (m/s²), 'ag_g' (g), 'agx'+'agy' or 'agx_g'+'agy_g'",
        ));
    };
    let times: Vec<(usize, f64)> = tab.rows.iter().map(|(l, v)| (*l, v[t_col])).collect();
    table::check_time(path, &times)?;
    let accel = tab
        .rows
        .iter()
        .map(|(_, v)| [v[cx] * factor, cy.map_or(0.0, |c| v[c] * factor)])
        .collect();
    Record::new(
        path,
        times.into_iter().map(|(_, t)| t).collect(),
        accel,
        cy.is_some(),
    )
}

fn missing(path: &str, tab: &table::Table, what: &str) -> Error {
    Error::parse(
        path,
        tab.header_line,
        "header",
        format!(
            "missing column: expected {what}; found [{}]",
            tab.columns.join(", ")
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Signal;

    #[test]
    fn reads_each_layout() {
        let r = parse("t,ag\n0,0\n0.5,1\n1,0\n", "a.csv").unwrap();
        assert_eq!(r.sample(0.25), [0.5, 0.0]);
        assert!(!r.biaxial);
        let r = parse("t,ag_g\n0,0\n1,1\n", "b.csv").unwrap();
        assert!((r.sample(0.5)[0] - 0.5 * G).abs() < 1e-12);
        let r = parse("t,agx,agy\n0,1,2\n1,3,4\n", "c.csv").unwrap();
        assert!(r.biaxial);
        assert_eq!(r.sample(0.5), [2.0, 3.0]);
        let r = parse("t,agx_g,agy_g\n0,1,2\n1,1,2\n", "d.csv").unwrap();
        assert_eq!(r.sample(0.5), [G, 2.0 * G]);
    }

    /// The error message for a bad file's text.
    fn err(text: &str) -> String {
        parse(text, "x.csv").unwrap_err().to_string()
    }

    #[test]
    fn bad_files() {
        let e = err("t,acc\n0,1\n");
        assert!(
            e.starts_with("x.csv:1: header: missing column") && e.contains("[t, acc]"),
            "{e}"
        );
        let e = err("time,agx\n0,1\n");
        assert!(e.contains("both 'agx' and 'agy'"), "{e}");
        let e = err("ag\n1\n");
        assert!(e.contains("time column"), "{e}");
        let e = err("t,ag\n0,1\n0.1,2\n0.1,3\n");
        assert_eq!(e, "x.csv:4: t: repeated time t = 0.1 s");
        let e = err("t,ag\n0,1\n0.2,2\n0.1,3\n");
        assert!(e.starts_with("x.csv:4: t: time goes backwards"), "{e}");
        let e = err("t,ag\n0,1\n0.1,NaN\n");
        assert!(e.starts_with("x.csv:3: ag:"), "{e}");
        let e = err("t,ag\n");
        assert!(e.contains("no data rows"), "{e}");
        let e = err("t,ag\n0,1\n");
        assert!(e.contains("at least two samples"), "{e}");
        // ambiguous headers and rows are errors, not a silent choice
        let e = err("t,ag,ag_g\n0,1,2\n1,1,2\n");
        assert!(e.starts_with("x.csv:1: header: ambiguous"), "{e}");
        let e = err("t,ag_g,agx,agy\n0,1,2,3\n1,1,2,3\n");
        assert!(e.contains("ambiguous"), "{e}");
        let e = err("t,ag_g,ag_g\n0,1,2\n1,1,2\n");
        assert!(e.contains("more than once"), "{e}");
        let e = err("t,ag\n0,1\n1,1,7\n");
        assert!(e.starts_with("x.csv:3: row: 3 fields"), "{e}");
    }

    #[test]
    fn pre_event_samples_shift_the_record_to_begin_at_zero() {
        let r = parse("t,ag\n-1,0\n-0.5,2\n1,0\n", "n.csv").unwrap();
        assert_eq!(r.time, vec![0.0, 0.5, 2.0]);
        assert_eq!(r.sample(0.5), [2.0, 0.0]);
        assert!(r.warnings[0].contains("shifted by 1 s"), "{:?}", r.warnings);
    }
}

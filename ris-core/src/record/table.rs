//! A forgiving reader of delimited numeric tables with a header: the common layer under
//! ground-motion CSV files and calibration records.
//!
//! Accepts a UTF-8 byte-order mark, CRLF line ends, blank lines, `#` comment lines,
//! comma, semicolon, tab or whitespace delimiters (detected from the header), quoted
//! header names, trailing delimiters and extra columns. Every error names the file, the
//! line and the column.

use crate::error::{Error, Result};

/// A parsed table: column names (trimmed, lower-case) and numeric rows with their lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The file name used in error messages.
    pub path: String,
    /// Column names as written, trimmed and lower-cased.
    pub columns: Vec<String>,
    /// The header's line number (1-based).
    pub header_line: usize,
    /// The rows: (line number, values of the requested columns).
    pub rows: Vec<(usize, Vec<f64>)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Delim {
    Char(char),
    Whitespace,
}

fn split(line: &str, d: Delim) -> Vec<&str> {
    match d {
        Delim::Char(c) => line.split(c).map(str::trim).collect(),
        Delim::Whitespace => line.split_whitespace().collect(),
    }
}

/// Reads a table, keeping the columns named in `wanted` (in that order) and checking that
/// each row's values are finite numbers. Absent optional columns are `None` in the map
/// returned with the table.
pub fn parse(text: &str, path: &str, wanted: &[&str]) -> Result<(Table, Vec<Option<usize>>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let (header_line, header) = loop {
        match lines.next() {
            None => {
                return Err(Error::parse(
                    path,
                    0,
                    "header",
                    "empty file: expected a header line naming the columns",
                ));
            }
            Some((_, l)) if l.trim().is_empty() || l.trim_start().starts_with('#') => continue,
            Some(h) => break h,
        }
    };
    let delim = if header.contains(',') {
        Delim::Char(',')
    } else if header.contains(';') {
        Delim::Char(';')
    } else if header.contains('\t') {
        Delim::Char('\t')
    } else {
        Delim::Whitespace
    };
    let columns: Vec<String> = split(header, delim)
        .into_iter()
        .map(|c| {
            c.trim()
                .trim_matches('"')
                .trim_matches('\'')
                .trim()
                .to_ascii_lowercase()
        })
        .collect();
    if columns.iter().all(|c| c.parse::<f64>().is_ok()) {
        return Err(Error::parse(
            path,
            header_line,
            "header",
            format!(
                "expected a header naming the columns, found numbers: '{}'",
                header.trim()
            ),
        ));
    }
    if let Some(w) = wanted
        .iter()
        .find(|w| columns.iter().filter(|c| c == w).count() > 1)
    {
        return Err(Error::parse(
            path,
            header_line,
            "header",
            format!("column '{w}' appears more than once"),
        ));
    }
    let index: Vec<Option<usize>> = wanted
        .iter()
        .map(|w| columns.iter().position(|c| c == w))
        .collect();
    let mut rows = Vec::new();
    for (ln, line) in lines {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields = split(line, delim);
        // a trailing delimiter is harmless; a value beyond the header's columns is not
        if fields.iter().skip(columns.len()).any(|f| !f.is_empty()) {
            return Err(Error::parse(
                path,
                ln,
                "row",
                format!(
                    "{} fields but the header names {} columns",
                    fields.iter().filter(|f| !f.is_empty()).count(),
                    columns.len()
                ),
            ));
        }
        let mut vals = Vec::with_capacity(wanted.len());
        for (w, idx) in wanted.iter().zip(&index) {
            let Some(i) = *idx else {
                vals.push(f64::NAN);
                continue;
            };
            let Some(f) = fields.get(i).filter(|f| !f.is_empty()) else {
                return Err(Error::parse(
                    path,
                    ln,
                    *w,
                    format!(
                        "missing value: the row has {} fields, column '{w}' is number {}",
                        fields.iter().filter(|f| !f.is_empty()).count(),
                        i + 1
                    ),
                ));
            };
            let v: f64 = parse_number(f).ok_or_else(|| {
                Error::parse(path, ln, *w, format!("expected a number, found '{f}'"))
            })?;
            if !v.is_finite() {
                return Err(Error::parse(
                    path,
                    ln,
                    *w,
                    format!("value is not finite: '{f}'"),
                ));
            }
            vals.push(v);
        }
        rows.push((ln, vals));
    }
    if rows.is_empty() {
        return Err(Error::parse(
            path,
            header_line,
            "data",
            "the file has a header but no data rows",
        ));
    }
    Ok((
        Table {
            path: path.to_string(),
            columns,
            header_line,
            rows,
        },
        index,
    ))
}

/// Parses a number, accepting Fortran's `D` exponent (`1.0D-03`).
pub fn parse_number(s: &str) -> Option<f64> {
    let s = s.trim().trim_matches('"');
    s.parse::<f64>().ok().or_else(|| {
        if s.contains(['D', 'd']) {
            s.replace(['D', 'd'], "E").parse().ok()
        } else {
            None
        }
    })
}

/// Checks that a time column increases strictly, naming the first offending line.
pub fn check_time(path: &str, times: &[(usize, f64)]) -> Result<()> {
    for w in times.windows(2) {
        let ((_, a), (ln, b)) = (w[0], w[1]);
        if b == a {
            return Err(Error::parse(
                path,
                ln,
                "t",
                format!("repeated time t = {b} s"),
            ));
        }
        if b < a {
            return Err(Error::parse(
                path,
                ln,
                "t",
                format!("time goes backwards: t = {b} s after {a} s (times must increase)"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messy_but_valid() {
        let text = "\u{feff}# exported by DAQ\r\n\r\n\"T\" ; \"Ag_G\" ; extra\r\n0;0.1;5\r\n\r\n0.01; 2.5D-01 ;6;\r\n";
        let (t, idx) = parse(text, "f.csv", &["t", "ag_g", "agx"]).unwrap();
        assert_eq!(idx, vec![Some(0), Some(1), None]);
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[1].0, 6);
        assert_eq!(t.rows[1].1[1], 0.25);
        let (t, _) = parse("t ag\n0 1\n1   2\n", "w", &["t", "ag"]).unwrap();
        assert_eq!(t.rows[1].1, vec![1.0, 2.0]);
        let (t, _) = parse("t\tag\n0\t1\n", "tab", &["t", "ag"]).unwrap();
        assert_eq!(t.rows[0].1, vec![0.0, 1.0]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse("t,ag\n0,1\n0.1,abc\n", "f.csv", &["t", "ag"]).unwrap_err();
        assert_eq!(e.to_string(), "f.csv:3: ag: expected a number, found 'abc'");
        let e = parse("t,ag\n0,1\n0.1\n", "f.csv", &["t", "ag"]).unwrap_err();
        assert!(
            e.to_string().starts_with("f.csv:3: ag: missing value"),
            "{e}"
        );
        let e = parse("t,ag\n0,inf\n", "f.csv", &["t", "ag"]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("f.csv:2: ag: value is not finite"),
            "{e}"
        );
        let e = parse("", "f.csv", &["t"]).unwrap_err();
        assert!(e.to_string().contains("empty file"), "{e}");
        let e = parse("# only\nt,ag\n", "f.csv", &["t"]).unwrap_err();
        assert!(e.to_string().starts_with("f.csv:2: data:"), "{e}");
        let e = parse("0,1\n1,2\n", "f.csv", &["t"]).unwrap_err();
        assert!(e.to_string().contains("found numbers"), "{e}");
        assert!(
            check_time("f", &[(2, 0.0), (3, 0.1), (4, 0.1)])
                .unwrap_err()
                .to_string()
                .starts_with("f:4: t: repeated")
        );
        assert!(
            check_time("f", &[(2, 0.0), (3, 0.1), (4, 0.05)])
                .unwrap_err()
                .to_string()
                .contains("backwards")
        );
    }
}

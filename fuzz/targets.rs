//! The fuzz targets: one function per reader of user input, shared by the cargo-fuzz
//! targets (`fuzz/fuzz_targets/`) and the stable property test (`tests/fuzz.rs`).
//!
//! Each target decodes the bytes as the reader's caller would, calls the reader, and checks
//! its contract, panicking where it is broken: no panic inside the reader; on success a sane
//! result (finite values, strictly increasing time, consistent lengths, a value that reads
//! back as itself); on failure a non-empty message that names the file, and the line and
//! field where the reader promises them, or the argument for a command-line value.

use ris::study::store;
use ris::study::{Shard, StudySpec};
use ris::values;
use ris_calibrate::FreeResponseRecord;
use ris_calibrate::params::{apply_bounds, parse_fit, parse_noise, parse_window};
use ris_core::System;
use ris_core::record::{Record, Signal};

/// A fuzz target: checks the contract of one reader on one input.
pub type Target = fn(&[u8]);

/// Every target, by name (the names of `fuzz/fuzz_targets/`, of the corpus folders and of
/// the regression folders).
pub const ALL: [(&str, Target); 12] = [
    ("csv_record", csv_record),
    ("at2", at2),
    ("system_toml", system_toml),
    ("calibration_record", calibration_record),
    ("results_csv", results_csv),
    ("study_json", study_json),
    ("scales", scales),
    ("lists", lists),
    ("state", state),
    ("bounds", bounds),
    ("noise", noise),
    ("window", window),
];

/// A floor-motion record in CSV (`Record::parse` with a `.csv` name), from its bytes as
/// `Record::from_file` reads them.
pub fn csv_record(data: &[u8]) {
    record(data, "fuzz.csv");
}

/// A PEER AT2 record (`Record::parse` with an `.AT2` name).
pub fn at2(data: &[u8]) {
    record(data, "fuzz.AT2");
}

/// The system TOML (`System::from_toml_str`): a valid system writes a TOML that reads back
/// as the same system.
pub fn system_toml(data: &[u8]) {
    let name = "fuzz.toml";
    let Some(text) = decode(data, name) else {
        return;
    };
    match System::from_toml_str(&text, name) {
        Ok(sys) => {
            let again = sys.to_toml_commented();
            match System::from_toml_str(&again, name) {
                Ok(back) => assert_eq!(back, sys, "the system does not read back as itself"),
                Err(e) => panic!("the system's own TOML does not read back: {e}\n{again}"),
            }
        }
        Err(e) => check_core(&e, name, &text),
    }
}

/// The calibration record (`FreeResponseRecord::parse`, and `parse_with_cutoff` with a
/// cutoff picked from the input, valid or not).
pub fn calibration_record(data: &[u8]) {
    let name = "fuzz.csv";
    let Some(text) = decode(data, name) else {
        return;
    };
    let cutoffs = [5.0, 0.5, 500.0, 0.0, f64::NAN];
    let cutoff = cutoffs[data.len() % cutoffs.len()];
    for parsed in [
        FreeResponseRecord::parse(&text, name),
        FreeResponseRecord::parse_with_cutoff(&text, name, cutoff),
    ] {
        match parsed {
            Ok(rec) => check_free_response(&rec),
            Err(ris_calibrate::Error::Core(e)) => check_core(&e, name, &text),
            Err(ris_calibrate::Error::Invalid { field, message }) => {
                // a property of a whole column (its sampling) names the file
                assert_eq!(field, name, "{message}");
                assert!(!message.trim().is_empty());
            }
            Err(e) => panic!("unexpected error from the record reader: {e}"),
        }
    }
}

/// The study's `results.csv`, as read on resume (`store::parse`): every row read formats
/// to a line that reads back to the same line.
pub fn results_csv(data: &[u8]) {
    let name = "results.csv";
    // the store reads the file as UTF-8 text (`read_to_string`)
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match store::parse(text, name) {
        Ok((rows, torn)) => {
            assert_eq!(torn, !text.is_empty() && !text.ends_with('\n'));
            for r in &rows {
                let line = store::format_row(r);
                assert!(!line.contains('\n'), "a row wrote a line break: {line}");
                match store::parse_row(&line, name, 2) {
                    Ok(back) => assert_eq!(store::format_row(&back), line),
                    Err(e) => panic!("a row read does not read back: {e}\n{line}"),
                }
            }
        }
        Err(e) => check_study_error(&e, name, text),
    }
}

/// The study's `study.json` (`StudySpec::parse`): a spec read writes a JSON that reads back
/// as the same spec.
pub fn study_json(data: &[u8]) {
    let name = "study.json";
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match StudySpec::parse(text, name) {
        Ok(spec) => {
            let again = serde_json::to_string_pretty(&spec).expect("a spec serialises");
            match StudySpec::parse(&again, name) {
                Ok(back) => assert_eq!(back, spec, "the spec does not read back as itself"),
                Err(e) => panic!("the spec's own JSON does not read back: {e}"),
            }
        }
        Err(e) => check_study_error(&e, name, text),
    }
}

/// `--scales`: a comma list or a range start:stop:step; a range's values increase strictly
/// from start to stop.
pub fn scales(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match values::scales(text, "scales") {
        Ok(v) => {
            assert!(!v.is_empty());
            assert!(v.iter().all(|x| x.is_finite()), "{text}: {v:?}");
            let range: Vec<f64> = text
                .split(':')
                .filter_map(|s| s.trim().parse().ok())
                .collect();
            if let [start, stop, step] = range[..] {
                assert!(v.len() as f64 <= values::MAX_RANGE_VALUES + 1.0);
                assert!(
                    v.windows(2).all(|w| w[1] > w[0]),
                    "range '{text}' does not increase strictly"
                );
                let slack = 1e-6 * step.max(start.abs()).max(stop.abs());
                assert!((v[0] - start).abs() <= slack, "{text}: starts at {}", v[0]);
                assert!(v[v.len() - 1] <= stop + slack, "{text}: ends beyond stop");
            }
        }
        Err(e) => check_invalid(&e, "scales"),
    }
}

/// The comma lists (`--ex`, `--ey`, `--angles`, `--cabinets`), the pairs (`--ag`,
/// `--periods`) and `--shard`.
pub fn lists(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let items = text.split(',').count();
    match values::list(text, "ey") {
        Ok(v) => assert!(v.len() == items && v.iter().all(|x| x.is_finite())),
        Err(e) => check_invalid(&e, "ey"),
    }
    match values::usize_list(text, "cabinets") {
        Ok(v) => assert_eq!(v.len(), items),
        Err(e) => check_invalid(&e, "cabinets"),
    }
    match values::pair(text, "periods") {
        Ok(p) => assert!(items == 2 && p.iter().all(|x| x.is_finite())),
        Err(e) => check_invalid(&e, "periods"),
    }
    match Shard::parse(text) {
        Ok(s) => assert!(1 <= s.k && s.k <= s.n),
        Err(e) => check_invalid(&e, "shard"),
    }
}

/// `--state` and `--initial-state`: a JSON array of finite numbers.
pub fn state(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match values::vector(text, "state") {
        Ok(v) => assert!(v.iter().all(|x| x.is_finite())),
        Err(e) => check_invalid(&e, "state"),
    }
}

/// `--fit` (its first line) and `--bounds` (the rest, and the whole input on a fixed fit):
/// every parameter ends with a lower bound below its upper bound.
pub fn bounds(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let planks = 2 + data.len() % 8;
    let (fit, spec) = text.split_once('\n').unwrap_or((text, ""));
    let check = |params: &[ris_calibrate::params::Param], spec: &str| {
        let mut params = params.to_vec();
        match apply_bounds(&mut params, spec) {
            Ok(()) => assert!(
                params.iter().all(|p| p.lower < p.upper),
                "{spec}: {params:?}"
            ),
            Err(e) => check_calibrate_invalid(&e, "bounds"),
        }
    };
    match parse_fit(fit, planks) {
        Ok(params) => {
            assert!(!params.is_empty());
            for (k, p) in params.iter().enumerate() {
                assert!(params[..k].iter().all(|q| q.name != p.name), "{fit}");
                assert!(p.lower < p.upper);
            }
            check(&params, spec);
        }
        Err(e) => check_calibrate_invalid(&e, "fit"),
    }
    let every = "slope,radius,lip_radius,lip_slope,hertz_k,damping_law";
    check(&parse_fit(every, planks).expect("every parameter"), text);
}

/// `--noise`: channel=sigma pairs, each σ positive.
pub fn noise(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_noise(text) {
        Ok(given) => assert!(given.values().all(|s| *s > 0.0 && s.is_finite())),
        Err(e) => check_calibrate_invalid(&e, "noise"),
    }
}

/// `--window`: T0:T1 with T0 below T1.
pub fn window(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_window(text) {
        Ok((t0, t1)) => assert!(t0 < t1),
        Err(e) => check_calibrate_invalid(&e, "window"),
    }
}

/// A record read as `Record::from_file` reads a file called `name`.
fn record(data: &[u8], name: &str) {
    let Some(text) = decode(data, name) else {
        return;
    };
    match Record::parse(&text, name) {
        Ok(r) => check_record(&r),
        Err(e) => check_core(&e, name, &text),
    }
}

/// The text of `data` as the readers' files are decoded, or none after checking that the
/// UTF-8 error names the file and a line.
fn decode(data: &[u8], name: &str) -> Option<String> {
    match ris_core::error::decode_text(data.to_vec(), name) {
        Ok(text) => Some(text),
        Err(e) => {
            let lines = data.iter().filter(|b| **b == b'\n').count() + 1;
            match &e {
                ris_core::Error::Parse { path, line, .. } => {
                    assert!(path == name && (1..=lines).contains(line), "{e}");
                }
                other => panic!("unexpected decoding error: {other}"),
            }
            None
        }
    }
}

/// A record's promises: at least two samples, finite, time strictly increasing from t >= 0,
/// and finite accelerations when sampled on and between its samples.
fn check_record(r: &Record) {
    let n = r.len();
    assert!(n >= 2 && r.time.len() == r.accel.len(), "{n} samples");
    assert!(r.time.iter().all(|t| t.is_finite()), "non-finite time");
    assert!(r.accel.iter().flatten().all(|a| a.is_finite()));
    assert!(r.time[0] >= 0.0, "begins at {}", r.time[0]);
    if let Some(k) = r.time.windows(2).position(|w| !(w[1] > w[0])) {
        panic!(
            "time does not increase at sample {}: {} then {}",
            k + 2,
            r.time[k],
            r.time[k + 1]
        );
    }
    for k in 0..n - 1 {
        let mid = r.time[k] + 0.5 * (r.time[k + 1] - r.time[k]);
        for t in [r.time[k], mid] {
            let a = r.sample(t);
            assert!(
                a.iter().all(|x| x.is_finite()),
                "sample({t}) = {a:?} between samples {} and {}",
                k + 1,
                k + 2
            );
        }
    }
    assert!(r.duration().is_finite());
}

/// A calibration record's promises: its own record's, at least 16 samples, the record's
/// times, finite channels of the same length, finite configuration.
fn check_free_response(rec: &FreeResponseRecord) {
    check_record(&rec.input);
    assert_eq!(rec.time, rec.input.time);
    assert!(rec.time.len() >= 16);
    assert!(!rec.channels.is_empty());
    for (c, v) in &rec.channels {
        assert_eq!(v.len(), rec.time.len(), "{c:?}");
        assert!(v.iter().all(|x| x.is_finite()), "{c:?}");
    }
    for v in [rec.ex_m, rec.ey_m].into_iter().flatten() {
        assert!(v.is_finite(), "configuration value {v}");
    }
}

/// A reader's error: `name:LINE: field: message`, with the line inside the file (0 for the
/// whole file), or, for a property of the whole record, the file named as the field.
fn check_core(e: &ris_core::Error, name: &str, text: &str) {
    let lines = text.lines().count() + 1;
    match e {
        ris_core::Error::Parse {
            path,
            line,
            field,
            message,
        } => {
            assert_eq!(path, name, "{e}");
            assert!(*line <= lines, "line {line} of {lines}: {e}");
            assert!(
                !field.trim().is_empty() && !message.trim().is_empty(),
                "{e}"
            );
        }
        ris_core::Error::Invalid { field, message } => {
            assert_eq!(field, name, "{e}");
            assert!(!message.trim().is_empty(), "{e}");
        }
        other => panic!("unexpected error from a reader: {other}"),
    }
}

/// A study file's error: `name:LINE: field: message`.
fn check_study_error(e: &ris::Error, name: &str, text: &str) {
    let lines = text.split('\n').count();
    match e {
        ris::Error::Parse {
            path,
            line,
            field,
            message,
        } => {
            assert_eq!(path, name, "{e}");
            assert!(*line <= lines, "line {line} of {lines}: {e}");
            assert!(
                !field.trim().is_empty() && !message.trim().is_empty(),
                "{e}"
            );
        }
        other => panic!("unexpected error from a study file's reader: {other}"),
    }
}

/// A value parser's error names its argument.
fn check_invalid(e: &ris::Error, name: &str) {
    match e {
        ris::Error::Invalid { field, message } => {
            assert_eq!(field, name, "{e}");
            assert!(!message.trim().is_empty(), "{e}");
        }
        other => panic!("unexpected error from a value parser: {other}"),
    }
}

/// A calibration argument's error names its argument.
fn check_calibrate_invalid(e: &ris_calibrate::Error, name: &str) {
    match e {
        ris_calibrate::Error::Invalid { field, message } => {
            assert_eq!(field, name, "{e}");
            assert!(!message.trim().is_empty(), "{e}");
        }
        other => panic!("unexpected error from a calibration argument: {other}"),
    }
}

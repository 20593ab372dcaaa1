//! The stable-toolchain harness of the fuzz targets in `fuzz/targets.rs` (the cargo-fuzz
//! targets in `fuzz/fuzz_targets/` call the same functions): proptest drives every target
//! with unstructured input (bytes, printable text, soups of the formats' tokens) and with
//! structure-aware mutations of real inputs (the shipped records, the system TOML that
//! `ris system` writes, a small study's files, valid command-line values; fuzz/seeds/), and
//! every input in `fuzz/corpus-regressions/<target>/` is replayed through its target.
//!
//! Cases per target and kind: `PROPTEST_CASES` (default 384).

#[path = "../fuzz/targets.rs"]
mod targets;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Cases per target and kind of input when `PROPTEST_CASES` does not say.
const DEFAULT_CASES: u32 = 384;

/// What counts as a hang (libFuzzer's `-timeout=1`).
const HANG: Duration = Duration::from_secs(1);

/// Fragments of the formats, and numbers at the edges of what the readers accept.
const TOKENS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "0.01",
    "2",
    "16",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e-310",
    "5e-324",
    "1e-300",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "infinity",
    "1e400",
    "99999999999999999999",
    "18446744073709551616",
    "4294967296",
    "1D-3",
    "1.5E+2",
    "+",
    ".",
    "e",
    "",
    ",",
    ";",
    "\t",
    " ",
    "\n",
    "\r\n",
    "\r",
    "#",
    "\"",
    "'",
    "=",
    ":",
    "/",
    "[",
    "]",
    "{",
    "}",
    "\u{feff}",
    "é",
    "°",
    "\0",
    "t",
    "time",
    "ag",
    "ag_g",
    "agx",
    "agy",
    "agx_g",
    "agy_g",
    "ugx",
    "ugy",
    "ux",
    "uy",
    "theta",
    "ax_g",
    "ay_g",
    "NPTS=",
    "NPTS",
    "DT=",
    "DT",
    "SEC",
    "UNITS OF G",
    "CM/S/S",
    "cabinets",
    "ex_m",
    "ey_m",
    "input_interpolation",
    "cubic",
    "[bowl]",
    "[damping]",
    "[damping.law]",
    "[balls]",
    "lip = \"hertz\"",
    "model = \"per_bearing\"",
    "per_bearing_ns_per_m = [",
    "true",
    "false",
    "ok",
    "failed: ",
    "I",
    "II",
    "III",
    "\"grid\"",
    "\"scales\"",
    "\"shard\"",
    "null",
    "slope",
    "radius",
    "lip_radius",
    "lip_slope",
    "hertz_k",
    "damping_scale",
    "damping_law",
    "damping_plank",
    "damping_law.linear",
];

/// Numbers to put in place of a number of a real input.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1e308",
    "-1e308",
    "1e-310",
    "5e-324",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e400",
    "99999999999999999999",
    "1000",
    "1001",
    "0.5",
    "1e17",
    "-1e20",
    "2.5D-01",
    "",
];

/// The number of cases per target and kind.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

/// A runner for `cases()` cases that keeps no files (the regressions live in
/// fuzz/corpus-regressions/).
fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// The repository's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// The files of a directory, sorted (none if it does not exist).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    out.retain(|p| p.is_file());
    out.sort();
    out
}

/// The real inputs a target's mutations start from: fuzz/seeds/<target>/, the shipped
/// records in data/, and the TOML that `ris system` writes.
fn seeds(target: &str) -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = files(&root().join("fuzz/seeds").join(target))
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    let data = |name: &str| std::fs::read(root().join("data").join(name)).unwrap();
    match target {
        "csv_record" => out.push(data("surrogate_floor.csv")),
        "calibration_record" => {
            out.push(data("free_response_N1.csv"));
            out.push(data("free_response_N2.csv"));
        }
        "system_toml" => {
            use ris_core::system::{LipKind, OutputPoint};
            let mut hertz = ris_core::System::with_cabinets(4);
            hertz.bowl.lip = LipKind::Hertz;
            hertz.output_point = OutputPoint::CentreOfMass;
            for sys in [ris_core::System::default(), hertz] {
                out.push(sys.to_toml_commented().into_bytes());
            }
        }
        _ => {}
    }
    assert!(!out.is_empty(), "no seeds for {target}");
    out
}

/// One change to an input.
#[derive(Clone, Debug)]
enum Op {
    /// Put a token at a position.
    Insert(usize, usize),
    /// Remove up to 16 bytes from a position.
    Delete(usize, usize),
    /// Flip a bit.
    Flip(usize, u8),
    /// Replace a number (a run of digits, signs, points and exponents) by another.
    Number(usize, usize),
    /// Replace the value after a `=` (a TOML value, `# key = value`, `name=lo:hi`) by a
    /// number.
    Value(usize, usize),
    /// Repeat a line.
    RepeatLine(usize, usize),
    /// Remove a line.
    DeleteLine(usize),
    /// Swap two lines.
    SwapLines(usize, usize),
    /// Cut the input short.
    Truncate(usize),
}

/// Any one change, at any position (taken modulo the input's length); numbers and values
/// are replaced more often, since that is where the readers' edge cases are.
fn op() -> impl Strategy<Value = Op> {
    let at = any::<usize>();
    prop_oneof![
        1 => (at, 0..TOKENS.len()).prop_map(|(p, t)| Op::Insert(p, t)),
        1 => (at, 1usize..16).prop_map(|(p, n)| Op::Delete(p, n)),
        1 => (at, 0u8..8).prop_map(|(p, b)| Op::Flip(p, b)),
        3 => (at, 0..NUMBERS.len()).prop_map(|(p, t)| Op::Number(p, t)),
        3 => (at, 0..NUMBERS.len()).prop_map(|(p, t)| Op::Value(p, t)),
        1 => (at, 1usize..4).prop_map(|(p, n)| Op::RepeatLine(p, n)),
        1 => at.prop_map(Op::DeleteLine),
        1 => (at, at).prop_map(|(a, b)| Op::SwapLines(a, b)),
        1 => at.prop_map(Op::Truncate),
    ]
}

/// The spans of a text's numbers.
fn numbers(s: &[u8]) -> Vec<(usize, usize)> {
    let is_num = |b: u8| b.is_ascii_digit() || b".+-eEdD".contains(&b);
    let mut out = Vec::new();
    let mut k = 0;
    while k < s.len() {
        if s[k].is_ascii_digit() || (s[k] == b'.' || s[k] == b'-') {
            let start = k;
            while k < s.len() && is_num(s[k]) {
                k += 1;
            }
            if s[start..k].iter().any(u8::is_ascii_digit) {
                out.push((start, k));
            }
        }
        k += 1;
    }
    out
}

/// The spans of the values after each `=`: to the next blank, comment, comma or colon.
fn values(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (k, _) in s.iter().enumerate().filter(|(_, b)| **b == b'=') {
        let mut a = k + 1;
        while a < s.len() && s[a] == b' ' {
            a += 1;
        }
        let len = s[a..]
            .iter()
            .position(|b| b" \t\r\n#,:".contains(b))
            .unwrap_or(s.len() - a);
        out.push((a, a + len));
    }
    out
}

/// The spans of a text's lines (with their line ends).
fn lines(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (k, b) in s.iter().enumerate() {
        if *b == b'\n' {
            out.push((start, k + 1));
            start = k + 1;
        }
    }
    if start < s.len() {
        out.push((start, s.len()));
    }
    out
}

/// `seed` changed by `ops`.
fn mutate(seed: &[u8], ops: &[Op]) -> Vec<u8> {
    let mut s = seed.to_vec();
    for op in ops {
        let pos = |p: usize, len: usize| if len == 0 { 0 } else { p % (len + 1) };
        match *op {
            Op::Insert(p, t) => {
                let at = pos(p, s.len());
                s.splice(at..at, TOKENS[t].bytes());
            }
            Op::Delete(p, n) => {
                let at = pos(p, s.len());
                s.drain(at..(at + n).min(s.len()));
            }
            Op::Flip(p, b) if !s.is_empty() => {
                let at = p % s.len();
                s[at] ^= 1 << b;
            }
            Op::Number(p, t) => {
                let spans = numbers(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[p % spans.len()];
                    s.splice(a..b, NUMBERS[t].bytes());
                }
            }
            Op::Value(p, t) => {
                let spans = values(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[p % spans.len()];
                    s.splice(a..b, NUMBERS[t].bytes());
                }
            }
            Op::RepeatLine(p, n) => {
                let spans = lines(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[p % spans.len()];
                    let line = s[a..b].to_vec();
                    for _ in 0..n {
                        s.splice(b..b, line.iter().copied());
                    }
                }
            }
            Op::DeleteLine(p) => {
                let spans = lines(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[p % spans.len()];
                    s.drain(a..b);
                }
            }
            Op::SwapLines(x, y) => {
                let spans = lines(&s);
                if spans.len() > 1 {
                    let (i, j) = (x % spans.len(), y % spans.len());
                    let (i, j) = (i.min(j), i.max(j));
                    if i != j {
                        let (a, b) = (spans[i], spans[j]);
                        let mut t = s[..a.0].to_vec();
                        t.extend_from_slice(&s[b.0..b.1]);
                        t.extend_from_slice(&s[a.1..b.0]);
                        t.extend_from_slice(&s[a.0..a.1]);
                        t.extend_from_slice(&s[b.1..]);
                        s = t;
                    }
                }
            }
            Op::Truncate(p) => s.truncate(pos(p, s.len())),
            Op::Flip(..) => {}
        }
    }
    s
}

/// Unstructured input: bytes, printable text, or a soup of the formats' tokens.
fn unstructured() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..512),
        "[ -~\t\r\n]{0,256}".prop_map(String::into_bytes),
        proptest::collection::vec(0..TOKENS.len(), 0..48)
            .prop_map(|t| t.iter().flat_map(|k| TOKENS[*k].bytes()).collect()),
    ]
}

/// Runs `target` on `input`; an input that fails is kept in
/// `target/tmp/fuzz-failures/<name>` (shrinking leaves the smallest there) to be added to
/// fuzz/corpus-regressions/ once fixed.
fn run_one(name: &str, target: fn(&[u8]), input: &[u8]) {
    if let Err(panic) = std::panic::catch_unwind(|| target(input)) {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
        let _ = std::fs::create_dir_all(&dir);
        let _ = std::fs::write(dir.join(name), input);
        std::panic::resume_unwind(panic);
    }
}

/// Runs `target` on unstructured input and on mutations of its seeds.
fn drive(name: &str, target: fn(&[u8])) {
    let n = cases();
    runner()
        .run(&unstructured(), |input| {
            run_one(name, target, &input);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}, unstructured input: {e}"));
    let seeds = seeds(name);
    let mutated = (0..seeds.len(), proptest::collection::vec(op(), 1..6));
    runner()
        .run(&mutated, |(k, ops)| {
            run_one(name, target, &mutate(&seeds[k], &ops));
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}, mutated seeds: {e}"));
    // the seeds themselves are valid inputs
    for s in &seeds {
        target(s);
    }
    eprintln!(
        "{name}: {n} unstructured and {n} mutated cases over {} seeds",
        seeds.len()
    );
}

macro_rules! fuzz_tests {
    ($($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                drive(stringify!($name), targets::$name);
            }
        )*
    };
}

fuzz_tests!(
    csv_record,
    at2,
    system_toml,
    calibration_record,
    results_csv,
    study_json,
    scales,
    lists,
    state,
    bounds,
    noise,
    window,
);

/// Every input that found a bug passes its target now, within [`HANG`].
#[test]
fn regressions_replay_through_their_targets() {
    let dir = root().join("fuzz/corpus-regressions");
    let (mut replayed, mut failed) = (0, Vec::new());
    for entry in std::fs::read_dir(&dir).expect("fuzz/corpus-regressions") {
        let path = entry.unwrap().path();
        if !path.is_dir() {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let (_, target) = targets::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("fuzz/corpus-regressions/{name} names no target"));
        for file in files(&path) {
            let input = std::fs::read(&file).unwrap();
            let start = Instant::now();
            if std::panic::catch_unwind(|| target(&input)).is_err() {
                failed.push(file.display().to_string());
            } else if start.elapsed() > HANG {
                failed.push(format!("{} (took {:?})", file.display(), start.elapsed()));
            }
            replayed += 1;
        }
    }
    assert!(replayed > 0, "no regression inputs in {}", dir.display());
    assert!(failed.is_empty(), "regressions fail again: {failed:#?}");
    eprintln!("{replayed} regression inputs replayed");
}

/// The two harnesses cover the same targets.
#[test]
fn every_target_has_a_cargo_fuzz_target_and_seeds() {
    for (name, _) in targets::ALL {
        let file = root().join("fuzz/fuzz_targets").join(format!("{name}.rs"));
        let text =
            std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        assert!(
            text.contains(&format!("targets::{name}(")),
            "{}",
            file.display()
        );
        assert!(!seeds(name).is_empty());
    }
}

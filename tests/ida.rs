//! `ris ida` and `ris synth` end to end: shards merged equal a single run; a resumed run
//! equals an uninterrupted one, and so does one killed by SIGKILL and rerun at once; no
//! rotation without eccentricity before impact; the committed surrogate is exactly what its
//! documented command makes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn ris(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(args)
        .output()
        .expect("run ris");
    assert!(
        out.status.success(),
        "ris {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ris-ida-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// results.csv keyed by point, without the wall time (the only field that may differ).
fn results(dir: &Path) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let key = f[..6].join(",");
            let mut rest: Vec<&str> = f[6..].to_vec();
            rest.remove(10); // wall_s
            (key, rest.join(","))
        })
        .collect()
}

const GRID: [&str; 10] = [
    "--cabinets",
    "1,2",
    "--ey",
    "0,0.24",
    "--angles",
    "0",
    "--scales",
    "0.55:0.75:0.1",
    "--no-plots",
    "--threads",
];

#[test]
fn shards_merged_equal_a_single_run() {
    let whole = tmp("whole");
    let mut args: Vec<&str> = vec!["ida"];
    args.extend(GRID);
    args.push("2");
    let w = whole.to_str().unwrap();
    ris(&[args.clone(), vec!["--out", w]].concat());
    let dirs: Vec<PathBuf> = (1..=3).map(|k| tmp(&format!("shard{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        let shard = format!("{}/3", k + 1);
        ris(&[
            args.clone(),
            vec!["--shard", &shard, "--out", d.to_str().unwrap()],
        ]
        .concat());
    }
    let merged = tmp("merged");
    let mut m = vec!["ida", "merge"];
    let ds: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
    m.extend(ds.iter().map(String::as_str));
    m.extend(["--out", merged.to_str().unwrap()]);
    ris(&m);
    assert_eq!(results(&merged), results(&whole));
    assert_eq!(results(&whole).len(), 12);
    assert_eq!(
        std::fs::read_to_string(merged.join("performance.csv")).unwrap(),
        std::fs::read_to_string(whole.join("performance.csv")).unwrap()
    );
    // a shard missing is an error
    let bad = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args([
            "ida",
            "merge",
            &ds[0],
            &ds[1],
            "--out",
            tmp("bad").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("missing"));
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    let a = tmp("a");
    let b = tmp("b");
    let mut args: Vec<&str> = vec!["ida"];
    args.extend(GRID);
    args.push("1");
    ris(&[args.clone(), vec!["--out", a.to_str().unwrap()]].concat());
    ris(&[args.clone(), vec!["--out", b.to_str().unwrap()]].concat());
    // interrupt b: keep the header and 5 results, and a torn line
    let text = std::fs::read_to_string(b.join("results.csv")).unwrap();
    let mut kept: Vec<&str> = text.lines().take(6).collect();
    let torn = &text.lines().nth(8).unwrap()[..20];
    kept.push(torn);
    std::fs::write(b.join("results.csv"), kept.join("\n")).unwrap();
    let out = ris(&[args.clone(), vec!["--out", b.to_str().unwrap()]].concat());
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["points_resumed"], 5);
    assert_eq!(v["points_run"], 7);
    assert_eq!(results(&b), results(&a));
    // a different study in the same directory is refused
    let other = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args([
            "ida",
            "--cabinets",
            "4",
            "--scales",
            "0.5",
            "--out",
            b.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!other.status.success());
    // and so is the same grid with other physics (a stiffer bowl)
    let other = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(
            [
                args.clone(),
                vec!["--slope", "0.2", "--out", b.to_str().unwrap()],
            ]
            .concat(),
        )
        .output()
        .unwrap();
    assert!(!other.status.success());
    assert!(
        String::from_utf8_lossy(&other.stderr).contains("different study"),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
}

#[test]
fn without_eccentricity_there_is_no_rotation_before_impact() {
    let d = tmp("sym");
    ris(&[
        "ida",
        "--cabinets",
        "1,2,4,8",
        "--ey",
        "0",
        "--angles",
        "0,90",
        "--scales",
        "0.3:0.7:0.2",
        "--no-plots",
        "--out",
        d.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(d.join("results.csv")).unwrap();
    let mut checked = 0;
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let theta: f64 = f[8].parse().unwrap();
        let impact = f[9] == "true";
        if !impact {
            assert!(
                theta < 1e-12,
                "rotation {theta} without eccentricity or impact: {l}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 16, "{checked}");
}

#[test]
fn failed_runs_are_recorded_and_make_the_exit_status_fail() {
    let d = tmp("fail");
    let args = [
        "ida",
        "--cabinets",
        "1",
        "--ey",
        "0",
        "--angles",
        "0",
        "--scales",
        "0.5,0.6",
        "--max-steps",
        "40",
        "--no-plots",
        "--out",
        d.to_str().unwrap(),
    ];
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(args)
        .output()
        .unwrap();
    assert!(!out.status.success(), "2 failed runs, yet exit status 0");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("2 of 2 runs failed"), "{stderr}");
    // the summary line is still printed, and the rows are written with their reason
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"failed\":2"));
    let text = std::fs::read_to_string(d.join("results.csv")).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert!(r.contains("40 steps"), "{r}");
    }
    // shards with failed runs: each shard and their merge fail, with everything written
    let mut shards = Vec::new();
    for k in 1..=2 {
        let dir = tmp(&format!("fail-shard{k}"));
        let shard = format!("{k}/2");
        let mut a: Vec<&str> = args[..args.len() - 2].to_vec();
        a.extend(["--shard", &shard, "--out", dir.to_str().unwrap()]);
        let out = Command::new(env!("CARGO_BIN_EXE_ris"))
            .args(&a)
            .output()
            .unwrap();
        assert!(!out.status.success());
        shards.push(dir);
    }
    let merged = tmp("fail-merged");
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(["ida", "merge"])
        .args(&shards)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(
        !out.status.success(),
        "merge of failed runs, yet exit status 0"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("2 of 2 merged runs failed"), "{stderr}");
    assert_eq!(results(&merged).len(), 2);
}

#[test]
fn the_committed_surrogate_is_what_its_command_makes() {
    let dir = tmp("synth");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("surrogate_floor.csv");
    ris(&[
        "synth",
        "floor",
        "--seed",
        "2026",
        "--duration",
        "30",
        "--dt",
        "0.01",
        "--impact-at",
        "0.675",
        "--calibrate-cabinets",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let committed = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/surrogate_floor.csv"
    ))
    .unwrap();
    let made = std::fs::read_to_string(&out).unwrap();
    let strip = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with("# Made by"))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&made), strip(&committed));
    assert!(committed.contains("# Made by: ris synth floor --seed 2026"));
}

#[test]
fn a_study_killed_with_sigkill_resumes_at_once() {
    // 160 runs of N = 8 on one thread: long enough to be killed in the middle
    let grid = [
        "ida",
        "--cabinets",
        "8",
        "--ey",
        "0,0.12,0.24,0.36",
        "--angles",
        "0,90",
        "--threads",
        "1",
        "--no-plots",
    ];
    let (killed, whole) = (tmp("killed"), tmp("unkilled"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(grid)
        .args(["--out", killed.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let rows = || {
        std::fs::read_to_string(killed.join("results.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    let start = std::time::Instant::now();
    while rows() < 5 && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no destructor runs, the lock file stays behind
    child.wait().unwrap();
    assert!(killed.join(".ris-lock").exists());
    let out = ris(&[&grid[..], &["--out", killed.to_str().unwrap()]].concat());
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let resumed = v["points_resumed"].as_u64().unwrap();
    assert!(resumed >= 5 && v["points_run"].as_u64().unwrap() > 0, "{v}");
    ris(&[&grid[..], &["--out", whole.to_str().unwrap()]].concat());
    assert_eq!(results(&killed), results(&whole));
}

#[test]
fn a_bad_base_system_is_refused_before_the_directory_is_claimed() {
    let d = tmp("badsys");
    let mut args: Vec<&str> = vec!["ida"];
    args.extend(GRID);
    args.push("1");
    args.extend(["--out", d.to_str().unwrap()]);
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args([&args[..], &["--slope", "-1"]].concat())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("slope"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!d.join("study.json").exists());
    // the corrected rerun is the study's first run
    let v: serde_json::Value = serde_json::from_str(ris(&args).trim()).unwrap();
    assert_eq!(v["points_resumed"], 0);
}

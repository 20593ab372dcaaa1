//! The `ris` program end to end: each subcommand on good input, and clear errors on bad.

use std::path::PathBuf;
use std::process::Command;

fn ris(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(args)
        .output()
        .expect("run ris");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ris-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn simulate_free_response_prints_peaks_and_writes_history() {
    let h = tmp("h.csv");
    let (ok, out, err) = ris(&[
        "simulate",
        "--free-response",
        "--cabinets",
        "2",
        "--angle",
        "90",
        "--duration",
        "6",
        "--history",
        h.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.lines().count(), 1, "one JSON line");
    let v = json(&out);
    for k in [
        "a_max_g",
        "d_max_m",
        "theta_max_rad",
        "impact",
        "steps",
        "rejected",
        "rhs_evals",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    let d = v["d_max_m"].as_f64().unwrap();
    assert!((0.12..0.14).contains(&d), "d_max {d}");
    assert!(v["a_max_g"].as_f64().unwrap() < 0.13);
    assert_eq!(v["impact"], false);
    let text = std::fs::read_to_string(&h).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 18 + 4);
    assert_eq!(header[0], "t_s");
    assert_eq!(header[header.len() - 1], "a2y_g");
    assert_eq!(lines.count(), 1201);
}

#[test]
fn simulate_reads_csv_and_reports_impacts() {
    let rec = tmp("big.csv");
    // a strong 0.5 Hz sine: drives the array into the lip
    let mut s = String::from("t,ag_g\n");
    for k in 0..=1000 {
        let t = k as f64 * 0.01;
        s += &format!("{t},{}\n", 0.25 * (std::f64::consts::PI * t).sin());
    }
    std::fs::write(&rec, s).unwrap();
    let (ok, out, err) = ris(&[
        "simulate",
        "--record",
        rec.to_str().unwrap(),
        "--cabinets",
        "1",
    ]);
    assert!(ok, "{err}");
    let v = json(&out);
    assert_eq!(v["impact"], true, "{v}");
    assert!(v["first_impact_time_s"].as_f64().unwrap() > 0.0);
    assert!(v["a_max_g"].as_f64().unwrap() > 0.3);
}

#[test]
fn rhs_matches_a_hand_computed_point() {
    // at rest in the centre, ü = −ü_g and the balls do not move
    let state = format!("[{}]", vec!["0"; 18].join(","));
    let (ok, out, err) = ris(&["rhs", "--state", &state, "--ag", "1.5,-2", "--ey", "0"]);
    assert!(ok, "{err}");
    let v: Vec<f64> = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v.len(), 18);
    assert!((v[3] + 1.5).abs() < 1e-14 && (v[4] - 2.0).abs() < 1e-14);
    // the Jacobian of a spherical-region restoring force: ∂ü/∂u = −g/(2R) at the centre…
    let (ok, out, _) = ris(&["rhs", "--state", &state, "--ey", "0", "--jacobian"]);
    assert!(ok);
    let j: Vec<Vec<f64>> = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(j.len(), 18);
    // …with balls held at the centre the upper bowls alone restore: ∂ü/∂u = −g/(2R)
    let expect = -9.81 / (2.0 * 0.127);
    assert!((j[3][0] - expect).abs() < 1e-9, "{}", j[3][0]);
}

#[test]
fn system_prints_a_toml_that_round_trips_through_simulate() {
    let (ok, out, _) = ris(&["system", "--cabinets", "4", "--ey", "0.24"]);
    assert!(ok);
    assert!(out.contains("cabinets = 4") && out.contains("ey_m = 0.24"));
    let f = tmp("four.toml");
    std::fs::write(&f, &out).unwrap();
    let (ok, out, err) = ris(&[
        "simulate",
        "--system",
        f.to_str().unwrap(),
        "--free-response",
        "--duration",
        "2",
    ]);
    assert!(ok, "{err}");
    assert_eq!(json(&out)["cabinets"], 4);
}

#[test]
fn bad_input_is_a_clear_error() {
    let bad = tmp("bad.csv");
    std::fs::write(&bad, "t,ag\n0,0\n0.01,1\n0.01,2\n").unwrap();
    let (ok, _, err) = ris(&["simulate", "--record", bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("bad.csv:4: t: repeated time"), "{err}");
    let (ok, _, err) = ris(&["simulate", "--free-response", "--ey", "0.7"]);
    assert!(!ok && err.contains("ey_m"), "{err}");
    let (ok, _, err) = ris(&["rhs", "--state", "[1,2]"]);
    assert!(!ok && err.contains("needs 18 values"), "{err}");
    let (ok, _, err) = ris(&["simulate", "--record", "/nonexistent/x.AT2"]);
    assert!(!ok && err.contains("/nonexistent/x.AT2"), "{err}");
    let toml = tmp("bad.toml");
    std::fs::write(&toml, "cabinets = 2\n[bowl]\nslope = -1\n").unwrap();
    let (ok, _, err) = ris(&["system", "--system", toml.to_str().unwrap()]);
    assert!(!ok && err.contains("bad.toml:3: bowl.slope"), "{err}");
    let (ok, _, _) = ris(&["simulate"]);
    assert!(!ok, "a record or --free-response is required");
}

#[test]
fn a_failed_run_says_where_and_keeps_its_history() {
    let h = tmp("fail.csv");
    let (ok, _, err) = ris(&[
        "simulate",
        "--record",
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/surrogate_floor.csv"),
        "--so",
        "1e6",
        "--max-steps",
        "3500",
        "--history",
        h.to_str().unwrap(),
        "--method",
        "radau5",
    ]);
    assert!(!ok);
    assert!(
        err.contains("radau5") && err.contains("t = ") && err.contains("bearing"),
        "{err}"
    );
    assert!(err.contains("history up to the failure"), "{err}");
    let rows = std::fs::read_to_string(&h).unwrap().lines().count();
    assert!(rows > 100, "{rows} history rows kept");
}

#[test]
fn every_method_runs_from_the_command_line() {
    for m in ["dopri5", "radau5", "rodas", "auto"] {
        let (ok, out, err) = ris(&[
            "simulate",
            "--free-response",
            "--duration",
            "3",
            "--method",
            m,
            "--kinks",
            "off",
        ]);
        assert!(ok, "{m}: {err}");
        let v = json(&out);
        assert!(
            v["method"]
                .as_str()
                .unwrap()
                .starts_with(if m == "rodas" { "rodas4" } else { m }),
            "{v}"
        );
    }
}

#[test]
fn the_kink_flags_reach_the_run_and_bad_values_name_the_flag() {
    let run = |k: &str| {
        let (ok, out, err) = ris(&[
            "simulate",
            "--free-response",
            "--duration",
            "4",
            "--kink-error",
            k,
        ]);
        assert!(ok, "{err}");
        json(&out)
    };
    let (bounded, exact) = (run("0.1"), run("0"));
    assert_eq!(bounded["kink_error"], 0.1);
    assert_eq!(exact["kink_error"], 0.0);
    assert!(
        bounded["rejected"].as_u64() < exact["rejected"].as_u64(),
        "{bounded} {exact}"
    );
    for (flag, bad) in [
        ("--kink-error", "-1"),
        ("--kink-error", "inf"),
        ("--kink-redo-error", "-1"),
    ] {
        let arg = format!("{flag}={bad}");
        let (ok, _, err) = ris(&["simulate", "--free-response", &arg]);
        assert!(!ok && err.contains(flag), "{flag} {bad}: {err}");
    }
}

#[test]
fn bench_rhs_prints_one_json_line_with_both_models() {
    let (ok, out, err) = ris(&[
        "bench",
        "rhs",
        "--cabinets",
        "2",
        "--seconds",
        "0.01",
        "--states",
        "8",
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.trim().lines().count(), 1, "{out}");
    let j = json(&out);
    for key in [
        "compiled_rhs_ns",
        "generic_rhs_ns",
        "compiled_jacobian_ns",
        "generic_jacobian_ns",
        "compiled_portable_rhs_ns",
        "bowl_kernel_floor_ns",
    ] {
        let v = j[key].as_f64().unwrap_or_else(|| panic!("{key}: {out}"));
        assert!(v > 0.0 && v.is_finite(), "{key} = {v}");
    }
    let code = j["compiled_code"].as_str().unwrap();
    assert!(["avx512", "avx2", "portable"].contains(&code), "{code}");
    // the AVX2 copy is timed exactly when the best code is the AVX-512VL one
    assert_eq!(
        j["compiled_avx2_rhs_ns"].is_f64(),
        code == "avx512",
        "{out}"
    );
    // where the lane code runs, the any-N model is timed beside the unrolled one
    let lanes = code != "portable";
    assert_eq!(j["any_n_over_unrolled_rhs"].is_f64(), lanes, "{out}");
    assert_eq!(j["compiled_model"], "compiled", "{out}");
    // N = 3 has the any-N model only, N = 13 the generic model only
    let bench = |n: &str| {
        let args = [
            "bench",
            "rhs",
            "--cabinets",
            n,
            "--seconds",
            "0.01",
            "--states",
            "4",
        ];
        let (ok, out, err) = ris(&args);
        assert!(ok, "{err}");
        json(&out)
    };
    let j = bench("3");
    assert_eq!(j["compiled_model"], "compiled-any", "{j}");
    assert!(j["compiled_rhs_ns"].as_f64().unwrap() > 0.0, "{j}");
    assert!(
        j["compiled_code"].is_null() && j["any_n_over_unrolled_rhs"].is_null(),
        "{j}"
    );
    assert_eq!(j["any_n_rhs_ns"].is_f64(), lanes, "{j}");
    let j = bench("13");
    assert!(
        j["compiled_rhs_ns"].is_null() && j["any_n_rhs_ns"].is_null(),
        "{j}"
    );
    assert!(j["generic_rhs_ns"].as_f64().unwrap() > 0.0);
}

#[test]
fn an_absurd_floor_motion_stops_at_once_saying_where() {
    // one sample of 1e9 m/s² throws the balls far out of the bowl: the run stops at the
    // first step that leaves it, not after the step budget
    let rec = tmp("absurd.csv");
    std::fs::write(&rec, "t,ag\n0,0\n0.01,1e9\n0.02,0\n").unwrap();
    let start = std::time::Instant::now();
    let (ok, _, err) = ris(&[
        "simulate",
        "--record",
        rec.to_str().unwrap(),
        "--duration",
        "0.05",
    ]);
    assert!(!ok);
    assert!(start.elapsed().as_secs_f64() < 5.0, "{:?}", start.elapsed());
    assert!(err.contains("left the model's domain at t = "), "{err}");
    assert!(err.contains("the ball of bearing 1 is r = "), "{err}");
    // the record itself was suspect: its peak is named before the run
    assert!(
        err.contains("sample 2 (t = 0.01 s) has |ü_g| = 1.0000e9 m/s²"),
        "{err}"
    );
}

#[test]
fn a_run_past_its_step_budget_fails_naming_it() {
    let (ok, _, err) = ris(&["simulate", "--free-response", "--max-steps", "100"]);
    assert!(!ok);
    assert!(err.contains("more than 100 steps before t = "), "{err}");
}

/// The shipped two-cabinet example with unequal cabinets.
fn two_unequal() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/data/systems/two_unequal.toml").to_string()
}

#[test]
fn cabinets_listed_one_by_one_run_and_are_written_back() {
    let sys = two_unequal();
    let (ok, out, err) = ris(&["system", "--system", &sys]);
    assert!(ok, "{err}");
    assert_eq!(
        out.lines().filter(|l| l.starts_with("[[cabinet]]")).count(),
        2
    );
    assert!(
        out.contains("mass_kg = 1100.0") && out.contains("ey_m = 0.15"),
        "{out}"
    );
    let f = tmp("two_back.toml");
    std::fs::write(&f, &out).unwrap();
    let run = |system: &str| {
        let (ok, out, err) = ris(&[
            "simulate",
            "--system",
            system,
            "--free-response",
            "--duration",
            "5",
        ]);
        assert!(ok, "{err}");
        json(&out)
    };
    let (a, b) = (run(&sys), run(f.to_str().unwrap()));
    assert_eq!(a["cabinets"], 2);
    assert_eq!(a["d_max_m"], b["d_max_m"]);
    // the mass-weighted mean eccentricity labels the run
    let ey = a["ey_m"].as_f64().unwrap();
    assert!(
        (ey - (1100.0 * -0.2 + 400.0 * 0.15) / 1500.0).abs() < 1e-12,
        "{ey}"
    );
    // the pair's unequal masses turn it
    assert!(a["theta_max_rad"].as_f64().unwrap() > 1e-4, "{a}");
    // at rest in the centre, ü = −ü_g whatever the masses
    let state = format!("[{}]", ["0"; 18].join(","));
    let (ok, out, err) = ris(&["rhs", "--system", &sys, "--state", &state, "--ag", "1.5,-2"]);
    assert!(ok, "{err}");
    let v: Vec<f64> = serde_json::from_str(out.trim()).unwrap();
    assert!(
        (v[3] + 1.5).abs() < 1e-14 && (v[4] - 2.0).abs() < 1e-14,
        "{v:?}"
    );
}

#[test]
fn lists_of_n_or_eccentricity_with_listed_cabinets_are_refused() {
    let sys = two_unequal();
    for (flag, value) in [("--cabinets", "3"), ("--ex", "0.1"), ("--ey", "0.2")] {
        let (ok, _, err) = ris(&["simulate", "--system", &sys, "--free-response", flag, value]);
        assert!(
            !ok && err.contains(flag) && err.contains("one by one"),
            "{err}"
        );
        let out = tmp(&format!("refused{flag}"));
        let (ok, _, err) = ris(&[
            "ida",
            "--system",
            &sys,
            flag,
            value,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            !ok && err.contains(flag) && err.contains("one by one"),
            "{err}"
        );
        assert!(!out.join("study.json").exists());
    }
    // without the lists the study keeps the array: one N, its mean eccentricity
    let out = tmp("listed-ida");
    let (ok, _, err) = ris(&[
        "ida",
        "--system",
        &sys,
        "--scales",
        "0.5,1",
        "--angles",
        "0",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(results.lines().count(), 3, "{results}");
    let header: Vec<&str> = results.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = results.lines().nth(1).unwrap().split(',').collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("cabinets"), "2");
    let ey: f64 = col("ey_m").parse().unwrap();
    assert!((ey + 0.16 / 1.5).abs() < 1e-9, "{ey}");
}

#[test]
fn a_free_response_of_listed_cabinets_calibrates_on_its_system_file() {
    let sys = two_unequal();
    let rec = tmp("two_unequal_free.csv");
    let (ok, _, err) = ris(&[
        "synth",
        "free-response",
        "--system",
        &sys,
        "--slope",
        "0.1",
        "--duration",
        "4",
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&rec).unwrap();
    assert!(
        text.contains("# cabinets = 2") && !text.contains("# ey_m"),
        "{text:.300}"
    );
    let fit = |extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--record",
            rec.to_str().unwrap(),
            "--system",
            &sys,
        ];
        args.extend(["--fit", "slope", "--max-iterations", "20"]);
        args.extend(extra);
        ris(&args)
    };
    let (ok, out, err) = fit(&[]);
    assert!(ok, "{err}");
    let slope = json(&out)["fitted"]["slope"].as_f64();
    assert!(slope.is_some_and(|s| (s - 0.1).abs() < 1e-3), "{out}");
    let (ok, _, err) = fit(&["--cabinets", "2"]);
    assert!(
        !ok && err.contains("--cabinets") && err.contains("one by one"),
        "{err}"
    );
    // a record whose eccentricity line disagrees with the file names the line
    let lined = tmp("two_unequal_ey.csv");
    std::fs::write(&lined, format!("# ey_m = 0.12\n{text}")).unwrap();
    let mut args = vec![
        "calibrate",
        "--record",
        lined.to_str().unwrap(),
        "--system",
        &sys,
    ];
    args.extend(["--fit", "slope"]);
    let (ok, _, err) = ris(&args);
    assert!(
        !ok && err.contains("record.ey_m") && err.contains("disagrees"),
        "{err}"
    );
}

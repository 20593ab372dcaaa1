//! ris-calibrate end to end: synthetic free-response records with known parameters are
//! fitted back — exactly when noise-free, inside the reported intervals when noisy (and
//! with near-nominal coverage over many seeds), within bounds, jointly across N, with
//! missing channels, from a displacement input — and the sensitivity Jacobian agrees with
//! finite differences of whole runs.

use ris_calibrate::params::{apply_bounds, parse_fit};
use ris_calibrate::residuals::respond;
use ris_calibrate::synth::{SynthSpec, free_response};
use ris_calibrate::{
    Channel, FitSettings, FreeResponseRecord, JacobianSource, Problem, Report, StartFrom, Status,
    fit,
};
use ris_core::System;
use ris_core::integrate::Tolerances;
use ris_core::record::Interpolation;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

const SLOPE: f64 = 0.097;
const DAMPING: f64 = 1.15;

fn truth(n: usize) -> System {
    let mut s = System::with_cabinets(n);
    s.bowl.slope = SLOPE;
    s.damping.scale = DAMPING;
    s
}

/// The starting point of every fit: the paper's system (slope 0.095, damping scale 1).
fn start(n: usize) -> System {
    System::with_cabinets(n)
}

fn spec(seed: u64, duration_s: f64) -> SynthSpec {
    SynthSpec {
        duration_s,
        seed,
        ..SynthSpec::default()
    }
}

fn nominal_noise() -> BTreeMap<Channel, f64> {
    let s = SynthSpec::default();
    BTreeMap::from([
        (Channel::Ux, s.noise_disp_m),
        (Channel::Uy, s.noise_disp_m),
        (Channel::Theta, s.noise_rot_rad),
        (Channel::AxG, s.noise_acc_g),
        (Channel::AyG, s.noise_acc_g),
    ])
}

fn fit_one(rec: FreeResponseRecord, n: usize, list: &str, bounds: &str) -> Report {
    let problem = Problem::new(rec, start(n), None, &BTreeMap::new()).unwrap();
    let mut params = parse_fit(list, n + 1).unwrap();
    apply_bounds(&mut params, bounds).unwrap();
    fit(&[problem], &params, &FitSettings::default()).unwrap()
}

fn inside(r: &Report, name: &str, v: f64) -> bool {
    let [lo, hi] = r.ci95[name];
    lo <= v && v <= hi
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

#[test]
fn noise_free_records_give_back_the_truth() {
    for n in [1, 2] {
        let clean = SynthSpec {
            noise_disp_m: 0.0,
            noise_rot_rad: 0.0,
            noise_acc_g: 0.0,
            ..spec(1, 8.0)
        };
        let rec = free_response(&truth(n), &clean).unwrap();
        // noise-free channels: weigh them by the nominal sensor noise
        let problem = Problem::new(rec, start(n), None, &nominal_noise()).unwrap();
        let params = parse_fit("slope,damping_scale", n + 1).unwrap();
        let settings = FitSettings {
            tol: Tolerances::new(1e-10, 1e-13),
            ..FitSettings::default()
        };
        let r = fit(&[problem], &params, &settings).unwrap();
        assert_eq!(r.status, Status::Converged, "N = {n}: {}", r.reason);
        let es = (r.fitted["slope"] / SLOPE - 1.0).abs();
        let ed = (r.fitted["damping_scale"] / DAMPING - 1.0).abs();
        assert!(
            es < 1e-4 && ed < 1e-4,
            "N = {n}: slope err {es:.1e}, damping err {ed:.1e}"
        );
    }
}

#[test]
fn the_data_records_are_fitted_within_their_intervals() {
    let mut problems = Vec::new();
    for n in [1, 2] {
        let rec = FreeResponseRecord::from_file(&data(&format!("free_response_N{n}.csv"))).unwrap();
        assert_eq!(rec.cabinets, Some(n));
        let r = fit_one(rec.clone(), n, "slope,damping_scale", "");
        assert_eq!(r.status, Status::Converged, "N = {n}: {}", r.reason);
        assert!(inside(&r, "slope", SLOPE), "N = {n}: {:?}", r.ci95);
        assert!(
            inside(&r, "damping_scale", DAMPING),
            "N = {n}: {:?}",
            r.ci95
        );
        assert!(
            (0.9..1.1).contains(&r.chi2_reduced),
            "N = {n}: χ² {}",
            r.chi2_reduced
        );
        problems.push(Problem::new(rec, start(n), None, &BTreeMap::new()).unwrap());
    }
    // jointly: one bowl and one damping factor for both arrays, tighter than either alone
    let params = parse_fit("slope,damping_scale", 3).unwrap();
    let joint = fit(&problems, &params, &FitSettings::default()).unwrap();
    assert_eq!(joint.status, Status::Converged, "{}", joint.reason);
    assert!(inside(&joint, "slope", SLOPE), "{:?}", joint.ci95);
    assert!(inside(&joint, "damping_scale", DAMPING), "{:?}", joint.ci95);
    assert_eq!(joint.rms.len(), 2);
    let alone = fit_one(problems[0].record.clone(), 1, "slope,damping_scale", "");
    assert!(joint.stderr["slope"] < alone.stderr["slope"]);
}

#[test]
fn the_intervals_cover_the_truth_about_95_percent_of_the_time() {
    let seeds = 24;
    let mut hits = [0usize; 2];
    let mut z2 = [0.0f64; 2];
    for seed in 0..seeds {
        let rec = free_response(&truth(1), &spec(1000 + seed, 6.0)).unwrap();
        let r = fit_one(rec, 1, "slope,damping_scale", "");
        assert_eq!(r.status, Status::Converged, "seed {seed}: {}", r.reason);
        for (k, (name, v)) in [("slope", SLOPE), ("damping_scale", DAMPING)]
            .iter()
            .enumerate()
        {
            hits[k] += inside(&r, name, *v) as usize;
            z2[k] += ((r.fitted[*name] - v) / r.stderr[*name]).powi(2);
        }
    }
    for k in 0..2 {
        let coverage = hits[k] as f64 / seeds as f64;
        let mean_z2 = z2[k] / seeds as f64;
        // 24 draws at p = 0.95: P(coverage < 0.83) ≈ 0.6%; E z² = 1
        assert!(coverage >= 0.83, "parameter {k}: coverage {coverage:.2}");
        assert!(
            (0.4..2.0).contains(&mean_z2),
            "parameter {k}: mean z² {mean_z2:.2}"
        );
    }
}

#[test]
fn bounds_hold_when_the_truth_lies_outside_them() {
    let rec = FreeResponseRecord::from_file(&data("free_response_N1.csv")).unwrap();
    let r = fit_one(
        rec,
        1,
        "slope,damping_scale",
        "slope=0.05:0.09,damping_scale=:1.1",
    );
    assert!(r.fitted["slope"] <= 0.09 + 1e-12, "{:?}", r.fitted);
    assert!(r.fitted["damping_scale"] <= 1.1 + 1e-12, "{:?}", r.fitted);
    assert!(
        r.at_bound.contains(&"slope".to_string()),
        "{:?}",
        r.at_bound
    );
    assert!((r.fitted["slope"] - 0.09).abs() < 1e-9);
}

#[test]
fn a_record_missing_channels_still_fits() {
    let mut rec = FreeResponseRecord::from_file(&data("free_response_N1.csv")).unwrap();
    rec.channels
        .retain(|(c, _)| matches!(c, Channel::Uy | Channel::AyG));
    let r = fit_one(rec, 1, "slope,damping_scale", "");
    assert_eq!(r.status, Status::Converged, "{}", r.reason);
    assert!(inside(&r, "slope", SLOPE), "{:?}", r.ci95);
    assert!(inside(&r, "damping_scale", DAMPING), "{:?}", r.ci95);
    assert_eq!(r.rms.values().next().unwrap().len(), 2);
}

#[test]
fn a_displacement_input_is_differentiated_and_fits() {
    // the table displacement that the logged acceleration integrates to (exactly: the
    // input is linear between samples), as a ugx, ugy record
    let rec = free_response(&truth(1), &spec(5, 8.0)).unwrap();
    let t = &rec.time;
    let dt = t[1] - t[0];
    let (mut u, mut v) = ([0.0f64; 2], [0.0f64; 2]);
    let mut text = String::from("# cabinets = 1\n# ey_m = 0.122\nt,ugx,ugy,uy,ay_g\n");
    let uy = rec.channel(Channel::Uy).unwrap();
    let ay = rec.channel(Channel::AyG).unwrap();
    for k in 0..t.len() {
        text += &format!("{},{:e},{:e},{:e},{:e}\n", t[k], u[0], u[1], uy[k], ay[k]);
        if k + 1 < t.len() {
            let (a0, a1) = (rec.input.accel[k], rec.input.accel[k + 1]);
            for c in 0..2 {
                u[c] += v[c] * dt + dt * dt * (2.0 * a0[c] + a1[c]) / 6.0;
                v[c] += 0.5 * dt * (a0[c] + a1[c]);
            }
        }
    }
    assert!(
        (u[1] - 0.15).abs() < 1e-3 && v[1].abs() < 1e-9,
        "the table ends at rest"
    );
    let disp = FreeResponseRecord::parse_with_cutoff(&text, "disp.csv", 40.0).unwrap();
    assert!(disp.input_source.contains("ugx"));
    let r = fit_one(disp, 1, "slope,damping_scale", "");
    assert_eq!(r.status, Status::Converged, "{}", r.reason);
    // smoothing spreads the 20 ms pulses: a small bias (slope within 0.1%, damping 0.2%)
    assert!(
        (r.fitted["slope"] / SLOPE - 1.0).abs() < 1e-3,
        "{:?}",
        r.fitted
    );
    assert!(
        (r.fitted["damping_scale"] / DAMPING - 1.0).abs() < 2e-3,
        "{:?}",
        r.fitted
    );
}

#[test]
fn sensitivities_match_finite_differences_of_whole_runs() {
    let rec = free_response(&truth(2), &spec(3, 6.0)).unwrap();
    let tol = Tolerances::new(1e-13, 1e-16);
    let sys = start(2);
    for list in ["slope,damping_scale,radius,lip_radius", "damping_plank"] {
        let params = parse_fit(list, 3).unwrap();
        let p0: Vec<f64> = params
            .iter()
            .map(|q| ris_calibrate::params::value(&sys, q).unwrap())
            .collect();
        let w = (0, rec.time.len());
        let base = respond(&sys, &rec, &params, &p0, w, true, &tol).unwrap();
        let sens = base.sensitivities.as_ref().unwrap();
        for k in 0..params.len() {
            // two FD steps; the sensitivity must match one of them. Large steps straddle
            // the kinks of the acceleration histories (where η'' jumps, the cone meeting
            // the sphere) and average two one-sided derivatives (6% at one sample for
            // the slope at h = 1e-5·p); small steps see the runs' own error (8e-4 for R
            // at h = 1e-6·R). Sensitivities give the one-sided derivative.
            let mut best = vec![f64::INFINITY; base.values.len()];
            let mut sizes = vec![0.0f64; base.values.len()];
            for rel in [1e-6, 1e-5] {
                let h = rel * p0[k].abs().max(1e-3);
                let mut pp = p0.clone();
                let mut pm = p0.clone();
                pp[k] += h;
                pm[k] -= h;
                let rp = respond(&sys, &rec, &params, &pp, w, false, &tol).unwrap();
                let rm = respond(&sys, &rec, &params, &pm, w, false, &tol).unwrap();
                for ci in 0..base.values.len() {
                    let (mut worst, mut size) = (0.0f64, 0.0f64);
                    for i in 0..rec.time.len() {
                        let fd = (rp.values[ci].1[i] - rm.values[ci].1[i]) / (2.0 * h);
                        worst = worst.max((sens[ci][(i, k)] - fd).abs());
                        size = size.max(fd.abs());
                    }
                    // (u_x barely moves under a Y pulse: its scale is that of the motion)
                    best[ci] = best[ci].min(worst / size.max(1e-6));
                    sizes[ci] = size;
                }
            }
            for (ci, (c, _)) in base.values.iter().enumerate() {
                assert!(
                    best[ci] <= 2e-4,
                    "{}: ∂{}/∂p differs from FD by {:.2e} of its size {:.2e}",
                    params[k].name,
                    c.column(),
                    best[ci],
                    sizes[ci]
                );
            }
        }
    }
}

#[test]
fn sensitivity_and_fd_fits_agree() {
    let rec = FreeResponseRecord::from_file(&data("free_response_N2.csv")).unwrap();
    let problem = Problem::new(rec, start(2), Some((0.0, 8.0)), &BTreeMap::new()).unwrap();
    let params = parse_fit("slope,damping_scale", 3).unwrap();
    let s = fit(
        std::slice::from_ref(&problem),
        &params,
        &FitSettings::default(),
    )
    .unwrap();
    let fd_settings = FitSettings {
        jacobian: JacobianSource::FiniteDifference,
        ..FitSettings::default()
    };
    let f = fit(&[problem], &params, &fd_settings).unwrap();
    for name in ["slope", "damping_scale"] {
        let d = (s.fitted[name] - f.fitted[name]).abs();
        assert!(
            d < 0.1 * s.stderr[name],
            "{name}: {d:.2e} vs σ {:.2e}",
            s.stderr[name]
        );
        let ratio = s.stderr[name] / f.stderr[name];
        assert!((ratio - 1.0).abs() < 0.01, "{name}: σ ratio {ratio}");
    }
    assert!(f.evaluations > s.evaluations);
}

#[test]
fn the_command_prints_one_json_line_and_draws_the_fit() {
    let dir = std::env::temp_dir().join(format!("ris-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("fit.svg");
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(["calibrate", "--record"])
        .arg(data("free_response_N2.csv"))
        .args(["--fit", "slope,damping_scale", "--window", "0:6", "--plot"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1);
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "fitted",
        "stderr",
        "ci95",
        "correlation",
        "rms",
        "iterations",
        "evaluations",
    ] {
        assert!(j.get(key).is_some(), "missing {key}");
    }
    assert_eq!(j["status"], "converged");
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        svg_text.contains("<svg") && svg_text.contains("uy_m"),
        "plot lacks the channels"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_records_and_requests_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("ris-cal-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("t,agx,agy,uy\n0,0,0,0\n0.01,0,zero,0\n", ":3: agy"),
        ("t,uy\n0,0\n0.01,0\n", "agx"),
        ("t,agx,agy\n0,0,0\n0.01,0,0\n", "no measured channel"),
        ("t,agx,agy,uy\n0,0,0,0\n0,0,0,0\n", ":3:"),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{k}.csv"));
        std::fs::write(&f, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_ris"))
            .args(["calibrate", "--record"])
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(err.contains(&format!("bad{k}.csv")), "case {k}: {err}");
        assert!(err.contains(want), "case {k}: expected '{want}' in {err}");
        assert!(!err.contains("panicked"), "case {k}: {err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(["calibrate", "--fit", "slope,colour", "--record"])
        .arg(data("free_response_N1.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("colour"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_invalid_model_beside_the_current_point_is_not_fatal() {
    // slope 1e-4 with bounds admitting s ≤ 0: the finite-difference step below crosses
    // into invalid bowls (s must be positive) and falls back to one-sided differences;
    // trial steps into them are rejected steps, not errors
    let rec = FreeResponseRecord::from_file(&data("free_response_N1.csv")).unwrap();
    let mut sys = start(1);
    sys.bowl.slope = 1e-4;
    let problem = Problem::new(rec, sys, Some((0.0, 4.0)), &BTreeMap::new()).unwrap();
    let mut params = parse_fit("slope", 2).unwrap();
    apply_bounds(&mut params, "slope=-1:1").unwrap();
    let settings = FitSettings {
        jacobian: JacobianSource::FiniteDifference,
        max_iterations: 4,
        ..FitSettings::default()
    };
    let r = fit(&[problem], &params, &settings).unwrap();
    assert!(r.fitted["slope"] > 0.0, "{:?} {}", r.fitted, r.reason);
}

#[test]
fn too_few_residuals_and_repeated_names_are_clear_errors() {
    let mut rec = FreeResponseRecord::from_file(&data("free_response_N1.csv")).unwrap();
    rec.channels.retain(|(c, _)| matches!(c, Channel::Uy));
    // five samples of one channel cannot determine slope and the four damping-law terms
    let noise = BTreeMap::from([(Channel::Uy, 5e-4)]);
    let problem = Problem::new(rec, start(1), Some((1.0, 1.016)), &noise).unwrap();
    assert_eq!(problem.window.1 - problem.window.0, 5);
    let params = parse_fit("slope,damping_law", 2).unwrap();
    let err = fit(&[problem], &params, &FitSettings::default()).unwrap_err();
    assert!(err.to_string().contains("5 residuals"), "{err}");
    let err = parse_fit("slope,damping_scale,slope", 2).unwrap_err();
    assert!(err.to_string().contains("twice"), "{err}");
}

/// A synthetic record of `sys` (truth slope 0.106, damping scale 1.2) for the basin test.
fn basin_record(n: usize, angle: f64, ey: f64, duration_s: f64, fs_hz: f64) -> (System, Problem) {
    let mut sys = System::with_cabinets(n);
    sys.ey_m = ey;
    let mut truth = sys.clone();
    truth.bowl.slope = 0.106;
    truth.damping.scale = 1.2;
    let spec = SynthSpec {
        fs_hz,
        duration_s,
        angle_deg: angle,
        seed: 7,
        ..SynthSpec::default()
    };
    let rec = free_response(&truth, &spec).unwrap();
    (
        truth,
        Problem::new(rec, sys, None, &BTreeMap::new()).unwrap(),
    )
}

#[test]
fn fits_from_far_starts_reach_one_minimum() {
    // slope within a factor 1.5 of the truth, damping scale within a factor 3, from the
    // record (the default) and from the given values alone (continuation only)
    let records = [
        (1, 90.0, 0.122, 20.0, 256.0),
        (2, 90.0, 0.122, 20.0, 1000.0),
        (4, 45.0, 0.2, 20.0, 256.0),
        (2, 60.0, 0.122, 60.0, 256.0),
    ];
    // one thread per record: the fits are independent
    std::thread::scope(|scope| {
        for &(n, angle, ey, duration, fs) in &records {
            scope.spawn(move || basin(n, angle, ey, duration, fs));
        }
    });
}

/// Fits one basin record from the corners of the start grid.
fn basin(n: usize, angle: f64, ey: f64, duration: f64, fs: f64) {
    let (truth, problem) = basin_record(n, angle, ey, duration, fs);
    let params = parse_fit("slope,damping_scale", n + 1).unwrap();
    let at_truth = FitSettings {
        start: StartFrom::System,
        ..FitSettings::default()
    };
    let mut reference = problem.clone();
    reference.system = truth.clone();
    let best = fit(&[reference], &params, &at_truth).unwrap();
    assert_eq!(
        best.status,
        Status::Converged,
        "{n} {angle}: {}",
        best.reason
    );
    for start in [StartFrom::Record, StartFrom::System] {
        for (s0, d0) in [
            (0.106 / 1.5, 0.4),
            (0.106 / 1.5, 3.6),
            (0.159, 0.4),
            (0.159, 3.6),
        ] {
            let mut pr = problem.clone();
            pr.system.bowl.slope = s0;
            pr.system.damping.scale = d0;
            let settings = FitSettings {
                start,
                ..FitSettings::default()
            };
            let r = fit(&[pr], &params, &settings).unwrap();
            let case = format!(
                "N = {n}, {angle}°, {duration} s at {fs} Hz from ({s0:.4}, {d0}) by {start:?}"
            );
            assert_eq!(r.status, Status::Converged, "{case}: {}", r.reason);
            for name in ["slope", "damping_scale"] {
                let z = (r.fitted[name] - best.fitted[name]) / best.stderr[name];
                assert!(
                    z.abs() < 0.1,
                    "{case}: {name} {} is {z:.3} σ from {}",
                    r.fitted[name],
                    best.fitted[name]
                );
            }
            assert!(r.warnings.is_empty(), "{case}: {:?}", r.warnings);
            if start == StartFrom::Record {
                // the half periods along the principal direction give the slope
                let s = r.start["slope"] / 0.106 - 1.0;
                assert!(
                    s.abs() < 0.05,
                    "{case}: slope read from the record {s:+.3} off"
                );
            }
        }
    }
}

#[test]
fn the_intervals_cover_the_truth_of_a_smooth_pulse_through_the_cubic_input() {
    // the model driven by the closed-form half-sines, the fit by the cubic ENO interpolant
    // of their 1 kHz samples, whose corners fall on samples
    let seeds = 24;
    let mut hits = [0usize; 2];
    for seed in 0..seeds {
        let spec = SynthSpec {
            fs_hz: 1000.0,
            analytic_input: true,
            ..spec(2000 + seed, 6.0)
        };
        let rec = free_response(&truth(1), &spec).unwrap();
        assert_eq!(rec.input_interpolation, None);
        let problem = Problem::new(rec, start(1), None, &BTreeMap::new())
            .unwrap()
            .with_interpolation(Interpolation::Cubic);
        let params = parse_fit("slope,damping_scale", 2).unwrap();
        let r = fit(&[problem], &params, &FitSettings::default()).unwrap();
        assert_eq!(r.status, Status::Converged, "seed {seed}: {}", r.reason);
        for (k, (name, v)) in [("slope", SLOPE), ("damping_scale", DAMPING)]
            .iter()
            .enumerate()
        {
            hits[k] += inside(&r, name, *v) as usize;
        }
    }
    for (k, h) in hits.iter().enumerate() {
        let coverage = *h as f64 / seeds as f64;
        assert!(coverage >= 0.83, "parameter {k}: coverage {coverage:.2}");
    }
    // the linear interpolant of the same samples, and the default spline, lose 0.2% of the
    // pulse's velocity: their intervals miss, and input_sensitivity says so
    let spec = SynthSpec {
        fs_hz: 1000.0,
        analytic_input: true,
        ..spec(2000, 6.0)
    };
    let rec = free_response(&truth(1), &spec).unwrap();
    for interpolation in [Interpolation::Linear, Interpolation::Spline] {
        let problem = Problem::new(rec.clone(), start(1), None, &BTreeMap::new())
            .unwrap()
            .with_interpolation(interpolation);
        assert_eq!(
            problem.interpolation() == Interpolation::Spline,
            interpolation == ris_calibrate::DEFAULT_INTERPOLATION
        );
        let params = parse_fit("slope,damping_scale", 2).unwrap();
        let r = fit(&[problem], &params, &FitSettings::default()).unwrap();
        assert!(
            !inside(&r, "slope", SLOPE),
            "{interpolation:?}: {:?}",
            r.ci95
        );
        assert!(
            r.input_sensitivity["slope"].abs() > 3.0,
            "{interpolation:?}: {:?}",
            r.input_sensitivity
        );
        assert!(
            r.warnings.iter().any(|w| w.starts_with("input: slope")),
            "{interpolation:?}: {:?}",
            r.warnings
        );
    }
}

#[test]
fn the_lip_slope_is_recovered_from_a_record_that_reaches_the_lip() {
    let mut truth = truth(2);
    truth.bowl.lip_slope = 60.0;
    let spec = SynthSpec {
        fs_hz: 2000.0,
        pulse_velocity_m_s: 1.3,
        analytic_input: true,
        ..spec(3, 10.0)
    };
    let rec = free_response(&truth, &spec).unwrap();
    let peak = rec
        .channel(Channel::Uy)
        .unwrap()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        peak > 2.0 * truth.bowl.lip_radius_m + 0.02,
        "the balls reach the lip: {peak}"
    );
    // started at the paper's s_o = 100; the cubic ENO input keeps the 2 kHz samples'
    // pulse velocity to 6e-7, which the impacts' s_o is sensitive to
    let problem = Problem::new(rec.clone(), start(2), None, &BTreeMap::new())
        .unwrap()
        .with_interpolation(Interpolation::Cubic);
    let params = parse_fit("slope,damping_scale,lip_slope", 3).unwrap();
    let r = fit(&[problem], &params, &FitSettings::default()).unwrap();
    assert_eq!(r.status, Status::Converged, "{}", r.reason);
    assert!(
        (r.fitted["lip_slope"] / 60.0 - 1.0).abs() < 0.1,
        "{:?}",
        r.fitted
    );
    assert!(inside(&r, "lip_slope", 60.0), "{:?} {:?}", r.fitted, r.ci95);
    assert!(inside(&r, "slope", SLOPE), "{:?}", r.ci95);
    // without s_o among the parameters the fit cannot explain the impacts, and says so
    let mut params = parse_fit("slope,damping_scale", 3).unwrap();
    apply_bounds(&mut params, "slope=0.08:0.12").unwrap();
    let problem = Problem::new(rec, start(2), Some((0.0, 4.0)), &BTreeMap::new()).unwrap();
    let r = fit(&[problem], &params, &FitSettings::default()).unwrap();
    let misfit = r
        .warnings
        .iter()
        .find(|w| w.starts_with("misfit"))
        .expect("a misfit warning");
    assert!(
        misfit.contains("χ²/(m − p)") && misfit.contains("uy_m"),
        "{misfit}"
    );
}

#[test]
fn understated_noise_is_reported_as_a_misfit_and_declared_inputs_are_not_warned_about() {
    let rec = FreeResponseRecord::from_file(&data("free_response_N1.csv")).unwrap();
    assert_eq!(rec.input_interpolation, Some(Interpolation::Linear));
    let tenth: BTreeMap<Channel, f64> = nominal_noise()
        .into_iter()
        .map(|(c, s)| (c, 0.1 * s))
        .collect();
    let problem = Problem::new(rec.clone(), start(1), None, &tenth).unwrap();
    let params = parse_fit("slope,damping_scale", 2).unwrap();
    let r = fit(&[problem], &params, &FitSettings::default()).unwrap();
    assert_eq!(r.status, Status::Converged, "{}", r.reason);
    assert!(r.chi2_reduced > 50.0, "{}", r.chi2_reduced);
    assert!(
        r.warnings.iter().any(|w| w.starts_with("misfit")),
        "{:?}",
        r.warnings
    );
    // with the right noise: no warning, though input_sensitivity is still measured
    let r = fit_one(rec, 1, "slope,damping_scale", "");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.input_sensitivity.len(), 2);
}

//! Faults in the middle of a study: the main job's grid killed with SIGKILL at 20 random moments
//! and resumed each time ends with exactly the uninterrupted study's results; a disk that fills
//! and a directory that turns read-only make it fail with a clear error, and it resumes
//! once they are back; `ris ida merge` of shards, one cut short mid-line, merges what is
//! whole, names what is missing, and the merged directory resumes to the whole study.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

/// A small study: 120 runs of a 4 s record on two threads (under a second).
const GRID: [&str; 12] = [
    "ida",
    "--cabinets",
    "1,2",
    "--ey",
    "0,0.24",
    "--angles",
    "0",
    "--scales",
    "0.1:3:0.1",
    "--no-plots",
    "--threads",
    "2",
];
const POINTS: usize = 120;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ris-faults-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A 4 s floor record: a 1.5 Hz sine of 4 m/s², ramped in and out.
fn record() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = tmp("record");
        std::fs::create_dir_all(&dir).unwrap();
        let mut text = String::from("t,ag\n");
        for k in 0..=400 {
            let t = k as f64 * 0.01;
            let ramp = (t / 0.5).min(1.0).min((4.0 - t) / 0.5);
            let a = 4.0 * ramp * (2.0 * std::f64::consts::PI * 1.5 * t).sin();
            text += &format!("{t:.2},{a:.6}\n");
        }
        let path = dir.join("sine.csv");
        std::fs::write(&path, text).unwrap();
        path
    })
}

fn study_args<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = GRID.to_vec();
    a.extend(extra);
    a.extend(["--record", record().to_str().unwrap(), "--out"]);
    a.push(out.to_str().unwrap());
    a
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ris"))
        .args(args)
        .output()
        .expect("run ris")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// results.csv keyed by point, without the wall time (the only field that may differ);
/// panics on a point written twice.
fn results(dir: &Path) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut out = BTreeMap::new();
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let key = f[..6].join(",");
        let mut rest: Vec<&str> = f[6..].to_vec();
        rest.remove(10); // wall_s
        assert!(
            out.insert(key.clone(), rest.join(",")).is_none(),
            "{key} twice in {}",
            dir.display()
        );
    }
    out
}

/// Whole lines of results.csv (the header aside), 0 before it exists.
fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("results.csv"))
        .map(|t| t.matches('\n').count().saturating_sub(1))
        .unwrap_or(0)
}

/// The uninterrupted study, run once for every test here.
fn reference() -> &'static BTreeMap<String, String> {
    static REF: OnceLock<BTreeMap<String, String>> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = tmp("reference");
        let o = run(&study_args(&dir, &[]));
        assert!(o.status.success(), "{}", stderr(&o));
        let r = results(&dir);
        assert_eq!(r.len(), POINTS);
        r
    })
}

/// A deterministic stream of delays (xorshift64): the same 20 moments on every run.
struct Delays(u64);

impl Delays {
    /// A delay in [lo, hi) ms.
    fn next(&mut self, lo: u64, hi: u64) -> Duration {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        Duration::from_millis(lo + self.0 % (hi - lo))
    }
}

#[test]
fn a_study_killed_at_twenty_random_moments_ends_with_the_uninterrupted_results() {
    // the main job without its figures and with a third angle: 960 runs, several seconds of
    // work on two threads, far more than 20 kills at most 200 ms apart leave time for
    let main_job = |dir: &Path| {
        let mut a = vec![
            "ida",
            "--angles",
            "0,45,90",
            "--no-plots",
            "--threads",
            "2",
            "--out",
        ];
        a.push(dir.to_str().unwrap());
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let (dir, whole) = (tmp("killed"), tmp("unkilled"));
    let args = main_job(&dir);
    let mut delays = Delays(0x9e37_79b9_7f4a_7c15);
    let (mut kills, mut before) = (0, 0);
    let mut moments = Vec::new();
    while kills < 20 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ris"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let d = delays.next(20, 200);
        std::thread::sleep(d);
        if child.try_wait().unwrap().is_some() {
            break; // finished before the kill: the study is done
        }
        child.kill().unwrap(); // SIGKILL: nothing of the process runs after it
        child.wait().unwrap();
        kills += 1;
        moments.push(d.as_millis());
        // every run written before the kill is still there
        let now = rows(&dir);
        assert!(
            now >= before,
            "{before} rows before the kill at {d:?}, {now} after"
        );
        before = now;
    }
    assert_eq!(
        kills, 20,
        "the study finished after {kills} kills ({moments:?} ms)"
    );
    assert!(before > 0 && before < 960, "{before} rows after 20 kills");
    eprintln!("20 kills at {moments:?} ms: {before} of 960 runs on disk before the last rerun");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["points_resumed"].as_u64(), Some(before as u64), "{v}");
    let whole_args = main_job(&whole);
    let whole_args: Vec<&str> = whole_args.iter().map(String::as_str).collect();
    assert!(run(&whole_args).status.success());
    assert_eq!(
        results(&dir),
        results(&whole),
        "after kills at {moments:?} ms"
    );
}

/// A tmpfs of `size` mounted on `dir`, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// Mounts one, or says why it cannot (not root, no mount in this sandbox).
    fn mount(dir: &Path, size: &str) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(stderr(&o));
        }
        Ok(Self(dir.to_path_buf()))
    }

    fn remount(&self, options: &str) {
        let o = Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.0)
            .output()
            .unwrap();
        assert!(o.status.success(), "remount {options}: {}", stderr(&o));
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_and_a_read_only_directory_fail_clearly_and_the_study_resumes() {
    let reference = reference();
    let mount = tmp("tmpfs");
    // 16 KiB: the lock and study files take a page each, results.csv gets two, about 70 rows
    let fs = match Tmpfs::mount(&mount, "16k") {
        Ok(fs) => fs,
        Err(why) => {
            eprintln!("skipped: no small file system can be mounted here ({why})");
            return;
        }
    };
    let dir = mount.join("study");
    let args = study_args(&dir, &[]);
    let full = run(&args);
    assert!(!full.status.success());
    let err = stderr(&full);
    assert!(
        err.contains("results.csv") && err.contains("No space left on device"),
        "{err}"
    );
    let kept = rows(&dir);
    assert!(kept > 10 && kept < POINTS, "{kept} rows on the full disk");

    // read-only: refused at once, naming the file it could not open, nothing changed
    fs.remount("ro");
    let ro = run(&args);
    assert!(!ro.status.success());
    let err = stderr(&ro);
    assert!(
        err.contains(".ris-lock") && err.contains("Read-only file system"),
        "{err}"
    );
    assert_eq!(rows(&dir), kept);

    // space back: the torn last line is dropped and the study ends as if uninterrupted
    fs.remount("rw,size=4m");
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["points_resumed"].as_u64(), Some(kept as u64), "{v}");
    assert_eq!(&results(&dir), reference);
}

#[test]
fn a_merge_with_a_shard_cut_mid_line_keeps_what_is_whole_and_names_what_is_missing() {
    let reference = reference();
    let shards = [tmp("shard1"), tmp("shard2")];
    for (k, d) in shards.iter().enumerate() {
        let shard = format!("{}/2", k + 1);
        let o = run(&study_args(d, &["--shard", &shard]));
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // cut shard 2's results.csv in the middle of its second-to-last line
    let path = shards[1].join("results.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let last_two = text.trim_end().rfind('\n').unwrap();
    let cut = text[..last_two].rfind('\n').unwrap() + 30;
    std::fs::write(&path, &text[..cut]).unwrap();

    let merged = tmp("merged");
    let mut m = vec!["ida", "merge"];
    m.extend(shards.iter().map(|d| d.to_str().unwrap()));
    m.extend(["--out", merged.to_str().unwrap()]);
    let o = run(&m);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("ends mid-line"), "{err}");
    assert!(err.contains("2 of 120 points are missing"), "{err}");
    assert!(err.contains("sine.csv N = "), "{err}");
    assert_eq!(rows(&merged), POINTS - 2);
    assert!(!merged.join("performance.csv").exists());

    // the merged directory is the study, resumable: the two missing runs and no others
    let o = run(&study_args(&merged, &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["points_run"].as_u64(), Some(2), "{v}");
    assert_eq!(&results(&merged), reference);
    assert!(merged.join("performance.csv").exists());
}

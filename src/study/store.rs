//! `results.csv`: one line per finished point, appended as each finishes and on disk
//! within a second (a batched sync), so an interrupted study loses nothing that finished,
//! even to a crash of the machine; a rerun reads what is there and skips it. A torn last
//! line (the process killed mid-write, a disk that filled) is dropped on reopening.

use super::result::{PointResult, ResponseType, RunStatus};
use super::sync::Syncer;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The columns of results.csv.
pub const HEADER: &str = "record,cabinets,ex_m,ey_m,angle_deg,scale,a_max_g,d_max_m,theta_max_rad,impact,response_type,first_impact_time_s,steps,rejected,rhs_evals,kink_events,wall_s,status";

/// One CSV line for a result.
pub fn format_row(r: &PointResult) -> String {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
    format!(
        "{},{},{},{},{},{},{:.9e},{:.9e},{:.9e},{},{},{},{},{},{},{},{:.6},{}",
        r.record,
        r.cabinets,
        r.ex_m,
        r.ey_m,
        r.angle_deg,
        r.scale,
        r.a_max_g,
        r.d_max_m,
        r.theta_max_rad,
        r.impact,
        r.response_type.as_ref().map_or("", ResponseType::name),
        opt(r.first_impact_time_s),
        r.steps,
        r.rejected,
        r.rhs_evals,
        r.kink_events,
        r.wall_s,
        csv_field(&r.status.to_string())
    )
}

/// A CSV field as RFC 4180 writes it: quoted, with quotes doubled, when it holds a comma or
/// a quote; line breaks become spaces (a row is one line, so a torn write is one torn row).
fn csv_field(s: &str) -> String {
    let s = s.replace(['\n', '\r'], " ");
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The status column: `ok`, or `failed: ` and the reason (quoted as [`csv_field`] wrote it).
fn parse_status(s: &str, path: &str, line: usize) -> Result<RunStatus> {
    let s = match s.strip_prefix('"') {
        Some(q) => q
            .strip_suffix('"')
            .ok_or_else(|| {
                Error::parse(
                    path,
                    line,
                    "status",
                    "a quoted status without its closing quote",
                )
            })?
            .replace("\"\"", "\""),
        None => s.to_string(),
    };
    match s.strip_prefix("failed: ") {
        Some(why) => Ok(RunStatus::Failed(why.to_string())),
        None if s == "ok" => Ok(RunStatus::Ok),
        None => Err(Error::parse(
            path,
            line,
            "status",
            format!("expected ok or 'failed: …', found '{s}'"),
        )),
    }
}

/// Parses one line of results.csv; `path` and `line` name it in errors.
pub fn parse_row(s: &str, path: &str, line: usize) -> Result<PointResult> {
    // the status, last, is the one field that may hold (quoted) commas
    let f: Vec<&str> = s.splitn(18, ',').collect();
    if f.len() != 18 {
        return Err(Error::parse(
            path,
            line,
            "row",
            format!("expected 18 fields, found {}", f.len()),
        ));
    }
    let num = |i: usize, name: &str| -> Result<f64> {
        f[i].trim().parse::<f64>().map_err(|_| {
            Error::parse(
                path,
                line,
                name,
                format!("expected a number, found '{}'", f[i]),
            )
        })
    };
    let int = |i: usize, name: &str| -> Result<usize> {
        f[i].trim().parse::<usize>().map_err(|_| {
            Error::parse(
                path,
                line,
                name,
                format!("expected an integer, found '{}'", f[i]),
            )
        })
    };
    Ok(PointResult {
        record: f[0].to_string(),
        cabinets: int(1, "cabinets")?,
        ex_m: num(2, "ex_m")?,
        ey_m: num(3, "ey_m")?,
        angle_deg: num(4, "angle_deg")?,
        scale: num(5, "scale")?,
        a_max_g: num(6, "a_max_g")?,
        d_max_m: num(7, "d_max_m")?,
        theta_max_rad: num(8, "theta_max_rad")?,
        impact: f[9] == "true",
        response_type: match f[10] {
            "I" => Some(ResponseType::I),
            "II" => Some(ResponseType::II),
            "III" => Some(ResponseType::III),
            "" => None,
            o => {
                return Err(Error::parse(
                    path,
                    line,
                    "response_type",
                    format!("expected I, II, III or nothing (a failed run), found '{o}'"),
                ));
            }
        },
        first_impact_time_s: if f[11].is_empty() {
            None
        } else {
            Some(num(11, "first_impact_time_s")?)
        },
        steps: int(12, "steps")?,
        rejected: int(13, "rejected")?,
        rhs_evals: int(14, "rhs_evals")?,
        kink_events: int(15, "kink_events")?,
        wall_s: num(16, "wall_s")?,
        status: parse_status(f[17], path, line)?,
    })
}

/// Reads a results file; a torn last line is reported as `true` in the second field.
pub fn read(path: &Path) -> Result<(Vec<PointResult>, bool)> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        reason: source,
    })?;
    parse(&text, &path.display().to_string())
}

/// Parses the text of a results file; `name` names it in errors. A torn last line (no line
/// end) is dropped and reported as `true` in the second field.
pub fn parse(text: &str, name: &str) -> Result<(Vec<PointResult>, bool)> {
    let mut lines: Vec<&str> = text.split('\n').collect();
    let torn = !text.is_empty() && !text.ends_with('\n');
    if torn {
        lines.pop();
    }
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let l = l.trim_end_matches('\r');
        if i == 0 {
            if l != HEADER {
                return Err(Error::parse(
                    name,
                    1,
                    "header",
                    format!("not a ris results file (expected '{HEADER}')"),
                ));
            }
            continue;
        }
        if l.is_empty() {
            continue;
        }
        out.push(parse_row(l, name, i + 1)?);
    }
    Ok((out, torn))
}

/// An open results file, shared by worker threads. While it is open the directory is
/// locked (`.ris-lock`), so that two runs cannot append to one study.
pub struct ResultsFile {
    path: PathBuf,
    file: Mutex<File>,
    syncer: Syncer,
    lock: DirLock,
}

/// A study directory's lock: an advisory lock on `.ris-lock` (`flock` on Unix, `LockFileEx`
/// on Windows), held while the process lives and released by the operating system when it
/// ends, however it ends (a killed run leaves nothing to clean up). The file names the
/// holder, for the message a second run gets; it is never removed, since removing it would
/// let a third run lock a new file while a second still holds the old one.
struct DirLock {
    _file: File,
    /// Why the directory could not be locked, where its file system has no locks.
    unlocked: Option<String>,
}

/// This machine's name, for the lock's message.
fn host() -> String {
    std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

impl DirLock {
    fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join(".ris-lock");
        let io = |source| Error::Io {
            path: path.clone(),
            reason: source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = match holder.trim() {
                    "" => "a process that has not yet named itself".to_string(),
                    h => format!("process {h}"),
                };
                return Err(Error::Locked {
                    dir: dir.to_path_buf(),
                    holder,
                });
            }
            Err(std::fs::TryLockError::Error(e)) => {
                // a file system without locks (Lustre without `flock`, NFS without a lock
                // manager): run, and say that nothing keeps a second run out
                return Ok(Self {
                    _file: file,
                    unlocked: Some(format!(
                        "{} cannot be locked ({e}): make sure no other ris run writes to {}",
                        path.display(),
                        dir.display()
                    )),
                });
            }
        }
        let me = format!("{} on {}", std::process::id(), host());
        file.set_len(0)
            .and_then(|_| file.write_all(me.as_bytes()))
            .and_then(|_| file.flush())
            .map_err(io)?;
        Ok(Self {
            _file: file,
            unlocked: None,
        })
    }
}

impl ResultsFile {
    /// Opens (or creates) `dir/results.csv`, returning the results already there.
    pub fn open(dir: &Path) -> Result<(Self, Vec<PointResult>)> {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            reason: source,
        })?;
        let lock = DirLock::acquire(dir)?;
        let path = dir.join("results.csv");
        let io = |source| Error::Io {
            path: path.clone(),
            reason: source,
        };
        let existing = if path.exists() {
            let (rows, torn) = read(&path)?;
            if torn {
                // rewrite without the torn line, atomically
                let tmp = dir.join("results.csv.part");
                let mut f = File::create(&tmp).map_err(io)?;
                writeln!(f, "{HEADER}").map_err(io)?;
                for r in &rows {
                    writeln!(f, "{}", format_row(r)).map_err(io)?;
                }
                f.sync_all().map_err(io)?;
                std::fs::rename(&tmp, &path).map_err(io)?;
            }
            rows
        } else {
            let tmp = dir.join("results.csv.part");
            let mut f = File::create(&tmp).map_err(io)?;
            writeln!(f, "{HEADER}").map_err(io)?;
            f.sync_all().map_err(io)?;
            std::fs::rename(&tmp, &path).map_err(io)?;
            Vec::new()
        };
        let file = OpenOptions::new().append(true).open(&path).map_err(io)?;
        let syncer = Syncer::new(file.try_clone().map_err(io)?);
        Ok((
            Self {
                path,
                file: Mutex::new(file),
                syncer,
                lock,
            },
            existing,
        ))
    }

    /// What the caller should know: that the directory could not be locked, if so.
    pub fn warnings(&self) -> Vec<String> {
        self.lock.unlocked.iter().cloned().collect()
    }

    /// Appends one result: one write of the whole line, on disk within a second (a
    /// batched sync, [`Syncer`]). An earlier sync's failure is returned here.
    pub fn append(&self, r: &PointResult) -> Result<()> {
        let line = format!("{}\n", format_row(r));
        let io = |source| Error::Io {
            path: self.path.clone(),
            reason: source,
        };
        self.syncer.check().map_err(io)?;
        let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
        f.write_all(line.as_bytes()).map_err(io)?;
        if self.syncer.is_running() {
            self.syncer.written();
        } else {
            f.sync_data().map_err(io)?;
        }
        Ok(())
    }
}

/// Combines result sets: an error if a point appears twice with different values.
pub fn merge(sets: Vec<Vec<PointResult>>) -> Result<Vec<PointResult>> {
    let mut by_key: HashMap<String, PointResult> = HashMap::new();
    let mut order = Vec::new();
    for set in sets {
        for r in set {
            let k = r.key();
            match by_key.get(&k) {
                Some(prev)
                    if prev.a_max_g.to_bits() != r.a_max_g.to_bits()
                        || prev.d_max_m.to_bits() != r.d_max_m.to_bits() =>
                {
                    return Err(Error::invalid(
                        "merge",
                        format!("point {k} appears twice with different results"),
                    ));
                }
                Some(_) => {
                    return Err(Error::invalid(
                        "merge",
                        format!("point {k} appears in more than one shard"),
                    ));
                }
                None => {
                    order.push(k.clone());
                    by_key.insert(k, r);
                }
            }
        }
    }
    Ok(order
        .into_iter()
        .filter_map(|k| by_key.remove(&k))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(scale: f64) -> PointResult {
        PointResult {
            record: "rec.csv".into(),
            cabinets: 2,
            ex_m: 0.0,
            ey_m: 0.12,
            angle_deg: 90.0,
            scale,
            a_max_g: 0.123456789,
            d_max_m: 0.1,
            theta_max_rad: 1e-3,
            impact: false,
            response_type: Some(ResponseType::I),
            first_impact_time_s: None,
            steps: 10,
            rejected: 1,
            rhs_evals: 70,
            kink_events: 3,
            wall_s: 0.01,
            status: RunStatus::Ok,
        }
    }

    #[test]
    fn rows_round_trip_and_torn_lines_are_dropped() {
        let dir = std::env::temp_dir().join(format!("ris-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (f, existing) = ResultsFile::open(&dir).unwrap();
        assert!(existing.is_empty());
        f.append(&sample(0.5)).unwrap();
        f.append(&sample(0.55)).unwrap();
        drop(f);
        // simulate a kill mid-write
        let mut raw = OpenOptions::new()
            .append(true)
            .open(dir.join("results.csv"))
            .unwrap();
        raw.write_all(b"rec.csv,2,0,0.12,90,0.6,0.1").unwrap();
        drop(raw);
        let (_f, existing) = ResultsFile::open(&dir).unwrap();
        assert_eq!(existing.len(), 2);
        assert_eq!(existing[0].a_max_g, sample(0.5).a_max_g);
        let (rows, torn) = read(&dir.join("results.csv")).unwrap();
        assert!(!torn && rows.len() == 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_status_with_commas_and_quotes_round_trips() {
        let mut r = sample(0.5);
        r.status = RunStatus::Failed("dopri5: more than 10 steps, at \"t = 1\"\nbearing 2".into());
        let row = format_row(&r);
        assert!(!row.contains('\n'), "{row}");
        let back = parse_row(&row, "results.csv", 2).unwrap();
        assert_eq!(
            back.status,
            RunStatus::Failed("dopri5: more than 10 steps, at \"t = 1\" bearing 2".into())
        );
        assert_eq!(back.a_max_g.to_bits(), r.a_max_g.to_bits());
        let e = parse_row(&row.replace("failed", "fine"), "results.csv", 7).unwrap_err();
        assert!(e.to_string().starts_with("results.csv:7: status:"), "{e}");
    }

    #[test]
    fn merge_rejects_duplicates() {
        let ok = merge(vec![vec![sample(0.5)], vec![sample(0.55)]]).unwrap();
        assert_eq!(ok.len(), 2);
        assert!(merge(vec![vec![sample(0.5)], vec![sample(0.5)]]).is_err());
    }

    #[test]
    fn a_study_directory_has_one_writer() {
        let dir = std::env::temp_dir().join(format!("ris-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (first, _) = ResultsFile::open(&dir).unwrap();
        let e = ResultsFile::open(&dir)
            .err()
            .expect("second writer refused");
        assert!(
            e.to_string().contains("being written by another ris run"),
            "{e}"
        );
        // the holder is named
        assert!(
            e.to_string()
                .contains(&format!("process {} on", std::process::id())),
            "{e}"
        );
        drop(first);
        let (again, _) = ResultsFile::open(&dir).unwrap();
        drop(again);
        // a lock file left by a process that is gone (a killed run) holds no lock
        std::fs::write(dir.join(".ris-lock"), format!("4294967295 on {}", host())).unwrap();
        assert!(ResultsFile::open(&dir).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }
}

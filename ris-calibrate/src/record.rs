//! Free-response records: the table's motion and the measured channels.
//!
//! A CSV with a header: `t` (s); the table input as `agx, agy` (m/s²) or as table
//! displacement `ugx, ugy` (m); measured channels, any of `ux, uy` (m), `theta` (rad),
//! `ax_g, ay_g` (total accelerations in g at the top frame's centroid). Comment lines
//! before the header may carry the configuration: `# cabinets = 2`, `# ey_m = 0.122`,
//! `# ex_m = 0`.
//!
//! Table displacement is differentiated by a Whittaker-Henderson smoother (a discrete
//! penalised spline: least squares with a penalty λ on third differences, λ set for a
//! gain of ½ at the cutoff, 20 Hz by default), then by central second differences.

use crate::error::{Error, Result};
use ris_core::record::{Interpolation, Record, table};
use ris_core::system::G;

/// A measured channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// u_x (m).
    Ux,
    /// u_y (m).
    Uy,
    /// θ (rad).
    Theta,
    /// Total acceleration at the top frame's centroid, X (g).
    AxG,
    /// Total acceleration at the top frame's centroid, Y (g).
    AyG,
}

impl Channel {
    /// All channels, in column order.
    pub const ALL: [Channel; 5] = [
        Channel::Ux,
        Channel::Uy,
        Channel::Theta,
        Channel::AxG,
        Channel::AyG,
    ];

    /// The CSV column name.
    pub fn column(&self) -> &'static str {
        match self {
            Channel::Ux => "ux",
            Channel::Uy => "uy",
            Channel::Theta => "theta",
            Channel::AxG => "ax_g",
            Channel::AyG => "ay_g",
        }
    }

    /// The name with its unit, for reports.
    pub fn label(&self) -> &'static str {
        match self {
            Channel::Ux => "ux_m",
            Channel::Uy => "uy_m",
            Channel::Theta => "theta_rad",
            Channel::AxG => "ax_g",
            Channel::AyG => "ay_g",
        }
    }

    /// Parses a column name.
    pub fn from_column(s: &str) -> Option<Self> {
        Channel::ALL.into_iter().find(|c| c.column() == s)
    }
}

/// A free-response test record.
#[derive(Clone, Debug)]
pub struct FreeResponseRecord {
    /// Where it came from.
    pub name: String,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// The table acceleration (m/s², biaxial).
    pub input: Record,
    /// How the input was obtained.
    pub input_source: String,
    /// The measured channels present, with their samples.
    pub channels: Vec<(Channel, Vec<f64>)>,
    /// N, if the file says.
    pub cabinets: Option<usize>,
    /// e_x (m), if the file says.
    pub ex_m: Option<f64>,
    /// e_y (m), if the file says.
    pub ey_m: Option<f64>,
    /// How the input samples are to be joined, if the file says
    /// (`# input_interpolation = linear`).
    pub input_interpolation: Option<Interpolation>,
}

impl FreeResponseRecord {
    /// Reads a record file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        Self::from_file_with_cutoff(path, DEFAULT_INPUT_CUTOFF_HZ)
    }

    /// Reads a record file, smoothing a displacement input (ugx, ugy) to `cutoff_hz`.
    pub fn from_file_with_cutoff(path: &std::path::Path, cutoff_hz: f64) -> Result<Self> {
        let text = ris_core::error::read_text(path)?;
        Self::parse_with_cutoff(&text, &path.display().to_string(), cutoff_hz)
    }

    /// Parses record text; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self> {
        Self::parse_with_cutoff(text, path, DEFAULT_INPUT_CUTOFF_HZ)
    }

    /// Parses record text, smoothing a displacement input to `cutoff_hz` before it is
    /// differentiated. A lower cutoff suppresses more noise (the second difference
    /// amplifies noise by (2πf)²) but spreads the table's pulses, which changes the
    /// response's amplitude a little, and in a conical bowl the period with it: on the
    /// data/ N = 1 record a noise-free ugy biases the fitted slope by −0.1% at 20 Hz.
    pub fn parse_with_cutoff(text: &str, path: &str, cutoff_hz: f64) -> Result<Self> {
        let mut wanted = vec!["t", "agx", "agy", "ugx", "ugy"];
        wanted.extend(Channel::ALL.iter().map(|c| c.column()));
        let (tab, idx) = table::parse(text, path, &wanted)?;
        let has = |k: usize| idx[k].is_some();
        if !has(0) {
            return Err(ris_core::Error::parse(
                path,
                tab.header_line,
                "header",
                format!(
                    "missing column: expected a time column 't' (s); found [{}]",
                    tab.columns.join(", ")
                ),
            )
            .into());
        }
        let times: Vec<(usize, f64)> = tab.rows.iter().map(|(l, v)| (*l, v[0])).collect();
        table::check_time(path, &times)?;
        let time: Vec<f64> = times.iter().map(|x| x.1).collect();
        let col = |k: usize| -> Vec<f64> { tab.rows.iter().map(|(_, v)| v[k]).collect() };
        let missing_input = || -> Error {
            ris_core::Error::parse(
                path,
                tab.header_line,
                "header",
                format!("missing columns: expected the table input as 'agx, agy' (m/s²) or 'ugx, ugy' (m); found [{}]", tab.columns.join(", ")),
            )
            .into()
        };
        if !(has(1) && has(2) || has(3) && has(4)) {
            return Err(missing_input());
        }
        if !(5..10).any(has) {
            return Err(ris_core::Error::parse(
                path,
                tab.header_line,
                "header",
                "no measured channel: expected at least one of ux, uy, theta, ax_g, ay_g",
            )
            .into());
        }
        if time.len() < 16 {
            return Err(ris_core::Error::parse(
                path,
                tab.header_line,
                "data",
                format!(
                    "a free-response record needs at least 16 samples, found {}",
                    time.len()
                ),
            )
            .into());
        }
        let (accel, source) = if has(1) && has(2) {
            (
                col(1)
                    .into_iter()
                    .zip(col(2))
                    .map(|(x, y)| [x, y])
                    .collect::<Vec<_>>(),
                "measured table acceleration (agx, agy)".to_string(),
            )
        } else if has(3) && has(4) {
            let ax = differentiate_twice(&time, &col(3), cutoff_hz, path)?;
            let ay = differentiate_twice(&time, &col(4), cutoff_hz, path)?;
            (
                ax.into_iter().zip(ay).map(|(x, y)| [x, y]).collect(),
                format!(
                    "table displacement (ugx, ugy), Whittaker-smoothed (3rd differences, {cutoff_hz} Hz cutoff), central second differences"
                ),
            )
        } else {
            return Err(missing_input());
        };
        let channels: Vec<(Channel, Vec<f64>)> = Channel::ALL
            .iter()
            .enumerate()
            .filter(|(k, _)| has(5 + k))
            .map(|(k, c)| (*c, col(5 + k)))
            .collect();
        let mut meta = (None, None, None);
        let mut interpolation = None;
        for (i, line) in text
            .lines()
            .enumerate()
            .take(tab.header_line.saturating_sub(1))
        {
            let Some(rest) = line.trim().strip_prefix('#') else {
                continue;
            };
            let Some((k, v)) = rest.split_once('=') else {
                continue;
            };
            let (k, v) = (k.trim(), v.trim());
            let num = || {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        Error::from(ris_core::Error::parse(
                            path,
                            i + 1,
                            k,
                            format!("expected a finite number, found '{v}'"),
                        ))
                    })
            };
            match k {
                "cabinets" => {
                    meta.0 = Some(v.parse::<usize>().map_err(|_| {
                        Error::from(ris_core::Error::parse(
                            path,
                            i + 1,
                            k,
                            format!("expected a whole number, found '{v}'"),
                        ))
                    })?)
                }
                "ex_m" => meta.1 = Some(num()?),
                "ey_m" => meta.2 = Some(num()?),
                "input_interpolation" => {
                    interpolation = Some(Interpolation::from_name(v).ok_or_else(|| {
                        Error::from(ris_core::Error::parse(
                            path,
                            i + 1,
                            k,
                            format!("expected linear, cubic or spline, found '{v}'"),
                        ))
                    })?)
                }
                _ => {}
            }
        }
        let input = Record::new(path, time, accel, true)?;
        Ok(Self {
            name: path.to_string(),
            // as the input's (shifted to begin at 0 if the file's times begin earlier)
            time: input.time.clone(),
            input,
            input_source: source,
            channels,
            cabinets: meta.0,
            ex_m: meta.1,
            ey_m: meta.2,
            input_interpolation: interpolation,
        })
    }

    /// The samples of a channel, if measured.
    pub fn channel(&self, c: Channel) -> Option<&[f64]> {
        self.channels
            .iter()
            .find(|(k, _)| *k == c)
            .map(|(_, v)| v.as_slice())
    }
}

/// A channel's noise level estimated from the record itself: for a smooth signal sampled
/// finely the third differences are noise, and var(Δ³ε) = 20σ² for white noise; a robust
/// scale (1.4826 × median absolute value) keeps the signal's own rare jumps out.
pub fn estimate_noise(y: &[f64]) -> f64 {
    if y.len() < 8 {
        return 0.0;
    }
    let mut d: Vec<f64> = y
        .windows(4)
        .map(|w| (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).abs())
        .collect();
    d.sort_by(|a, b| a.total_cmp(b));
    1.4826 * d[d.len() / 2] / 20f64.sqrt()
}

/// Whittaker-Henderson smoothing of `y` (penalty λ on third differences) by a banded
/// Cholesky solve of (I + λ DᵀD) z = y.
pub fn whittaker(y: &[f64], lambda: f64) -> Vec<f64> {
    let n = y.len();
    // DᵀD for third differences: a symmetric band of half-width 3
    let stencil = [-1.0, 3.0, -3.0, 1.0];
    let mut band = vec![[0.0f64; 4]; n]; // band[i][k] = A[i][i+k]
    for r in 0..n.saturating_sub(3) {
        for a in 0..4 {
            for b in a..4 {
                band[r + a][b - a] += lambda * stencil[a] * stencil[b];
            }
        }
    }
    for row in band.iter_mut() {
        row[0] += 1.0;
    }
    // banded Cholesky A = L Lᵀ, L lower with half-bandwidth 3, stored as l[i][k] = L[i][i−k]
    let a = |i: usize, j: usize| band[j][i - j]; // A[i][j] for j ≤ i ≤ j + 3
    let mut l = vec![[0.0f64; 4]; n];
    for i in 0..n {
        let j0 = i.saturating_sub(3);
        for j in j0..=i {
            let mut s = a(i, j);
            for m in j0.max(j.saturating_sub(3))..j {
                s -= l[i][i - m] * l[j][j - m];
            }
            if i == j {
                l[i][0] = s.max(f64::MIN_POSITIVE).sqrt();
            } else {
                l[i][i - j] = s / l[j][0];
            }
        }
    }
    // forward then backward substitution
    let mut z = y.to_vec();
    for i in 0..n {
        let mut s = z[i];
        for m in i.saturating_sub(3)..i {
            s -= l[i][i - m] * z[m];
        }
        z[i] = s / l[i][0];
    }
    for i in (0..n).rev() {
        let mut s = z[i];
        for m in i + 1..(i + 4).min(n) {
            s -= l[m][m - i] * z[m];
        }
        z[i] = s / l[i][0];
    }
    z
}

/// The default smoothing cutoff for a displacement input (Hz).
pub const DEFAULT_INPUT_CUTOFF_HZ: f64 = 20.0;

/// Table acceleration from sampled displacement (uniform sampling required).
fn differentiate_twice(t: &[f64], u: &[f64], cutoff_hz: f64, path: &str) -> Result<Vec<f64>> {
    if !(cutoff_hz > 0.0 && cutoff_hz.is_finite()) {
        return Err(Error::invalid(
            path,
            format!("input cutoff {cutoff_hz} Hz: expected a positive frequency"),
        ));
    }
    let n = t.len();
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    if t.windows(2).any(|w| ((w[1] - w[0]) - dt).abs() > 1e-6 * dt) {
        return Err(Error::invalid(
            path,
            "table displacement (ugx, ugy) needs uniform sampling to be differentiated",
        ));
    }
    let wc = std::f64::consts::TAU * cutoff_hz * dt;
    let lambda = 1.0 / (2.0 * (0.5 * wc.min(3.0)).sin()).powi(6);
    let z = whittaker(u, lambda);
    let mut a = vec![0.0; n];
    for k in 1..n - 1 {
        a[k] = (z[k + 1] - 2.0 * z[k] + z[k - 1]) / (dt * dt);
    }
    a[0] = a[1];
    a[n - 1] = a[n - 2];
    Ok(a)
}

/// Writes a record: `# key = value` lines, then t, the input, the channels.
pub fn to_csv(rec: &FreeResponseRecord, comments: &[String]) -> String {
    let mut s = String::new();
    for c in comments {
        s += &format!("# {c}\n");
    }
    if let Some(n) = rec.cabinets {
        s += &format!("# cabinets = {n}\n");
    }
    if let Some(v) = rec.ex_m {
        s += &format!("# ex_m = {v}\n");
    }
    if let Some(v) = rec.ey_m {
        s += &format!("# ey_m = {v}\n");
    }
    if let Some(i) = rec.input_interpolation {
        s += &format!("# input_interpolation = {}\n", i.name());
    }
    s += "t,agx,agy";
    for (c, _) in &rec.channels {
        s += &format!(",{}", c.column());
    }
    s.push('\n');
    for k in 0..rec.time.len() {
        let a = rec.input.accel[k];
        s += &format!("{},{:.9e},{:.9e}", rec.time[k], a[0], a[1]);
        for (_, v) in &rec.channels {
            s += &format!(",{:.9e}", v[k]);
        }
        s.push('\n');
    }
    s
}

/// g, for converting accelerations.
pub const GRAVITY: f64 = G;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn banded_solve_matches_a_dense_solve() {
        let n = 30;
        let y: Vec<f64> = (0..n)
            .map(|k| (k as f64 * 0.3).sin() + 0.01 * k as f64)
            .collect();
        let lambda = 7.0;
        let z = whittaker(&y, lambda);
        let mut d = nalgebra::DMatrix::zeros(n - 3, n);
        for r in 0..n - 3 {
            for (k, c) in [-1.0, 3.0, -3.0, 1.0].iter().enumerate() {
                d[(r, r + k)] = *c;
            }
        }
        let a = nalgebra::DMatrix::identity(n, n) + d.transpose() * &d * lambda;
        let zd = a
            .lu()
            .solve(&nalgebra::DVector::from_vec(y.clone()))
            .unwrap();
        for k in 0..n {
            assert!((z[k] - zd[k]).abs() < 1e-10, "{k}: {} vs {}", z[k], zd[k]);
        }
    }

    #[test]
    fn whittaker_smoothing_preserves_a_quadratic_and_removes_noise() {
        let n = 400;
        let t: Vec<f64> = (0..n).map(|k| k as f64 / 256.0).collect();
        let quad: Vec<f64> = t.iter().map(|x| 0.1 + 0.3 * x - 0.2 * x * x).collect();
        let z = whittaker(&quad, 1e4);
        let worst = z
            .iter()
            .zip(&quad)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "third differences annihilate quadratics: {worst}"
        );
        // second derivative of a smooth displacement from noisy samples
        let u: Vec<f64> = t
            .iter()
            .map(|x| 0.05 * (2.0 * std::f64::consts::PI * 1.5 * x).sin())
            .collect();
        let a = differentiate_twice(&t, &u, DEFAULT_INPUT_CUTOFF_HZ, "x").unwrap();
        let exact = |x: f64| {
            -0.05
                * (2.0 * std::f64::consts::PI * 1.5).powi(2)
                * (2.0 * std::f64::consts::PI * 1.5 * x).sin()
        };
        let worst = (20..n - 20)
            .map(|k| (a[k] - exact(t[k])).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.02 * 4.44, "{worst}");
    }

    #[test]
    fn noise_estimate_recovers_white_noise_on_a_smooth_signal() {
        let mut s = 12345u64;
        let mut gauss = || {
            // Box-Muller from a LCG
            let mut u = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let y: Vec<f64> = (0..5000)
            .map(|k| (k as f64 * 0.01).sin() * 0.1 + 1e-3 * gauss())
            .collect();
        let est = estimate_noise(&y);
        assert!((est / 1e-3 - 1.0).abs() < 0.1, "{est}");
    }

    #[test]
    fn bad_records_are_clear_errors() {
        let e = FreeResponseRecord::parse("t,agx,agy\n0,0,0\n", "r.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("r.csv:1: header: no measured channel"), "{e}");
        let e = FreeResponseRecord::parse("t,ux\n0,0\n", "r.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("table input"), "{e}");
        let mut s = String::from("t,agx,agy,ux\n");
        for k in 0..20 {
            s += &format!(
                "{},0,0,{}\n",
                if k == 10 { 0.05 } else { k as f64 * 0.01 },
                0.0
            );
        }
        let e = FreeResponseRecord::parse(&s, "r.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("r.csv:12: t:"), "{e}");
        let rows: String = (0..20)
            .map(|k| format!("{},0,0,0\n", k as f64 * 0.01))
            .collect();
        let e =
            FreeResponseRecord::parse(&format!("# cabinets = two\nt,agx,agy,ux\n{rows}"), "r.csv")
                .unwrap_err()
                .to_string();
        assert!(e.contains("r.csv:1: cabinets"), "{e}");
        let e = FreeResponseRecord::parse(&format!("# ey_m = NaN\nt,agx,agy,ux\n{rows}"), "r.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("r.csv:1: ey_m: expected a finite number"),
            "{e}"
        );
    }
}

//! The description of an RIS array: cabinets, masses, eccentricity, spacings, bowl and
//! damping, read from and written to TOML. Defaults are the paper's (Section 3.1).

use crate::bowl::{Bowl, Lip};
use crate::damping::{DampingLaw, DampingModel};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Standard gravity used by the paper (m/s²); also the factor between g and m/s² in records.
pub const G: f64 = 9.81;

/// Where each cabinet's total acceleration (Eq. 17) is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum OutputPoint {
    /// The centroid of the cabinet's footprint, s_j = (x_j + l_x/2, 0).
    #[default]
    Footprint,
    /// The cabinet's centre of mass, s_j + e.
    CentreOfMass,
}

impl OutputPoint {
    /// The name used in TOML files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            OutputPoint::Footprint => "footprint",
            OutputPoint::CentreOfMass => "centre_of_mass",
        }
    }
}

/// The lip model, as written in the TOML file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum LipKind {
    /// η' = s + s_o (r − r_o) beyond r_o (the paper's).
    #[default]
    Linear,
    /// η' = s + k_h (r − r_o)^{3/2} beyond r_o.
    Hertz,
}

impl LipKind {
    /// The name used in TOML files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            LipKind::Linear => "linear",
            LipKind::Hertz => "hertz",
        }
    }
}

/// The bowl's profile parameters, Eq. (13).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BowlSpec {
    /// R, radius of the spherical centre (m).
    pub radius_m: f64,
    /// s, slope of the conical section.
    pub slope: f64,
    /// r_o, radial distance to the lip (m).
    pub lip_radius_m: f64,
    /// Which lip model applies beyond r_o.
    pub lip: LipKind,
    /// s_o, slope of the linear lip.
    pub lip_slope: f64,
    /// k_h of the Hertz lip (m^-1.5).
    pub hertz_k: f64,
}

impl Default for BowlSpec {
    fn default() -> Self {
        Self {
            radius_m: 0.127,
            slope: 0.095,
            lip_radius_m: 0.09,
            lip: LipKind::Linear,
            lip_slope: 100.0,
            hertz_k: 1000.0,
        }
    }
}

impl BowlSpec {
    /// The bowl these parameters describe.
    pub fn bowl(&self) -> Bowl {
        Bowl {
            radius: self.radius_m,
            slope: self.slope,
            lip_radius: self.lip_radius_m,
            lip: match self.lip {
                LipKind::Linear => Lip::Linear {
                    slope: self.lip_slope,
                },
                LipKind::Hertz => Lip::Hertz { k: self.hertz_k },
            },
        }
    }
}

/// How the balls are damped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampingSpec {
    /// `eq14` (the paper's law from each bearing's mass), `per_bearing`, or `none`.
    pub model: DampingModel,
    /// A factor on the coefficients (1 = as given).
    pub scale: f64,
    /// The coefficients of Eq. (14).
    pub law: DampingLaw,
    /// c_i for each bearing (N·s/m), used when `model = "per_bearing"`.
    pub per_bearing_ns_per_m: Vec<f64>,
}

impl Default for DampingSpec {
    fn default() -> Self {
        Self {
            model: DampingModel::Eq14,
            scale: 1.0,
            law: DampingLaw::default(),
            per_bearing_ns_per_m: Vec::new(),
        }
    }
}

/// The balls (massless in the paper; given mass and rotational inertia by models compiled
/// with `ball_inertia`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallSpec {
    /// m_b, mass of one ball (kg); 0 = massless, as in the paper.
    pub mass_kg: f64,
    /// ρ_b, ball radius (m).
    pub radius_m: f64,
}

impl Default for BallSpec {
    fn default() -> Self {
        Self {
            mass_kg: 0.0,
            radius_m: 0.0254,
        }
    }
}

/// An RIS array: N identical cabinets on N + 1 planks, two bearings per plank.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct System {
    /// N, the number of cabinets.
    pub cabinets: usize,
    /// m, the mass of one cabinet (kg).
    pub cabinet_mass_kg: f64,
    /// e_x, each cabinet's centre of mass from the centroid of its two planks (m).
    pub ex_m: f64,
    /// e_y (m).
    pub ey_m: f64,
    /// l_x, plank spacing on centres (m).
    pub plank_spacing_m: f64,
    /// l_y, bearing spacing on a plank (m).
    pub bearing_spacing_m: f64,
    /// g (m/s²).
    pub gravity_m_per_s2: f64,
    /// Where cabinet accelerations are reported.
    pub output_point: OutputPoint,
    /// The bowls.
    pub bowl: BowlSpec,
    /// The balls' damping.
    pub damping: DampingSpec,
    /// The balls themselves.
    pub balls: BallSpec,
}

impl Default for System {
    fn default() -> Self {
        Self {
            cabinets: 2,
            cabinet_mass_kg: 705.0,
            ex_m: 0.0,
            ey_m: 0.122,
            plank_spacing_m: 0.57,
            bearing_spacing_m: 1.10,
            gravity_m_per_s2: G,
            output_point: OutputPoint::Footprint,
            bowl: BowlSpec::default(),
            damping: DampingSpec::default(),
            balls: BallSpec::default(),
        }
    }
}

/// The largest array ris accepts (a row of server cabinets is tens long; the cap keeps a
/// typo from allocating gigabytes).
pub const MAX_CABINETS: usize = 1000;

impl System {
    /// The paper's system with `n` cabinets.
    pub fn with_cabinets(n: usize) -> Self {
        Self {
            cabinets: n,
            ..Self::default()
        }
    }

    /// n = 2(N + 1), the number of bearings.
    pub fn bearings(&self) -> usize {
        2 * (self.cabinets + 1)
    }

    /// 6 + 2n, the length of the state vector (Eq. 15).
    pub fn n_states(&self) -> usize {
        crate::state::n_states(self.bearings())
    }

    /// Checks every parameter; the error names the TOML field.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    field,
                    format!("must be a positive number, got {v}"),
                ))
            }
        };
        if !(1..=MAX_CABINETS).contains(&self.cabinets) {
            return Err(Error::invalid(
                "cabinets",
                format!("need 1 to {MAX_CABINETS} cabinets, got {}", self.cabinets),
            ));
        }
        positive("cabinet_mass_kg", self.cabinet_mass_kg)?;
        positive("plank_spacing_m", self.plank_spacing_m)?;
        positive("bearing_spacing_m", self.bearing_spacing_m)?;
        positive("gravity_m_per_s2", self.gravity_m_per_s2)?;
        for (field, e, l) in [
            ("ex_m", self.ex_m, self.plank_spacing_m),
            ("ey_m", self.ey_m, self.bearing_spacing_m),
        ] {
            if !e.is_finite() || (e / l).abs() > 0.5 {
                return Err(Error::invalid(
                    field,
                    format!(
                        "|eccentricity| must be at most half the spacing ({:.4} m), got {e} m: \
                         the centre of mass must lie over its planks (|ε| <= 1/2)",
                        0.5 * l
                    ),
                ));
            }
        }
        let b = &self.bowl;
        positive("bowl.radius_m", b.radius_m)?;
        positive("bowl.slope", b.slope)?;
        positive("bowl.lip_radius_m", b.lip_radius_m)?;
        let r1 = self.bowl.bowl().sphere_radius();
        if r1 >= b.lip_radius_m {
            return Err(Error::invalid(
                "bowl.lip_radius_m",
                format!(
                    "the spherical centre must end inside the lip: R sin(atan s) = {r1:.5} m \
                     but r_o = {} m",
                    b.lip_radius_m
                ),
            ));
        }
        match b.lip {
            LipKind::Linear => positive("bowl.lip_slope", b.lip_slope)?,
            LipKind::Hertz => positive("bowl.hertz_k", b.hertz_k)?,
        }
        // the lip not in use is still written out by `to_toml_commented`, where Rust's
        // `NaN` is not TOML's `nan`: the file would not read back
        for (field, v) in [("bowl.lip_slope", b.lip_slope), ("bowl.hertz_k", b.hertz_k)] {
            if !v.is_finite() {
                return Err(Error::invalid(
                    field,
                    format!("must be a finite number (even for the lip not in use), got {v}"),
                ));
            }
        }
        if !(self.balls.mass_kg.is_finite() && self.balls.mass_kg >= 0.0) {
            return Err(Error::invalid(
                "balls.mass_kg",
                format!("must be >= 0, got {}", self.balls.mass_kg),
            ));
        }
        positive("balls.radius_m", self.balls.radius_m)?;
        let d = &self.damping;
        if !(d.scale.is_finite() && d.scale >= 0.0) {
            return Err(Error::invalid(
                "damping.scale",
                format!("must be >= 0, got {}", d.scale),
            ));
        }
        positive("damping.law.break_mass_kg", d.law.break_mass_kg)?;
        let law = [d.law.quadratic, d.law.linear, d.law.slope, d.law.intercept];
        if !law.iter().all(|c| c.is_finite()) {
            return Err(Error::invalid(
                "damping.law",
                format!("coefficients must be finite, got {law:?}"),
            ));
        }
        if let Some(c) = d.per_bearing_ns_per_m.iter().find(|c| !c.is_finite()) {
            return Err(Error::invalid(
                "damping.per_bearing_ns_per_m",
                format!("coefficients must be finite, got {c}"),
            ));
        }
        if d.model == DampingModel::PerBearing {
            if d.per_bearing_ns_per_m.len() != self.bearings() {
                return Err(Error::invalid(
                    "damping.per_bearing_ns_per_m",
                    format!(
                        "need one coefficient per bearing: {} for N = {}, got {}",
                        self.bearings(),
                        self.cabinets,
                        d.per_bearing_ns_per_m.len()
                    ),
                ));
            }
            if let Some(c) = d
                .per_bearing_ns_per_m
                .iter()
                .find(|c| !(c.is_finite() && **c >= 0.0))
            {
                return Err(Error::invalid(
                    "damping.per_bearing_ns_per_m",
                    format!("coefficients must be >= 0, got {c}"),
                ));
            }
        }
        self.check_damping_coefficients()
    }

    /// The eccentricity ratios ε = (e_x / l_x, e_y / l_y).
    pub fn eccentricity_ratios(&self) -> [f64; 2] {
        [
            self.ex_m / self.plank_spacing_m,
            self.ey_m / self.bearing_spacing_m,
        ]
    }

    /// The weights a_1…a_4 of Eq. (6): each corner's share of a cabinet's weight.
    pub fn corner_weights(&self) -> [f64; 4] {
        let [ex, ey] = self.eccentricity_ratios();
        [
            (1.0 - 2.0 * ex) * (1.0 - 2.0 * ey) / 4.0,
            (1.0 - 2.0 * ex) * (1.0 + 2.0 * ey) / 4.0,
            (1.0 + 2.0 * ex) * (1.0 - 2.0 * ey) / 4.0,
            (1.0 + 2.0 * ex) * (1.0 + 2.0 * ey) / 4.0,
        ]
    }

    /// The weights b_i: each bearing's share of one cabinet's weight, bearings numbered plank
    /// by plank. Cabinet j (0-based) rests on planks j (its x− corners, a_1/a_2) and j + 1
    /// (a_3/a_4).
    pub fn bearing_weights(&self) -> Vec<f64> {
        let a = self.corner_weights();
        let mut b = vec![0.0; self.bearings()];
        for j in 0..self.cabinets {
            b[2 * j] += a[0];
            b[2 * j + 1] += a[1];
            b[2 * j + 2] += a[2];
            b[2 * j + 3] += a[3];
        }
        b
    }

    /// Each bearing's mass m_i = m b_i (kg).
    pub fn bearing_masses(&self) -> Vec<f64> {
        let m = self.cabinet_mass_kg;
        self.bearing_weights().iter().map(|bi| m * bi).collect()
    }

    /// Each bearing's damping coefficient c_i (N·s/m) for the bearing masses `bearing_mass`
    /// ([`System::bearing_masses`]): the damping scale times
    /// [`System::unscaled_damping_coefficients`].
    pub fn damping_coefficients(&self, bearing_mass: &[f64]) -> Vec<f64> {
        let scale = self.damping.scale;
        self.unscaled_damping_coefficients(bearing_mass)
            .into_iter()
            .map(|c| scale * c)
            .collect()
    }

    /// Each bearing's damping coefficient before the damping scale (N·s/m): Eq. (14) at its
    /// mass, the per-bearing values, or none.
    pub fn unscaled_damping_coefficients(&self, bearing_mass: &[f64]) -> Vec<f64> {
        let d = &self.damping;
        match d.model {
            DampingModel::Eq14 => bearing_mass
                .iter()
                .map(|mi| d.law.coefficient(*mi))
                .collect(),
            DampingModel::PerBearing => d.per_bearing_ns_per_m.clone(),
            DampingModel::None => vec![0.0; bearing_mass.len()],
        }
    }

    /// What only the bearing masses show: Eq. (14) gives every bearing a damping ≥ 0.
    fn check_damping_coefficients(&self) -> Result<()> {
        let bearing_mass = self.bearing_masses();
        let damping = self.damping_coefficients(&bearing_mass);
        if let Some(i) = damping.iter().position(|c| !(c.is_finite() && *c >= 0.0)) {
            return Err(Error::invalid(
                "damping.law",
                format!(
                    "Eq. (14) with these coefficients gives c_{} = {:.4} N·s/m for bearing {} (m_i = {:.1} kg); damping must be >= 0",
                    i + 1,
                    damping[i],
                    i + 1,
                    bearing_mass[i]
                ),
            ));
        }
        Ok(())
    }

    /// Parses a TOML description; `name` is used in error messages.
    pub fn from_toml_str(text: &str, name: &str) -> Result<Self> {
        let sys: System = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(0);
            Error::parse(name, line, "toml", e.message().trim().to_string())
        })?;
        sys.validate().map_err(|e| match e {
            Error::Invalid { field, message } => {
                Error::parse(name, line_of_field(text, &field), field, message)
            }
            other => other,
        })?;
        Ok(sys)
    }

    /// Reads and validates a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// A complete TOML description with a comment on every field.
    pub fn to_toml_commented(&self) -> String {
        let d = &self.damping;
        let b = &self.bowl;
        let list = |v: &[f64]| {
            v.iter()
                .map(|c| format!("{c:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let text = format!(
            "# ris system description. SI units throughout (m, kg, s); defaults are the paper's.\n\
             # N cabinets stand on N + 1 planks spaced plank_spacing_m apart; each plank carries two\n\
             # bearings bearing_spacing_m apart, so there are 2(N + 1) bearings.\n\
             cabinets = {}                    # N, number of cabinets (1 to 1000)\n\
             cabinet_mass_kg = {:?}           # m, mass of one cabinet (kg)\n\
             ex_m = {:?}                      # e_x, each cabinet's centre of mass from the centroid of its planks (m), |e_x| <= plank_spacing_m / 2\n\
             ey_m = {:?}                      # e_y (m), |e_y| <= bearing_spacing_m / 2\n\
             plank_spacing_m = {:?}           # l_x, plank spacing on centres (m)\n\
             bearing_spacing_m = {:?}         # l_y, bearing spacing on a plank (m)\n\
             gravity_m_per_s2 = {:?}          # g (m/s^2)\n\
             output_point = \"{}\"            # where cabinet accelerations (Eq. 17) are taken: \"footprint\" (centroid of the cabinet's footprint) or \"centre_of_mass\"\n\
             \n\
             [bowl]                           # Eq. (13): spherical centre, conical section, lip\n\
             radius_m = {:?}                  # R, radius of curvature of the spherical centre (m)\n\
             slope = {:?}                     # s, slope of the conical section (the paper calibrated 0.095 from the nominal 0.1)\n\
             lip_radius_m = {:?}              # r_o, radial distance to the lip (m); must exceed R sin(atan s)\n\
             lip = \"{}\"                     # beyond r_o: \"linear\" (eta' = s + s_o (r - r_o), the paper's) or \"hertz\" (eta' = s + k_h (r - r_o)^1.5)\n\
             lip_slope = {:?}                 # s_o, slope of the linear lip\n\
             hertz_k = {:?}                   # k_h, stiffness of the Hertz lip (m^-1.5)\n\
             \n\
             [damping]                        # viscous damping on the ball velocity, f_i = c_i dr_i/dt\n\
             model = \"{}\"                   # \"eq14\" (Eq. 14 from each bearing's mass), \"per_bearing\" (the list below) or \"none\"\n\
             scale = {:?}                     # factor on the coefficients\n\
             per_bearing_ns_per_m = [{}]      # c_i for bearings 1..2(N+1) (N s/m), used when model = \"per_bearing\"\n\
             \n\
             [damping.law]                    # Eq. (14): c = q (4 m_i)^2 + l (4 m_i) for m_i <= m_b, else a m_i + c0\n\
             quadratic = {:?}                 # q (N s/m per kg^2)\n\
             linear = {:?}                    # l (N s/m per kg)\n\
             slope = {:?}                     # a (N s/m per kg)\n\
             intercept = {:?}                 # c0 (N s/m)\n\
             break_mass_kg = {:?}             # m_b, bearing mass where the branches meet (kg)\n\
             \n\
             [balls]                          # the paper's balls are massless; models compiled with ball_inertia use these\n\
             mass_kg = {:?}                   # mass of one ball (kg); 0 = massless\n\
             radius_m = {:?}                  # ball radius (m)\n",
            self.cabinets,
            self.cabinet_mass_kg,
            self.ex_m,
            self.ey_m,
            self.plank_spacing_m,
            self.bearing_spacing_m,
            self.gravity_m_per_s2,
            self.output_point.name(),
            b.radius_m,
            b.slope,
            b.lip_radius_m,
            b.lip.name(),
            b.lip_slope,
            b.hertz_k,
            d.model.name(),
            d.scale,
            list(&d.per_bearing_ns_per_m),
            d.law.quadratic,
            d.law.linear,
            d.law.slope,
            d.law.intercept,
            d.law.break_mass_kg,
            self.balls.mass_kg,
            self.balls.radius_m,
        );
        align_comments(&text)
    }
}

/// Pads `key = value # comment` lines so the comments start in one column.
fn align_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 1024);
    for line in text.lines() {
        match line.split_once('#') {
            Some((code, comment)) if !code.trim().is_empty() => {
                out.push_str(&format!("{:<34}#{}\n", code.trim_end(), comment.trim_end()));
            }
            _ => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out
}

/// The 1-based line of `field` ("key", "table.key" or "table.sub.key") in TOML text: the
/// key's line inside its table, else the table's header, else 0 (not in the file).
fn line_of_field(text: &str, field: &str) -> usize {
    let (table, key) = field.rsplit_once('.').unwrap_or(("", field));
    let mut current = String::new();
    let (mut header, mut own_table) = (0, 0);
    for (i, l) in text.lines().enumerate() {
        let t = l.trim_start().trim_start_matches('\u{feff}');
        if let Some(rest) = t.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            if current == table {
                header = i + 1;
            }
            if current == field {
                own_table = i + 1;
            }
            continue;
        }
        let k = t.split('=').next().unwrap_or("").trim().trim_matches('"');
        if current == table && k == key {
            return i + 1;
        }
    }
    // a field that is a table ("damping.law") is at its header
    if own_table > 0 { own_table } else { header }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commented_toml_round_trips() {
        for n in [1, 2, 8] {
            let mut s = System::with_cabinets(n);
            s.bowl.lip = LipKind::Hertz;
            s.output_point = OutputPoint::CentreOfMass;
            s.damping.model = DampingModel::PerBearing;
            s.damping.per_bearing_ns_per_m = vec![50.0; s.bearings()];
            let text = s.to_toml_commented();
            let back = System::from_toml_str(&text, "t.toml").unwrap();
            assert_eq!(back, s);
            for line in text.lines().filter(|l| l.contains('=')) {
                assert!(line.contains('#'), "uncommented field: {line}");
            }
        }
        let d = System::default();
        assert_eq!(
            System::from_toml_str(&d.to_toml_commented(), "d").unwrap(),
            d
        );
    }

    #[test]
    fn partial_file_takes_defaults() {
        let s = System::from_toml_str("cabinets = 4\n[bowl]\nslope = 0.1\n", "p").unwrap();
        assert_eq!(s.cabinets, 4);
        assert_eq!(s.bowl.slope, 0.1);
        assert_eq!(s.bowl.radius_m, 0.127);
        assert_eq!(s.cabinet_mass_kg, 705.0);
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let e = System::from_toml_str("cabinets = 2\nex_m = 0.4\n", "sys.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("sys.toml:2: ex_m:"), "{msg}");
        let e = System::from_toml_str("cabinets = 2\n\nbogus = 1\n", "sys.toml").unwrap_err();
        assert!(e.to_string().contains("sys.toml:3"), "{e}");
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = System::from_toml_str("cabinets = \"two\"\n", "s").unwrap_err();
        assert!(e.to_string().starts_with("s:1:"), "{e}");
        // the key's line inside its own table, not the first key of that name
        let text = System::with_cabinets(2).to_toml_commented();
        let set = |table: &str, key: &str, value: &str| -> (String, usize) {
            let mut current = String::new();
            let mut at = 0;
            let lines: Vec<String> = text
                .lines()
                .enumerate()
                .map(|(i, l)| {
                    if let Some(r) = l.strip_prefix('[') {
                        current = r.split(']').next().unwrap().to_string();
                    } else if current == table && l.split('=').next().unwrap().trim() == key {
                        at = i + 1;
                        return format!("{key} = {value}");
                    }
                    l.to_string()
                })
                .collect();
            (lines.join("\n"), at)
        };
        let (broken, at) = set("balls", "radius_m", "0.0");
        let e = System::from_toml_str(&broken, "t").unwrap_err().to_string();
        assert!(e.starts_with(&format!("t:{at}: balls.radius_m")), "{e}");
        // Eq. (14) constants that make a bearing's damping negative
        let (broken, _) = set("damping.law", "intercept", "-9300.8");
        let e = System::from_toml_str(&broken, "t").unwrap_err().to_string();
        assert!(e.contains("damping must be >= 0"), "{e}");
        let header = text
            .lines()
            .position(|l| l.starts_with("[damping.law]"))
            .unwrap()
            + 1;
        assert!(e.starts_with(&format!("t:{header}: damping.law")), "{e}");
        let (broken, at) = set("damping.law", "break_mass_kg", "-160");
        let e = System::from_toml_str(&broken, "t").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("t:{at}: damping.law.break_mass_kg")),
            "{e}"
        );
        let (broken, at) = set("damping.law", "slope", "nan");
        let e = System::from_toml_str(&broken, "t").unwrap_err().to_string();
        assert!(e.contains("damping.law"), "{e}");
        assert!(at > 0);
        // the lip and damping values not in use are written out, so must be finite too
        for (table, key) in [("bowl", "hertz_k"), ("damping", "per_bearing_ns_per_m")] {
            let value = if key == "hertz_k" {
                "nan"
            } else {
                "[1.0, inf]"
            };
            let (broken, at) = set(table, key, value);
            let e = System::from_toml_str(&broken, "t").unwrap_err().to_string();
            assert!(e.starts_with(&format!("t:{at}: {table}.{key}")), "{e}");
        }
    }

    #[test]
    fn validation_rules() {
        let bad = |f: &dyn Fn(&mut System)| {
            let mut s = System::default();
            f(&mut s);
            s.validate().unwrap_err()
        };
        assert!(bad(&|s| s.cabinets = 0).to_string().contains("cabinets"));
        assert!(
            bad(&|s| s.cabinets = 100_000_000)
                .to_string()
                .contains("1 to 1000")
        );
        assert!(bad(&|s| s.ey_m = 0.56).to_string().contains("ey_m"));
        assert!(
            bad(&|s| s.bowl.slope = 0.0)
                .to_string()
                .contains("bowl.slope")
        );
        assert!(
            bad(&|s| s.cabinet_mass_kg = -1.0)
                .to_string()
                .contains("cabinet_mass_kg")
        );
        assert!(
            bad(&|s| s.plank_spacing_m = f64::NAN)
                .to_string()
                .contains("plank")
        );
        // R sin(atan s) >= r_o
        assert!(
            bad(&|s| s.bowl.lip_radius_m = 0.01)
                .to_string()
                .contains("lip_radius_m")
        );
        assert!(
            bad(&|s| {
                s.damping.model = DampingModel::PerBearing;
                s.damping.per_bearing_ns_per_m = vec![1.0; 3];
            })
            .to_string()
            .contains("one coefficient per bearing")
        );
        // the boundary |ε| = 1/2 is allowed
        let s = System {
            ey_m: 0.55,
            ..System::default()
        };
        s.validate().unwrap();
    }
}

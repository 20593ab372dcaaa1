//! The description of an RIS array: cabinets, masses, eccentricity, spacings, bowl and
//! damping, read from and written to TOML. Defaults are the paper's (Section 3.1).
//!
//! An array is either uniform (N cabinets of one mass and eccentricity, the paper's) or
//! described cabinet by cabinet in `[[cabinet]]` tables, each with its own mass and
//! eccentricity.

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

/// One cabinet of an array described cabinet by cabinet (a `[[cabinet]]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cabinet {
    /// m_j, the cabinet's mass (kg).
    pub mass_kg: f64,
    /// e_x,j, its centre of mass from the centroid of its two planks (m); default 0.
    #[serde(default)]
    pub ex_m: f64,
    /// e_y,j (m); default 0.
    #[serde(default)]
    pub ey_m: f64,
}

/// An RIS array: N cabinets on N + 1 planks, two bearings per plank.
///
/// The cabinets are uniform (`cabinet_mass_kg`, `ex_m`, `ey_m` for every one) unless
/// `per_cabinet` lists them one by one; then its length is N and the three uniform fields
/// are not used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct System {
    /// N, the number of cabinets.
    pub cabinets: usize,
    /// m, the mass of one cabinet (kg), when the cabinets are uniform.
    pub cabinet_mass_kg: f64,
    /// e_x, each cabinet's centre of mass from the centroid of its two planks (m), when the
    /// cabinets are uniform.
    pub ex_m: f64,
    /// e_y (m), when the cabinets are uniform.
    pub ey_m: f64,
    /// The cabinets one by one, from the first plank's end (x−) on: the `[[cabinet]]`
    /// tables. Empty for a uniform array.
    #[serde(rename = "cabinet", skip_serializing_if = "Vec::is_empty")]
    pub per_cabinet: Vec<Cabinet>,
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
            per_cabinet: Vec::new(),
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

    /// The paper's system with the cabinets `cabinets`, described one by one.
    pub fn with_cabinet_list(cabinets: Vec<Cabinet>) -> Self {
        Self {
            cabinets: cabinets.len(),
            per_cabinet: cabinets,
            ..Self::default()
        }
    }

    /// Whether the cabinets are described one by one (`[[cabinet]]` tables).
    pub fn has_cabinet_list(&self) -> bool {
        !self.per_cabinet.is_empty()
    }

    /// Every cabinet's mass and eccentricity, the uniform ones repeated N times.
    pub fn cabinet_list(&self) -> Vec<Cabinet> {
        if self.has_cabinet_list() {
            return self.per_cabinet.clone();
        }
        vec![self.uniform_cabinet(); self.cabinets]
    }

    /// The cabinet the uniform fields describe (`cabinet_mass_kg`, `ex_m`, `ey_m`).
    fn uniform_cabinet(&self) -> Cabinet {
        Cabinet {
            mass_kg: self.cabinet_mass_kg,
            ex_m: self.ex_m,
            ey_m: self.ey_m,
        }
    }

    /// M = Σ m_j, the cabinets' total mass (kg).
    pub fn total_mass_kg(&self) -> f64 {
        if self.has_cabinet_list() {
            self.per_cabinet.iter().map(|c| c.mass_kg).sum()
        } else {
            self.cabinets as f64 * self.cabinet_mass_kg
        }
    }

    /// e, the cabinets' centre of mass about O (m): Σ_j m_j (c_j + e_j) / M with
    /// c_j = ((j + ½ − N/2) l_x, 0) the centre of cabinet j's footprint, which equals
    /// Σ_i m_i ξ_i / M since the weights of Eq. (6) keep each cabinet's centre of mass.
    ///
    /// A uniform array's e is its (e_x, e_y) exactly (the c_j cancel). Listed cabinets are
    /// summed in mirror pairs, c_j (m_j − m_{N−1−j}) + m_j e_x,j + m_{N−1−j} e_x,N−1−j (as the
    /// compiled models sum them), so that a row symmetric about the y axis has e_x = 0
    /// exactly.
    pub fn centre_of_mass(&self) -> [f64; 2] {
        if !self.has_cabinet_list() {
            return [self.ex_m, self.ey_m];
        }
        let [sx, sy] = first_moment(&self.per_cabinet, self.plank_spacing_m);
        let m = self.total_mass_kg();
        [sx / m, sy / m]
    }

    /// S = M e = Σ_j m_j (c_j + e_j) (kg m), summed over the cabinets (listed, or the
    /// uniform array's N equal ones) in mirror pairs as [`System::centre_of_mass`] says.
    pub fn first_moment(&self) -> [f64; 2] {
        first_moment(&self.cabinet_list(), self.plank_spacing_m)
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
        positive("plank_spacing_m", self.plank_spacing_m)?;
        positive("bearing_spacing_m", self.bearing_spacing_m)?;
        positive("gravity_m_per_s2", self.gravity_m_per_s2)?;
        if self.has_cabinet_list() {
            self.validate_cabinet_list()?;
        } else {
            let fields = ["cabinet_mass_kg", "ex_m", "ey_m"];
            self.validate_cabinet(&self.uniform_cabinet(), fields)?;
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

    /// The `[[cabinet]]` tables: one per cabinet, each valid; the error names the table
    /// (`cabinet[2].ey_m` is the second table's `ey_m`).
    fn validate_cabinet_list(&self) -> Result<()> {
        if self.per_cabinet.len() != self.cabinets {
            return Err(Error::invalid(
                "cabinets",
                format!(
                    "{} [[cabinet]] tables describe N = {} cabinets, but cabinets = {}",
                    self.per_cabinet.len(),
                    self.per_cabinet.len(),
                    self.cabinets
                ),
            ));
        }
        for (j, c) in self.per_cabinet.iter().enumerate() {
            let fields = ["mass_kg", "ex_m", "ey_m"].map(|f| format!("cabinet[{}].{f}", j + 1));
            self.validate_cabinet(c, fields.each_ref().map(String::as_str))?;
        }
        Ok(())
    }

    /// One cabinet's mass and eccentricity; `fields` name them in errors.
    fn validate_cabinet(&self, c: &Cabinet, fields: [&str; 3]) -> Result<()> {
        if !(c.mass_kg.is_finite() && c.mass_kg > 0.0) {
            return Err(Error::invalid(
                fields[0],
                format!("must be a positive number, got {}", c.mass_kg),
            ));
        }
        for (field, e, l) in [
            (fields[1], c.ex_m, self.plank_spacing_m),
            (fields[2], c.ey_m, self.bearing_spacing_m),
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
        Ok(())
    }

    /// The weights a_1…a_4 of Eq. (6): each corner's share of `cabinet`'s weight, corners
    /// (x−,y−), (x−,y+), (x+,y−), (x+,y+).
    pub fn corner_weights(&self, cabinet: &Cabinet) -> [f64; 4] {
        let ex = cabinet.ex_m / self.plank_spacing_m;
        let ey = cabinet.ey_m / self.bearing_spacing_m;
        [
            (1.0 - 2.0 * ex) * (1.0 - 2.0 * ey) / 4.0,
            (1.0 - 2.0 * ex) * (1.0 + 2.0 * ey) / 4.0,
            (1.0 + 2.0 * ex) * (1.0 - 2.0 * ey) / 4.0,
            (1.0 + 2.0 * ex) * (1.0 + 2.0 * ey) / 4.0,
        ]
    }

    /// Each bearing's mass m_i = Σ_j m_j a_{j,k} (kg), Eqs. (6) and (8): the shares of the
    /// cabinets it carries, bearings numbered plank by plank. Cabinet j (0-based) rests on
    /// planks j (its x− corners, a_1/a_2) and j + 1 (a_3/a_4).
    ///
    /// Where the cabinets a bearing carries have one mass m, that is m b_i as Eq. (8)
    /// writes it (the weights summed, then scaled), so that equal cabinets listed one by
    /// one give the uniform array's masses to the bit.
    pub fn bearing_masses(&self) -> Vec<f64> {
        let mut shares: Vec<Vec<(f64, f64)>> = vec![Vec::new(); self.bearings()];
        for (j, c) in self.cabinet_list().iter().enumerate() {
            for (k, a) in self.corner_weights(c).iter().enumerate() {
                shares[2 * j + k].push((c.mass_kg, *a));
            }
        }
        shares
            .iter()
            .map(|s| {
                if s.iter().all(|(m, _)| *m == s[0].0) {
                    s[0].0 * s.iter().map(|(_, a)| a).sum::<f64>()
                } else {
                    s.iter().map(|(m, a)| m * a).sum()
                }
            })
            .collect()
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
    ///
    /// With `[[cabinet]]` tables, their count is N; the top-level `cabinets`,
    /// `cabinet_mass_kg`, `ex_m` and `ey_m` must then be absent or agree with every table.
    pub fn from_toml_str(text: &str, name: &str) -> Result<Self> {
        let mut sys: System = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(0);
            Error::parse(name, line, "toml", e.message().trim().to_string())
        })?;
        // a field's error at the field's line in the file
        let at_line = |e: Error| match e {
            Error::Invalid { field, message } => {
                Error::parse(name, line_of_field(text, &field), field, message)
            }
            other => other,
        };
        if sys.has_cabinet_list() {
            let table: toml::Table = toml::from_str(text)
                .map_err(|e| Error::parse(name, 0, "toml", e.message().trim().to_string()))?;
            sys.agree_with_cabinet_list(&table).map_err(at_line)?;
        }
        sys.validate().map_err(at_line)?;
        Ok(sys)
    }

    /// Checks the top-level uniform fields present in `table` against the `[[cabinet]]`
    /// tables, and sets N from the tables when `cabinets` is absent.
    fn agree_with_cabinet_list(&mut self, table: &toml::Table) -> Result<()> {
        let n = self.per_cabinet.len();
        if table.contains_key("cabinets") && self.cabinets != n {
            return Err(Error::invalid(
                "cabinets",
                format!(
                    "cabinets = {} but the {n} [[cabinet]] tables describe N = {n}: \
                     leave cabinets out or make it agree",
                    self.cabinets
                ),
            ));
        }
        self.cabinets = n;
        type Field = (&'static str, f64, fn(&Cabinet) -> f64, &'static str);
        let uniform: [Field; 3] = [
            (
                "cabinet_mass_kg",
                self.cabinet_mass_kg,
                |c| c.mass_kg,
                "mass_kg",
            ),
            ("ex_m", self.ex_m, |c| c.ex_m, "ex_m"),
            ("ey_m", self.ey_m, |c| c.ey_m, "ey_m"),
        ];
        for (field, value, of, key) in uniform {
            if !table.contains_key(field) {
                continue;
            }
            if let Some(j) = self.per_cabinet.iter().position(|c| of(c) != value) {
                return Err(Error::invalid(
                    field,
                    format!(
                        "{field} = {value:?} disagrees with cabinet {}'s {key} = {:?}: with \
                         [[cabinet]] tables, leave {field} out (each table gives its own)",
                        j + 1,
                        of(&self.per_cabinet[j])
                    ),
                ));
            }
        }
        // they agree, and are not used with the tables: as if absent, so that the file
        // written back (without them) reads back the same
        let defaults = System::default();
        self.cabinet_mass_kg = defaults.cabinet_mass_kg;
        (self.ex_m, self.ey_m) = (defaults.ex_m, defaults.ey_m);
        Ok(())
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
             {}\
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
            self.uniform_cabinet_lines(),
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
        align_comments(&(text + &self.cabinet_tables()))
    }

    /// The top-level lines of a uniform array's cabinets; a comment for a listed one.
    fn uniform_cabinet_lines(&self) -> String {
        if self.has_cabinet_list() {
            return "# each cabinet's mass and eccentricity: the [[cabinet]] tables at the end\n"
                .to_string();
        }
        format!(
            "cabinet_mass_kg = {:?}           # m, mass of one cabinet (kg)\n\
             ex_m = {:?}                      # e_x, each cabinet's centre of mass from the centroid of its planks (m), |e_x| <= plank_spacing_m / 2\n\
             ey_m = {:?}                      # e_y (m), |e_y| <= bearing_spacing_m / 2\n",
            self.cabinet_mass_kg, self.ex_m, self.ey_m
        )
    }

    /// The `[[cabinet]]` tables of a listed array (nothing for a uniform one).
    fn cabinet_tables(&self) -> String {
        let mut out = String::new();
        for (j, c) in self.per_cabinet.iter().enumerate() {
            out.push_str(&format!(
                "\n[[cabinet]]                      # cabinet {} of {}, from the first plank (x-) on\n\
                 mass_kg = {:?}                   # m_j, its mass (kg)\n\
                 ex_m = {:?}                      # e_x, its centre of mass from the centroid of its planks (m)\n\
                 ey_m = {:?}                      # e_y (m)\n",
                j + 1,
                self.per_cabinet.len(),
                c.mass_kg,
                c.ex_m,
                c.ey_m
            ));
        }
        out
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
    if let Some(rest) = field.strip_prefix("cabinet[") {
        return line_in_cabinet_table(text, rest);
    }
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

/// The line of `k].key` (from a field `cabinet[k].key`): the key in the k-th
/// `[[cabinet]]` table, else that table's header.
fn line_in_cabinet_table(text: &str, rest: &str) -> usize {
    let Some((k, key)) = rest.split_once("].") else {
        return 0;
    };
    let Ok(k) = k.parse::<usize>() else {
        return 0;
    };
    let (mut seen, mut header) = (0, 0);
    for (i, l) in text.lines().enumerate() {
        let t = l.trim_start();
        if t.starts_with('[') {
            let inside = t.starts_with("[[") && t[2..].trim_start().starts_with("cabinet");
            seen += usize::from(inside && t.contains("]]"));
            if seen == k && inside && header == 0 {
                header = i + 1;
            } else if header > 0 {
                break;
            }
            continue;
        }
        if header > 0 && t.split('=').next().unwrap_or("").trim().trim_matches('"') == key {
            return i + 1;
        }
    }
    header
}

/// Σ_j m_j (c_j + e_j) of `cabinets` on planks `lx` apart, S_x in mirror pairs
/// c_j (m_j − m_{N−1−j}) + m_j e_x,j + m_{N−1−j} e_x,N−1−j (c_{N−1−j} = −c_j).
fn first_moment(cabinets: &[Cabinet], lx: f64) -> [f64; 2] {
    let n = cabinets.len();
    let mut sx = 0.0;
    for j in 0..n.div_ceil(2) {
        let (c, k) = (&cabinets[j], n - 1 - j);
        if k == j {
            sx += c.mass_kg * c.ex_m;
            continue;
        }
        let mirror = &cabinets[k];
        let centre = (j as f64 + 0.5 - 0.5 * n as f64) * lx;
        let moments = c.mass_kg * c.ex_m + mirror.mass_kg * mirror.ex_m;
        sx += centre * (c.mass_kg - mirror.mass_kg) + moments;
    }
    let sy: f64 = cabinets.iter().map(|c| c.mass_kg * c.ey_m).sum();
    [sx, sy]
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

    const TWO_UNEQUAL: &str = "[[cabinet]]\nmass_kg = 1100.0\nex_m = 0.05\ney_m = -0.2\n\n\
                               [[cabinet]]\nmass_kg = 400.0\ney_m = 0.15\n";

    #[test]
    fn cabinet_tables_set_n_and_each_cabinet() {
        let s = System::from_toml_str(TWO_UNEQUAL, "t").unwrap();
        assert_eq!(s.cabinets, 2);
        assert!(s.has_cabinet_list());
        assert_eq!(s.per_cabinet[1].ex_m, 0.0, "e_x defaults to 0");
        assert_eq!(s.total_mass_kg(), 1500.0);
        let [ex, ey] = s.centre_of_mass();
        let footprints = 0.57 * (-0.5 * 1100.0 + 0.5 * 400.0);
        assert!(
            (ex - (footprints + 1100.0 * 0.05) / 1500.0).abs() < 1e-15,
            "{ex}"
        );
        assert!((ey - (1100.0 * -0.2 + 400.0 * 0.15) / 1500.0).abs() < 1e-15);
        // written back as tables, and read back the same
        let text = s.to_toml_commented();
        let tables = text.lines().filter(|l| l.starts_with("[[cabinet]]"));
        assert_eq!(tables.count(), 2);
        assert!(!text.contains("cabinet_mass_kg ="), "{text}");
        assert_eq!(System::from_toml_str(&text, "back").unwrap(), s);
        // top-level fields that agree are accepted
        let agreeing = format!("cabinets = 2\n{TWO_UNEQUAL}");
        assert_eq!(System::from_toml_str(&agreeing, "t").unwrap(), s);
        let equal =
            "cabinet_mass_kg = 700.0\n[[cabinet]]\nmass_kg = 700.0\n[[cabinet]]\nmass_kg = 700.0\n";
        let read = System::from_toml_str(equal, "t").unwrap();
        assert_eq!(read.cabinets, 2);
        // and write back to a file that reads back the same
        let back = System::from_toml_str(&read.to_toml_commented(), "back").unwrap();
        assert_eq!(back, read);
    }

    #[test]
    fn cabinet_tables_that_disagree_are_errors_naming_line_and_field() {
        let err = |text: &str| {
            System::from_toml_str(text, "s.toml")
                .unwrap_err()
                .to_string()
        };
        let e = err(&format!("cabinets = 3\n{TWO_UNEQUAL}"));
        assert!(e.starts_with("s.toml:1: cabinets:"), "{e}");
        assert!(e.contains("describe N = 2"), "{e}");
        let e = err(&format!("\ncabinet_mass_kg = 1100.0\n{TWO_UNEQUAL}"));
        assert!(e.starts_with("s.toml:2: cabinet_mass_kg:"), "{e}");
        assert!(e.contains("cabinet 2's mass_kg = 400.0"), "{e}");
        let e = err(&format!("ey_m = -0.2\n{TWO_UNEQUAL}"));
        assert!(e.starts_with("s.toml:1: ey_m:"), "{e}");
        // a bad value in a table names the table and its line
        let bad = TWO_UNEQUAL.replace("ey_m = 0.15", "ey_m = 0.6");
        let e = err(&bad);
        assert!(e.starts_with("s.toml:8: cabinet[2].ey_m:"), "{e}");
        let bad = TWO_UNEQUAL.replace("mass_kg = 1100.0", "mass_kg = -5.0");
        assert!(
            err(&bad).starts_with("s.toml:2: cabinet[1].mass_kg:"),
            "{}",
            err(&bad)
        );
        let e = err("[[cabinet]]\nmass_kg = 1.0\nbogus = 2\n");
        assert!(e.contains("s.toml:3") && e.contains("bogus"), "{e}");
        let e = err("[[cabinet]]\nex_m = 0.1\n");
        assert!(e.contains("mass_kg"), "{e}");
        // a program's system is checked the same way
        let mut s = System::from_toml_str(TWO_UNEQUAL, "t").unwrap();
        s.cabinets = 5;
        assert!(s.validate().unwrap_err().to_string().contains("cabinets"));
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

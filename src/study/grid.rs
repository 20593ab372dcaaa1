//! The grid of a study: every combination of N, e_x, e_y, loading angle and scaling is one
//! point, in a fixed order; a shard `k/n` takes every n-th point from the k-th (round robin,
//! so that shards get similar mixes of cheap and costly points).

use crate::error::{Error, Result};
use ris_core::System;
use serde::{Deserialize, Serialize};

/// The grid of a study. Every combination is one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Numbers of cabinets.
    pub cabinets: Vec<usize>,
    /// e_x values (m).
    pub ex_m: Vec<f64>,
    /// e_y values (m).
    pub ey_m: Vec<f64>,
    /// Loading angles (degrees).
    pub angles_deg: Vec<f64>,
    /// Ground-motion scalings.
    pub scales: Vec<f64>,
}

impl Default for Grid {
    /// The paper's grid: N = 1, 2, 4, 8; e_x = 0; e_y = 0, 0.12, 0.24, 0.36 m; 0° and 90°;
    /// scales 0.05 to 1.0 in steps of 0.05 (640 points).
    fn default() -> Self {
        Self {
            cabinets: vec![1, 2, 4, 8],
            ex_m: vec![0.0],
            ey_m: vec![0.0, 0.12, 0.24, 0.36],
            angles_deg: vec![0.0, 90.0],
            scales: (1..=20).map(|k| k as f64 * 0.05).collect(),
        }
    }
}

/// One point of a study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Index into the study's records.
    pub record: usize,
    /// N.
    pub cabinets: usize,
    /// e_x (m): the cabinets' eccentricity, or for cabinets listed one by one the array's
    /// centre of mass about O.
    pub ex_m: f64,
    /// e_y (m), as `ex_m`.
    pub ey_m: f64,
    /// Loading angle (degrees).
    pub angle_deg: f64,
    /// Ground-motion scaling.
    pub scale: f64,
}

/// The N and eccentricities of a study's grid: lists to vary over, or the array of a
/// system that lists its cabinets one by one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArrayLists {
    /// Numbers of cabinets; `None`: the paper's 1, 2, 4, 8.
    pub cabinets: Option<Vec<usize>>,
    /// e_x values (m); `None`: 0.
    pub ex_m: Option<Vec<f64>>,
    /// e_y values (m); `None`: the paper's 0, 0.12, 0.24, 0.36.
    pub ey_m: Option<Vec<f64>>,
}

impl ArrayLists {
    /// The grid's N, e_x and e_y lists for a study around `system`.
    ///
    /// A system whose cabinets are listed one by one is studied as it is: its N and its
    /// centre of mass e ([`System::centre_of_mass`], which labels its rows), and a list
    /// given for it is refused (the error names the list: `cabinets`, `ex` or `ey`).
    pub fn resolve(self, system: &System) -> Result<(Vec<usize>, Vec<f64>, Vec<f64>)> {
        let paper = Grid::default();
        if !system.has_cabinet_list() {
            return Ok((
                self.cabinets.unwrap_or(paper.cabinets),
                self.ex_m.unwrap_or(paper.ex_m),
                self.ey_m.unwrap_or(paper.ey_m),
            ));
        }
        for (name, given) in [
            ("cabinets", self.cabinets.is_some()),
            ("ex", self.ex_m.is_some()),
            ("ey", self.ey_m.is_some()),
        ] {
            if given {
                return Err(Error::invalid(
                    name,
                    format!(
                        "the system lists its {} cabinets one by one ([[cabinet]] tables), and \
                         a study keeps that array as given: leave the {name} list out, or \
                         change the cabinets in the system file",
                        system.cabinets
                    ),
                ));
            }
        }
        let [ex, ey] = system.centre_of_mass();
        Ok((vec![system.cabinets], vec![ex], vec![ey]))
    }
}

impl Grid {
    /// Every point for `n_records` records, in the study's fixed order.
    pub fn points(&self, n_records: usize) -> Vec<Point> {
        let mut out = Vec::new();
        for record in 0..n_records {
            for &cabinets in &self.cabinets {
                for &ex_m in &self.ex_m {
                    for &ey_m in &self.ey_m {
                        for &angle_deg in &self.angles_deg {
                            for &scale in &self.scales {
                                out.push(Point {
                                    record,
                                    cabinets,
                                    ex_m,
                                    ey_m,
                                    angle_deg,
                                    scale,
                                });
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// Checks the grid's values.
    pub fn validate(&self) -> Result<()> {
        if self.cabinets.is_empty()
            || self.ey_m.is_empty()
            || self.ex_m.is_empty()
            || self.angles_deg.is_empty()
            || self.scales.is_empty()
        {
            return Err(Error::invalid(
                "grid",
                "every list (cabinets, ex, ey, angles, scales) needs at least one value",
            ));
        }
        if let Some(s) = self.scales.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(Error::invalid(
                "scales",
                format!("scales must be >= 0, got {s}"),
            ));
        }
        if self.cabinets.contains(&0) {
            return Err(Error::invalid("cabinets", "N must be >= 1"));
        }
        Ok(())
    }
}

/// A shard `k/n` (1 ≤ k ≤ n): the points with index ≡ k − 1 (mod n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 1-based.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Shard `k` of `n` (1 ≤ k ≤ n).
    pub fn new(k: usize, n: usize) -> Result<Self> {
        let shard = Self { k, n };
        shard.validate()?;
        Ok(shard)
    }

    /// Checks 1 ≤ k ≤ n (the fields are public, so a shard may be built by hand).
    pub fn validate(&self) -> Result<()> {
        if self.k == 0 || self.n == 0 || self.k > self.n {
            return Err(Error::invalid(
                "shard",
                format!("expected k/n with 1 <= k <= n, got {}/{}", self.k, self.n),
            ));
        }
        Ok(())
    }

    /// Parses "k/n".
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || Error::invalid("shard", format!("expected k/n with 1 <= k <= n, got '{s}'"));
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// Whether point number `i` belongs to this shard.
    pub fn owns(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_grid_has_640_points_and_shards_partition_it() {
        let g = Grid::default();
        let pts = g.points(1);
        assert_eq!(pts.len(), 640);
        let shards: Vec<Shard> = (1..=3).map(|k| Shard { k, n: 3 }).collect();
        let mut seen = vec![0; pts.len()];
        for s in &shards {
            for i in 0..pts.len() {
                if s.owns(i) {
                    seen[i] += 1;
                }
            }
        }
        assert!(seen.iter().all(|c| *c == 1));
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { k: 2, n: 5 });
        assert!(Shard::new(0, 0).is_err() && Shard { k: 3, n: 2 }.validate().is_err());
        assert!(
            Shard::parse("0/5").is_err()
                && Shard::parse("6/5").is_err()
                && Shard::parse("x").is_err()
        );
    }
}

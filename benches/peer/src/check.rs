//! The check that the peer's right-hand side is ris's model: at random states, with balls
//! on the sphere, the cone and the lip, it must agree with ris's generic model
//! ([`ris_core::GenericModel::eval`]) to a relative 1e-12 of the largest component.

use crate::peer::PeerModel;
use anyhow::{Result, bail};
use ris_core::{GenericModel, System};

/// The tolerance: relative to the largest |component| of ris's ẋ.
pub const RHS_TOLERANCE: f64 = 1e-12;

/// The array sizes checked (and benchmarked).
pub const CABINETS: [usize; 4] = [1, 2, 4, 8];

/// A small deterministic generator (SplitMix64), so that the check needs no crate.
#[derive(Clone, Debug)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [−a, a).
    pub fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.unit() - 1.0)
    }
}

/// A random state of an array with `bearings` bearings whose balls sit at radii drawn
/// from the sphere (r < r_1 = 12 mm), the cone and the lip (r > r_o = 90 mm) in turn.
pub fn random_state(rng: &mut SplitMix, bearings: usize) -> Vec<f64> {
    let mut x = vec![
        rng.sym(0.12),
        rng.sym(0.12),
        rng.sym(0.08),
        rng.sym(0.8),
        rng.sym(0.8),
        rng.sym(0.4),
    ];
    for i in 0..bearings {
        let radius = match (i + (8.0 * rng.unit()) as usize) % 3 {
            0 => 0.012 * rng.unit(),
            1 => 0.013 + 0.076 * rng.unit(),
            _ => 0.0905 + 0.02 * rng.unit(),
        };
        let angle = std::f64::consts::TAU * rng.unit();
        x.push(radius * angle.cos());
        x.push(radius * angle.sin());
    }
    x
}

/// The largest |peer − ris| over the components, relative to ris's largest |component|.
pub fn relative_difference(peer: &[f64], ris: &[f64]) -> f64 {
    let scale = ris.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let diff = peer
        .iter()
        .zip(ris)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    diff / scale
}

/// The worst relative difference between the peer's and ris's generic rhs over `samples`
/// random states (and random floor accelerations) of the array with `cabinets` cabinets.
pub fn worst_difference(sys: &System, samples: usize, seed: u64) -> Result<f64> {
    let peer = PeerModel::new(sys)?;
    let ris = GenericModel::new(sys)?;
    let n = peer.n_states();
    let mut rng = SplitMix::new(seed);
    let (mut dx_peer, mut dx_ris) = (vec![0.0; n], vec![0.0; n]);
    let mut worst = 0.0_f64;
    for _ in 0..samples {
        let x = random_state(&mut rng, peer.bearings.len());
        let ag = [rng.sym(8.0), rng.sym(8.0)];
        peer.rhs(&x, ag, &mut dx_peer);
        ris.eval(&x, ag, &mut dx_ris);
        let d = relative_difference(&dx_peer, &dx_ris);
        if !d.is_finite() {
            bail!(
                "N = {}: the rhs differ at x = {x:?} (not finite)",
                sys.cabinets
            );
        }
        worst = worst.max(d);
    }
    Ok(worst)
}

/// Checks every N of `cabinets` with the benchmark's system ([`crate::runs::system`]);
/// returns the worst relative difference, or an error naming the N that fails.
pub fn check_all(cabinets: &[usize], samples: usize) -> Result<f64> {
    let mut worst = 0.0_f64;
    for &n in cabinets {
        let d = worst_difference(&crate::runs::system(n), samples, 2026 + n as u64)?;
        // written so that NaN fails too
        if d.is_nan() || d > RHS_TOLERANCE {
            bail!("N = {n}: the peer rhs differs from ris's generic model by {d:e} (relative)");
        }
        worst = worst.max(d);
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_rhs_matches_ris_generic_model() {
        let worst = check_all(&CABINETS, 20_000).unwrap();
        assert!(worst <= RHS_TOLERANCE, "{worst:e}");
    }

    #[test]
    fn random_states_cover_all_three_regions() {
        let mut rng = SplitMix::new(1);
        let mut seen = [false; 3];
        for _ in 0..50 {
            let x = random_state(&mut rng, 18);
            for b in x[6..].chunks(2) {
                let r = b[0].hypot(b[1]);
                seen[if r < 0.012 {
                    0
                } else if r <= 0.09 {
                    1
                } else {
                    2
                }] = true;
            }
        }
        assert_eq!(seen, [true; 3]);
    }

    #[test]
    fn peer_is_also_checked_with_eccentricity_in_x() {
        let mut sys = crate::runs::system(2);
        sys.ex_m = 0.05;
        assert!(worst_difference(&sys, 2000, 7).unwrap() <= RHS_TOLERANCE);
    }
}

//! The measurement: interleaved timing of both sides in each (N, rtol) cell, the reference
//! runs, and the equal-accuracy comparison.

use crate::peer::PeerModel;
use crate::runs::{
    ATOL, Floor, Outcome, PEAK_INTERVAL, run_peer, run_peer_sampled, run_ris, run_ris_kinks, system,
};
use anyhow::Result;
use ris_core::AnyModel;

/// The tolerances of the work-precision table.
pub const TABLE_RTOLS: [f64; 6] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8];

/// The tolerances the equal-accuracy search scans for the peer, loosest first.
pub const SCAN_RTOLS: [f64; 9] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11];

/// ris's tolerance in the equal-accuracy comparison.
pub const RIS_RTOL: f64 = 1e-4;

/// The reference: ris at these tolerances.
pub const REFERENCE_TOL: (f64, f64) = (1e-11, 1e-13);

/// How long to time each cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// At least this many runs of each side.
    pub min_reps: usize,
    /// And at least this much wall time, both sides together (s)...
    pub min_total_s: f64,
    /// ...unless this many runs of each side are done.
    pub max_reps: usize,
}

impl Budget {
    /// ≥ 7 runs and ≥ 0.5 s per cell (`quick`: 3 runs, 0.05 s).
    pub fn new(quick: bool) -> Self {
        if quick {
            Self {
                min_reps: 3,
                min_total_s: 0.05,
                max_reps: 50,
            }
        } else {
            Self {
                min_reps: 7,
                min_total_s: 0.5,
                max_reps: 2000,
            }
        }
    }
}

/// The two models of one array size.
pub struct Pair {
    /// N.
    pub cabinets: usize,
    /// ris's model (compiled, as `AnyModel`'s automatic choice gives it).
    pub ris: AnyModel,
    /// The peer's.
    pub peer: PeerModel,
}

impl Pair {
    /// Both models of the benchmark's system with N cabinets.
    pub fn new(cabinets: usize) -> Result<Self> {
        let sys = system(cabinets);
        Ok(Self {
            cabinets,
            ris: AnyModel::new(&sys)?,
            peer: PeerModel::new(&sys)?,
        })
    }
}

/// One timed cell: ris at one rtol against the peer at another (the same in the table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// N.
    pub cabinets: usize,
    /// ris's rtol.
    pub ris_rtol: f64,
    /// The peer's rtol.
    pub peer_rtol: f64,
    /// ris's result (of its first run).
    pub ris: Outcome,
    /// The peer's result (of its first run).
    pub peer: Outcome,
    /// Median wall time of ris's runs (ms).
    pub ris_ms: f64,
    /// Median wall time of the peer's runs (ms).
    pub peer_ms: f64,
    /// Runs of each side.
    pub reps: usize,
    /// ris's error against the reference.
    pub ris_error: f64,
    /// The peer's error against the reference.
    pub peer_error: f64,
}

impl Cell {
    /// ris's time over the peer's (below 1: ris is faster).
    pub fn ratio(&self) -> f64 {
        self.ris_ms / self.peer_ms
    }
}

/// The median of `v` (sorted in place).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Times ris at `ris_rtol` and the peer at `peer_rtol`, interleaved (ris, peer, ris, ...).
pub fn time_cell(
    pair: &Pair,
    floor: &Floor,
    reference: &Outcome,
    rtols: (f64, f64),
    budget: Budget,
) -> Result<Cell> {
    let (mut ris_t, mut peer_t) = (Vec::new(), Vec::new());
    let (mut ris_first, mut peer_first) = (None, None);
    let mut total = 0.0;
    while ris_t.len() < budget.max_reps
        && (ris_t.len() < budget.min_reps || total < budget.min_total_s)
    {
        let r = run_ris(&pair.ris, floor, rtols.0, ATOL)?;
        let p = run_peer(&pair.peer, floor, rtols.1, ATOL)?;
        total += r.wall_s + p.wall_s;
        ris_t.push(r.wall_s);
        peer_t.push(p.wall_s);
        ris_first.get_or_insert(r);
        peer_first.get_or_insert(p);
    }
    let (ris, peer) = (
        ris_first.unwrap_or_default(),
        peer_first.unwrap_or_default(),
    );
    Ok(Cell {
        cabinets: pair.cabinets,
        ris_rtol: rtols.0,
        peer_rtol: rtols.1,
        ris_ms: 1e3 * median(&mut ris_t),
        peer_ms: 1e3 * median(&mut peer_t),
        reps: ris_t.len(),
        ris_error: ris.error(reference),
        peer_error: peer.error(reference),
        ris,
        peer,
    })
}

/// The reference run of one array size.
pub fn reference(pair: &Pair, floor: &Floor) -> Result<Outcome> {
    run_ris(&pair.ris, floor, REFERENCE_TOL.0, REFERENCE_TOL.1)
}

/// The equal-accuracy comparison of one array size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EqualAccuracy {
    /// N.
    pub cabinets: usize,
    /// ris's error at [`RIS_RTOL`].
    pub target_error: f64,
    /// The peer's error at each rtol of [`SCAN_RTOLS`].
    pub peer_errors: [f64; 9],
    /// Whether some scanned rtol reaches ris's error ([`loosest_matching`]).
    pub matched: bool,
    /// ris at [`RIS_RTOL`] timed against the peer at the loosest rtol that reaches ris's
    /// error or, if none does, at the rtol where the peer's error is smallest (then the
    /// peer is slower *and* less accurate, and the time factor is a lower bound).
    pub cell: Cell,
}

/// The loosest rtol of [`SCAN_RTOLS`] from which on (it and every tighter one scanned) the
/// peer's error is at most `target`.
pub fn loosest_matching(errors: &[f64; 9], target: f64) -> Option<usize> {
    let mut found = None;
    for k in (0..errors.len()).rev() {
        if errors[k] <= target {
            found = Some(k);
        } else {
            break;
        }
    }
    found
}

/// The index of the smallest error.
fn most_accurate(errors: &[f64; 9]) -> usize {
    (0..errors.len()).fold(0, |b, k| if errors[k] < errors[b] { k } else { b })
}

/// Scans the peer's error over [`SCAN_RTOLS`] (reusing the table's cells where they exist)
/// and times the match against ris at [`RIS_RTOL`].
pub fn equal_accuracy(
    pair: &Pair,
    floor: &Floor,
    reference: &Outcome,
    table: &[Cell],
    budget: Budget,
) -> Result<EqualAccuracy> {
    let in_table = |rtol: f64| table.iter().find(|c| c.peer_rtol == rtol);
    let target_error = match in_table(RIS_RTOL) {
        Some(c) => c.ris_error,
        None => run_ris(&pair.ris, floor, RIS_RTOL, ATOL)?.error(reference),
    };
    let mut peer_errors = [0.0; 9];
    for (e, &rtol) in peer_errors.iter_mut().zip(&SCAN_RTOLS) {
        *e = match in_table(rtol) {
            Some(c) => c.peer_error,
            None => run_peer(&pair.peer, floor, rtol, ATOL)?.error(reference),
        };
    }
    let matching = loosest_matching(&peer_errors, target_error);
    let k = matching.unwrap_or_else(|| most_accurate(&peer_errors));
    let cell = time_cell(pair, floor, reference, (RIS_RTOL, SCAN_RTOLS[k]), budget)?;
    Ok(EqualAccuracy {
        cabinets: pair.cabinets,
        target_error,
        peer_errors,
        matched: matching.is_some(),
        cell,
    })
}

/// Where the peer's error comes from, at rtol 1e-10 and atol 1e-14 (so that the
/// integration error is small): its error with the benchmark's 1 ms peak grid, and with a
/// 10 µs grid (the peak-reading error then all but gone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplingCheck {
    /// N.
    pub cabinets: usize,
    /// The error with peaks on the 1 ms grid.
    pub grid_1ms_error: f64,
    /// The error with peaks on a 10 µs grid.
    pub grid_10us_error: f64,
}

/// The [`SamplingCheck`] of one array size.
pub fn sampling_check(pair: &Pair, floor: &Floor, reference: &Outcome) -> Result<SamplingCheck> {
    let tol = (1e-10, 1e-14);
    let coarse = run_peer_sampled(&pair.peer, floor, tol, PEAK_INTERVAL)?;
    let fine = run_peer_sampled(&pair.peer, floor, tol, 1e-5)?;
    Ok(SamplingCheck {
        cabinets: pair.cabinets,
        grid_1ms_error: coarse.error(reference),
        grid_10us_error: fine.error(reference),
    })
}

/// Where the time goes, at rtol [`RIS_RTOL`]: ris without its kink location, and the
/// peer without its 1 ms peak grid (peaks at the step ends only), each against its full
/// run, timed interleaved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Breakdown {
    /// N.
    pub cabinets: usize,
    /// ris as benchmarked (ms).
    pub ris_ms: f64,
    /// ris with `kinks = false` (ms).
    pub ris_no_kinks_ms: f64,
    /// ris's error with `kinks = false`.
    pub ris_no_kinks_error: f64,
    /// The peer as benchmarked (ms).
    pub peer_ms: f64,
    /// The peer with its peaks read at the step ends only (ms).
    pub peer_no_grid_ms: f64,
}

/// The [`Breakdown`] of one array size.
pub fn breakdown(
    pair: &Pair,
    floor: &Floor,
    reference: &Outcome,
    budget: Budget,
) -> Result<Breakdown> {
    let tol = (RIS_RTOL, ATOL);
    let mut t: [Vec<f64>; 4] = Default::default();
    let mut no_kinks_error = 0.0;
    let mut total = 0.0;
    while t[0].len() < budget.max_reps
        && (t[0].len() < budget.min_reps || total < budget.min_total_s)
    {
        let runs = [
            run_ris_kinks(&pair.ris, floor, tol, true)?,
            run_ris_kinks(&pair.ris, floor, tol, false)?,
            run_peer_sampled(&pair.peer, floor, tol, PEAK_INTERVAL)?,
            run_peer_sampled(&pair.peer, floor, tol, f64::INFINITY)?,
        ];
        no_kinks_error = runs[1].error(reference);
        for (v, r) in t.iter_mut().zip(&runs) {
            v.push(r.wall_s);
            total += r.wall_s;
        }
    }
    let [a, b, c, d] = t.map(|mut v| 1e3 * median(&mut v));
    Ok(Breakdown {
        cabinets: pair.cabinets,
        ris_ms: a,
        ris_no_kinks_ms: b,
        ris_no_kinks_error: no_kinks_error,
        peer_ms: c,
        peer_no_grid_ms: d,
    })
}

/// The cost of one right-hand side (ns per call): ris's model (compiled) and the peer's,
/// over the same 96 random states of [`crate::check::random_state`], timed alternately.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RhsCost {
    /// N.
    pub cabinets: usize,
    /// ris's `Model::rhs` (ns per call).
    pub ris_ns: f64,
    /// The peer's rhs (ns per call).
    pub peer_ns: f64,
}

/// The [`RhsCost`] of one array size: the faster of several 10 ms rounds for each.
pub fn rhs_cost(pair: &Pair, rounds: usize) -> RhsCost {
    use ris_core::Model;
    let mut rng = crate::check::SplitMix::new(96);
    let states: Vec<Vec<f64>> = (0..96)
        .map(|_| crate::check::random_state(&mut rng, pair.peer.bearings.len()))
        .collect();
    let mut dx = vec![0.0; pair.peer.n_states()];
    let mut time = |f: &mut dyn FnMut(&[f64], &mut [f64])| {
        let (start, mut calls) = (std::time::Instant::now(), 0usize);
        while start.elapsed().as_secs_f64() < 0.01 {
            for x in &states {
                f(x, &mut dx);
            }
            calls += states.len();
        }
        std::hint::black_box(&dx);
        1e9 * start.elapsed().as_secs_f64() / calls as f64
    };
    let (mut ris_ns, mut peer_ns) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..rounds {
        ris_ns = ris_ns.min(time(&mut |x, dx| pair.ris.rhs(x, [0.5, 0.0], dx)));
        peer_ns = peer_ns.min(time(&mut |x, dx| pair.peer.rhs(x, [0.5, 0.0], dx)));
    }
    RhsCost {
        cabinets: pair.cabinets,
        ris_ns,
        peer_ns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn loosest_match_needs_every_tighter_rtol_to_match() {
        let e = [1e-5, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9];
        assert_eq!(loosest_matching(&e, 1e-4), Some(3));
        assert_eq!(loosest_matching(&e, 1e-10), None);
        assert_eq!(loosest_matching(&e, 1.0), Some(0));
    }
}

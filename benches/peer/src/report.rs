//! The outputs: the Markdown tables, `work_precision.csv` and the JSON summary line.

use crate::bench::{Breakdown, Cell, EqualAccuracy, RIS_RTOL, RhsCost, SCAN_RTOLS, SamplingCheck};
use serde_json::{Value, json};
use std::fmt::Write;

/// g, for accelerations in outputs.
const G: f64 = ris_core::system::G;

/// The work-precision table in Markdown.
pub fn markdown_table(cells: &[Cell]) -> String {
    let mut s = String::from(
        "| N | rtol | ris ms | peer ms | ris / peer | ris error | peer error | ris rhs | peer rhs |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cells {
        let _ = writeln!(
            s,
            "| {} | {:.0e} | {:.3} | {:.3} | {:.3} | {:.2e} | {:.2e} | {} | {} |",
            c.cabinets,
            c.ris_rtol,
            c.ris_ms,
            c.peer_ms,
            c.ratio(),
            c.ris_error,
            c.peer_error,
            c.ris.rhs,
            c.peer.rhs
        );
    }
    s
}

/// The equal-accuracy table in Markdown.
pub fn markdown_equal(rows: &[EqualAccuracy]) -> String {
    let mut s = format!(
        "| N | ris error at rtol {RIS_RTOL:.0e} | ris ms | peer rtol | peer error | peer ms | peer / ris time |\n\
         |---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let c = &r.cell;
        // no scanned rtol reaches ris's error: the peer's most accurate one, a lower bound
        let (note, bound) = if r.matched {
            ("", "")
        } else {
            (" (most accurate; never reaches ris's error)", "> ")
        };
        let _ = writeln!(
            s,
            "| {} | {:.2e} | {:.3} | {:.0e}{note} | {:.2e} | {:.3} | {bound}{:.2} |",
            r.cabinets,
            r.target_error,
            c.ris_ms,
            c.peer_rtol,
            c.peer_error,
            c.peer_ms,
            c.peer_ms / c.ris_ms
        );
    }
    s
}

/// The sampling check in Markdown.
pub fn markdown_sampling(rows: &[SamplingCheck]) -> String {
    let mut s = String::from(
        "| N | peer error, rtol 1e-10, atol 1e-14, 1 ms peak grid | same, 10 µs peak grid |\n\
         |---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.2e} | {:.2e} |",
            r.cabinets, r.grid_1ms_error, r.grid_10us_error
        );
    }
    s
}

/// The time breakdown in Markdown.
pub fn markdown_breakdown(rows: &[Breakdown]) -> String {
    let mut s = String::from(
        "| N | ris ms | ris ms, kinks off | ris error, kinks off | peer ms | peer ms, no 1 ms peak grid |\n\
         |---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.3} | {:.2e} | {:.3} | {:.3} |",
            r.cabinets,
            r.ris_ms,
            r.ris_no_kinks_ms,
            r.ris_no_kinks_error,
            r.peer_ms,
            r.peer_no_grid_ms
        );
    }
    s
}

/// The rhs costs in Markdown.
pub fn markdown_rhs(rows: &[RhsCost]) -> String {
    let mut s = String::from(
        "| N | ris rhs ns/call (compiled) | peer rhs ns/call | peer / ris |\n|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.0} | {:.2} |",
            r.cabinets,
            r.ris_ns,
            r.peer_ns,
            r.peer_ns / r.ris_ns
        );
    }
    s
}

/// The peer's error at every scanned rtol, one line per N.
pub fn scan_lines(rows: &[EqualAccuracy]) -> String {
    let mut s = String::new();
    for r in rows {
        let errs: Vec<String> = SCAN_RTOLS
            .iter()
            .zip(&r.peer_errors)
            .map(|(t, e)| format!("{t:.0e}: {e:.2e}"))
            .collect();
        let _ = writeln!(
            s,
            "N = {}: peer error by rtol: {}",
            r.cabinets,
            errs.join(", ")
        );
    }
    s
}

/// `work_precision.csv`: one row per cell, every measured quantity with its unit.
pub fn csv(cells: &[Cell]) -> String {
    let mut s = String::from(
        "cabinets,rtol,atol,reps,ris_ms,peer_ms,ris_over_peer,ris_error,peer_error,\
         ris_rhs,peer_rhs,ris_steps,peer_steps,ris_rejected,peer_rejected,ris_kinks,\
         ris_d_max_m,peer_d_max_m,ris_theta_max_rad,peer_theta_max_rad,ris_a_max_g,peer_a_max_g\n",
    );
    for c in cells {
        let _ = writeln!(
            s,
            "{},{:e},{:e},{},{:.6},{:.6},{:.6},{:e},{:e},{},{},{},{},{},{},{},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e}",
            c.cabinets,
            c.ris_rtol,
            crate::runs::ATOL,
            c.reps,
            c.ris_ms,
            c.peer_ms,
            c.ratio(),
            c.ris_error,
            c.peer_error,
            c.ris.rhs,
            c.peer.rhs,
            c.ris.steps,
            c.peer.steps,
            c.ris.rejected,
            c.peer.rejected,
            c.ris.kinks,
            c.ris.d_max,
            c.peer.d_max,
            c.ris.theta_max,
            c.peer.theta_max,
            c.ris.a_max / G,
            c.peer.a_max / G
        );
    }
    s
}

/// What the summary line says about the run besides its results.
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// CPU model.
    pub machine: String,
    /// UTC date and time.
    pub date: String,
    /// Whether `--quick` was given.
    pub quick: bool,
    /// The rhs check's worst relative difference.
    pub rhs_check_worst: f64,
}

/// The one-line JSON summary.
pub fn summary(
    info: &RunInfo,
    cells: &[Cell],
    equal: &[EqualAccuracy],
    sampling: &[SamplingCheck],
    breakdown: &[Breakdown],
    rhs: &[RhsCost],
) -> Value {
    let ratios: Vec<f64> = cells.iter().map(Cell::ratio).collect();
    let worst = ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let best = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let mut sorted = ratios.clone();
    let median = crate::bench::median(&mut sorted);
    let eq: Vec<Value> = equal
        .iter()
        .map(|r| {
            json!({
                "cabinets": r.cabinets,
                "ris_rtol": RIS_RTOL,
                "ris_error": r.target_error,
                "ris_ms_per_run": r.cell.ris_ms,
                "peer_reaches_ris_error": r.matched,
                "peer_rtol": r.cell.peer_rtol,
                "peer_error": r.cell.peer_error,
                "peer_ms_per_run": r.cell.peer_ms,
                "peer_over_ris_time": r.cell.peer_ms / r.cell.ris_ms,
            })
        })
        .collect();
    json!({
        "what": "ris vs diffsol Tsit45 peer, 12 s floor record",
        "machine": info.machine,
        "date_utc": info.date,
        "quick": info.quick,
        "rhs_check_worst_relative": info.rhs_check_worst,
        "cells": cells.len(),
        "worst_ratio_ris_over_peer_time": worst,
        "best_ratio_ris_over_peer_time": best,
        "median_ratio_ris_over_peer_time": median,
        "equal_accuracy": eq,
        "rhs_ns_per_call": rhs.iter().map(|r| json!({
            "cabinets": r.cabinets, "ris_ns": r.ris_ns, "peer_ns": r.peer_ns,
        })).collect::<Vec<_>>(),
        "peer_sampling_check": sampling.iter().map(|r| json!({
            "cabinets": r.cabinets,
            "error_1ms_grid": r.grid_1ms_error,
            "error_10us_grid": r.grid_10us_error,
        })).collect::<Vec<_>>(),
        "time_breakdown_at_rtol_1e-4": breakdown.iter().map(|r| json!({
            "cabinets": r.cabinets,
            "ris_ms_per_run": r.ris_ms,
            "ris_no_kinks_ms_per_run": r.ris_no_kinks_ms,
            "ris_no_kinks_error": r.ris_no_kinks_error,
            "peer_ms_per_run": r.peer_ms,
            "peer_no_peak_grid_ms_per_run": r.peer_no_grid_ms,
        })).collect::<Vec<_>>(),
    })
}

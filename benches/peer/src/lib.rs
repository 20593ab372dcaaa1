//! # ris-peer: ris against a competent hand-written peer
//!
//! A benchmark of ris's simulation (`ris_core::simulate`: the compiled model, dopri5, kinks
//! located, peaks from the dense output) against what a capable Rust user would write from
//! the paper: the RIS model (Eqs. 2, 11, 12) as a generic right-hand side
//! ([`peer::PeerModel`]) integrated by diffsol's Tsit45, stopping at every sample of the
//! floor record. Both run the same 12 s synthetic floor record, at the same tolerances, and
//! are timed interleaved in one process; their peaks are compared with ris at rtol 1e-11.
//!
//! The peer's right-hand side is checked against ris's generic model before anything is
//! timed ([`check::check_all`]). See README.md beside Cargo.toml for the command and a
//! measured table.

pub mod bench;
pub mod check;
pub mod peer;
pub mod report;
pub mod runs;
pub mod sysinfo;

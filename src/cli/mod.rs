//! The subcommands: each parses its flags, calls the libraries and prints.

pub mod args;
pub mod bench;
pub mod bench_calibrate;
pub mod bench_ida;
pub mod bench_solvers;
pub mod calibrate;
pub mod ida;
pub mod output;
pub mod rhs;
pub mod simulate;
pub mod spectrum;
pub mod synth;
pub mod system;

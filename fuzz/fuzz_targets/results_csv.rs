//! cargo-fuzz target `results_csv`: [`targets::results_csv`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::results_csv(data));

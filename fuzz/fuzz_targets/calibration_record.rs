//! cargo-fuzz target `calibration_record`: [`targets::calibration_record`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::calibration_record(data));

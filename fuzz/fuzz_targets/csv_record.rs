//! cargo-fuzz target `csv_record`: [`targets::csv_record`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::csv_record(data));

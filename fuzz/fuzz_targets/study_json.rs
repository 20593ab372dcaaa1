//! cargo-fuzz target `study_json`: [`targets::study_json`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::study_json(data));

//! cargo-fuzz target `scales`: [`targets::scales`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::scales(data));

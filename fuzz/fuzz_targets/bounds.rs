//! cargo-fuzz target `bounds`: [`targets::bounds`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::bounds(data));

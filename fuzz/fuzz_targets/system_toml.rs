//! cargo-fuzz target `system_toml`: [`targets::system_toml`] on each input.
#![no_main]

#[allow(dead_code)]
#[path = "../targets.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::system_toml(data));

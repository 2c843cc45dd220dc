//! Fuzz target `snapshot`: see `vantage_fuzz::snapshot`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::snapshot(data));

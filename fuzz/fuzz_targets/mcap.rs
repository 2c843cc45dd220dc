//! Fuzz target `mcap`: see `vantage_fuzz::mcap`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::mcap(data));

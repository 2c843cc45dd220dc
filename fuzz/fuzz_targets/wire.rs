//! Fuzz target `wire`: see `vantage_fuzz::wire`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::wire(data));

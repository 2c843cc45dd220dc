//! Fuzz target `pgm`: see `vantage_fuzz::pgm`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::pgm(data));

//! Fuzz target `map_yaml`: see `vantage_fuzz::map_yaml`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::map_yaml(data));

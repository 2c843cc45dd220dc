//! Fuzz target `npy`: see `vantage_fuzz::npy`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::npy(data));

//! Fuzz target `npz`: see `vantage_fuzz::npz`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::npz(data));

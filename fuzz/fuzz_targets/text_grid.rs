//! Fuzz target `text_grid`: see `vantage_fuzz::text_grid`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::text_grid(data));

//! Fuzz target `map_image`: see `vantage_fuzz::map_image`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::map_image(data));

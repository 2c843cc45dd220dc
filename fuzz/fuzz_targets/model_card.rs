//! Fuzz target `model_card`: see `vantage_fuzz::model_card`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::model_card(data));

//! Fuzz target `deploy_toml`: see `vantage_fuzz::deploy_toml`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::deploy_toml(data));

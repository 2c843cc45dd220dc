//! Fuzz target `ros2`: see `vantage_fuzz::ros2`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::ros2(data));

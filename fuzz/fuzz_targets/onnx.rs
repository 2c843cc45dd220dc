//! Fuzz target `onnx`: see `vantage_fuzz::onnx`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vantage_fuzz::onnx(data));

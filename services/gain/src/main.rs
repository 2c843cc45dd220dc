//! `vantage-gain`: the gain service as its own process.
//!
//! Reads the deploy file given by `--config FILE` (or `VANTAGE_CONFIG`), layered over the
//! built-in defaults and under `VANTAGE_…` environment overrides; validates its section and the
//! `[bus]` section (exit 2 with the key at fault); opens the bus; runs until SIGINT/SIGTERM. The
//! behaviour lives in `vantage_runtime::gain::GainService`.

use std::process::ExitCode;

use vantage_runtime::gain::GainService;

fn main() -> ExitCode {
    vantage_runtime::cli::service_main("gain", GainService::from_settings)
}

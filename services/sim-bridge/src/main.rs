//! `vantage-sim-bridge`: the sim-bridge service as its own process.
//!
//! Reads the deploy file given by `--config FILE` (or `VANTAGE_CONFIG`), layered over the
//! built-in defaults and under `VANTAGE_…` environment overrides; validates its section and the
//! `[bus]` section (exit 2 with the key at fault; `--check` stops there); opens the bus; runs until
//! SIGINT/SIGTERM. The
//! behaviour lives in this crate's library (`vantage_sim_bridge::SimBridge`, `src/lib.rs`).

use std::process::ExitCode;

use vantage_sim_bridge::SimBridge;

fn main() -> ExitCode {
    vantage_runtime::cli::service_main("sim-bridge", SimBridge::from_settings)
}

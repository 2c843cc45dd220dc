//! `vantage-ros2-bridge`: the ros2-bridge service as its own process.
//!
//! Reads the deploy file given by `--config FILE` (or `VANTAGE_CONFIG`), layered over the
//! built-in defaults and under `VANTAGE_…` environment overrides; validates `[ros2_bridge]`,
//! `[robot]` and `[bus]` (exit 2 with the key at fault; `--check` stops there); opens the Vantage
//! bus and a Zenoh session to the robot's ROS 2 graph; runs until SIGINT/SIGTERM, sending a zero
//! `/cmd_vel` on the way out. The behaviour lives in this crate's library (`src/lib.rs`).

use std::process::ExitCode;

use vantage_ros2_bridge::Ros2Bridge;

fn main() -> ExitCode {
    vantage_runtime::cli::service_main("ros2-bridge", Ros2Bridge::from_settings)
}

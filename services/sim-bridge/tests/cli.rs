//! The `vantage-sim-bridge` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn a_step_longer_than_the_odometry_period_is_refused() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-sim-bridge"));
    check_service_toml(
        exe,
        &format!("{BUS}[sim_bridge]\nworld = \"demo_maze\"\nodom_rate_hz = 100.0\n"),
    )
    .expect("a good section is accepted");
    let e = check_service_toml(
        exe,
        &format!("{BUS}[sim_bridge]\nstep_s = 0.05\nodom_rate_hz = 50.0\n"),
    )
    .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("sim_bridge.step_s"), "{e}");
}

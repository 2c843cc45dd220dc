//! The `vantage-tracker` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn an_unknown_service_to_wait_for_is_refused() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-tracker"));
    check_service_toml(exe, &format!("{BUS}[tracker]\nwait_for = [\"mapper\"]\n"))
        .expect("a good section is accepted");
    let e = check_service_toml(
        exe,
        &format!("{BUS}[tracker]\nwait_for = [\"mapper\", \"planner\"]\n"),
    )
    .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("tracker.wait_for[1]"), "{e}");
}

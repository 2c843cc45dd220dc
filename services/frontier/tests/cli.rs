//! The `vantage-frontier` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn an_empty_frontier_size_is_refused() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-frontier"));
    check_service_toml(exe, &format!("{BUS}[frontier]\nmin_frontier_cells = 5\n"))
        .expect("a good section is accepted");
    let e = check_service_toml(exe, &format!("{BUS}[frontier]\nmin_frontier_cells = 0\n"))
        .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("frontier.min_frontier_cells"), "{e}");
}

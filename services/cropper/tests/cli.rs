//! The `vantage-cropper` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn a_local_map_below_4_cells_is_refused() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-cropper"));
    check_service_toml(exe, &format!("{BUS}[cropper]\nlocal_map_cells = 40\n"))
        .expect("a good section is accepted");
    let e = check_service_toml(exe, &format!("{BUS}[cropper]\nlocal_map_cells = 2\n"))
        .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("cropper.local_map_cells"), "{e}");
}

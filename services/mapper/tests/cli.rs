//! The `vantage-mapper` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn a_map_larger_than_8192_cells_is_refused() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-mapper"));
    check_service_toml(exe, &format!("{BUS}[mapper]\nwidth_m = 30.0\n"))
        .expect("a good section is accepted");
    let e = check_service_toml(exe, &format!("{BUS}[mapper]\nwidth_m = 100000.0\n"))
        .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("mapper.width_m"), "{e}");
}

#[test]
fn a_map_that_would_not_fit_the_codec_is_refused_before_it_is_made() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-mapper"));
    // 8192 × 8192 cells of 0.05 m: each side is allowed, the whole (67 M cells, 64 MiB) is not.
    let e = check_service_toml(
        exe,
        &format!("{BUS}[mapper]\nresolution_m = 0.05\nwidth_m = 409.6\nheight_m = 409.6\n"),
    )
    .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(
        e.message.contains("mapper.width_m") && e.message.contains("MAX_GRID_CELLS"),
        "{e}"
    );
    // The largest square that fits is accepted (5792² cells at 0.05 m = 289.6 m).
    check_service_toml(
        exe,
        &format!("{BUS}[mapper]\nresolution_m = 0.05\nwidth_m = 289.6\nheight_m = 289.6\n"),
    )
    .expect("a map of MAX_GRID_CELLS or fewer is accepted");
}

#[test]
fn a_bad_fusion_rule_or_evidence_value_is_refused_by_name() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-mapper"));
    check_service_toml(exe, &format!("{BUS}[mapper]\nfusion = \"exact\"\n"))
        .expect("the exact rule is accepted");
    check_service_toml(
        exe,
        &format!("{BUS}[mapper]\nno_return_clear_m = 2.0\nzero_is_no_return = true\n"),
    )
    .expect("a clearing distance and the zero convention are accepted");
    for (line, key) in [
        ("fusion = \"bayes\"", "mapper.fusion"),
        ("hit_log_odds = -0.5", "mapper.hit_log_odds"),
        ("miss_log_odds = 0.4", "mapper.miss_log_odds"),
        ("max_log_odds = 0.0", "mapper.max_log_odds"),
        ("no_return_clear_m = -1.0", "mapper.no_return_clear_m"),
    ] {
        let e = check_service_toml(exe, &format!("{BUS}[mapper]\n{line}\n")).expect_err(line);
        assert_eq!(e.exit_code, Some(2), "{line}: {e}");
        assert!(e.message.contains(key), "{line}: {e}");
    }
}

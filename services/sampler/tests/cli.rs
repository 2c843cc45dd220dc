//! The `vantage-sampler` binary checks its own settings section (`--check`), naming the key it
//! refuses.

use std::path::Path;

use vantage_runtime::cli::check_service_toml;

/// An endpoint, so the `[bus]` check passes (nothing is dialled: `--check` opens no bus).
const BUS: &str = "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n";

#[test]
fn a_missing_cvae_model_is_refused_naming_the_key() {
    let exe = Path::new(env!("CARGO_BIN_EXE_vantage-sampler"));
    check_service_toml(exe, &format!("{BUS}[sampler]\nsamples = 50\n"))
        .expect("a good section is accepted");
    let e = check_service_toml(
        exe,
        &format!("{BUS}[sampler]\nkind = \"cvae\"\nmodel_path = \"/nonexistent/cvae.onnx\"\n"),
    )
    .expect_err("refused");
    assert_eq!(e.exit_code, Some(2), "{e}");
    assert!(e.message.contains("sampler.model_path"), "{e}");
}

//! Every service binary as a user starts it: `--check` accepts the built-in defaults once an endpoint
//! is given, refuses them without one (no peer could ever be reached), and refuses a bad `[bus]` or
//! a missing deploy file — exit 2 and a message naming the key or the file. Each service's own
//! section is tested in its crate (`services/<name>/tests/cli.rs`). The binaries are the ones
//! `cargo test --workspace` builds next to `vantage`.

use std::path::{Path, PathBuf};

use vantage_runtime::cli::{check_service_binary, check_service_toml};
use vantage_runtime::ALL_SERVICES;

fn bin(service: &str) -> PathBuf {
    let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
    let exe = vantage
        .parent()
        .expect("bin dir")
        .join(format!("vantage-{service}"));
    assert!(
        exe.is_file(),
        "{} not built: run the tests with `cargo test --workspace`",
        exe.display()
    );
    exe
}

#[test]
fn every_service_accepts_its_defaults_given_an_endpoint() {
    for service in ALL_SERVICES {
        let exe = bin(service);
        check_service_toml(&exe, "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n")
            .unwrap_or_else(|e| panic!("{service} --check refused the defaults: {e}"));
        let e = check_service_binary(&exe, None, &[]).expect_err("no endpoint at all");
        assert_eq!(e.exit_code, Some(2), "{service}: {e}");
        assert!(e.message.contains("bus.zenoh"), "{service}: {e}");
    }
}

#[test]
fn every_service_refuses_a_bad_bus_section_and_a_missing_file() {
    for service in ALL_SERVICES {
        let exe = bin(service);
        let e = check_service_toml(&exe, "[bus]\nrobot_id = \"bad/robot\"\n")
            .expect_err("a robot id with a slash");
        assert_eq!(e.exit_code, Some(2), "{service}: {e}");
        assert!(e.message.contains("bus.robot_id"), "{service}: {e}");
        let missing = Path::new("/nonexistent/deploy.toml");
        let e = check_service_binary(&exe, Some(missing), &[]).expect_err("missing file");
        assert_eq!(e.exit_code, Some(2), "{service}: {e}");
        assert!(
            e.message.contains("/nonexistent/deploy.toml"),
            "{service}: {e}"
        );
    }
}

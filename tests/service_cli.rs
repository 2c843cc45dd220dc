//! Every service binary as a user starts it: `--check` accepts the built-in defaults once an endpoint
//! is given, and a bad `[bus]` or a missing deploy file is refused with exit 2 and a message naming
//! the key (or the file). Each service's own section is tested in its crate
//! (`services/<name>/tests/cli.rs`). The binaries are the ones `cargo test --workspace` builds next
//! to `vantage`.

use std::path::PathBuf;
use std::process::{Command, Output};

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

fn check(service: &str, deploy: Option<&str>) -> Output {
    let dir = std::env::temp_dir().join(format!("vantage-svc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut cmd = Command::new(bin(service));
    cmd.arg("--check").env_remove("VANTAGE_CONFIG");
    if let Some(text) = deploy {
        let path = dir.join(format!("{service}.toml"));
        std::fs::write(&path, text).expect("write");
        cmd.arg("--config").arg(path);
    }
    cmd.output().expect("run the service binary")
}

use vantage_runtime::ALL_SERVICES as SERVICES;

#[test]
fn every_service_accepts_its_defaults_given_an_endpoint() {
    for service in SERVICES {
        let ok = check(
            service,
            Some("[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:7450\"]\n"),
        );
        assert!(
            ok.status.success(),
            "{service} --check refused the defaults: {}",
            String::from_utf8_lossy(&ok.stderr)
        );
        // Without any endpoint no peer could ever be reached: refused, saying so.
        let none = check(service, None);
        assert_eq!(none.status.code(), Some(2), "{service}");
        assert!(String::from_utf8_lossy(&none.stderr).contains("bus.zenoh"));
    }
}

#[test]
fn every_service_refuses_a_bad_bus_section_and_a_missing_file() {
    for service in SERVICES {
        let o = check(service, Some("[bus]\nrobot_id = \"bad/robot\"\n"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{service}: {err}");
        assert!(err.contains("bus.robot_id"), "{service}: {err}");
        let missing = Command::new(bin(service))
            .args(["--check", "--config", "/nonexistent/deploy.toml"])
            .output()
            .expect("run");
        assert_eq!(missing.status.code(), Some(2), "{service}");
        assert!(
            String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/deploy.toml"),
            "{service}: the missing file is not named"
        );
    }
}

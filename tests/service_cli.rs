//! Every service binary as a user starts it: `--check` accepts the built-in defaults, and a bad value
//! in the service's *own* section, a bad `[bus]` or a missing deploy file is refused with exit 2 and
//! a message naming the key (or the file). The binaries are the ones `cargo test --workspace` builds
//! next to `vantage`.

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

/// Per service: a value of its own section that it must refuse, and the key the refusal names.
const OWN_SECTION: [(&str, &str, &str); 7] = [
    (
        "sim-bridge",
        "[sim_bridge]\nodom_rate_hz = 0.0\n",
        "sim_bridge.odom_rate_hz",
    ),
    ("mapper", "[mapper]\nwidth_m = 100000.0\n", "mapper.width_m"),
    (
        "cropper",
        "[cropper]\nlocal_map_cells = 2\n",
        "cropper.local_map_cells",
    ),
    ("sampler", "[sampler]\nsamples = 0\n", "sampler.samples"),
    ("gain", "[gain]\nevaluator = \"oracle\"\n", "gain.evaluator"),
    (
        "frontier",
        "[frontier]\nmin_frontier_cells = 0\n",
        "frontier.min_frontier_cells",
    ),
    (
        "tracker",
        "[tracker]\nwait_for = [\"mapper\", \"planner\"]\n",
        "tracker.wait_for[1]",
    ),
];

#[test]
fn every_service_checks_its_own_section_naming_the_key() {
    for (service, bad, key) in OWN_SECTION {
        let ok = check(service, None);
        assert!(
            ok.status.success(),
            "{service} --check refused the defaults: {}",
            String::from_utf8_lossy(&ok.stderr)
        );
        let o = check(service, Some(bad));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{service}: {err}");
        assert!(
            err.contains(key),
            "{service}: error does not name {key}: {err}"
        );
        assert!(!err.contains("panicked"), "{service} panicked: {err}");
    }
}

#[test]
fn every_service_refuses_a_bad_bus_section_and_a_missing_file() {
    for (service, _, _) in OWN_SECTION {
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

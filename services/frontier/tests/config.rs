//! The binary refuses a bad deploy file with exit code 2 and a message naming the key.

use std::process::Command;

#[test]
fn a_bad_deploy_file_is_refused_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("vantage-frontier-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[bus]\nrobot_id = \"bad/robot\"\n").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_vantage-frontier"))
        .arg("--config")
        .arg(&path)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bus.robot_id"), "{err}");
    let missing = Command::new(env!("CARGO_BIN_EXE_vantage-frontier"))
        .arg("--config")
        .arg(dir.join("missing.toml"))
        .output()
        .expect("run");
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("missing.toml"));
}

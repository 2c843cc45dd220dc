//! The runtime's own binaries as a user starts them: `vantage-up` (behind `vantage up`) refuses a
//! missing deploy file with exit 2 naming it, and both tools explain their usage.

use std::process::Command;

#[test]
fn vantage_up_refuses_a_missing_deploy_file_naming_it() {
    let o = Command::new(env!("CARGO_BIN_EXE_vantage-up"))
        .arg("/nonexistent/deploy.toml")
        .output()
        .expect("run vantage-up");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("/nonexistent/deploy.toml"), "{err}");
    let help = Command::new(env!("CARGO_BIN_EXE_vantage-up"))
        .arg("--help")
        .output()
        .expect("run vantage-up --help");
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).contains("DEPLOY"));
}

#[test]
fn vantage_ctl_without_a_command_explains_itself() {
    let o = Command::new(env!("CARGO_BIN_EXE_vantage-ctl"))
        .output()
        .expect("run vantage-ctl");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("swap-gain") && err.contains("inject"), "{err}");
}

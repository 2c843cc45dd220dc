//! `vantage soak` at a reduced count (CI): every world family and both planners run, no episode
//! panics, collides (audited against the ground truth) or reports an explored fraction above 1.
//! docs/reliability.md has the 1000-episode figures.

use std::process::Command;

#[test]
fn a_short_soak_is_clean_across_worlds_and_planners() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = Command::new(env!("CARGO_BIN_EXE_vantage"))
        .current_dir(root)
        .args(["soak", "--episodes", "30", "--seed", "9", "--json"])
        .args(["--map", "shared/core/worlds/demo_maze.yaml"])
        .output()
        .expect("vantage runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "soak failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_str(&stdout).expect("JSON summary");
    assert_eq!(s["episodes"], 30);
    assert_eq!(s["by_world"], serde_json::json!([10, 10, 10]));
    assert_eq!(s["panics"], 0);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["failures"].as_array().map(Vec::len), Some(0));
    assert!(s["segments"].as_u64().unwrap() > 1000, "{}", s["segments"]);
    // The Default preset completes nearly every run; a regression in the planners shows here.
    assert!(s["complete"].as_u64().unwrap() >= 27, "{}", s["complete"]);
    assert!(s["explored_max"].as_f64().unwrap() <= 1.0);
    assert!(s["explored_min_complete"].as_f64().unwrap() > 0.95);
}

#[test]
fn a_soak_without_a_readable_map_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_vantage"))
        .args(["soak", "--episodes", "1", "--map", "/nonexistent/m.yaml"])
        .output()
        .expect("vantage runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/m.yaml"), "{err}");
}

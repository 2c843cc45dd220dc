//! The tests' independent Python: one virtual environment under the target folder with the pinned
//! packages of `tests/ros2_peer/requirements.txt` (the ROS 2 peer's Zenoh and rosbags, the MCAP
//! reader's `mcap` and `mcap-ros2-support`), made once from PyPI.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python of the peer: `VANTAGE_ROS2_PEER_PYTHON`, else a venv made (once) under the target
/// folder with the pinned requirements.
///
/// Tests run in parallel threads and test binaries may run side by side, so the venv is made under
/// a lock held across both: one maker, and every other caller waits for it and then finds it ready
/// (two makers once raced, one deleting the venv the other was filling).
pub fn peer_python() -> PathBuf {
    if let Ok(p) = std::env::var("VANTAGE_ROS2_PEER_PYTHON") {
        return PathBuf::from(p);
    }
    static MADE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    MADE.get_or_init(|| {
        let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
        std::fs::create_dir_all(tmp).expect("the target's tmp folder");
        let lock = std::fs::File::create(tmp.join("ros2-peer-venv.lock")).expect("venv lock file");
        lock.lock().expect("lock the venv lock file");
        let python = make_peer_venv(&tmp.join("ros2-peer-venv"));
        drop(lock);
        python
    })
    .clone()
}

/// Makes (or finds ready) the venv at `venv` with the pinned requirements; the caller holds the lock.
fn make_peer_venv(venv: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = venv.join("bin/python");
    let ready = venv.join("ready");
    let requirements = root.join("tests/ros2_peer/requirements.txt");
    let wanted = std::fs::read_to_string(&requirements).expect("requirements");
    if std::fs::read_to_string(&ready).ok().as_deref() == Some(wanted.as_str()) {
        return python;
    }
    let run = |cmd: &mut Command, what: &str| {
        let out = cmd
            .output()
            .unwrap_or_else(|e| panic!("{what}: cannot run: {e}"));
        assert!(
            out.status.success(),
            "{what} failed ({}): {}\n{}\nThe ROS 2 test needs python3 with venv and PyPI (or \
             VANTAGE_ROS2_PEER_PYTHON naming a Python with {}).",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
            requirements.display()
        );
    };
    let _ = std::fs::remove_dir_all(venv);
    run(
        Command::new("python3").args(["-m", "venv"]).arg(venv),
        "python3 -m venv",
    );
    run(
        Command::new(&python)
            .args(["-m", "pip", "install", "-q", "-r"])
            .arg(&requirements),
        "pip install the peer's requirements",
    );
    std::fs::write(&ready, wanted).expect("venv marker");
    python
}

/// What `tests/mcap_reader/read_mcap.py` (the independent reader) found in `file`: topics,
/// schemas and decoded fields, as JSON; `linear` reads front to back without the summary.
pub fn read_mcap(file: &Path, linear: bool) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mcap_reader/read_mcap.py");
    let mut cmd = Command::new(peer_python());
    cmd.arg(script).arg(file);
    if linear {
        cmd.arg("--linear");
    }
    let out = cmd.output().expect("run the MCAP reader");
    assert!(
        out.status.success(),
        "read_mcap.py {} failed: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "read_mcap.py printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

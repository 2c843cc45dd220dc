//! The runtime end to end: real service processes started by `vantage up` from deploy files, on a
//! small generated maze (20 m, written as a map_server file) with the sim clock at 20× real time.
//!
//! Every test waits with generous timeouts and asserts outcomes (explored fraction, restarts, exit
//! codes, log lines), never durations. The tests share the machine's two cores, so they run one at a
//! time (a lock), each with its own Zenoh ports and iceoryx2 domain.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::world::MazeParams;
use vantage_core::World;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn bin_dir() -> PathBuf {
    let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
    let dir = vantage.parent().expect("bin dir").to_path_buf();
    for b in [
        "vantage-up",
        "vantage-ctl",
        "vantage-sim-bridge",
        "vantage-mapper",
        "vantage-cropper",
        "vantage-sampler",
        "vantage-gain",
        "vantage-frontier",
        "vantage-tracker",
    ] {
        assert!(
            dir.join(b).is_file(),
            "{b} not built next to {}: run the tests with `cargo test --workspace`",
            vantage.display()
        );
    }
    dir
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vantage-rt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A 20 m maze (the generator's density) saved as a map file; returns the file and a start pose.
fn write_world(dir: &Path, seed: u64) -> (PathBuf, [f64; 3]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d = MazeParams::default();
    let p = MazeParams {
        world_size_m: 20.0,
        n_walls: (16, 32),
        wall_length_m: (12, 18),
        ..d
    };
    let world = World::maze(&p, &mut rng).expect("maze");
    let start = world.sample_start(2.0, &mut rng, 1_000_000).expect("start");
    let yaml = dir.join("world.yaml");
    vantage_core::mapfile::save_map_yaml(&world.truth, &yaml).expect("save world");
    let iso = world.truth.map_pose_from_grid(&start);
    (
        yaml,
        [iso.translation.x, iso.translation.y, iso.rotation.angle()],
    )
}

/// A single-host deploy file for a test: own ports, domain and folder.
fn single_host(dir: &Path, base_port: u16, world: &Path, start: [f64; 3], extra: &str) -> PathBuf {
    let text = format!(
        r#"
[up]
host = "test"
base_port = {base_port}
time_budget_s = 240.0
out = "{out}"

[bus]
robot_id = "tb3"
default_transport = "zenoh"
[bus.topics]
scan = "iceoryx2"
local_map = "iceoryx2"
candidates = "iceoryx2"
next_best_view = "iceoryx2"
[bus.zenoh]
listen = []
connect = []
[bus.iceoryx2]
domain = "vt{base_port}"

[sim_bridge]
world = "{world}"
start = [{x}, {y}, {yaw}]
real_time_factor = 20.0

[mapper]
width_m = 20.0
height_m = 20.0
snapshot_path = "{out}/mapper-snapshot.bin"
{extra}
"#,
        out = dir.join("out").display(),
        world = world.display(),
        x = start[0],
        y = start[1],
        yaw = start[2],
    );
    let path = dir.join("deploy.toml");
    std::fs::write(&path, text).expect("write deploy");
    path
}

/// A running `vantage up` whose output goes to a log file; stopped (SIGTERM) when dropped.
struct Up {
    child: Child,
    log: PathBuf,
}

impl Up {
    fn start(
        deploy: &Path,
        out: &Path,
        log: PathBuf,
        netns: Option<&str>,
        env: &[(&str, String)],
    ) -> Self {
        Self::start_with(deploy, out, log, netns, env, &[])
    }

    /// As [`Up::start`], with more arguments for `vantage up` (e.g. `--resume`).
    fn start_with(
        deploy: &Path,
        out: &Path,
        log: PathBuf,
        netns: Option<&str>,
        env: &[(&str, String)],
        args: &[&str],
    ) -> Self {
        let f = File::create(&log).expect("log");
        let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
        let mut cmd = match netns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns]).arg(&vantage);
                c
            }
            None => Command::new(&vantage),
        };
        cmd.arg("up").arg(deploy).arg("--out").arg(out).args(args);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let child = cmd
            .stdout(Stdio::from(f.try_clone().expect("log")))
            .stderr(Stdio::from(f))
            .spawn()
            .expect("start vantage up");
        Self { child, log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until the log contains `needle` (panics with the log after `timeout`).
    fn wait_log(&mut self, needle: &str, count: usize, timeout: Duration) {
        let t0 = Instant::now();
        while self.log().matches(needle).count() < count {
            if let Ok(Some(s)) = self.child.try_wait() {
                panic!(
                    "vantage up ended ({s}) before logging {needle:?}:\n{}",
                    tail(&self.log())
                );
            }
            assert!(
                t0.elapsed() < timeout,
                "no {needle:?} ×{count} in the log within {timeout:?}:\n{}",
                tail(&self.log())
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Waits for the exit code.
    fn wait(&mut self, timeout: Duration) -> i32 {
        let t0 = Instant::now();
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return s.code().unwrap_or(-1);
            }
            assert!(
                t0.elapsed() < timeout,
                "vantage up did not end within {timeout:?}:\n{}",
                tail(&self.log())
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The pid of the latest instance of `service` (from "started <service> (pid N)").
    fn pid_of(&self, service: &str) -> u32 {
        let needle = format!("[up] started {service} (pid ");
        let log = self.log();
        let line = log
            .lines()
            .rfind(|l| l.starts_with(&needle))
            .expect("service started");
        line[needle.len()..]
            .trim_end_matches(')')
            .parse()
            .expect("pid")
    }

    fn terminate(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(self.child.id().to_string())
                .status();
        }
    }
}

impl Drop for Up {
    fn drop(&mut self) {
        self.terminate();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(15) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.child.kill();
    }
}

fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(60)..].join("\n")
}

fn metrics(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json");
    serde_json::from_str(&text).expect("metrics json")
}

fn explored(m: &serde_json::Value) -> f64 {
    m["summary"]["explored_fraction"]
        .as_f64()
        .expect("fraction")
}

const EXPLORE_TIMEOUT: Duration = Duration::from_secs(300);

/// The run id a metrics.json was written by.
fn run_id(m: &serde_json::Value) -> String {
    m["runtime"]["run_id"]
        .as_str()
        .unwrap_or_default()
        .to_string()
}

#[test]
fn single_host_seven_processes_explore_a_maze_twice_from_one_deploy_file() {
    let _g = serial();
    bin_dir();
    let dir = scratch("single");
    let (world, start) = write_world(&dir, 11);
    let deploy = single_host(&dir, 17450, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    let code = up.wait(EXPLORE_TIMEOUT);
    let log = up.log();
    assert_eq!(code, 0, "{}", tail(&log));
    let m = metrics(&out);
    assert_eq!(m["summary"]["end_reason"], "complete");
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    assert_eq!(m["summary"]["restarts"], 0, "{}", tail(&log));
    // The same deploy file again (same result folder, same snapshot path): a new run, which must
    // not inherit the finished run's map and must explore afresh.
    let mut again = Up::start(&deploy, &out, dir.join("up2.log"), None, &[]);
    let code2 = again.wait(EXPLORE_TIMEOUT);
    let log2 = again.log();
    assert_eq!(code2, 0, "second run:\n{}", tail(&log2));
    let m2 = metrics(&out);
    assert_ne!(
        run_id(&m2),
        run_id(&m),
        "the second run has the first one's id"
    );
    assert!(
        log2.contains("the snapshot belongs to another run"),
        "the second run did not refuse the first run's snapshot:\n{}",
        tail(&log2)
    );
    assert!(
        !log2.contains("restored the map snapshot"),
        "{}",
        tail(&log2)
    );
    assert_eq!(m2["summary"]["end_reason"], "complete");
    assert!(
        explored(&m2) >= 0.95,
        "second run explored {}",
        explored(&m2)
    );
    let (d1, d2) = (
        m["summary"]["distance_m"].as_f64().unwrap_or(0.0),
        m2["summary"]["distance_m"].as_f64().unwrap_or(0.0),
    );
    assert!(
        d2 > 0.5 * d1 && d2 > 5.0,
        "second run drove {d2} m (first {d1} m)"
    );
    let first_fraction = m2["progress"][0][1].as_f64().unwrap_or(1.0);
    assert!(
        first_fraction < 0.5,
        "the second run began with {first_fraction} explored"
    );
    assert!(log.contains("over iceoryx2"), "no topic over iceoryx2");
    assert!(log.contains("over zenoh"), "no topic over zenoh");
    for s in [
        "sim-bridge",
        "mapper",
        "cropper",
        "sampler",
        "gain",
        "frontier",
        "tracker",
    ] {
        assert!(
            log.contains(&format!("[up] started {s} (pid ")),
            "{s} not started"
        );
    }
}

/// The pose (x, y, yaw) in a `vantage-ctl status` line.
fn status_pose(line: &str) -> [f64; 3] {
    let p = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix("pose="))
        .unwrap_or_else(|| panic!("no pose in {line:?}"));
    let v: Vec<f64> = p.split(',').map(|x| x.parse().expect("a number")).collect();
    [v[0], v[1], v[2]]
}

/// The sim time in a `vantage-ctl status` line.
fn status_sim_time(line: &str) -> f64 {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix("sim_time_s="))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no sim time in {line:?}"))
}

#[test]
fn operator_requests_and_gain_swaps_mid_run_are_acknowledged_and_the_robot_returns_home() {
    let _g = serial();
    let bins = bin_dir();
    let dir = scratch("swap");
    let (world, start) = write_world(&dir, 12);
    let deploy = single_host(
        &dir,
        17470,
        &world,
        start,
        "[tracker]\nautostart = false\nreturn_to_start = true\n",
    );
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    let ctl = |args: &[&str]| {
        let o = Command::new(bins.join("vantage-ctl"))
            .arg(args[0])
            .arg(&deploy)
            .args(&args[1..])
            .output()
            .expect("vantage-ctl");
        let text =
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "vantage-ctl {args:?}: {text}");
        text
    };
    // autostart = false: the robot waits where it was put until a start request.
    up.wait_log("waiting for a start request", 1, Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(2));
    let waiting = ctl(&["status"]);
    assert!(waiting.starts_with("waiting"), "{waiting}");
    // No command yet: the sim clock has not started and the robot is where it was put.
    assert_eq!(status_sim_time(&waiting), 0.0, "{waiting}");
    let p = status_pose(&waiting);
    assert!(
        (p[0] - start[0]).hypot(p[1] - start[1]) < 1e-6,
        "moved before the start: {waiting}"
    );
    let started = ctl(&["explore", "start"]);
    assert!(started.starts_with("exploring"), "{started}");
    up.wait_log("the sim clock starts", 1, Duration::from_secs(60));
    // A stop while it drives holds the robot still while the sim clock runs on; resume goes on.
    let t0 = Instant::now();
    loop {
        let p = status_pose(&ctl(&["status"]));
        if (p[0] - start[0]).hypot(p[1] - start[1]) > 0.3 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the robot never drove off"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let stopped = ctl(&["explore", "stop"]);
    assert!(stopped.starts_with("stopped"), "{stopped}");
    std::thread::sleep(Duration::from_millis(500));
    let a = ctl(&["status"]);
    let pa = status_pose(&a);
    assert!(
        (pa[0] - start[0]).hypot(pa[1] - start[1]) > 0.3,
        "the robot had not moved before the stop: {a}"
    );
    std::thread::sleep(Duration::from_secs(3));
    let b = ctl(&["status"]);
    assert!(
        a.starts_with("stopped") && b.starts_with("stopped"),
        "{a} / {b}"
    );
    assert!(status_sim_time(&b) > status_sim_time(&a) + 5.0, "{a} / {b}");
    let pb = status_pose(&b);
    assert!(
        (pa[0] - pb[0]).hypot(pa[1] - pb[1]) < 1e-3 && (pa[2] - pb[2]).abs() < 1e-3,
        "the robot moved while stopped: {a} / {b}"
    );
    // The tracker dies while stopped: the restarted one holds the robot too (it waits for a
    // resume) and keeps the start for return_to_start.
    let tracker = up.pid_of("tracker");
    assert!(Command::new("kill")
        .args(["-9", &tracker.to_string()])
        .status()
        .expect("kill")
        .success());
    up.wait_log(
        "restarting tracker with VANTAGE_TRACKER__AUTOSTART=false",
        1,
        Duration::from_secs(30),
    );
    up.wait_log("[up] started tracker (pid", 2, Duration::from_secs(30));
    up.wait_log("waiting for a start request", 2, Duration::from_secs(60));
    let c = ctl(&["status"]);
    assert!(c.starts_with("waiting"), "{c}");
    let pc = status_pose(&c);
    assert!(
        (pa[0] - pc[0]).hypot(pa[1] - pc[1]) < 1e-3,
        "the robot moved after the tracker's restart: {a} / {c}"
    );
    assert!(up
        .log()
        .contains("restarting tracker with VANTAGE_TRACKER__HOME="));
    let resumed = ctl(&["explore", "resume"]);
    assert!(
        !resumed.starts_with("stopped") && !resumed.starts_with("waiting"),
        "{resumed}"
    );
    let bad = Command::new(bins.join("vantage-ctl"))
        .args(["explore"])
        .arg(&deploy)
        .arg("go")
        .output()
        .expect("vantage-ctl");
    assert_eq!(bad.status.code(), Some(2), "a bad word is a usage error");
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not start, stop or resume"));
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/published/gain_estimator.onnx");
    let swap = |evaluator: String| {
        let o = Command::new(bins.join("vantage-ctl"))
            .arg("swap-gain")
            .arg(&deploy)
            .arg(&evaluator)
            .output()
            .expect("vantage-ctl");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr),
        )
    };
    let (code, text) = swap(format!("gain_mlp:{}", model.display()));
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("Accepted"), "{text}");
    std::thread::sleep(Duration::from_secs(2));
    let (code, text) = swap("gain_cnn:/nonexistent/cnn_gain.onnx".into());
    assert_eq!(code, Some(3), "{text}");
    assert!(
        text.contains("Refused") && text.contains("/nonexistent/cnn_gain.onnx"),
        "{text}"
    );
    let (code, text) = swap("raycast".into());
    assert_eq!(code, Some(0), "{text}");
    let code = up.wait(EXPLORE_TIMEOUT);
    assert_eq!(code, 0, "{}", tail(&up.log()));
    let m = metrics(&out);
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    // return_to_start: the run ends back where it began (within the goal tolerance).
    let s = &m["summary"];
    assert_eq!(s["last_exploration"], "complete", "{s}");
    assert_eq!(s["stops_by_request"], 1, "{s}");
    assert!(s["home_paths"].as_u64().unwrap_or(0) >= 1, "{s}");
    let end: Vec<f64> = s["end_pose"]
        .as_array()
        .expect("an end pose")
        .iter()
        .filter_map(|v| v.as_f64())
        .collect();
    let off = (end[0] - start[0]).hypot(end[1] - start[1]);
    assert!(off < 0.1, "ended {off} m from the start: {s}");
    assert!(
        up.log().contains("back at the start"),
        "{}",
        tail(&up.log())
    );
    assert_eq!(
        m["gain_swaps"].as_array().map(Vec::len),
        Some(3),
        "{}",
        m["gain_swaps"]
    );
    let evaluators = m["plan_evaluators"].to_string();
    assert!(
        evaluators.contains("LearnedMlp"),
        "no plan scored by the learned model: {evaluators}"
    );
    assert_eq!(m["summary"]["restarts"], 1, "the tracker, once");
}

#[test]
fn killed_services_are_restarted_and_the_map_survives() {
    let _g = serial();
    bin_dir();
    let dir = scratch("kill");
    let (world, start) = write_world(&dir, 13);
    let deploy = single_host(&dir, 17490, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    up.wait_log("the sim clock starts", 1, Duration::from_secs(60));
    for service in ["gain", "sampler", "mapper"] {
        std::thread::sleep(Duration::from_secs(2));
        let pid = up.pid_of(service);
        let st = Command::new("kill")
            .arg("-9")
            .arg(pid.to_string())
            .status()
            .expect("kill");
        assert!(st.success());
        up.wait_log(
            &format!("[up] started {service} (pid "),
            2,
            Duration::from_secs(60),
        );
    }
    let code = up.wait(EXPLORE_TIMEOUT);
    let log = up.log();
    assert_eq!(code, 0, "{}", tail(&log));
    let m = metrics(&out);
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    assert_eq!(m["summary"]["restarts"], 3, "{}", m["restarts"]);
    let checks = m["mapper_restart_checks"].as_array().expect("checks");
    assert_eq!(checks.len(), 1, "{}", m["mapper_restart_checks"]);
    assert_eq!(
        checks[0]["lost"], 0,
        "the restarted mapper lost cells: {}",
        checks[0]
    );
    assert!(checks[0]["known_before"].as_u64() > Some(0));
    assert!(log.contains("replayed the scan journal") || log.contains("restored the map snapshot"));
}

#[path = "support/python.rs"]
mod python;

#[test]
fn the_cvae_sampler_service_explores_a_maze_recorded_and_viewed_live() {
    let _g = serial();
    bin_dir();
    let dir = scratch("cvae");
    let (world, start) = write_world(&dir, 19);
    let deploy = single_host(&dir, 17570, &world, start, "");
    let out = dir.join("out");
    let model = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/cvae.onnx");
    let file = dir.join("up.mcap");
    let mut up = Up::start_with(
        &deploy,
        &out,
        dir.join("up.log"),
        None,
        &[
            ("VANTAGE_SAMPLER__KIND", "cvae".into()),
            ("VANTAGE_SAMPLER__MODEL_PATH", model.display().to_string()),
        ],
        &[
            "--record",
            file.to_str().expect("path"),
            "--view=127.0.0.1:0",
        ],
    );
    let code = up.wait(EXPLORE_TIMEOUT);
    let log = up.log();
    assert_eq!(code, 0, "{}", tail(&log));
    assert!(
        log.contains("cvae sampler, N = 10"),
        "the sampler did not load the CVAE:\n{}",
        tail(&log)
    );
    let m = metrics(&out);
    assert_eq!(m["summary"]["end_reason"], "complete");
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    assert_eq!(m["summary"]["restarts"], 0, "{}", tail(&log));
    assert!(log.contains("live view: ws://127.0.0.1:"), "{}", tail(&log));
    assert!(log.contains("recorded "), "{}", tail(&log));

    // The recording, read by the independent reader: what crossed the bus, as ROS 2 messages.
    let r = python::read_mcap(&file, false);
    assert_eq!(r["errors"], 0, "{r}");
    let w = vantage_runtime::world::WorldSpec {
        world: world.display().to_string(),
        seed: 0,
        size_m: 20.0,
        start: Some(start),
    }
    .load()
    .expect("world")
    .0;
    let map = &r["last_map"];
    assert_eq!(map["width"], w.truth.size_x() as u64, "{map}");
    assert_eq!(map["height"], w.truth.size_y() as u64, "{map}");
    assert!((map["resolution"].as_f64().unwrap() - w.truth.resolution_m()).abs() < 1e-6);
    assert_eq!(r["schemas"]["/cmd_vel"], "geometry_msgs/msg/TwistStamped");
    assert!(r["cmd_vel"].as_u64().unwrap() > 10, "{r}");
    assert!(r["scans"]["count"].as_u64().unwrap() > 10, "{r}");
    assert!(r["last_candidates"]["poses"].as_u64().unwrap() >= 1, "{r}");
    for tf in ["map->base_link", "map->base_scan"] {
        assert!(
            r["tf"].as_array().unwrap().iter().any(|t| t == tf),
            "{tf}: {r}"
        );
    }
    let end = m["summary"]["end_pose"]
        .as_array()
        .expect("end pose")
        .clone();
    let odom = &r["last_odom"];
    assert!(
        (odom["x"].as_f64().unwrap() - end[0].as_f64().unwrap()).abs() < 0.05,
        "{odom} vs {end:?}"
    );
    assert!(
        (odom["y"].as_f64().unwrap() - end[1].as_f64().unwrap()).abs() < 0.05,
        "{odom} vs {end:?}"
    );
    assert_eq!(
        r["metrics"]["explored_fraction"],
        m["summary"]["explored_fraction"]
    );
    assert_eq!(r["run"]["source"], "vantage up");
    assert_eq!(r["last_status"]["exploration"], "complete", "{r}");

    // Replay of it: vantage up's explored fraction and time to 90 %, within a map period.
    let replayed = dir.join("replay");
    let o = Command::new(env!("CARGO_BIN_EXE_vantage"))
        .args([
            "replay",
            file.to_str().unwrap(),
            "--out",
            replayed.to_str().unwrap(),
            "--json",
        ])
        .output()
        .expect("replay");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = metrics(&replayed)["summary"].clone();
    assert_eq!(s["explorable_from"], "explorable_cells of /vantage/run");
    let (a, b) = (s["explored_fraction"].as_f64().unwrap(), explored(&m));
    assert!((a - b).abs() < 0.005, "replayed {a} vs the run's {b}");
    let (a, b) = (
        s["time_to_90_s"].as_f64().unwrap(),
        m["summary"]["time_to_90_s"].as_f64().unwrap(),
    );
    assert!(
        (a - b).abs() <= 2.0,
        "time to 90 %: replayed {a} s vs the run's {b} s"
    );
}

/// Whether process `pid` is still running (a zombie waiting for a reaper counts as gone).
fn running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name: `pid (comm) S ...`.
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with(['Z', 'X'])),
        Err(_) => false,
    }
}

#[test]
fn services_stop_when_the_supervisor_is_killed() {
    let _g = serial();
    bin_dir();
    let dir = scratch("orphans");
    let (world, start) = write_world(&dir, 17);
    let deploy = single_host(&dir, 17550, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    up.wait_log("the sim clock starts", 1, Duration::from_secs(60));
    let services = [
        "sim-bridge",
        "mapper",
        "cropper",
        "sampler",
        "gain",
        "frontier",
        "tracker",
    ];
    let pids: Vec<(&str, u32)> = services.iter().map(|s| (*s, up.pid_of(s))).collect();
    assert!(pids.iter().all(|&(_, p)| running(p)), "{pids:?}");
    // Let the robot map something first (≈ 40 simulated s), so the resumed run has a map to restore.
    std::thread::sleep(Duration::from_secs(2));
    // SIGKILL cannot be forwarded: the services must notice on their own.
    up.child.kill().expect("kill -9 vantage up");
    let _ = up.child.wait();
    let t0 = Instant::now();
    while pids.iter().any(|&(_, p)| running(p)) && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let orphans: Vec<_> = pids.iter().filter(|&&(_, p)| running(p)).collect();
    for &&(_, p) in &orphans {
        let _ = Command::new("kill").arg("-9").arg(p.to_string()).status();
    }
    assert!(
        orphans.is_empty(),
        "still running 30 s after the supervisor was killed: {orphans:?}\n{}",
        tail(&up.log())
    );
    // The crashed run resumes with `--resume`: same run id, the map snapshot restored, completes.
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).expect("run.json"))
            .expect("run record");
    let snapshot = std::fs::read(out.join("mapper-snapshot.bin")).expect("the mapper's snapshot");
    let body = vantage_runtime::run::unframe(&snapshot, record["run_id"].as_str().unwrap_or("?"))
        .expect("the snapshot is the killed run's");
    let left = vantage_msgs::decode::<vantage_msgs::OccupancyGrid>(body).expect("snapshot body");
    let known_left = vantage_runtime::convert::known_cells(&left);
    assert!(known_left > 0, "the killed run left an empty map");
    let mut resumed = Up::start_with(
        &deploy,
        &out,
        dir.join("resumed.log"),
        None,
        &[],
        &["--resume"],
    );
    let code = resumed.wait(EXPLORE_TIMEOUT);
    let log = resumed.log();
    assert_eq!(code, 0, "{}", tail(&log));
    assert!(
        log.contains("restored the map snapshot of this run"),
        "the resumed run did not restore its map:\n{}",
        tail(&log)
    );
    let m = metrics(&out);
    assert_eq!(run_id(&m), record["run_id"].as_str().unwrap_or("?"));
    assert_eq!(m["runtime"]["resumed"], 1);
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    // The resumed run's map starts from every cell the killed run left.
    let restored_known: usize = log
        .lines()
        .find(|l| l.contains("restored the map snapshot of this run"))
        .and_then(|l| l.split("known=").nth(1))
        .and_then(|k| k.split_whitespace().next())
        .and_then(|k| k.parse().ok())
        .expect("known= in the restore line");
    assert_eq!(
        restored_known, known_left,
        "the restored map is not the snapshot left behind"
    );
    let explorable = m["summary"]["explorable_cells"].as_f64().unwrap_or(1.0);
    let first_fraction = m["progress"][0][1].as_f64().unwrap_or(0.0);
    assert!(
        first_fraction >= 0.99 * known_left as f64 / explorable,
        "the resumed run began with {first_fraction} explored; the snapshot held {known_left} of {explorable} cells"
    );
}

#[test]
fn a_pipeline_that_stops_answering_ends_the_run_with_the_watchdog_code() {
    let _g = serial();
    bin_dir();
    let dir = scratch("watchdog");
    let (world, start) = write_world(&dir, 23);
    let deploy = single_host(&dir, 17590, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(
        &deploy,
        &out,
        dir.join("up.log"),
        None,
        &[("VANTAGE_UP__WATCHDOG_S", "5".into())],
    );
    up.wait_log("the sim clock starts", 1, Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(1500));
    // The gain service hangs (stopped, not dead: the supervisor sees no crash to restart).
    let gain = up.pid_of("gain");
    let st = Command::new("kill")
        .arg("-STOP")
        .arg(gain.to_string())
        .status()
        .expect("kill -STOP");
    assert!(st.success());
    let stopped_at = Instant::now();
    let code = up.wait(Duration::from_secs(60));
    let ended_after = stopped_at.elapsed();
    let log = up.log();
    assert_eq!(code, 5, "not the watchdog's exit code:\n{}", tail(&log));
    assert!(
        log.contains("gain stopped answering"),
        "the watchdog did not name the gain service:\n{}",
        tail(&log)
    );
    // 5 s without progress, checked every 0.5 s, then the services stop (≤ grace + 1 s each).
    assert!(
        ended_after < Duration::from_secs(20),
        "ended {ended_after:?} after the gain service stopped"
    );
    let m = metrics(&out);
    assert_eq!(m["summary"]["end_reason"], "stalled");
    assert_eq!(m["runtime"]["stall"]["stage"], "gain");
    assert!(!running(gain), "the hung gain service was left behind");
}

#[test]
fn bad_input_is_dropped_and_bad_deploy_files_are_refused() {
    let _g = serial();
    let bins = bin_dir();
    let dir = scratch("bad");
    // Bad deploy files: refused with exit 2 and the key named, nothing started.
    let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
    for (text, key) in [
        (
            "[up]\nservices = [\"mapper\", \"planner\"]\n",
            "up.services[1]",
        ),
        (
            "[bus.topics]\nscan = \"carrier-pigeon\"\n",
            "bus.topics.scan",
        ),
        (
            "[sim_bridge]\nreal_time_factor = -3.0\n",
            "sim_bridge.real_time_factor",
        ),
        (
            "[tracker]\nstuck_threshold = \"five\"\n",
            "tracker.stuck_threshold",
        ),
        ("[bus\nrobot_id = 1\n", "bad.toml"),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).expect("write");
        let o = Command::new(&vantage)
            .arg("up")
            .arg(&path)
            .output()
            .expect("vantage up");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(key),
            "{text}: error does not name {key}: {err}"
        );
        assert!(
            !String::from_utf8_lossy(&o.stdout).contains("started"),
            "{text}: something was started"
        );
    }
    // Malformed bytes on every topic mid-run: dropped, no service dies, exploration completes.
    let (world, start) = write_world(&dir, 14);
    let deploy = single_host(&dir, 17510, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    up.wait_log("the sim clock starts", 1, Duration::from_secs(60));
    let o = Command::new(bins.join("vantage-ctl"))
        .arg("inject")
        .arg(&deploy)
        .arg("3")
        .output()
        .expect("vantage-ctl");
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for t in [
        "odom",
        "map",
        "cmd_vel",
        "plan_request",
        "next_best_view",
        "global_path",
        "gain_swap_request",
        "clock",
    ] {
        assert!(
            report.contains(&format!("vantage/tb3/{t}: ")),
            "{t} not injected: {report}"
        );
    }
    let code = up.wait(EXPLORE_TIMEOUT);
    let log = up.log();
    assert_eq!(code, 0, "{}", tail(&log));
    let m = metrics(&out);
    assert_eq!(
        m["summary"]["restarts"], 0,
        "a service died: {}",
        m["restarts"]
    );
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    assert!(
        log.contains("dropped a message that did not decode"),
        "no decode error logged"
    );
}

/// The lab runner's explored fraction at `t` (held after the end) from a metrics.json progress list.
fn fraction_at(progress: &[serde_json::Value], t: f64) -> f64 {
    let mut f = 0.0;
    for p in progress {
        let (pt, pf) = (p[0].as_f64().unwrap_or(0.0), p[1].as_f64().unwrap_or(0.0));
        if pt > t {
            break;
        }
        f = pf;
    }
    f
}

/// Tolerance of the runtime-vs-lab comparison: at every checked time the runtime's explored fraction
/// lies within the band spanned by three lab seeds, widened by this much (0.15 until the services called the core's rules;
/// the largest distance observed: 0.065, then 0.080 with this layout).
const LAB_TOLERANCE: f64 = 0.13;

#[test]
fn runtime_and_lab_explore_comparably() {
    let _g = serial();
    bin_dir();
    let dir = scratch("lab");
    let (world, start) = write_world(&dir, 16);
    let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
    let mut lab = Vec::new();
    for seed in 0..3 {
        let out = dir.join(format!("lab-{seed}"));
        let o = Command::new(&vantage)
            .args([
                "explore",
                "--planner",
                "uniform",
                "--samples",
                "10",
                "--preset",
                "default",
                "--seed",
                &seed.to_string(),
            ])
            .arg("--world")
            .arg(&world)
            .arg("--start")
            .arg(format!("{},{},{}", start[0], start[1], start[2]))
            .arg("--out")
            .arg(&out)
            .output()
            .expect("vantage explore");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        lab.push(
            metrics(&out)["progress"]
                .as_array()
                .expect("progress")
                .clone(),
        );
    }
    let deploy = single_host(&dir, 17530, &world, start, "");
    let out = dir.join("out");
    let mut up = Up::start(&deploy, &out, dir.join("up.log"), None, &[]);
    assert_eq!(up.wait(EXPLORE_TIMEOUT), 0, "{}", tail(&up.log()));
    let rt = metrics(&out);
    let progress = rt["progress"].as_array().expect("progress").clone();
    let end = progress.last().and_then(|p| p[0].as_f64()).unwrap_or(0.0);
    let mut report = Vec::new();
    let mut worst: f64 = 0.0;
    for k in 1..=20 {
        let t = end * k as f64 / 20.0;
        let r = fraction_at(&progress, t);
        let ls: Vec<f64> = lab.iter().map(|p| fraction_at(p, t)).collect();
        let lo = ls.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = ls.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let off = (lo - r).max(r - hi).max(0.0);
        worst = worst.max(off);
        report.push(format!("t={t:6.1}s runtime {r:.3} lab [{lo:.3}, {hi:.3}]"));
    }
    println!("{}", report.join("\n"));
    assert!(
        worst <= LAB_TOLERANCE,
        "runtime leaves the lab band by {worst:.3} (> {LAB_TOLERANCE}):\n{}",
        report.join("\n")
    );
    assert!(explored(&rt) >= 0.95);
}

// ---------------------------------------------------------------------------------------------
// Security and faults of a real link (issue 9): mutual TLS and access control between the robot
// and laptop namespaces, a lossy, delayed link with a partition mid-run.
// ---------------------------------------------------------------------------------------------

/// The link with faults of the namespace tests (`tests/support/faulty_link.rs`).
#[path = "support/faulty_link.rs"]
mod faulty_link;

#[path = "support/netns.rs"]
mod netns;
use netns::{make_certs, tls_env, Netns};

/// The robot's endpoints for the laptop (deploy/robot.toml: `tls/10.42.0.1:7460 + k`).
const ROBOT_TLS: [&str; 4] = [
    "tls/10.42.0.1:7460",
    "tls/10.42.0.1:7461",
    "tls/10.42.0.1:7462",
    "tls/10.42.0.1:7466",
];

/// Test peers (`tests/support/peer.rs`).
#[path = "support/peer.rs"]
mod peer;
use peer::{as_peer, run_peer, spawn_peer, PeerRole};

const SECURITY_TEST: &str =
    "peers_without_the_right_certificate_or_permission_cannot_move_the_robot";

#[test]
fn peers_without_the_right_certificate_or_permission_cannot_move_the_robot() {
    if as_peer() {
        return;
    }
    let _g = serial();
    bin_dir();
    let dir = scratch("sec");
    let (world, _start) = write_world(&dir, 21);
    let (pair, foreign) = make_certs(&dir);
    let ns = Netns::create();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut env = vec![
        (
            "VANTAGE_BUS__ICEORYX2__DOMAIN",
            format!("vtsec{}", std::process::id()),
        ),
        ("VANTAGE_SIM_BRIDGE__WORLD", world.display().to_string()),
        ("VANTAGE_MAPPER__WIDTH_M", "20".to_string()),
        ("VANTAGE_MAPPER__HEIGHT_M", "20".to_string()),
        (
            "VANTAGE_MAPPER__SNAPSHOT_PATH",
            dir.join("robot-out/snapshot.bin").display().to_string(),
        ),
        // Only the robot runs: its tracker waits for the planners (and never drives) meanwhile.
        ("VANTAGE_TRACKER__WAIT_FOR_TIMEOUT_S", "600".to_string()),
    ];
    env.extend(tls_env(&pair, "robot"));
    let mut robot = Up::start(
        &root.join("deploy/robot.toml"),
        &dir.join("robot-out"),
        dir.join("robot.log"),
        Some(&ns.names[0]),
        &env,
    );
    for s in ["sim-bridge", "mapper", "cropper", "tracker"] {
        robot.wait_log(
            &format!("[up] started {s} (pid "),
            1,
            Duration::from_secs(60),
        );
    }
    robot.wait_log("zenoh peer", 4, Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(1));
    let peer_role = |tls: Option<(&Path, &str)>, connect: Vec<String>, name: &str| PeerRole {
        connect,
        tls: tls.map(|(d, n)| {
            [
                d.join("ca.pem").display().to_string(),
                d.join(format!("{n}.pem")).display().to_string(),
                d.join(format!("{n}.key")).display().to_string(),
            ]
        }),
        seconds: 3.0,
        drive: true,
        probe: false,
        stop_file: None,
        report: dir.join(format!("{name}.json")).display().to_string(),
    };
    let remote: Vec<String> = ROBOT_TLS.iter().map(|s| s.to_string()).collect();
    let laptop_ns = &ns.names[1];
    // A "laptop" certificate from another CA: no TLS session, nothing either way.
    let foreign_r = run_peer(
        laptop_ns,
        SECURITY_TEST,
        &peer_role(Some((&foreign, "laptop")), remote.clone(), "foreign"),
    );
    // A certificate of the right CA whose name the robot does not accept: connected, denied all.
    let intruder = run_peer(
        laptop_ns,
        SECURITY_TEST,
        &peer_role(Some((&pair, "intruder")), remote.clone(), "intruder"),
    );
    // The laptop itself: it may subscribe (it receives odometry) but not put cmd_vel / cmd_pose.
    let laptop = run_peer(
        laptop_ns,
        SECURITY_TEST,
        &peer_role(Some((&pair, "laptop")), remote.clone(), "laptop"),
    );
    // The same puts from the robot itself (loopback): they do move it.
    let local = run_peer(
        &ns.names[0],
        SECURITY_TEST,
        &peer_role(None, vec!["tcp/127.0.0.1:7450".into()], "local"),
    );
    robot.terminate();
    let _ = robot.wait(Duration::from_secs(30));
    let report = format!(
        "foreign {foreign_r}\nintruder {intruder}\nlaptop {laptop}\nlocal {local}\nrobot:\n{}",
        tail(&robot.log())
    );
    println!("{report}");
    assert_eq!(foreign_r["odom"], 0, "{report}");
    assert_eq!(intruder["odom"], 0, "{report}");
    assert!(
        laptop["odom"].as_u64() > Some(20),
        "the laptop's certificate was not accepted: {report}"
    );
    assert_eq!(
        laptop["max_stamp_s"], 0.0,
        "a command from off the robot started the sim clock: {report}"
    );
    assert!(
        laptop["moved_m"].as_f64() == Some(0.0) && laptop["turned_rad"].as_f64() == Some(0.0),
        "the laptop moved the robot: {report}"
    );
    assert!(
        local["moved_m"].as_f64() > Some(0.05) || local["turned_rad"].as_f64() > Some(0.2),
        "the control failed: cmd_vel from the robot itself did not move it: {report}"
    );
    drop(ns);
}

/// How long after the link to the laptop is cut the robot must be commanded to zero and at rest
/// (wall seconds): the tracker's `heartbeat_timeout_s` in deploy/robot.toml (2.0) + 1.5 for the
/// link delay, the tracker's tick and a loaded 2-core CI machine (measured here: 1.87–1.97 s).
const STOP_BOUND_S: f64 = 3.5;

const FAULTS_TEST: &str = "robot_and_laptop_over_mutual_tls_through_a_lossy_link_with_a_partition";

/// The robot/laptop pair through a lossy link with a 10 s partition (see [`partition_scenario`]).
///
/// A defect seen here before (issue 9; docs/reliability.md, "Mutual dialers split by a one-sided
/// lease expiry"): on a loaded machine, in 1 run of 3 to 5, one laptop service stayed unheard
/// on the robot after the heal (one side kept a Zenoh transport on a link that had not expired yet,
/// the other side's redial joined it: zenoh issue 2806), the tracker stayed halted and the watchdog
/// ended the run ("… stopped answering"). Patched in `third_party/zenoh-transport` (a failed link
/// fails its transport; 16 of 16 runs clean under load since). Until more runs show no other path
/// to it, that failure — the watchdog's — is retried, once, after printing it; a second failure,
/// or any other failure, fails the test.
#[test]
fn robot_and_laptop_over_mutual_tls_through_a_lossy_link_with_a_partition() {
    if as_peer() {
        return;
    }
    let _g = serial();
    bin_dir();
    let first = std::panic::catch_unwind(partition_scenario);
    let Err(payload) = first else { return };
    let message = vantage_core::panic_message(payload.as_ref()).unwrap_or_default();
    // Only the documented failure: the run after the heal did not end well (the exit-code
    // assertion, which carries the robot's log), because the tracker stayed halted on a silent
    // service until the watchdog ended the run.
    let known = message.starts_with("assertion `left == right` failed: robot:")
        && message.contains("still halted: no heartbeat")
        && message.contains("watchdog: no progress")
        && message.contains("stopped answering");
    if !known {
        std::panic::resume_unwind(payload);
    }
    // Keep the first attempt's logs beside the second's.
    let dir = std::env::temp_dir().join(format!("vantage-rt-faults-{}", std::process::id()));
    let kept = dir.with_file_name(format!(
        "vantage-rt-faults-{}-attempt-1",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&kept);
    let _ = std::fs::rename(&dir, &kept);
    let tail: String = {
        let rev: Vec<char> = message.chars().rev().take(4000).collect();
        rev.into_iter().rev().collect()
    };
    eprintln!(
        "KNOWN FLAKE (issue 9): a laptop service stayed unheard after the heal; retrying once \
         (first attempt's logs in {}).\n…{tail}",
        kept.display()
    );
    partition_scenario();
}

fn partition_scenario() {
    let t_test = Instant::now();
    let dir = scratch("faults");
    let (world, _start) = write_world(&dir, 15);
    let (pair, _) = make_certs(&dir);
    let ns = Netns::create();
    let link = faulty_link::FaultyLink::between(&ns, 0.05, Duration::from_millis(50), 9);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let id = std::process::id();
    let common = |domain: String, host: &str| {
        let mut v = vec![
            ("VANTAGE_BUS__ICEORYX2__DOMAIN", domain),
            ("VANTAGE_SIM_BRIDGE__WORLD", world.display().to_string()),
            ("VANTAGE_SIM_BRIDGE__REAL_TIME_FACTOR", "20".to_string()),
            ("VANTAGE_MAPPER__WIDTH_M", "20".to_string()),
            ("VANTAGE_MAPPER__HEIGHT_M", "20".to_string()),
            (
                "VANTAGE_MAPPER__SNAPSHOT_PATH",
                dir.join("robot-out/snapshot.bin").display().to_string(),
            ),
            ("VANTAGE_UP__TIME_BUDGET_S", "240".to_string()),
        ];
        v.extend(tls_env(&pair, host));
        v
    };
    let robot_out = dir.join("robot-out");
    let mut laptop = Up::start(
        &root.join("deploy/laptop.toml"),
        &dir.join("laptop-out"),
        dir.join("laptop.log"),
        Some(&ns.names[1]),
        &common(format!("vtlaptop{id}"), "laptop"),
    );
    let mut robot = Up::start(
        &root.join("deploy/robot.toml"),
        &robot_out,
        dir.join("robot.log"),
        Some(&ns.names[0]),
        &common(format!("vtrobot{id}"), "robot"),
    );
    // A probe on the robot (loopback): every velocity command, odometry and map, wall-stamped.
    let probe_file = dir.join("probe.jsonl");
    let stop_file = dir.join("probe.stop");
    let mut probe = spawn_peer(
        &ns.names[0],
        FAULTS_TEST,
        &PeerRole {
            connect: vec![
                "tcp/127.0.0.1:7450".into(),
                "tcp/127.0.0.1:7451".into(),
                "tcp/127.0.0.1:7456".into(),
            ],
            tls: None,
            seconds: 400.0,
            drive: false,
            probe: true,
            stop_file: Some(stop_file.display().to_string()),
            report: probe_file.display().to_string(),
        },
    );
    let wall = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    };
    // The probe's lines (the last `tail_bytes` of them), whole lines only.
    let probe_lines = |tail_bytes: usize| -> Vec<serde_json::Value> {
        let bytes = std::fs::read(&probe_file).unwrap_or_default();
        String::from_utf8_lossy(&bytes[bytes.len().saturating_sub(tail_bytes)..])
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    };
    robot.wait_log("the sim clock starts", 1, Duration::from_secs(120));
    // Cut the link mid-run while the robot drives: 3 s into the run, at a moving command.
    let started = Instant::now();
    let t_cut = loop {
        let now = wall();
        // Driving: a clear velocity command in the last 300 ms (the probe writes in batches) and
        // the robot moving.
        let recent = probe_lines(1 << 16);
        let last = |k: &str| recent.iter().rev().find(|l| l["k"] == k);
        let driving = last("cmd")
            .is_some_and(|l| l["v"].as_f64() > Some(0.05) && l["t"].as_f64() > Some(now - 0.3))
            && last("odom").is_some_and(|l| l["v"].as_f64() > Some(0.05));
        if started.elapsed() > Duration::from_secs(3) && driving {
            break now;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the robot never drove:\n{}",
            tail(&robot.log())
        );
        if let Ok(Some(s)) = robot.child.try_wait() {
            panic!(
                "the run ended ({s}) before the partition:\n{}",
                tail(&robot.log())
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    link.partition(true);
    std::thread::sleep(Duration::from_secs(10));
    link.partition(false);
    let t_heal = wall();
    let code = robot.wait(EXPLORE_TIMEOUT);
    std::fs::write(&stop_file, "").expect("stop the probe");
    let _ = probe.wait();
    laptop.terminate();
    let laptop_code = laptop.wait(Duration::from_secs(30));
    let (rlog, llog) = (robot.log(), laptop.log());
    assert_eq!(code, 0, "robot:\n{}\nlaptop:\n{}", tail(&rlog), tail(&llog));
    assert_eq!(laptop_code, 0, "{}", tail(&llog));
    let m = metrics(&robot_out);
    assert!(explored(&m) >= 0.95, "explored {}", explored(&m));
    // Between the hosts: mutual TLS on the robot's tls/ endpoints, nothing plain.
    assert!(
        rlog.contains("tls/10.42.0.1:7466") && rlog.contains("tls/10.42.0.2:7464"),
        "the robot does not listen for / dial the laptop over TLS:\n{}",
        tail(&rlog)
    );
    assert!(!rlog.contains("tcp/10.42.0.") && !llog.contains("tcp/10.42.0."));
    assert!(
        llog.contains("[gain]") && llog.contains("over iceoryx2"),
        "laptop: no iceoryx2 inside the host"
    );
    // The stop: the velocity commands and the robot after the cut.
    let lines = probe_lines(usize::MAX);
    let during = |k: &str, from: f64, to: f64| -> Vec<(f64, f64)> {
        lines
            .iter()
            .filter(|l| l["k"] == k)
            .filter_map(|l| Some((l["t"].as_f64()?, l["v"].as_f64()?)))
            .filter(|(t, _)| *t > from && *t < to)
            .collect()
    };
    let cmds = during("cmd", t_cut, t_heal);
    let last_moving_cmd = cmds
        .iter()
        .filter(|(_, v)| *v > 0.0)
        .map(|(t, _)| t - t_cut)
        .fold(0.0, f64::max);
    let odoms = during("odom", t_cut, t_heal);
    let rest_from = odoms
        .iter()
        .filter(|(_, v)| *v > 0.02)
        .map(|(t, _)| t - t_cut)
        .fold(0.0, f64::max);
    let zeros: Vec<f64> = cmds
        .iter()
        .filter(|(_, v)| *v == 0.0)
        .map(|(t, _)| t - t_cut)
        .collect();
    // The watchdog's halt: the first of a stream of zero commands, in at least 4 of the 6 slots of
    // 100 ms that follow it (a leg's end is a burst of zeros within a few milliseconds, then
    // silence; a scheduling stall on a loaded machine may leave a slot empty).
    let halt_at = zeros
        .iter()
        .copied()
        .find(|&t| {
            (0..6)
                .filter(|&slot| {
                    zeros.iter().any(|&u| {
                        let d = u - t;
                        d >= 0.1 * slot as f64 && d < 0.1 * (slot + 1) as f64
                    })
                })
                .count()
                >= 4
        })
        .unwrap_or(f64::INFINITY);
    let halt_zeros = zeros.len();
    let resumed = during("cmd", t_heal, f64::INFINITY)
        .iter()
        .any(|(_, v)| *v > 0.0);
    let maps: Vec<&serde_json::Value> = lines.iter().filter(|l| l["k"] == "map").collect();
    let lost = maps
        .iter()
        .map(|l| l["lost"].as_u64().unwrap_or(u64::MAX))
        .max()
        .unwrap_or(u64::MAX);
    let faults = &link.faults;
    let (passed, dropped) = (
        faults.passed.load(std::sync::atomic::Ordering::Relaxed),
        faults.dropped.load(std::sync::atomic::Ordering::Relaxed),
    );
    let summary = format!(
        "link: {passed} packets passed, {dropped} dropped; after the cut: last moving command {last_moving_cmd:.2} s, \
         at rest from {rest_from:.2} s, halted (watchdog) at {halt_at:.2} s, {halt_zeros} zero commands from the halt, {} odometries during the partition; \
         resumed {resumed}; {} maps, lost {lost}; test {:.1} s, run {:.1} s",
        odoms.len(),
        maps.len(),
        t_test.elapsed().as_secs_f64(),
        m["summary"]["wall_s"].as_f64().unwrap_or(-1.0),
    );
    println!("{summary}");
    assert!(
        dropped > 100 && passed > 1000,
        "the link lost nothing: {summary}"
    );
    assert!(
        odoms.len() > 50,
        "no odometry seen during the partition: {summary}"
    );
    assert!(
        last_moving_cmd <= STOP_BOUND_S && rest_from <= STOP_BOUND_S && halt_at <= STOP_BOUND_S,
        "the robot did not stop within {STOP_BOUND_S} s of losing the laptop: {summary}\n{}",
        tail(&rlog)
    );
    assert!(
        rlog.contains("no heartbeat: stopping the robot")
            && rlog.contains("every service is heard again"),
        "the tracker's watchdog did not halt and resume: {summary}\n{}",
        tail(&rlog)
    );
    assert!(
        halt_zeros > 10,
        "the halted tracker does not command zero velocity: {summary}"
    );
    assert!(
        resumed,
        "the robot did not drive again after the partition: {summary}"
    );
    assert!(
        maps.len() > 10 && lost == 0,
        "the map lost known cells: {summary}"
    );
    drop(link);
    drop(ns);
}

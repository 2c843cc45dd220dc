//! A ROS 2 robot end to end, without ROS: an independent TurtleBot3 Burger written in Python with
//! Zenoh's own binding and rosbags' CDR (`tests/ros2_peer/turtlebot_sim.py`: nothing of Vantage's)
//! is the rmw_zenoh router and the robot; `vantage up deploy/turtlebot-single.toml` runs the
//! ros2-bridge and the pipeline against it. The peer judges the run: coverage of its ground truth
//! from the `/vantage/map` it decoded, its body never against a wall, every `/vantage/*` sample
//! decoded, the bridge in its ROS graph, the map's transient-local history answered, a zero
//! `/cmd_vel` at the end.
//!
//! The peer's Python packages (`tests/ros2_peer/requirements.txt`) go into a virtual environment
//! under cargo's target folder the first time (from PyPI); `VANTAGE_ROS2_PEER_PYTHON` names
//! another interpreter that has them.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use vantage_runtime::world::WorldSpec;

#[path = "support/netns.rs"]
mod netns;
#[path = "support/python.rs"]
mod python;
use netns::{make_certs, tls_env, Netns};
use python::peer_python;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vantage-ros2-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn tail(path: &Path) -> String {
    let s = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(60)..].join("\n")
}

/// A child process killed (SIGTERM, then SIGKILL) when dropped.
struct Proc {
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn start(cmd: &mut Command, log: PathBuf) -> Self {
        let f = File::create(&log).expect("log");
        let child = cmd
            .stdout(Stdio::from(f.try_clone().expect("log")))
            .stderr(Stdio::from(f))
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        Self { child, log }
    }

    fn wait(&mut self, timeout: Duration) -> Option<i32> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s.code().unwrap_or(-1));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        None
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

impl Drop for Proc {
    fn drop(&mut self) {
        self.terminate();
        if self.wait(Duration::from_secs(15)).is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The two explorations share the machine's cores: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// What a run left: the peer's statistics, `vantage up`'s metrics, and both logs' tails.
struct Run {
    st: serde_json::Value,
    metrics: serde_json::Value,
    logs: String,
    /// The whole of `vantage up`'s log (the robot's, in a split).
    up_log: String,
    /// The whole of the laptop's `vantage up` log (empty on one host).
    laptop_log: String,
}

/// `cmd` run inside network namespace `ns`, or as it is.
fn in_netns(ns: Option<&str>, program: &Path) -> Command {
    match ns {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", ns]).arg(program);
            c
        }
        None => Command::new(program),
    }
}

/// The 12 m maze of the in-memory Burger test explored through `deploy` by the Python TurtleBot
/// (`--slam`: it also plays slam_toolbox, from a start yaw of 0; `peer_args` go to the peer).
/// With `laptop`, the robot/laptop split: the peer and `deploy` in a robot namespace, `laptop` in
/// a laptop namespace, mutual TLS between them (certificates from `vantage certs`).
fn explore(
    name: &str,
    deploy: &str,
    slam: bool,
    env: &[(&str, &str)],
    peer_args: &[&str],
    laptop: Option<&str>,
) -> Run {
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let python = peer_python();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = scratch(name);
    // The in-memory Burger test's maze (tests/services.rs), as a map_server file for the peer.
    let (world, start) = WorldSpec::new("maze".into(), 5, 12.0, &[])
        .expect("spec")
        .load()
        .expect("world");
    let yaml = dir.join("world.yaml");
    vantage_core::mapfile::save_map_yaml(&world.truth, &yaml).expect("save world");
    let s = world.truth.map_pose_from_grid(&start);
    let yaw = if slam { 0.0 } else { s.rotation.angle() };
    // Vantage's own ports below the ephemeral range that free_port draws from.
    let (ros_port, base_port) = (
        free_port(),
        20_000 + (std::process::id() % 10_000) as u16 + if slam { 10 } else { 0 },
    );
    let stats = dir.join("peer.json");
    let split = laptop.map(|_| (Netns::create(), make_certs(&dir).0));
    let (robot_ns, laptop_ns) = match &split {
        Some((ns, _)) => (Some(ns.names[0].as_str()), Some(ns.names[1].as_str())),
        None => (None, None),
    };
    let mut peer_cmd = in_netns(robot_ns, &python);
    peer_cmd
        .arg(root.join("tests/ros2_peer/turtlebot_sim.py"))
        .arg("--map")
        .arg(&yaml)
        .arg("--start")
        .args([s.translation.x, s.translation.y, yaw].map(|v| v.to_string()))
        .args([
            "--listen",
            &format!("tcp/127.0.0.1:{ros_port}"),
            "--rtf",
            "8",
            "--max-wall-s",
            "400",
        ])
        .arg("--stats")
        .arg(&stats);
    if slam {
        peer_cmd.arg("--slam");
    }
    peer_cmd.args(peer_args);
    let mut peer = Proc::start(&mut peer_cmd, dir.join("peer.log"));
    let out = dir.join("out");
    let vantage = Path::new(env!("CARGO_BIN_EXE_vantage"));
    // The laptop first (its services wait for the robot's; either side may start first).
    let mut laptop_up = match (laptop, &split) {
        (Some(laptop_deploy), Some((_, certs))) => {
            let mut c = in_netns(laptop_ns, vantage);
            c.arg("up")
                .arg(root.join(laptop_deploy))
                .arg("--out")
                .arg(dir.join("laptop-out"))
                .env("VANTAGE_BUS__ICEORYX2__DOMAIN", format!("vrl{base_port}"))
                .envs(tls_env(certs, "laptop"));
            Some(Proc::start(&mut c, dir.join("laptop.log")))
        }
        _ => None,
    };
    let mut up_cmd = in_netns(robot_ns, vantage);
    up_cmd
        .arg("up")
        .arg(root.join(deploy))
        .arg("--out")
        .arg(&out)
        .env(
            "VANTAGE_ROS2_BRIDGE__CONNECT",
            format!("tcp/127.0.0.1:{ros_port}"),
        )
        .env("VANTAGE_UP__TIME_BUDGET_S", "360")
        .env("VANTAGE_BUS__ICEORYX2__DOMAIN", format!("vros{base_port}"))
        .env(
            "VANTAGE_MAPPER__SNAPSHOT_PATH",
            dir.join("snapshot.bin").display().to_string(),
        );
    match &split {
        // The split's ports are the deploy files' (each host has its own loopback).
        Some((_, certs)) => {
            up_cmd.envs(tls_env(certs, "robot"));
        }
        None => {
            up_cmd.env("VANTAGE_UP__BASE_PORT", base_port.to_string());
        }
    }
    for (k, v) in env {
        up_cmd.env(k, v);
    }
    let mut up = Proc::start(&mut up_cmd, dir.join("up.log"));
    let code = up.wait(Duration::from_secs(420));
    peer.terminate();
    let peer_code = peer.wait(Duration::from_secs(30));
    let laptop_code = laptop_up.as_mut().map(|l| {
        l.terminate();
        l.wait(Duration::from_secs(30))
    });
    let mut logs = format!(
        "--- up.log\n{}\n--- peer.log\n{}",
        tail(&up.log),
        tail(&peer.log)
    );
    if let Some(l) = &laptop_up {
        logs.push_str(&format!("\n--- laptop.log\n{}", tail(&l.log)));
    }
    assert_eq!(code, Some(0), "vantage up did not complete:\n{logs}");
    assert_eq!(peer_code, Some(0), "the peer failed:\n{logs}");
    if let Some(c) = laptop_code {
        assert_eq!(c, Some(0), "the laptop's vantage up failed:\n{logs}");
    }
    let st: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).expect("peer stats"))
            .expect("stats json");
    eprintln!("peer: {st:#}");
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("metrics"))
            .expect("json");
    let up_log = std::fs::read_to_string(&up.log).unwrap_or_default();
    let laptop_log = laptop_up
        .as_ref()
        .map(|l| std::fs::read_to_string(&l.log).unwrap_or_default())
        .unwrap_or_default();
    Run {
        st,
        metrics,
        logs,
        up_log,
        laptop_log,
    }
}

/// Every `/vantage/*` view.
const ALL_VIEWS: [&str; 5] = [
    "map",
    "candidates",
    "next_best_view",
    "global_path",
    "status",
];

/// What every run through the bridge must show, judged by the peer (`views`: the `/vantage/*`
/// topics it must have decoded).
fn judge(run: &Run, view_map_frame_graph: &str, views: &[&str]) {
    let (st, logs) = (&run.st, &run.logs);
    let f = |k: &str| st[k].as_f64().unwrap_or(f64::NAN);
    let burger = vantage_core::motion::RobotProfile::turtlebot3_burger();
    assert!(
        f("explored_fraction") >= 0.95,
        "explored {:.3} of the peer's ground truth\n{logs}",
        f("explored_fraction")
    );
    assert_eq!(
        f("blocked_steps"),
        0.0,
        "the body was driven against a wall\n{logs}"
    );
    assert!(
        f("min_clearance_m") > burger.radius_m,
        "closest wall {} m\n{logs}",
        f("min_clearance_m")
    );
    assert!(f("cmd_vel_received") > 100.0, "{st}");
    assert_eq!(
        (f("cmd_vel_bad"), f("cmd_vel_without_attachment")),
        (0.0, 0.0),
        "{st}"
    );
    assert!(
        f("max_cmd_v") <= burger.max_speed_mps + 1e-9
            && f("max_cmd_w") <= burger.max_yaw_rate_radps + 1e-9,
        "{st}"
    );
    assert!(
        f("zeros_after_complete") >= 1.0,
        "no zero /cmd_vel after completion: {st}"
    );
    assert_eq!(
        st["last_cmd"],
        serde_json::json!([0.0, 0.0]),
        "the last command was not a stop: {st}"
    );
    // The status reaches the peer within a tick of the empty global path; the tracker has stopped
    // by then, at most one command in flight may still move.
    assert!(
        f("moving_after_complete_s") < 1.0,
        "moving commands after completion: {st}"
    );
    for view in views {
        assert!(
            st["views"][view].as_u64().unwrap_or(0) > 0,
            "no /vantage/{view} decoded: {st}"
        );
    }
    assert_eq!(
        st["view_errors"],
        serde_json::json!({}),
        "undecodable /vantage/* samples: {st}"
    );
    assert!(st["status_complete"].as_bool().unwrap_or(false), "{st}");
    assert!(
        f("map_history_replies") >= 1.0,
        "/vantage/map's transient-local history not answered: {st}"
    );
    let graph: Vec<&str> = st["graph"]
        .as_array()
        .expect("graph")
        .iter()
        .filter_map(|k| k.as_str())
        .collect();
    for needle in [
        "/NN/%/%/vantage_bridge",
        "/MS/%/%/vantage_bridge/%scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_64c19139",
        "/MS/%/%/vantage_bridge/%odom/nav_msgs::msg::dds_::Odometry_/",
        "/MP/%/%/vantage_bridge/%cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/",
        view_map_frame_graph,
    ] {
        assert!(
            graph.iter().any(|k| k.contains(needle)),
            "the ROS graph lacks {needle}: {graph:#?}"
        );
    }
    let m = &run.metrics;
    assert_eq!(m["summary"]["end_reason"], "complete");
    assert!(
        m["summary"]["explored_fraction"].is_null(),
        "a real robot has no ground truth: {m}"
    );
    assert!(
        m["summary"]["known_area_m2"].as_f64().unwrap_or(0.0) > 20.0,
        "{m}"
    );
}

/// The peer's operator stops the robot on `/vantage/control` at 60 s (sim) for 24 s and resumes;
/// with `return_to_start` the exploration ends back at the start.
#[test]
fn a_ros2_turtlebot_over_rmw_zenoh_explores_a_maze_with_the_pipeline_stopped_once_and_returns_home()
{
    let run = explore(
        "single",
        "deploy/turtlebot-single.toml",
        false,
        &[("VANTAGE_TRACKER__RETURN_TO_START", "true")],
        &["--pause-at-s", "60", "--pause-for-s", "24"],
        None,
    );
    judge(
        &run,
        "/MP/%/%/vantage_bridge/%vantage%map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_8d348150",
        &ALL_VIEWS,
    );
    let (st, logs) = (&run.st, &run.logs);
    let f = |k: &str| st[k].as_f64().unwrap_or(f64::NAN);
    assert!(
        f("pause_moved_m") < 0.01 && f("pause_turned_rad") < 0.01,
        "the robot moved while stopped: {st}\n{logs}"
    );
    assert_eq!(
        f("pause_moving_cmds"),
        0.0,
        "moving commands while stopped: {st}"
    );
    let words = st["status_words"].to_string();
    for w in ["exploring", "stopped", "returning", "complete"] {
        assert!(words.contains(w), "/vantage/status never said {w}: {words}");
    }
    assert!(
        f("end_offset_m") < 0.1,
        "the run ended {} m from the start: {st}\n{logs}",
        f("end_offset_m")
    );
    assert!(
        run.up_log
            .contains("control word not start, stop or resume"),
        "the bad control word was not reported:\n{logs}"
    );
    assert_eq!(
        run.metrics["summary"]["stops_by_request"], 1,
        "{}",
        run.metrics
    );
    // The bridge hop of issue 8 (a /scan sample in → the fused map back), stated in its log.
    let hop = run
        .up_log
        .lines()
        .find(|l| l.contains("scan → map hop"))
        .unwrap_or_else(|| panic!("no scan → map hop in the bridge's log:\n{logs}"));
    eprintln!("{hop}");
    let scans: u64 = hop
        .split("scans=")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(scans > 100, "only {scans} scans measured: {hop}");
}

/// SLAM mode: the peer's odometry drifts and its own SLAM (`/map`, `/tf` map → odom) corrects it;
/// Vantage plans on those, with no mapper, and must explore as well.
#[test]
fn with_slam_vantage_plans_on_the_slam_map_and_pose_and_explores_despite_odometry_drift() {
    let run = explore(
        "slam",
        "deploy/turtlebot-slam.toml",
        true,
        &[("VANTAGE_MAPPER__RESOLUTION_M", "0.2")],
        &[],
        None,
    );
    judge(
        &run,
        "/MS/%/%/vantage_bridge/%map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_8d348150",
        &ALL_VIEWS,
    );
    let drift = run.st["odom_drift_m"].as_f64().unwrap_or(0.0);
    assert!(
        drift > 0.3,
        "the odometry should drift for this test to mean anything: {drift} m"
    );
}

/// The TurtleBot split of the design: the peer (the robot's ROS 2 side) and
/// `deploy/turtlebot.toml` (bridge, mapper, cropper, tracker) in a robot network namespace,
/// `deploy/turtlebot-laptop.toml` (sampler, gain, frontier) in a laptop namespace, mutual TLS
/// between the two over a veth pair. Needs root (network namespaces), as the runtime's split tests.
#[test]
fn a_ros2_turtlebot_split_between_robot_and_laptop_namespaces_explores_over_mutual_tls() {
    let run = explore(
        "split",
        "deploy/turtlebot.toml",
        false,
        &[],
        &[],
        Some("deploy/turtlebot-laptop.toml"),
    );
    judge(
        &run,
        "/MP/%/%/vantage_bridge/%vantage%map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_8d348150",
        // Not candidates: in the split they go sampler → gain over iceoryx2 on the laptop
        // (deploy/turtlebot-laptop.toml) and never reach the robot's bridge.
        &["map", "next_best_view", "global_path", "status"],
    );
    let (rlog, llog) = (&run.up_log, &run.laptop_log);
    // The planners ran on the laptop and answered over TLS; nothing plain crossed the link.
    for s in ["[sampler]", "[gain]", "[frontier]"] {
        assert!(
            llog.contains(s),
            "{s} did not run on the laptop:\n{}",
            run.logs
        );
        assert!(!rlog.contains(&format!("{s} ")), "{s} ran on the robot");
    }
    assert!(
        rlog.contains("tls/10.42.0.1:7467") && rlog.contains("tls/10.42.0.2:7464"),
        "the robot does not listen for / dial the laptop over TLS:\n{}",
        run.logs
    );
    assert!(!rlog.contains("tcp/10.42.0.") && !llog.contains("tcp/10.42.0."));
    let local_steps = run.metrics["summary"]["local_steps"].as_u64().unwrap_or(0);
    assert!(local_steps > 3, "{}", run.metrics);
}

//! Test peers of the namespace tests: this test binary run again inside a network namespace
//! (`ip netns exec NS <test binary> <test> --exact`) with its role in [`PEER_ENV`]; the test it
//! runs sees the variable and plays the peer ([`as_peer`]) instead of itself. A peer is one Zenoh
//! session of its own, made with `vantage_bus` from the given endpoints and TLS files: it can
//! drive (put `cmd_vel` / `cmd_pose`), report what odometry it received, or probe (log every
//! odometry, velocity command and map, wall-stamped).

use std::fs::File;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Environment of a test peer: its role as JSON. A test that finds it set runs the peer (inside a
/// namespace, see [`run_peer`]) instead of itself.
pub const PEER_ENV: &str = "VANTAGE_TEST_PEER";

/// What a test peer does: a Zenoh session of its own (optionally with TLS files), for `seconds`
/// (or until `stop_file` exists), writing what it saw to `report`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PeerRole {
    pub connect: Vec<String>,
    /// CA, certificate, key.
    pub tls: Option<[String; 3]>,
    pub seconds: f64,
    /// Put `cmd_vel` (forward, turning) and `cmd_pose` (turned in place) at 20 Hz.
    pub drive: bool,
    /// Append every odometry, velocity command and map as a JSON line to `report`.
    pub probe: bool,
    pub stop_file: Option<String>,
    pub report: String,
}

/// Runs this test binary's test `test` again inside namespace `ns` as the peer `role` (its
/// output goes to `<report>.log`).
pub fn spawn_peer(ns: &str, test: &str, role: &PeerRole) -> Child {
    let log = File::create(format!("{}.log", role.report)).expect("peer log");
    Command::new("ip")
        .args(["netns", "exec", ns])
        .arg(std::env::current_exe().expect("test binary"))
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env(PEER_ENV, serde_json::to_string(role).expect("role"))
        .stdout(Stdio::from(log.try_clone().expect("peer log")))
        .stderr(Stdio::from(log))
        .spawn()
        .expect("start the test peer")
}

/// [`spawn_peer`], waits for it, and returns its report.
pub fn run_peer(ns: &str, test: &str, role: &PeerRole) -> serde_json::Value {
    let status = spawn_peer(ns, test, role).wait().expect("test peer");
    assert!(
        status.success(),
        "test peer {role:?} failed: {}",
        std::fs::read_to_string(format!("{}.log", role.report)).unwrap_or_default()
    );
    let text = std::fs::read_to_string(&role.report).expect("peer report");
    serde_json::from_str(&text).expect("peer report json")
}

/// In a test peer process: runs the role and returns true (the test then ends); else false.
pub fn as_peer() -> bool {
    let Ok(role) = std::env::var(PEER_ENV) else {
        return false;
    };
    let role: PeerRole = serde_json::from_str(&role).expect("peer role");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(peer(role));
    true
}

async fn peer(role: PeerRole) {
    use std::io::Write;
    use vantage_msgs::{frames, topics, Header, PoseStamped, Stamp, Twist};
    let list = |v: &[String]| {
        v.iter()
            .map(|e| format!("{e:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut toml = format!(
        "[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\nlisten = []\nconnect = [{}]\n",
        list(&role.connect)
    );
    if let Some([ca, cert, key]) = &role.tls {
        toml += &format!(
            "[bus.zenoh.tls]\nroot_ca_certificate = {ca:?}\nconnect_certificate = {cert:?}\nconnect_private_key = {key:?}\nenable_mtls = true\n"
        );
    }
    let cfg = vantage_bus::Settings::builder()
        .toml(&toml)
        .without_env()
        .build()
        .and_then(|s| s.bus())
        .expect("peer bus config");
    let bus = vantage_bus::Bus::open(cfg, "test-peer")
        .await
        .expect("peer session");
    let mut odoms = bus.subscriber(topics::ODOM).await.expect("odom");
    let mut cmds = bus.subscriber(topics::CMD_VEL).await.expect("cmd_vel");
    let mut maps = vantage_runtime::map_stream::MapStream::subscribe(&bus)
        .await
        .expect("map");
    let vel = bus.publisher(topics::CMD_VEL).await.expect("cmd_vel pub");
    let pose = bus.publisher(topics::CMD_POSE).await.expect("cmd_pose pub");
    let wall = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    };
    let mut lines = Vec::<String>::new();
    let mut log = role
        .probe
        .then(|| std::io::BufWriter::new(File::create(&role.report).expect("probe file")));
    let (mut n_odom, mut first, mut moved_m, mut turned_rad, mut max_stamp_s) =
        (0u64, None, 0.0f64, 0.0f64, 0.0f64);
    let mut ever_known: Vec<bool> = Vec::new();
    let mut seq = 0u64;
    let t0 = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    while t0.elapsed().as_secs_f64() < role.seconds
        && !role
            .stop_file
            .as_ref()
            .is_some_and(|f| Path::new(f).exists())
    {
        tokio::select! {
            _ = tick.tick() => {
                if role.drive {
                    let h = Header::new("tb3", seq, Stamp::sim(0.0), frames::BASE_LINK);
                    seq += 1;
                    let _ = vel.publish(&Twist { header: h, linear_mps: nalgebra::Vector2::new(0.3, 0.0), angular_radps: 0.5 });
                    if let Some(p) = first {
                        let p: nalgebra::Isometry2<f64> = p;
                        let turned = nalgebra::Isometry2::new(p.translation.vector, p.rotation.angle() + 1.0);
                        let _ = pose.publish(&PoseStamped { header: Header::new("tb3", seq, Stamp::sim(0.0), frames::MAP), pose: turned });
                    }
                }
                if let Some(w) = log.as_mut() {
                    for l in lines.drain(..) {
                        let _ = writeln!(w, "{l}");
                    }
                    let _ = w.flush();
                }
            }
            Some(o) = odoms.recv() => {
                n_odom += 1;
                let p = o.map_from_robot;
                let p0 = *first.get_or_insert(p);
                moved_m = moved_m.max((p.translation.vector - p0.translation.vector).norm());
                turned_rad = turned_rad.max((p.rotation.angle() - p0.rotation.angle()).abs());
                max_stamp_s = max_stamp_s.max(o.header.stamp.time_s);
                if role.probe {
                    let v = o.linear_mps.norm() + o.angular_radps.abs();
                    lines.push(format!("{{\"t\":{},\"k\":\"odom\",\"v\":{v}}}", wall()));
                }
            }
            Some(c) = cmds.recv() => {
                if role.probe {
                    let v = c.linear_mps.norm() + c.angular_radps.abs();
                    lines.push(format!("{{\"t\":{},\"k\":\"cmd\",\"v\":{v}}}", wall()));
                }
            }
            Some(m) = maps.recv() => {
                if role.probe {
                    if ever_known.len() != m.data.len() {
                        ever_known = vec![false; m.data.len()];
                    }
                    let mut lost = 0;
                    for (e, v) in ever_known.iter_mut().zip(&m.data) {
                        if *v >= 0 { *e = true } else if *e { lost += 1 }
                    }
                    let known = ever_known.iter().filter(|e| **e).count();
                    lines.push(format!("{{\"t\":{},\"k\":\"map\",\"known\":{known},\"lost\":{lost}}}", wall()));
                }
            }
        }
    }
    if let Some(mut w) = log {
        for l in lines.drain(..) {
            let _ = writeln!(w, "{l}");
        }
        let _ = w.flush();
    } else {
        let report = serde_json::json!({
            "odom": n_odom, "moved_m": moved_m, "turned_rad": turned_rad, "max_stamp_s": max_stamp_s,
        });
        std::fs::write(&role.report, report.to_string()).expect("peer report");
    }
}

//! Recording, replay and the live view, as a user runs them: `vantage explore --record` read back
//! by an independent MCAP reader (Python `mcap` + `mcap-ros2-support`, nothing of Vantage's),
//! `vantage replay` of that recording against the run that made it, a recording cut short, and
//! `vantage explore --view` served to a client speaking the Foxglove WebSocket protocol.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

#[path = "support/python.rs"]
mod python;

fn vantage(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vantage"))
        .args(args)
        .output()
        .expect("vantage runs")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vantage-record-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// `vantage replay FILE --out DIR --json`.
fn run_replay(file: &Path, out: &Path) -> Output {
    vantage(&[
        "replay",
        file.to_str().expect("a UTF-8 path"),
        "--out",
        out.to_str().expect("a UTF-8 path"),
        "--json",
    ])
}

fn json_file(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("file")).expect("JSON")
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn an_explore_recording_is_read_by_an_independent_reader_and_replays_to_the_same_numbers() {
    let dir = scratch("explore");
    let file = dir.join("run.mcap");
    let o = vantage(&[
        "explore",
        "--world",
        "maze:3",
        "--planner",
        "uniform",
        "--samples",
        "8",
        "--seed",
        "4",
        "--robot",
        "turtlebot3-burger",
        "--time-limit-s",
        "20000",
        "--out",
        dir.join("explore").to_str().unwrap(),
        "--record",
        file.to_str().unwrap(),
    ]);
    ok(&o, "explore --record");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("recorded "),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let explore = json_file(&dir.join("explore/metrics.json"));
    let summary = &explore["summary"];

    // 1. The independent reader decodes every message with the schemas the file carries.
    let r = python::read_mcap(&file, false);
    assert_eq!(r["errors"], 0, "{r}");
    assert_eq!(r["profile"], "ros2");
    for (topic, schema) in [
        ("/map", "nav_msgs/msg/OccupancyGrid"),
        ("/odom", "nav_msgs/msg/Odometry"),
        ("/scan", "sensor_msgs/msg/LaserScan"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/vantage/candidates", "geometry_msgs/msg/PoseArray"),
        ("/vantage/next_best_view", "geometry_msgs/msg/PoseStamped"),
        ("/vantage/status", "std_msgs/msg/String"),
        ("/vantage/metrics", "std_msgs/msg/String"),
        ("/vantage/explored_fraction", "std_msgs/msg/Float64"),
        ("/vantage/explorable", "nav_msgs/msg/OccupancyGrid"),
    ] {
        assert_eq!(r["schemas"][topic], schema, "{topic}: {r}");
        assert_eq!(r["encodings"][topic][0], "cdr");
        assert_eq!(r["encodings"][topic][1], "ros2msg");
    }
    // The map is the world's: a generated maze at 0.2 m, its size and origin as the lab has them.
    let m = &r["last_map"];
    assert!(
        (m["resolution"].as_f64().unwrap() - 0.2).abs() < 1e-6,
        "{m}"
    );
    assert_eq!(
        m["cells"],
        m["width"].as_u64().unwrap() * m["height"].as_u64().unwrap()
    );
    assert_eq!(m["frame"], "map");
    assert!(m["known"].as_u64().unwrap() > 1000, "{m}");
    assert!(
        r["first_map"]["known"].as_u64() < m["known"].as_u64(),
        "the map grows: {r}"
    );
    // Stamps are simulated time: the last map at the episode's end.
    let end = summary["end_time_s"].as_f64().unwrap();
    assert!(
        (m["stamp_s"].as_f64().unwrap() - end).abs() < 1e-6,
        "{m} vs {end}"
    );
    // The last pose is the last pose of the trajectory.
    let last = explore["trajectory_m"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    let odom = &r["last_odom"];
    assert!((odom["x"].as_f64().unwrap() - last[0].as_f64().unwrap()).abs() < 1e-9);
    assert!((odom["y"].as_f64().unwrap() - last[1].as_f64().unwrap()).abs() < 1e-9);
    assert_eq!(
        (odom["frame"].as_str(), odom["child"].as_str()),
        (Some("map"), Some("base_link"))
    );
    let yaw = 2.0
        * odom["qz"]
            .as_f64()
            .unwrap()
            .atan2(odom["qw"].as_f64().unwrap());
    let d = (yaw - last[2].as_f64().unwrap()).rem_euclid(std::f64::consts::TAU);
    assert!(
        !(1e-9..=std::f64::consts::TAU - 1e-9).contains(&d),
        "yaw {yaw} vs {last}"
    );
    // Candidates: at most N of them, the chosen view among the last plan's.
    let n = r["last_candidates"]["poses"].as_u64().unwrap();
    assert!((1..=8).contains(&n), "{r}");
    // The Burger's 360° lidar, one beam a degree, 3.5 m.
    assert_eq!(r["scans"]["beams"], 360);
    assert!((r["scans"]["range_max"].as_f64().unwrap() - 3.5).abs() < 1e-6);
    assert!(r["tf"]
        .as_array()
        .unwrap()
        .iter()
        .any(|t| t == "map->base_link"));
    assert_eq!(
        r["metrics"]["explored_fraction"],
        summary["explored_fraction"]
    );
    assert_eq!(r["run"]["source"], "vantage explore");
    let f = r["last_fraction"][1].as_f64().unwrap();
    assert!((f - summary["explored_fraction"].as_f64().unwrap()).abs() < 1e-12);

    // 3. Replay gives the run's explored fraction and time to 90 % (every map change recorded).
    let out = dir.join("replay");
    let o = run_replay(&file, &out);
    ok(&o, "replay");
    let replay = json_file(&out.join("metrics.json"));
    let s = &replay["summary"];
    assert_eq!(s["explored_fraction"], summary["explored_fraction"], "{s}");
    assert_eq!(s["explorable_cells"], summary["explorable_cells"]);
    // Times agree to the recording's resolution (log times are whole nanoseconds).
    for k in ["time_to_90_s", "time_to_95_s", "time_to_99_s", "end_time_s"] {
        let (a, b) = (s[k].as_f64(), summary[k].as_f64());
        assert!(b.is_some(), "the episode reached it: {k} in {summary}");
        assert!(
            (a.unwrap_or(f64::NAN) - b.unwrap_or(0.0)).abs() <= 1e-9,
            "{k}: {a:?} vs {b:?}"
        );
    }
    assert!(s["cut_short"].is_null());
    // The lab records a pose per step: a global drive's legs in between are its path, not poses,
    // so the replayed distance (straight lines between recorded poses) is a lower bound.
    let (dist, replayed) = (
        summary["distance_m"].as_f64().unwrap(),
        s["distance_m"].as_f64().unwrap(),
    );
    assert!(
        replayed <= dist + 1e-6 && replayed > 0.6 * dist,
        "replayed {replayed} m of {dist} m"
    );
    let png = std::fs::read(out.join("map.png")).expect("map.png");
    assert_eq!(&png[1..4], b"PNG");
    assert!(out.join("map.yaml").is_file() && out.join("map.pgm").is_file());

    // A recording cut short (a run killed mid-way) still opens up to its last whole chunk, for
    // the independent reader reading front to back and for replay.
    let bytes = std::fs::read(&file).expect("recording");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("cut");
    let c = python::read_mcap(&cut, true);
    let (all, part) = (
        r["topics"]["/map"].as_u64().unwrap(),
        c["topics"]["/map"].as_u64().unwrap_or(0),
    );
    assert!(
        part > 0 && part < all,
        "maps read from the cut file: {part} of {all}: {c}"
    );
    let o = run_replay(&cut, &dir.join("cut"));
    ok(&o, "replay of a cut recording");
    let cs = json_file(&dir.join("cut/metrics.json"));
    assert!(cs["summary"]["cut_short"].is_string(), "{}", cs["summary"]);
    assert!(cs["summary"]["maps"].as_u64().unwrap() > 0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("ends early"));

    // Bad input: not an MCAP file, a missing file.
    std::fs::write(dir.join("junk.mcap"), b"not an mcap file at all").unwrap();
    let o = vantage(&[
        "replay",
        dir.join("junk.mcap").to_str().unwrap(),
        "--out",
        dir.join("j").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("is not a readable MCAP file"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = vantage(&[
        "replay",
        dir.join("none.mcap").to_str().unwrap(),
        "--out",
        dir.join("j").to_str().unwrap(),
    ]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("cannot read"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Reads text frames until one whose `op` is `op`.
fn next_op(ws: &mut tungstenite::WebSocket<std::net::TcpStream>, op: &str) -> serde_json::Value {
    loop {
        match ws.read().expect("a frame") {
            tungstenite::Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(&t).expect("JSON");
                if v["op"] == op {
                    return v;
                }
            }
            _ => continue,
        }
    }
}

#[test]
fn the_live_view_speaks_foxglove_websocket_and_streams_map_and_pose() {
    let started = Instant::now();
    let child = Command::new(env!("CARGO_BIN_EXE_vantage"))
        .args([
            "explore",
            "--world",
            "maze:3",
            "--planner",
            "uniform",
            "--seed",
            "2",
            "--view",
            "127.0.0.1:0",
            "--pace",
            "20",
            "--json",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vantage explore --view");
    let mut child = KillOnDrop(child);
    let mut stderr = BufReader::new(child.0.stderr.take().expect("stderr"));
    let mut line = String::new();
    let port: u16 = loop {
        line.clear();
        assert!(
            stderr.read_line(&mut line).expect("stderr") > 0,
            "no live view line"
        );
        if let Some(rest) = line.split("ws://127.0.0.1:").nth(1) {
            break rest
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .expect("port");
        }
    };
    // The client offers the SDK's subprotocol (`foxglove.sdk.v1`: advertisements carry their
    // schemas inline), as the Foxglove app does.
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://127.0.0.1:{port}"
    ))
    .expect("request");
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let stream = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let (mut ws, resp) = tungstenite::client(req, stream).expect("handshake");
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );
    let info = next_op(&mut ws, "serverInfo");
    assert_eq!(info["name"], "vantage");
    // Every channel is advertised with its ROS 2 schema; collect until /map and /odom are known.
    let mut channels = std::collections::HashMap::new();
    while !(channels.contains_key("/map") && channels.contains_key("/odom")) {
        let adv = next_op(&mut ws, "advertise");
        for c in adv["channels"].as_array().unwrap() {
            assert_eq!(c["encoding"], "cdr", "{c}");
            assert_eq!(c["schemaEncoding"], "ros2msg", "{c}");
            channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
        }
    }
    assert_eq!(channels["/map"]["schemaName"], "nav_msgs/msg/OccupancyGrid");
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": channels["/map"]["id"]},
        {"id": 2, "channelId": channels["/odom"]["id"]},
    ]});
    ws.send(tungstenite::Message::Text(subscribe.to_string().into()))
        .unwrap();
    let (mut maps, mut poses) = (0, 0);
    while maps == 0 || poses == 0 {
        if let tungstenite::Message::Binary(b) = ws.read().expect("a frame") {
            // Message Data: opcode 1, subscription id (u32 LE), log time (u64 LE ns), payload.
            assert_eq!(b[0], 1);
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let payload = &b[13..];
            assert_eq!(&payload[..2], &[0, 1], "CDR little endian encapsulation");
            match sub {
                1 => maps += 1,
                2 => poses += 1,
                other => panic!("subscription {other}"),
            }
        }
    }
    // The stated time: map and pose reach a viewer within 60 s of the command's start (on an idle
    // machine, within a second).
    let waited = started.elapsed();
    assert!(
        waited < Duration::from_secs(60),
        "map and pose after {waited:?}"
    );
    let _ = ws.close(None);
}

/// Kills the paced episode when the test ends, passing or not.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_foxglove_layout_shows_only_channels_the_recorder_writes() {
    use vantage_record::topics as t;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/foxglove-layout.json");
    let layout = json_file(&path);
    let written = [
        t::MAP,
        t::ODOM,
        t::SCAN,
        t::TF,
        t::CMD_VEL,
        t::CANDIDATES,
        t::NEXT_BEST_VIEW,
        t::GLOBAL_PATH,
        t::STATUS,
        t::METRICS,
        t::EXPLORED_FRACTION,
        t::EXPLORABLE,
        t::RUN,
    ];
    let three_d = &layout["configById"]["3D!vantage"]["topics"];
    for topic in three_d.as_object().expect("3D topics").keys() {
        assert!(
            written.contains(&topic.as_str()),
            "the layout's 3D panel names {topic}"
        );
    }
    for key in [t::MAP, t::CANDIDATES, t::NEXT_BEST_VIEW, t::GLOBAL_PATH] {
        assert_eq!(three_d[key]["visible"], true, "{key} shown");
    }
    let plot = layout["configById"]["Plot!progress"]["paths"][0]["value"]
        .as_str()
        .unwrap();
    assert_eq!(plot, format!("{}.data", t::EXPLORED_FRACTION));
    let status = layout["configById"]["RawMessages!status"]["topicPath"]
        .as_str()
        .unwrap();
    assert_eq!(status, format!("{}.data", t::STATUS));
    // The mosaic places exactly the configured panels.
    let mut placed = Vec::new();
    fn leaves(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("layout node {v}"),
        }
    }
    leaves(&layout["layout"], &mut placed);
    let mut configured: Vec<String> = layout["configById"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    placed.sort();
    configured.sort();
    assert_eq!(placed, configured);
}

#[test]
fn a_robots_rosbag2_recording_replays_from_its_scans_or_from_its_slam_map() {
    let dir = scratch("robot-bag");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mcap_reader/write_robot_bag.py");
    for mode in ["scan", "map"] {
        let bag = dir.join(format!("{mode}.mcap"));
        let o = Command::new(python::peer_python())
            .arg(&script)
            .arg(&bag)
            .arg(mode)
            .output()
            .expect("write the bag");
        ok(&o, "write_robot_bag.py");
        let out = dir.join(mode);
        let o = run_replay(&bag, &out);
        ok(&o, "replay of a robot's bag");
        let m = json_file(&out.join("metrics.json"));
        let s = &m["summary"];
        // The robot's clock is Unix time: the run's time counts from its first message.
        assert!(
            (s["end_time_s"].as_f64().unwrap() - 30.0).abs() < 1e-6,
            "{s}"
        );
        // 4 m along x, then 2 m along y, from odometry or from map → odom → base_footprint.
        assert!(
            (s["distance_m"].as_f64().unwrap() - 6.0).abs() < 1e-6,
            "{s}"
        );
        assert_eq!(s["poses"], 61);
        assert_eq!(
            s["explorable_from"],
            "the cells known at the end (no ground truth)"
        );
        assert_eq!(s["explored_fraction"], 1.0);
        let t90 = s["time_to_90_s"]
            .as_f64()
            .expect("reached 90 % of the end's map");
        assert!(t90 > 0.0 && t90 <= 30.0, "{s}");
        assert!(s["undecodable"].as_object().unwrap().is_empty(), "{s}");
        let first = &m["trajectory_m"][0];
        let area = s["known_area_m2"].as_f64().unwrap();
        if mode == "scan" {
            assert_eq!(s["map_fused_from_scans"], true);
            assert_eq!(s["maps"], 0);
            assert_eq!(s["scans"], 61);
            // The 6 m × 4 m room, seen from inside with a 3.5 m lidar: most of it, not more
            // (the walls' cells and a cell of slack around).
            assert!(area > 18.0 && area < 6.4 * 4.4, "known {area} m²");
            assert!((first[1].as_f64().unwrap() - 1.0).abs() < 1e-9, "{first}");
        } else {
            assert_eq!(s["map_fused_from_scans"], false);
            assert_eq!(s["maps"], 16);
            // The SLAM map's frame: odometry shifted by map → odom (0.5, 0.25).
            assert!((first[1].as_f64().unwrap() - 1.5).abs() < 1e-9, "{first}");
            assert!((first[2].as_f64().unwrap() - 1.25).abs() < 1e-9, "{first}");
            assert!(area > 20.0 && area < 6.2 * 4.2, "known {area} m²");
        }
        assert!(out.join("map.png").is_file());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

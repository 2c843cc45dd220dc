//! The runtime's targets (the `full` feature: vantage-runtime and vantage-record, whose
//! dependencies include Zenoh, iceoryx2 and the Foxglove SDK): the mapper snapshot, the deploy
//! file and a recording as `vantage replay` reads it. Each ignores the decoder's `Err`: refusing
//! bad bytes with an error is the expected outcome; only a panic (or an abort) is a finding.

/// A mapper snapshot: the run header (`vantage_runtime::run::unframe`, for the run `fuzz`), then an
/// encoded `OccupancyGrid` turned into a core grid. Bytes without a header of run `fuzz` are taken
/// as a body alone, so body-only seeds reach the decoder too.
pub fn snapshot(bytes: &[u8]) {
    let body = vantage_runtime::run::unframe(bytes, "fuzz").unwrap_or(bytes);
    if let Ok(msg) = vantage_msgs::decode::<vantage_msgs::OccupancyGrid>(body) {
        if let Ok(grid) = vantage_runtime::convert::grid_from_msg(&msg) {
            assert_eq!(
                (grid.size_x(), grid.size_y()),
                (msg.info.width as usize, msg.info.height as usize)
            );
        }
    }
}

/// A deploy file layered over the defaults, then every section the runtime reads itself.
pub fn deploy_toml(bytes: &[u8]) {
    use vantage_runtime::settings;
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Ok(s) = settings::from_toml(text) else {
        return;
    };
    let _ = s.bus();
    let _ = vantage_runtime::deploy::UpSpec::from_settings(&s);
    let _ = settings::robot_profile(&s);
    let _ = vantage_runtime::world::WorldSpec::from_settings(&s);
    #[derive(serde::Deserialize)]
    struct Gain {
        evaluator: String,
        model_path: String,
    }
    if let Ok(g) = settings::section::<Gain>(&s, "gain") {
        let _ = settings::parse_evaluator(&g.evaluator, &g.model_path);
    }
    // Each service's own table, as the generic reader sees it (their typed readers live in the
    // service crates, checked by each service's `--check` tests).
    for service in vantage_runtime::ALL_SERVICES {
        let key = service.replace('-', "_");
        let _ = settings::section::<std::collections::BTreeMap<String, TomlLike>>(&s, &key);
    }
}

/// Any settings value (what `Settings::section` hands a service reader).
#[derive(serde::Deserialize)]
#[serde(untagged)]
#[allow(dead_code)] // read only to exercise the deserializer
enum TomlLike {
    Bool(bool),
    Int(i64),
    Float(f64),
    Text(String),
    List(Vec<TomlLike>),
    Table(std::collections::BTreeMap<String, TomlLike>),
}

/// An MCAP recording read as `vantage replay` reads one (`vantage_record::replay`, chunks lz4 or
/// zstd), each map and scan decoded as the ROS 2 message its schema names.
pub fn mcap(bytes: &[u8]) {
    use vantage_ros2::msg as ros;
    let _ =
        vantage_record::replay::read_messages_from(bytes, "fuzz.mcap", |m| match m.schema_name {
            "nav_msgs/msg/OccupancyGrid" => {
                let _ = vantage_ros2::decode::<ros::OccupancyGrid>(m.data);
            }
            "sensor_msgs/msg/LaserScan" => {
                let _ = vantage_ros2::decode::<ros::LaserScan>(m.data);
            }
            _ => {}
        });
}

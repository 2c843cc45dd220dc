//! Layered settings: defaults → file → environment, and errors that name the key.

use std::collections::HashMap;

use vantage_bus::{ConfigError, IoxWake, Settings, TransportKind};

fn bus_from(toml: &str) -> Result<vantage_bus::BusConfig, ConfigError> {
    Settings::builder().toml(toml).without_env().build()?.bus()
}

/// The error's text, which must name `key`.
fn error_naming(toml: &str, key: &str) -> String {
    let err = bus_from(toml).expect_err(toml).to_string();
    assert!(err.contains(key), "error does not name `{key}`: {err}");
    err
}

const BASE: &str = "[bus]\nrobot_id = \"tb3\"\n[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\n";

#[test]
fn defaults_then_file_then_env() {
    let dir = std::env::temp_dir().join(format!("vantage-bus-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let file = dir.join("robot.toml");
    std::fs::write(
        &file,
        "[bus]\nrobot_id = \"tb3\"\nqueue_capacity = 8\n[bus.topics]\nscan = \"iceoryx2\"\nlocal_map = \"iceoryx2\"\n\
         [bus.zenoh]\nlisten = [\"tcp/0.0.0.0:7447\"]\n[bus.iceoryx2]\ndomain = \"robot\"\n[mapper]\nsnapshot_period_s = 5.0\n",
    )
    .expect("write");
    let env: HashMap<String, String> = [
        ("VANTAGE_BUS__ROBOT_ID", "tb3_2"),
        ("VANTAGE_BUS__TOPICS__SCAN", "zenoh"),
        (
            "VANTAGE_BUS__ZENOH__CONNECT",
            "tcp/127.0.0.1:7448,tcp/127.0.0.1:7449",
        ),
        ("VANTAGE_BUS__IOX_IGNORED", "x"),
        ("OTHER_BUS__ROBOT_ID", "not-ours"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let settings = Settings::builder()
        .file(&file)
        .env_vars(env)
        .build()
        .expect("settings");
    let err = settings.bus().expect_err("unknown key from env");
    assert!(err.to_string().contains("iox_ignored"), "{err}");

    let env: HashMap<String, String> = [
        ("VANTAGE_BUS__ROBOT_ID", "tb3_2"),
        ("VANTAGE_BUS__TOPICS__SCAN", "zenoh"),
        (
            "VANTAGE_BUS__ZENOH__CONNECT",
            "tcp/127.0.0.1:7448,tcp/127.0.0.1:7449",
        ),
        ("VANTAGE_BUS__ZENOH__COMPRESSION", "false"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let settings = Settings::builder()
        .file(&file)
        .env_vars(env)
        .build()
        .expect("settings");
    let bus = settings.bus().expect("bus");
    assert!(!bus.zenoh.compression, "env beats the default (on)");
    assert_eq!(bus.robot_id, "tb3_2", "env beats file");
    assert_eq!(bus.queue_capacity, 8, "file beats defaults");
    assert_eq!(bus.health_period_s, 1.0, "defaults fill the rest");
    assert_eq!(
        bus.transport_for("scan"),
        TransportKind::Zenoh,
        "env beats file per topic"
    );
    assert_eq!(bus.transport_for("local_map"), TransportKind::Iceoryx2);
    assert_eq!(
        bus.transport_for("map"),
        TransportKind::Zenoh,
        "default transport"
    );
    assert_eq!(
        bus.zenoh.connect,
        ["tcp/127.0.0.1:7448", "tcp/127.0.0.1:7449"],
        "env list split on commas"
    );
    assert_eq!(bus.zenoh.listen, ["tcp/0.0.0.0:7447"]);
    assert!(
        !bus.zenoh.multicast_scouting && !bus.zenoh.gossip_scouting,
        "scouting off by default"
    );
    assert_eq!(
        (bus.iceoryx2.domain.as_str(), bus.iceoryx2.wake),
        ("robot", IoxWake::Event)
    );
    #[derive(serde::Deserialize)]
    struct Mapper {
        snapshot_period_s: f64,
    }
    assert_eq!(
        settings
            .section::<Mapper>("mapper")
            .expect("mapper section")
            .snapshot_period_s,
        5.0
    );
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn the_defaults_alone_are_refused_for_lack_of_a_zenoh_peer() {
    error_naming("", "bus.zenoh");
    assert!(bus_from("[bus.zenoh]\nmulticast_scouting = true\n").is_ok());
    assert!(
        bus_from("[bus]\ndefault_transport = \"iceoryx2\"\n").is_ok(),
        "no zenoh topic, no zenoh endpoint needed"
    );
}

#[test]
fn errors_name_the_key() {
    error_naming(
        &format!("{BASE}[bus.topics]\nscan = \"zenhoh\"\n"),
        "bus.topics.scan",
    );
    let e = error_naming(
        &format!("{BASE}[bus.topics]\nscna = \"zenoh\"\n"),
        "bus.topics.scna",
    );
    assert!(e.contains("unknown topic"), "{e}");
    error_naming(
        "[bus]\ndefault_transport = \"carrier-pigeon\"\n",
        "bus.default_transport",
    );
    error_naming(
        "[bus]\nrobot_id = \"tb3/1\"\n[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\n",
        "bus.robot_id",
    );
    error_naming(
        "[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7447\", \"tcp/127.0.0.1\"]\n",
        "bus.zenoh.listen[1]",
    );
    error_naming(
        "[bus.zenoh]\nconnect = [\"tcp/127.0.0.1:99999\"]\n",
        "bus.zenoh.connect[0]",
    );
    error_naming(
        "[bus.zenoh]\nconnect = [\"quic/127.0.0.1:7447\"]\n",
        "bus.zenoh.connect[0]",
    );
    let e = error_naming(
        "[bus.zenoh]\nconnect = [\"tls/robot.local:7447\"]\n",
        "bus.zenoh.connect[0]",
    );
    assert!(e.contains("[bus.zenoh.tls]"), "{e}");
    error_naming(
        &format!("{BASE}[bus.iceoryx2]\ndomain = \"has space\"\n"),
        "bus.iceoryx2.domain",
    );
    error_naming(
        &format!("{BASE}[bus.iceoryx2]\nwake = \"sometimes\"\n"),
        "bus.iceoryx2.wake",
    );
    error_naming(
        &format!("{BASE}[bus.iceoryx2]\nbuffer_size = 0\n"),
        "bus.iceoryx2.buffer_size",
    );
    error_naming(
        "[bus]\nqueue_capacity = 0\n[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\n",
        "bus.queue_capacity",
    );
    error_naming(
        "[bus]\nhealth_period_s = -1.0\n[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\n",
        "bus.health_period_s",
    );
    // Type errors and typos come from the config crate, which names the key or the field.
    error_naming("[bus]\nqueue_capacity = \"many\"\n", "queue_capacity");
    error_naming("[bus.zenoh]\nlistn = []\n", "listn");
    error_naming(&format!("{BASE}compression = \"maybe\"\n"), "compression");
}

#[test]
fn a_missing_or_broken_deploy_file_names_the_file() {
    let missing = std::env::temp_dir().join("vantage-no-such-deploy.toml");
    let err = Settings::builder()
        .file(&missing)
        .without_env()
        .build()
        .expect_err("missing file")
        .to_string();
    assert!(err.contains("vantage-no-such-deploy"), "{err}");
    let dir = std::env::temp_dir().join(format!("vantage-bus-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[bus\nrobot_id = ").expect("write");
    let err = Settings::builder()
        .file(&bad)
        .without_env()
        .build()
        .expect_err("bad toml")
        .to_string();
    assert!(err.contains("bad.toml"), "{err}");
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn tls_settings_enable_tls_endpoints_and_reach_zenoh() {
    let dir = std::env::temp_dir().join(format!("vantage-bus-tls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let ca = dir.join("ca.pem");
    std::fs::write(&ca, "not checked here, only opened").expect("write");
    let bus = bus_from(&format!(
        "[bus.zenoh]\nconnect = [\"tls/robot.local:7447\"]\n[bus.zenoh.tls]\nroot_ca_certificate = {:?}\n",
        ca.display().to_string()
    ))
    .expect("tls config");
    let z = vantage_bus::zenoh_config(&bus.zenoh).expect("zenoh config");
    let json = format!("{z}");
    assert!(
        json.contains(&ca.display().to_string()) && json.contains("\"peer\""),
        "{json}"
    );
    // A file that is not there is refused at start-up, naming the key and the file.
    let err = error_naming(
        "[bus.zenoh]\nconnect = [\"tls/robot.local:7447\"]\n[bus.zenoh.tls]\nroot_ca_certificate = \"/nonexistent/ca.pem\"\n",
        "bus.zenoh.tls.root_ca_certificate",
    );
    assert!(err.contains("/nonexistent/ca.pem"), "{err}");
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn an_access_policy_becomes_a_zenoh_acl_that_zenoh_accepts() {
    let mut bus = bus_from(BASE).expect("config");
    bus.zenoh.listen = vec![];
    bus.zenoh.access = Some(vantage_bus::AccessPolicy {
        local_interfaces: vec!["lo".into()],
        remote_common_names: vec!["laptop".into()],
        key_space: "vantage/tb3/**".into(),
        remote_put_keys: vec!["vantage/tb3/next_best_view".into()],
        remote_token_keys: vec!["vantage/tb3/alive/gain".into()],
    });
    let z = vantage_bus::zenoh_config(&bus.zenoh).expect("zenoh config");
    let json = format!("{z}");
    for needle in [
        "\"default_permission\":\"deny\"",
        "\"cert_common_names\":[\"laptop\"]",
        "vantage/tb3/next_best_view",
    ] {
        assert!(json.contains(needle), "no {needle} in {json}");
    }
    // Zenoh itself checks the rules when the session opens (unknown rule ids, empty lists, ...).
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        let session = zenoh::open(z).await.expect("zenoh accepts the ACL");
        session.close().await.expect("close");
    });
}

//! What another host may do on this host's Zenoh sessions.
//!
//! Two rules, checked when the deploy file is read ([`check_exposure`], every error names its key):
//! plain TCP stays on loopback (`up.listen_host`, `up.remote_peers`), and everything between hosts
//! is mutual TLS (`[bus.zenoh.tls]` with `enable_mtls = true`: a peer without a certificate from
//! the deploy's CA cannot even connect). On top of TLS, every session of this host carries a Zenoh
//! access control ([`access_policy`]), default deny: this host's own peers (over `lo`) may do
//! everything; a peer whose certificate names one of `up.remote_common_names` may subscribe to
//! anything of this robot, but put only the topics that the services of the *other* host publish
//! ([`crate::SERVICE_PUBLISHES`], plus each of those services' own heartbeat key,
//! `health/<service>`) and declare only their liveliness tokens (`alive/<service>`, and
//! `follows/map/<service>`: a follower of the map, answered with the whole map).
//! The actuator topics `cmd_vel` and `cmd_pose` are never accepted from another host, whichever
//! services it runs (a deploy that leaves the tracker out of the robot's list cannot open the
//! robot's motors to the network by accident; the tracker belongs on the robot). `up.insecure_plain_tcp = true` turns all of this off, on purpose and by name.

use std::net::IpAddr;

use vantage_bus::{AccessPolicy, BusConfig, Settings};
use vantage_msgs::topics::{follower_key, liveliness_key, topic_key, HEALTH, MAP};

use crate::deploy::UpSpec;
use crate::supervisor::{MONITOR_NODE, RECORDER_NODE};
use crate::{RuntimeError, ALL_SERVICES, SERVICE_PUBLISHES};

/// Interface of this host's own peers (Linux loopback).
pub const LOCAL_INTERFACE: &str = "lo";

/// Whether `host` (an address or `localhost`, IPv6 in brackets or not) is loopback.
pub fn is_loopback(host: &str) -> bool {
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h == "localhost" || h.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

const INSECURE_HINT: &str =
    "set up.insecure_plain_tcp = true only to accept anyone on the network (see docs/security.md)";

/// Refuses a deploy that would expose this host without mutual TLS (unless it says
/// `up.insecure_plain_tcp = true`), or that uses TLS without the files and names it needs.
pub fn check_exposure(spec: &UpSpec, bus: &BusConfig) -> Result<(), RuntimeError> {
    if spec.insecure_plain_tcp {
        return Ok(());
    }
    if !is_loopback(&spec.listen_host) {
        return Err(RuntimeError::config(
            "up.listen_host",
            format!(
                "{:?} is not a loopback address: this host's services would take plain TCP from the network; \
                 keep it 127.0.0.1 and name the address other hosts reach in up.remote_listen_host (mutual TLS), or {INSECURE_HINT}",
                spec.listen_host
            ),
        ));
    }
    for (i, p) in spec.remote_peers.iter().enumerate() {
        let (proto, rest) = p.split_once('/').unwrap_or(("", p.as_str()));
        let host = rest.rsplit_once(':').map_or(rest, |(h, _)| h);
        if proto != "tls" && !is_loopback(host) {
            return Err(RuntimeError::config(
                format!("up.remote_peers[{i}]"),
                format!("{p:?} is plain {proto} to another host: use tls/ (mutual TLS, [bus.zenoh.tls]), or {INSECURE_HINT}"),
            ));
        }
    }
    // The endpoints this process will really use (after `[up]`, the deploy file's `[bus.zenoh]` and
    // the environment): plain TCP/UDP only on loopback.
    for (list, eps) in [
        ("listen", &bus.zenoh.listen),
        ("connect", &bus.zenoh.connect),
    ] {
        for (i, ep) in eps.iter().enumerate() {
            let ep = ep.split('#').next().unwrap_or(ep);
            let (proto, rest) = ep.split_once('/').unwrap_or(("", ep));
            let host = rest.rsplit_once(':').map_or(rest, |(h, _)| h);
            if proto != "tls" && !is_loopback(host) {
                return Err(RuntimeError::config(
                    format!("bus.zenoh.{list}[{i}]"),
                    format!("{ep:?} is plain {proto} off this host: use tls/ with [bus.zenoh.tls] (or up.remote_listen_host / up.remote_peers), or {INSECURE_HINT}"),
                ));
            }
        }
    }
    let listens = !spec.remote_listen_host.is_empty();
    let dials = spec.remote_peers.iter().any(|p| p.starts_with("tls/"));
    if !(listens || dials) {
        return Ok(());
    }
    let why =
        "up.remote_listen_host / up.remote_peers connect this host to another one over mutual TLS";
    let Some(tls) = &bus.zenoh.tls else {
        return Err(RuntimeError::config(
            "bus.zenoh.tls",
            format!("not set, but {why}: name the CA, this host's certificate and key, enable_mtls = true (`vantage certs` makes them)"),
        ));
    };
    if !tls.enable_mtls {
        return Err(RuntimeError::config(
            "bus.zenoh.tls.enable_mtls",
            format!("must be true ({why}): without it a peer needs no certificate to connect"),
        ));
    }
    let mut needed = vec![("root_ca_certificate", &tls.root_ca_certificate)];
    if listens {
        needed.push(("listen_certificate", &tls.listen_certificate));
        needed.push(("listen_private_key", &tls.listen_private_key));
    }
    if dials {
        needed.push(("connect_certificate", &tls.connect_certificate));
        needed.push(("connect_private_key", &tls.connect_private_key));
    }
    for (key, path) in needed {
        if path.is_none() {
            return Err(RuntimeError::config(
                format!("bus.zenoh.tls.{key}"),
                format!("required: {why}"),
            ));
        }
    }
    if spec.remote_common_names.is_empty() {
        return Err(RuntimeError::config(
            "up.remote_common_names",
            format!("empty, but {why}: name the common name (CN) of the other host's certificate, the only peer accepted from off this host"),
        ));
    }
    Ok(())
}

/// Topics that move the robot: never accepted from another host.
/// (`vantage_msgs::topics::CMD_VEL` and `CMD_POSE`; a test checks the names.)
pub const ACTUATOR_TOPICS: [&str; 2] = ["cmd_vel", "cmd_pose"];

/// The two ways a robot is bridged in: simulated or a real ROS 2 robot. A deployment runs one, on
/// the robot's host.
const ROBOT_BRIDGES: [&str; 2] = ["sim-bridge", "ros2-bridge"];

/// What runs only beside a robot bridge: the mapper (its scans never leave the robot; in SLAM
/// mode the ROS 2 bridge publishes the map in its place).
const BESIDE_THE_BRIDGE: [&str; 1] = ["mapper"];

/// The services that run on the other host: those this host does not run, except that a host
/// running a robot bridge leaves neither bridge nor the mapper to the other host (so the other
/// host may never put the robot's scans, odometry or map).
pub fn remote_services(spec: &UpSpec) -> Vec<&'static str> {
    let runs = |s: &str| spec.services.iter().any(|l| l == s);
    let bridged_here = ROBOT_BRIDGES.iter().any(|b| runs(b));
    ALL_SERVICES
        .iter()
        .copied()
        .filter(|s| {
            let other_bridge =
                bridged_here && (ROBOT_BRIDGES.contains(s) || BESIDE_THE_BRIDGE.contains(s));
            !(runs(s) || other_bridge)
        })
        .collect()
}

/// The access control of every Zenoh session of this host, or `None` where no other host can
/// reach it over TLS (a single host, or `insecure_plain_tcp`).
pub fn access_policy(spec: &UpSpec, robot_id: &str) -> Option<AccessPolicy> {
    let remote_tls = !spec.remote_listen_host.is_empty()
        || spec.remote_peers.iter().any(|p| p.starts_with("tls/"));
    if spec.insecure_plain_tcp || !remote_tls {
        return None;
    }
    let remote = remote_services(spec);
    let mut topics: Vec<&str> = SERVICE_PUBLISHES
        .iter()
        .filter(|(s, _)| remote.contains(s))
        .flat_map(|(_, t)| t.iter().copied())
        .collect();
    topics.retain(|t| !ACTUATOR_TOPICS.contains(t));
    topics.sort_unstable();
    topics.dedup();
    let mut put_keys: Vec<String> = topics.iter().map(|t| topic_key(robot_id, t)).collect();
    // Each remote service's own heartbeat key, never another's (a robot service's heartbeat from
    // the laptop would keep the tracker's watchdog content while that service is dead).
    put_keys.extend(
        remote
            .iter()
            // (every service name is one key chunk: `every_service_has_its_own_heartbeat_key`)
            .filter_map(|s| HEALTH.sender_key(robot_id, s).ok()),
    );
    Some(AccessPolicy {
        local_interfaces: vec![LOCAL_INTERFACE.to_string()],
        remote_common_names: spec.remote_common_names.clone(),
        key_space: topic_key(robot_id, "**"),
        remote_put_keys: put_keys,
        remote_token_keys: remote
            .iter()
            .map(|s| liveliness_key(robot_id, s))
            // A remote service, or `vantage up`'s monitor and recorder there, following the map
            // (its token asks the mapper for the whole map; at most one a second).
            .chain(
                remote
                    .iter()
                    .copied()
                    .chain(if remote.is_empty() {
                        vec![]
                    } else {
                        vec![MONITOR_NODE, RECORDER_NODE]
                    })
                    .filter_map(|s| follower_key(robot_id, MAP.name(), s).ok()),
            )
            .collect(),
    })
}

/// The `[bus]` section of a process on this host, checked against the exposure rules
/// ([`check_exposure`]) and with the access control its `[up]` section implies (every service and
/// client session of a host gets the same one).
pub fn host_bus(settings: &Settings) -> Result<BusConfig, RuntimeError> {
    let spec = UpSpec::from_settings(settings)?;
    let mut bus = settings.bus()?;
    check_exposure(&spec, &bus)?;
    bus.zenoh.access = access_policy(&spec, &bus.robot_id);
    Ok(bus)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `[up]` of `toml` (over one loopback endpoint), checked as a process of the host does.
    fn spec_of(toml: &str) -> Result<UpSpec, RuntimeError> {
        let s = crate::settings::from_toml(&format!(
            "[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7450\"]\n{toml}"
        ))?;
        host_bus(&s)?;
        UpSpec::from_settings(&s)
    }

    fn refusal(toml: &str, key: &str) -> String {
        let e = spec_of(toml).expect_err(toml).to_string();
        assert!(e.contains(&format!("`{key}`")), "does not name {key}: {e}");
        e
    }

    /// Files the TLS section names must exist (the bus checks them): a scratch set.
    fn tls_section(mtls: bool) -> String {
        let dir = std::env::temp_dir().join(format!("vantage-access-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let f = |n: &str| {
            let p = dir.join(n);
            std::fs::write(&p, "x").expect("write");
            format!("{:?}", p.display().to_string())
        };
        format!(
            "[bus.zenoh.tls]\nroot_ca_certificate = {}\nlisten_certificate = {}\nlisten_private_key = {}\n\
             connect_certificate = {}\nconnect_private_key = {}\nenable_mtls = {mtls}\n",
            f("ca.pem"),
            f("me.pem"),
            f("me.key"),
            f("me.pem"),
            f("me.key")
        )
    }

    #[test]
    fn plain_tcp_off_the_host_is_refused_unless_the_deploy_says_insecure() {
        let e = refusal("[up]\nlisten_host = \"0.0.0.0\"\n", "up.listen_host");
        assert!(e.contains("insecure_plain_tcp"), "{e}");
        refusal("[up]\nlisten_host = \"10.42.0.1\"\n", "up.listen_host");
        refusal(
            "[up]\nremote_peers = [\"tcp/10.42.0.2:7453\"]\n",
            "up.remote_peers[0]",
        );
        for ok in ["127.0.0.1", "127.0.1.1", "localhost", "::1", "[::1]"] {
            spec_of(&format!("[up]\nlisten_host = {ok:?}\n")).expect(ok);
        }
        spec_of("[up]\nlisten_host = \"0.0.0.0\"\nremote_peers = [\"tcp/10.42.0.2:7453\"]\ninsecure_plain_tcp = true\n")
            .expect("insecure on purpose");
        // The default: loopback.
        let spec = spec_of("").expect("defaults");
        assert!(is_loopback(&spec.listen_host));
    }

    #[test]
    fn tls_between_hosts_needs_mutual_tls_files_and_the_peer_names() {
        let remote = "[up]\nservices = [\"sim-bridge\", \"mapper\", \"cropper\", \"tracker\"]\n\
                      remote_listen_host = \"10.42.0.1\"\nremote_peers = [\"tls/10.42.0.2:7463\"]\n";
        refusal(remote, "bus.zenoh.tls");
        let no_mtls = format!("{remote}{}", tls_section(false));
        refusal(&no_mtls, "bus.zenoh.tls.enable_mtls");
        let no_names = format!("{remote}{}", tls_section(true));
        refusal(&no_names, "up.remote_common_names");
        let ok = format!(
            "{remote}remote_common_names = [\"laptop\"]\n{}",
            tls_section(true)
        );
        let spec = spec_of(&ok).expect("mutual TLS");
        assert_eq!(
            spec.listen_endpoints("tracker"),
            ["tcp/127.0.0.1:7456", "tls/10.42.0.1:7466"]
        );
        let overlap = ok.replacen("[up]\n", "[up]\nremote_base_port = 7453\n", 1);
        refusal(&overlap, "up.remote_base_port");
    }

    #[test]
    fn plain_endpoints_off_this_host_are_refused_wherever_they_come_from() {
        for (toml, key) in [
            ("[bus.zenoh]\nlisten = [\"tcp/0.0.0.0:7450\"]\n", "bus.zenoh.listen[0]"),
            (
                "[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:7450\"]\nconnect = [\"tcp/127.0.0.1:7451\", \"udp/10.0.0.9:7452\"]\n",
                "bus.zenoh.connect[1]",
            ),
        ] {
            let s = crate::settings::from_toml(toml).expect("settings");
            let e = host_bus(&s).expect_err(toml).to_string();
            assert!(e.contains(&format!("`{key}`")), "{key}: {e}");
        }
        // Loopback (v4, v6, by name) is fine, and so is everything with the explicit opt-in.
        let s = crate::settings::from_toml(
            "[bus.zenoh]\nlisten = [\"tcp/[::1]:7450\"]\nconnect = [\"tcp/localhost:7451\"]\n",
        )
        .expect("settings");
        host_bus(&s).expect("loopback");
        let s = crate::settings::from_toml(
            "[up]\ninsecure_plain_tcp = true\n[bus.zenoh]\nlisten = [\"tcp/0.0.0.0:7450\"]\n",
        )
        .expect("settings");
        host_bus(&s).expect("opted in");
    }

    #[test]
    fn every_service_has_its_own_heartbeat_key() {
        for s in ALL_SERVICES {
            assert_eq!(
                HEALTH.sender_key("tb3", s).expect(s),
                format!("vantage/tb3/health/{s}")
            );
        }
    }

    #[test]
    fn actuator_topics_are_never_accepted_from_another_host() {
        assert_eq!(
            ACTUATOR_TOPICS,
            [
                vantage_msgs::topics::CMD_VEL.name(),
                vantage_msgs::topics::CMD_POSE.name()
            ]
        );
        // A robot host that leaves the tracker (the cmd_vel publisher) to the other host.
        let toml = format!(
            "[up]\nservices = [\"sim-bridge\", \"mapper\", \"cropper\"]\n\
             remote_listen_host = \"10.42.0.1\"\nremote_peers = [\"tls/10.42.0.2:7463\"]\n\
             remote_common_names = [\"laptop\"]\n{}",
            tls_section(true)
        );
        let spec = spec_of(&toml).expect("spec");
        assert!(remote_services(&spec).contains(&"tracker"));
        let p = access_policy(&spec, "tb3").expect("policy");
        assert!(
            p.remote_put_keys
                .contains(&"vantage/tb3/plan_request".to_string()),
            "{:?}",
            p.remote_put_keys
        );
        for actuator in ACTUATOR_TOPICS {
            assert!(
                !p.remote_put_keys
                    .contains(&format!("vantage/tb3/{actuator}")),
                "{actuator} accepted from another host"
            );
        }
    }

    #[test]
    fn the_other_host_may_put_only_what_its_services_publish() {
        let toml = format!(
            "[up]\nservices = [\"sim-bridge\", \"mapper\", \"cropper\", \"tracker\"]\n\
             remote_listen_host = \"10.42.0.1\"\nremote_common_names = [\"laptop\"]\n\
             remote_peers = [\"tls/10.42.0.2:7463\"]\n{}",
            tls_section(true)
        );
        let spec = spec_of(&toml).expect("spec");
        assert_eq!(remote_services(&spec), ["sampler", "gain", "frontier"]);
        // A TurtleBot host (the ROS 2 bridge in the sim bridge's place) leaves the same to the
        // laptop: never the robot's scans or odometry.
        let ros = toml.replace("\"sim-bridge\"", "\"ros2-bridge\"");
        assert_eq!(
            remote_services(&spec_of(&ros).expect("spec")),
            ["sampler", "gain", "frontier"]
        );
        let p_ros = access_policy(&spec_of(&ros).expect("spec"), "tb3").expect("policy");
        for robot_topic in ["scan", "odom", "clock", "cmd_vel"] {
            assert!(
                !p_ros
                    .remote_put_keys
                    .contains(&format!("vantage/tb3/{robot_topic}")),
                "{robot_topic}"
            );
        }
        // A SLAM robot host (no mapper: the bridge publishes SLAM's map) never takes a map from
        // the laptop either.
        let slam = toml.replace("\"sim-bridge\", \"mapper\", ", "\"ros2-bridge\", ");
        let slam_spec = spec_of(&slam).expect("spec");
        assert!(
            !remote_services(&slam_spec).contains(&"mapper"),
            "{:?}",
            remote_services(&slam_spec)
        );
        let p_slam = access_policy(&slam_spec, "tb3").expect("policy");
        assert!(
            !p_slam
                .remote_put_keys
                .contains(&"vantage/tb3/map".to_string()),
            "{:?}",
            p_slam.remote_put_keys
        );
        // The laptop's side: the robot's services, whichever bridge it runs.
        let laptop =
            spec_of("[up]\nservices = [\"sampler\", \"gain\", \"frontier\"]\n").expect("spec");
        assert_eq!(
            remote_services(&laptop),
            ["sim-bridge", "mapper", "cropper", "tracker", "ros2-bridge"]
        );
        let p = access_policy(&spec, "tb3").expect("policy");
        assert_eq!(
            p.remote_put_keys,
            [
                "vantage/tb3/candidates",
                "vantage/tb3/gain_swap_ack",
                "vantage/tb3/global_path",
                "vantage/tb3/next_best_view",
                "vantage/tb3/plan_request",
                "vantage/tb3/health/sampler",
                "vantage/tb3/health/gain",
                "vantage/tb3/health/frontier",
            ]
        );
        for forbidden in [
            "cmd_vel",
            "cmd_pose",
            "odom",
            "map",
            "scan",
            "gain_swap_request",
            "explore_request",
            "health",
            "health/mapper",
            "health/tracker",
            "health/*",
        ] {
            assert!(
                !p.remote_put_keys
                    .contains(&format!("vantage/tb3/{forbidden}")),
                "{forbidden} allowed from the laptop"
            );
        }
        assert_eq!(
            p.remote_token_keys,
            [
                "vantage/tb3/alive/sampler",
                "vantage/tb3/alive/gain",
                "vantage/tb3/alive/frontier",
                "vantage/tb3/follows/map/sampler",
                "vantage/tb3/follows/map/gain",
                "vantage/tb3/follows/map/frontier",
                "vantage/tb3/follows/map/up-monitor",
                "vantage/tb3/follows/map/up-recorder",
            ]
        );
        assert_eq!(p.remote_common_names, ["laptop"]);
        assert_eq!(p.local_interfaces, [LOCAL_INTERFACE]);
        // One host alone, or plain TCP on purpose: no access control.
        assert!(access_policy(&spec_of("").expect("single"), "tb3").is_none());
    }
}

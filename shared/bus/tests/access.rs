//! The robot's access policy against the peer it accepts (its certificate names the laptop): that
//! peer may put only on the keys the policy lists — not on `cmd_vel`, and not through a key
//! expression with wildcards that matches `cmd_vel` either (Zenoh delivers a put on `vantage/**`
//! to every subscriber under it, so a rule that merely *intersected* such a key would let the
//! laptop drive the robot). Zenoh allows a put when an allowed key *includes* the put's key; this
//! test holds the policy Vantage generates to that.

mod common;

use std::time::{Duration, Instant};

use common::{certificates, free_port};
use vantage_bus::{AccessPolicy, Bus, BusConfig, Subscriber};
use vantage_msgs::{encode, fixtures as fx, topics, NextBestView};

/// A bus on mutual TLS (each side shows its certificate: the robot's policy names the peer by
/// it) with `zenoh` endpoint lines.
fn config(
    zenoh: &str,
    ca: &std::path::Path,
    cert: &std::path::Path,
    key: &std::path::Path,
) -> BusConfig {
    let mut c = common::config(zenoh, 3.0, ca, cert, key);
    if let Some(tls) = c.zenoh.tls.as_mut() {
        tls.enable_mtls = true;
    }
    c
}

/// Puts `bytes` on the allowed key (`next_best_view`) every 200 ms until `sub` hears it: whether
/// it did within 15 s (the link is up and the key passes).
async fn heard_within_15_s(
    session: &zenoh::Session,
    sub: &mut Subscriber<NextBestView>,
    bytes: &[u8],
) -> bool {
    put_until_heard(session, "vantage/tb3/next_best_view", sub, bytes)
        .await
        .is_some()
}

/// Puts `bytes` on `key` every 200 ms until `sub` hears a message: that message, if one came
/// within 15 s.
async fn put_until_heard<T: vantage_msgs::WireMessage>(
    session: &zenoh::Session,
    key: &str,
    sub: &mut Subscriber<T>,
    bytes: &[u8],
) -> Option<T> {
    let until = Instant::now() + Duration::from_secs(15);
    while Instant::now() < until {
        session.put(key, bytes.to_vec()).await.expect("put");
        if let Some(m) = sub.recv_timeout(Duration::from_millis(200)).await {
            return Some(m);
        }
    }
    None
}

/// The robot's bus on mutual TLS with an access policy that lets the peer named `laptop` put
/// only on `put_keys`, and the laptop as a plain Zenoh session holding that certificate (it can
/// put on any key), connected to it. Certificates go to `dir`.
async fn robot_and_laptop(dir: &std::path::Path, put_keys: &[&str]) -> (Bus, zenoh::Session) {
    robot_and_laptop_with_tokens(dir, put_keys, &[]).await
}

/// [`robot_and_laptop`], the laptop also allowed liveliness tokens on `token_keys`.
async fn robot_and_laptop_with_tokens(
    dir: &std::path::Path,
    put_keys: &[&str],
    token_keys: &[&str],
) -> (Bus, zenoh::Session) {
    // One certificate named `laptop` for both ends: the robot checks the peer's name only.
    let (ca, cert, key) = certificates(dir, "laptop");
    let port = free_port();
    let mut robot_config = config(
        &format!("listen = [\"tls/127.0.0.1:{port}\"]"),
        &ca,
        &cert,
        &key,
    );
    robot_config.zenoh.access = Some(AccessPolicy {
        local_interfaces: vec![],
        remote_common_names: vec!["laptop".into()],
        key_space: "vantage/tb3/**".into(),
        remote_put_keys: put_keys.iter().map(|k| k.to_string()).collect(),
        remote_token_keys: token_keys.iter().map(|k| k.to_string()).collect(),
    });
    let robot = Bus::open(robot_config, "robot").await.expect("robot");
    let laptop_config = config(
        &format!("connect = [\"tls/127.0.0.1:{port}\"]"),
        &ca,
        &cert,
        &key,
    );
    let laptop = zenoh::open(vantage_bus::zenoh_config(&laptop_config.zenoh).expect("config"))
        .await
        .expect("laptop session");
    (robot, laptop)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_laptop_cannot_reach_cmd_vel_through_a_wildcard_key() {
    let dir = std::env::temp_dir().join(format!("vantage-access-wild-{}", std::process::id()));
    let (robot, laptop) = robot_and_laptop(&dir, &["vantage/tb3/next_best_view"]).await;
    let (ca, cert, key) = (
        dir.join("ca.pem"),
        dir.join("laptop.pem"),
        dir.join("laptop.key"),
    );
    let mut cmd_vel = robot.subscriber(topics::CMD_VEL).await.expect("sub");
    let mut allowed = robot.subscriber(topics::NEXT_BEST_VIEW).await.expect("sub");
    let allowed_bytes = encode(&fx::next_best_view("tb3", 1));
    // The link is up and the allowed key passes (the control: without it nothing below means
    // anything).
    assert!(
        heard_within_15_s(&laptop, &mut allowed, &allowed_bytes).await,
        "the allowed key never got through"
    );
    let twist = encode(&fx::twist("tb3", 2));
    let forbidden = [
        "vantage/tb3/cmd_vel",
        "vantage/tb3/*",
        "vantage/*/cmd_vel",
        "vantage/tb3/cmd_$*",
        "vantage/**",
        "**",
        "vantage/tb3/$*vel",
    ];
    let mut refused_by_the_laptop_side = Vec::new();
    for _ in 0..5 {
        for k in forbidden {
            if laptop.put(k, twist.clone()).await.is_err() {
                refused_by_the_laptop_side.push(k);
            }
        }
    }
    // Then the allowed key once more: everything put before it has arrived by the time it does
    // (one link, in order), so what cmd_vel has not received by then it never will.
    laptop
        .put("vantage/tb3/next_best_view", allowed_bytes.clone())
        .await
        .expect("put");
    assert!(
        allowed
            .recv_timeout(Duration::from_secs(10))
            .await
            .is_some(),
        "the allowed key stopped getting through"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut leaked = 0;
    while cmd_vel.try_recv().is_some() {
        leaked += 1;
    }
    assert_eq!(
        leaked, 0,
        "{leaked} velocity commands from the laptop reached cmd_vel (puts on {forbidden:?}; refused \
         by the laptop's own session: {refused_by_the_laptop_side:?})"
    );
    // The same puts are delivered where no policy stands in the way: a second robot session
    // without one hears the wildcard puts (so the zero above is the policy's doing).
    let open_port = free_port();
    let open = Bus::open(
        config(
            &format!("listen = [\"tls/127.0.0.1:{open_port}\"]"),
            &ca,
            &cert,
            &key,
        ),
        "open robot",
    )
    .await
    .expect("open robot");
    let mut open_cmd_vel = open.subscriber(topics::CMD_VEL).await.expect("sub");
    let mut open_allowed = open.subscriber(topics::NEXT_BEST_VIEW).await.expect("sub");
    let to_open = zenoh::open(
        vantage_bus::zenoh_config(
            &config(
                &format!("connect = [\"tls/127.0.0.1:{open_port}\"]"),
                &ca,
                &cert,
                &key,
            )
            .zenoh,
        )
        .expect("config"),
    )
    .await
    .expect("laptop session");
    assert!(
        heard_within_15_s(&to_open, &mut open_allowed, &allowed_bytes).await,
        "the open robot never heard the laptop"
    );
    to_open
        .put("vantage/tb3/*", twist.clone())
        .await
        .expect("put");
    assert!(
        open_cmd_vel
            .recv_timeout(Duration::from_secs(10))
            .await
            .is_some(),
        "a put on vantage/tb3/* does not reach cmd_vel even without a policy: the test proves nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A heartbeat of `service` with sequence number `seq`, encoded.
fn heartbeat_bytes(service: &str, seq: u64) -> Vec<u8> {
    encode(&vantage_msgs::Heartbeat {
        service: service.into(),
        ..fx::heartbeat("tb3", seq)
    })
}

/// The robot's tracker holds the robot still when a service it waits for (the mapper, say) falls
/// silent: a heartbeat from the laptop in the mapper's name must not reach it. Each service beats
/// on its own key (`vantage/tb3/health/<service>`) and the policy lets the laptop put only its own
/// services' keys; a heartbeat in another service's name on an allowed key is dropped by the
/// subscriber (its content must name the key's service).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_laptop_cannot_beat_for_a_robot_service() {
    let dir = std::env::temp_dir().join(format!("vantage-access-beat-{}", std::process::id()));
    let sampler_key = "vantage/tb3/health/sampler";
    let (robot, laptop) = robot_and_laptop(&dir, &[sampler_key]).await;
    let mut health = robot.subscriber(topics::HEALTH).await.expect("sub");
    // The laptop's own service's heartbeat passes (the control).
    let heard = put_until_heard(
        &laptop,
        sampler_key,
        &mut health,
        &heartbeat_bytes("sampler", 1),
    )
    .await;
    assert_eq!(
        heard.map(|h| h.service).as_deref(),
        Some("sampler"),
        "the laptop's own heartbeat never got through"
    );
    while health.try_recv().is_some() {}
    let before = health.stats().decode_errors;
    // The mapper's heartbeat on the mapper's key (refused by the policy), under a wildcard
    // (refused: no allowed key includes it; were it let through, the subscriber would drop and
    // count it: `*` is not the mapper) and on the sampler's key (delivered by Zenoh, dropped by the
    // subscriber).
    for (i, k) in [
        "vantage/tb3/health/mapper",
        "vantage/tb3/health/*",
        sampler_key,
    ]
    .into_iter()
    .enumerate()
    {
        laptop
            .put(k, heartbeat_bytes("mapper", 10 + i as u64))
            .await
            .expect("put");
    }
    // Then the sampler's once more: what was put before it has arrived when it does (one link).
    laptop
        .put(sampler_key, heartbeat_bytes("sampler", 2))
        .await
        .expect("put");
    let mut services = Vec::new();
    while let Some(h) = health.recv_timeout(Duration::from_secs(2)).await {
        // (a late copy of the control's seq 1 may still come)
        if h.header.seq != 1 {
            services.push((h.service, h.header.seq));
        }
    }
    assert_eq!(
        services,
        [("sampler".to_string(), 2)],
        "a heartbeat in the mapper's name reached the robot"
    );
    assert_eq!(
        health.stats().decode_errors - before,
        1,
        "the mapper's heartbeat on the sampler's key is counted as refused"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A follower token from the laptop brings it the whole map (the mapper answers every token that
/// comes): the policy lets the laptop declare its own services' follower tokens and no other —
/// not the mapper's name, not a wildcard.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_laptop_declares_only_its_own_follower_tokens() {
    let dir = std::env::temp_dir().join(format!("vantage-access-follow-{}", std::process::id()));
    let allowed_key = "vantage/tb3/follows/map/frontier";
    let (robot, laptop) =
        robot_and_laptop_with_tokens(&dir, &["vantage/tb3/next_best_view"], &[allowed_key]).await;
    let mut watch = robot.watch_followers(topics::MAP).await.expect("watch");
    // The link is up and carries the robot's declarations (its watch among them) when a put of
    // the laptop's is heard: the robot declared its watch before its subscriber.
    let mut allowed = robot.subscriber(topics::NEXT_BEST_VIEW).await.expect("sub");
    assert!(
        heard_within_15_s(
            &laptop,
            &mut allowed,
            &encode(&fx::next_best_view("tb3", 1))
        )
        .await,
        "the allowed key never got through"
    );
    let mut tokens = Vec::new();
    for k in [
        "vantage/tb3/follows/map/mapper",
        "vantage/tb3/follows/map/*",
        allowed_key,
    ] {
        tokens.push(laptop.liveliness().declare_token(k).await.expect("token"));
    }
    let mut came = Vec::new();
    while let Ok(Some(c)) = tokio::time::timeout(Duration::from_secs(3), watch.recv()).await {
        came.push(c.name);
    }
    assert_eq!(
        came,
        ["frontier"],
        "follower tokens the policy should have refused came through"
    );
    drop(tokens);
    let _ = std::fs::remove_dir_all(&dir);
}

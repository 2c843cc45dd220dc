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
    let until = Instant::now() + Duration::from_secs(15);
    while Instant::now() < until {
        session
            .put("vantage/tb3/next_best_view", bytes.to_vec())
            .await
            .expect("put");
        if sub.recv_timeout(Duration::from_millis(200)).await.is_some() {
            return true;
        }
    }
    false
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_laptop_cannot_reach_cmd_vel_through_a_wildcard_key() {
    let dir = std::env::temp_dir().join(format!("vantage-access-{}", std::process::id()));
    // One certificate named `laptop` for both ends: the robot checks the peer's name only.
    let (ca, cert, key) = certificates(&dir, "laptop");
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
        remote_put_keys: vec!["vantage/tb3/next_best_view".into()],
        remote_token_keys: vec![],
    });
    let robot = Bus::open(robot_config, "robot").await.expect("robot");
    let mut cmd_vel = robot.subscriber(topics::CMD_VEL).await.expect("sub");
    let mut allowed = robot.subscriber(topics::NEXT_BEST_VIEW).await.expect("sub");
    let laptop_config = config(
        &format!("connect = [\"tls/127.0.0.1:{port}\"]"),
        &ca,
        &cert,
        &key,
    );
    // The laptop as a plain Zenoh session with the bus's own settings: it can put on any key.
    let laptop = zenoh::open(vantage_bus::zenoh_config(&laptop_config.zenoh).expect("config"))
        .await
        .expect("laptop session");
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

//! One suite run against each transport: round trips of the big and small messages, bad bytes
//! dropped without killing the subscriber, bounded queues, liveliness, iceoryx2 domain isolation.

use std::time::{Duration, Instant};

use vantage_bus::{Bus, BusConfig, MemoryHub, Publisher, Settings, Subscriber, TransportKind};
use vantage_msgs::{fixtures as fx, topics, LocalMap, WireMessage};

const WAIT: Duration = Duration::from_secs(10);

/// Publishes `msg` every 20 ms until `sub` receives something (discovery takes a moment on real
/// transports), and returns what arrived.
async fn publish_until_received<T: WireMessage>(
    publisher: &Publisher<T>,
    sub: &mut Subscriber<T>,
    msg: &T,
) -> T {
    let start = Instant::now();
    loop {
        publisher.publish(msg).expect("publish");
        if let Some(got) = sub.recv_timeout(Duration::from_millis(20)).await {
            return got;
        }
        assert!(
            start.elapsed() < WAIT,
            "{}: nothing received on {} within {WAIT:?}",
            T::NAME,
            sub.info().key
        );
    }
}

/// Publishes `msg`'s bytes through `raw` every 20 ms until `sub` receives a message that `is_it`
/// (a raw publisher is a second port on the topic: on iceoryx2 it connects on its first sends).
async fn raw_until_received<T: WireMessage>(
    raw: &vantage_bus::RawPublisher,
    sub: &mut Subscriber<T>,
    msg: &T,
    is_it: impl Fn(&T) -> bool,
) {
    let bytes = vantage_msgs::encode(msg);
    let start = Instant::now();
    loop {
        raw.publish_bytes(&bytes).expect("raw publish");
        if sub
            .recv_timeout(Duration::from_millis(20))
            .await
            .is_some_and(|m| is_it(&m))
        {
            return;
        }
        assert!(
            start.elapsed() < WAIT,
            "the raw publisher never reached the subscriber on {}",
            sub.info().key
        );
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

fn config(toml: &str) -> BusConfig {
    Settings::builder()
        .toml(toml)
        .without_env()
        .build()
        .expect("settings")
        .bus()
        .expect("bus config")
}

/// Two zenoh peers on loopback: `a` listens, `b` connects.
fn zenoh_pair() -> (BusConfig, BusConfig) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let a = config(&format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\nlisten = [\"{ep}\"]\n"));
    let b = config(&format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\nconnect = [\"{ep}\"]\n"));
    (a, b)
}

fn iox_config(domain: &str) -> BusConfig {
    config(&format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"iceoryx2\"\n[bus.iceoryx2]\ndomain = \"{domain}\"\n"))
}

/// A domain unique to this test process; its one persistent 16-byte iceoryx2 file
/// (`<domain>_…global_mgmt`) is removed when the guard drops.
struct Domain(String);

impl Drop for Domain {
    fn drop(&mut self) {
        let prefix = format!("{}_", self.0);
        for entry in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

fn unique_domain(tag: &str) -> Domain {
    Domain(format!("vt{}_{tag}", std::process::id()))
}

/// The shared suite: every message kind round-trips, and garbage does not stop the subscriber.
async fn suite(tx: &Bus, rx: &Bus) {
    // The 10 KB local map: zero-copy over iceoryx2, codec bytes elsewhere.
    let mut map_sub = rx.subscriber(topics::LOCAL_MAP).await.expect("subscriber");
    let map_pub = tx.publisher(topics::LOCAL_MAP).await.expect("publisher");
    let map = fx::local_map("tb3", 1, 100, 100);
    assert_eq!(
        publish_until_received(&map_pub, &mut map_sub, &map).await,
        map
    );
    let small = fx::local_map("tb3", 2, 50, 50);
    map_pub.publish(&small).expect("publish");
    let got: LocalMap = loop {
        let m = map_sub.recv_timeout(WAIT).await.expect("second map");
        if m.header.seq == 2 {
            break m;
        }
    };
    assert_eq!(got, small);

    let mut scan_sub = rx.subscriber(topics::SCAN).await.expect("subscriber");
    let scan_pub = tx.publisher(topics::SCAN).await.expect("publisher");
    let scan = fx::laser_scan("tb3", 3, 360);
    assert_eq!(
        publish_until_received(&scan_pub, &mut scan_sub, &scan).await,
        scan
    );

    // A small codec-bytes topic, with garbage in between good messages.
    let mut cmd_sub = rx.subscriber(topics::CMD_VEL).await.expect("subscriber");
    let cmd_pub = tx.publisher(topics::CMD_VEL).await.expect("publisher");
    let raw = tx
        .raw_publisher(topics::CMD_VEL)
        .await
        .expect("raw publisher");
    publish_until_received(&cmd_pub, &mut cmd_sub, &fx::twist("tb3", 0)).await;
    // The raw publisher is a second port on the topic: wait until its messages arrive too (on
    // iceoryx2 it connects to the subscriber on its first sends), so the garbage below is not lost.
    let warm_up = fx::twist("tb3", 1);
    raw_until_received(&raw, &mut cmd_sub, &warm_up, |t| t.header.seq == 1).await;
    while cmd_sub.try_recv().is_some() {}
    let good = fx::twist("tb3", 99);
    let mut wrong_version = vantage_msgs::encode(&good);
    wrong_version[2] += 1;
    let before = cmd_sub.stats().decode_errors;
    for bad in [
        &b""[..],
        b"VT",
        b"\xff\x00\x13\x37random",
        &wrong_version,
        &vantage_msgs::encode(&good)[..9],
    ] {
        raw.publish_bytes(bad).expect("raw publish");
    }
    cmd_pub.publish(&good).expect("publish");
    assert_eq!(
        cmd_sub.recv_timeout(WAIT).await,
        Some(good),
        "subscriber survives garbage"
    );
    // Two publishers on one topic have no common order (iceoryx2 drains them one after the other):
    // the good message may overtake the garbage, so wait for the count instead of assuming it.
    let start = Instant::now();
    while cmd_sub.stats().decode_errors - before < 5 && start.elapsed() < WAIT {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    assert_eq!(
        cmd_sub.stats().decode_errors - before,
        5,
        "every bad message counted"
    );
    assert!(tx.stats().published >= 3 && rx.stats().decode_errors >= 5);
}

/// A heartbeat of `service` with sequence number `seq`.
fn heartbeat_of(service: &str, seq: u64) -> vantage_msgs::Heartbeat {
    vantage_msgs::Heartbeat {
        service: service.into(),
        ..fx::heartbeat("tb3", seq)
    }
}

/// Heartbeats, the topic keyed by its sender: a publisher speaks for one service and refuses
/// another's heartbeat; a subscriber hears every service; over Zenoh and in memory (the transports
/// that cross hosts or stand in for them) each service has its own key, and a heartbeat that names
/// another service than its key is dropped and counted. Over iceoryx2 (one host) they share one.
async fn sender_keyed_suite(tx: &Bus, rx: &Bus) {
    let keyed = rx.transport_of(topics::HEALTH) != TransportKind::Iceoryx2;
    let mut health = rx.subscriber(topics::HEALTH).await.expect("subscriber");
    let expected_sub_key = if keyed {
        "vantage/tb3/health/*"
    } else {
        "vantage/tb3/health"
    };
    assert_eq!(health.info().key, expected_sub_key);
    let refused = tx
        .publisher(topics::HEALTH)
        .await
        .err()
        .expect("health needs a sender");
    assert!(refused.to_string().contains("publisher_as"), "{refused}");
    let not_keyed = tx
        .publisher_as(topics::CMD_VEL, "tracker")
        .await
        .err()
        .expect("not keyed");
    assert!(not_keyed.to_string().contains("not keyed"), "{not_keyed}");
    let bad_name = tx
        .publisher_as(topics::HEALTH, "map/per")
        .await
        .err()
        .expect("bad sender");
    assert!(bad_name.to_string().contains("sender"), "{bad_name}");

    let mapper = tx
        .publisher_as(topics::HEALTH, "mapper")
        .await
        .expect("publisher");
    let expected_pub_key = if keyed {
        "vantage/tb3/health/mapper"
    } else {
        "vantage/tb3/health"
    };
    assert_eq!(mapper.info().key, expected_pub_key);
    let beat = heartbeat_of("mapper", 1);
    assert_eq!(
        publish_until_received(&mapper, &mut health, &beat).await,
        beat
    );
    let other = mapper
        .publish(&heartbeat_of("gain", 2))
        .expect_err("another's heartbeat");
    assert!(
        matches!(other, vantage_bus::PublishError::OtherSender { ref sender, .. } if sender == "gain"),
        "{other}"
    );

    // Bytes put on the key of sender `raw` (a raw publisher's): its own heartbeat passes; one in
    // the mapper's name is dropped where the key names the sender.
    let raw = tx
        .raw_publisher(topics::HEALTH)
        .await
        .expect("raw publisher");
    let own = heartbeat_of(vantage_bus::RAW_SENDER, 3);
    raw_until_received(&raw, &mut health, &own, |h| h.header.seq == 3).await;
    while health.try_recv().is_some() {}
    let before = health.stats().decode_errors;
    raw.publish_bytes(&vantage_msgs::encode(&heartbeat_of("mapper", 4)))
        .expect("raw publish");
    let last = heartbeat_of("mapper", 5);
    mapper.publish(&last).expect("publish");
    let mut heard = Vec::new();
    while let Some(h) = health.recv_timeout(Duration::from_millis(500)).await {
        // (a late copy of the warm-up's seq 3 may still come)
        if h.header.seq >= 4 {
            heard.push(h.header.seq);
        }
    }
    if keyed {
        assert_eq!(
            heard,
            [5],
            "a heartbeat in the mapper's name on another key got through"
        );
        assert_eq!(
            health.stats().decode_errors - before,
            1,
            "the refused heartbeat is counted"
        );
    } else {
        heard.sort_unstable();
        assert_eq!(heard, [4, 5], "one host: both heartbeats share the key");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn memory_round_trip_and_bad_bytes() {
    let hub = MemoryHub::new();
    let a = Bus::in_memory("tb3", "a", &hub).expect("bus");
    let b = Bus::in_memory("tb3", "b", &hub).expect("bus");
    suite(&a, &b).await;
    sender_keyed_suite(&a, &b).await;
    assert!(b
        .ports()
        .iter()
        .all(|p| p.transport == TransportKind::Memory));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zenoh_tcp_round_trip_and_bad_bytes() {
    let (ca, cb) = zenoh_pair();
    let a = Bus::open(ca, "a").await.expect("zenoh listen");
    let b = Bus::open(cb, "b").await.expect("zenoh connect");
    suite(&a, &b).await;
    sender_keyed_suite(&a, &b).await;
    assert!(b
        .ports()
        .iter()
        .all(|p| p.transport == TransportKind::Zenoh && !p.zero_copy));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn iceoryx2_round_trip_and_bad_bytes() {
    let domain = unique_domain("rt");
    let domain = &domain.0;
    let a = Bus::open(iox_config(domain), "a").await.expect("iox");
    let b = Bus::open(iox_config(domain), "b").await.expect("iox");
    suite(&a, &b).await;
    sender_keyed_suite(&a, &b).await;
    let zero_copy: Vec<_> = b
        .ports()
        .into_iter()
        .filter(|p| p.zero_copy)
        .map(|p| p.topic)
        .collect();
    assert_eq!(zero_copy, ["local_map", "scan"]);
    // Fixed-shape topics refuse raw bytes with a clear error instead of opening a mismatched service.
    let err = a
        .raw_publisher(topics::LOCAL_MAP)
        .await
        .err()
        .expect("raw on zero-copy topic");
    assert!(err.to_string().contains("fixed-shape"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn iceoryx2_domains_do_not_see_each_other() {
    let (here_guard, there_guard) = (unique_domain("robot"), unique_domain("laptop"));
    let (here, there) = (&here_guard.0, &there_guard.0);
    let tx = Bus::open(iox_config(here), "tx").await.expect("iox");
    let same = Bus::open(iox_config(here), "same").await.expect("iox");
    let other = Bus::open(iox_config(there), "other").await.expect("iox");
    let mut sub_same = same.subscriber(topics::CMD_VEL).await.expect("sub");
    let mut sub_other = other.subscriber(topics::CMD_VEL).await.expect("sub");
    let publisher = tx.publisher(topics::CMD_VEL).await.expect("pub");
    publish_until_received(&publisher, &mut sub_same, &fx::twist("tb3", 1)).await;
    for _ in 0..10 {
        publisher.publish(&fx::twist("tb3", 2)).expect("publish");
    }
    assert_eq!(
        sub_other.recv_timeout(Duration::from_millis(300)).await,
        None,
        "a message crossed iceoryx2 domains"
    );
    assert_eq!(sub_other.stats().received, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mixed_transports_per_topic() {
    let domain = unique_domain("mixed");
    let domain = &domain.0;
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let toml = |zenoh: &str| {
        format!(
            "[bus]\nrobot_id = \"tb3\"\n[bus.topics]\nlocal_map = \"iceoryx2\"\n[bus.zenoh]\n{zenoh}\n[bus.iceoryx2]\ndomain = \"{domain}\"\n"
        )
    };
    let a = Bus::open(config(&toml(&format!("listen = [\"{ep}\"]"))), "a")
        .await
        .expect("bus a");
    let b = Bus::open(config(&toml(&format!("connect = [\"{ep}\"]"))), "b")
        .await
        .expect("bus b");
    assert_eq!(a.transport_of(topics::LOCAL_MAP), TransportKind::Iceoryx2);
    assert_eq!(a.transport_of(topics::NEXT_BEST_VIEW), TransportKind::Zenoh);
    let mut map_sub = b.subscriber(topics::LOCAL_MAP).await.expect("sub");
    let mut nbv_sub = b.subscriber(topics::NEXT_BEST_VIEW).await.expect("sub");
    let map_pub = a.publisher(topics::LOCAL_MAP).await.expect("pub");
    let nbv_pub = a.publisher(topics::NEXT_BEST_VIEW).await.expect("pub");
    let map = fx::local_map("tb3", 5, 50, 50);
    let nbv = fx::next_best_view("tb3", 5);
    assert_eq!(
        publish_until_received(&map_pub, &mut map_sub, &map).await,
        map
    );
    assert_eq!(
        publish_until_received(&nbv_pub, &mut nbv_sub, &nbv).await,
        nbv
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zenoh_liveliness_tokens_come_and_go() {
    let (ca, cb) = zenoh_pair();
    let a = Bus::open(ca, "a").await.expect("bus");
    let b = Bus::open(cb, "b").await.expect("bus");
    let token = a.declare_alive("mapper").await.expect("token");
    assert_eq!(token.key(), "vantage/tb3/alive/mapper");
    let start = Instant::now();
    while b
        .alive_services(Duration::from_millis(200))
        .await
        .expect("query")
        != ["mapper"]
    {
        assert!(start.elapsed() < WAIT, "token never seen");
    }
    drop(token);
    let start = Instant::now();
    while !b
        .alive_services(Duration::from_millis(200))
        .await
        .expect("query")
        .is_empty()
    {
        assert!(start.elapsed() < WAIT, "token never withdrawn");
    }
}

/// `follower` declares itself a follower of `map` and `watcher` hears it come, then withdraws it
/// and `watcher` hears it go; a follower of another topic is not heard. The watch is declared
/// first and a message on another topic round-trips before the token: the watcher's declarations
/// reach the follower in order, so the token is declared where the watch is known.
async fn followers_come_and_go(watcher: &Bus, follower: &Bus, follower_name: &str) {
    let mut watch = watcher.watch_followers(topics::MAP).await.expect("watch");
    let mut sub = watcher.subscriber(topics::CLOCK).await.expect("sub");
    let clock = follower.publisher(topics::CLOCK).await.expect("pub");
    publish_until_received(&clock, &mut sub, &fx::clock("tb3", 1)).await;
    let _other = follower
        .declare_follower(topics::ODOM)
        .await
        .expect("token");
    let token = follower.declare_follower(topics::MAP).await.expect("token");
    assert_eq!(
        token.key(),
        format!("vantage/tb3/follows/map/{follower_name}")
    );
    let came = tokio::time::timeout(WAIT, watch.recv())
        .await
        .expect("the follower never came");
    assert_eq!(
        came,
        Some(vantage_bus::AliveChange {
            name: follower_name.into(),
            alive: true
        })
    );
    drop(token);
    let went = tokio::time::timeout(WAIT, watch.recv())
        .await
        .expect("the follower never went");
    assert_eq!(
        went,
        Some(vantage_bus::AliveChange {
            name: follower_name.into(),
            alive: false
        })
    );
    assert!(
        tokio::time::timeout(Duration::from_millis(300), watch.recv())
            .await
            .is_err(),
        "a change nobody made"
    );
    let unnamed = Bus::in_memory("tb3", "not a chunk", &MemoryHub::new()).expect("bus");
    let refused = unnamed
        .declare_follower(topics::MAP)
        .await
        .err()
        .expect("a name with spaces");
    assert!(refused.to_string().contains("follower"), "{refused}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn map_followers_come_and_go_in_memory_and_over_zenoh() {
    let hub = MemoryHub::new();
    let a = Bus::in_memory("tb3", "a", &hub).expect("bus");
    let b = Bus::in_memory("tb3", "b", &hub).expect("bus");
    followers_come_and_go(&a, &b, "b").await;
    let (ca, cb) = zenoh_pair();
    let a = Bus::open(ca, "a").await.expect("bus");
    let b = Bus::open(cb, "laptop-frontier").await.expect("bus");
    followers_come_and_go(&a, &b, "laptop-frontier").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn event_queues_are_bounded_and_state_queues_keep_the_newest() {
    let cfg =
        config("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"memory\"\nqueue_capacity = 4\n");
    let hub = MemoryHub::new();
    let bus = Bus::open_with_hub(cfg, "q", hub).await.expect("bus");
    // Events (plan requests): every message in order until the queue is full, then dropped.
    let mut sub = bus.subscriber(topics::PLAN_REQUEST).await.expect("sub");
    assert_eq!(sub.delivery(), vantage_bus::Delivery::Every);
    let publisher = bus.publisher(topics::PLAN_REQUEST).await.expect("pub");
    for seq in 0..10 {
        publisher
            .publish(&fx::plan_request("tb3", seq))
            .expect("publish");
    }
    let s = sub.stats();
    assert_eq!((s.received, s.dropped_full), (4, 6));
    let seqs: Vec<u64> = std::iter::from_fn(|| sub.try_recv())
        .map(|m| m.header.seq)
        .collect();
    assert_eq!(
        seqs,
        [0, 1, 2, 3],
        "the oldest are kept, later ones dropped"
    );
    // State (odometry): a slow subscriber reads only the newest, nothing is counted as dropped.
    let mut odom = bus.subscriber(topics::ODOM).await.expect("sub");
    assert_eq!(odom.delivery(), vantage_bus::Delivery::Latest);
    let odom_pub = bus.publisher(topics::ODOM).await.expect("pub");
    for seq in 0..10 {
        odom_pub
            .publish(&fx::odometry("tb3", seq))
            .expect("publish");
    }
    let seqs: Vec<u64> = std::iter::from_fn(|| odom.try_recv())
        .map(|m| m.header.seq)
        .collect();
    assert_eq!(
        seqs,
        [9],
        "a state subscriber must read the newest value only"
    );
    assert_eq!(odom.stats().dropped_full, 0);
    // And it waits for the next one.
    odom_pub.publish(&fx::odometry("tb3", 10)).expect("publish");
    let next = odom
        .recv_timeout(Duration::from_secs(5))
        .await
        .expect("next");
    assert_eq!(next.header.seq, 10);
}

#[tokio::test(flavor = "current_thread")]
async fn zenoh_on_a_current_thread_runtime_is_a_clear_error() {
    let (ca, _) = zenoh_pair();
    let err = Bus::open(ca, "a").await.expect_err("refused");
    assert!(err.to_string().contains("multi-threaded"), "{err}");
}

/// A TCP relay on loopback to `to` that counts every byte it forwards, both ways: what the link
/// between two peers carries (frames, batches, keep-alives).
async fn counting_relay(to: u16) -> (u16, std::sync::Arc<std::sync::atomic::AtomicU64>) {
    use std::sync::atomic::{AtomicU64, Ordering};
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    async fn forward(
        mut from: tokio::net::tcp::OwnedReadHalf,
        mut to: tokio::net::tcp::OwnedWriteHalf,
        counted: std::sync::Arc<AtomicU64>,
    ) {
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n @ 1..) = from.read(&mut buf).await {
            counted.fetch_add(n as u64, Ordering::Relaxed);
            if to.write_all(&buf[..n]).await.is_err() {
                return;
            }
        }
    }
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("relay bind");
    let port = listener.local_addr().expect("relay addr").port();
    let counted = std::sync::Arc::new(AtomicU64::new(0));
    let c = counted.clone();
    tokio::spawn(async move {
        while let Ok((inbound, _)) = listener.accept().await {
            let Ok(outbound) = tokio::net::TcpStream::connect(("127.0.0.1", to)).await else {
                continue;
            };
            let (ri, wi) = inbound.into_split();
            let (ro, wo) = outbound.into_split();
            tokio::spawn(forward(ri, wo, c.clone()));
            tokio::spawn(forward(ro, wi, c.clone()));
        }
    });
    (port, counted)
}

/// A 1000² map at 0.05 m a third explored, as a building's map is mid-run: unknown around a
/// 600 × 560 block of free rooms, walls every 40 cells with doors, 1 % scattered obstacles.
fn explored_map() -> vantage_msgs::OccupancyGrid {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut m = fx::occupancy_grid("tb3", 1);
    let (w, h) = (1000usize, 1000usize);
    m.info.width = w as u32;
    m.info.height = h as u32;
    m.data = vec![-1; w * h];
    for y in 200..760 {
        for x in 150..750 {
            let wall = (x % 40 == 0 && y % 40 > 8) || (y % 40 == 0 && x % 40 > 8);
            m.data[y * w + x] = if wall || rng.gen_bool(0.01) { 100 } else { 0 };
        }
    }
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zenoh_compression_cuts_a_whole_maps_bytes_on_the_link() {
    let map = explored_map();
    let encoded = vantage_msgs::encode(&map).len() as u64;
    let maps = 8u64;
    let mut carried = Vec::new();
    // Off at both ends, on at both, and on at one end only, either one (a peer that does not ask
    // for it, such as an rmw_zenoh router as shipped: the link comes up uncompressed).
    for (robot_asks, laptop_asks) in [(false, false), (true, true), (true, false), (false, true)] {
        let compression = robot_asks && laptop_asks;
        let port = free_port();
        let (relay, counted) = counting_relay(port).await;
        let cfg = |endpoints: String, asks: bool| {
            config(&format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\n{endpoints}\ncompression = {asks}\n"))
        };
        let a = Bus::open(
            cfg(format!("listen = [\"tcp/127.0.0.1:{port}\"]"), robot_asks),
            "robot",
        )
        .await
        .expect("zenoh listen");
        let b = Bus::open(
            cfg(
                format!("connect = [\"tcp/127.0.0.1:{relay}\"]"),
                laptop_asks,
            ),
            "laptop",
        )
        .await
        .expect("zenoh connect through the relay");
        let mut sub = b.subscriber(topics::MAP).await.expect("sub");
        let publisher = a.publisher(topics::MAP).await.expect("pub");
        assert_eq!(
            publish_until_received(&publisher, &mut sub, &map).await,
            map
        );
        tokio::time::sleep(Duration::from_millis(300)).await;
        while sub.try_recv().is_some() {}
        let before = counted.load(std::sync::atomic::Ordering::Relaxed);
        for seq in 0..maps {
            let mut m = map.clone();
            m.header.seq = 100 + seq;
            publisher.publish(&m).expect("publish");
            let got = sub.recv_timeout(WAIT).await.expect("the map over the link");
            assert_eq!(got, m, "compression {compression}: the map arrives whole");
        }
        carried.push(counted.load(std::sync::atomic::Ordering::Relaxed) - before);
    }
    eprintln!(
        "zenoh link, {maps} whole maps of {encoded} B: {} B uncompressed, {} B with compression ({:.1}× less), {} B and {} B with it asked for by the listener or the connector only",
        carried[0],
        carried[1],
        carried[0] as f64 / carried[1] as f64,
        carried[2],
        carried[3]
    );
    assert!(
        carried[0] >= maps * encoded,
        "uncompressed, the link carries every byte: {} < {}",
        carried[0],
        maps * encoded
    );
    assert!(
        carried[1] * 5 < carried[0],
        "compression should cut a mostly-unknown map's bytes well over 5×: {carried:?}"
    );
    assert!(
        carried[2] >= maps * encoded && carried[3] >= maps * encoded,
        "asked for at one end only, the link is uncompressed: {carried:?}"
    );
}

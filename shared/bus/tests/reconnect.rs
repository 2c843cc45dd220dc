//! A peer that reconnects while its old TLS link to us is still closing is heard again on its
//! first redial, on the right keys — the scene of the two Zenoh patches in `third_party/`.
//!
//! `a` listens on TLS, `b` dials it through a relay on loopback; `a` streams large local maps to
//! `b`, `b` streams odometry to `a`. The relay then stalls the connection (stops reading both ways,
//! keeps both sockets open), as a cut Wi-Fi link does: `a`'s socket fills, its lease expires first
//! and its close blocks in the TLS flush for as long as the relay holds it (here: until the test
//! ends); `b`'s lease expires later and it redials through a new relay connection.
//!
//! What it catches: upstream `zenoh-link-tls` dropped links under this two-way traffic (3–7 relay
//! connections per run, "handshake not complete"). What it does not: without the
//! `zenoh-transport` patch `b`'s first redial still gets through, about 1 s later and with
//! "Unknown subscriber" routing errors in `a`'s log (`b`'s link joined the dying transport and
//! recovered when that failed); the evidence for that patch is the robot/laptop partition test
//! (`tests/runtime.rs`), see `third_party/zenoh-transport/VANTAGE_PATCH.md`.
//!
//! A second test is the scene of the patch's second change (a failed link fails its transport):
//! two peers that dial each other, one of which expires the whole transport while the other
//! still holds one of its two links (eclipse-zenoh/zenoh issue 2806).

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

mod common;

use common::{certificates, config, free_port};
use vantage_bus::{Bus, Subscriber};
use vantage_msgs::{fixtures as fx, topics, WireMessage};

/// A TCP relay on loopback: each connection it accepts is passed on to `upstream`, until
/// [`Relay::stall`] — then the connections open at that moment stop moving bytes either way
/// (sockets kept open, nothing read), while later connections pass as before.
struct Relay {
    port: u16,
    /// Connections numbered below this one are stalled.
    stall_below: Arc<AtomicU64>,
    accepted: Arc<AtomicU64>,
    /// Connections passed on to `upstream` (accepted ones whose upstream connect succeeded).
    connected: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
}

impl Relay {
    fn start(upstream: u16) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").expect("relay bind");
        let port = listener.local_addr().expect("addr").port();
        listener.set_nonblocking(true).expect("nonblocking");
        let stall_below = Arc::new(AtomicU64::new(0));
        let accepted = Arc::new(AtomicU64::new(0));
        let connected = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, a, c, st) = (
            stall_below.clone(),
            accepted.clone(),
            connected.clone(),
            stop.clone(),
        );
        std::thread::spawn(move || {
            while !st.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((down, _)) => {
                        let n = a.fetch_add(1, Ordering::Relaxed);
                        let Ok(up) = TcpStream::connect(("127.0.0.1", upstream)) else {
                            continue;
                        };
                        c.fetch_add(1, Ordering::Relaxed);
                        for (from, to) in [
                            (
                                down.try_clone().expect("clone"),
                                up.try_clone().expect("clone"),
                            ),
                            (up, down),
                        ] {
                            let (s, st) = (s.clone(), st.clone());
                            std::thread::spawn(move || pump(from, to, n, &s, &st));
                        }
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
        });
        Self {
            port,
            stall_below,
            accepted,
            connected,
            stop,
        }
    }

    /// Stalls every connection accepted so far.
    fn stall(&self) {
        self.stall_below
            .store(self.accepted.load(Ordering::Relaxed), Ordering::Relaxed);
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Copies `from` → `to` while connection `n` is not stalled; once stalled, holds both sockets
/// without reading until the relay stops.
fn pump(
    mut from: TcpStream,
    mut to: TcpStream,
    n: u64,
    stall_below: &AtomicU64,
    stop: &AtomicBool,
) {
    from.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let mut buf = vec![0u8; 64 * 1024];
    while !stop.load(Ordering::Relaxed) {
        if n < stall_below.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        match from.read(&mut buf) {
            Ok(0) => break,
            Ok(k) => {
                if to.write_all(&buf[..k]).is_err() {
                    break;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => break,
        }
    }
    let _ = to.shutdown(Shutdown::Both);
}

/// Receives up to `want` messages within `timeout`: how many, and the last one's sequence number.
async fn hear<T: WireMessage>(
    sub: &mut Subscriber<T>,
    want: usize,
    timeout: Duration,
) -> (usize, Option<u64>) {
    let until = Instant::now() + timeout;
    let (mut n, mut last) = (0, None);
    while n < want && Instant::now() < until {
        if let Some(o) = sub.recv_timeout(Duration::from_millis(100)).await {
            n += 1;
            last = Some(o.header().seq);
        }
    }
    (n, last)
}

/// Publishes a numbered message made by `make` every 20 ms until `on` is cleared.
fn stream<T: WireMessage>(
    publisher: vantage_bus::Publisher<T>,
    make: fn(&str, u64) -> T,
    on: Arc<AtomicBool>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut seq = 0;
        while on.load(Ordering::Relaxed) {
            publisher.publish_or_count(&make("tb3", seq));
            seq += 1;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
}

/// One test at a time: both time leases of 1 s, and Zenoh's runtimes are shared by every session
/// of the process (one test's 20 MB/s of maps would delay the other's keep-alives).
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_peer_redialling_while_the_old_link_still_closes_is_heard_again() {
    let _one = ONE_AT_A_TIME.lock().await;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
    let dir = std::env::temp_dir().join(format!("vantage-reconnect-{}", std::process::id()));
    let (ca, cert, key) = certificates(&dir, "node");
    let a_port = free_port();
    let relay = Relay::start(a_port);
    let a = Bus::open(
        config(
            &format!("listen = [\"tls/127.0.0.1:{a_port}\"]"),
            3.0,
            &ca,
            &cert,
            &key,
        ),
        "a",
    )
    .await
    .expect("a listens");
    let b = Bus::open(
        config(
            &format!("connect = [\"tls/127.0.0.1:{}\"]", relay.port),
            1.0,
            &ca,
            &cert,
            &key,
        ),
        "b",
    )
    .await
    .expect("b dials through the relay");

    // a → b: 1 MB local maps, as fast as they go (they fill the stalled socket).
    let maps_out = a.publisher(topics::LOCAL_MAP).await.expect("pub");
    let _maps_in = b.subscriber(topics::LOCAL_MAP).await.expect("sub");
    // b → a: odometry, numbered.
    let odom_out = b.publisher(topics::ODOM).await.expect("pub");
    let mut odom_in = a.subscriber(topics::ODOM).await.expect("sub");
    let odom_on = Arc::new(AtomicBool::new(true));
    let odom_task = {
        let on = odom_on.clone();
        tokio::spawn(async move {
            let mut seq = 0;
            while on.load(Ordering::Relaxed) {
                odom_out.publish_or_count(&fx::odometry("tb3", seq));
                seq += 1;
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        })
    };
    // Odometry flows (the TLS handshake is long done) before any map is sent.
    let (n, before) = hear(&mut odom_in, 20, Duration::from_secs(10)).await;
    assert_eq!(n, 20, "no odometry before the cut");
    let maps_on = Arc::new(AtomicBool::new(true));
    let map_task = {
        let on = maps_on.clone();
        tokio::spawn(async move {
            let map = fx::local_map("tb3", 0, 1000, 1000);
            while on.load(Ordering::Relaxed) {
                maps_out.publish_or_count(&map);
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
    };
    tokio::time::sleep(Duration::from_millis(500)).await;
    let dials_before = relay.accepted.load(Ordering::Relaxed);
    assert_eq!(dials_before, 1, "the link dropped before the cut");
    relay.stall();
    let t_stall = Instant::now();
    // The newest odometry that got through before the cut (what was in flight lands within a few
    // milliseconds; a's lease is 1 s).
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut last_before = before.unwrap_or(0);
    while let Some(o) = odom_in.try_recv() {
        last_before = last_before.max(o.header.seq);
    }
    // a's maps (20 MB/s) fill the stalled connection. a drops the link first (after b's lease,
    // 1 s) and its close blocks in the flush; then a stops sending maps, so that b's next link
    // carries only odometry; b drops the link after a's lease (3 s) and redials.
    tokio::time::sleep(Duration::from_millis(1200)).await;
    maps_on.store(false, Ordering::Relaxed);
    let _ = map_task.await;
    // The first odometry sent after the cut.
    let first_after = loop {
        match odom_in.recv_timeout(Duration::from_secs(20)).await {
            Some(o) if o.header.seq > last_before => break Some(o.header.seq),
            Some(_) => continue,
            None => break None,
        }
    };
    let heard_after_s = t_stall.elapsed().as_secs_f64();
    let dials_when_heard = relay.accepted.load(Ordering::Relaxed);
    let (n, after) = hear(&mut odom_in, 19, Duration::from_secs(10)).await;
    odom_on.store(false, Ordering::Relaxed);
    let _ = odom_task.await;
    assert!(
        first_after.is_some(),
        "a never heard b again ({dials_when_heard} relay connections)"
    );
    // b is heard on its first redial: no link dropped on the way (upstream's TLS link raced its
    // reader against its writer and dropped links under this traffic, 3–7 dials per run).
    assert_eq!(
        dials_when_heard,
        dials_before + 1,
        "a heard b again {heard_after_s:.1} s after the cut, on relay connection \
         {dials_when_heard}: links dropped and were redialled"
    );
    assert_eq!(n, 19, "odometry stopped again after the redial");
    assert!(after > first_after, "old messages, not new ones");
    assert_eq!(
        odom_in.stats().decode_errors,
        0,
        "messages on the wrong key"
    );
    println!(
        "a heard b again {heard_after_s:.2} s after the cut, on b's first redial (leases 1 s / 3 s)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two peers that dial each other (as Vantage's robot and laptop services do), so their transport
/// has two links, each through its own relay: `a`'s link to `b` through `to_b`, `b`'s to `a`
/// through `to_a`. `a` waits 1 s for `b` before dropping a link, `b` waits 10 s for `a`. The
/// relays stall the links open at 0 s (`to_b`) and at 6 s (`to_a`); connections made later pass.
///
/// Upstream, `a` loses both links by 7 s and with them its transport, and redials (every 1–4 s);
/// `b` loses `a`'s link at 10 s and its own at 16 s. A redial of `a`'s between 10 and 16 s was
/// *added to `b`'s surviving transport* while `a` took it for a new one (zenoh issue 2806): `b`
/// never declared itself to `a` again, and from then on `a` heard nothing of `b` — neither its
/// messages nor its liveliness token — while `b` still heard `a` (5 runs of 5 before the patch:
/// "b → a 0 of 20; alive seen by a [\"a\"]").
///
/// With the patch the first expiry (`a`'s of its link, at 1 s) already ends `a`'s whole transport,
/// its other link closed with it, and `b` follows when it sees that link end; both redial afresh,
/// the 6 s stall cuts whatever runs through `to_a` then, and so on. The test asserts the end state
/// either way: after 18 s, both redialled through the relays and each hears the other (5 of 5).
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn mutual_dialers_are_heard_both_ways_after_one_side_alone_expired_their_transport() {
    let _one = ONE_AT_A_TIME.lock().await;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
    let dir = std::env::temp_dir().join(format!("vantage-mutual-{}", std::process::id()));
    let (ca, cert, key) = certificates(&dir, "node");
    let (a_port, b_port) = (free_port(), free_port());
    let (to_a, to_b) = (Relay::start(a_port), Relay::start(b_port));
    let endpoints = |listen: u16, connect: u16| {
        format!("listen = [\"tls/127.0.0.1:{listen}\"]\nconnect = [\"tls/127.0.0.1:{connect}\"]")
    };
    // lease_s is how long the *other* side waits for this one.
    let a = Bus::open(
        config(&endpoints(a_port, to_b.port), 10.0, &ca, &cert, &key),
        "a",
    )
    .await
    .expect("a");
    let b = Bus::open(
        config(&endpoints(b_port, to_a.port), 1.0, &ca, &cert, &key),
        "b",
    )
    .await
    .expect("b");
    let _a_alive = a.declare_alive("a").await.expect("token");
    let _b_alive = b.declare_alive("b").await.expect("token");
    let mut at_b = b.subscriber(topics::ODOM).await.expect("sub");
    let mut at_a = a.subscriber(topics::CMD_VEL).await.expect("sub");
    let on = Arc::new(AtomicBool::new(true));
    let a_task = stream(
        a.publisher(topics::ODOM).await.expect("pub"),
        fx::odometry,
        on.clone(),
    );
    let b_task = stream(
        b.publisher(topics::CMD_VEL).await.expect("pub"),
        fx::twist,
        on.clone(),
    );
    assert_eq!(
        hear(&mut at_b, 20, Duration::from_secs(10)).await.0,
        20,
        "a → b before the cut"
    );
    assert_eq!(
        hear(&mut at_a, 20, Duration::from_secs(10)).await.0,
        20,
        "b → a before the cut"
    );
    // Both links up: a connection through each relay that reached its peer (the first dial of
    // whichever peer opened first found no listener behind its relay; it dials again 1 s later),
    // and the handshake on it done.
    let until = Instant::now() + Duration::from_secs(10);
    while to_a.connected.load(Ordering::Relaxed) == 0 || to_b.connected.load(Ordering::Relaxed) == 0
    {
        assert!(Instant::now() < until, "the peers did not dial each other");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let dials_before = (
        to_a.accepted.load(Ordering::Relaxed),
        to_b.accepted.load(Ordering::Relaxed),
    );
    let t_cut = Instant::now();
    to_b.stall();
    tokio::time::sleep(Duration::from_secs(6)).await;
    to_a.stall();
    // Past b's expiry of its own link (16 s) and a redial or two after it.
    tokio::time::sleep_until((t_cut + Duration::from_secs(18)).into()).await;
    // What either side receives from now on was sent after every old link was gone.
    while at_b.try_recv().is_some() {}
    while at_a.try_recv().is_some() {}
    let (to_b_n, _) = hear(&mut at_b, 20, Duration::from_secs(15)).await;
    let (to_a_n, _) = hear(&mut at_a, 20, Duration::from_secs(15)).await;
    // Each sees the other's liveliness token.
    let seen_by_a = a
        .alive_services(Duration::from_secs(2))
        .await
        .expect("a asks");
    let seen_by_b = b
        .alive_services(Duration::from_secs(2))
        .await
        .expect("b asks");
    on.store(false, Ordering::Relaxed);
    let _ = tokio::join!(a_task, b_task);
    let dials = (
        to_a.accepted.load(Ordering::Relaxed),
        to_b.accepted.load(Ordering::Relaxed),
    );
    let report = format!(
        "after the cut: a → b {to_b_n} of 20, b → a {to_a_n} of 20; alive seen by a {seen_by_a:?}, by b {seen_by_b:?}; relay connections to a / to b: {} / {} before the cut, {} / {} at the end",
        dials_before.0, dials_before.1, dials.0, dials.1
    );
    println!("{report}");
    assert!(
        dials.0 > dials_before.0 && dials.1 > dials_before.1,
        "no redial went through a relay: {report}"
    );
    assert_eq!(
        to_b_n, 20,
        "a is not heard by b (a split transport): {report}"
    );
    assert_eq!(to_a_n, 20, "b is not heard by a: {report}");
    assert!(
        seen_by_a.iter().any(|s| s == "b"),
        "a does not see b's token: {report}"
    );
    assert!(
        seen_by_b.iter().any(|s| s == "a"),
        "b does not see a's token: {report}"
    );
    assert_eq!(
        at_b.stats().decode_errors + at_a.stats().decode_errors,
        0,
        "messages on the wrong key: {report}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

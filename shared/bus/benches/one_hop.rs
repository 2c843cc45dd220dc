//! One hop of a 10 KB local map (100 × 100 cells) over iceoryx2 (event wake and busy-poll) and
//! over Zenoh TCP loopback, through the vantage-bus API: publish → subscriber's queue → received.
//!
//! Receivers park in `Subscriber::blocking_recv` (the normal case), except in the
//! "spin recv" variant, where the receiving thread also busy-polls the queue, so the number shows
//! the transport without the thread wake-up.
//!
//! Prints p50 / p99 / max over `VANTAGE_BENCH_HOPS` hops (default 5000) per transport, then runs
//! the same hop under criterion. `cargo bench -p vantage-bus --bench one_hop`.

// criterion_group! generates an undocumented pub fn.
#![allow(missing_docs)]

use std::time::{Duration, Instant};

use criterion::{criterion_group, Criterion};
use vantage_bus::FixedShape;
use vantage_bus::{Bus, BusConfig, Publisher, Settings, Subscriber};
use vantage_msgs::{fixtures, topics, LocalMap};

struct Hop {
    name: &'static str,
    // Held so the transports stay open while measuring.
    _buses: (Bus, Bus),
    publisher: Publisher<LocalMap>,
    subscriber: Subscriber<LocalMap>,
    map: LocalMap,
    /// Receive by spinning on `try_recv` instead of parking in `blocking_recv`.
    spin_recv: bool,
}

impl Hop {
    fn once(&mut self) -> Duration {
        let t0 = Instant::now();
        self.publisher.publish(&self.map).expect("publish");
        if self.spin_recv {
            while self.subscriber.try_recv().is_none() {
                std::hint::spin_loop();
            }
        } else {
            self.subscriber.blocking_recv().expect("receive");
        }
        t0.elapsed()
    }
}

fn config(toml: &str) -> BusConfig {
    Settings::builder()
        .toml(toml)
        .without_env()
        .build()
        .and_then(|s| s.bus())
        .expect("config")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

fn open(rt: &tokio::runtime::Runtime, name: &'static str, a: BusConfig, b: BusConfig) -> Hop {
    rt.block_on(async {
        let tx = Bus::open(a, "bench-tx").await.expect("open tx");
        let rx = Bus::open(b, "bench-rx").await.expect("open rx");
        let mut subscriber = rx.subscriber(topics::LOCAL_MAP).await.expect("subscriber");
        let publisher = tx.publisher(topics::LOCAL_MAP).await.expect("publisher");
        let map = fixtures::local_map("bench", 0, 100, 100);
        // Wait for discovery, then drain.
        let start = Instant::now();
        loop {
            publisher.publish(&map).expect("publish");
            if subscriber
                .recv_timeout(Duration::from_millis(20))
                .await
                .is_some()
            {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "{name}: no connection"
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        while subscriber.try_recv().is_some() {}
        Hop {
            name,
            _buses: (tx, rx),
            publisher,
            subscriber,
            map,
            spin_recv: false,
        }
    })
}

fn iox(rt: &tokio::runtime::Runtime, name: &'static str, wake: &str) -> Hop {
    let c = config(&format!(
        "[bus]\nrobot_id = \"bench\"\ndefault_transport = \"iceoryx2\"\n[bus.iceoryx2]\ndomain = \"vbench{}\"\nwake = \"{wake}\"\n",
        std::process::id()
    ));
    open(rt, name, c.clone(), c)
}

fn zenoh(rt: &tokio::runtime::Runtime) -> Hop {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let a = config(&format!(
        "[bus]\nrobot_id = \"bench\"\n[bus.zenoh]\nlisten = [\"{ep}\"]\n"
    ));
    let b = config(&format!(
        "[bus]\nrobot_id = \"bench\"\n[bus.zenoh]\nconnect = [\"{ep}\"]\n"
    ));
    open(rt, "zenoh tcp loopback", a, b)
}

fn percentiles(hop: &mut Hop, n: usize) {
    for _ in 0..n / 10 {
        hop.once();
    }
    let mut t: Vec<Duration> = (0..n).map(|_| hop.once()).collect();
    t.sort_unstable();
    let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize].as_secs_f64() * 1e6;
    println!(
        "one hop, 10 KB local map, {:<26} n={n:<6} p50 {:>8.1} µs   p99 {:>8.1} µs   max {:>9.1} µs",
        hop.name,
        at(0.5),
        at(0.99),
        at(1.0)
    );
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime")
}

fn bench(c: &mut Criterion) {
    let rt = runtime();
    let n: usize = std::env::var("VANTAGE_BENCH_HOPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5000);
    let mut group = c.benchmark_group("one_hop_local_map_10KB");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for make in [
        (|rt: &tokio::runtime::Runtime| iox(rt, "iceoryx2 event wake", "event"))
            as fn(&tokio::runtime::Runtime) -> Hop,
        |rt| iox(rt, "iceoryx2 busy-poll", "spin"),
        |rt| Hop {
            spin_recv: true,
            ..iox(rt, "iceoryx2 busy-poll, spin recv", "spin")
        },
        zenoh,
    ] {
        let mut hop = make(&rt);
        percentiles(&mut hop, n);
        group.bench_function(hop.name, |b| {
            b.iter_custom(|iters| (0..iters).map(|_| hop.once()).sum())
        });
    }
    group.finish();

    // The same 10 KB map without a transport: what the conversions alone cost.
    let map = fixtures::local_map("bench", 0, 100, 100);
    let mut group = c.benchmark_group("local_map_10KB_conversion");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2));
    group.bench_function("to_fixed + from_fixed (iceoryx2 zero-copy topics)", |b| {
        b.iter(|| LocalMap::from_fixed(&map.to_fixed().expect("fits")).expect("valid"))
    });
    group.bench_function("encode + decode (zenoh and slice topics)", |b| {
        b.iter(|| vantage_msgs::decode::<LocalMap>(&vantage_msgs::encode(&map)).expect("valid"))
    });
    group.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    // Remove this process's persistent 16-byte iceoryx2 file.
    let prefix = format!("vbench{}_", std::process::id());
    for e in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        if e.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

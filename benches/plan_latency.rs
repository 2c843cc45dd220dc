//! End-to-end local plan latency through the services: a local map is published (as the cropper
//! does) → sampler (Uniform, N = 10) → `candidates` → gain (ray casting) → `next_best_view` at a
//! subscriber standing in for the tracker. p50 / p99 over a fixed number of plans, for three bus
//! layouts on this host:
//!
//! * `memory`  — the in-process hub (the services' own cost, no transport);
//! * `zenoh`   — every topic over Zenoh, TCP loopback, each service its own session;
//! * `mixed`   — `local_map`, `candidates` and `next_best_view` over iceoryx2 (event wake-up), the
//!   rest over Zenoh: the single-host deploy file's layout.
//!
//! Each service has its own bus (its own Zenoh session / iceoryx2 node) as in separate processes;
//! they share this process's tokio runtime. Run: `cargo bench -p vantage --bench plan_latency`.

use std::time::{Duration, Instant};

use vantage_bus::{run_service, shutdown_channel, Bus, BusConfig, MemoryHub};
use vantage_core::encoding::LocalMap as CoreLocal;
use vantage_core::{Cell, GridPose};
use vantage_gain as gain;
use vantage_msgs::{frames, topics, Header, Stamp};
use vantage_runtime::{convert, settings};
use vantage_sampler as sampler;

const PLANS: usize = 400;

fn bus_config(layout: &str, port: u16, connect: &[u16], domain: &str) -> BusConfig {
    let topics = if layout == "mixed" {
        "local_map = \"iceoryx2\"\ncandidates = \"iceoryx2\"\nnext_best_view = \"iceoryx2\"\n"
    } else {
        ""
    };
    let eps = |ps: &[u16]| {
        ps.iter()
            .map(|p| format!("\"tcp/127.0.0.1:{p}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = format!(
        "[bus]\nrobot_id = \"bench\"\ndefault_transport = \"zenoh\"\n[bus.topics]\n{topics}[bus.zenoh]\nlisten = [\"tcp/127.0.0.1:{port}\"]\nconnect = [{}]\n[bus.iceoryx2]\ndomain = \"{domain}\"\n",
        eps(connect)
    );
    settings::from_toml(&text)
        .expect("settings")
        .bus()
        .expect("bus")
}

async fn run_layout(layout: &str, base: u16) -> Vec<f64> {
    let s = settings::from_toml("").expect("settings");
    let hub = MemoryHub::new();
    let domain = format!("vbench{}", std::process::id());
    let ports = [base, base + 1, base + 2];
    let open = |i: usize, name: &'static str| {
        let hub = hub.clone();
        let others: Vec<u16> = ports.iter().copied().filter(|p| *p != ports[i]).collect();
        let cfg = bus_config(layout, ports[i], &others, &domain);
        async move {
            if layout == "memory" {
                Bus::in_memory("bench", name, &hub).expect("bus")
            } else {
                Bus::open(cfg, name).await.expect("bus")
            }
        }
    };
    let (trigger, shutdown) = shutdown_channel();
    let sampler_bus = open(0, "sampler").await;
    let gain_bus = open(1, "gain").await;
    let driver = open(2, "driver").await;
    tokio::spawn(run_service(
        sampler::SamplerService::from_settings(&s).expect("sampler"),
        sampler_bus,
        shutdown.clone(),
    ));
    tokio::spawn(run_service(
        gain::GainService::from_settings(&s).expect("gain"),
        gain_bus,
        shutdown,
    ));
    let map_pub = driver.publisher(topics::MAP).await.expect("pub");
    let local_pub = driver.publisher(topics::LOCAL_MAP).await.expect("pub");
    let mut nbvs = driver
        .subscriber(topics::NEXT_BEST_VIEW)
        .await
        .expect("sub");
    tokio::time::sleep(Duration::from_secs(2)).await;

    // A 20 m map: known free 10 m square around the robot, unknown beyond.
    let mut grid =
        vantage_core::OccupancyGrid::new(100, 100, 0.2, nalgebra::Point2::origin(), Cell::Unknown);
    for x in 25..75 {
        for y in 25..75 {
            grid.set(
                x,
                y,
                if x == 60 && y > 40 {
                    Cell::Occupied
                } else {
                    Cell::Free
                },
            );
        }
    }
    let map = convert::grid_to_msg(&grid, "bench", 1, 0.0);
    let pose = GridPose::new(nalgebra::Point2::new(50.0, 50.0), 0.3);
    let local = CoreLocal::crop(&grid, &pose, 50);
    let mut lat = Vec::with_capacity(PLANS);
    for k in 0..(PLANS + 20) as u64 {
        map_pub.publish(&map).expect("map");
        if k == 0 {
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        let h = Header::new("bench", k + 1, Stamp::sim(0.0), frames::MAP);
        let msg = convert::local_to_msg(&local, h, 1, grid.map_pose_from_grid(&pose), true);
        let t0 = Instant::now();
        local_pub.publish(&msg).expect("local");
        loop {
            match nbvs.recv_timeout(Duration::from_secs(5)).await {
                Some(n) if n.plan_seq == k + 1 => break,
                Some(_) => continue,
                None => panic!("{layout}: no next-best view for plan {}", k + 1),
            }
        }
        if k >= 20 {
            lat.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    trigger.trigger();
    tokio::time::sleep(Duration::from_millis(300)).await;
    lat
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    println!("local map published → next-best view at the tracker, Uniform N = 10, ray-cast gain, {PLANS} plans");
    for (layout, base) in [("memory", 0u16), ("zenoh", 27450), ("mixed", 27460)] {
        let mut lat = rt.block_on(run_layout(layout, base));
        println!(
            "{layout:>7}: p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
            pct(&mut lat, 0.5),
            pct(&mut lat, 0.99),
            pct(&mut lat, 1.0)
        );
    }
}

//! The seven services in one process over the in-memory bus explore a small maze to the end. Each
//! service's own decisions are unit-tested in its crate; `tests/runtime.rs` runs them as processes.

use std::time::Duration;

use vantage_bus::{run_service, shutdown_channel, Bus, MemoryHub, Settings};
use vantage_msgs::topics;
use vantage_runtime::settings;
use {
    vantage_cropper as cropper, vantage_frontier as frontier, vantage_gain as gain,
    vantage_mapper as mapper, vantage_sampler as sampler, vantage_sim_bridge as sim_bridge,
    vantage_tracker as tracker,
};

fn test_settings(extra: &str) -> Settings {
    settings::from_toml(&format!(
        r#"
[sim_bridge]
world = "maze"
seed = 5
size_m = 12.0
real_time_factor = 40.0
[mapper]
width_m = 12.0
height_m = 12.0
snapshot_path = ""
[tracker]
startup_grace_s = 0.2
{extra}
"#
    ))
    .expect("settings")
}

async fn start_all(
    hub: &MemoryHub,
    s: &Settings,
) -> Vec<tokio::task::JoinHandle<Result<(), vantage_bus::ServiceError>>> {
    let (trigger, shutdown) = shutdown_channel();
    std::mem::forget(trigger);
    let bus = |n: &str| Bus::in_memory("tb3", n, hub).expect("bus");
    vec![
        tokio::spawn(run_service(
            sim_bridge::SimBridge::from_settings(s).expect("sim"),
            bus("sim-bridge"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            mapper::Mapper::from_settings(s).expect("mapper"),
            bus("mapper"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            cropper::Cropper::from_settings(s).expect("cropper"),
            bus("cropper"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            sampler::SamplerService::from_settings(s).expect("sampler"),
            bus("sampler"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            gain::GainService::from_settings(s).expect("gain"),
            bus("gain"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            frontier::Frontier::from_settings(s).expect("frontier"),
            bus("frontier"),
            shutdown.clone(),
        )),
        tokio::spawn(run_service(
            tracker::Tracker::from_settings(s).expect("tracker"),
            bus("tracker"),
            shutdown,
        )),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn seven_services_explore_a_small_maze_in_memory() {
    let hub = MemoryHub::new();
    let s = test_settings("");
    let sim = sim_bridge::SimBridgeConfig::from_settings(&s).expect("cfg");
    let (world, start) = sim.world.load().expect("world");
    let explorable = world.explorable_area(&start);
    let watcher = Bus::in_memory("tb3", "test", &hub).expect("bus");
    let mut paths = watcher.subscriber(topics::GLOBAL_PATH).await.expect("sub");
    let mut maps = vantage_runtime::map_stream::MapStream::subscribe(&watcher)
        .await
        .expect("sub");
    let tasks = start_all(&hub, &s).await;
    let mut last_known = 0;
    let done = tokio::time::timeout(Duration::from_secs(240), async {
        loop {
            tokio::select! {
                p = paths.recv() => if p.expect("path").poses.is_empty() { break },
                m = maps.recv() => last_known = vantage_runtime::convert::known_cells(&m.expect("map")),
            }
        }
    })
    .await;
    while let Some(m) = maps.try_recv() {
        last_known = vantage_runtime::convert::known_cells(&m);
    }
    let frac = last_known as f64 / explorable as f64;
    assert!(
        done.is_ok(),
        "exploration did not complete in time ({:.1} % explored)",
        100.0 * frac
    );
    assert!(frac >= 0.95, "explored only {:.1} %", 100.0 * frac);
    for t in &tasks {
        assert!(!t.is_finished(), "a service stopped");
    }
}

/// The same seven services with a TurtleBot3 Burger: a differential-drive disc of 0.105 m with a
/// 360° lidar. The sampler, the gain and the frontier planner plan on its configuration space, the
/// tracker drives it as a unicycle, the sim bridge moves it as one and refuses any step whose disc
/// would overlap a wall. The run must complete with the body always clear of the walls by more than
/// its radius (a step the sim bridge refused would leave it exactly at the radius), and no sideways
/// motion in the odometry.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_differential_burger_explores_a_small_maze_in_memory_with_its_body_clear_of_the_walls() {
    let hub = MemoryHub::new();
    let s = test_settings("[robot]\nprofile = \"turtlebot3-burger\"\n");
    let sim = sim_bridge::SimBridgeConfig::from_settings(&s).expect("cfg");
    let (world, start) = sim.world.load().expect("world");
    let explorable = world.explorable_area(&start);
    let burger = vantage_core::motion::RobotProfile::turtlebot3_burger();
    let truth = &world.truth;
    let watcher = Bus::in_memory("tb3", "test", &hub).expect("bus");
    let mut paths = watcher.subscriber(topics::GLOBAL_PATH).await.expect("sub");
    let mut maps = vantage_runtime::map_stream::MapStream::subscribe(&watcher)
        .await
        .expect("sub");
    let mut odoms = watcher.subscriber(topics::ODOM).await.expect("sub");
    let tasks = start_all(&hub, &s).await;
    let mut last_known = 0;
    let (mut min_clearance_m, mut max_sideways_mps, mut odom_count) = (f64::INFINITY, 0.0f64, 0);
    let mut clearance = |o: &vantage_msgs::Odometry| {
        let t = o.map_from_robot.translation.vector;
        let g = truth.grid_from_map(nalgebra::Point2::new(t.x, t.y));
        // Nearest wall square to the centre, by brute force over a 1 m window.
        let mut best = f64::INFINITY;
        let (cx, cy) = (g.x.round() as i64, g.y.round() as i64);
        for x in cx - 5..=cx + 5 {
            for y in cy - 5..=cy + 5 {
                if truth.get_checked(x, y) != Some(vantage_core::Cell::Free) {
                    let dx = ((g.x - x as f64).abs() - 0.5).max(0.0);
                    let dy = ((g.y - y as f64).abs() - 0.5).max(0.0);
                    best = best.min(dx.hypot(dy) * truth.resolution_m());
                }
            }
        }
        min_clearance_m = min_clearance_m.min(best);
        max_sideways_mps = max_sideways_mps.max(o.linear_mps.y.abs());
        odom_count += 1;
    };
    let done = tokio::time::timeout(Duration::from_secs(300), async {
        loop {
            tokio::select! {
                p = paths.recv() => if p.expect("path").poses.is_empty() { break },
                m = maps.recv() => last_known = vantage_runtime::convert::known_cells(&m.expect("map")),
                o = odoms.recv() => clearance(&o.expect("odom")),
            }
        }
    })
    .await;
    while let Some(m) = maps.try_recv() {
        last_known = vantage_runtime::convert::known_cells(&m);
    }
    let frac = last_known as f64 / explorable as f64;
    eprintln!(
        "burger in memory: {:.1} % explored, {odom_count} odometry messages, closest wall {:.3} m (radius {} m), sideways ≤ {:.2e} m/s",
        100.0 * frac,
        min_clearance_m,
        burger.radius_m,
        max_sideways_mps
    );
    assert!(
        done.is_ok(),
        "exploration did not complete in time ({:.1} % explored)",
        100.0 * frac
    );
    assert!(frac >= 0.9, "explored only {:.1} %", 100.0 * frac);
    assert!(odom_count > 100, "odometry was watched");
    assert!(
        min_clearance_m > burger.radius_m + 0.005,
        "the body came within {:.3} m of a wall: a step into it was refused",
        min_clearance_m
    );
    assert!(max_sideways_mps < 1e-9, "a unicycle moved sideways");
    for t in &tasks {
        assert!(!t.is_finished(), "a service stopped");
    }
}

/// The ownership table the access control is derived from (`vantage_runtime::SERVICE_PUBLISHES`)
/// says what each service really publishes: a service that starts publishing a new topic, with the
/// table not updated, would have it refused from the other host.
#[test]
fn the_access_control_table_lists_what_each_service_publishes() {
    use vantage_bus::Service;
    let s = test_settings("");
    let ports = [
        (
            "sim-bridge",
            sim_bridge::SimBridge::from_settings(&s)
                .expect("sim")
                .ports(),
        ),
        (
            "mapper",
            mapper::Mapper::from_settings(&s).expect("mapper").ports(),
        ),
        (
            "cropper",
            cropper::Cropper::from_settings(&s)
                .expect("cropper")
                .ports(),
        ),
        (
            "sampler",
            sampler::SamplerService::from_settings(&s)
                .expect("sampler")
                .ports(),
        ),
        (
            "gain",
            gain::GainService::from_settings(&s).expect("gain").ports(),
        ),
        (
            "frontier",
            frontier::Frontier::from_settings(&s)
                .expect("frontier")
                .ports(),
        ),
        (
            "tracker",
            tracker::Tracker::from_settings(&s)
                .expect("tracker")
                .ports(),
        ),
        (
            "ros2-bridge",
            vantage_ros2_bridge::Ros2Bridge::from_settings(&s)
                .expect("ros2-bridge")
                .ports(),
        ),
    ];
    assert_eq!(
        ports.len(),
        vantage_runtime::ALL_SERVICES.len(),
        "a service without a row here"
    );
    assert_eq!(
        vantage_runtime::SERVICE_PUBLISHES.map(|(s, _)| s),
        vantage_runtime::ALL_SERVICES
    );
    for ((name, p), (table_name, table)) in ports.iter().zip(vantage_runtime::SERVICE_PUBLISHES) {
        assert_eq!(*name, table_name);
        let mut real = p.publishes.clone();
        let mut listed = table.to_vec();
        real.sort_unstable();
        listed.sort_unstable();
        if *name == "ros2-bridge" {
            // The bridge publishes scan + odom, or in SLAM mode odom + map: the table lists both.
            let slam =
                test_settings("[ros2_bridge]\npose_source = \"slam\"\nview_frame = \"map\"\n");
            let slam_ports = vantage_ros2_bridge::Ros2Bridge::from_settings(&slam)
                .expect("ros2-bridge in SLAM mode")
                .ports();
            let mut both: Vec<&str> = real.iter().chain(&slam_ports.publishes).copied().collect();
            both.sort_unstable();
            both.dedup();
            assert_eq!(
                both, listed,
                "{name}: publishes (both modes) ≠ SERVICE_PUBLISHES"
            );
        } else {
            assert_eq!(real, listed, "{name}: publishes ≠ SERVICE_PUBLISHES");
        }
    }
}

/// How the late-follower test opens a bus by node name.
type OpenBus =
    Box<dyn Fn(&str) -> std::pin::Pin<Box<dyn std::future::Future<Output = Bus> + Send>>>;

/// Buses on one memory hub.
fn memory_buses() -> OpenBus {
    let hub = MemoryHub::new();
    Box::new(move |name| {
        let bus = Bus::in_memory("tb3", name, &hub).expect("bus");
        Box::pin(async move { bus })
    })
}

/// Zenoh peers on loopback: the first opened (the mapper's) listens, the others connect to it.
fn zenoh_buses() -> OpenBus {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port();
    let first = std::sync::atomic::AtomicBool::new(true);
    Box::new(move |name| {
        let role = if first.swap(false, std::sync::atomic::Ordering::SeqCst) {
            "listen"
        } else {
            "connect"
        };
        let toml = format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\n{role} = [\"tcp/127.0.0.1:{port}\"]\n");
        let cfg = Settings::builder()
            .toml(&toml)
            .without_env()
            .build()
            .and_then(|s| s.bus())
            .expect("bus config");
        let name = name.to_string();
        Box::pin(async move { Bus::open(cfg, &name).await.expect("zenoh bus") })
    })
}

/// A map follower that joins a running mapper gets the whole map at once: its stream declares a
/// follower token once it listens, and the mapper answers with a keyframe within
/// `JOIN_KEYFRAME_DELAY` instead of at its next periodic one (here 1000 scans away). A peer that
/// declares no token (its node name is not a key chunk) hears no whole map meanwhile — deltas
/// alone cannot make one — until the other's join brings the keyframe to both.
async fn a_late_follower_gets_the_whole_map_at_once(open: OpenBus, transport: &str) {
    use vantage_runtime::map_stream::MapStream;
    let s = settings::from_toml(
        "[mapper]\nwidth_m = 12.0\nheight_m = 12.0\nsnapshot_path = \"\"\nfull_map_every = 1000\n",
    )
    .expect("settings");
    let (trigger, shutdown) = shutdown_channel();
    let mapper_task = tokio::spawn(run_service(
        mapper::Mapper::from_settings(&s).expect("mapper"),
        open("mapper").await,
        shutdown,
    ));
    let robot = open("robot").await;
    let scans = robot.publisher(topics::SCAN).await.expect("pub");
    let mut deltas = robot.subscriber(topics::MAP_DELTA).await.expect("sub");
    // Scans every 20 ms; wait until the mapper has fused a few (its first scan's keyframe is gone).
    let scanning = tokio::spawn(async move {
        for seq in 1.. {
            scans
                .publish(&vantage_msgs::fixtures::laser_scan("tb3", seq, 90))
                .expect("scan");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    for _ in 0..5 {
        deltas
            .recv_timeout(Duration::from_secs(20))
            .await
            .expect("the mapper fuses scans");
    }
    let silent_bus = open("no token").await;
    let mut silent = MapStream::subscribe(&silent_bus).await.expect("stream");
    let nothing = tokio::time::timeout(Duration::from_secs(1), silent.recv()).await;
    assert!(
        nothing.is_err(),
        "{transport}: a whole map came without a join: {:?}",
        nothing.map(|m| m.map(|m| m.header.seq))
    );
    let late_bus = open("late").await;
    let joined = std::time::Instant::now();
    let mut late = MapStream::subscribe(&late_bus).await.expect("stream");
    let map = tokio::time::timeout(Duration::from_secs(3), late.recv())
        .await
        .unwrap_or_else(|_| {
            panic!("{transport}: the joining follower waited for the periodic keyframe")
        })
        .expect("stream open");
    let waited = joined.elapsed();
    assert!(
        map.header.seq >= 5,
        "{transport}: an old version: {}",
        map.header.seq
    );
    // The keyframe went to every follower: the silent one has the map now too.
    tokio::time::timeout(Duration::from_secs(3), silent.recv())
        .await
        .unwrap_or_else(|_| panic!("{transport}: the keyframe did not reach every follower"))
        .expect("stream open");
    println!(
        "{transport}: whole map {waited:?} after joining (version {})",
        map.header.seq
    );
    scanning.abort();
    trigger.trigger();
    mapper_task.await.expect("join").expect("mapper");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_map_follower_that_joins_late_gets_the_whole_map_at_once() {
    a_late_follower_gets_the_whole_map_at_once(memory_buses(), "memory").await;
    a_late_follower_gets_the_whole_map_at_once(zenoh_buses(), "zenoh").await;
}

//! The seven services in one process over the in-memory bus: they explore a small maze to the end,
//! answer gain swaps, survive malformed messages, and the mapper's store survives a restart.

use std::time::Duration;

use vantage_bus::{run_service, shutdown_channel, Bus, MemoryHub, Settings};
use vantage_msgs::{frames, topics, GainEvaluator, GainSwapRequest, Header, Stamp, SwapOutcome};
use vantage_runtime::{cropper, frontier, gain, mapper, sampler, settings, sim_bridge, tracker};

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
    let mut maps = watcher.subscriber(topics::MAP).await.expect("sub");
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gain_swaps_are_acknowledged_or_refused_with_a_reason() {
    let hub = MemoryHub::new();
    let s = test_settings("");
    let (trigger, shutdown) = shutdown_channel();
    let svc = gain::GainService::from_settings(&s).expect("gain");
    let task = tokio::spawn(run_service(
        svc,
        Bus::in_memory("tb3", "gain", &hub).expect("bus"),
        shutdown,
    ));
    let client = Bus::in_memory("tb3", "ctl", &hub).expect("bus");
    let mut acks = client.subscriber(topics::GAIN_SWAP_ACK).await.expect("sub");
    let reqs = client
        .publisher(topics::GAIN_SWAP_REQUEST)
        .await
        .expect("pub");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/published/gain_estimator.onnx"
    );
    let cases = [
        (
            GainEvaluator::LearnedMlp {
                model_path: model.into(),
            },
            true,
        ),
        (
            GainEvaluator::LearnedCnn {
                model_path: "/nonexistent/cnn.onnx".into(),
            },
            false,
        ),
        (GainEvaluator::RayCast, true),
    ];
    for (i, (evaluator, ok)) in cases.into_iter().enumerate() {
        let req = GainSwapRequest {
            header: Header::new("tb3", i as u64, Stamp::wall(0.0), frames::MAP),
            request_id: 100 + i as u64,
            evaluator: evaluator.clone(),
        };
        reqs.publish(&req).expect("publish");
        let ack = acks
            .recv_timeout(Duration::from_secs(10))
            .await
            .expect("ack");
        assert_eq!(ack.request_id, 100 + i as u64);
        match (&ack.outcome, ok) {
            (SwapOutcome::Accepted { .. }, true) => assert_eq!(ack.active, evaluator),
            (SwapOutcome::Refused { reason }, false) => {
                assert!(reason.contains("/nonexistent/cnn.onnx"), "{reason}");
                assert!(
                    matches!(ack.active, GainEvaluator::LearnedMlp { .. }),
                    "the previous evaluator stays"
                );
            }
            other => panic!("case {i}: unexpected {other:?}"),
        }
    }
    trigger.trigger();
    task.await.expect("join").expect("gain stopped cleanly");
}

#[test]
fn the_mapper_store_survives_a_restart_through_snapshot_and_journal() {
    let dir = std::env::temp_dir().join(format!("vantage-mapstore-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let snap = dir.join("snap.bin");
    let s = settings::from_toml(&format!(
        "[mapper]\nwidth_m = 12.0\nheight_m = 12.0\nsnapshot_path = {:?}\n",
        snap.display().to_string()
    ))
    .expect("settings");
    let cfg = mapper::MapperConfig::from_settings(&s).expect("cfg");
    let sim = sim_bridge::SimBridgeConfig::from_settings(&test_settings("")).expect("sim");
    let (world, start) = sim.world.load().expect("world");
    let pose = world.truth.map_pose_from_grid(&start);
    let scan = |yaw: f64, seq: u64| {
        let p = nalgebra::Isometry2::new(pose.translation.vector, yaw);
        let (amin, inc) = vantage_runtime::scan::angles(std::f64::consts::FRAC_PI_2, 59);
        vantage_msgs::LaserScan {
            header: Header::new("tb3", seq, Stamp::sim(seq as f64), frames::SENSOR),
            map_from_sensor: p,
            angle_min_rad: amin,
            angle_max_rad: amin + inc * 58.0,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: 0.2,
            range_min_m: 0.0,
            range_max_m: 5.0,
            ranges_m: vantage_runtime::scan::cast(
                &world.truth,
                &p,
                std::f64::consts::FRAC_PI_2,
                59,
                5.0,
            ),
        }
    };
    let mut a = mapper::MapStore::open(&cfg, "tb3").expect("open");
    a.fuse(&scan(0.0, 1)).expect("fuse");
    a.snapshot("tb3").expect("snapshot");
    a.fuse(&scan(2.0, 2)).expect("fuse");
    a.fuse(&scan(4.0, 3)).expect("fuse");
    let before = a.grid.clone();
    drop(a); // as if killed: the last two scans are only in the journal
    let b = mapper::MapStore::open(&cfg, "tb3").expect("reopen");
    assert_eq!(b.seq, 3);
    assert_eq!(
        b.grid, before,
        "every cell known before the restart is known after it"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

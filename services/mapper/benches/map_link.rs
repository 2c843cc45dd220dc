//! The robot→laptop link's map traffic for a TurtleBot3 Burger exploring a 50 m office floor at
//! 0.05 m (1000² cells): the lab drives the episode, its trajectory is sampled as the LDS-01 sees it
//! (5 Hz at 0.22 m/s: a scan every 4.4 cm and at every turn), each scan is fused by the mapper's
//! store, and the bytes the mapper would publish are counted — a whole map after every scan (what
//! it sent before `map_delta`) against a delta after every scan with a whole map every
//! `full_map_every` scans (`vantage_runtime::map_stream`). Prints the table in docs/performance.md
//! ("Map deltas on the robot→laptop link"), then times the mapper's part of it per scan.
//!
//! `cargo bench --workspace --bench map_link`

// criterion_group! generates an undocumented pub fn.
#![allow(missing_docs)]

use std::time::Instant;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry2, Point2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::builtin::generated_sized;
use vantage_core::motion::RobotProfile;
use vantage_core::planner::SamplingPlanner;
use vantage_core::scan::{laser_ranges, FusionRule, LogOddsModel, ScanAngles};
use vantage_core::{run_episode, EpisodeConfig, GridPose, OccupancyGrid, Preset};
use vantage_mapper::{MapStore, MapperConfig};
use vantage_msgs::{encode, frames, Header, LaserScan, Stamp};
use vantage_runtime::convert::grid_to_msg;
use vantage_runtime::map_stream::{scan_box, DeltaSender, MapFollower};

/// LDS-01: 360 beams, 0.12–3.5 m, 5 Hz.
const BEAMS: usize = 360;
const RANGE_MAX_M: f32 = 3.5;
const SCAN_HZ: f64 = 5.0;

/// The poses the lidar scans from along a driven trajectory (map frame): one every
/// `speed / rate` metres along each leg, and one at each turn (the robot turns in place).
fn scan_poses(truth: &OccupancyGrid, trajectory: &[GridPose], step_m: f64) -> Vec<Isometry2<f64>> {
    let mut poses = Vec::new();
    for leg in trajectory.windows(2) {
        let (a, b) = (
            truth.map_pose_from_grid(&leg[0]),
            truth.map_pose_from_grid(&leg[1]),
        );
        let d = b.translation.vector - a.translation.vector;
        let n = (d.norm() / step_m).ceil().max(1.0) as usize;
        let heading = d.y.atan2(d.x);
        poses.push(a);
        for i in 0..n {
            let p = a.translation.vector + d * (i as f64 / n as f64);
            poses.push(Isometry2::new(p, heading));
        }
    }
    poses
}

/// A scan of `truth` from `pose` with ±1.5 cm of deterministic noise on every range (the LDS-01's
/// accuracy), as the bridge would publish it.
fn lds01_scan(truth: &OccupancyGrid, pose: Isometry2<f64>, seq: u64) -> LaserScan {
    let angles = ScanAngles::spread(std::f64::consts::TAU, BEAMS);
    let mut ranges = laser_ranges(truth, &pose, angles, BEAMS, f64::from(RANGE_MAX_M) + 0.5);
    for (i, r) in ranges.iter_mut().enumerate() {
        let h = (i as u64 * 2_654_435_761 + seq * 40_503) % 1000;
        *r += (h as f32 / 1000.0 - 0.5) * 0.03;
    }
    LaserScan {
        header: Header::new("tb3", seq, Stamp::sim(seq as f64 / SCAN_HZ), frames::SENSOR),
        map_from_sensor: pose,
        angle_min_rad: angles.angle_min_rad,
        angle_max_rad: angles.angle_min_rad + angles.angle_increment_rad * (BEAMS - 1) as f64,
        angle_increment_rad: angles.angle_increment_rad,
        time_increment_s: 0.0,
        scan_time_s: 1.0 / SCAN_HZ,
        range_min_m: 0.12,
        range_max_m: RANGE_MAX_M,
        ranges_m: ranges,
    }
}

fn mapper_config(truth: &OccupancyGrid, footprint_radius_m: f64) -> MapperConfig {
    MapperConfig {
        resolution_m: truth.resolution_m(),
        width: truth.size_x(),
        height: truth.size_y(),
        origin_m: truth.origin_m(),
        snapshot_path: None,
        snapshot_period_s: 5.0,
        fusion: FusionRule::LogOdds(LogOddsModel::default()),
        zero_is_no_return: false,
        footprint_radius_m,
        full_map_every: 1,
    }
}

fn map_link(c: &mut Criterion) {
    let burger = RobotProfile::turtlebot3_burger();
    let (world, start) = generated_sized("building", 1, 50.0).expect("building");
    let truth = &world.truth;
    let cfg = EpisodeConfig::preset(Preset::Default, truth.resolution_m())
        .with_robot(burger.clone(), truth.resolution_m());
    let t = Instant::now();
    let episode = run_episode(
        &world,
        start,
        &mut SamplingPlanner::uniform(10),
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(1),
        &mut |_| {},
    )
    .expect("episode");
    let trajectory: Vec<GridPose> = episode.trajectory.iter().map(|p| p.pose).collect();
    let poses = scan_poses(truth, &trajectory, burger.max_speed_mps / SCAN_HZ);
    eprintln!(
        "map_link: {} ({}×{} at {} m), Burger Uniform N=10: {:?}, {:.3} explored, {:.0} m driven in {:.1} s of lab time; {} scans",
        world.name,
        truth.size_x(),
        truth.size_y(),
        truth.resolution_m(),
        episode.end_reason,
        episode.explored_fraction(),
        episode.distance_m(),
        t.elapsed().as_secs_f64(),
        poses.len()
    );

    // One pass: after every scan, what the mapper's rule (`DeltaSender::after_scan`) sends for
    // each `full_map_every`, in bytes. A follower of the first checks that deltas and keyframes
    // rebuild the mapper's map (the last one and every 500th).
    let mut store = MapStore::open(&mapper_config(truth, burger.radius_m), "bench").expect("store");
    let everies = [10u32, 25, 50, u32::MAX];
    let mut senders: Vec<(u32, DeltaSender, usize)> = everies
        .iter()
        .map(|&e| (e, DeltaSender::new(&store.grid, "tb3", 0, 0.0), 0))
        .collect();
    let mut follower = MapFollower::default();
    let whole_bytes = encode(senders[0].1.keyframe()).len();
    let mut delta_bytes = Vec::with_capacity(poses.len());
    let mut delta_cells = 0usize;
    for (k, pose) in poses.iter().enumerate() {
        let scan = lds01_scan(truth, *pose, k as u64 + 1);
        store.fuse(&scan).expect("fuse");
        let changed = scan_box(
            &store.grid,
            Point2::from(pose.translation.vector),
            store.reach_m(&scan),
        );
        for (i, (every, sender, bytes)) in senders.iter_mut().enumerate() {
            let out = sender.after_scan(&store.grid, changed, store.seq, store.stamp_s, *every);
            let d = out.delta.expect("same grid");
            *bytes += encode(&d).len();
            if out.keyframe {
                *bytes += encode(sender.keyframe()).len();
            }
            if i == 0 {
                delta_bytes.push(encode(&d).len());
                delta_cells += d.cells.len();
                if out.keyframe {
                    follower.keyframe(sender.keyframe().clone());
                }
                follower.delta(d);
            }
        }
        if k % 500 == 0 || k + 1 == poses.len() {
            assert_eq!(
                follower.map().expect("map").data,
                store.grid.occupancy_row_major(),
                "the deltas stopped rebuilding the map at scan {k}"
            );
        }
    }
    for (every, sender, _) in &senders {
        assert_eq!(
            sender.missed_cells(),
            0,
            "full_map_every {every}: a scan box missed cells"
        );
    }
    let scans = poses.len() as f64;
    let seconds = scans / SCAN_HZ;
    let per_s = |bytes: f64| bytes / seconds;
    let full_per_s = per_s(whole_bytes as f64 * scans);
    let mean_delta = delta_bytes.iter().sum::<usize>() as f64 / scans;
    let mut sorted = delta_bytes.clone();
    sorted.sort_unstable();
    eprintln!(
        "map_link: whole map {} B; delta mean {:.0} B ({:.0} cells), median {} B, max {} B",
        whole_bytes,
        mean_delta,
        delta_cells as f64 / scans,
        sorted[sorted.len() / 2],
        sorted[sorted.len() - 1]
    );
    eprintln!("map_link: | full_map_every | bytes/s at 5 Hz | vs a whole map per scan |");
    eprintln!(
        "map_link: | 1 (before: a whole map, no delta) | {:.0} | 1× |",
        full_per_s
    );
    for (every, _, bytes) in &senders {
        let label = if *every == u32::MAX {
            "deltas only (one keyframe)".to_string()
        } else {
            every.to_string()
        };
        eprintln!(
            "map_link: | {label} | {:.0} | {:.1}× less |",
            per_s(*bytes as f64),
            full_per_s / per_s(*bytes as f64)
        );
    }

    // The mapper's time per scan: the delta (compare the scan's box, encode) against the whole map
    // it sent before (convert, encode), on the explored map.
    let mut group = c.benchmark_group("map_link_1000x1000");
    let pose = poses[poses.len() / 2];
    let scan = lds01_scan(truth, pose, 1);
    let sender = &mut senders[0].1;
    // The grid does not change between iterations: this times the compare of the scan's box and
    // the encode of an (empty) delta, the part that grows with the map; a real scan's few dozen
    // changed cells add their bytes to the encode.
    group.bench_function("delta_per_scan", |b| {
        b.iter(|| {
            let changed = scan_box(
                &store.grid,
                Point2::from(pose.translation.vector),
                store.reach_m(&scan),
            );
            let d = sender.delta(&store.grid, changed, store.seq, store.stamp_s);
            black_box(encode(&d.expect("delta")).len())
        })
    });
    group.bench_function("whole_map_per_scan", |b| {
        b.iter(|| {
            let m = grid_to_msg(black_box(&store.grid), "tb3", store.seq, store.stamp_s);
            black_box(encode(&m).len())
        })
    });
    group.finish();
}

criterion_group!(benches, map_link);
criterion_main!(benches);

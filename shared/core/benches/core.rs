//! Criterion benchmarks of the hot paths, on the authors' demo maze at its start state (paper preset):
//! one ray-cast gain, one Uniform planning step at N = 1, 10, 50, one whole Uniform N = 10 episode;
//! and the mapper's work per scan: fusing one 360-beam LDS-01 scan (3.5 m) by the exact rule and by
//! log-odds, at 0.2 m and on the same maze at 0.05 m (1000² cells), and coarsening that 0.05 m map
//! to 0.2 m; a TurtleBot3 Burger's global plan on building maps of 1000² to 10000² cells, the
//! LDS-01's ray-cast gain there and the paper's teleport move with no goal to find. Run with
//! `cargo bench --workspace --bench core`; numbers are in docs/performance.md.

// criterion's macros generate undocumented items.
#![allow(missing_docs)]

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::LocalMap;
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{Candidate, LocalPlanner, PlanContext, RaycastGain, SamplingPlanner};
use vantage_core::scan::{
    fuse_scan, laser_ranges, FusionRule, LogOddsModel, RangeLimits, RangeScan, ScanAngles,
    ScanFuser,
};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};
use vantage_core::{run_episode, EpisodeConfig, Preset};
use vantage_core::{Cell, OccupancyGrid};

fn start_state() -> Robot {
    let (world, start) = demo_maze().expect("demo maze");
    let p = RobotProfile::paper();
    Robot::start(
        &world,
        start,
        Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled),
        MotionModel::for_resolution(&p, 0.2),
        SegmentCheck::PaperSampled,
        2.0,
    )
}

fn benches(c: &mut Criterion) {
    let robot = start_state();
    let local = LocalMap::crop(&robot.observed, &robot.pose, 50);
    let ctx = PlanContext {
        observed: &robot.observed,
        free_space: &robot.observed,
        local: &local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: SegmentCheck::PaperSampled,
        half_extent_vox: 25,
    };
    let mut gain = RaycastGain::default();
    c.bench_function("raycast_gain_one_candidate", |b| {
        b.iter(|| gain.gain_of(&ctx, black_box(&Candidate::new(5.0, 0.0, 0.0))))
    });
    let mut group = c.benchmark_group("uniform_step");
    for n in [1usize, 10, 50] {
        let mut planner = SamplingPlanner::uniform(n);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| planner.plan(&ctx, &mut rng).expect("plan"))
        });
    }
    group.finish();
    let (world, start) = demo_maze().expect("demo maze");
    let cfg = EpisodeConfig::preset(Preset::Paper, 0.2);
    let mut group = c.benchmark_group("episode");
    group.sample_size(10);
    group.bench_function("demo_maze_uniform_n10_paper", |b| {
        let mut seed = 0;
        b.iter(|| {
            seed += 1;
            let mut planner = SamplingPlanner::uniform(10);
            run_episode(
                &world,
                start,
                &mut planner,
                &cfg,
                &mut ChaCha8Rng::seed_from_u64(seed),
                &mut |_| {},
            )
            .expect("episode")
        })
    });
    group.finish();
    fusion(c);
}

fn fusion(c: &mut Criterion) {
    let (world, start) = demo_maze().expect("demo maze");
    let limits = RangeLimits {
        range_min_m: 0.12,
        range_max_m: 3.5,
        zero_is_no_return: false,
    };
    let angles = ScanAngles::spread(std::f64::consts::TAU, 360);
    let mut group = c.benchmark_group("fuse_lds01_scan");
    for (name, truth) in [
        ("0.2m", world.truth.clone()),
        ("0.05m", world.truth.refined(4)),
    ] {
        let pose = world.truth.map_pose_from_grid(&start);
        let ranges = laser_ranges(&truth, &pose, angles, 360, 3.5);
        let scan = RangeScan {
            map_from_sensor: pose,
            angles,
            limits,
            ranges_m: &ranges,
        };
        let mut map = truth.like(Cell::Unknown);
        group.bench_function(format!("exact/{name}"), |b| {
            b.iter(|| fuse_scan(&mut map, &pose, angles, limits, black_box(&ranges)))
        });
        let mut fuser = ScanFuser::new(FusionRule::LogOdds(LogOddsModel::default()), &map);
        group.bench_function(format!("log_odds/{name}"), |b| {
            b.iter(|| fuser.fuse(&mut map, black_box(&scan)))
        });
    }
    group.finish();
    let fine = world.truth.refined(4);
    c.bench_function("coarsen_1000x1000_to_0.2m", |b| {
        b.iter(|| black_box(&fine).coarsened(4))
    });
    footprint(c, &world.truth, &fine, start.position);
}

/// The configuration space of a TurtleBot3 Burger (0.105 m + 2 cm): the whole demo maze at 0.2 m
/// and 0.05 m (1000²), and the 0.05 m local window a planning step computes.
fn footprint(
    c: &mut Criterion,
    coarse: &OccupancyGrid,
    fine: &OccupancyGrid,
    start: nalgebra::Point2<f64>,
) {
    use vantage_core::footprint::{free_space, local_free_space, planning_radius_vox};
    let burger = vantage_core::motion::RobotProfile::turtlebot3_burger();
    let mut group = c.benchmark_group("free_space_burger");
    for (name, map, robot) in [
        ("0.2m_250x250", coarse, start),
        (
            "0.05m_1000x1000",
            fine,
            nalgebra::Point2::new(start.x * 4.0 + 1.5, start.y * 4.0 + 1.5),
        ),
    ] {
        let r = planning_radius_vox(&burger, map.resolution_m());
        group.bench_function(format!("whole/{name}"), |b| {
            b.iter(|| free_space(black_box(map), r, Some(robot)).into_owned())
        });
        // L_t of 3.5 m: ± 70 cells at 0.05 m, ± 18 at 0.2 m.
        let half = (3.5 / map.resolution_m()).round() as i64;
        group.bench_function(format!("local_window/{name}"), |b| {
            b.iter(|| local_free_space(black_box(map), r, robot, half).into_owned())
        });
    }
    group.finish();
}

/// A building at 0.05 m of `n × n` cells of which the robot has seen the `known × known` cells
/// around the middle: rooms of 1 m (20 cells) with 0.6 m doors and walls one cell thick, a few
/// one-cell holes in them (a scan map's broken walls). Unknown elsewhere.
fn building(n: usize, known: usize) -> (OccupancyGrid, nalgebra::Point2<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut g = OccupancyGrid::new(n, n, 0.05, nalgebra::Point2::origin(), Cell::Unknown);
    let lo = (n - known) / 2;
    for x in lo..lo + known {
        for y in lo..lo + known {
            let (rx, ry) = (x % 20, y % 20);
            let door = (6..18).contains(&rx) || (6..18).contains(&ry);
            let wall = (rx == 0 || ry == 0) && !door && rand::Rng::gen_range(&mut rng, 0..50) > 0;
            g.set(x, y, if wall { Cell::Occupied } else { Cell::Free });
        }
    }
    let mid = (n / 2) as f64 + 10.0 - ((n / 2) % 20) as f64;
    (g, nalgebra::Point2::new(mid + 0.3, mid - 0.2))
}

/// `map` (a [`building`] of `n`² cells, `known`² of them known) with a scan's worth of new cells:
/// a strip of 140 × 70 cells (7 m × 3.5 m, an LDS-01's reach) beside the known part's edge, half
/// of it free, the rest the building's wall and the unknown.
fn with_a_scan(map: &OccupancyGrid, n: usize, known: usize) -> OccupancyGrid {
    let mut g = map.clone();
    let lo = (n - known) / 2;
    let x0 = n / 2 - 70;
    for x in x0..x0 + 140 {
        for y in lo - 70..lo {
            let c = if y == lo - 35 {
                Cell::Occupied
            } else if y > lo - 35 {
                Cell::Free
            } else {
                continue;
            };
            g.set(x, y, c);
        }
    }
    g
}

/// A global plan (the frontier nearest by path and the way there) for a TurtleBot3 Burger on
/// building maps of 1000², 4000² and 10000² cells at 0.05 m (50 m to 500 m a side) of which a
/// 30 m × 30 m part is explored; and on a 4000² map explored but for a band, where the known part
/// is the map. On the known part afresh ([`plan_drive_in_known`]); by a [`GlobalPlanner`] that
/// planned on the map before a scan changed it (each iteration adds or takes away the scan of
/// [`with_a_scan`]: what the frontier service and the lab's drive pay); and, where it fits in a
/// bench run, on the whole map (configuration space of the map + [`plan_drive`], what a global
/// plan cost before).
fn global_plan(c: &mut Criterion) {
    use vantage_core::footprint::{free_space, planning_radius_vox};
    use vantage_core::global::{plan_drive, plan_drive_in_known, GlobalParams, GlobalPlanner};
    use vantage_core::GridPose;
    let burger = RobotProfile::turtlebot3_burger();
    let r = planning_radius_vox(&burger, 0.05);
    let params = GlobalParams::default();
    let check = SegmentCheck::ExactTraversal;
    let mut group = c.benchmark_group("global_plan_burger");
    group.sample_size(10);
    for (name, n, known, whole_too) in [
        ("1000x1000_600_known", 1000, 600, true),
        ("4000x4000_600_known", 4000, 600, true),
        ("10000x10000_600_known", 10000, 600, false),
        ("4000x4000_3600_known", 4000, 3600, false),
    ] {
        let (map, p) = building(n, known);
        let pose = GridPose::new(p, 0.0);
        assert!(
            plan_drive_in_known(&map, r, &pose, &params, check).is_some(),
            "{name}: a frontier is reachable"
        );
        group.bench_function(format!("known_part/{name}"), |b| {
            b.iter(|| plan_drive_in_known(black_box(&map), r, &pose, &params, check))
        });
        let maps = [map.clone(), with_a_scan(&map, n, known)];
        let mut planner = GlobalPlanner::new();
        for m in &maps {
            assert_eq!(
                planner.plan(m, r, &pose, &params, check),
                plan_drive_in_known(m, r, &pose, &params, check),
                "{name}: the kept plan is the plan"
            );
        }
        let mut k = 0;
        group.bench_function(format!("kept_after_a_scan/{name}"), |b| {
            b.iter(|| {
                k ^= 1;
                planner.plan(black_box(&maps[k]), r, &pose, &params, check)
            })
        });
        let stats = planner.stats();
        assert!(
            stats.rebuilds <= 2 && stats.reach_floods == 0,
            "{name}: a scan is caught up with, not derived afresh: {stats:?}"
        );
        if whole_too {
            group.bench_function(format!("whole_map/{name}"), |b| {
                b.iter(|| {
                    let fs = free_space(black_box(&map), r, Some(p));
                    plan_drive(&map, &fs, r, &pose, &params, check)
                })
            });
        }
    }
    group.finish();
}

/// A TurtleBot3 Burger's global plan down a hall of 4000 × 41 cells at 0.05 m (200 m × 2 m,
/// known, its far end unknown): the path is 3990 cells on one line, which the shortening's
/// look-ahead tries at most `MAX_HOP_CELLS` cells at a time (it checked every later cell's segment
/// from each waypoint before: quadratic in the path's length); the result is one segment both ways.
fn hall_plan(c: &mut Criterion) {
    use vantage_core::footprint::planning_radius_vox;
    use vantage_core::global::{plan_drive_in_known, GlobalParams};
    use vantage_core::GridPose;
    let r = planning_radius_vox(&RobotProfile::turtlebot3_burger(), 0.05);
    let (len, width) = (4000, 41);
    let mut map = OccupancyGrid::new(len, width, 0.05, nalgebra::Point2::origin(), Cell::Free);
    for x in 0..len {
        for y in [0, width - 1] {
            map.set(x, y, Cell::Occupied);
        }
        if x >= len - 5 {
            (1..width - 1).for_each(|y| map.set(x, y, Cell::Unknown));
        }
    }
    let pose = GridPose::new(nalgebra::Point2::new(5.0, 20.0), 0.0);
    let params = GlobalParams::default();
    let check = SegmentCheck::ExactTraversal;
    let path = plan_drive_in_known(&map, r, &pose, &params, check).expect("the hall's end");
    assert!(path.length_vox() > 3900.0, "down the hall: {path:?}");
    let mut group = c.benchmark_group("global_plan_burger");
    group.sample_size(10);
    group.bench_function("hall_4000x41", |b| {
        b.iter(|| plan_drive_in_known(black_box(&map), r, &pose, &params, check))
    });
    group.finish();
}

/// One candidate's ray-cast gain for the LDS-01 (360°, 3.5 m, exact traversal, 660 rays) at 0.05 m
/// in the middle of building maps of 1000² and 10000² cells: the dedup marks cover the lidar's
/// reach (145² cells), whatever the map's size.
fn lidar_gain(c: &mut Criterion) {
    use vantage_core::sensor::GainScratch;
    use vantage_core::GridPose;
    let lidar = Sensor::new(360.0, 3.5, 0.05, SensorModel::ExactTraversal);
    let mut group = c.benchmark_group("lidar_gain_lds01");
    for (name, n) in [("1000x1000", 1000), ("10000x10000", 10000)] {
        let (map, p) = building(n, 600);
        // 10 cells inside the known part's edge: most of what the lidar reaches is unknown.
        let pose = GridPose::new(nalgebra::Point2::new(p.x + 280.0, p.y), 0.0);
        let mut scratch = GainScratch::default();
        assert!(
            lidar.visible_unknown(&map, &pose, &mut scratch) > 1000,
            "{name}"
        );
        group.bench_function(name, |b| {
            b.iter(|| lidar.visible_unknown(black_box(&map), &pose, &mut scratch))
        });
    }
    group.finish();
}

/// The paper's global move ([`plan_teleport`]) where no teleport goal fits (an empty free space,
/// as for a robot whose body fits nowhere near a frontier): every frontier target is tried, each
/// dropping the frontier cells within 1 m of it; on building maps at 0.05 m whose known part has
/// thousands of frontier cells.
fn teleport(c: &mut Criterion) {
    use vantage_core::global::{plan_teleport, GlobalParams};
    use vantage_core::GridPose;
    let params = GlobalParams::default();
    let mut group = c.benchmark_group("teleport_no_goal");
    group.sample_size(10);
    for (name, n, known) in [
        ("1000x1000_600_known", 1000, 600),
        ("4000x4000_3600_known", 4000, 3600),
    ] {
        let (map, p) = building(n, known);
        let nowhere = map.like(Cell::Occupied);
        let pose = GridPose::new(p, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        group.bench_function(name, |b| {
            b.iter(|| plan_teleport(black_box(&map), &nowhere, &pose, &params, &mut rng))
        });
    }
    group.finish();
}

criterion_group!(core, benches);
criterion_group!(large_maps, global_plan, hall_plan, lidar_gain, teleport);
criterion_main!(core, large_maps);

//! The bridge's per-scan work on a TurtleBot3's LDS-01 scan (360 beams): CDR decode, deskew on
//! the odometry history, and decode + deskew + log-odds fusion into the mapper's grid (the demo
//! maze at 0.2 m and, refined, at 0.1 m: the TurtleBot deploy files' resolution).
//!
//!     cargo bench --workspace --bench bridge

#![allow(missing_docs)] // criterion_group! makes an undocumented function

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry2, Vector2};
use vantage_core::builtin::demo_maze;
use vantage_core::scan::{
    laser_ranges, FusionRule, LogOddsModel, RangeLimits, RangeScan, ScanAngles, ScanFuser,
};
use vantage_core::Cell;
use vantage_ros2::msg as ros;
use vantage_ros2_bridge::translate::{deskew, PoseHistory};

fn bench(c: &mut Criterion) {
    let (world, start) = demo_maze().expect("demo maze");
    let pose = world.truth.map_pose_from_grid(&start);
    let angles = ScanAngles::spread(std::f64::consts::TAU, 360);
    let mut history = PoseHistory::default();
    for k in 0..=40 {
        let t = f64::from(k) * 0.01;
        let p = Isometry2::new(
            pose.translation.vector + Vector2::new(0.2 * t, 0.0),
            pose.rotation.angle() + 1.0 * t,
        );
        history.push(t, p);
    }
    let mut group = c.benchmark_group("bridge_lds01_scan");
    for (name, truth) in [
        ("0.2m", world.truth.clone()),
        ("0.1m", world.truth.refined(2)),
    ] {
        let ranges = laser_ranges(&truth, &pose, angles, 360, 3.5);
        let msg = ros::LaserScan {
            angle_min: angles.angle_min_rad as f32,
            angle_max: (angles.angle_min_rad + angles.angle_increment_rad * 359.0) as f32,
            angle_increment: angles.angle_increment_rad as f32,
            time_increment: 0.2 / 360.0,
            scan_time: 0.2,
            range_min: 0.12,
            range_max: 3.5,
            ranges: ranges.clone(),
            ..ros::LaserScan::default()
        };
        let bytes = vantage_ros2::encode(&msg);
        let base = Isometry2::new(Vector2::new(-0.032, 0.0), 0.0);
        if name == "0.2m" {
            group.bench_function("decode", |b| {
                b.iter(|| vantage_ros2::decode::<ros::LaserScan>(black_box(&bytes)).expect("scan"))
            });
            group.bench_function("deskew", |b| {
                b.iter(|| deskew(black_box(&msg), 0.0, &history, &base).expect("placed"))
            });
        }
        let limits = RangeLimits {
            range_min_m: 0.12,
            range_max_m: 3.5,
            zero_is_no_return: false,
        };
        let mut map = truth.like(Cell::Unknown);
        let mut fuser = ScanFuser::new(FusionRule::LogOdds(LogOddsModel::default()), &map);
        group.bench_function(format!("decode_deskew_fuse/{name}"), |b| {
            b.iter(|| {
                let scan = vantage_ros2::decode::<ros::LaserScan>(black_box(&bytes)).expect("scan");
                let placed = deskew(&scan, 0.0, &history, &base).expect("placed");
                let range_scan = RangeScan {
                    map_from_sensor: placed.map_from_sensor,
                    angles,
                    limits,
                    ranges_m: &placed.ranges_m,
                };
                fuser.fuse(&mut map, &range_scan)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

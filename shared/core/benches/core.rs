//! Criterion benchmarks of the hot paths, on the authors' demo maze at its start state (paper preset):
//! one ray-cast gain, one Uniform planning step at N = 1, 10, 50, and one whole Uniform N = 10 episode.
//! Run with `cargo bench -p vantage-core --bench core`; numbers are reported in docs/performance.md.

// criterion's macros generate undocumented items.
#![allow(missing_docs)]

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::LocalMap;
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{Candidate, LocalPlanner, PlanContext, RaycastGain, SamplingPlanner};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};
use vantage_core::{run_episode, EpisodeConfig, Preset};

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
}

criterion_group!(core, benches);
criterion_main!(core);

//! The learned planners' costs with the project's trained models (`models/`): one CVAE decoder call and
//! one gain-model call for N = 1, 10 and 50 samples, and whole planning steps (draw, feasibility,
//! scoring, argmax) of CVAE, CVAE+G, Uniform+G and Uniform at N = 10, on the authors' demo maze at its
//! start state (paper preset).
//!
//! `cargo bench -p vantage-learn --bench planning` (from the workspace root); numbers are reported in
//! docs/performance.md.

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::{cvae_condition, LocalMap};
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{
    GainEvaluator, LocalPlanner, PlanContext, RaycastGain, Sampler, SamplingPlanner, UniformSampler,
};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};
use vantage_learn::planners::{CvaeSampler, ModelGain};
use vantage_learn::{LearnedModel, ModelKind};

fn load(stem: &str, kind: ModelKind) -> Arc<LearnedModel> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(format!("{stem}.onnx"));
    Arc::new(LearnedModel::load(&path, kind).unwrap_or_else(|e| panic!("{e}")))
}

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

fn bench(c: &mut Criterion) {
    let cvae = load("cvae", ModelKind::CvaeDecoder);
    let g = load("gain_mlp", ModelKind::GainMlp);
    let cnn = load("gain_cnn", ModelKind::GainCnn);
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
    let rng = || ChaCha8Rng::seed_from_u64(1);

    // The condition encoding alone (pooling L_t to the 200-value one-hot).
    c.bench_function("cvae_condition", |b| {
        b.iter(|| black_box(cvae_condition(black_box(&local))))
    });

    let mut group = c.benchmark_group("cvae_decode");
    let mut sampler = CvaeSampler::new("cvae", cvae.clone()).expect("cvae");
    let mut r = rng();
    for n in [1usize, 10, 50] {
        let mut out = Vec::with_capacity(n);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| {
                out.clear();
                sampler.propose(&ctx, n, &mut r, &mut out).expect("decode");
                black_box(&out);
            })
        });
    }
    group.finish();

    let mut candidates = Vec::new();
    UniformSampler
        .propose(&ctx, 50, &mut rng(), &mut candidates)
        .expect("uniform");
    for (name, model) in [("gain_mlp", &g), ("gain_cnn", &cnn)] {
        let mut group = c.benchmark_group(name);
        let mut eval = ModelGain::new(name, model.clone()).expect("gain model");
        let mut gains = Vec::new();
        for n in [1usize, 10, 50] {
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
                b.iter(|| {
                    eval.evaluate(&ctx, &candidates[..n], &mut gains)
                        .expect("scores");
                    black_box(&gains);
                })
            });
        }
        group.finish();
    }

    let mut group = c.benchmark_group("step_n10");
    let planners: Vec<(&str, SamplingPlanner)> = vec![
        ("uniform", SamplingPlanner::uniform(10)),
        (
            "cvae",
            SamplingPlanner::new(
                "cvae",
                Box::new(CvaeSampler::new("cvae", cvae.clone()).expect("cvae")),
                Box::new(RaycastGain::default()),
                10,
                1000,
            ),
        ),
        (
            "cvae-g",
            SamplingPlanner::new(
                "cvae-g",
                Box::new(CvaeSampler::new("cvae", cvae.clone()).expect("cvae")),
                Box::new(ModelGain::new("g", g.clone()).expect("g")),
                10,
                1000,
            ),
        ),
        (
            "uniform-g",
            SamplingPlanner::new(
                "uniform-g",
                Box::new(UniformSampler),
                Box::new(ModelGain::new("g", g.clone()).expect("g")),
                10,
                10_000,
            ),
        ),
    ];
    for (name, mut planner) in planners {
        let mut r = rng();
        group.bench_function(name, |b| {
            b.iter(|| black_box(planner.plan(&ctx, &mut r).expect("plan")))
        });
    }
    group.finish();
}

// criterion's macro generates an undocumented function.
#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);

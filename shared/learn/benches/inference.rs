//! Batched inference of the published gain models through tract: G (MLP) and the CNN for N = 1, 10 and
//! 50 candidates in one call each, plus one imitation pass.
//!
//! `cargo bench -p vantage-learn --bench inference` (from the workspace root; needs models/published).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_main, BenchmarkId, Criterion};
use vantage_learn::layout::{cnn_pose_features, push_gain_mlp_row, CNN_MAP_SIDE, CONDITION_LEN};
use vantage_learn::{LearnedModel, ModelKind};

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/published")
}

fn load(stem: &str, kind: ModelKind) -> LearnedModel {
    let path = models_dir().join(format!("{stem}.onnx"));
    LearnedModel::load(&path, kind).unwrap_or_else(|e| panic!("{e}"))
}

fn condition() -> Vec<f32> {
    // A plausible condition: a free block of 4×4 in the middle, a wall above it, the rest unknown.
    let mut c = vec![0.0f32; CONDITION_LEN];
    for ii in 3..7 {
        for jj in 3..7 {
            c[10 * ii + jj] = 1.0;
        }
    }
    for jj in 3..7 {
        c[100 + 20 + jj] = 1.0;
    }
    c
}

fn candidates(n: usize) -> Vec<(f64, f64, f64)> {
    (0..n)
        .map(|i| {
            (
                (i % 11) as f64 * 2.0 - 10.0,
                (i % 7) as f64 * 3.0 - 9.0,
                (i as f64 * 0.37) % std::f64::consts::TAU,
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let g = load("gain_estimator", ModelKind::GainMlp);
    let cnn = load("cnn_gain_estimator", ModelKind::GainCnn);
    let reg = load("regression", ModelKind::Imitation);
    let cond = condition();
    let map: Vec<f32> = (0..CNN_MAP_SIDE * CNN_MAP_SIDE)
        .map(|k| if k % 25 < 12 { 0.0 } else { 2.0 })
        .collect();

    let mut group = c.benchmark_group("gain_mlp");
    for n in [1usize, 10, 50] {
        let mut rows = Vec::new();
        for (dx, dy, yaw) in candidates(n) {
            push_gain_mlp_row(&mut rows, dx, dy, yaw, &cond);
        }
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| black_box(g.run(n, &[black_box(&rows)]).expect("runs")))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("gain_cnn");
    for n in [1usize, 10, 50] {
        let maps: Vec<f32> = (0..n).flat_map(|_| map.iter().copied()).collect();
        let poses: Vec<f32> = candidates(n)
            .into_iter()
            .flat_map(|(dx, dy, yaw)| cnn_pose_features(dx, dy, yaw))
            .collect();
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| {
                black_box(
                    cnn.run(n, &[black_box(&maps), black_box(&poses)])
                        .expect("runs"),
                )
            })
        });
    }
    group.finish();

    c.bench_function("imitation/1", |b| {
        b.iter(|| black_box(reg.run(1, &[black_box(&cond)]).expect("runs")))
    });
}

// criterion's macro generates an undocumented function.
#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);

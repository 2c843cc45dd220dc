//! The published weights through the ONNX + tract path reproduce `demo_maze/golden.json` (the authors'
//! G, CNN and regression at the listed poses, from a numpy forward pass) to 1e-4 relative; and the import
//! is reproducible: importing again gives the committed files byte for byte.

mod common;

use std::path::Path;

use common::{golden, published_models_dir, reference_dir};
use vantage_learn::layout::{cnn_pose_features, coord_transform, push_gain_mlp_row};
use vantage_learn::{import_published, LearnedModel, ModelKind};

const REL_TOL: f64 = 1e-4;

fn floats(v: &serde_json::Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("golden.json: `{what}` is not an array"))
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("golden.json: `{what}` holds a non-number"))
        })
        .collect()
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("golden.json: pose has no number `{key}`"))
}

fn assert_close(found: f64, expected: f64, what: &str) {
    let rel = (found - expected).abs() / expected.abs().max(f64::MIN_POSITIVE);
    assert!(
        rel <= REL_TOL,
        "{what}: got {found}, golden {expected} (relative error {rel:.2e} > {REL_TOL:e})"
    );
}

struct Pose {
    dx: f64,
    dy: f64,
    yaw: f64,
    coord: Vec<f64>,
    g: f64,
    cnn: f64,
}

fn poses(golden: &serde_json::Value) -> Vec<Pose> {
    let list = golden["poses"]
        .as_array()
        .expect("golden.json: no `poses` array");
    assert!(!list.is_empty(), "golden.json lists no poses");
    list.iter()
        .map(|p| Pose {
            dx: num(p, "x"),
            dy: num(p, "y"),
            yaw: num(p, "yaw"),
            coord: floats(&p["coord_transform"], "coord_transform"),
            g: num(p, "gain_estimator_out"),
            cnn: num(p, "cnn_out"),
        })
        .collect()
}

fn check_models_in(dir: &Path) {
    let golden = golden();
    let cond: Vec<f32> = floats(&golden["cond200"], "cond200")
        .iter()
        .map(|&v| v as f32)
        .collect();
    let map: Vec<f32> = floats(&golden["downsample25_rowmajor"], "downsample25_rowmajor")
        .iter()
        .map(|&v| v as f32)
        .collect();
    assert_eq!(
        (cond.len(), map.len()),
        (200, 625),
        "golden.json: condition or map of unexpected size"
    );
    let poses = poses(&golden);
    let n = poses.len();
    assert!(n > 0, "golden.json has no poses");

    // G: all poses in one batched call.
    let g =
        LearnedModel::load(&dir.join("gain_estimator.onnx"), ModelKind::GainMlp).expect("G loads");
    let mut rows = Vec::new();
    for p in &poses {
        let ours = coord_transform(p.dx, p.dy, p.yaw);
        assert_eq!(ours.len(), p.coord.len(), "golden coord of another length");
        for (a, b) in ours.iter().zip(&p.coord) {
            assert!(
                (a - b).abs() < 1e-9,
                "coord_transform({}, {}, {}) = {ours:?}, golden {:?}",
                p.dx,
                p.dy,
                p.yaw,
                p.coord
            );
        }
        push_gain_mlp_row(&mut rows, p.dx, p.dy, p.yaw, &cond);
    }
    let out = g.run(n, &[&rows]).expect("G runs");
    assert_eq!(out[0].len(), n, "G: one output per golden pose");
    for (p, v) in poses.iter().zip(&out[0]) {
        assert_close(
            f64::from(*v),
            p.g,
            &format!("G at ({}, {}, {})", p.dx, p.dy, p.yaw),
        );
    }

    // CNN: the same map for every pose, all poses in one call.
    let cnn = LearnedModel::load(&dir.join("cnn_gain_estimator.onnx"), ModelKind::GainCnn)
        .expect("CNN loads");
    let maps: Vec<f32> = (0..n).flat_map(|_| map.iter().copied()).collect();
    let pose_rows: Vec<f32> = poses
        .iter()
        .flat_map(|p| cnn_pose_features(p.dx, p.dy, p.yaw))
        .collect();
    let out = cnn.run(n, &[&maps, &pose_rows]).expect("CNN runs");
    assert_eq!(out[0].len(), n, "CNN: one output per golden pose");
    for (p, v) in poses.iter().zip(&out[0]) {
        assert_close(
            f64::from(*v),
            p.cnn,
            &format!("CNN at ({}, {}, {})", p.dx, p.dy, p.yaw),
        );
    }

    // Regression: one condition → one view.
    let reg = LearnedModel::load(&dir.join("regression.onnx"), ModelKind::Imitation)
        .expect("regression loads");
    let out = reg.run(1, &[&cond]).expect("regression runs");
    let expected = floats(&golden["regression_out"], "regression_out");
    assert_eq!(out[0].len(), expected.len());
    for (i, (v, e)) in out[0].iter().zip(&expected).enumerate() {
        assert_close(f64::from(*v), *e, &format!("regression output {i}"));
    }
}

#[test]
fn committed_published_models_reproduce_golden_values() {
    check_models_in(&published_models_dir());
}

#[test]
fn import_is_reproducible_and_matches_the_committed_files() {
    let npz_dir = reference_dir().join("published_weights");
    assert!(
        npz_dir.is_dir(),
        "published weights missing at {}",
        npz_dir.display()
    );
    let out = tempfile::tempdir().expect("temp dir");
    let imported = import_published(&npz_dir, out.path()).expect("import succeeds");
    assert_eq!(imported.len(), 3);
    for m in &imported {
        for path in [&m.onnx_path, &m.card_path] {
            let name = path.file_name().expect("file name");
            let committed = published_models_dir().join(name);
            let fresh = std::fs::read(path).expect("fresh file");
            let old = std::fs::read(&committed)
                .unwrap_or_else(|e| panic!("committed {} unreadable: {e}", committed.display()));
            assert!(
                fresh == old,
                "{} differs from a fresh import — rerun the import (see its card's provenance.command)",
                committed.display()
            );
        }
    }
    check_models_in(out.path());
}

#[test]
fn batch_results_do_not_depend_on_batch_size() {
    let golden = golden();
    let cond: Vec<f32> = floats(&golden["cond200"], "cond200")
        .iter()
        .map(|&v| v as f32)
        .collect();
    let g = LearnedModel::load(
        &published_models_dir().join("gain_estimator.onnx"),
        ModelKind::GainMlp,
    )
    .expect("loads");
    let poses: Vec<(f64, f64, f64)> = (0..50)
        .map(|i| {
            (
                f64::from(i % 11) - 5.0,
                f64::from(i % 7) - 3.0,
                f64::from(i) * 0.13,
            )
        })
        .collect();
    let mut rows = Vec::new();
    for &(dx, dy, yaw) in &poses {
        push_gain_mlp_row(&mut rows, dx, dy, yaw, &cond);
    }
    let batched = g.run(poses.len(), &[&rows]).expect("runs")[0].clone();
    for (i, chunk) in rows.chunks(203).enumerate() {
        let single = g.run(1, &[chunk]).expect("runs")[0][0];
        assert!(
            (single - batched[i]).abs() <= 1e-5 * single.abs().max(1.0),
            "sample {i}: {single} vs {}",
            batched[i]
        );
    }
}

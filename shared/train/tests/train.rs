//! Training on a tiny generated dataset: every model learns (validation loss goes down), exports to an
//! ONNX + card that tract reproduces, and a checkpointed run resumes where it stopped.

use std::sync::OnceLock;
use vantage_learn::{LearnedModel, ModelKind};
use vantage_train::dataset::{generate, Dataset, DatasetConfig, Shard};
use vantage_train::train::{train, ModelType, TrainConfig, TrainEvent, Trained};

fn dataset() -> &'static Dataset {
    static DS: OnceLock<Dataset> = OnceLock::new();
    DS.get_or_init(|| {
        let config = DatasetConfig {
            worlds: 6,
            base_seed: 9_000,
            label_samples: 10,
            label_runs: 6,
            yaws_per_position: 2,
            negatives_per_map: 6,
            maps_per_world: 3,
            explore_steps: 12,
            ..DatasetConfig::default()
        };
        generate(&config, Shard::WHOLE, &|_| {}).expect("generates")
    })
}

fn small(model: ModelType, epochs: usize) -> TrainConfig {
    TrainConfig {
        hidden: 32,
        batch_size: 16,
        max_epochs: epochs,
        patience: epochs,
        learning_rate: 3e-3,
        val_fraction: 0.34,
        ..TrainConfig::for_model(model)
    }
}

fn run(config: &TrainConfig) -> Trained {
    train(dataset(), config, None, &mut |_| {}).expect("trains")
}

#[test]
fn every_model_lowers_its_validation_loss_and_exports_what_it_learned() {
    let ds = dataset();
    let dir = tempfile::tempdir().expect("tempdir");
    for model in ModelType::ALL {
        let t = run(&small(model, 12));
        let first = t.history[0].val_loss;
        let best = t.best_val_loss();
        assert!(
            best < first,
            "{}: best validation loss {best} not below the first epoch's {first}",
            model.as_str()
        );
        assert!(t.split.train_worlds >= 1 && t.split.val_worlds >= 1);

        let (onnx, card) = t
            .export(dir.path(), model.as_str(), "cargo test")
            .expect("exports");
        assert!(card.exists());
        let kind = match model {
            ModelType::Cvae | ModelType::CvaeJoint => ModelKind::CvaeDecoder,
            ModelType::GainMlp => ModelKind::GainMlp,
            ModelType::GainCnn => ModelKind::GainCnn,
            ModelType::Imitation => ModelKind::Imitation,
        };
        let loaded = LearnedModel::load(&onnx, kind).expect("loads with its card");
        // Raw inputs from the dataset rows, in the graph's layout.
        let rows: Vec<usize> = (0..8).map(|i| i * (ds.len() / 8)).collect();
        let mut inputs: Vec<Vec<f32>> = vec![Vec::new(); loaded.input_lens().len()];
        for &r in &rows {
            let [dx, dy, yaw] = ds.action_row(r);
            match model {
                ModelType::Cvae | ModelType::CvaeJoint => {
                    inputs[0].extend([0.3, -1.0, 0.5]);
                    inputs[1].extend_from_slice(ds.cond_row(r));
                }
                ModelType::Imitation => inputs[0].extend_from_slice(ds.cond_row(r)),
                ModelType::GainMlp => vantage_learn::layout::push_gain_mlp_row(
                    &mut inputs[0],
                    f64::from(dx),
                    f64::from(dy),
                    f64::from(yaw),
                    ds.cond_row(r),
                ),
                ModelType::GainCnn => {
                    inputs[0].extend(ds.map25_row(r).iter().map(|&v| f32::from(v)));
                    inputs[1].extend(vantage_learn::layout::cnn_pose_features(
                        f64::from(dx),
                        f64::from(dy),
                        f64::from(yaw),
                    ));
                }
            }
        }
        let refs: Vec<&[f32]> = inputs.iter().map(Vec::as_slice).collect();
        let want = t.forward_raw(rows.len(), &refs).expect("burn forward");
        let got = &loaded.run(rows.len(), &refs).expect("tract runs")[0];
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-3 * w.abs().max(1.0),
                "{}: onnx {g} vs burn {w}",
                model.as_str()
            );
        }
    }
}

#[test]
fn a_checkpointed_run_resumes_where_it_stopped() {
    let config = small(ModelType::GainMlp, 4);
    let whole = run(&config);
    let dir = tempfile::tempdir().expect("tempdir");
    let first = train(
        dataset(),
        &TrainConfig {
            max_epochs: 2,
            ..config.clone()
        },
        Some(dir.path()),
        &mut |_| {},
    )
    .expect("trains");
    assert_eq!(first.history.len(), 2);
    assert!(!first.resumed);
    let mut epochs_seen = Vec::new();
    let resumed = train(dataset(), &config, Some(dir.path()), &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            epochs_seen.push(r.epoch);
        }
    })
    .expect("resumes");
    assert!(resumed.resumed);
    assert_eq!(epochs_seen, vec![3, 4], "only the missing epochs run");
    let losses = |t: &Trained| -> Vec<(f64, f64)> {
        t.history
            .iter()
            .map(|r| (r.train_loss, r.val_loss))
            .collect()
    };
    let (a, b) = (losses(&whole), losses(&resumed));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (x.0 - y.0).abs() <= 1e-5 * x.0.abs().max(1.0)
                && (x.1 - y.1).abs() <= 1e-5 * x.1.abs().max(1.0),
            "resumed {y:?} vs uninterrupted {x:?}"
        );
    }
    // Other settings in the same folder are refused.
    let e = train(
        dataset(),
        &TrainConfig {
            hidden: 16,
            ..config
        },
        Some(dir.path()),
        &mut |_| {},
    )
    .expect_err("other settings");
    assert!(e.to_string().contains("other training settings"), "{e}");
}

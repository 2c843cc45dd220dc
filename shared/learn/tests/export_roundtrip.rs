//! Models built with the graph builder compute, through tract, what the layers say — for any batch size.

mod common;

use common::{card_for, reference_forward, small_mlp, tensor, Lcg};
use vantage_learn::card::write_model_and_card;
use vantage_learn::export::{encode_model, mlp_model};
use vantage_learn::{LearnedModel, ModelKind};

#[test]
fn mlp_with_batch_norm_matches_a_plain_forward_pass_for_any_batch() {
    let spec = small_mlp(42, 13, 32, 5);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("mlp.onnx");
    let mut card = card_for(
        ModelKind::GainMlp,
        vec![tensor("x", &[13])],
        vec![tensor("y", &[5])],
    );
    write_model_and_card(
        &path,
        &encode_model(&mlp_model(&spec).expect("builds")),
        &mut card,
    )
    .expect("writes");
    let model = LearnedModel::load(&path, ModelKind::GainMlp).expect("loads");
    let mut rng = Lcg(1);
    for n in [1usize, 7, 50] {
        let x = rng.vec(13 * n);
        let out = model.run(n, &[&x]).expect("runs");
        assert_eq!(out[0].len(), 5 * n);
        for (i, sample) in x.chunks(13).enumerate() {
            let expected = reference_forward(&spec.layers, sample);
            for (j, e) in expected.iter().enumerate() {
                let got = f64::from(out[0][i * 5 + j]);
                assert!(
                    (got - e).abs() <= 1e-4 * e.abs().max(1.0),
                    "N={n} sample {i} out {j}: {got} vs {e}"
                );
            }
        }
    }
}

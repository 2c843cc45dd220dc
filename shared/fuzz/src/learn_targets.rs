//! The targets of the learned models' files (the `learn` feature: vantage-learn, whose
//! dependencies include tract): `.npy`, `.npz`, model cards and ONNX graphs. Each ignores the
//! decoder's `Err`: refusing bad bytes with an error is the expected outcome; only a panic (or an
//! abort) is a finding.

use std::path::Path;
use std::sync::OnceLock;

use vantage_learn::card::{Dim, ModelCard, Normalisation, Provenance, TensorSpec, CARD_FORMAT};
use vantage_learn::export::{encode_model, mlp_model, Dense, Layer, MlpSpec, BATCH_DIM};
use vantage_learn::{pb, LearnedModel, ModelKind};

/// One `.npy` file, read as any type and as each typed array the datasets read.
pub fn npy(bytes: &[u8]) {
    use vantage_learn::npy::{decode, parse_npy};
    if let Ok(a) = parse_npy(bytes) {
        let n = a.shape.iter().product::<usize>();
        assert_eq!(a.to_f32().len(), n, "values and shape disagree");
    }
    let _ = decode::<f32>(bytes);
    let _ = decode::<u8>(bytes);
    let _ = decode::<u32>(bytes);
}

/// An `.npz` archive.
pub fn npz(bytes: &[u8]) {
    if let Ok(npz) = vantage_learn::npz::Npz::from_bytes(bytes, Path::new("fuzz.npz")) {
        let keys: Vec<String> = npz.keys().map(String::from).collect();
        for k in keys {
            let _ = npz.f32_with_shape(&k, &[1]);
        }
    }
}

/// A tiny valid model (3 → 2, one dense layer) and its card, made once.
pub fn tiny_model() -> &'static (Vec<u8>, ModelCard) {
    static TINY: OnceLock<(Vec<u8>, ModelCard)> = OnceLock::new();
    TINY.get_or_init(|| {
        let weights = (0..6).map(|i| i as f32 * 0.25 - 0.5).collect();
        let dense = Dense::new(3, 2, weights, vec![0.1, -0.1]);
        #[allow(clippy::expect_used)] // constant, valid weights: a failure is a bug here
        let proto = mlp_model(&MlpSpec {
            graph_name: "fuzz".into(),
            input_name: "x".into(),
            in_dim: 3,
            layers: vec![Layer::Dense(dense.expect("valid layer")), Layer::Relu],
            output_name: "y".into(),
        })
        .expect("valid graph");
        let bytes = encode_model(&proto);
        let mut card = card_for(
            ModelKind::GainMlp,
            vec![spec("x", &[3])],
            vec![spec("y", &[2])],
        );
        card.stamp(&bytes);
        (bytes, card)
    })
}

fn spec(name: &str, dims: &[usize]) -> TensorSpec {
    TensorSpec::batched_f32(name, dims, "fuzz values", "-")
}

fn card_for(kind: ModelKind, inputs: Vec<TensorSpec>, outputs: Vec<TensorSpec>) -> ModelCard {
    ModelCard {
        format: CARD_FORMAT.into(),
        name: "fuzz".into(),
        kind,
        description: "a card made by the onnx fuzz target".into(),
        input_layout_version: "fuzz-v1".into(),
        trained_for: Default::default(),
        inputs,
        outputs,
        normalisation: Normalisation::default(),
        provenance: Provenance {
            source: "fuzz".into(),
            source_sha256: None,
            dataset: "none".into(),
            command: "cargo fuzz".into(),
            tool: "vantage-fuzz".into(),
        },
        validation: None,
        choices: Vec::new(),
        model_sha256: String::new(),
        model_bytes: 0,
    }
}

/// A model card (JSON), loaded with the tiny model's bytes: every card check up to the smoke run.
pub fn model_card(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let card_path = Path::new("fuzz.card.json");
    if let Ok(card) = vantage_learn::model::parse_card(text, card_path) {
        let (model, _) = tiny_model();
        let _ = LearnedModel::from_parts(card, card_path, model, Path::new("fuzz.onnx"), None);
    }
}

/// The per-sample dims a graph value declares (`None` when not all fixed).
fn value_dims(v: &pb::ValueInfoProto) -> Option<Vec<usize>> {
    use pb::tensor_shape_proto::dimension::Value;
    use pb::type_proto::Value as T;
    let Some(T::TensorType(t)) = v.r#type.as_ref()?.value.as_ref() else {
        return None;
    };
    let dims = &t.shape.as_ref()?.dim;
    dims.iter()
        .skip(1)
        .map(|d| match d.value {
            Some(Value::DimValue(n)) => usize::try_from(n).ok(),
            _ => None,
        })
        .collect()
}

/// ONNX bytes, loaded with a card made for them (names and shapes from the graph, checksum
/// stamped), so that tract's decoding, typing, optimisation and the smoke run see every graph.
pub fn onnx(bytes: &[u8]) {
    use prost::Message;
    let Ok(proto) = pb::ModelProto::decode(bytes) else {
        return;
    };
    let Some(graph) = proto.graph.as_ref() else {
        return;
    };
    let init: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let specs = |values: &[pb::ValueInfoProto], inputs: bool| -> Vec<TensorSpec> {
        values
            .iter()
            .filter(|v| !(inputs && init.contains(v.name.as_str())))
            .map(|v| {
                let mut s = spec(&v.name, &value_dims(v).unwrap_or_else(|| vec![1]));
                if s.shape.is_empty() {
                    s.shape.push(Dim::Symbol(BATCH_DIM.into()));
                }
                s
            })
            .collect()
    };
    let mut card = card_for(
        ModelKind::GainMlp,
        specs(&graph.input, true),
        specs(&graph.output, false),
    );
    card.stamp(bytes);
    let _ = LearnedModel::from_parts(
        card,
        Path::new("fuzz.card.json"),
        bytes,
        Path::new("fuzz.onnx"),
        None,
    );
}

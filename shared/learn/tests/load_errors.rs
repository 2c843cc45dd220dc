//! Every way a model or its card can be wrong ends in a typed error that names the file and the
//! problem — never in a model that loads and answers wrongly.

mod common;

use std::path::{Path, PathBuf};

use common::{card_for, small_mlp, tensor, write_small_model};
use vantage_learn::card::{card_path_for, write_model_and_card, Dim, ModelCard};
use vantage_learn::export::{encode_model, mlp_model, Dense, Layer};
use vantage_learn::{LearnedModel, ModelKind, ModelLoadError, RunError};

fn setup() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = write_small_model(dir.path(), "m");
    (dir, path)
}

fn load_err(path: &Path) -> ModelLoadError {
    match LearnedModel::load(path, ModelKind::GainMlp) {
        Ok(_) => panic!("{} loaded but should not have", path.display()),
        Err(e) => e,
    }
}

fn read_card(path: &Path) -> ModelCard {
    serde_json::from_str(&std::fs::read_to_string(card_path_for(path)).expect("card"))
        .expect("parses")
}

fn write_card(path: &Path, card: &ModelCard) {
    std::fs::write(card_path_for(path), card.to_json()).expect("writes card");
}

fn assert_names(err: &ModelLoadError, file: &Path, words: &[&str]) {
    let msg = err.to_string();
    let name = file.file_name().expect("name").to_string_lossy();
    assert!(
        msg.contains(name.as_ref()),
        "error does not name {name}: {msg}"
    );
    for w in words {
        assert!(msg.contains(w), "error lacks {w:?}: {msg}");
    }
}

#[test]
fn a_valid_model_loads_and_runs_any_batch() {
    let (_dir, path) = setup();
    let model = LearnedModel::load(&path, ModelKind::GainMlp).expect("loads");
    assert_eq!(model.input_lens(), vec![3]);
    assert_eq!(model.output_lens(), vec![2]);
    for n in [0usize, 1, 2, 17] {
        let x = vec![0.25f32; 3 * n];
        let out = model.run(n, &[&x]).expect("runs");
        assert_eq!(out[0].len(), 2 * n);
    }
}

#[test]
fn missing_model_file() {
    let (_dir, path) = setup();
    std::fs::remove_file(&path).expect("removes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::ReadModel { .. }), "{err:?}");
    assert_names(&err, &path, &["cannot read"]);
}

#[test]
fn missing_card() {
    let (_dir, path) = setup();
    let card = card_path_for(&path);
    std::fs::remove_file(&card).expect("removes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::ReadCard { .. }), "{err:?}");
    assert_names(&err, &card, &["needs its card"]);
}

#[test]
fn corrupt_card() {
    let (_dir, path) = setup();
    let card = card_path_for(&path);
    std::fs::write(&card, "{ this is not json").expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::ParseCard { .. }), "{err:?}");
    assert_names(&err, &card, &["not a valid card"]);
}

#[test]
fn truncated_card() {
    let (_dir, path) = setup();
    let card = card_path_for(&path);
    let text = std::fs::read_to_string(&card).expect("reads");
    std::fs::write(&card, &text[..text.len() / 2]).expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::ParseCard { .. }), "{err:?}");
    assert_names(&err, &card, &["EOF"]);
}

#[test]
fn card_with_an_unknown_field_or_format() {
    let (_dir, path) = setup();
    let card = card_path_for(&path);
    let text = std::fs::read_to_string(&card).expect("reads");
    std::fs::write(
        &card,
        text.replacen("\"name\"", "\"colour\": 1, \"name\"", 1),
    )
    .expect("writes");
    let err = load_err(&path);
    assert_names(&err, &card, &["unknown field `colour`"]);

    let (_dir, path) = setup();
    let mut c = read_card(&path);
    c.format = "vantage-model-card/99".into();
    write_card(&path, &c);
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::CardFormat { .. }), "{err:?}");
    assert_names(&err, &card_path_for(&path), &["vantage-model-card/99"]);
}

#[test]
fn wrong_kind() {
    let (_dir, path) = setup();
    let err = match LearnedModel::load(&path, ModelKind::GainCnn) {
        Ok(_) => panic!("loaded as the wrong kind"),
        Err(e) => e,
    };
    assert!(matches!(err, ModelLoadError::WrongKind { .. }), "{err:?}");
    assert_names(
        &err,
        &card_path_for(&path),
        &["kind is gain_mlp, expected gain_cnn"],
    );
}

#[test]
fn truncated_model() {
    let (_dir, path) = setup();
    let bytes = std::fs::read(&path).expect("reads");
    std::fs::write(&path, &bytes[..bytes.len() - 10]).expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::Checksum { .. }), "{err:?}");
    assert_names(&err, &path, &["size is", "truncated"]);
}

#[test]
fn corrupted_model_of_the_same_size() {
    let (_dir, path) = setup();
    let mut bytes = std::fs::read(&path).expect("reads");
    let last = bytes.len() - 20; // inside the weights
    bytes[last] ^= 0x40;
    std::fs::write(&path, &bytes).expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::Checksum { .. }), "{err:?}");
    assert_names(&err, &path, &["SHA-256"]);
}

#[test]
fn bytes_that_are_not_onnx_even_with_a_matching_card() {
    let (_dir, path) = setup();
    let mut card = read_card(&path);
    let garbage = b"\xff\xff\xff\xff this is not a protobuf".to_vec();
    write_model_and_card(&path, &garbage, &mut card).expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::Decode { .. }), "{err:?}");
    assert_names(&err, &path, &["not a valid ONNX model"]);

    // A model cut short but re-stamped (so the checksum agrees): still refused.
    let (_dir, path) = setup();
    let mut card = read_card(&path);
    let bytes = std::fs::read(&path).expect("reads");
    write_model_and_card(&path, &bytes[..bytes.len() / 2], &mut card).expect("writes");
    let err = load_err(&path);
    assert!(
        matches!(
            err,
            ModelLoadError::Decode { .. }
                | ModelLoadError::Tract { .. }
                | ModelLoadError::CardMismatch { .. }
        ),
        "{err:?}"
    );
    assert_names(&err, &path, &[]);
}

#[test]
fn card_shape_differs_from_the_model() {
    let (_dir, path) = setup();
    let mut card = read_card(&path);
    card.inputs[0].shape = vec![Dim::Symbol("N".into()), Dim::Fixed(5)];
    write_card(&path, &card);
    let err = load_err(&path);
    assert!(
        matches!(err, ModelLoadError::CardMismatch { .. }),
        "{err:?}"
    );
    assert_names(
        &err,
        &path,
        &["input `x` has shape [N, 3] in the graph, the card says [N, 5]"],
    );

    let (_dir, path) = setup();
    let mut card = read_card(&path);
    card.outputs[0].shape = vec![Dim::Symbol("N".into()), Dim::Fixed(1)];
    write_card(&path, &card);
    let err = load_err(&path);
    assert_names(
        &err,
        &path,
        &["output `y` has shape [N, 2] in the graph, the card says [N, 1]"],
    );
}

#[test]
fn card_without_a_batch_dimension() {
    let (_dir, path) = setup();
    let mut card = read_card(&path);
    card.inputs[0].shape = vec![Dim::Fixed(1), Dim::Fixed(3)];
    write_card(&path, &card);
    let err = load_err(&path);
    assert!(
        matches!(err, ModelLoadError::CardMismatch { .. }),
        "{err:?}"
    );
    assert_names(&err, &path, &["first dimension must be the batch"]);
}

#[test]
fn card_names_other_tensors() {
    let (_dir, path) = setup();
    let mut card = read_card(&path);
    card.inputs[0].name = "features".into();
    write_card(&path, &card);
    let err = load_err(&path);
    assert_names(
        &err,
        &path,
        &["graph inputs are [\"x\"], the card lists [\"features\"]"],
    );
}

#[test]
fn a_model_wired_for_another_input_width() {
    // The graph was built for 4 inputs but its card (correctly stamped) claims 3.
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("w.onnx");
    let bytes = encode_model(&mlp_model(&small_mlp(3, 4, 4, 2)).expect("builds"));
    let mut card = card_for(
        ModelKind::GainMlp,
        vec![tensor("x", &[3])],
        vec![tensor("y", &[2])],
    );
    write_model_and_card(&path, &bytes, &mut card).expect("writes");
    let err = load_err(&path);
    assert!(
        matches!(err, ModelLoadError::CardMismatch { .. }),
        "{err:?}"
    );
    assert_names(&err, &path, &["[N, 4] in the graph, the card says [N, 3]"]);
}

#[test]
fn non_finite_weights_fail_the_smoke_run() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("nan.onnx");
    let spec = vantage_learn::export::MlpSpec {
        graph_name: "nan".into(),
        input_name: "x".into(),
        in_dim: 3,
        layers: vec![Layer::Dense(
            Dense::new(3, 2, vec![0.0; 6], vec![f32::NAN, 0.0]).expect("valid"),
        )],
        output_name: "y".into(),
    };
    let bytes = encode_model(&mlp_model(&spec).expect("builds"));
    let mut card = card_for(
        ModelKind::GainMlp,
        vec![tensor("x", &[3])],
        vec![tensor("y", &[2])],
    );
    write_model_and_card(&path, &bytes, &mut card).expect("writes");
    let err = load_err(&path);
    assert!(matches!(err, ModelLoadError::SmokeRun { .. }), "{err:?}");
    assert_names(&err, &path, &["NaN"]);
}

#[test]
fn onnx_metadata_disagreeing_with_the_card() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("meta.onnx");
    let mut model = mlp_model(&small_mlp(7, 3, 4, 2)).expect("builds");
    model
        .metadata_props
        .push(vantage_learn::pb::StringStringEntryProto {
            key: "vantage.kind".into(),
            value: "imitation".into(),
        });
    let mut card = card_for(
        ModelKind::GainMlp,
        vec![tensor("x", &[3])],
        vec![tensor("y", &[2])],
    );
    write_model_and_card(&path, &encode_model(&model), &mut card).expect("writes");
    let err = load_err(&path);
    assert_names(
        &err,
        &path,
        &["vantage.kind = \"imitation\", the card says \"gain_mlp\""],
    );
}

#[test]
fn run_refuses_wrong_inputs() {
    let (_dir, path) = setup();
    let model = LearnedModel::load(&path, ModelKind::GainMlp).expect("loads");
    let x = vec![0.0f32; 5];
    match model.run(2, &[&x]) {
        Err(e @ RunError::InputLength { .. }) => {
            assert!(e.to_string().contains("batch 2 × 3 needs 6"), "{e}")
        }
        other => panic!("expected InputLength, got {other:?}"),
    }
    match model.run(1, &[&x[..3], &x[..3]]) {
        Err(RunError::InputCount {
            expected: 1,
            found: 2,
            ..
        }) => {}
        other => panic!("expected InputCount, got {other:?}"),
    }
}

#[test]
fn a_card_whose_shapes_overflow_or_are_huge_is_refused_before_any_allocation() {
    let (_dir, path) = setup();
    let bytes = std::fs::read(&path).expect("model");
    let card_path = card_path_for(&path);
    for dims in [
        vec![Dim::Fixed(usize::MAX), Dim::Fixed(2)],
        vec![Dim::Fixed(1 << 20), Dim::Fixed(1 << 20)],
    ] {
        let mut card = read_card(&path);
        card.inputs[0].shape.truncate(1);
        card.inputs[0].shape.extend(dims);
        let err =
            LearnedModel::from_parts(card, &card_path, &bytes, &path, None).expect_err("too large");
        assert!(
            matches!(err, ModelLoadError::CardMismatch { .. }),
            "{err:?}"
        );
        assert_names(&err, &path, &["values per sample"]);
    }
    // The in-memory entry point is the loader itself: the same files load through it.
    let card = vantage_learn::model::parse_card(
        &std::fs::read_to_string(&card_path).expect("card"),
        &card_path,
    )
    .expect("parses");
    let model = LearnedModel::from_parts(card, &card_path, &bytes, &path, Some(ModelKind::GainMlp))
        .expect("loads");
    assert_eq!(model.input_lens(), vec![3]);
    let err = vantage_learn::model::parse_card("{\"format\": 1", &card_path).expect_err("cut");
    assert_names(&err, &card_path, &["not a valid card"]);
}

#[test]
fn a_graph_output_that_nothing_produces_is_a_decode_error_not_a_tract_panic() {
    // Found by the `onnx` fuzz target: tract indexed its name map with the output's name.
    use prost::Message;
    let (_dir, path) = setup();
    let bytes = std::fs::read(&path).expect("model");
    let mut proto = vantage_learn::pb::ModelProto::decode(bytes.as_slice()).expect("decodes");
    proto.graph.as_mut().expect("graph").output[0].name = "nowhere".into();
    let bytes = proto.encode_to_vec();
    let mut card = read_card(&path);
    card.outputs[0].name = "nowhere".into();
    card.stamp(&bytes);
    let err = LearnedModel::from_parts(card, &card_path_for(&path), &bytes, &path, None)
        .expect_err("dangling output");
    assert!(matches!(err, ModelLoadError::Decode { .. }), "{err:?}");
    assert_names(&err, &path, &["nowhere", "produced by no node"]);
}

#[test]
fn a_tensor_of_strings_stored_as_raw_bytes_is_a_decode_error_not_a_tract_panic() {
    // Found by the `onnx` fuzz target (coverage-guided, fuzz/learn/): tract-onnx reads raw bytes
    // for numbers and booleans only and panicked ("not implemented: FIXME, raw tensor loading").
    use prost::Message;
    let (_dir, path) = setup();
    let bytes = std::fs::read(&path).expect("model");
    let card = read_card(&path);
    let with_type = |data_type: i32| {
        let mut proto = vantage_learn::pb::ModelProto::decode(bytes.as_slice()).expect("decodes");
        let graph = proto.graph.as_mut().expect("graph");
        let weights = &mut graph.initializer[0];
        assert!(
            !weights.raw_data.is_empty(),
            "the small model stores its weights raw"
        );
        weights.data_type = data_type;
        let bytes = proto.encode_to_vec();
        let mut card = card.clone();
        card.stamp(&bytes);
        LearnedModel::from_parts(card, &card_path_for(&path), &bytes, &path, None)
    };
    use vantage_learn::pb::tensor_proto::DataType;
    for bad in [DataType::String, DataType::Complex64, DataType::Bfloat16] {
        let err = with_type(bad as i32).expect_err("not loadable from raw bytes");
        assert!(matches!(err, ModelLoadError::Decode { .. }), "{err:?}");
        let name = {
            let proto = vantage_learn::pb::ModelProto::decode(bytes.as_slice()).expect("decodes");
            proto.graph.expect("graph").initializer[0].name.clone()
        };
        assert_names(
            &err,
            &path,
            &[&name, "raw bytes", &(bad as i32).to_string()],
        );
    }
    // The check lets every type tract reads raw through to tract (a float model still loads).
    with_type(DataType::Float as i32).expect("the model as it was");
}

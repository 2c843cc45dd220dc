//! Import of the authors' published weights (`published_weights/*.npz`, PyTorch parameter names) into
//! the crate's ONNX + card form, with the original input convention ([`LAYOUT_ORIGINAL_V1`]).
//!
//! Three models exist (docs/original-code.md §12.1): the gain estimator G (203 → 24 → 24 → 1), the CNN gain
//! model (§9.5) and the imitation regression (200 → 512 → 512 → 512 → 3). The CVAE weights were never
//! published. The import is deterministic: the same `.npz` files give byte-identical `.onnx` and card
//! files (no timestamps, no absolute paths).

use std::path::{Path, PathBuf};

use crate::card::{
    write_model_and_card, CardWriteError, ModelCard, ModelKind, Normalisation, Provenance,
    TensorSpec, CARD_FORMAT,
};
use crate::export::{
    cnn_gain_model, cnn_names, mlp_model, BatchNorm, CnnGainWeights, Conv2d, Dense, ExportError,
    Layer, MlpSpec,
};
use crate::layout::{
    CNN_MAP_SIDE, CNN_POSE_LEN, CONDITION_LEN, GAIN_MLP_INPUT_LEN, LAYOUT_ORIGINAL_V1, VIEW_LEN,
};
use crate::npz::{Npz, NpzError};

/// File stem of the published G (`gain_estimator.npz` → `gain_estimator.onnx`).
pub const GAIN_MLP_STEM: &str = "gain_estimator";
/// File stem of the published CNN gain model.
pub const GAIN_CNN_STEM: &str = "cnn_gain_estimator";
/// File stem of the published imitation regression.
pub const IMITATION_STEM: &str = "regression";

/// The command recorded in the cards' provenance.
pub const IMPORT_COMMAND: &str =
    "cargo run -p vantage-learn --example import_published -- tests/fixtures/reference/published_weights models/published";

/// Input and output names of the published MLP models.
pub mod names {
    /// G's `(N, 203)` input.
    pub const GAIN_MLP_INPUT: &str = "pose_condition";
    /// G's `(N, 1)` output.
    pub const GAIN_MLP_OUTPUT: &str = "gain";
    /// Imitation's `(N, 200)` input.
    pub const IMITATION_INPUT: &str = "condition";
    /// Imitation's `(N, 3)` output.
    pub const IMITATION_OUTPUT: &str = "view";
}

/// Why the import failed.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A weight file could not be read or lacks a tensor.
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// The weights don't make a valid network.
    #[error("building the ONNX graph: {0}")]
    Export(#[from] ExportError),
    /// The output could not be written.
    #[error(transparent)]
    Write(#[from] CardWriteError),
    /// The output folder could not be created.
    #[error("{path}: cannot create the output folder: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A source file could not be read for its checksum.
    #[error("{path}: cannot read: {source}")]
    ReadSource {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// One model written by [`import_published`].
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedModel {
    /// Its kind.
    pub kind: ModelKind,
    /// The `.onnx` file.
    pub onnx_path: PathBuf,
    /// Its card.
    pub card_path: PathBuf,
    /// Size of the `.onnx` file.
    pub onnx_bytes: u64,
}

/// Imports `gain_estimator.npz`, `cnn_gain_estimator.npz` and `regression.npz` from `npz_dir` into
/// `<stem>.onnx` + `<stem>.card.json` in `out_dir` (created if needed).
pub fn import_published(npz_dir: &Path, out_dir: &Path) -> Result<Vec<ImportedModel>, ImportError> {
    std::fs::create_dir_all(out_dir).map_err(|source| ImportError::CreateDir {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut done = Vec::new();
    for (stem, build) in [
        (
            GAIN_MLP_STEM,
            gain_mlp as fn(&Npz, Provenance) -> Result<(Vec<u8>, ModelCard), ImportError>,
        ),
        (GAIN_CNN_STEM, gain_cnn),
        (IMITATION_STEM, imitation),
    ] {
        let npz_path = npz_dir.join(format!("{stem}.npz"));
        let npz = Npz::read(&npz_path)?;
        let source_bytes = std::fs::read(&npz_path).map_err(|source| ImportError::ReadSource {
            path: npz_path.clone(),
            source,
        })?;
        let provenance = Provenance {
            source: format!(
                "published_weights/{stem}.npz — the authors' experiments/models/{stem}.pt \
                 (ethz-asl/cvae_exploration_planning af431fb), parameters exported without prefix"
            ),
            source_sha256: Some(crate::card::sha256_hex(&source_bytes)),
            dataset: "the authors' (unpublished) training data; see docs/original-code.md §9–§10"
                .to_string(),
            command: IMPORT_COMMAND.to_string(),
            tool: format!("vantage-learn {}", env!("CARGO_PKG_VERSION")),
        };
        let (bytes, mut card) = build(&npz, provenance)?;
        let onnx_path = out_dir.join(format!("{stem}.onnx"));
        let card_path = write_model_and_card(&onnx_path, &bytes, &mut card)?;
        done.push(ImportedModel {
            kind: card.kind,
            onnx_path,
            card_path,
            onnx_bytes: bytes.len() as u64,
        });
    }
    Ok(done)
}

fn dense(npz: &Npz, key: &str, in_dim: usize, out_dim: usize) -> Result<Dense, ImportError> {
    let weight = npz.f32_with_shape(&format!("{key}.weight"), &[out_dim, in_dim])?;
    let bias = npz.f32_with_shape(&format!("{key}.bias"), &[out_dim])?;
    Ok(Dense::new(in_dim, out_dim, weight, bias)?)
}

fn batch_norm(npz: &Npz, key: &str, features: usize) -> Result<BatchNorm, ImportError> {
    let get = |p: &str| npz.f32_with_shape(&format!("{key}.{p}"), &[features]);
    Ok(BatchNorm::new(
        get("weight")?,
        get("bias")?,
        get("running_mean")?,
        get("running_var")?,
        BatchNorm::TORCH_EPS,
    )?)
}

fn conv(npz: &Npz, key: &str, in_c: usize, out_c: usize, k: usize) -> Result<Conv2d, ImportError> {
    let weight = npz.f32_with_shape(&format!("{key}.weight"), &[out_c, in_c, k, k])?;
    let bias = npz.f32_with_shape(&format!("{key}.bias"), &[out_c])?;
    Ok(Conv2d::new(in_c, out_c, [k, k], weight, bias)?)
}

const CONDITION_LAYOUT: &str = "200-value one-hot map condition (original-v1): the 50×50 local map max-pooled \
    to 10×10 blocks (occupied > unknown > free), block k = 10·ii + jj (ii = x block); [k] = 1 if block k is free, \
    [100 + k] = 1 if occupied, unknown = both 0";

/// The parts of a published model's card that differ between the three.
struct CardText<'a> {
    kind: ModelKind,
    name: &'a str,
    description: &'a str,
    inputs: Vec<TensorSpec>,
    outputs: Vec<TensorSpec>,
    note: &'a str,
    choices: Vec<String>,
}

fn card(t: CardText<'_>, provenance: Provenance) -> ModelCard {
    let CardText {
        kind,
        name,
        description,
        inputs,
        outputs,
        note,
        choices,
    } = t;
    ModelCard {
        format: CARD_FORMAT.to_string(),
        name: name.to_string(),
        kind,
        description: description.to_string(),
        input_layout_version: LAYOUT_ORIGINAL_V1.to_string(),
        // The authors trained at 0.2 m, a 50-cell L_t and their 90° / 5 m camera (docs/original-code.md).
        trained_for: crate::card::TrainingGeometry::PAPER,
        inputs,
        outputs,
        normalisation: Normalisation {
            inputs: Vec::new(),
            outputs: Vec::new(),
            note: note.to_string(),
        },
        provenance,
        validation: None,
        choices,
        model_sha256: String::new(),
        model_bytes: 0,
    }
}

fn gain_mlp(npz: &Npz, provenance: Provenance) -> Result<(Vec<u8>, ModelCard), ImportError> {
    const H: usize = 24;
    let layers = vec![
        Layer::Dense(dense(npz, "linear1", GAIN_MLP_INPUT_LEN, H)?),
        Layer::Relu,
        Layer::Dense(dense(npz, "linear2", H, H)?),
        Layer::Relu,
        Layer::Dense(dense(npz, "linear3", H, 1)?),
    ];
    let model = mlp_model(&MlpSpec {
        graph_name: "published_gain_estimator".into(),
        input_name: names::GAIN_MLP_INPUT.into(),
        in_dim: GAIN_MLP_INPUT_LEN,
        layers,
        output_name: names::GAIN_MLP_OUTPUT.into(),
    })?;
    let description = "The authors' gain estimator G (model.GainEstimator, 203 → 24 → ReLU → 24 → ReLU → 1; \
        dropout 0.1 after the first ReLU is an eval-mode no-op). Predicts the gain of a candidate view from its \
        pose relative to the robot and the map condition; used by CVAE+G and Uniform+G.";
    let bytes = crate::export::with_vantage_metadata(model, ModelKind::GainMlp, description);
    let card = card(
 CardText {
kind: ModelKind::GainMlp,
name: "published-gain-estimator",
description,
inputs: vec![TensorSpec::batched_f32(
            names::GAIN_MLP_INPUT,
            &[GAIN_MLP_INPUT_LEN],
            &format!(
                "[r, θ, ψ] then the condition. r = √(dx² + dy²) in voxels (unnormalised), θ = atan2(dy, dx) in rad, \
                 ψ = yaw − θ reduced by 2π once if ≥ 2π (ψ ∈ (−π, 3π)); dx, dy robot-relative in voxels, yaw \
                 absolute in rad (layout::coord_transform). Then the {CONDITION_LAYOUT}."
            ),
            "mixed: voxels, rad, one-hot",
        )],
outputs: vec![TensorSpec::batched_f32(
            names::GAIN_MLP_OUTPUT,
            &[1],
            "predicted gain of the view, ≈ −2.5 … 2 on demo_maze; correlates only weakly with the ray-cast gain \
             (docs/original-code.md §12.1)",
            "unknown standardised units (see normalisation.note)",
        )],
note: "No input normalisation. The output looks standardised: an older experiment config of the authors carried \
         gain mean 405.66498 and std 138.44826, but whether this model was trained on that scale is unknown, and \
         the original planner divides the raw output by the move time without de-normalising. No output \
         normalisation is therefore recorded; a consumer that wants voxel counts must choose to apply it.",
choices: vec!["Imported as published; the planner uses the raw output, as the original does.".into()],
},
provenance,
);
    Ok((bytes, card))
}

fn gain_cnn(npz: &Npz, provenance: Provenance) -> Result<(Vec<u8>, ModelCard), ImportError> {
    let relu_bn = |bn: BatchNorm| [Layer::Relu, Layer::BatchNorm(bn)];
    let mut pose_layers = vec![Layer::Dense(dense(
        npz,
        "pose_encoder.layer_1",
        CNN_POSE_LEN,
        64,
    )?)];
    pose_layers.extend(relu_bn(batch_norm(npz, "pose_encoder.batchnorm1", 64)?));
    pose_layers.push(Layer::Dense(dense(npz, "pose_encoder.layer_2", 64, 64)?));
    pose_layers.extend(relu_bn(batch_norm(npz, "pose_encoder.batchnorm2", 64)?));
    pose_layers.push(Layer::Dense(dense(npz, "pose_encoder.layer_out", 64, 16)?));
    pose_layers.push(Layer::Relu);
    let mut head_layers = vec![Layer::Dense(dense(npz, "gain_predictor.layer_1", 32, 128)?)];
    head_layers.extend(relu_bn(batch_norm(npz, "gain_predictor.batchnorm1", 128)?));
    head_layers.push(Layer::Dense(dense(npz, "gain_predictor.layer_2", 128, 64)?));
    head_layers.extend(relu_bn(batch_norm(npz, "gain_predictor.batchnorm2", 64)?));
    head_layers.push(Layer::Dense(dense(npz, "gain_predictor.layer_out", 64, 1)?));
    head_layers.push(Layer::Relu);
    let weights = CnnGainWeights {
        map_side: CNN_MAP_SIDE,
        pose_dim: CNN_POSE_LEN,
        convs: vec![
            conv(npz, "map_encoder.conv1", 1, 3, 5)?,
            conv(npz, "map_encoder.conv2", 3, 3, 5)?,
            conv(npz, "map_encoder.conv3", 3, 3, 5)?,
        ],
        pool: 2,
        map_fc: dense(npz, "map_encoder.fc1", 108, 16)?,
        pose_layers,
        head_layers,
    };
    let model = cnn_gain_model("published_cnn_gain_estimator", &weights)?;
    let description = "The authors' CNN gain model (model.CNNGainEstimatorModel): map encoder (3 × [5×5 conv, 3 \
        channels, ReLU] on the 25×25 map → 2×2 max-pool → flatten 108 → 16, ReLU), pose encoder (4 → 64 → ReLU → \
        BN → 64 → ReLU → BN → 16 → ReLU), head on concat(map 16, pose 16) (32 → 128 → ReLU → BN → 64 → ReLU → BN → \
        1 → ReLU). BatchNorm in eval form (running statistics, ε = 1e-5) as explicit nodes. Used by CVAE+GCNN and \
        Uniform+GCNN.";
    let bytes = crate::export::with_vantage_metadata(model, ModelKind::GainCnn, description);
    let card = card(
 CardText {
kind: ModelKind::GainCnn,
name: "published-cnn-gain-estimator",
description,
inputs: vec![
            TensorSpec::batched_f32(
                cnn_names::MAP,
                &[1, CNN_MAP_SIDE, CNN_MAP_SIDE],
                "the 50×50 local map down-sampled to 25×25 blocks of 2×2 cells (occupied > unknown > free), raw \
                 values 0 = free, 1 = occupied, 2 = unknown (not one-hot); H index = x block, W index = y block",
                "cell state 0/1/2",
            ),
            TensorSpec::batched_f32(
                cnn_names::POSE,
                &[CNN_POSE_LEN],
                "[dx, dy, cos(yaw), sin(yaw)]: dx, dy robot-relative in voxels (unnormalised), yaw absolute in rad \
                 (layout::cnn_pose_features)",
                "voxels, voxels, −, −",
            ),
        ],
outputs: vec![TensorSpec::batched_f32(
            cnn_names::GAIN,
            &[1],
            "predicted number of unknown voxels the view would observe (ReLU, ≥ 0); 0 … ≈ 750 on demo_maze, \
             r ≈ 0.66 with the ray-cast gain, biased low (docs/original-code.md §12.1)",
            "voxels",
        )],
note: "No normalisation: raw voxel offsets, raw map values, output in voxels.",
choices: vec!["BatchNorm kept as ONNX BatchNormalization nodes rather than folded: each follows a ReLU, so it \
              cannot fold into the preceding Gemm (tract fuses it into a multiply-add anyway)."
            .into()],
},
provenance,
);
    Ok((bytes, card))
}

fn imitation(npz: &Npz, provenance: Provenance) -> Result<(Vec<u8>, ModelCard), ImportError> {
    const H: usize = 512;
    let layers = vec![
        Layer::Dense(dense(npz, "linear1", CONDITION_LEN, H)?),
        Layer::Relu,
        Layer::Dense(dense(npz, "linear2", H, H)?),
        Layer::Relu,
        Layer::Dense(dense(npz, "linear3", H, H)?),
        Layer::Relu,
        Layer::Dense(dense(npz, "linear4", H, VIEW_LEN)?),
    ];
    let model = mlp_model(&MlpSpec {
        graph_name: "published_regression".into(),
        input_name: names::IMITATION_INPUT.into(),
        in_dim: CONDITION_LEN,
        layers,
        output_name: names::IMITATION_OUTPUT.into(),
    })?;
    let description = "The authors' imitation model (model.Regression, 200 → 512 → ReLU → 512 → ReLU → 512 → ReLU \
        → 3; dropout 0.5 layers are eval-mode no-ops). One forward pass maps the map condition to one next view.";
    let bytes = crate::export::with_vantage_metadata(model, ModelKind::Imitation, description);
    let card = card(
 CardText {
kind: ModelKind::Imitation,
name: "published-regression",
description,
inputs: vec![TensorSpec::batched_f32(names::IMITATION_INPUT, &[CONDITION_LEN], CONDITION_LAYOUT, "one-hot")],
outputs: vec![TensorSpec::batched_f32(
            names::IMITATION_OUTPUT,
            &[VIEW_LEN],
            "[dx, dy, yaw]: the next view, dx, dy robot-relative in voxels, yaw absolute in rad, unconstrained (may \
             be negative or ≥ 2π: wrap before use)",
            "voxels, voxels, rad",
        )],
note: "No normalisation.",
choices: Vec::new(),
},
provenance,
);
    Ok((bytes, card))
}

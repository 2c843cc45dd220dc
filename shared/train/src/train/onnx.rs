//! From trained burn modules to ONNX + card, through [`vantage_learn::export`]: weights are read out of the
//! modules (burn's `Linear` holds `in × out`; ONNX `Gemm` with `transB` wants PyTorch's `out × in`), the
//! training normalisation is folded exactly into the first / last dense layer (so the graphs take and
//! give raw units), dropout is dropped (eval-mode graphs) and batch norms keep their running statistics.

use super::fit::{Net, TrainError, Trained};
use super::nets::{CnnGain, Stack};
use super::ModelType;
use burn::nn::{BatchNorm, Linear};
use burn::tensor::Tensor;
use std::path::{Path, PathBuf};
use vantage_learn::card::{
    write_model_and_card, Affine, ModelCard, ModelKind, Normalisation, Provenance, TensorSpec,
    Validation, CARD_FORMAT,
};
use vantage_learn::export::{
    cnn_gain_model, cnn_names, mlp_model, with_vantage_metadata, BatchNorm as XBatchNorm,
    CnnGainWeights, Conv2d as XConv2d, Dense, GraphBuilder, Layer, MlpSpec,
};
use vantage_learn::layout::LAYOUT_ORIGINAL_V1;

/// Tensor names of the exported models.
pub mod names {
    /// CVAE decoder latent input `(N, latent)`.
    pub const CVAE_Z: &str = "z";
    /// Condition input `(N, 200)` (CVAE decoder, imitation).
    pub const CONDITION: &str = "condition";
    /// View output `(N, 3)` / `(N, 4)` (CVAE decoder, imitation).
    pub const VIEW: &str = "view";
    /// G input `(N, 203)`.
    pub const POSE_CONDITION: &str = "pose_condition";
    /// Gain output `(N, 1)` (G, CNN).
    pub const GAIN: &str = "gain";
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

fn xerr(e: impl std::fmt::Display) -> TrainError {
    TrainError::Export(e.to_string())
}

/// burn `Linear` (`in × out`) → export `Dense` (`out × in`).
fn dense(l: &Linear) -> Result<Dense, TrainError> {
    let [i, o] = l.weight.val().dims();
    let w = values(l.weight.val());
    let mut t = vec![0.0f32; i * o];
    for r in 0..i {
        for c in 0..o {
            t[c * i + r] = w[r * o + c];
        }
    }
    let b = l
        .bias
        .as_ref()
        .map_or_else(|| vec![0.0; o], |b| values(b.val()));
    Dense::new(i, o, t, b).map_err(xerr)
}

fn batch_norm(bn: &BatchNorm) -> Result<XBatchNorm, TrainError> {
    XBatchNorm::new(
        values(bn.gamma.val()),
        values(bn.beta.val()),
        values(bn.running_mean.value()),
        values(bn.running_var.value()),
        bn.epsilon as f32,
    )
    .map_err(xerr)
}

/// `y' = s_o · (W x' + b) + m_o` with `x' = (x − m_i) / s_i` on the first `m_in.len()` inputs, as one
/// dense layer on raw `x` with raw outputs (rows `out_rows` scaled; `None` = none).
fn fold(
    d: &Dense,
    m_in: &[f32],
    s_in: &[f32],
    out_rows: Option<(&[usize], f32, f32)>,
) -> Result<Dense, TrainError> {
    let (i, o) = (d.in_dim(), d.out_dim());
    let mut w = d.weight().to_vec();
    let mut b = d.bias().to_vec();
    for r in 0..o {
        for k in 0..m_in.len() {
            let wk = w[r * i + k] / s_in[k];
            w[r * i + k] = wk;
            b[r] -= wk * m_in[k];
        }
    }
    if let Some((rows, scale, shift)) = out_rows {
        for &r in rows {
            for k in 0..i {
                w[r * i + k] *= scale;
            }
            b[r] = b[r] * scale + shift;
        }
    }
    Dense::new(i, o, w, b).map_err(xerr)
}

fn stack_layers(s: &Stack) -> Result<Vec<Layer>, TrainError> {
    let n = s.linears.len();
    let mut out = Vec::new();
    for (k, l) in s.linears.iter().enumerate() {
        out.push(Layer::Dense(dense(l)?));
        if k + 1 < n || s.activates_last() {
            out.push(Layer::Relu);
        }
    }
    Ok(out)
}

fn fold_last(
    layers: &mut [Layer],
    rows: &[usize],
    scale: f32,
    shift: f32,
) -> Result<(), TrainError> {
    let last = layers
        .iter_mut()
        .rev()
        .find_map(|l| match l {
            Layer::Dense(d) => Some(d),
            _ => None,
        })
        .ok_or_else(|| xerr("no dense layer"))?;
    *last = fold(last, &[], &[], Some((rows, scale, shift)))?;
    Ok(())
}

fn bn_stack(dense_layers: &[Linear], bns: &[BatchNorm]) -> Result<Vec<Layer>, TrainError> {
    let mut out = Vec::new();
    for (k, l) in dense_layers.iter().enumerate() {
        out.push(Layer::Dense(dense(l)?));
        out.push(Layer::Relu);
        if let Some(bn) = bns.get(k) {
            out.push(Layer::BatchNorm(batch_norm(bn)?));
        }
    }
    Ok(out)
}

fn cnn_weights(c: &CnnGain, scale: f32) -> Result<CnnGainWeights, TrainError> {
    let convs = c
        .convs
        .iter()
        .map(|conv| {
            let [o, i, kh, kw] = conv.weight.val().dims();
            let b = conv
                .bias
                .as_ref()
                .map_or_else(|| vec![0.0; o], |b| values(b.val()));
            XConv2d::new(i, o, [kh, kw], values(conv.weight.val()), b).map_err(xerr)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut head_layers = bn_stack(&c.head, &c.head_bn)?;
    fold_last(&mut head_layers, &[0], scale, 0.0)?;
    Ok(CnnGainWeights {
        map_side: super::nets::CNN_SIDE,
        pose_dim: 4,
        convs,
        pool: 2,
        map_fc: dense(&c.map_fc)?,
        pose_layers: bn_stack(&c.pose, &c.pose_bn)?,
        head_layers,
    })
}

const COND: &str = "200-value one-hot map condition (original-v1, vantage_core::encoding::cvae_condition): \
    50×50 L_t max-pooled to 10×10 blocks (occupied > unknown > free), block k = 10·ii + jj (ii = x block); \
    [k] = 1 if free, [100 + k] = 1 if occupied, unknown = both 0; no robot yaw";
const VIEW: &str = "dx, dy (voxels, robot-relative, map axes), yaw (rad, absolute, map frame; may leave [0, 2π): wrap it)";

impl Trained {
    /// The ONNX model bytes and the card (not yet stamped) of this run.
    pub fn onnx_and_card(&self, command: &str) -> Result<(Vec<u8>, ModelCard), TrainError> {
        let c = &self.config;
        let n = &self.norm;
        let mut choices = vec![
            "Input layout original-v1 (the core's encodings): no robot yaw appended to the condition \
             (the original code's 200-value input; the paper's text appends it)."
                .to_string(),
            format!(
                "Split by world: {} training worlds ({} rows), {} validation worlds ({} rows); early stopping \
                 (patience {}), weights of the best validation epoch {}.",
                self.split.train_worlds,
                self.split.train_rows,
                self.split.val_worlds,
                self.split.val_rows,
                c.patience,
                self.best_epoch
            ),
            format!(
                "Adam lr {}, batch {}, seed {}, trained in Rust (burn 0.22, flex CPU backend).",
                c.learning_rate, c.batch_size, c.seed
            ),
        ];
        let mut inputs_norm = Vec::new();
        let mut outputs_norm = Vec::new();
        let (kind, name, description, bytes, inputs, outputs) = match (&self.net, c.model) {
            (Net::Cvae(cvae), m) => {
                let joint = m == ModelType::CvaeJoint;
                let x_dim = if joint { 4 } else { 3 };
                let mut layers = stack_layers(&cvae.decoder)?;
                if joint {
                    fold_last(&mut layers, &[3], n.gain_std, n.gain_mean)?;
                    outputs_norm.push(Affine {
                        tensor: names::VIEW.into(),
                        mean: vec![0.0, 0.0, 0.0, n.gain_mean],
                        std: vec![1.0, 1.0, 1.0, n.gain_std],
                        in_graph: true,
                    });
                    choices.push(format!(
                        "CVAE+GJ: the gain is the 4th target, standardised with mean {} and std {} cells, and its \
                         squared error (weight {}) is in the loss (the original trainer ignored it); the export \
                         de-standardises it, so output 3 is in cells.",
                        n.gain_mean, n.gain_std, c.gain_weight
                    ));
                }
                choices.push(format!(
                    "Hidden {} (the paper's 512; the original config says 256), latent {}, dropout {}.",
                    c.hidden, c.latent, c.dropout
                ));
                choices.push(format!(
                    "Loss: MSE of (dx, dy) in voxels + squared shortest-arc yaw error (for any angle values) + \
                     {} × the textbook KL ½ Σ(σ² + μ² − 1 − log σ²) (the paper's λ = 1; the original code's \
                     factor equals 4).",
                    c.kl_weight
                ));
                let mut g = GraphBuilder::new(&format!("vantage_{}_decoder", m.as_str()));
                let z = g.input(names::CVAE_Z, &[c.latent]);
                let y = g.input(names::CONDITION, &[crate::dataset::COND_LEN]);
                let zy = g.concat(&[&z, &y]);
                let out = g.layers(&zy, &layers);
                g.output(&out, names::VIEW, &[x_dim]);
                let desc = if joint {
                    "CVAE+GJ decoder: a latent sample z ~ N(0, I) and the map condition → a view and its predicted gain."
                } else {
                    "CVAE decoder: a latent sample z ~ N(0, I) and the map condition → a next view."
                };
                (
                    ModelKind::CvaeDecoder,
                    format!("vantage-{}", m.as_str()),
                    desc.to_string(),
                    with_vantage_metadata(g.finish(), ModelKind::CvaeDecoder, desc),
                    vec![
                        TensorSpec::batched_f32(
                            names::CVAE_Z,
                            &[c.latent],
                            "latent sample, standard normal",
                            "-",
                        ),
                        TensorSpec::batched_f32(
                            names::CONDITION,
                            &[crate::dataset::COND_LEN],
                            COND,
                            "one-hot",
                        ),
                    ],
                    vec![TensorSpec::batched_f32(
                        names::VIEW,
                        &[x_dim],
                        &if joint {
                            format!("{VIEW}, then the predicted gain (cells)")
                        } else {
                            VIEW.to_string()
                        },
                        if joint {
                            "voxels, voxels, rad, cells"
                        } else {
                            "voxels, voxels, rad"
                        },
                    )],
                )
            }
            (Net::Mlp(stack), ModelType::Imitation) => {
                let layers = stack_layers(stack)?;
                choices.push(format!(
                    "Imitation R(Y) with the CVAE decoder's shape (hidden {}, dropout {}); square loss on (dx, dy) \
                     plus squared shortest-arc yaw error.",
                    c.hidden, c.dropout
                ));
                let desc = "Imitation (regression): the map condition → one next view.";
                let model = mlp_model(&MlpSpec {
                    graph_name: "vantage_imitation".into(),
                    input_name: names::CONDITION.into(),
                    in_dim: crate::dataset::COND_LEN,
                    layers,
                    output_name: names::VIEW.into(),
                })
                .map_err(xerr)?;
                (
                    ModelKind::Imitation,
                    "vantage-imitation".into(),
                    desc.into(),
                    with_vantage_metadata(model, ModelKind::Imitation, desc),
                    vec![TensorSpec::batched_f32(
                        names::CONDITION,
                        &[crate::dataset::COND_LEN],
                        COND,
                        "one-hot",
                    )],
                    vec![TensorSpec::batched_f32(
                        names::VIEW,
                        &[3],
                        VIEW,
                        "voxels, voxels, rad",
                    )],
                )
            }
            (Net::Mlp(stack), _) => {
                let mut layers = stack_layers(stack)?;
                if let Some(Layer::Dense(first)) = layers.first_mut() {
                    *first = fold(first, &n.pose_mean, &n.pose_std, None)?;
                }
                fold_last(&mut layers, &[0], n.gain_std, n.gain_mean)?;
                inputs_norm.push(Affine {
                    tensor: names::POSE_CONDITION.into(),
                    mean: n.pose_mean.clone(),
                    std: n.pose_std.clone(),
                    in_graph: true,
                });
                outputs_norm.push(Affine {
                    tensor: names::GAIN.into(),
                    mean: vec![n.gain_mean],
                    std: vec![n.gain_std],
                    in_graph: true,
                });
                choices.push(format!(
                    "G: {} hidden layers of {} (published: 2 × 24; paper: as Q_φ), dropout {} after the first; \
                     trained on chosen views and random negatives; (r, θ, ψ) and the gain standardised during \
                     training, folded into the graph, so it takes raw inputs and gives cells.",
                    c.gain_mlp_layers, c.hidden, c.dropout
                ));
                let desc = "Gain estimator G: a candidate view's (r, θ, ψ) and the map condition → its gain (cells).";
                let model = mlp_model(&MlpSpec {
                    graph_name: "vantage_gain_mlp".into(),
                    input_name: names::POSE_CONDITION.into(),
                    in_dim: 3 + crate::dataset::COND_LEN,
                    layers,
                    output_name: names::GAIN.into(),
                })
                .map_err(xerr)?;
                (
                    ModelKind::GainMlp,
                    "vantage-gain-mlp".into(),
                    desc.into(),
                    with_vantage_metadata(model, ModelKind::GainMlp, desc),
                    vec![TensorSpec::batched_f32(
                        names::POSE_CONDITION,
                        &[3 + crate::dataset::COND_LEN],
                        &format!(
                            "[r, θ, ψ] (layout::coord_transform: r voxels, θ = atan2(dy, dx), ψ = yaw − θ reduced \
                             by 2π once if ≥ 2π), then the {COND}"
                        ),
                        "mixed: voxels, rad, one-hot",
                    )],
                    vec![TensorSpec::batched_f32(names::GAIN, &[1], "predicted ray-cast gain of the view", "cells")],
                )
            }
            (Net::Cnn(cnn), _) => {
                let weights = cnn_weights(cnn, n.gain_std)?;
                outputs_norm.push(Affine {
                    tensor: cnn_names::GAIN.into(),
                    mean: vec![0.0],
                    std: vec![n.gain_std],
                    in_graph: true,
                });
                choices.push(format!(
                    "CNN per docs/original-code.md §9.5, map encoder trained jointly; trained on chosen views and random \
                     negatives; target gain / {} (scale only, so the output ReLU keeps counts ≥ 0), folded into \
                     the last layer: the output is in cells.",
                    n.gain_std
                ));
                let desc = "CNN gain model: the 25×25 down-sampled local map and [dx, dy, cos yaw, sin yaw] → the gain (cells).";
                let model = cnn_gain_model("vantage_gain_cnn", &weights).map_err(xerr)?;
                (
                    ModelKind::GainCnn,
                    "vantage-gain-cnn".into(),
                    desc.into(),
                    with_vantage_metadata(model, ModelKind::GainCnn, desc),
                    vec![
                        TensorSpec::batched_f32(
                            cnn_names::MAP,
                            &[1, 25, 25],
                            "L_t pooled to 25×25 blocks of 2×2 (occupied > unknown > free), raw codes 0 free / 1 \
                             occupied / 2 unknown, H = x block, W = y block (vantage_core::encoding::cnn_map)",
                            "cell codes",
                        ),
                        TensorSpec::batched_f32(
                            cnn_names::POSE,
                            &[4],
                            "[dx, dy, cos yaw, sin yaw] (layout::cnn_pose_features)",
                            "voxels, voxels, -, -",
                        ),
                    ],
                    vec![TensorSpec::batched_f32(cnn_names::GAIN, &[1], "predicted ray-cast gain of the view (≥ 0)", "cells")],
                )
            }
        };
        let best = self.history.iter().find(|r| r.epoch == self.best_epoch);
        let mut metrics = std::collections::BTreeMap::new();
        if let Some(b) = best {
            metrics.insert("val_loss".to_string(), b.val_loss);
            metrics.insert("train_loss".to_string(), b.train_loss);
            metrics.insert("best_epoch".to_string(), b.epoch as f64);
            for (k, v) in &b.val_metrics {
                metrics.insert(format!("val_{k}"), *v);
            }
        }
        metrics.insert("epochs_run".to_string(), self.history.len() as f64);
        metrics.insert(
            "train_wall_s".to_string(),
            self.history.iter().map(|r| r.wall_s).sum(),
        );
        let card = ModelCard {
            format: CARD_FORMAT.into(),
            name,
            kind,
            description,
            input_layout_version: LAYOUT_ORIGINAL_V1.into(),
            // Datasets are recorded in `paper`-profile episodes on default (0.2 m) mazes
            // (dataset/generate.rs): the paper's geometry.
            trained_for: vantage_learn::card::TrainingGeometry::PAPER,
            inputs,
            outputs,
            normalisation: Normalisation {
                inputs: inputs_norm,
                outputs: outputs_norm,
                note: "Every normalisation used in training is applied inside the graph (in_graph = true): feed \
                       raw values, read raw units."
                    .into(),
            },
            provenance: Provenance {
                source: format!("trained in Rust by vantage-learn (model {})", c.model.as_str()),
                source_sha256: None,
                dataset: self.dataset.clone(),
                command: command.into(),
                tool: format!("vantage-learn {}", env!("CARGO_PKG_VERSION")),
            },
            validation: Some(Validation {
                dataset: format!(
                    "the held-out worlds of the dataset ({} worlds, {} rows)",
                    self.split.val_worlds, self.split.val_rows
                ),
                metrics,
            }),
            choices,
            model_sha256: String::new(),
            model_bytes: 0,
        };
        Ok((bytes, card))
    }

    /// Writes `<dir>/<stem>.onnx` and its card; returns both paths.
    pub fn export(
        &self,
        dir: &Path,
        stem: &str,
        command: &str,
    ) -> Result<(PathBuf, PathBuf), TrainError> {
        std::fs::create_dir_all(dir).map_err(|e| xerr(format!("{}: {e}", dir.display())))?;
        let (bytes, mut card) = self.onnx_and_card(command)?;
        let onnx = dir.join(format!("{stem}.onnx"));
        let card_path = write_model_and_card(&onnx, &bytes, &mut card).map_err(xerr)?;
        Ok((onnx, card_path))
    }
}

//! Inference with tract-onnx: a [`LearnedModel`] is loaded and checked once, then run batched.
//!
//! Loading reads `foo.onnx` and `foo.card.json` and refuses, with a [`ModelLoadError`] that names the
//! file and the problem, anything that would later give a wrong answer instead of an error:
//!
//! 1. either file missing or unreadable; the card not valid JSON, truncated, of another format;
//! 2. the card's kind not the one the caller expects;
//! 3. the `.onnx` file not the one the card describes (size or SHA-256 differ: truncated, corrupted,
//!    swapped);
//! 4. bytes that are not an ONNX model, or a graph tract cannot type;
//! 5. graph inputs/outputs (names, element type, and the shapes tract infers — batch dimension
//!    symbolic, the rest fixed) that differ from the card;
//! 6. a smoke run on one all-zero sample that fails or gives non-finite values.
//!
//! The model is optimised by tract with the batch dimension left symbolic, so one loaded model runs any
//! batch size N in one call.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use prost::Message;
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::card::{card_path_for, sha256_hex, Dim, ModelCard, ModelKind, TensorSpec, CARD_FORMAT};
use crate::export::BATCH_DIM;

/// Why a model could not be loaded. Every variant names the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum ModelLoadError {
    /// The `.onnx` file is missing or unreadable.
    #[error("model file {path}: cannot read: {source}")]
    ReadModel {
        /// The model file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The card is missing or unreadable.
    #[error("model card {path}: cannot read: {source} (every model needs its card next to it)")]
    ReadCard {
        /// The card file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The card is not valid card JSON (corrupt, truncated, missing or unknown fields).
    #[error("model card {path}: not a valid card: {source}")]
    ParseCard {
        /// The card file.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// The card is of a format this version does not read.
    #[error("model card {path}: format is {found:?}, this build reads {CARD_FORMAT:?}")]
    CardFormat {
        /// The card file.
        path: PathBuf,
        /// The format it states.
        found: String,
    },
    /// The card describes another kind of model than the caller needs.
    #[error("model card {path}: kind is {found}, expected {expected}")]
    WrongKind {
        /// The card file.
        path: PathBuf,
        /// The kind it states.
        found: ModelKind,
        /// The kind that was asked for.
        expected: ModelKind,
    },
    /// The model file is not the one the card describes.
    #[error("model file {path}: {problem} — the file is truncated, corrupted or not the model of {card}")]
    Checksum {
        /// The model file.
        path: PathBuf,
        /// The card file.
        card: PathBuf,
        /// Size or checksum, found vs. expected.
        problem: String,
    },
    /// The bytes are not an ONNX model.
    #[error("model file {path}: not a valid ONNX model: {reason}")]
    Decode {
        /// The model file.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
    /// tract could not build, type or optimise the graph.
    #[error("model file {path}: tract cannot prepare the graph: {reason}")]
    Tract {
        /// The model file.
        path: PathBuf,
        /// tract's message, with its context chain.
        reason: String,
    },
    /// The graph and its card disagree (names, shapes, types, metadata), or the card is inconsistent.
    #[error("model file {path} does not match its card {card}: {problem}")]
    CardMismatch {
        /// The model file.
        path: PathBuf,
        /// The card file.
        card: PathBuf,
        /// What differs.
        problem: String,
    },
    /// The smoke run on an all-zero sample failed or gave non-finite values.
    #[error("model file {path}: smoke run failed: {problem}")]
    SmokeRun {
        /// The model file.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
}

/// Why a batch could not be run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Another number of inputs than the model has.
    #[error("model {model}: got {found} inputs, the model takes {expected}")]
    InputCount {
        /// The model's name (from its card).
        model: String,
        /// Inputs the model takes.
        expected: usize,
        /// Inputs given.
        found: usize,
    },
    /// An input slice whose length is not `batch × per-sample length`.
    #[error("model {model}: input `{input}` has {found} values, batch {batch} × {per_sample} needs {}", batch.saturating_mul(*per_sample))]
    InputLength {
        /// The model's name.
        model: String,
        /// The input's name.
        input: String,
        /// The batch size asked for.
        batch: usize,
        /// Values per sample.
        per_sample: usize,
        /// Values given.
        found: usize,
    },
    /// tract failed while running.
    #[error("model {model}: inference failed: {reason}")]
    Tract {
        /// The model's name.
        model: String,
        /// tract's message.
        reason: String,
    },
}

/// A checked, optimised model ready to run batches. Cheap to share: `run` takes `&self`, and the type is
/// `Send + Sync`.
#[derive(Debug, Clone)]
pub struct LearnedModel {
    plan: Arc<TypedRunnableModel>,
    card: ModelCard,
    path: PathBuf,
    input_dims: Vec<Vec<usize>>,
    output_dims: Vec<Vec<usize>>,
}

fn tract_reason(e: &TractError) -> String {
    format!("{e:#}")
}

impl LearnedModel {
    /// Loads the model at `onnx_path` (and its card next to it), requiring the card's kind to be `expected`.
    pub fn load(onnx_path: &Path, expected: ModelKind) -> Result<Self, ModelLoadError> {
        Self::load_inner(onnx_path, Some(expected))
    }

    /// Loads the model at `onnx_path` whatever its kind (tools that list or inspect models).
    pub fn load_any_kind(onnx_path: &Path) -> Result<Self, ModelLoadError> {
        Self::load_inner(onnx_path, None)
    }

    fn load_inner(onnx_path: &Path, expected: Option<ModelKind>) -> Result<Self, ModelLoadError> {
        let card_path = card_path_for(onnx_path);
        let card_text =
            std::fs::read_to_string(&card_path).map_err(|source| ModelLoadError::ReadCard {
                path: card_path.clone(),
                source,
            })?;
        let card = parse_card(&card_text, &card_path)?;
        let bytes = std::fs::read(onnx_path).map_err(|source| ModelLoadError::ReadModel {
            path: onnx_path.to_path_buf(),
            source,
        })?;
        Self::from_parts(card, &card_path, &bytes, onnx_path, expected)
    }

    /// Checks and prepares a model from a parsed card and the model bytes held in memory (what
    /// [`LearnedModel::load`] does after reading the two files); the paths only name them in errors.
    pub fn from_parts(
        card: ModelCard,
        card_path: &Path,
        bytes: &[u8],
        onnx_path: &Path,
        expected: Option<ModelKind>,
    ) -> Result<Self, ModelLoadError> {
        let path = onnx_path.to_path_buf();
        let card_path = card_path.to_path_buf();
        if card.format != CARD_FORMAT {
            return Err(ModelLoadError::CardFormat {
                path: card_path,
                found: card.format,
            });
        }
        if let Some(expected) = expected {
            if card.kind != expected {
                return Err(ModelLoadError::WrongKind {
                    path: card_path,
                    found: card.kind,
                    expected,
                });
            }
        }
        let mismatch = |problem: String| ModelLoadError::CardMismatch {
            path: path.clone(),
            card: card_path.clone(),
            problem,
        };
        let input_dims = spec_dims(&card.inputs, "input").map_err(mismatch)?;
        let output_dims = spec_dims(&card.outputs, "output").map_err(mismatch)?;

        let checksum = |problem: String| ModelLoadError::Checksum {
            path: path.clone(),
            card: card_path.clone(),
            problem,
        };
        if bytes.len() as u64 != card.model_bytes {
            return Err(checksum(format!(
                "size is {} bytes, the card says {}",
                bytes.len(),
                card.model_bytes
            )));
        }
        let sha = sha256_hex(bytes);
        if sha != card.model_sha256 {
            return Err(checksum(format!(
                "SHA-256 is {sha}, the card says {}",
                card.model_sha256
            )));
        }

        let proto = pb::ModelProto::decode(bytes).map_err(|e| ModelLoadError::Decode {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        check_proto_against_card(&proto, &card).map_err(mismatch)?;

        check_graph_names(&proto)
            .and_then(|()| check_raw_tensors(&proto))
            .map_err(|reason| ModelLoadError::Decode {
                path: path.clone(),
                reason,
            })?;

        let tract_err = |e: TractError| ModelLoadError::Tract {
            path: path.clone(),
            reason: tract_reason(&e),
        };
        // tract is a dependency that indexes maps by name and asserts on graphs it does not
        // expect (found by the `onnx` fuzz target): a panic inside it is a bad file, not a crash.
        let prepared = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let typed = tract_onnx::onnx()
                .model_for_proto_model(&proto)
                .map_err(tract_err)?;
            let typed = typed.into_typed().map_err(tract_err)?;
            check_facts(&typed, &card).map_err(mismatch)?;
            typed
                .into_optimized()
                .map_err(tract_err)?
                .into_runnable()
                .map_err(tract_err)
        }));
        let plan = match prepared {
            Ok(plan) => plan?,
            Err(panic) => {
                return Err(ModelLoadError::Tract {
                    path: path.clone(),
                    reason: format!(
                        "tract panicked: {}",
                        vantage_core::panic_message(&*panic)
                            .unwrap_or_else(|| "(no message)".into())
                    ),
                })
            }
        };

        let model = Self {
            plan,
            card,
            path,
            input_dims,
            output_dims,
        };
        model.smoke_run()?;
        Ok(model)
    }

    fn smoke_run(&self) -> Result<(), ModelLoadError> {
        let zeros: Vec<Vec<f32>> = self
            .input_dims
            .iter()
            .map(|d| vec![0.0; d.iter().product()])
            .collect();
        let refs: Vec<&[f32]> = zeros.iter().map(Vec::as_slice).collect();
        let smoke = |problem: String| ModelLoadError::SmokeRun {
            path: self.path.clone(),
            problem,
        };
        let outputs = self.run(1, &refs).map_err(|e| smoke(e.to_string()))?;
        for (out, spec) in outputs.iter().zip(&self.card.outputs) {
            if let Some(bad) = out.iter().find(|v| !v.is_finite()) {
                return Err(smoke(format!(
                    "output `{}` is {bad} for an all-zero input",
                    spec.name
                )));
            }
        }
        Ok(())
    }

    /// The model's card.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The `.onnx` file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Values per sample of each input, in graph order (e.g. `[203]`, or `[625, 4]` for the CNN).
    pub fn input_lens(&self) -> Vec<usize> {
        self.input_dims.iter().map(|d| d.iter().product()).collect()
    }

    /// Values per sample of each output, in graph order.
    pub fn output_lens(&self) -> Vec<usize> {
        self.output_dims
            .iter()
            .map(|d| d.iter().product())
            .collect()
    }

    /// Runs `batch` samples in one call. `inputs[i]` holds input `i` for all samples, sample-major
    /// (C order, `batch × per-sample values`); returns each output the same way.
    pub fn run(&self, batch: usize, inputs: &[&[f32]]) -> Result<Vec<Vec<f32>>, RunError> {
        let name = &self.card.name;
        if inputs.len() != self.input_dims.len() {
            return Err(RunError::InputCount {
                model: name.clone(),
                expected: self.input_dims.len(),
                found: inputs.len(),
            });
        }
        for ((data, dims), spec) in inputs.iter().zip(&self.input_dims).zip(&self.card.inputs) {
            let per_sample: usize = dims.iter().product();
            if batch.checked_mul(per_sample) != Some(data.len()) {
                return Err(RunError::InputLength {
                    model: name.clone(),
                    input: spec.name.clone(),
                    batch,
                    per_sample,
                    found: data.len(),
                });
            }
        }
        if batch == 0 {
            return Ok(vec![Vec::new(); self.output_dims.len()]);
        }
        let tract_err = |e: TractError| RunError::Tract {
            model: name.clone(),
            reason: tract_reason(&e),
        };
        let mut values = TVec::new();
        for (data, dims) in inputs.iter().zip(&self.input_dims) {
            let mut shape = Vec::with_capacity(dims.len() + 1);
            shape.push(batch);
            shape.extend_from_slice(dims);
            values.push(
                Tensor::from_shape(&shape, data)
                    .map_err(tract_err)?
                    .into_tvalue(),
            );
        }
        let outputs = self.plan.run(values).map_err(tract_err)?;
        outputs
            .iter()
            .map(|t| {
                Ok(t.to_plain_array_view::<f32>()
                    .map_err(tract_err)?
                    .iter()
                    .copied()
                    .collect())
            })
            .collect()
    }
}

/// Every value a node reads or the graph outputs is a graph input, an initializer or some node's
/// output (tract panics on a dangling graph output name).
fn check_graph_names(proto: &pb::ModelProto) -> Result<(), String> {
    let graph = proto.graph.as_ref().ok_or("the ONNX file has no graph")?;
    let known: std::collections::HashSet<&str> = graph
        .input
        .iter()
        .map(|v| v.name.as_str())
        .chain(graph.initializer.iter().map(|t| t.name.as_str()))
        .chain(
            graph
                .node
                .iter()
                .flat_map(|n| n.output.iter().map(String::as_str)),
        )
        .collect();
    for node in &graph.node {
        if let Some(bad) = node
            .input
            .iter()
            .find(|i| !i.is_empty() && !known.contains(i.as_str()))
        {
            return Err(format!(
                "node `{}` reads `{bad}`, which nothing produces",
                node.name
            ));
        }
    }
    if let Some(bad) = graph
        .output
        .iter()
        .find(|o| !known.contains(o.name.as_str()))
    {
        return Err(format!(
            "graph output `{}` is produced by no node",
            bad.name
        ));
    }
    Ok(())
}

/// The ONNX element types tract can read from a tensor's `raw_data` (tract-onnx 0.23
/// `tensor::create_tensor`: a type it knows but has no raw reader for — a string tensor — was an
/// `unimplemented!` panic there; types it does not know fail in its own checks, or here first).
fn raw_loadable(data_type: i32) -> bool {
    use pb::tensor_proto::DataType as D;
    [
        D::Float,
        D::Uint8,
        D::Int8,
        D::Uint16,
        D::Int16,
        D::Int32,
        D::Int64,
        D::Bool,
        D::Float16,
        D::Double,
        D::Uint32,
        D::Uint64,
    ]
    .iter()
    .any(|d| *d as i32 == data_type)
}

/// Every tensor stored in the file (initializers, node attributes, their subgraphs) whose bytes
/// are `raw_data` must be of a type tract can read that way: the error names the tensor and its
/// type code instead of a tract panic (found by the `onnx` fuzz target: a string tensor as raw
/// bytes).
fn check_raw_tensors(proto: &pb::ModelProto) -> Result<(), String> {
    fn check_tensor(t: &pb::TensorProto) -> Result<(), String> {
        if t.raw_data.is_empty() || raw_loadable(t.data_type) {
            return Ok(());
        }
        Err(format!(
            "tensor `{}` stores ONNX element type {} as raw bytes, which cannot be loaded (raw bytes \
             are read for numbers and booleans only)",
            t.name, t.data_type
        ))
    }
    fn check_graph(g: &pb::GraphProto) -> Result<(), String> {
        g.initializer.iter().try_for_each(check_tensor)?;
        for attr in g.node.iter().flat_map(|n| &n.attribute) {
            attr.t
                .iter()
                .chain(&attr.tensors)
                .try_for_each(check_tensor)?;
            attr.g
                .iter()
                .chain(&attr.graphs)
                .try_for_each(check_graph)?;
        }
        Ok(())
    }
    proto.graph.as_ref().map_or(Ok(()), check_graph)
}

/// Parses a card's JSON text; `card_path` only names it in errors.
pub fn parse_card(text: &str, card_path: &Path) -> Result<ModelCard, ModelLoadError> {
    serde_json::from_str(text).map_err(|source| ModelLoadError::ParseCard {
        path: card_path.to_path_buf(),
        source,
    })
}

/// Most values one sample of a tensor may hold (a card is outside data: its shapes are checked
/// before the smoke run allocates a sample of each input). The largest shipped input is 625 × 4.
pub const MAX_SAMPLE_VALUES: usize = 1 << 24;

/// Per-sample dims of the card's tensors; each must be `["N", fixed...]` with at most
/// [`MAX_SAMPLE_VALUES`] values per sample.
fn spec_dims(specs: &[TensorSpec], what: &str) -> Result<Vec<Vec<usize>>, String> {
    if specs.is_empty() {
        return Err(format!("the card lists no {what}s"));
    }
    specs
        .iter()
        .map(|s| {
            if s.dtype != "f32" {
                return Err(format!(
                    "{what} `{}` has dtype {:?}, only \"f32\" is supported",
                    s.name, s.dtype
                ));
            }
            match s.shape.first() {
                Some(Dim::Symbol(b)) if b == BATCH_DIM => {}
                _ => {
                    return Err(format!(
                        "{what} `{}`: the first dimension must be the batch \"{BATCH_DIM}\"",
                        s.name
                    ))
                }
            }
            let dims = s.per_sample_dims().ok_or_else(|| {
                format!(
                    "{what} `{}`: only the first dimension may be symbolic",
                    s.name
                )
            })?;
            dims.iter()
                .try_fold(1usize, |acc, &d| acc.checked_mul(d))
                .filter(|&n| n <= MAX_SAMPLE_VALUES)
                .ok_or_else(|| {
                    format!(
                        "{what} `{}`: shape {} holds more than {MAX_SAMPLE_VALUES} values per sample",
                        s.name,
                        shape_text(&s.shape)
                    )
                })?;
            Ok(dims)
        })
        .collect()
}

fn shape_text(shape: &[Dim]) -> String {
    format!(
        "[{}]",
        shape
            .iter()
            .map(Dim::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// Names (in order) and metadata of the ONNX graph against the card.
fn check_proto_against_card(proto: &pb::ModelProto, card: &ModelCard) -> Result<(), String> {
    let graph = proto.graph.as_ref().ok_or("the ONNX file has no graph")?;
    let initializers: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let inputs: Vec<&str> = graph
        .input
        .iter()
        .map(|v| v.name.as_str())
        .filter(|n| !initializers.contains(n))
        .collect();
    let outputs: Vec<&str> = graph.output.iter().map(|v| v.name.as_str()).collect();
    let card_inputs: Vec<&str> = card.inputs.iter().map(|s| s.name.as_str()).collect();
    let card_outputs: Vec<&str> = card.outputs.iter().map(|s| s.name.as_str()).collect();
    if inputs != card_inputs {
        return Err(format!(
            "graph inputs are {inputs:?}, the card lists {card_inputs:?}"
        ));
    }
    if outputs != card_outputs {
        return Err(format!(
            "graph outputs are {outputs:?}, the card lists {card_outputs:?}"
        ));
    }
    for entry in &proto.metadata_props {
        let stated = match entry.key.as_str() {
            "vantage.kind" => card.kind.as_str(),
            "vantage.input_layout_version" => card.input_layout_version.as_str(),
            _ => continue,
        };
        if entry.value != stated {
            return Err(format!(
                "the ONNX metadata says {} = {:?}, the card says {stated:?}",
                entry.key, entry.value
            ));
        }
    }
    Ok(())
}

/// The shapes and types tract infers for the graph's inputs and outputs against the card.
fn check_facts(model: &TypedModel, card: &ModelCard) -> Result<(), String> {
    let sides = [
        ("input", model.input_outlets(), &card.inputs),
        ("output", model.output_outlets(), &card.outputs),
    ];
    for (what, outlets, specs) in sides {
        let outlets = outlets.map_err(|e| tract_reason(&e))?;
        if outlets.len() != specs.len() {
            return Err(format!(
                "the graph has {} {what}s, the card lists {}",
                outlets.len(),
                specs.len()
            ));
        }
        for (outlet, spec) in outlets.iter().zip(specs.iter()) {
            let fact = model.outlet_fact(*outlet).map_err(|e| tract_reason(&e))?;
            if fact.datum_type != f32::datum_type() {
                return Err(format!(
                    "{what} `{}` is {:?} in the graph, the card says f32",
                    spec.name, fact.datum_type
                ));
            }
            let dims: Vec<&TDim> = fact.shape.iter().collect();
            let ok = dims.len() == spec.shape.len()
                && dims
                    .iter()
                    .zip(&spec.shape)
                    .enumerate()
                    .all(|(i, (d, s))| match (i, s) {
                        (0, _) => d.as_i64().is_none(),
                        (_, Dim::Fixed(n)) => d.as_i64() == Some(*n as i64),
                        (_, Dim::Symbol(_)) => false,
                    });
            if !ok {
                let graph_shape = format!(
                    "[{}]",
                    dims.iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                return Err(format!(
                    "{what} `{}` has shape {graph_shape} in the graph, the card says {}",
                    spec.name,
                    shape_text(&spec.shape)
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learned_model_is_send_and_sync() {
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<LearnedModel>();
    }
}

//! vantage-learn: the learned models of Vantage at run time — tract-onnx inference, model cards,
//! ONNX export and the import of the authors' published weights. What services link: no training
//! framework, no dataset generation (both live in `vantage-train`).
//!
//! * [`export`] builds ONNX graphs (MLPs, the CNN gain model) from weights held in memory and writes
//!   `.onnx` files; the import and the training code (`vantage-train`) both export through it.
//! * [`card`] is the JSON model card written next to every model (`foo.onnx` + `foo.card.json`).
//! * [`model`] loads a model with its card, checks one against the other, and runs batches with tract.
//! * [`layout`] holds the input conventions (the original one: [`layout::LAYOUT_ORIGINAL_V1`]).
//! * [`published`] imports `published_weights/*.npz` ([`import_published`]); [`npz`] reads them,
//!   [`npy`] is the one `.npy` reader and writer (weights here, datasets in `vantage-train`).
//! * [`planners`] — the learned samplers and gains behind the core's `Sampler` / `GainEvaluator`.
//!
//! Loading and running a model:
//!
//! ```
//! use vantage_learn::{LearnedModel, ModelKind};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/published/gain_estimator.onnx");
//! // path: models/published/gain_estimator.onnx in the workspace
//! let g = LearnedModel::load(path.as_ref(), ModelKind::GainMlp)?;
//! let condition = [0.0f32; 200];
//! let mut rows = Vec::new();
//! for (dx, dy, yaw) in [(5.0, 0.0, 0.0), (0.0, 5.0, 1.57)] {
//!     vantage_learn::layout::push_gain_mlp_row(&mut rows, dx, dy, yaw, &condition);
//! }
//! let outputs = g.run(2, &[&rows])?; // one call for the whole batch
//! let gains: &[f32] = &outputs[0];
//! assert_eq!(gains.len(), 2);
//! # Ok(()) }
//! ```
//!
//! Invariants: nothing here panics on data from outside (files, cards, inputs) — every failure is a
//! typed error naming the file; a loaded model has been checked against its card; exports are
//! deterministic.

pub mod card;
pub mod export;
pub mod layout;
pub mod model;
pub mod npy;
pub mod npz;
pub mod planners;
pub mod published;

pub use card::{card_path_for, ModelCard, ModelKind};
pub use model::{LearnedModel, ModelLoadError, RunError};
pub use published::{import_published, ImportError, ImportedModel};
/// The ONNX protobuf types (re-exported from tract-onnx).
pub use tract_onnx::pb;

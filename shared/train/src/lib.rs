//! vantage-train: making the learned models — the training datasets of the paper's §III-C and the
//! training of the networks in Rust with burn, exported as ONNX + card through
//! `vantage_learn::export` (which loads and runs them at run time).
//!
//! * [`dataset`] generates the training data (Maze worlds explored by Uniform, or by a CVAE for
//!   DAgger-style rounds; NBVs + negatives) as `.npz`, shards and merges it, joins datasets.
//! * [`train`] trains the networks with burn (CPU backend "flex") and exports them.
//!
//! Only the `vantage` command depends on this crate; no service does, so no service binary links
//! the training framework.

pub mod dataset;
pub mod train;

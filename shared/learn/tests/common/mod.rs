//! Helpers shared by the integration tests: paths to the reference data and small models built in memory.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use vantage_learn::card::{
    write_model_and_card, Dim, ModelCard, Normalisation, Provenance, TensorSpec, CARD_FORMAT,
};
use vantage_learn::export::{encode_model, mlp_model, BatchNorm, Dense, Layer, MlpSpec};
use vantage_learn::ModelKind;

/// The reference data in the repository: `tests/fixtures/reference` (the workspace root is two levels
/// above this crate).
pub fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/reference")
}

/// The committed imports, `models/published` in the workspace.
pub fn published_models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/published")
}

/// Reads `tests/fixtures/reference/demo_maze/golden.json`, failing with a clear message if it is missing.
pub fn golden() -> serde_json::Value {
    let path = reference_dir().join("demo_maze/golden.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read the golden values {}: {e} — the reference data (tests/fixtures/reference in \
             the repository) must be present for this test",
            path.display()
        )
    });
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{} is not valid JSON: {e}", path.display()))
}

/// A deterministic pseudo-random sequence in [-1, 1) (no RNG dependency needed).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
    pub fn vec(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.next_f32()).collect()
    }
}

pub fn dense(rng: &mut Lcg, i: usize, o: usize) -> Dense {
    Dense::new(i, o, rng.vec(i * o), rng.vec(o)).expect("valid dense")
}

pub fn batch_norm(rng: &mut Lcg, n: usize) -> BatchNorm {
    let var = rng.vec(n).iter().map(|v| v.abs() + 0.1).collect();
    BatchNorm::new(
        rng.vec(n),
        rng.vec(n),
        rng.vec(n),
        var,
        BatchNorm::TORCH_EPS,
    )
    .expect("valid batch norm")
}

/// An MLP `in → hidden → ReLU → BN → out` with pseudo-random weights.
pub fn small_mlp(seed: u64, in_dim: usize, hidden: usize, out_dim: usize) -> MlpSpec {
    let mut rng = Lcg(seed);
    MlpSpec {
        graph_name: "small".into(),
        input_name: "x".into(),
        in_dim,
        layers: vec![
            Layer::Dense(dense(&mut rng, in_dim, hidden)),
            Layer::Relu,
            Layer::BatchNorm(batch_norm(&mut rng, hidden)),
            Layer::Dense(dense(&mut rng, hidden, out_dim)),
        ],
        output_name: "y".into(),
    }
}

pub fn tensor(name: &str, dims: &[usize]) -> TensorSpec {
    let mut shape = vec![Dim::Symbol("N".into())];
    shape.extend(dims.iter().map(|&d| Dim::Fixed(d)));
    TensorSpec {
        name: name.into(),
        shape,
        dtype: "f32".into(),
        layout: "test values".into(),
        unit: "-".into(),
    }
}

pub fn card_for(kind: ModelKind, inputs: Vec<TensorSpec>, outputs: Vec<TensorSpec>) -> ModelCard {
    ModelCard {
        format: CARD_FORMAT.into(),
        name: "test-model".into(),
        kind,
        description: "a model built by a test".into(),
        input_layout_version: "test-v1".into(),
        trained_for: Default::default(),
        inputs,
        outputs,
        normalisation: Normalisation::default(),
        provenance: Provenance {
            source: "tests".into(),
            source_sha256: None,
            dataset: "none".into(),
            command: "cargo test".into(),
            tool: "tests".into(),
        },
        validation: None,
        choices: Vec::new(),
        model_sha256: String::new(),
        model_bytes: 0,
    }
}

/// Writes the small MLP (3 → 4 → 2, kind gain_mlp) and a matching card as `dir/<stem>.onnx`.
pub fn write_small_model(dir: &Path, stem: &str) -> PathBuf {
    let spec = small_mlp(7, 3, 4, 2);
    let bytes = encode_model(&mlp_model(&spec).expect("builds"));
    let path = dir.join(format!("{stem}.onnx"));
    let mut card = card_for(
        ModelKind::GainMlp,
        vec![tensor("x", &[3])],
        vec![tensor("y", &[2])],
    );
    write_model_and_card(&path, &bytes, &mut card).expect("writes");
    path
}

/// Plain-Rust forward pass of a layer stack, for one sample, in f64.
pub fn reference_forward(layers: &[Layer], x: &[f32]) -> Vec<f64> {
    let mut v: Vec<f64> = x.iter().map(|&a| f64::from(a)).collect();
    for layer in layers {
        v = match layer {
            Layer::Dense(d) => (0..d.out_dim())
                .map(|o| {
                    let row = &d.weight()[o * d.in_dim()..(o + 1) * d.in_dim()];
                    f64::from(d.bias()[o])
                        + row
                            .iter()
                            .zip(&v)
                            .map(|(w, a)| f64::from(*w) * a)
                            .sum::<f64>()
                })
                .collect(),
            Layer::Relu => v.iter().map(|a| a.max(0.0)).collect(),
            Layer::BatchNorm(bn) => {
                let (scale, shift) = bn.scale_shift();
                v.iter()
                    .zip(scale.iter().zip(&shift))
                    .map(|(a, (s, t))| a * f64::from(*s) + f64::from(*t))
                    .collect()
            }
        };
    }
    v
}

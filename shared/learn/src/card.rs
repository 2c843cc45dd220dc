//! Model cards: the JSON file next to every shipped model (`foo.onnx` + `foo.card.json`).
//!
//! A card says what the model is (its [`ModelKind`]), what goes in (tensor names, shapes, the
//! input-layout version and what each value means), what comes out (meaning and units), the
//! normalisation constants, where the weights came from (source, dataset, command) and, optionally,
//! validation metrics. It also carries the SHA-256 and size of the `.onnx` file it describes, so a
//! swapped, truncated or corrupted model is caught at load time (see [`crate::model`]).
//!
//! The card is the contract a consumer checks: the loader compares it with the ONNX graph's actual
//! input and output shapes; a consumer compares `kind` and `input_layout_version` with what it feeds.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The `format` string of cards this crate reads and writes.
pub const CARD_FORMAT: &str = "vantage-model-card/1";

/// Suffix that replaces `.onnx` in the card's file name.
pub const CARD_SUFFIX: &str = ".card.json";

/// The path of the card that belongs to the model at `onnx_path` (`foo.onnx` → `foo.card.json`).
pub fn card_path_for(onnx_path: &Path) -> PathBuf {
    let stem = onnx_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    onnx_path.with_file_name(format!("{stem}{CARD_SUFFIX}"))
}

/// What a model computes; a consumer names the kind it expects and loading refuses any other.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The gain estimator G: a candidate pose plus the map condition → a predicted gain.
    GainMlp,
    /// The CNN gain model: the down-sampled local map plus a candidate pose → a predicted gain.
    GainCnn,
    /// Imitation (regression): the map condition → one next view.
    Imitation,
    /// The CVAE decoder: latent sample plus condition → a next view (plus a gain for CVAE+GJ).
    CvaeDecoder,
    /// The CVAE encoder: a view plus condition → latent mean and log-variance.
    CvaeEncoder,
}

impl ModelKind {
    /// The name used in cards and messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::GainMlp => "gain_mlp",
            Self::GainCnn => "gain_cnn",
            Self::Imitation => "imitation",
            Self::CvaeDecoder => "cvae_decoder",
            Self::CvaeEncoder => "cvae_encoder",
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One dimension of a tensor shape in a card: the symbolic batch dimension (written `"N"`) or a
/// fixed size (written as a number).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dim {
    /// A fixed size.
    Fixed(usize),
    /// A named symbolic size; only the batch dimension [`crate::export::BATCH_DIM`] is used.
    Symbol(String),
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Fixed(n) => write!(f, "{n}"),
            Self::Symbol(s) => f.write_str(s),
        }
    }
}

/// An input or output tensor as the card describes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TensorSpec {
    /// The tensor's name in the ONNX graph.
    pub name: String,
    /// Shape, batch dimension first: `["N", 203]`.
    pub shape: Vec<Dim>,
    /// Element type; always `"f32"` for now.
    pub dtype: String,
    /// What the values are, in order, with frames and units.
    pub layout: String,
    /// Unit of the values (`"voxels"`, `"rad"`, `"mixed"`, ...).
    pub unit: String,
}

impl TensorSpec {
    /// An `f32` tensor of `dims` per sample behind the symbolic batch dimension `N`
    /// ([`crate::export::BATCH_DIM`]).
    pub fn batched_f32(name: &str, dims: &[usize], layout: &str, unit: &str) -> Self {
        let mut shape = vec![Dim::Symbol(crate::export::BATCH_DIM.to_string())];
        shape.extend(dims.iter().map(|&d| Dim::Fixed(d)));
        Self {
            name: name.into(),
            shape,
            dtype: "f32".into(),
            layout: layout.into(),
            unit: unit.into(),
        }
    }

    /// The per-sample dimensions (everything after the batch dimension), if they are all fixed.
    pub fn per_sample_dims(&self) -> Option<Vec<usize>> {
        self.shape
            .iter()
            .skip(1)
            .map(|d| match d {
                Dim::Fixed(n) => Some(*n),
                Dim::Symbol(_) => None,
            })
            .collect()
    }
}

/// An affine normalisation of one tensor: `normalised = (raw − mean) / std`, per feature.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Affine {
    /// The tensor (input or output name).
    pub tensor: String,
    /// Per-feature mean (one value = the same for all features).
    pub mean: Vec<f32>,
    /// Per-feature standard deviation.
    pub std: Vec<f32>,
    /// Whether the graph applies it itself (`true`) or the caller must (`false`).
    pub in_graph: bool,
}

/// Normalisation constants: what is done to inputs before, and outputs after, the graph.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalisation {
    /// Input normalisations (empty: raw values go in).
    #[serde(default)]
    pub inputs: Vec<Affine>,
    /// Output normalisations (empty: outputs are in the units the card states).
    #[serde(default)]
    pub outputs: Vec<Affine>,
    /// Anything a user must know beyond the numbers.
    #[serde(default)]
    pub note: String,
}

/// The planning situation a model was trained in: what a voxel and the local map meant, and the
/// sensor whose views and gains it learned. A consumer refuses to feed it any other (a 0.05 m local
/// map read as if it were 0.2 m, or a 360° lidar's gains read as a 90° camera's, would be silent
/// nonsense).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingGeometry {
    /// Grid resolution (m per cell) of the maps it was trained on.
    pub resolution_m: f64,
    /// Edge of the local map L_t (cells).
    pub local_map_cells: usize,
    /// Sensor field of view (degrees).
    pub fov_deg: f64,
    /// Sensor range (m).
    pub range_m: f64,
}

impl TrainingGeometry {
    /// The paper's, which every model so far was trained in (the authors' and ours: datasets come
    /// from `paper`-profile episodes on 0.2 m mazes): 0.2 m cells, a 50-cell L_t, a 90° camera of
    /// 5 m. A card without the field means this.
    pub const PAPER: Self = Self {
        resolution_m: 0.2,
        local_map_cells: 50,
        fov_deg: 90.0,
        range_m: 5.0,
    };

    /// Whether this is [`TrainingGeometry::PAPER`] (then a card leaves the field out, and readers
    /// that predate it still read the card).
    pub fn is_paper(&self) -> bool {
        *self == Self::PAPER
    }

    /// What differs between this (the model's) and a planning situation, one phrase each
    /// (relative tolerance 1e-6); empty when they agree.
    pub fn mismatches(&self, now: &TrainingGeometry) -> Vec<String> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0);
        let mut out = Vec::new();
        if !close(self.resolution_m, now.resolution_m) {
            out.push(format!(
                "{} m cells, not {} m",
                self.resolution_m, now.resolution_m
            ));
        }
        if self.local_map_cells != now.local_map_cells {
            out.push(format!(
                "a {0}×{0} local map, not {1}×{1}",
                self.local_map_cells, now.local_map_cells
            ));
        }
        if !close(self.fov_deg, now.fov_deg) || !close(self.range_m, now.range_m) {
            out.push(format!(
                "a {}° sensor of {} m, not {}° of {} m",
                self.fov_deg, self.range_m, now.fov_deg, now.range_m
            ));
        }
        out
    }
}

impl Default for TrainingGeometry {
    fn default() -> Self {
        Self::PAPER
    }
}

/// Where the weights came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The source of the weights (a file, a training run).
    pub source: String,
    /// SHA-256 of the source file, where there is one.
    #[serde(default)]
    pub source_sha256: Option<String>,
    /// The data it was trained on.
    pub dataset: String,
    /// The command that produced this `.onnx` + card.
    pub command: String,
    /// The tool and version that wrote it.
    pub tool: String,
}

/// Validation metrics, by name (`"val_mse"`, ...), with the data they were measured on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Validation {
    /// The validation data.
    pub dataset: String,
    /// Metric name → value (sorted on disk).
    pub metrics: BTreeMap<String, f64>,
}

/// The card of one model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    /// Always [`CARD_FORMAT`].
    pub format: String,
    /// A short name.
    pub name: String,
    /// What the model computes.
    pub kind: ModelKind,
    /// A paragraph on what it is.
    pub description: String,
    /// Version of the input convention (see [`crate::layout`]); a consumer feeds only layouts it knows.
    pub input_layout_version: String,
    /// The situation it was trained in; a consumer plans with it only in the same (cards without
    /// it: [`TrainingGeometry::PAPER`]).
    #[serde(default, skip_serializing_if = "TrainingGeometry::is_paper")]
    pub trained_for: TrainingGeometry,
    /// Graph inputs, in graph order.
    pub inputs: Vec<TensorSpec>,
    /// Graph outputs, in graph order.
    pub outputs: Vec<TensorSpec>,
    /// Normalisation constants.
    pub normalisation: Normalisation,
    /// Where it came from.
    pub provenance: Provenance,
    /// Validation metrics, where measured.
    #[serde(default)]
    pub validation: Option<Validation>,
    /// Deliberate choices (where paper and code disagree, ...) and the reason for each.
    #[serde(default)]
    pub choices: Vec<String>,
    /// SHA-256 (hex) of the `.onnx` file.
    pub model_sha256: String,
    /// Size of the `.onnx` file in bytes.
    pub model_bytes: u64,
}

/// Why a card could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write: {source}")]
pub struct CardWriteError {
    /// The file.
    pub path: PathBuf,
    /// The underlying error.
    pub source: std::io::Error,
}

impl ModelCard {
    /// The card as pretty JSON with a trailing newline (deterministic: struct order, sorted maps).
    pub fn to_json(&self) -> String {
        // Serialising plain structs of strings and numbers cannot fail.
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Stamps the card with the checksum and size of `model_bytes`.
    pub fn stamp(&mut self, model_bytes: &[u8]) {
        self.model_sha256 = sha256_hex(model_bytes);
        self.model_bytes = model_bytes.len() as u64;
    }
}

/// Hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes `model_bytes` to `onnx_path` and `card` (stamped with their checksum) next to it.
pub fn write_model_and_card(
    onnx_path: &Path,
    model_bytes: &[u8],
    card: &mut ModelCard,
) -> Result<PathBuf, CardWriteError> {
    card.stamp(model_bytes);
    std::fs::write(onnx_path, model_bytes).map_err(|source| CardWriteError {
        path: onnx_path.to_path_buf(),
        source,
    })?;
    let card_path = card_path_for(onnx_path);
    std::fs::write(&card_path, card.to_json()).map_err(|source| CardWriteError {
        path: card_path.clone(),
        source,
    })?;
    Ok(card_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_geometry_names_every_difference_and_old_cards_mean_the_papers() {
        let paper = TrainingGeometry::PAPER;
        assert!(paper.mismatches(&paper).is_empty());
        let burger_at_5cm = TrainingGeometry {
            resolution_m: 0.05,
            local_map_cells: 140,
            fov_deg: 360.0,
            range_m: 3.5,
        };
        let wrong = paper.mismatches(&burger_at_5cm);
        assert_eq!(
            wrong,
            [
                "0.2 m cells, not 0.05 m",
                "a 50×50 local map, not 140×140",
                "a 90° sensor of 5 m, not 360° of 3.5 m"
            ]
        );
        // Float noise from a degree/radian round trip is the same geometry.
        let noisy = TrainingGeometry {
            fov_deg: (90.0f64).to_radians().to_degrees(),
            ..paper
        };
        assert!(paper.mismatches(&noisy).is_empty());
        // A shipped card (no `trained_for`) reads as the paper's; a written one keeps its own.
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/gain_mlp.card.json"),
        )
        .expect("shipped card");
        let card: ModelCard = serde_json::from_str(&text).expect("parses");
        assert_eq!(card.trained_for, paper);
        let mut other = card.clone();
        other.trained_for = burger_at_5cm;
        let back: ModelCard = serde_json::from_str(&other.to_json()).expect("round trip");
        assert_eq!(back.trained_for, burger_at_5cm);
    }

    #[test]
    fn card_path_replaces_extension() {
        assert_eq!(
            card_path_for(Path::new("models/a/g.onnx")),
            PathBuf::from("models/a/g.card.json")
        );
    }

    #[test]
    fn dims_serialise_as_symbol_or_number() {
        let dims = vec![Dim::Symbol("N".into()), Dim::Fixed(203)];
        assert_eq!(
            serde_json::to_string(&dims).expect("serialises"),
            r#"["N",203]"#
        );
        let back: Vec<Dim> = serde_json::from_str(r#"["N", 1, 25]"#).expect("parses");
        assert_eq!(
            back,
            vec![Dim::Symbol("N".into()), Dim::Fixed(1), Dim::Fixed(25)]
        );
    }

    #[test]
    fn sha256_of_empty() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }
}

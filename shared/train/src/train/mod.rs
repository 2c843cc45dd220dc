//! Training the paper's networks in Rust with burn (CPU backend "flex"), then exporting them as ONNX +
//! card through [`vantage_learn::export`].
//!
//! * [`TrainConfig`] picks the model ([`ModelType`]) and every hyper-parameter; [`TrainConfig::for_model`]
//!   gives the defaults chosen for each (see `choices` in the cards and the field docs).
//! * [`train`] fits one model on a [`Dataset`]: split by world (never by row), Adam, a validation loss per
//!   epoch, early stopping on it (the best epoch's weights are kept), a progress callback, and — with a
//!   checkpoint folder — a checkpoint after every epoch from which a later call resumes.
//! * [`Trained::export`] writes `<stem>.onnx` + `<stem>.card.json` ([`vantage_learn::LearnedModel`] loads them).
//!
//! Which rows each model learns from: the CVAE, CVAE+GJ and imitation learn from the chosen views
//! (kind 0) only; the gain models G and CNN from all rows (chosen views plus random negatives, the
//! paper's "negative samples … to not bias the estimator").

mod data;
mod fit;
pub mod nets;
mod onnx;

pub use data::Norm;
pub use fit::{train, EpochReport, Net, SplitInfo, TrainError, TrainEvent, Trained};
pub use onnx::names;

use serde::{Deserialize, Serialize};

/// Which network is trained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelType {
    /// The CVAE sampler, x = (dx, dy, yaw).
    Cvae,
    /// CVAE+GJ: x = (dx, dy, yaw, gain), the gain really in the loss.
    CvaeJoint,
    /// The gain MLP G on `(r, θ, ψ)` + condition.
    GainMlp,
    /// The CNN gain model on the 25×25 map + `[dx, dy, cos, sin]`.
    GainCnn,
    /// Imitation: condition → (dx, dy, yaw), square loss.
    Imitation,
}

impl ModelType {
    /// The name used on the command line and in file names.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Cvae => "cvae",
            Self::CvaeJoint => "cvae-joint",
            Self::GainMlp => "gain-mlp",
            Self::GainCnn => "gain-cnn",
            Self::Imitation => "imitation",
        }
    }

    /// All of them.
    pub const ALL: [ModelType; 5] = [
        Self::Cvae,
        Self::CvaeJoint,
        Self::GainMlp,
        Self::GainCnn,
        Self::Imitation,
    ];
}

impl std::str::FromStr for ModelType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                format!("unknown model `{s}` (cvae, cvae-joint, gain-mlp, gain-cnn, imitation)")
            })
    }
}

/// Everything that configures one training run (stored in checkpoints; a resume must match it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The network.
    pub model: ModelType,
    /// Hidden units of the dense layers (CVAE, G, imitation; the CNN's sizes are fixed by §9.5).
    pub hidden: usize,
    /// Hidden dense layers of G (the CVAE, imitation have the original's 3).
    pub gain_mlp_layers: usize,
    /// CVAE latent dimensions.
    pub latent: usize,
    /// Dropout probability (after the first two hidden layers).
    pub dropout: f64,
    /// Weight λ of the textbook KL term ½ Σ (σ² + μ² − 1 − log σ²); the original code's factor is 4.
    pub kl_weight: f64,
    /// CVAE+GJ: weight of the squared error of the standardised gain column.
    pub gain_weight: f64,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Epoch cap.
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Share of worlds held out for validation.
    pub val_fraction: f64,
    /// Seed of initialisation, shuffling, dropout, latent noise and the split.
    pub seed: u64,
}

impl TrainConfig {
    /// The defaults for `model`.
    pub fn for_model(model: ModelType) -> Self {
        let (hidden, dropout, lr) = match model {
            // The paper's 512 (the original config says 256; the missing published files imply 512).
            ModelType::Cvae | ModelType::CvaeJoint | ModelType::Imitation => (512, 0.5, 1e-4),
            // Between the published 24 (weak, r ≈ 0.2) and the paper's "identical to Q_φ" 512.
            ModelType::GainMlp => (256, 0.1, 1e-3),
            ModelType::GainCnn => (0, 0.0, 1e-3),
        };
        Self {
            model,
            hidden,
            gain_mlp_layers: 3,
            latent: 3,
            dropout,
            kl_weight: 1.0,
            gain_weight: 1.0,
            learning_rate: lr,
            batch_size: 256,
            max_epochs: 200,
            patience: 10,
            val_fraction: 0.2,
            seed: 1,
        }
    }

    /// Checks the values; the message names the field.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad =
            |f: &str, why: &str| Err(TrainError::Config(format!("train config `{f}`: {why}")));
        if self.model != ModelType::GainCnn && self.hidden == 0 {
            return bad("hidden", "must be ≥ 1");
        }
        if self.latent == 0 {
            return bad("latent", "must be ≥ 1");
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad("dropout", "must be in [0, 1)");
        }
        if !(self.kl_weight >= 0.0 && self.kl_weight.is_finite()) {
            return bad("kl_weight", "must be finite and ≥ 0");
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad("learning_rate", "must be finite and > 0");
        }
        if self.batch_size < 2 {
            return bad("batch_size", "must be ≥ 2 (batch norm)");
        }
        if self.max_epochs == 0 || self.patience == 0 {
            return bad("max_epochs / patience", "must be ≥ 1");
        }
        if !(self.val_fraction > 0.0 && self.val_fraction < 1.0) {
            return bad("val_fraction", "must be in (0, 1)");
        }
        if self.model == ModelType::GainMlp && self.gain_mlp_layers == 0 {
            return bad("gain_mlp_layers", "must be ≥ 1");
        }
        Ok(())
    }
}

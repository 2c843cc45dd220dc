//! The planners `vantage` knows by name, and how to build one for a given N.
//!
//! One registry for `explore` and `eval`, so a method name means the same everywhere. Learned methods
//! find their models in a models folder (`--models`, default `models/`): our trained model by its file
//! name there, else the authors' published one under `published/` where one exists.

use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use vantage_core::planner::nbvp::NbvpPlanner;
use vantage_core::planner::{
    GainEvaluator, LocalPlanner, RaycastGain, Sampler, SamplingPlanner, UniformSampler,
};
use vantage_learn::planners::{CvaeSampler, ImitationSampler, ModelGain, SamplerGain};
use vantage_learn::{LearnedModel, ModelKind};

/// Method names accepted by `--planner` and in protocol files, with the paper's names.
pub const METHODS: &[(&str, &str)] = &[
    ("uniform", "Uniform"),
    ("nbvp", "RH-NBVP"),
    ("cvae", "CVAE"),
    ("cvae-g", "CVAE+G"),
    ("cvae-gj", "CVAE+GJ"),
    ("cvae-gcnn", "CVAE+GCNN"),
    ("uniform-g", "Uniform+G"),
    ("uniform-gcnn", "Uniform+GCNN"),
    ("imitation", "Imitation"),
];

/// Try caps per planning step, as in the original: 10 000 for uniform samples, 1000 for learned ones.
const UNIFORM_TRIES: usize = 10_000;
const LEARNED_TRIES: usize = 1_000;

/// Options that shape a planner beyond its name and N.
#[derive(Clone, Debug)]
pub struct MethodOptions {
    /// Yaws tried per feasible position (orientation optimisation); 1 = off.
    pub orientations: usize,
    /// Folder with the models.
    pub models_dir: PathBuf,
    /// Scale of the CVAE samplers' latent draws, `z ~ N(0, scale² I)` (1 = the prior).
    pub latent_scale: f32,
}

impl Default for MethodOptions {
    fn default() -> Self {
        Self {
            orientations: 1,
            models_dir: default_models_dir(),
            latent_scale: 1.0,
        }
    }
}

/// `models/` in the working directory if it exists, else the workspace's `models/`.
pub fn default_models_dir() -> PathBuf {
    let here = PathBuf::from("models");
    if here.is_dir() {
        here
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
    }
}

/// The models a method needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Need {
    GainMlp,
    GainCnn,
    Imitation,
    Cvae,
    CvaeJoint,
}

impl Need {
    fn kind(self) -> ModelKind {
        match self {
            Need::GainMlp => ModelKind::GainMlp,
            Need::GainCnn => ModelKind::GainCnn,
            Need::Imitation => ModelKind::Imitation,
            Need::Cvae | Need::CvaeJoint => ModelKind::CvaeDecoder,
        }
    }

    /// File names looked up in the models folder, in order.
    fn files(self) -> &'static [&'static str] {
        match self {
            Need::GainMlp => &["gain_mlp.onnx", "published/gain_estimator.onnx"],
            Need::GainCnn => &["gain_cnn.onnx", "published/cnn_gain_estimator.onnx"],
            Need::Imitation => &["imitation.onnx", "published/regression.onnx"],
            Need::Cvae => &["cvae.onnx"],
            Need::CvaeJoint => &["cvae_joint.onnx"],
        }
    }

    fn trainer(self) -> &'static str {
        match self {
            Need::GainMlp => "gain-mlp",
            Need::GainCnn => "gain-cnn",
            Need::Imitation => "imitation",
            Need::Cvae => "cvae",
            Need::CvaeJoint => "cvae-joint",
        }
    }
}

/// Loaded models, shared by every planner built from the same store (an evaluation loads each once).
#[derive(Default)]
pub struct ModelStore {
    loaded: Mutex<HashMap<PathBuf, Arc<LearnedModel>>>,
}

impl ModelStore {
    fn get(&self, dir: &Path, need: Need) -> Result<Arc<LearnedModel>> {
        let Some(path) = need
            .files()
            .iter()
            .map(|f| dir.join(f))
            .find(|p| p.exists())
        else {
            bail!(
                "no {} model in {}: looked for {}; train one with `vantage train {}` or point --models at a folder that has it",
                need.kind(),
                dir.display(),
                need.files().join(", "),
                need.trainer()
            );
        };
        let mut loaded = self
            .loaded
            .lock()
            .map_err(|_| anyhow::anyhow!("model store poisoned"))?;
        if let Some(m) = loaded.get(&path) {
            return Ok(m.clone());
        }
        let m = Arc::new(
            LearnedModel::load(&path, need.kind())
                .with_context(|| format!("cannot load {}", path.display()))?,
        );
        loaded.insert(path, m.clone());
        Ok(m)
    }
}

/// The N a method actually runs with: Imitation makes one forward pass per step (N = 1 always).
pub fn effective_n(name: &str, n: usize) -> usize {
    if name == "imitation" {
        1
    } else {
        n
    }
}

/// Builds the planner `name` with `n` samples.
pub fn build(
    name: &str,
    n: usize,
    options: &MethodOptions,
    store: &ModelStore,
) -> Result<Box<dyn LocalPlanner>> {
    if n == 0 {
        bail!("the number of samples N must be at least 1 (got 0)");
    }
    if options.orientations == 0 {
        bail!("--orientations must be at least 1 (got 0)");
    }
    let dir = options.models_dir.as_path();
    let gain = |need: Need, label: &str| -> Result<Box<dyn GainEvaluator>> {
        Ok(Box::new(ModelGain::new(label, store.get(dir, need)?)?))
    };
    let cvae = |need: Need| -> Result<Box<dyn Sampler>> {
        Ok(Box::new(
            CvaeSampler::new(need.trainer(), store.get(dir, need)?)?
                .with_latent_scale(options.latent_scale)?,
        ))
    };
    let sampling = |sampler: Box<dyn Sampler>,
                    gain: Box<dyn GainEvaluator>,
                    tries: usize|
     -> Box<dyn LocalPlanner> {
        Box::new(
            SamplingPlanner::new(name, sampler, gain, n, tries)
                .with_orientation_optimisation(options.orientations),
        )
    };
    Ok(match name {
        "uniform" => sampling(
            Box::new(UniformSampler),
            Box::<RaycastGain>::default(),
            UNIFORM_TRIES,
        ),
        "nbvp" => Box::new(NbvpPlanner::new(n)),
        "uniform-g" => sampling(
            Box::new(UniformSampler),
            gain(Need::GainMlp, "gain-mlp")?,
            UNIFORM_TRIES,
        ),
        "uniform-gcnn" => sampling(
            Box::new(UniformSampler),
            gain(Need::GainCnn, "gain-cnn")?,
            UNIFORM_TRIES,
        ),
        "cvae" => sampling(
            cvae(Need::Cvae)?,
            Box::<RaycastGain>::default(),
            LEARNED_TRIES,
        ),
        "cvae-g" => sampling(
            cvae(Need::Cvae)?,
            gain(Need::GainMlp, "gain-mlp")?,
            LEARNED_TRIES,
        ),
        "cvae-gcnn" => sampling(
            cvae(Need::Cvae)?,
            gain(Need::GainCnn, "gain-cnn")?,
            LEARNED_TRIES,
        ),
        "cvae-gj" => {
            let sampler = CvaeSampler::new("cvae-joint", store.get(dir, Need::CvaeJoint)?)?
                .with_latent_scale(options.latent_scale)?;
            if !sampler.predicts_gain() {
                bail!("cvae-gj needs a CVAE decoder with a gain output (4 values); cvae_joint.onnx has 3");
            }
            sampling(Box::new(sampler), Box::new(SamplerGain), LEARNED_TRIES)
        }
        "imitation" => Box::new(SamplingPlanner::new(
            name,
            Box::new(ImitationSampler::new(
                "imitation",
                store.get(dir, Need::Imitation)?,
            )?),
            Box::<RaycastGain>::default(),
            1,
            1,
        )),
        other => bail!(
            "unknown planner `{other}`; known planners: {}",
            METHODS
                .iter()
                .map(|(m, _)| *m)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_methods_build_and_bad_ones_are_refused() {
        let store = ModelStore::default();
        let options = MethodOptions::default();
        for m in ["uniform", "nbvp", "uniform-g", "uniform-gcnn", "imitation"] {
            assert_eq!(build(m, 5, &options, &store).unwrap().name(), m);
        }
        let e = build("uniform", 0, &options, &store)
            .err()
            .expect("N = 0 is refused")
            .to_string();
        assert!(e.contains("at least 1"), "{e}");
        let e = build("magic", 5, &options, &store)
            .err()
            .expect("unknown name is refused")
            .to_string();
        assert!(
            e.contains("unknown planner `magic`") && e.contains("cvae-gcnn"),
            "{e}"
        );
        let empty = MethodOptions {
            models_dir: std::env::temp_dir().join("vantage-no-models-here"),
            ..MethodOptions::default()
        };
        let e = build("uniform-g", 5, &empty, &store)
            .err()
            .expect("missing model is refused")
            .to_string();
        assert!(
            e.contains("gain_mlp.onnx") && e.contains("vantage train gain-mlp"),
            "{e}"
        );
        assert_eq!(effective_n("imitation", 10), 1);
        let nan = MethodOptions {
            latent_scale: f32::NAN,
            ..MethodOptions::default()
        };
        let e = build("cvae", 5, &nan, &store)
            .err()
            .expect("a NaN latent scale is refused")
            .to_string();
        assert!(e.contains("latent scale NaN"), "{e}");
    }
}

//! Learned samplers and gain evaluators behind the core's [`Sampler`] / [`GainEvaluator`] seams, so the
//! episode runner and the runtime services use them exactly like the classical ones.
//!
//! * [`ModelGain`] — a gain network (G or the CNN) scoring all N candidates of a step in one batched
//!   call; outputs are de-normalised with the card's output constants where the graph does not do it.
//! * [`CvaeSampler`] — the CVAE decoder: `z ~ N(0, I)` concatenated with the condition, all samples of
//!   a draw in one call; a 4-output decoder (CVAE+GJ) also predicts each sample's gain.
//! * [`ImitationSampler`] — one forward pass of the imitation network per draw.
//!
//! Inputs are built only from [`vantage_core::encoding`] and [`crate::layout`]; a model whose card
//! names another input layout is refused when the adapter is built.

use crate::card::{Affine, ModelKind, TrainingGeometry};
use crate::layout::{cnn_pose_features, push_gain_mlp_row, CONDITION_LEN, LAYOUT_ORIGINAL_V1};
use crate::model::LearnedModel;
use rand::{Rng, RngCore};
use std::sync::Arc;
use vantage_core::encoding::{cnn_map, cvae_condition};
use vantage_core::planner::{Candidate, GainEvaluator, PlanContext, PlannerError, Sampler};

/// Why a model cannot back a planner component.
#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    /// The card's input layout is one this code does not build.
    #[error(
        "model {model}: input layout `{found}` is not supported (this build feeds `{supported}`)"
    )]
    Layout {
        /// The model.
        model: String,
        /// The card's layout.
        found: String,
        /// What we feed.
        supported: &'static str,
    },
    /// The graph's inputs or outputs do not have the sizes the component needs.
    #[error("model {model}: {problem}")]
    Shape {
        /// The model.
        model: String,
        /// What does not fit.
        problem: String,
    },
}

fn check_layout(m: &LearnedModel) -> Result<(), AdapterError> {
    if m.card().input_layout_version != LAYOUT_ORIGINAL_V1 {
        return Err(AdapterError::Layout {
            model: m.path().display().to_string(),
            found: m.card().input_layout_version.clone(),
            supported: LAYOUT_ORIGINAL_V1,
        });
    }
    Ok(())
}

/// Refuses a planning situation other than the one `m` was trained in ([`TrainingGeometry`]):
/// the resolution and edge of L_t, the sensor's field of view and range.
fn check_geometry(name: &str, m: &LearnedModel, ctx: &PlanContext<'_>) -> Result<(), PlannerError> {
    let res = ctx.observed.resolution_m();
    let now = TrainingGeometry {
        resolution_m: res,
        local_map_cells: ctx.local.size(),
        fov_deg: ctx.sensor.fov_rad.to_degrees(),
        range_m: ctx.sensor.range_vox * res,
    };
    refuse_other_geometry(m, &now).map_err(|e| component_error(name, e))
}

/// `Err` naming every difference when `m` was trained for another situation than `now`: what a
/// consumer checks when it loads a model (a service, from its settings) and before it feeds one.
pub fn refuse_other_geometry(m: &LearnedModel, now: &TrainingGeometry) -> Result<(), String> {
    let wrong = m.card().trained_for.mismatches(now);
    if wrong.is_empty() {
        return Ok(());
    }
    Err(format!(
        "model `{}` was trained for {}; plan at its resolution with its sensor (lab: \
         `--resolution {} --robot paper`; runtime: `[mapper] resolution_m` and `[robot] \
         profile`), or train a model for this robot",
        m.card().name,
        wrong.join(", "),
        m.card().trained_for.resolution_m
    ))
}

fn shape_error(m: &LearnedModel, problem: String) -> AdapterError {
    AdapterError::Shape {
        model: m.path().display().to_string(),
        problem,
    }
}

fn component_error(name: &str, e: impl std::fmt::Display) -> PlannerError {
    PlannerError::Component {
        component: name.to_string(),
        message: e.to_string(),
    }
}

/// Output de-normalisation of output `k` (raw = normalised · std + mean) unless the graph applies it.
fn output_affine(m: &LearnedModel, k: usize) -> Option<Affine> {
    let name = &m.card().outputs.get(k)?.name;
    m.card()
        .normalisation
        .outputs
        .iter()
        .find(|a| &a.tensor == name && !a.in_graph)
        .cloned()
}

fn denormalise(a: &Option<Affine>, feature: usize, v: f32) -> f64 {
    match a {
        Some(a) => {
            let pick = |xs: &[f32]| xs.get(feature).or(xs.first()).copied().unwrap_or(0.0);
            f64::from(v * pick(&a.std).max(f32::MIN_POSITIVE) + pick(&a.mean))
        }
        None => f64::from(v),
    }
}

/// Which gain network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum GainNet {
    Mlp,
    Cnn { map_input: usize },
}

/// A learned gain evaluator (G or the CNN).
pub struct ModelGain {
    name: String,
    model: Arc<LearnedModel>,
    net: GainNet,
    out_affine: Option<Affine>,
    rows: Vec<f32>,
    maps: Vec<f32>,
}

impl ModelGain {
    /// Wraps a loaded `gain_mlp` or `gain_cnn` model; `name` is the component's name in errors.
    pub fn new(name: impl Into<String>, model: Arc<LearnedModel>) -> Result<Self, AdapterError> {
        check_layout(&model)?;
        let net = match model.card().kind {
            ModelKind::GainMlp => {
                if model.input_lens() != [CONDITION_LEN + 3] {
                    return Err(shape_error(
                        &model,
                        format!(
                            "a gain MLP needs one input of 203 values, the graph has {:?}",
                            model.input_lens()
                        ),
                    ));
                }
                GainNet::Mlp
            }
            ModelKind::GainCnn => {
                let lens = model.input_lens();
                let map_input = lens
                    .iter()
                    .position(|&l| l == 625)
                    .filter(|_| lens.len() == 2 && lens.contains(&4))
                    .ok_or_else(|| shape_error(&model, format!("a CNN gain model needs inputs of 625 and 4 values, the graph has {lens:?}")))?;
                GainNet::Cnn { map_input }
            }
            other => {
                return Err(shape_error(
                    &model,
                    format!("kind `{other}` is not a gain model"),
                ))
            }
        };
        if model.output_lens().first() != Some(&1) {
            return Err(shape_error(
                &model,
                format!(
                    "a gain model's first output must have 1 value, it has {:?}",
                    model.output_lens()
                ),
            ));
        }
        let out_affine = output_affine(&model, 0);
        Ok(Self {
            name: name.into(),
            model,
            net,
            out_affine,
            rows: Vec::new(),
            maps: Vec::new(),
        })
    }
}

impl GainEvaluator for ModelGain {
    fn name(&self) -> &str {
        &self.name
    }

    fn evaluate(
        &mut self,
        ctx: &PlanContext<'_>,
        candidates: &[Candidate],
        gains: &mut Vec<f64>,
    ) -> Result<(), PlannerError> {
        gains.clear();
        check_geometry(&self.name, &self.model, ctx)?;
        let n = candidates.len();
        self.rows.clear();
        let out = match self.net {
            GainNet::Mlp => {
                let cond = cvae_condition(ctx.local);
                for c in candidates {
                    push_gain_mlp_row(
                        &mut self.rows,
                        c.offset_vox.x,
                        c.offset_vox.y,
                        c.yaw_rad,
                        &cond,
                    );
                }
                self.model.run(n, &[&self.rows])
            }
            GainNet::Cnn { map_input } => {
                let map = cnn_map(ctx.local);
                self.maps.clear();
                for c in candidates {
                    self.maps.extend_from_slice(&map);
                    self.rows.extend_from_slice(&cnn_pose_features(
                        c.offset_vox.x,
                        c.offset_vox.y,
                        c.yaw_rad,
                    ));
                }
                let inputs: [&[f32]; 2] = if map_input == 0 {
                    [&self.maps, &self.rows]
                } else {
                    [&self.rows, &self.maps]
                };
                self.model.run(n, &inputs)
            }
        }
        .map_err(|e| component_error(&self.name, e))?;
        gains.extend(out[0].iter().map(|&v| denormalise(&self.out_affine, 0, v)));
        Ok(())
    }
}

/// One standard normal draw (Box–Muller) from the episode's RNG.
fn standard_normal(rng: &mut dyn RngCore) -> f32 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen_range(0.0..1.0);
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// How a decoder takes its latent sample and the condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DecoderInputs {
    /// One input `concat(z, condition)` (the original's layout).
    Concatenated,
    /// Two inputs, `z` and `condition`; `condition_first` gives their order in the graph.
    Separate { condition_first: bool },
}

/// The CVAE decoder as a sampler.
pub struct CvaeSampler {
    name: String,
    model: Arc<LearnedModel>,
    latent_dim: usize,
    inputs: DecoderInputs,
    with_gain: bool,
    latent_scale: f32,
    affines: Vec<Option<Affine>>,
    rows: Vec<f32>,
    conds: Vec<f32>,
}

impl CvaeSampler {
    /// Wraps a loaded `cvae_decoder`: inputs `concat(z, condition)`, or `z` and `condition` separately;
    /// output 3 values (dx, dy, yaw), or 4 with a predicted gain.
    pub fn new(name: impl Into<String>, model: Arc<LearnedModel>) -> Result<Self, AdapterError> {
        check_layout(&model)?;
        if model.card().kind != ModelKind::CvaeDecoder {
            return Err(shape_error(
                &model,
                format!("kind `{}` is not a CVAE decoder", model.card().kind),
            ));
        }
        let lens = model.input_lens();
        let (latent_dim, inputs) = match lens.as_slice() {
            [l] if *l > CONDITION_LEN => (l - CONDITION_LEN, DecoderInputs::Concatenated),
            [z, c] if *c == CONDITION_LEN => (*z, DecoderInputs::Separate { condition_first: false }),
            [c, z] if *c == CONDITION_LEN => (*z, DecoderInputs::Separate { condition_first: true }),
            _ => {
                return Err(shape_error(
                    &model,
                    format!("a CVAE decoder takes latent + 200 condition values (one input or two), the graph has {lens:?}"),
                ))
            }
        };
        let with_gain = match model.output_lens().first() {
            Some(3) => false,
            Some(4) => true,
            other => {
                return Err(shape_error(
                    &model,
                    format!(
                    "a CVAE decoder outputs 3 (dx, dy, yaw) or 4 (+ gain) values, not {other:?}"
                ),
                ))
            }
        };
        let affines = vec![output_affine(&model, 0)];
        Ok(Self {
            name: name.into(),
            model,
            latent_dim,
            inputs,
            with_gain,
            latent_scale: 1.0,
            affines,
            rows: Vec::new(),
            conds: Vec::new(),
        })
    }

    /// Draws the latent sample from `N(0, scale² I)` instead of the prior `N(0, I)` (a sampling
    /// temperature: > 1 spreads the views, < 1 concentrates them on the decoder's mode). Non-finite or
    /// negative scales are refused.
    pub fn with_latent_scale(mut self, scale: f32) -> Result<Self, AdapterError> {
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(shape_error(
                &self.model,
                format!("latent scale {scale} must be finite and ≥ 0"),
            ));
        }
        self.latent_scale = scale;
        Ok(self)
    }

    /// Whether the decoder predicts each sample's gain (CVAE+GJ).
    pub fn predicts_gain(&self) -> bool {
        self.with_gain
    }
}

impl Sampler for CvaeSampler {
    fn name(&self) -> &str {
        &self.name
    }

    fn propose(
        &mut self,
        ctx: &PlanContext<'_>,
        count: usize,
        rng: &mut dyn RngCore,
        out: &mut Vec<Candidate>,
    ) -> Result<(), PlannerError> {
        check_geometry(&self.name, &self.model, ctx)?;
        let cond = cvae_condition(ctx.local);
        self.rows.clear();
        self.conds.clear();
        let concatenated = self.inputs == DecoderInputs::Concatenated;
        for _ in 0..count {
            for _ in 0..self.latent_dim {
                self.rows.push(self.latent_scale * standard_normal(rng));
            }
            if concatenated {
                self.rows.extend_from_slice(&cond);
            } else {
                self.conds.extend_from_slice(&cond);
            }
        }
        let y = match self.inputs {
            DecoderInputs::Concatenated => self.model.run(count, &[&self.rows]),
            DecoderInputs::Separate {
                condition_first: false,
            } => self.model.run(count, &[&self.rows, &self.conds]),
            DecoderInputs::Separate {
                condition_first: true,
            } => self.model.run(count, &[&self.conds, &self.rows]),
        }
        .map_err(|e| component_error(&self.name, e))?;
        let width = if self.with_gain { 4 } else { 3 };
        let a = &self.affines[0];
        for row in y[0].chunks_exact(width) {
            let mut c = Candidate::new(
                denormalise(a, 0, row[0]),
                denormalise(a, 1, row[1]),
                denormalise(a, 2, row[2]),
            );
            if self.with_gain {
                c.predicted_gain = Some(denormalise(a, 3, row[3]));
            }
            out.push(c);
        }
        Ok(())
    }
}

/// The imitation network as a sampler: one deterministic view per draw.
pub struct ImitationSampler {
    name: String,
    model: Arc<LearnedModel>,
    affine: Option<Affine>,
}

impl ImitationSampler {
    /// Wraps a loaded `imitation` model (200 condition values → (dx, dy, yaw)).
    pub fn new(name: impl Into<String>, model: Arc<LearnedModel>) -> Result<Self, AdapterError> {
        check_layout(&model)?;
        if model.card().kind != ModelKind::Imitation
            || model.input_lens() != [CONDITION_LEN]
            || model.output_lens().first() != Some(&3)
        {
            return Err(shape_error(
                &model,
                "an imitation model maps 200 condition values to 3 (dx, dy, yaw)".into(),
            ));
        }
        let affine = output_affine(&model, 0);
        Ok(Self {
            name: name.into(),
            model,
            affine,
        })
    }
}

impl Sampler for ImitationSampler {
    fn name(&self) -> &str {
        &self.name
    }

    fn propose(
        &mut self,
        ctx: &PlanContext<'_>,
        count: usize,
        _rng: &mut dyn RngCore,
        out: &mut Vec<Candidate>,
    ) -> Result<(), PlannerError> {
        if count == 0 {
            return Ok(());
        }
        check_geometry(&self.name, &self.model, ctx)?;
        let cond = cvae_condition(ctx.local);
        let y = self
            .model
            .run(1, &[&cond])
            .map_err(|e| component_error(&self.name, e))?;
        let a = &self.affine;
        out.push(Candidate::new(
            denormalise(a, 0, y[0][0]),
            denormalise(a, 1, y[0][1]),
            denormalise(a, 2, y[0][2]),
        ));
        Ok(())
    }
}

/// The gain a sampler predicted itself (CVAE+GJ's fourth output); candidates without one score 0.
#[derive(Clone, Debug, Default)]
pub struct SamplerGain;

impl GainEvaluator for SamplerGain {
    fn name(&self) -> &str {
        "sampler-predicted"
    }

    fn evaluate(
        &mut self,
        _ctx: &PlanContext<'_>,
        candidates: &[Candidate],
        gains: &mut Vec<f64>,
    ) -> Result<(), PlannerError> {
        gains.clear();
        gains.extend(candidates.iter().map(|c| c.predicted_gain.unwrap_or(0.0)));
        Ok(())
    }
}

//! The training loop: Adam on shuffled mini-batches, a validation pass per epoch (eval mode), early
//! stopping on the validation loss with the best weights kept, progress events, and checkpoints
//! (`state.json`, `model.bpk`, `best.bpk`, `optim.bpk`) from which a later call resumes.
//!
//! Determinism: the shuffle of epoch `e` and the backend RNG (dropout, CVAE noise) are re-seeded from
//! `(seed, e)` at the start of every epoch, so a resumed run draws what the uninterrupted run would; runs
//! in one process take turns (the backend RNG is process-wide).

use super::data::{self, Norm, Table};
use super::nets::{CnnGain, Cvae, Stack, CNN_SIDE};
use super::{ModelType, TrainConfig};
use crate::dataset::{Counts, Dataset, DatasetHeader};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why training failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The dataset does not allow this training.
    #[error("dataset: {0}")]
    Data(String),
    /// A checkpoint could not be written or read, or belongs to another run.
    #[error("checkpoint {path}: {problem}")]
    Checkpoint {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// The loss became NaN or infinite.
    #[error("epoch {epoch}: the training loss is {value} (diverged; lower the learning rate)")]
    Diverged {
        /// The epoch.
        epoch: usize,
        /// The loss.
        value: f64,
    },
    /// The ONNX export or card failed.
    #[error("export: {0}")]
    Export(String),
}

/// What one epoch gave.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// Epoch number (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Mean validation loss (eval mode).
    pub val_loss: f64,
    /// Validation metrics by name (loss parts; gain models: `mse_cells2` and `gain_pearson_r`).
    pub val_metrics: BTreeMap<String, f64>,
    /// Training rows per second in this epoch.
    pub samples_per_s: f64,
    /// Wall time of the epoch (s), training and validation.
    pub wall_s: f64,
}

/// Progress of a run.
#[derive(Clone, Debug)]
pub enum TrainEvent<'a> {
    /// A mini-batch finished.
    Batch {
        /// Epoch (1-based).
        epoch: usize,
        /// Batches done in this epoch.
        done: usize,
        /// Batches per epoch.
        of: usize,
    },
    /// An epoch finished.
    Epoch(&'a EpochReport),
}

/// The network of a run.
#[derive(Module, Debug)]
pub enum Net {
    /// CVAE / CVAE+GJ.
    Cvae(Cvae),
    /// G or imitation.
    Mlp(Stack),
    /// CNN gain model.
    Cnn(CnnGain),
}

/// A finished run: the best epoch's weights, the history, what is needed to export.
#[derive(Debug)]
pub struct Trained {
    /// The settings.
    pub config: TrainConfig,
    /// The normalisation used (folded into the export).
    pub norm: Norm,
    /// One report per epoch.
    pub history: Vec<EpochReport>,
    /// The epoch whose weights are kept.
    pub best_epoch: usize,
    /// Rows (train, validation) and worlds (train, validation).
    pub split: SplitInfo,
    /// What the dataset was (for the card).
    pub dataset: String,
    /// The best network (eval mode).
    pub net: Net,
    /// Whether this run resumed from a checkpoint.
    pub resumed: bool,
}

/// Sizes of the split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitInfo {
    /// Training rows.
    pub train_rows: usize,
    /// Validation rows.
    pub val_rows: usize,
    /// Training worlds.
    pub train_worlds: usize,
    /// Validation worlds.
    pub val_worlds: usize,
}

impl Trained {
    /// Runs the kept network (eval mode) on `batch` rows of raw inputs laid out as the exported ONNX graph
    /// takes them (the same inputs, in the same order) and returns its raw outputs, row-major: what the
    /// export must reproduce.
    pub fn forward_raw(&self, batch: usize, inputs: &[&[f32]]) -> Result<Vec<f32>, TrainError> {
        let device = Device::flex();
        let t = |k: usize, width: usize| -> Result<Tensor<2>, TrainError> {
            let v = inputs
                .get(k)
                .filter(|v| v.len() == batch * width)
                .ok_or_else(|| {
                    TrainError::Config(format!("input {k}: expected {batch} × {width} values"))
                })?;
            Ok(Tensor::from_data(
                burn::tensor::TensorData::new(v.to_vec(), [batch, width]),
                &device,
            ))
        };
        let n = &self.norm;
        let cond = crate::dataset::COND_LEN;
        let out = match &self.net {
            Net::Cvae(cvae) => {
                let y = cvae
                    .decoder
                    .forward(Tensor::cat(vec![t(0, self.config.latent)?, t(1, cond)?], 1));
                let mut v = y.into_data().try_to_vec::<f32>().unwrap_or_default();
                if self.config.model == ModelType::CvaeJoint {
                    for row in v.chunks_mut(4) {
                        row[3] = row[3] * n.gain_std + n.gain_mean;
                    }
                }
                v
            }
            Net::Mlp(stack) if self.config.model == ModelType::Imitation => stack
                .forward(t(0, cond)?)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap_or_default(),
            Net::Mlp(stack) => {
                let mut raw = inputs.first().map(|v| v.to_vec()).unwrap_or_default();
                if raw.len() != batch * (3 + cond) {
                    return Err(TrainError::Config(format!(
                        "input 0: expected {batch} × {} values",
                        3 + cond
                    )));
                }
                for row in raw.chunks_mut(3 + cond) {
                    for ((v, m), sd) in row.iter_mut().zip(&n.pose_mean).zip(&n.pose_std) {
                        *v = (*v - m) / sd;
                    }
                }
                let x = Tensor::from_data(
                    burn::tensor::TensorData::new(raw, [batch, 3 + cond]),
                    &device,
                );
                let v = stack
                    .forward(x)
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap_or_default();
                v.into_iter()
                    .map(|g| g * n.gain_std + n.gain_mean)
                    .collect()
            }
            Net::Cnn(cnn) => {
                let map: Tensor<4> =
                    t(0, CNN_SIDE * CNN_SIDE)?.reshape([batch, 1, CNN_SIDE, CNN_SIDE]);
                let v = cnn
                    .forward(map, t(1, 4)?)
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap_or_default();
                v.into_iter().map(|g| g * n.gain_std).collect()
            }
        };
        Ok(out)
    }

    /// The best validation loss.
    pub fn best_val_loss(&self) -> f64 {
        self.history
            .iter()
            .find(|r| r.epoch == self.best_epoch)
            .map_or(f64::NAN, |r| r.val_loss)
    }
}

#[derive(Serialize, Deserialize)]
struct State {
    config: TrainConfig,
    dataset: String,
    norm: Norm,
    history: Vec<EpochReport>,
    best_epoch: usize,
}

fn new_net(config: &TrainConfig, device: &Device) -> Net {
    let h = config.hidden;
    match config.model {
        ModelType::Cvae | ModelType::CvaeJoint => Net::Cvae(Cvae::new(
            if config.model == ModelType::CvaeJoint {
                4
            } else {
                3
            },
            crate::dataset::COND_LEN,
            h,
            config.latent,
            config.dropout,
            device,
        )),
        ModelType::Imitation => Net::Mlp(Stack::new(
            &[crate::dataset::COND_LEN, h, h, h, 3],
            config.dropout,
            2,
            false,
            device,
        )),
        ModelType::GainMlp => {
            let mut dims = vec![3 + crate::dataset::COND_LEN];
            dims.extend(std::iter::repeat_n(h, config.gain_mlp_layers));
            dims.push(1);
            Net::Mlp(Stack::new(&dims, config.dropout, 1, false, device))
        }
        ModelType::GainCnn => Net::Cnn(CnnGain::new(device)),
    }
}

/// Squared shortest-arc yaw error per row, for any values of the two angles.
fn arc2(pred: Tensor<2>, target: Tensor<2>) -> Tensor<2> {
    let tau = std::f32::consts::TAU;
    let d = pred - target;
    let d = d.clone() - (d / tau).floor() * tau; // [0, 2π)
    let arc = d.clone().min_pair(d.neg() + tau);
    arc.square()
}

/// Mean (dx, dy) MSE + mean squared arc of yaw (the CVAE reconstruction and imitation loss).
fn recon(pred: &Tensor<2>, target: &Tensor<2>) -> Tensor<1> {
    let xy = (pred.clone().narrow(1, 0, 2) - target.clone().narrow(1, 0, 2))
        .square()
        .mean();
    let yaw = arc2(pred.clone().narrow(1, 2, 1), target.clone().narrow(1, 2, 1)).mean();
    xy + yaw
}

/// A batch's loss, its named parts (each a batch mean) and, for models that predict a gain, the
/// predicted and true (standardised) gains for the validation correlation.
struct BatchLoss {
    total: Tensor<1>,
    parts: Vec<(&'static str, Tensor<1>)>,
    gains: Option<(Tensor<2>, Tensor<2>)>,
}

/// Running sums of a Pearson correlation between predicted and true gains.
#[derive(Default)]
struct Pearson {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
}

impl Pearson {
    fn add(&mut self, pred: Tensor<2>, truth: Tensor<2>) {
        let v = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap_or_default();
        self.add_values(&v(pred), &v(truth));
    }

    fn add_values(&mut self, pred: &[f32], truth: &[f32]) {
        for (&x, &y) in pred.iter().zip(truth) {
            let (x, y) = (f64::from(x), f64::from(y));
            self.n += 1.0;
            self.sx += x;
            self.sy += y;
            self.sxx += x * x;
            self.syy += y * y;
            self.sxy += x * y;
        }
    }

    /// r, or `None` with fewer than two values or a constant side.
    fn r(&self) -> Option<f64> {
        let cov = self.n * self.sxy - self.sx * self.sy;
        let vx = self.n * self.sxx - self.sx * self.sx;
        let vy = self.n * self.syy - self.sy * self.sy;
        (self.n >= 2.0 && vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
    }
}

fn loss(
    net: &Net,
    config: &TrainConfig,
    table: &Table,
    idx: &[usize],
    device: &Device,
) -> BatchLoss {
    let col = |k: usize| table.columns[k].batch(idx, device);
    let (total, parts, gains) = match net {
        Net::Cvae(cvae) => {
            let x = col(0);
            let (mu, logvar, x_hat) = cvae.forward(x.clone(), col(1));
            let rec = recon(&x_hat, &x);
            let kl = ((logvar.clone().exp() + mu.square() - logvar - 1.0).sum_dim(1) * 0.5).mean();
            let mut total = rec.clone() + kl.clone() * config.kl_weight;
            let mut parts = vec![("recon", rec), ("kl", kl)];
            let mut gains = None;
            if config.model == ModelType::CvaeJoint {
                let (pred, truth) = (x_hat.narrow(1, 3, 1), x.narrow(1, 3, 1));
                let g = (pred.clone() - truth.clone()).square().mean();
                total = total + g.clone() * config.gain_weight;
                parts.push(("gain_mse_std", g));
                gains = Some((pred, truth));
            }
            (total, parts, gains)
        }
        Net::Mlp(stack) => {
            let out = stack.forward(col(0));
            let target = col(1);
            if config.model == ModelType::Imitation {
                let rec = recon(&out, &target);
                (rec.clone(), vec![("recon", rec)], None)
            } else {
                let mse = (out.clone() - target.clone()).square().mean();
                (mse.clone(), vec![("mse_norm", mse)], Some((out, target)))
            }
        }
        Net::Cnn(cnn) => {
            let map: Tensor<4> = col(0).reshape([idx.len(), 1, CNN_SIDE, CNN_SIDE]);
            let out = cnn.forward(map, col(1));
            let target = col(2);
            let mse = (out.clone() - target.clone()).square().mean();
            (mse.clone(), vec![("mse_norm", mse)], Some((out, target)))
        }
    };
    BatchLoss {
        total,
        parts,
        gains,
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    f64::from(t.into_scalar::<f32>())
}

fn ckpt_err(path: &Path, problem: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        problem: problem.to_string(),
    }
}

/// The dataset as the model card names it: one part, or the joined parts (`vantage train --data A
/// --data B`) each with its own row counts, after the total.
fn describe(ds: &Dataset) -> String {
    if ds.header.appended.is_empty() {
        return describe_header(&ds.header, ds.header.counts);
    }
    // The joined header's counts are the total; the first part's own are what the others leave.
    let mut first = ds.header.counts;
    for h in &ds.header.appended {
        first.rows = first.rows.saturating_sub(h.counts.rows);
        first.chosen = first.chosen.saturating_sub(h.counts.chosen);
        first.negatives = first.negatives.saturating_sub(h.counts.negatives);
        first.maps = first.maps.saturating_sub(h.counts.maps);
        first.worlds = first.worlds.saturating_sub(h.counts.worlds);
    }
    let parts = std::iter::once(describe_header(&ds.header, first))
        .chain(
            ds.header
                .appended
                .iter()
                .map(|h| describe_header(h, h.counts)),
        )
        .collect::<Vec<_>>()
        .join(" + ");
    format!("{} rows in all, joined: {parts}", ds.header.counts.rows)
}

fn describe_header(h: &DatasetHeader, counts: Counts) -> String {
    let explorer = h.config.explorer.as_ref().map_or(String::new(), |e| {
        format!(
            ", explored by the CVAE {} (sha256 {}…, latent scale {}, N = {})",
            e.model,
            e.model_sha256.get(..12).unwrap_or(&e.model_sha256),
            e.latent_scale,
            h.config.explore_samples
        )
    });
    format!(
        "{} v{}: {} rows ({} chosen, {} negatives) from {} maps of {} maze worlds (seeds {}..{}, shards {:?}/{}{}); {}",
        h.format,
        h.format_version,
        counts.rows,
        counts.chosen,
        counts.negatives,
        counts.maps,
        counts.worlds,
        h.config.base_seed,
        h.config.base_seed + h.config.worlds,
        h.shards,
        h.shard_count,
        explorer,
        if h.command.is_empty() {
            "command not recorded".to_string()
        } else {
            format!("made by `{}`", h.command)
        }
    )
}

/// Trains `config.model` on `dataset`. With `checkpoint_dir`, writes a checkpoint after every epoch
/// and, when the folder already holds one of the same run (same config and dataset), resumes from it
/// (a run that had already stopped returns at once). `progress` sees every batch and epoch.
pub fn train(
    dataset: &Dataset,
    config: &TrainConfig,
    checkpoint_dir: Option<&Path>,
    progress: &mut dyn FnMut(TrainEvent<'_>),
) -> Result<Trained, TrainError> {
    config.validate()?;
    // The backend RNG (initialisation, dropout, noise) is shared by the process: one run at a time keeps
    // every run reproducible from its seed. A run that panicked leaves nothing that needs cleaning.
    static ONE_RUN_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = ONE_RUN_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let table = data::build(dataset, config)?;
    let desc = describe(dataset);
    let base = Device::flex();
    base.seed(config.seed);
    let ad = base.clone().autodiff();
    let mut net = new_net(config, &ad);
    let mut best = net.clone();
    let mut optim: ModuleOptimizer = AdamConfig::new().init();
    let mut history: Vec<EpochReport> = Vec::new();
    let mut best_epoch = 0;
    let mut resumed = false;

    if let Some(dir) = checkpoint_dir {
        std::fs::create_dir_all(dir).map_err(|e| ckpt_err(dir, e))?;
        let state_path = dir.join("state.json");
        if state_path.exists() {
            let text =
                std::fs::read_to_string(&state_path).map_err(|e| ckpt_err(&state_path, e))?;
            let state: State = serde_json::from_str(&text).map_err(|e| ckpt_err(&state_path, e))?;
            // The epoch cap and the patience may change between calls (that is how a run is extended).
            let comparable = TrainConfig {
                max_epochs: config.max_epochs,
                patience: config.patience,
                ..state.config.clone()
            };
            if comparable != *config {
                return Err(ckpt_err(
                    &state_path,
                    "was written with other training settings; use another folder or the same settings",
                ));
            }
            if state.dataset != desc || state.norm != table.norm {
                return Err(ckpt_err(&state_path, "was written for another dataset"));
            }
            net = net
                .try_load_file(dir.join("model.bpk"))
                .map_err(|e| ckpt_err(&dir.join("model.bpk"), format!("{e:?}")))?;
            best = best
                .try_load_file(dir.join("best.bpk"))
                .map_err(|e| ckpt_err(&dir.join("best.bpk"), format!("{e:?}")))?;
            optim = optim
                .load(dir.join("optim.bpk"))
                .map_err(|e| ckpt_err(&dir.join("optim.bpk"), format!("{e:?}")))?;
            history = state.history;
            best_epoch = state.best_epoch;
            resumed = true;
        }
    }

    let stopped = |history: &[EpochReport], best_epoch: usize| {
        let last = history.last().map_or(0, |r| r.epoch);
        last >= config.max_epochs || (last > 0 && last - best_epoch >= config.patience)
    };
    let batches = table.train.len().div_ceil(config.batch_size);
    while !stopped(&history, best_epoch) {
        let epoch = history.last().map_or(0, |r| r.epoch) + 1;
        let t0 = Instant::now();
        let epoch_seed = config
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(epoch as u64);
        base.seed(epoch_seed);
        let mut order = table.train.clone();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(epoch_seed));
        let (mut sum, mut n) = (0.0, 0usize);
        for (b, idx) in order.chunks(config.batch_size).enumerate() {
            if idx.len() < 2 {
                continue; // batch norm needs two rows
            }
            let l = loss(&net, config, &table, idx, &ad).total;
            let value = scalar(l.clone());
            if !value.is_finite() {
                return Err(TrainError::Diverged { epoch, value });
            }
            sum += value * idx.len() as f64;
            n += idx.len();
            let grads = GradientsParams::from_grads(l.backward(), &net);
            net = optim.step(config.learning_rate, net, grads);
            progress(TrainEvent::Batch {
                epoch,
                done: b + 1,
                of: batches,
            });
        }
        let train_s = t0.elapsed().as_secs_f64();
        // Validation in eval mode (dropout off, batch-norm running statistics), fixed noise.
        base.seed(epoch_seed ^ 0x5EED);
        let eval = net.valid();
        let (mut vsum, mut vn) = (0.0, 0usize);
        let mut parts: BTreeMap<String, f64> = BTreeMap::new();
        let mut pearson = Pearson::default();
        for idx in table.val.chunks(config.batch_size.max(256)) {
            let b = loss(&eval, config, &table, idx, &base);
            vsum += scalar(b.total) * idx.len() as f64;
            vn += idx.len();
            for (k, v) in b.parts {
                *parts.entry(k.to_string()).or_default() += scalar(v) * idx.len() as f64;
            }
            if let Some((pred, truth)) = b.gains {
                pearson.add(pred, truth);
            }
        }
        for v in parts.values_mut() {
            *v /= vn.max(1) as f64;
        }
        // Pearson r of predicted vs true gain (invariant to the standardisation).
        if let Some(r) = pearson.r() {
            parts.insert("gain_pearson_r".into(), r);
        }
        if let Some(m) = parts.get("mse_norm").copied() {
            let s = f64::from(table.norm.gain_std);
            parts.insert("mse_cells2".into(), m * s * s);
        }
        if let Some(m) = parts.get("gain_mse_std").copied() {
            let s = f64::from(table.norm.gain_std);
            parts.insert("gain_mse_cells2".into(), m * s * s);
        }
        let report = EpochReport {
            epoch,
            train_loss: sum / n.max(1) as f64,
            val_loss: vsum / vn.max(1) as f64,
            val_metrics: parts,
            samples_per_s: n as f64 / train_s.max(1e-9),
            wall_s: t0.elapsed().as_secs_f64(),
        };
        let best_val = history
            .iter()
            .find(|r| r.epoch == best_epoch)
            .map_or(f64::INFINITY, |r| r.val_loss);
        if report.val_loss < best_val {
            best_epoch = epoch;
            best = net.clone();
        }
        history.push(report);
        progress(TrainEvent::Epoch(history.last().expect("just pushed")));
        if let Some(dir) = checkpoint_dir {
            save_checkpoint(
                dir,
                &net,
                &best,
                &optim,
                config,
                &desc,
                &table.norm,
                &history,
                best_epoch,
            )?;
        }
    }
    Ok(Trained {
        config: config.clone(),
        norm: table.norm.clone(),
        history,
        best_epoch,
        split: SplitInfo {
            train_rows: table.train.len(),
            val_rows: table.val.len(),
            train_worlds: table.worlds.0,
            val_worlds: table.worlds.1,
        },
        dataset: desc,
        net: best.valid(),
        resumed,
    })
}

#[allow(clippy::too_many_arguments)]
fn save_checkpoint(
    dir: &Path,
    net: &Net,
    best: &Net,
    optim: &ModuleOptimizer,
    config: &TrainConfig,
    desc: &str,
    norm: &Norm,
    history: &[EpochReport],
    best_epoch: usize,
) -> Result<(), TrainError> {
    // Write everything under temporary names, then rename the state last: a crash mid-way leaves the
    // previous checkpoint whole.
    let tmp = |name: &str| dir.join(format!("{name}.tmp"));
    net.clone()
        .save_file(tmp("model.bpk"))
        .map_err(|e| ckpt_err(&tmp("model.bpk"), format!("{e:?}")))?;
    best.clone()
        .save_file(tmp("best.bpk"))
        .map_err(|e| ckpt_err(&tmp("best.bpk"), format!("{e:?}")))?;
    optim
        .save(tmp("optim.bpk"))
        .map_err(|e| ckpt_err(&tmp("optim.bpk"), format!("{e:?}")))?;
    let state = State {
        config: config.clone(),
        dataset: desc.to_string(),
        norm: norm.clone(),
        history: history.to_vec(),
        best_epoch,
    };
    let json = serde_json::to_string_pretty(&state).map_err(|e| ckpt_err(dir, e))?;
    std::fs::write(tmp("state.json"), json).map_err(|e| ckpt_err(&tmp("state.json"), e))?;
    for name in ["model.bpk", "best.bpk", "optim.bpk", "state.json"] {
        std::fs::rename(tmp(name), dir.join(name)).map_err(|e| ckpt_err(&dir.join(name), e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{describe, Pearson};
    use crate::dataset::{concat, generate, DatasetConfig, Shard};

    #[test]
    fn a_joined_dataset_is_described_part_by_part_with_its_own_counts() {
        let tiny = |base_seed| DatasetConfig {
            worlds: 2,
            base_seed,
            label_samples: 4,
            label_runs: 2,
            yaws_per_position: 1,
            negatives_per_map: 1,
            maps_per_world: 1,
            explore_steps: 4,
            ..DatasetConfig::default()
        };
        let a = generate(&tiny(7_000), Shard::WHOLE, &|_| {}).expect("generates");
        let b = generate(&tiny(9_000), Shard::WHOLE, &|_| {}).expect("generates");
        let one = describe(&a);
        assert!(one.contains(&format!("{} rows (", a.len())), "{one}");
        let joined = describe(&concat(vec![a.clone(), b.clone()]).expect("joins"));
        let total = a.len() + b.len();
        assert!(
            joined.starts_with(&format!("{total} rows in all, joined: ")),
            "{joined}"
        );
        let rows = |ds: &crate::dataset::Dataset| {
            format!("{} rows ({} chosen", ds.len(), ds.header.counts.chosen)
        };
        let (at_a, at_b) = (joined.find(&rows(&a)), joined.rfind(&rows(&b)));
        assert!(
            at_a.is_some() && at_b.is_some() && at_a < at_b,
            "each part with its own counts: {joined}"
        );
        assert!(
            joined.contains("seeds 7000..7002") && joined.contains("seeds 9000..9002"),
            "{joined}"
        );
    }

    fn r(x: &[f32], y: &[f32]) -> Option<f64> {
        let mut p = Pearson::default();
        p.add_values(x, y);
        p.r()
    }

    #[test]
    fn pearson_of_known_series() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((r(&x, &[3.0, 5.0, 7.0, 9.0, 11.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((r(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        // numpy.corrcoef([1,2,3,4,5], [2,1,4,3,5])[0,1] = 0.8
        assert!((r(&x, &[2.0, 1.0, 4.0, 3.0, 5.0]).unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(r(&x, &[2.0; 5]), None, "a constant side has no correlation");
        assert_eq!(r(&[1.0], &[1.0]), None);
    }
}

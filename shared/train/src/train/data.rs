//! From a [`Dataset`] to the numbers a network trains on: which rows, the world split, the input
//! columns of each model and the normalisation constants (computed on the training rows only).

use super::{ModelType, TrainConfig, TrainError};
use crate::dataset::{Dataset, SampleKind, COND_LEN, MAP25_LEN};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use vantage_core::encoding::{cnn_pose, gain_mlp_pose};

/// Normalisation constants, as `(raw − mean) / std`; applied by the trainer and folded into the exported
/// graph's first/last dense layer, so the ONNX models take and give raw units.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Norm {
    /// Per-feature mean of the G pose input `(r, θ, ψ)` (empty: not normalised).
    pub pose_mean: Vec<f32>,
    /// Per-feature std of the G pose input.
    pub pose_std: Vec<f32>,
    /// Mean of the gain target (cells).
    pub gain_mean: f32,
    /// Std (scale) of the gain target (cells); 1 when not normalised.
    pub gain_std: f32,
}

/// One input (or target) column block: `width` values per row.
pub struct Column {
    pub width: usize,
    pub values: Vec<f32>,
}

impl Column {
    fn new(width: usize, rows: usize) -> Self {
        Self {
            width,
            values: Vec::with_capacity(width * rows),
        }
    }

    /// The rows `idx` as a `(len, width)` tensor.
    pub fn batch(&self, idx: &[usize], device: &Device) -> Tensor<2> {
        let mut v = Vec::with_capacity(idx.len() * self.width);
        for &r in idx {
            v.extend_from_slice(&self.values[r * self.width..(r + 1) * self.width]);
        }
        Tensor::from_data(TensorData::new(v, [idx.len(), self.width]), device)
    }
}

/// The columns of one model over the selected rows, with the split.
pub struct Table {
    /// Model inputs then targets, per model (see [`build`]).
    pub columns: Vec<Column>,
    /// Training row indices (into the columns).
    pub train: Vec<usize>,
    /// Validation row indices.
    pub val: Vec<usize>,
    /// Normalisation in use.
    pub norm: Norm,
    /// Distinct worlds in training / validation.
    pub worlds: (usize, usize),
}

fn mix(seed: u64, world: u32) -> u64 {
    let mut z = seed ^ (u64::from(world)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn mean_std(values: impl Iterator<Item = f32>) -> (f32, f32) {
    let (mut n, mut s, mut s2) = (0f64, 0f64, 0f64);
    for v in values {
        n += 1.0;
        s += f64::from(v);
        s2 += f64::from(v) * f64::from(v);
    }
    if n == 0.0 {
        return (0.0, 1.0);
    }
    let m = s / n;
    let sd = (s2 / n - m * m).max(0.0).sqrt();
    (m as f32, if sd > 1e-6 { sd as f32 } else { 1.0 })
}

/// Builds the table of `config.model`:
///
/// | model | columns |
/// |---|---|
/// | cvae | x (dx, dy, yaw), cond |
/// | cvae-joint | x (dx, dy, yaw, standardised gain), cond |
/// | gain-mlp | standardised (r, θ, ψ) ++ cond, standardised gain |
/// | gain-cnn | map25 (0/1/2), [dx, dy, cos, sin], gain / scale |
/// | imitation | cond, (dx, dy, yaw) |
pub fn build(ds: &Dataset, config: &TrainConfig) -> Result<Table, TrainError> {
    let chosen_only = matches!(
        config.model,
        ModelType::Cvae | ModelType::CvaeJoint | ModelType::Imitation
    );
    let rows: Vec<usize> = (0..ds.len())
        .filter(|&r| !chosen_only || ds.kind[r] == SampleKind::Chosen as u8)
        .collect();
    // Split by world: the worlds sorted by a seeded hash, the first share held out.
    let mut worlds: Vec<u32> = rows.iter().map(|&r| ds.world_seed[r]).collect();
    worlds.sort_unstable();
    worlds.dedup();
    if worlds.len() < 2 {
        return Err(TrainError::Data(format!(
            "{} rows from {} world(s): a split by world needs at least 2",
            rows.len(),
            worlds.len()
        )));
    }
    worlds.sort_by_key(|&w| mix(config.seed, w));
    let n_val =
        ((worlds.len() as f64 * config.val_fraction).round() as usize).clamp(1, worlds.len() - 1);
    let mut val_worlds = worlds[..n_val].to_vec();
    val_worlds.sort_unstable();
    let is_val = |r: usize| val_worlds.binary_search(&ds.world_seed[r]).is_ok();
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for (i, &r) in rows.iter().enumerate() {
        if is_val(r) {
            val.push(i);
        } else {
            train.push(i);
        }
    }
    let train_rows = || train.iter().map(|&i| rows[i]);
    let mut norm = Norm {
        gain_std: 1.0,
        ..Norm::default()
    };
    let n = rows.len();
    let columns = match config.model {
        ModelType::Cvae | ModelType::CvaeJoint | ModelType::Imitation => {
            let joint = config.model == ModelType::CvaeJoint;
            if joint {
                (norm.gain_mean, norm.gain_std) = mean_std(train_rows().map(|r| ds.gain[r]));
            }
            let mut x = Column::new(if joint { 4 } else { 3 }, n);
            let mut cond = Column::new(COND_LEN, n);
            for &r in &rows {
                x.values.extend_from_slice(&ds.action_row(r));
                if joint {
                    x.values.push((ds.gain[r] - norm.gain_mean) / norm.gain_std);
                }
                cond.values.extend_from_slice(ds.cond_row(r));
            }
            if config.model == ModelType::Imitation {
                vec![cond, x]
            } else {
                vec![x, cond]
            }
        }
        ModelType::GainMlp => {
            let pose = |r: usize| {
                let [dx, dy, yaw] = ds.action_row(r);
                gain_mlp_pose(f64::from(dx), f64::from(dy), f64::from(yaw)).map(|v| v as f32)
            };
            for k in 0..3 {
                let (m, s) = mean_std(train_rows().map(|r| pose(r)[k]));
                norm.pose_mean.push(m);
                norm.pose_std.push(s);
            }
            (norm.gain_mean, norm.gain_std) = mean_std(train_rows().map(|r| ds.gain[r]));
            let mut x = Column::new(3 + COND_LEN, n);
            let mut y = Column::new(1, n);
            for &r in &rows {
                let p = pose(r);
                for ((v, m), sd) in p.iter().zip(&norm.pose_mean).zip(&norm.pose_std) {
                    x.values.push((v - m) / sd);
                }
                x.values.extend_from_slice(ds.cond_row(r));
                y.values.push((ds.gain[r] - norm.gain_mean) / norm.gain_std);
            }
            vec![x, y]
        }
        ModelType::GainCnn => {
            // Scale only (no shift), so the ReLU output stays a non-negative count.
            let (m, _) = mean_std(train_rows().map(|r| ds.gain[r]));
            norm.gain_std = m.max(1.0);
            let mut map = Column::new(MAP25_LEN, n);
            let mut pose = Column::new(4, n);
            let mut y = Column::new(1, n);
            for &r in &rows {
                map.values
                    .extend(ds.map25_row(r).iter().map(|&v| f32::from(v)));
                let [dx, dy, yaw] = ds.action_row(r);
                pose.values.extend(
                    cnn_pose(f64::from(dx), f64::from(dy), f64::from(yaw)).map(|v| v as f32),
                );
                y.values.push(ds.gain[r] / norm.gain_std);
            }
            vec![map, pose, y]
        }
    };
    if train.is_empty() || val.is_empty() {
        return Err(TrainError::Data(
            "the split left no training or no validation rows".into(),
        ));
    }
    Ok(Table {
        columns,
        train,
        val,
        norm,
        worlds: (worlds.len() - n_val, n_val),
    })
}

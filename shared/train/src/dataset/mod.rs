//! Training datasets (the paper's §III-C): Maze worlds explored by the Uniform planner, and for each
//! recorded local map the next-best views of repeated Uniform planning runs plus random "negative"
//! views, each with its true ray-cast gain and its time to reach.
//!
//! * [`generate`] makes a dataset (or one shard of it) from a [`DatasetConfig`], in parallel over worlds
//!   with rayon, deterministic per seed: world `i` is `generated("maze", base_seed + i)` and every RNG of
//!   that world is seeded from its world seed alone, so a row never depends on the thread count, the
//!   shard split or the other worlds.
//! * [`Dataset::write`] / [`Dataset::read`] store it as `.npz` (a zip of `.npy` arrays, little-endian, C
//!   order) that `numpy.load` reads as it is; [`merge`] joins shards (and equals a single run).
//!
//! The arrays, one row per sample (`M` rows):
//!
//! | name | dtype | shape | meaning |
//! |---|---|---|---|
//! | `cond` | f32 | (M, 200) | CVAE / G / imitation condition of L_t ([`vantage_core::encoding::cvae_condition`]) |
//! | `map25` | u8 | (M, 625) | CNN map input, 25×25 pooled L_t, codes 0 free / 1 occupied / 2 unknown, rows = x |
//! | `action` | f32 | (M, 3) | the view: dx, dy (voxels, robot-relative, map axes), yaw (rad, absolute, [0, 2π)) |
//! | `gain` | f32 | (M) | true ray-cast gain of the view (unknown cells seen, on the observed map) |
//! | `time_s` | f32 | (M) | time to reach the view from the robot pose (s, the motion model) |
//! | `kind` | u8 | (M) | 0 = chosen view (NBV of a Uniform run), 1 = random feasible negative |
//! | `map_id` | u32 | (M) | which local map (unique in the dataset: world index × maps_per_world + k) |
//! | `world_seed` | u32 | (M) | generator seed of the world (`maze:SEED`) |
//! | `robot_yaw` | f32 | (M) | the robot's yaw when the map was recorded (rad, [0, 2π)) |
//! | `header` | u8 | (bytes) | UTF-8 JSON [`DatasetHeader`] |

mod file;
mod generate;

pub use file::{concat, merge, Compression, DatasetError};
pub use generate::generate;

use serde::{Deserialize, Serialize};
use vantage_core::world::MazeParams;
use vantage_core::Preset;

/// The `format` of the header.
pub const DATASET_FORMAT: &str = "vantage-dataset";
/// The version of the layout described in the module doc.
pub const DATASET_FORMAT_VERSION: u32 = 1;
/// Values of one condition row.
pub const COND_LEN: usize = 200;
/// Values of one CNN map row.
pub const MAP25_LEN: usize = 625;
/// Values of one action row.
pub const ACTION_LEN: usize = 3;

/// What one dataset is made of; shards of one dataset share it exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// Worlds in the whole dataset (over all shards).
    pub worlds: u32,
    /// World `i` is `generated("maze", base_seed + i)`.
    pub base_seed: u32,
    /// Episode settings of the exploring robot.
    pub preset: Preset,
    /// N of the exploring Uniform planner (25 in the paper).
    pub explore_samples: usize,
    /// N of each labelling Uniform run (25 in the paper).
    pub label_samples: usize,
    /// Labelling runs per recorded map, N_X (20 in the paper); each stores its NBV.
    pub label_runs: usize,
    /// Orientation optimisation of the labelling runs: yaws tried per feasible position.
    pub yaws_per_position: usize,
    /// Random feasible views stored per recorded map (for the gain models).
    pub negatives_per_map: usize,
    /// Local maps recorded per world.
    pub maps_per_world: usize,
    /// The recorded maps are the local planning steps drawn (distinct, uniformly) from `0..explore_steps`;
    /// the episode stops after the last one (an episode that ends earlier records fewer).
    pub explore_steps: usize,
    /// A learned sampler that drives the exploring robot instead of the Uniform planner (N =
    /// `explore_samples`, ray-cast gain). The labels still come from the Uniform labeller: the
    /// DAgger idea — record the states the learned planner itself reaches. `None`: the paper's
    /// Uniform explorer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explorer: Option<ModelExplorer>,
}

/// The learned planner that explores the dataset's worlds (see [`DatasetConfig::explorer`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelExplorer {
    /// The CVAE decoder's ONNX file (its card next to it).
    pub model: String,
    /// SHA-256 of that file as its card records it; generation refuses a file whose card differs.
    pub model_sha256: String,
    /// Scale of the latent draws (1 = the prior `N(0, I)`; see `CvaeSampler::with_latent_scale`).
    pub latent_scale: f32,
}

impl Default for DatasetConfig {
    /// The paper's settings; 200 k chosen views from 10 k worlds at 1 map per world.
    fn default() -> Self {
        Self {
            worlds: 10_000,
            base_seed: 1_000_000,
            preset: Preset::Paper,
            explore_samples: 25,
            label_samples: 25,
            label_runs: 20,
            yaws_per_position: 4,
            negatives_per_map: 20,
            maps_per_world: 1,
            explore_steps: 100,
            explorer: None,
        }
    }
}

impl DatasetConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let bad = |field: &str, why: &str| {
            Err(DatasetError::Config(format!(
                "dataset config `{field}`: {why}"
            )))
        };
        if self.worlds == 0 {
            return bad("worlds", "must be ≥ 1");
        }
        if self.base_seed.checked_add(self.worlds - 1).is_none() {
            return bad("base_seed", "base_seed + worlds must fit in 32 bits");
        }
        if self.explore_samples == 0 || self.label_samples == 0 {
            return bad("explore_samples / label_samples", "must be ≥ 1");
        }
        if self.yaws_per_position == 0 {
            return bad("yaws_per_position", "must be ≥ 1");
        }
        if self.maps_per_world == 0 || self.maps_per_world > self.explore_steps {
            return bad("maps_per_world", "must be in 1..=explore_steps");
        }
        if (self.worlds as u64) * (self.maps_per_world as u64) > u32::MAX as u64 {
            return bad(
                "maps_per_world",
                "worlds × maps_per_world must fit in 32 bits",
            );
        }
        if self.label_runs + self.negatives_per_map == 0 {
            return bad("label_runs", "label_runs + negatives_per_map must be ≥ 1");
        }
        if let Some(e) = &self.explorer {
            if !(e.latent_scale.is_finite() && e.latent_scale >= 0.0) {
                return bad("explorer.latent_scale", "must be finite and ≥ 0");
            }
        }
        Ok(())
    }

    /// The generator seed of world `index`.
    pub fn world_seed(&self, index: u32) -> u32 {
        self.base_seed + index
    }
}

/// One part of a dataset: worlds `index, index + count, index + 2·count, …`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard (0-based).
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

impl Shard {
    /// The whole dataset in one part.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n` (0 ≤ i < n).
    pub fn parse(s: &str) -> Result<Self, DatasetError> {
        let err = || DatasetError::Config(format!("shard `{s}`: expected i/n with 0 ≤ i < n"));
        let (i, n) = s.split_once('/').ok_or_else(err)?;
        let index: u32 = i.trim().parse().map_err(|_| err())?;
        let count: u32 = n.trim().parse().map_err(|_| err())?;
        if count == 0 || index >= count {
            return Err(err());
        }
        Ok(Self { index, count })
    }

    /// The world indices of this shard among `worlds`.
    pub fn world_indices(&self, worlds: u32) -> impl Iterator<Item = u32> {
        (self.index..worlds).step_by(self.count.max(1) as usize)
    }
}

/// Row counts of a dataset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// All rows (M).
    pub rows: usize,
    /// Rows with kind 0 (chosen views).
    pub chosen: usize,
    /// Rows with kind 1 (random negatives).
    pub negatives: usize,
    /// Distinct local maps.
    pub maps: usize,
    /// Worlds that contributed (explored without error).
    pub worlds: usize,
}

/// A world that produced no rows, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedWorld {
    /// Its generator seed.
    pub world_seed: u32,
    /// What went wrong.
    pub reason: String,
}

/// The JSON header stored in the `header` array.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetHeader {
    /// Always [`DATASET_FORMAT`].
    pub format: String,
    /// Always [`DATASET_FORMAT_VERSION`].
    pub format_version: u32,
    /// [`vantage_core::encoding::ENCODING_VERSION`] of the build that wrote the rows.
    pub encoding_version: String,
    /// World generator (`maze`).
    pub world_kind: String,
    /// Its parameters.
    pub world_params: MazeParams,
    /// The settings.
    pub config: DatasetConfig,
    /// Number of shards the dataset was split into.
    pub shard_count: u32,
    /// The shards this file holds (sorted).
    pub shards: Vec<u32>,
    /// Row counts.
    pub counts: Counts,
    /// Worlds without rows.
    pub skipped: Vec<SkippedWorld>,
    /// The command that made it (set by the caller, joined by `; ` on merge).
    pub command: String,
    /// Tool and version.
    pub tool: String,
    /// Headers of further datasets whose rows follow this one's (joined by [`concat`] for training on
    /// several datasets, e.g. the Uniform-explored one and a model-explored one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub appended: Vec<DatasetHeader>,
}

/// Kind of a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum SampleKind {
    /// The next-best view of one Uniform planning run.
    Chosen = 0,
    /// A random feasible view.
    Negative = 1,
}

/// A dataset in memory, column by column (row `r` of `cond` is `cond[200 r .. 200 (r + 1)]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The header.
    pub header: DatasetHeader,
    /// (M, 200) conditions.
    pub cond: Vec<f32>,
    /// (M, 625) CNN maps.
    pub map25: Vec<u8>,
    /// (M, 3) views.
    pub action: Vec<f32>,
    /// (M) true gains (cells).
    pub gain: Vec<f32>,
    /// (M) times to reach (s).
    pub time_s: Vec<f32>,
    /// (M) [`SampleKind`] codes.
    pub kind: Vec<u8>,
    /// (M) map ids.
    pub map_id: Vec<u32>,
    /// (M) world seeds.
    pub world_seed: Vec<u32>,
    /// (M) robot yaw at recording (rad).
    pub robot_yaw: Vec<f32>,
}

impl Dataset {
    /// Rows.
    pub fn len(&self) -> usize {
        self.gain.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.gain.is_empty()
    }

    /// The condition of row `r`.
    pub fn cond_row(&self, r: usize) -> &[f32] {
        &self.cond[r * COND_LEN..(r + 1) * COND_LEN]
    }

    /// The CNN map of row `r`.
    pub fn map25_row(&self, r: usize) -> &[u8] {
        &self.map25[r * MAP25_LEN..(r + 1) * MAP25_LEN]
    }

    /// The view `(dx, dy, yaw)` of row `r`.
    pub fn action_row(&self, r: usize) -> [f32; 3] {
        let a = &self.action[r * ACTION_LEN..(r + 1) * ACTION_LEN];
        [a[0], a[1], a[2]]
    }

    /// The counts of the rows as they are.
    pub fn count_rows(&self) -> Counts {
        let chosen = self.kind.iter().filter(|&&k| k == 0).count();
        let mut maps: Vec<u32> = self.map_id.clone();
        maps.sort_unstable();
        maps.dedup();
        let mut worlds: Vec<u32> = self.world_seed.clone();
        worlds.sort_unstable();
        worlds.dedup();
        Counts {
            rows: self.len(),
            chosen,
            negatives: self.len() - chosen,
            maps: maps.len(),
            worlds: worlds.len(),
        }
    }
}

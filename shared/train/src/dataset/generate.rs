//! Dataset generation: each world is explored by the core episode runner with a Uniform planner wrapped
//! in a recorder; at the drawn steps the recorder labels the local map before planning the move.
//!
//! Labelling one map = `label_runs` independent Uniform planning runs (N = `label_samples`, with
//! orientation optimisation), each storing its chosen view, then `negatives_per_map` random feasible
//! views; all with the ray-cast gain and time-to-reach of the same [`PlanContext`] the planner saw.
//! The exploring planner draws from the episode RNG, the labels from their own RNG, so the exploration
//! itself is exactly a plain Uniform episode with the same seed. With [`DatasetConfig::explorer`] a
//! learned CVAE sampler drives instead (DAgger-style data: the states the learned planner reaches,
//! labelled by the same Uniform labeller).

use super::{
    Counts, Dataset, DatasetConfig, DatasetError, DatasetHeader, ModelExplorer, SampleKind, Shard,
    SkippedWorld, COND_LEN, DATASET_FORMAT, DATASET_FORMAT_VERSION, MAP25_LEN,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use vantage_core::encoding::{cvae_condition, pool_priority, ENCODING_VERSION};
use vantage_core::planner::{
    Candidate, LocalPlan, LocalPlanner, PlanContext, PlannerError, RaycastGain, SamplingPlanner,
};
use vantage_core::world::MazeParams;
use vantage_core::{run_episode, CoreError, EpisodeConfig};
use vantage_learn::card::ModelKind;
use vantage_learn::planners::CvaeSampler;
use vantage_learn::LearnedModel;

/// RNG streams of one world, all seeded from its world seed alone.
#[derive(Clone, Copy)]
enum Stream {
    Episode = 1,
    Labels = 2,
    Steps = 3,
}

fn rng_for(world_seed: u32, stream: Stream) -> ChaCha8Rng {
    // splitmix64 of (seed, stream): well-spread, platform independent.
    let mut z = (u64::from(world_seed) << 8 | stream as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

/// Rows of one world, row-major, in the dataset's column layout.
#[derive(Default)]
struct Rows {
    cond: Vec<f32>,
    map25: Vec<u8>,
    action: Vec<f32>,
    gain: Vec<f32>,
    time_s: Vec<f32>,
    kind: Vec<u8>,
    map_id: Vec<u32>,
    world_seed: Vec<u32>,
    robot_yaw: Vec<f32>,
}

struct MapRecord<'a> {
    cond: &'a [f32],
    map25: &'a [u8],
    map_id: u32,
    world_seed: u32,
    robot_yaw: f32,
}

impl Rows {
    fn push(&mut self, m: &MapRecord<'_>, c: &Candidate, gain: f64, time_s: f64, kind: SampleKind) {
        self.cond.extend_from_slice(m.cond);
        self.map25.extend_from_slice(m.map25);
        self.action.extend_from_slice(&[
            c.offset_vox.x as f32,
            c.offset_vox.y as f32,
            c.yaw_rad.rem_euclid(TAU) as f32,
        ]);
        self.gain.push(gain as f32);
        self.time_s.push(time_s as f32);
        self.kind.push(kind as u8);
        self.map_id.push(m.map_id);
        self.world_seed.push(m.world_seed);
        self.robot_yaw.push(m.robot_yaw);
    }

    fn append(&mut self, o: Rows) {
        self.cond.extend(o.cond);
        self.map25.extend(o.map25);
        self.action.extend(o.action);
        self.gain.extend(o.gain);
        self.time_s.extend(o.time_s);
        self.kind.extend(o.kind);
        self.map_id.extend(o.map_id);
        self.world_seed.extend(o.world_seed);
        self.robot_yaw.extend(o.robot_yaw);
    }
}

/// The exploring Uniform planner, labelling the local map at the drawn steps first.
struct Recorder<'c> {
    config: &'c DatasetConfig,
    explorer: SamplingPlanner,
    labeller: SamplingPlanner,
    raycast: RaycastGain,
    label_rng: ChaCha8Rng,
    record_at: Vec<usize>,
    recorded: usize,
    step: usize,
    world_index: u32,
    world_seed: u32,
    rows: Rows,
    problem: Option<String>,
}

const RECORDER: &str = "dataset-recorder";

impl Recorder<'_> {
    fn record(&mut self, ctx: &PlanContext<'_>) -> Result<(), String> {
        let cond = cvae_condition(ctx.local);
        let map25 = pool_priority(&ctx.local.grid, (ctx.local.size() / 25).max(1));
        if cond.len() != COND_LEN || map25.len() != MAP25_LEN {
            return Err(format!(
                "the local map of {} cells gives a {}-value condition and a {}-value CNN map; the dataset needs \
                 {COND_LEN} and {MAP25_LEN} (a 50 × 50 L_t)",
                ctx.local.size(),
                cond.len(),
                map25.len()
            ));
        }
        let rec = MapRecord {
            cond: &cond,
            map25: &map25,
            map_id: self.world_index * self.config.maps_per_world as u32 + self.recorded as u32,
            world_seed: self.world_seed,
            robot_yaw: ctx.pose.yaw_rad.rem_euclid(TAU) as f32,
        };
        for _ in 0..self.config.label_runs {
            let plan = self
                .labeller
                .plan(ctx, &mut self.label_rng)
                .map_err(|e| e.to_string())?;
            if let Some(plan) = plan {
                let c = plan.chosen.candidate;
                self.rows.push(
                    &rec,
                    &c,
                    plan.chosen.gain,
                    ctx.time_to(&c),
                    SampleKind::Chosen,
                );
            }
        }
        let h = ctx.half_extent_vox;
        for _ in 0..self.config.negatives_per_map {
            // Bounded tries per negative (the Uniform planner's cap).
            for _ in 0..10_000 {
                let dx = self.label_rng.gen_range(-h..=h) as f64;
                let dy = self.label_rng.gen_range(-h..=h) as f64;
                let yaw = self.label_rng.gen_range(0.0..TAU);
                let c = Candidate::new(dx, dy, yaw);
                if ctx.is_feasible(&c) {
                    let g = self.raycast.gain_of(ctx, &c) as f64;
                    self.rows
                        .push(&rec, &c, g, ctx.time_to(&c), SampleKind::Negative);
                    break;
                }
            }
        }
        Ok(())
    }
}

impl LocalPlanner for Recorder<'_> {
    fn name(&self) -> String {
        "uniform (dataset recorder)".into()
    }

    fn plan(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut dyn RngCore,
    ) -> Result<Option<LocalPlan>, PlannerError> {
        if self.record_at.get(self.recorded) == Some(&self.step) {
            if let Err(message) = self.record(ctx) {
                self.problem = Some(message.clone());
                return Err(PlannerError::Component {
                    component: RECORDER.into(),
                    message,
                });
            }
            self.recorded += 1;
        }
        self.step += 1;
        if self.recorded == self.record_at.len() {
            // Everything of this world is recorded: end the episode (the caller knows this error).
            return Err(PlannerError::Component {
                component: RECORDER.into(),
                message: "all maps of this world recorded".into(),
            });
        }
        self.explorer.plan(ctx, rng)
    }

    fn after_move(&mut self, ctx: &PlanContext<'_>, plan: &LocalPlan) {
        self.explorer.after_move(ctx, plan);
    }

    fn reset(&mut self) {
        self.explorer.reset();
    }
}

/// Loads the explorer's model once for all worlds and checks it against the config.
fn load_explorer(e: &ModelExplorer) -> Result<Arc<LearnedModel>, DatasetError> {
    let bad = |problem: String| {
        DatasetError::Config(format!(
            "dataset config `explorer.model` ({}): {problem}",
            e.model
        ))
    };
    let model = LearnedModel::load(Path::new(&e.model), ModelKind::CvaeDecoder)
        .map_err(|err| bad(err.to_string()))?;
    if model.card().model_sha256 != e.model_sha256 {
        return Err(bad(format!(
            "its card records SHA-256 {}, the dataset config {}",
            model.card().model_sha256,
            e.model_sha256
        )));
    }
    let model = Arc::new(model);
    // Fails here, once, if the graph cannot back a sampler.
    CvaeSampler::new("explorer", model.clone())
        .and_then(|s| s.with_latent_scale(e.latent_scale))
        .map_err(|err| bad(err.to_string()))?;
    Ok(model)
}

/// The planner that explores a world: Uniform (the paper), or the configured learned sampler.
fn explorer_planner(
    config: &DatasetConfig,
    model: Option<&Arc<LearnedModel>>,
) -> Result<SamplingPlanner, String> {
    match (model, &config.explorer) {
        (Some(m), Some(e)) => {
            let sampler = CvaeSampler::new("explorer", m.clone())
                .and_then(|s| s.with_latent_scale(e.latent_scale))
                .map_err(|err| err.to_string())?;
            Ok(SamplingPlanner::new(
                "cvae (dataset explorer)",
                Box::new(sampler),
                Box::new(RaycastGain::default()),
                config.explore_samples,
                1000,
            ))
        }
        _ => Ok(SamplingPlanner::uniform(config.explore_samples)),
    }
}

fn world_rows(
    config: &DatasetConfig,
    index: u32,
    explorer: Option<&Arc<LearnedModel>>,
) -> Result<Rows, String> {
    let world_seed = config.world_seed(index);
    let (world, start) = vantage_core::builtin::generated("maze", u64::from(world_seed))
        .map_err(|e| e.to_string())?;
    let mut steps_rng = rng_for(world_seed, Stream::Steps);
    let mut record_at =
        rand::seq::index::sample(&mut steps_rng, config.explore_steps, config.maps_per_world)
            .into_vec();
    record_at.sort_unstable();
    let mut recorder = Recorder {
        config,
        explorer: explorer_planner(config, explorer)?,
        labeller: SamplingPlanner::uniform(config.label_samples)
            .with_orientation_optimisation(config.yaws_per_position),
        raycast: RaycastGain::default(),
        label_rng: rng_for(world_seed, Stream::Labels),
        record_at,
        recorded: 0,
        step: 0,
        world_index: index,
        world_seed,
        rows: Rows::default(),
        problem: None,
    };
    let episode = EpisodeConfig::preset(config.preset, world.truth.resolution_m());
    let mut rng = rng_for(world_seed, Stream::Episode);
    match run_episode(
        &world,
        start,
        &mut recorder,
        &episode,
        &mut rng,
        &mut |_| {},
    ) {
        Ok(_) => {}
        Err(CoreError::Planner(PlannerError::Component { component, .. }))
            if component == RECORDER && recorder.problem.is_none() => {}
        Err(e) => return Err(e.to_string()),
    }
    Ok(recorder.rows)
}

/// Generates the worlds of `shard` (all of them for [`Shard::WHOLE`]) in parallel on rayon's pool.
/// `progress` is called with the number of this shard's worlds finished so far, after each world.
/// A world that fails (no start, a planner error) is listed in the header's `skipped`, not fatal.
/// The header's `command` is empty: the caller sets it.
pub fn generate(
    config: &DatasetConfig,
    shard: Shard,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Dataset, DatasetError> {
    config.validate()?;
    if shard.count == 0 || shard.index >= shard.count {
        return Err(DatasetError::Config(format!(
            "shard {}/{}: expected 0 ≤ i < n",
            shard.index, shard.count
        )));
    }
    let explorer = config.explorer.as_ref().map(load_explorer).transpose()?;
    let indices: Vec<u32> = shard.world_indices(config.worlds).collect();
    let done = AtomicUsize::new(0);
    let results: Vec<(u32, Result<Rows, String>)> = indices
        .par_iter()
        .map(|&i| {
            let r = world_rows(config, i, explorer.as_ref());
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            (i, r)
        })
        .collect();
    let mut rows = Rows::default();
    let mut skipped = Vec::new();
    for (i, r) in results {
        match r {
            Ok(r) => rows.append(r),
            Err(reason) => skipped.push(SkippedWorld {
                world_seed: config.world_seed(i),
                reason,
            }),
        }
    }
    let mut ds = Dataset {
        header: DatasetHeader {
            format: DATASET_FORMAT.into(),
            format_version: DATASET_FORMAT_VERSION,
            encoding_version: ENCODING_VERSION.into(),
            world_kind: "maze".into(),
            world_params: MazeParams::default(),
            config: config.clone(),
            shard_count: shard.count,
            shards: vec![shard.index],
            counts: Counts::default(),
            skipped,
            command: String::new(),
            tool: format!("vantage-learn {}", env!("CARGO_PKG_VERSION")),
            appended: Vec::new(),
        },
        cond: rows.cond,
        map25: rows.map25,
        action: rows.action,
        gain: rows.gain,
        time_s: rows.time_s,
        kind: rows.kind,
        map_id: rows.map_id,
        world_seed: rows.world_seed,
        robot_yaw: rows.robot_yaw,
    };
    ds.header.counts = ds.count_rows();
    Ok(ds)
}

//! The sampler: turns each local map with reachable unknown space into `samples` feasible candidate
//! views (`candidates`), drawn by the uniform sampler or the CVAE decoder (`kind`); feasibility is the
//! core's check on the full map (known free straight segment). No feasible sample within `max_tries`
//! hands the plan to the frontier planner (global `plan_request`, reason `GoalUnreachable`).
//!
//! Every plan draws from its own RNG seeded by `seed` and the plan seq, so a restarted sampler draws
//! what the old one would have.

use std::path::PathBuf;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::RobotProfile;
use vantage_core::planner::{draw_feasible, Candidate, Sampler, UniformSampler};
use vantage_core::GridPose;
use vantage_learn::planners::CvaeSampler;
use vantage_learn::{LearnedModel, ModelKind};
use vantage_msgs::{
    frames, topics, Header, LocalMap, PlanReason, PlanRequest, PlanScope, PoseArray, Stamp,
};

use vantage_runtime::convert::GridCache;
use vantage_runtime::settings::{robot_profile, section};
use vantage_runtime::situation::Situation;
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    kind: String,
    model_path: String,
    samples: usize,
    max_tries: usize,
    seed: u64,
    latent_scale: f32,
}

/// The sampler service.
pub struct SamplerService {
    sampler: Box<dyn Sampler>,
    samples: usize,
    max_tries: usize,
    seed: u64,
    profile: RobotProfile,
    batch: Vec<Candidate>,
    /// The newest map version, converted once.
    maps: GridCache,
}

/// The per-plan RNG of `seed`.
pub fn plan_rng(seed: u64, plan_seq: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ plan_seq.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

impl SamplerService {
    /// From settings; loads the CVAE model if `kind = "cvae"` (a missing model is an error naming it).
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "sampler")?;
        if !(1..=1000).contains(&r.samples) {
            return Err(RuntimeError::config(
                "sampler.samples",
                format!("{} not in 1..=1000", r.samples),
            ));
        }
        let (sampler, default_tries): (Box<dyn Sampler>, usize) = match r.kind.as_str() {
            "uniform" => (Box::new(UniformSampler), 10_000),
            "cvae" => {
                let path = PathBuf::from(&r.model_path);
                let model = LearnedModel::load(&path, ModelKind::CvaeDecoder)
                    .map_err(|e| RuntimeError::config("sampler.model_path", e.to_string()))?;
                let g = vantage_runtime::settings::planning_geometry(s)?;
                let now = vantage_learn::card::TrainingGeometry {
                    resolution_m: g.resolution_m,
                    local_map_cells: g.local_map_cells,
                    fov_deg: g.fov_deg,
                    range_m: g.range_m,
                };
                vantage_learn::planners::refuse_other_geometry(&model, &now)
                    .map_err(|e| RuntimeError::config("sampler.model_path", e))?;
                let s = CvaeSampler::new("cvae", Arc::new(model))
                    .map_err(|e| RuntimeError::config("sampler.model_path", e.to_string()))?
                    .with_latent_scale(r.latent_scale)
                    .map_err(|e| RuntimeError::config("sampler.latent_scale", e.to_string()))?;
                (Box::new(s), 1000)
            }
            other => {
                return Err(RuntimeError::config(
                    "sampler.kind",
                    format!("{other:?} is neither \"uniform\" nor \"cvae\""),
                ))
            }
        };
        Ok(Self {
            sampler,
            samples: r.samples,
            max_tries: if r.max_tries == 0 {
                default_tries
            } else {
                r.max_tries
            },
            seed: r.seed,
            profile: robot_profile(s)?,
            batch: Vec::new(),
            maps: GridCache::default(),
        })
    }

    /// Candidates (map frame) for one local map on the full map `map`; empty when none is feasible.
    pub fn sample(
        &mut self,
        map: &vantage_msgs::OccupancyGrid,
        local: &LocalMap,
    ) -> Result<Vec<nalgebra::Isometry2<f64>>, RuntimeError> {
        let full = self.maps.grid(map)?;
        let sit = Situation::new(full, local, &self.profile)?;
        let ctx = sit.ctx();
        let mut rng = plan_rng(self.seed, local.header.seq);
        let (feasible, _tries) = draw_feasible(
            self.sampler.as_mut(),
            &ctx,
            self.samples,
            self.max_tries,
            &mut rng,
            &mut self.batch,
        )
        .map_err(|e| RuntimeError::BadMessage(e.to_string()))?;
        Ok(feasible
            .iter()
            .map(|c| {
                let p = GridPose::new(sit.pose.position + c.offset_vox, c.yaw_rad);
                sit.full.map_pose_from_grid(&p)
            })
            .collect())
    }
}

impl Service for SamplerService {
    fn name(&self) -> &str {
        "sampler"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::LOCAL_MAP.name(),
                topics::MAP.name(),
                topics::MAP_DELTA.name(),
            ],
            publishes: vec![topics::CANDIDATES.name(), topics::PLAN_REQUEST.name()],
            waits_for: vec![format!(
                "local maps ({} sampler, N = {})",
                self.sampler.name(),
                self.samples
            )],
        }
    }

    async fn run(mut self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut locals = bus.subscriber(topics::LOCAL_MAP).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let cand_pub = bus.publisher(topics::CANDIDATES).await?;
        let req_pub = bus.publisher(topics::PLAN_REQUEST).await?;
        let mut map: Option<vantage_msgs::OccupancyGrid> = None;
        let mut pending: Option<LocalMap> = None;
        loop {
            tokio::select! {
                l = locals.recv() => match l {
                    Some(l) if l.has_reachable_unknown => pending = Some(l),
                    Some(_) => continue,
                    None => break,
                },
                m = maps.recv() => match m { Some(m) => map = Some(m), None => break },
                _ = ctx.shutdown.wait() => break,
            }
            let (Some(l), Some(m)) = (&pending, &map) else {
                continue;
            };
            if m.header.seq < l.source_map_seq {
                continue;
            }
            let Some(l) = pending.take() else { continue };
            let plan_seq = l.header.seq;
            let header = Header::new(
                &robot,
                plan_seq,
                Stamp::sim(l.header.stamp.time_s),
                frames::MAP,
            );
            match self.sample(m, &l) {
                Ok(poses) if poses.is_empty() => {
                    tracing::info!(
                        plan = plan_seq,
                        "no feasible sample: handing over to the frontier planner"
                    );
                    req_pub.publish_or_count(&PlanRequest {
                        header,
                        plan_seq,
                        reason: PlanReason::GoalUnreachable,
                        scope: PlanScope::Global,
                        goal: None,
                    });
                }
                Ok(poses) => {
                    cand_pub.publish_or_count(&PoseArray {
                        header,
                        plan_seq,
                        local_map_seq: l.header.seq,
                        poses,
                    });
                }
                Err(e) => tracing::warn!(plan = plan_seq, error = %e, "local map dropped"),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_core::{Cell, OccupancyGrid};

    fn service() -> SamplerService {
        let s =
            vantage_runtime::settings::from_toml("[sampler]\nsamples = 10\n").expect("settings");
        SamplerService::from_settings(&s).expect("sampler")
    }

    /// A 20 m map with a known free 6 m square around the robot at its centre.
    fn situation(plan: u64, free: bool) -> (vantage_msgs::OccupancyGrid, LocalMap, OccupancyGrid) {
        let mut g = OccupancyGrid::new(100, 100, 0.2, nalgebra::Point2::origin(), Cell::Unknown);
        if free {
            for x in 35..65 {
                for y in 35..65 {
                    g.set(x, y, Cell::Free);
                }
            }
        }
        let map = vantage_runtime::convert::grid_to_msg(&g, "tb3", 2, 1.0);
        let pose = GridPose::new(nalgebra::Point2::new(50.0, 50.0), 0.0);
        let crop = vantage_core::encoding::LocalMap::crop(&g, &pose, 50);
        let h = Header::new("tb3", plan, Stamp::sim(1.0), frames::MAP);
        let local =
            vantage_runtime::convert::local_to_msg(&crop, h, 2, g.map_pose_from_grid(&pose), true);
        (map, local, g)
    }

    #[test]
    fn every_candidate_is_feasible_and_a_plan_draws_the_same_ones_again() {
        let (map, local, g) = situation(5, true);
        let mut s = service();
        let poses = s.sample(&map, &local).expect("sampled");
        assert_eq!(poses.len(), 10);
        for p in &poses {
            let c = g.grid_pose_from_map(p);
            assert_eq!(
                g.get(c.position.x.round() as usize, c.position.y.round() as usize),
                Cell::Free,
                "{c:?}"
            );
        }
        // A restarted sampler draws what the old one did for the same plan; another plan differs.
        assert_eq!(service().sample(&map, &local).expect("sampled"), poses);
        let (_, other, _) = situation(6, true);
        assert_ne!(s.sample(&map, &other).expect("sampled"), poses);
    }

    #[test]
    fn nothing_known_free_means_no_candidate() {
        let (map, local, _) = situation(1, false);
        let mut s = service();
        s.max_tries = 200;
        assert!(s.sample(&map, &local).expect("sampled").is_empty());
    }
}

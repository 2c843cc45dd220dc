//! The gain evaluator: scores the candidates of each plan — ray casting on the full map, or a learned
//! gain model (MLP on the pooled L_t, or the CNN) — with utility = gain / time to reach, and publishes
//! the best as the `next_best_view`.
//!
//! The evaluator can be swapped at run time: a `gain_swap_request` is answered on `gain_swap_ack`,
//! `Accepted { effective_from_plan_seq }` (every plan after the last one scored) or `Refused { reason }`
//! when the model cannot be loaded; the previous evaluator then stays. A repeated request id gets
//! the same answer again without loading anything.
//!
//! Swap requests come from the network, so a model they name is loaded only from inside
//! `gain.models_dir` (after resolving links and `..`), and on a blocking thread: plans go on being
//! scored by the active evaluator while a model loads.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::RobotProfile;
use vantage_core::planner::{
    best_candidate, score_candidates, time_normalised_utility, Candidate,
    GainEvaluator as CoreGain, RaycastGain,
};
use vantage_learn::card::TrainingGeometry;
use vantage_learn::planners::{refuse_other_geometry, ModelGain};
use vantage_learn::{LearnedModel, ModelKind};
use vantage_msgs::{
    frames, topics, GainEvaluator, GainSwapAck, GainSwapRequest, Header, LocalMap, NextBestView,
    PoseArray, Stamp, SwapOutcome,
};

use vantage_runtime::convert::GridCache;
use vantage_runtime::settings::{
    parse_evaluator, planning_geometry, robot_profile, section, PlanningGeometry,
};
use vantage_runtime::situation::Situation;
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    evaluator: String,
    model_path: String,
    models_dir: String,
}

/// The model file `e` names, if any.
fn model_path_of(e: &GainEvaluator) -> Option<&str> {
    match e {
        GainEvaluator::RayCast => None,
        GainEvaluator::LearnedMlp { model_path } | GainEvaluator::LearnedCnn { model_path } => {
            Some(model_path)
        }
    }
}

/// The evaluator `e` with its model file resolved (links and `..`) and checked to lie, with its
/// card, inside `models_dir` — so that a swap request cannot make the service open any other file
/// of the host. Every refusal reads the same whether the file is missing or elsewhere (a request
/// cannot probe which paths exist).
pub fn permitted_model(models_dir: &Path, e: &GainEvaluator) -> Result<GainEvaluator, String> {
    let Some(path) = model_path_of(e) else {
        return Ok(e.clone());
    };
    let refused = || {
        format!(
            "model file {path} is not a model inside the models folder {} (gain.models_dir): refused",
            models_dir.display()
        )
    };
    let dir = std::fs::canonicalize(models_dir).map_err(|_| refused())?;
    let inside = |p: &Path| -> Result<PathBuf, String> {
        let c = std::fs::canonicalize(p).map_err(|_| refused())?;
        let regular = std::fs::metadata(&c).is_ok_and(|m| m.is_file());
        if c.starts_with(&dir) && regular {
            Ok(c)
        } else {
            Err(refused())
        }
    };
    let file = inside(Path::new(path))?;
    inside(&vantage_learn::card::card_path_for(&file))?;
    let resolved = file.display().to_string();
    Ok(match e {
        GainEvaluator::LearnedCnn { .. } => GainEvaluator::LearnedCnn {
            model_path: resolved,
        },
        _ => GainEvaluator::LearnedMlp {
            model_path: resolved,
        },
    })
}

/// What to do with a swap request before anything is loaded.
pub enum SwapStep {
    /// Answer at once (a repeated request id, or a refusal).
    Answer(GainSwapAck),
    /// Load this evaluator (its model path resolved inside the models folder) off the event loop,
    /// then [`GainService::finish_swap`].
    Load(GainEvaluator),
}

/// Loads the evaluator a wire description names for a deployment that plans in `geometry`; the
/// error says why it cannot be used (a learned model trained for another situation is refused
/// here, at load or swap time, not at every plan).
pub fn load_evaluator(
    e: &GainEvaluator,
    geometry: &PlanningGeometry,
) -> Result<Box<dyn CoreGain>, String> {
    let learned = |path: &str, kind: ModelKind, name: &str| -> Result<Box<dyn CoreGain>, String> {
        if !Path::new(path).is_file() {
            return Err(format!("model file {path} not found"));
        }
        let m = LearnedModel::load(Path::new(path), kind).map_err(|e| e.to_string())?;
        refuse_other_geometry(&m, &training_geometry(geometry))?;
        Ok(Box::new(
            ModelGain::new(name, Arc::new(m)).map_err(|e| e.to_string())?,
        ))
    };
    match e {
        GainEvaluator::RayCast => Ok(Box::new(RaycastGain::default())),
        GainEvaluator::LearnedMlp { model_path } => {
            learned(model_path, ModelKind::GainMlp, "gain-mlp")
        }
        GainEvaluator::LearnedCnn { model_path } => {
            learned(model_path, ModelKind::GainCnn, "gain-cnn")
        }
    }
}

/// The gain service.
pub struct GainService {
    active: Box<dyn CoreGain>,
    active_desc: GainEvaluator,
    profile: RobotProfile,
    last_plan: u64,
    last_swap: Option<(u64, GainSwapAck)>,
    /// The newest map version, converted once.
    maps: GridCache,
    /// Swap requests load models only from inside this folder.
    models_dir: PathBuf,
    /// What this deployment plans in: a model trained for anything else is refused.
    geometry: PlanningGeometry,
}

/// The card's form of a deployment's [`PlanningGeometry`].
fn training_geometry(g: &PlanningGeometry) -> TrainingGeometry {
    TrainingGeometry {
        resolution_m: g.resolution_m,
        local_map_cells: g.local_map_cells,
        fov_deg: g.fov_deg,
        range_m: g.range_m,
    }
}

impl GainService {
    /// From settings; the configured evaluator must load.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "gain")?;
        let desc = parse_evaluator(&r.evaluator, &r.model_path)
            .map_err(|e| RuntimeError::config("gain.evaluator", e))?;
        let geometry = planning_geometry(s)?;
        let active = load_evaluator(&desc, &geometry)
            .map_err(|e| RuntimeError::config("gain.model_path", e))?;
        Ok(Self {
            active,
            active_desc: desc,
            geometry,
            profile: robot_profile(s)?,
            last_plan: 0,
            last_swap: None,
            maps: GridCache::default(),
            models_dir: PathBuf::from(r.models_dir),
        })
    }

    /// The evaluator in use.
    pub fn active(&self) -> &GainEvaluator {
        &self.active_desc
    }

    /// Answers a swap request, loading the model on this thread (the service itself uses
    /// [`GainService::begin_swap`] and loads on a blocking thread).
    pub fn swap(&mut self, req: &GainSwapRequest, robot: &str) -> GainSwapAck {
        match self.begin_swap(req, robot) {
            SwapStep::Answer(ack) => ack,
            SwapStep::Load(desc) => {
                let loaded = load_evaluator(&desc, &self.geometry);
                self.finish_swap(req, loaded, robot)
            }
        }
    }

    /// The first half of a swap: a repeated request gets its answer again, a model outside the
    /// models folder is refused; anything else is to be loaded.
    pub fn begin_swap(&mut self, req: &GainSwapRequest, robot: &str) -> SwapStep {
        if let Some((id, ack)) = &self.last_swap {
            if *id == req.request_id {
                return SwapStep::Answer(ack.clone());
            }
        }
        match permitted_model(&self.models_dir, &req.evaluator) {
            Ok(resolved) => SwapStep::Load(resolved),
            Err(reason) => SwapStep::Answer(self.finish_swap(req, Err(reason), robot)),
        }
    }

    /// The second half: installs the loaded evaluator (or keeps the active one on `Err`) and
    /// makes the answer.
    pub fn finish_swap(
        &mut self,
        req: &GainSwapRequest,
        loaded: Result<Box<dyn CoreGain>, String>,
        robot: &str,
    ) -> GainSwapAck {
        let outcome = match loaded {
            Ok(e) => {
                self.active = e;
                self.active_desc = req.evaluator.clone();
                tracing::info!(evaluator = ?req.evaluator, from_plan = self.last_plan + 1, "gain evaluator swapped");
                SwapOutcome::Accepted {
                    effective_from_plan_seq: self.last_plan + 1,
                }
            }
            Err(reason) => {
                tracing::warn!(evaluator = ?req.evaluator, %reason, "gain swap refused");
                SwapOutcome::Refused { reason }
            }
        };
        let ack = GainSwapAck {
            header: Header::new(
                robot,
                req.request_id,
                Stamp::sim(req.header.stamp.time_s),
                frames::MAP,
            ),
            request_id: req.request_id,
            outcome,
            active: self.active_desc.clone(),
        };
        self.last_swap = Some((req.request_id, ack.clone()));
        ack
    }

    /// Scores `cands` on the situation of `local` / `map`; the best view.
    pub fn choose(
        &mut self,
        map: &vantage_msgs::OccupancyGrid,
        local: &LocalMap,
        cands: &PoseArray,
        robot: &str,
    ) -> Result<Option<NextBestView>, RuntimeError> {
        let full = self.maps.grid(map)?;
        let sit = Situation::new(full, local, &self.profile)?;
        let ctx = sit.ctx();
        let candidates: Vec<Candidate> = cands
            .poses
            .iter()
            .map(|p| {
                let g = sit.full.grid_pose_from_map(p);
                Candidate::new(
                    g.position.x - sit.pose.position.x,
                    g.position.y - sit.pose.position.y,
                    g.yaw_rad,
                )
            })
            .collect();
        if candidates.is_empty() {
            return Ok(None);
        }
        let mut gains = Vec::new();
        self.active
            .evaluate(&ctx, &candidates, &mut gains)
            .map_err(|e| RuntimeError::BadMessage(e.to_string()))?;
        let scored = score_candidates(&ctx, &candidates, &gains, true);
        let Some(best) = best_candidate(&scored) else {
            return Ok(None);
        };
        self.last_plan = self.last_plan.max(cands.plan_seq);
        let g = scored[best].gain;
        let t = ctx.time_to(&scored[best].candidate);
        let area = sit.full.resolution_m().powi(2);
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        Ok(Some(NextBestView {
            header: Header::new(
                robot,
                cands.plan_seq,
                Stamp::sim(cands.header.stamp.time_s),
                frames::MAP,
            ),
            plan_seq: cands.plan_seq,
            map_from_goal: cands.poses[best],
            gain_m2: finite(g * area),
            time_to_reach_s: finite(t),
            utility_m2_per_s: finite(time_normalised_utility(g * area, t)),
            evaluator: self.active_desc.clone(),
        }))
    }
}

impl Service for GainService {
    fn name(&self) -> &str {
        "gain"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::CANDIDATES.name(),
                topics::LOCAL_MAP.name(),
                topics::MAP.name(),
                topics::MAP_DELTA.name(),
                topics::GAIN_SWAP_REQUEST.name(),
            ],
            publishes: vec![topics::NEXT_BEST_VIEW.name(), topics::GAIN_SWAP_ACK.name()],
            waits_for: vec![format!("candidates (evaluator {:?})", self.active_desc)],
        }
    }

    async fn run(mut self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut cands = bus.subscriber(topics::CANDIDATES).await?;
        let mut locals = bus.subscriber(topics::LOCAL_MAP).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let mut swaps = bus.subscriber(topics::GAIN_SWAP_REQUEST).await?;
        let nbv_pub = bus.publisher(topics::NEXT_BEST_VIEW).await?;
        let ack_pub = bus.publisher(topics::GAIN_SWAP_ACK).await?;
        let mut recent: VecDeque<LocalMap> = VecDeque::new();
        let mut map: Option<vantage_msgs::OccupancyGrid> = None;
        let mut pending: Option<PoseArray> = None;
        // The swap whose model is loading on a blocking thread, and the requests behind it.
        type Loading = (
            GainSwapRequest,
            tokio::task::JoinHandle<Result<Box<dyn CoreGain>, String>>,
        );
        let mut loading: Option<Loading> = None;
        let mut queued: VecDeque<GainSwapRequest> = VecDeque::new();
        loop {
            if loading.is_none() {
                while let Some(r) = queued.pop_front() {
                    match self.begin_swap(&r, &robot) {
                        SwapStep::Answer(ack) => {
                            ack_pub.publish_or_count(&ack);
                        }
                        SwapStep::Load(desc) => {
                            let geometry = self.geometry;
                            let job = tokio::task::spawn_blocking(move || {
                                load_evaluator(&desc, &geometry)
                            });
                            loading = Some((r, job));
                            break;
                        }
                    }
                }
            }
            tokio::select! {
                done = async {
                    match loading.as_mut() {
                        Some((_, job)) => job.await,
                        None => std::future::pending().await,
                    }
                } => {
                    if let Some((r, _)) = loading.take() {
                        let loaded = done.unwrap_or_else(|e| Err(format!("the model load did not finish: {e}")));
                        let ack = self.finish_swap(&r, loaded, &robot);
                        ack_pub.publish_or_count(&ack);
                    }
                }
                c = cands.recv() => match c { Some(c) => pending = Some(c), None => break },
                l = locals.recv() => match l {
                    Some(l) => {
                        recent.push_back(l);
                        if recent.len() > 8 {
                            recent.pop_front();
                        }
                    }
                    None => break,
                },
                m = maps.recv() => match m { Some(m) => map = Some(m), None => break },
                r = swaps.recv() => match r {
                    // `vantage-ctl` repeats a request until it is answered: one copy is enough.
                    Some(r) if loading.as_ref().is_some_and(|(l, _)| l.request_id == r.request_id)
                        || queued.iter().any(|q| q.request_id == r.request_id) => {}
                    Some(r) if queued.len() < 16 => queued.push_back(r),
                    Some(r) => tracing::warn!(request = r.request_id, "16 gain swaps already wait: request dropped"),
                    None => break,
                },
                _ = ctx.shutdown.wait() => break,
            }
            let Some(c) = &pending else { continue };
            let Some(l) = recent.iter().rev().find(|l| l.header.seq == c.plan_seq) else {
                continue;
            };
            let Some(m) = &map else { continue };
            if m.header.seq < l.source_map_seq {
                continue;
            }
            let Some(c) = pending.take() else { continue };
            let l = l.clone();
            match self.choose(m, &l, &c, &robot) {
                Ok(Some(nbv)) => {
                    nbv_pub.publish_or_count(&nbv);
                }
                Ok(None) => tracing::warn!(plan = c.plan_seq, "no candidates to score"),
                Err(e) => tracing::warn!(plan = c.plan_seq, error = %e, "candidates dropped"),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn service() -> GainService {
        let s = vantage_runtime::settings::from_toml(&format!(
            "[gain]\nmodels_dir = \"{}/../../models\"\n",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("settings");
        GainService::from_settings(&s).expect("gain")
    }

    fn request(id: u64, evaluator: GainEvaluator) -> GainSwapRequest {
        GainSwapRequest {
            header: Header::new("tb3", id, Stamp::wall(0.0), frames::MAP),
            request_id: id,
            evaluator,
        }
    }

    const MODEL: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/published/gain_estimator.onnx"
    );

    #[test]
    fn a_swap_to_a_loadable_model_is_accepted_from_the_next_plan() {
        let mut g = service();
        assert_eq!(g.active(), &GainEvaluator::RayCast);
        g.last_plan = 41;
        let mlp = GainEvaluator::LearnedMlp {
            model_path: MODEL.into(),
        };
        let ack = g.swap(&request(1, mlp.clone()), "tb3");
        assert_eq!(
            ack.outcome,
            SwapOutcome::Accepted {
                effective_from_plan_seq: 42
            }
        );
        assert_eq!((&ack.active, g.active()), (&mlp, &mlp));
    }

    #[test]
    fn a_model_trained_for_another_situation_is_refused_at_start_and_at_swap() {
        // The published G was trained at 0.2 m with a 90° / 5 m camera; a Burger has a 360° lidar.
        let burger = vantage_runtime::settings::from_toml(&format!(
            "[robot]\nprofile = \"turtlebot3-burger\"\n[gain]\nmodels_dir = \"{}/../../models\"\n",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("settings");
        let mut g = GainService::from_settings(&burger).expect("ray casting fits any robot");
        let ack = g.swap(
            &request(
                3,
                GainEvaluator::LearnedMlp {
                    model_path: MODEL.into(),
                },
            ),
            "tb3",
        );
        match &ack.outcome {
            SwapOutcome::Refused { reason } => {
                assert!(
                    reason.contains("90° sensor of 5 m, not 360° of 3.5 m"),
                    "{reason}"
                )
            }
            other => panic!("accepted a model for another robot: {other:?}"),
        }
        assert_eq!(g.active(), &GainEvaluator::RayCast);
        let configured = vantage_runtime::settings::from_toml(&format!(
            "[robot]\nprofile = \"turtlebot3-burger\"\n[gain]\nevaluator = \"gain_mlp:{MODEL}\"\nmodels_dir = \"{}/../../models\"\n",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("settings");
        let err = GainService::from_settings(&configured)
            .err()
            .expect("refused");
        assert!(err.to_string().contains("gain.model_path"), "{err}");
        assert!(err.to_string().contains("trained for"), "{err}");
    }

    #[test]
    fn a_swap_to_a_missing_model_is_refused_and_the_evaluator_stays() {
        let mut g = service();
        let ack = g.swap(
            &request(
                2,
                GainEvaluator::LearnedCnn {
                    model_path: "/nonexistent/cnn.onnx".into(),
                },
            ),
            "tb3",
        );
        match &ack.outcome {
            SwapOutcome::Refused { reason } => {
                assert!(reason.contains("/nonexistent/cnn.onnx"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(g.active(), &GainEvaluator::RayCast);
        assert_eq!(ack.active, GainEvaluator::RayCast);
        // A model of the wrong kind is refused too (an MLP file named as the CNN).
        let ack = g.swap(
            &request(
                3,
                GainEvaluator::LearnedCnn {
                    model_path: MODEL.into(),
                },
            ),
            "tb3",
        );
        assert!(
            matches!(ack.outcome, SwapOutcome::Refused { .. }),
            "{ack:?}"
        );
        assert_eq!(g.active(), &GainEvaluator::RayCast);
    }

    #[test]
    fn a_swap_may_load_only_from_inside_the_models_folder() {
        let mut g = service();
        let dir = std::env::temp_dir().join(format!("vantage-gain-models-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("models")).expect("dir");
        // A real model outside the folder, reached directly, through `..` and through a link.
        let outside = dir.join("gain_estimator.onnx");
        std::fs::copy(MODEL, &outside).expect("copy");
        std::os::unix::fs::symlink(&outside, dir.join("models/link.onnx")).expect("link");
        g.models_dir = dir.join("models");
        for (id, path) in [
            (10, outside.display().to_string()),
            (
                11,
                format!("{}/models/../gain_estimator.onnx", dir.display()),
            ),
            (12, format!("{}/models/link.onnx", dir.display())),
            (13, "/etc/passwd".to_string()),
        ] {
            let ack = g.swap(
                &request(
                    id,
                    GainEvaluator::LearnedMlp {
                        model_path: path.clone(),
                    },
                ),
                "tb3",
            );
            match &ack.outcome {
                SwapOutcome::Refused { reason } => assert!(
                    reason.contains("not a model inside the models folder")
                        && reason.contains(&path),
                    "{path}: {reason}"
                ),
                other => panic!("{path}: {other:?}"),
            }
            assert_eq!(g.active(), &GainEvaluator::RayCast);
        }
        // The same model inside the folder is accepted.
        std::fs::copy(MODEL, dir.join("models/gain_estimator.onnx")).expect("copy");
        std::fs::copy(
            MODEL.replace(".onnx", ".card.json"),
            dir.join("models/gain_estimator.card.json"),
        )
        .expect("copy the card");
        let inside = GainEvaluator::LearnedMlp {
            model_path: format!("{}/models/gain_estimator.onnx", dir.display()),
        };
        let ack = g.swap(&request(14, inside.clone()), "tb3");
        assert!(
            matches!(ack.outcome, SwapOutcome::Accepted { .. }),
            "{ack:?}"
        );
        assert_eq!(g.active(), &inside);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A 20 m map, known free from 2 m to 18 m, unknown around; the robot at its centre.
    fn situation(plan: u64) -> (vantage_msgs::OccupancyGrid, LocalMap) {
        use vantage_core::{Cell, GridPose, OccupancyGrid};
        let mut g = OccupancyGrid::new(100, 100, 0.2, nalgebra::Point2::origin(), Cell::Unknown);
        for x in 10..90 {
            for y in 10..90 {
                g.set(x, y, Cell::Free);
            }
        }
        let map = vantage_runtime::convert::grid_to_msg(&g, "tb3", 3, 1.0);
        let pose = GridPose::new(nalgebra::Point2::new(50.0, 50.0), 0.0);
        let crop = vantage_core::encoding::LocalMap::crop(&g, &pose, 50);
        let h = Header::new("tb3", plan, Stamp::sim(1.0), frames::MAP);
        let local =
            vantage_runtime::convert::local_to_msg(&crop, h, 3, g.map_pose_from_grid(&pose), true);
        (map, local)
    }

    #[test]
    fn the_view_onto_unknown_space_wins_and_no_candidate_is_no_view() {
        let mut g = service();
        let (map, local) = situation(7);
        let pose =
            |x: f64, y: f64, yaw: f64| nalgebra::Isometry2::new(nalgebra::Vector2::new(x, y), yaw);
        // The robot is at (10.1, 10.1) m. A view that looks across known free space (5 m camera,
        // 8 m of free space ahead) gains nothing, however close; one near the edge looking out does.
        let cands = PoseArray {
            header: Header::new("tb3", 7, Stamp::sim(1.0), frames::MAP),
            plan_seq: 7,
            local_map_seq: 7,
            poses: vec![pose(10.3, 10.1, 0.0), pose(14.9, 10.1, 0.0)],
        };
        let nbv = g
            .choose(&map, &local, &cands, "tb3")
            .expect("scored")
            .expect("a view");
        assert_eq!(nbv.plan_seq, 7);
        assert_eq!(nbv.map_from_goal, cands.poses[1], "{nbv:?}");
        assert!(nbv.gain_m2 > 1.0 && nbv.time_to_reach_s > 0.0, "{nbv:?}");
        assert!((nbv.utility_m2_per_s - nbv.gain_m2 / nbv.time_to_reach_s).abs() < 1e-9);
        // No candidates: no view.
        let none = PoseArray {
            poses: vec![],
            ..cands
        };
        assert!(g
            .choose(&map, &local, &none, "tb3")
            .expect("scored")
            .is_none());
    }

    #[test]
    fn a_repeated_request_id_gets_the_same_answer_without_loading_again() {
        let mut g = service();
        let first = g.swap(&request(5, GainEvaluator::RayCast), "tb3");
        // Same id, another evaluator: the first answer again, nothing changes.
        let again = g.swap(
            &request(
                5,
                GainEvaluator::LearnedMlp {
                    model_path: MODEL.into(),
                },
            ),
            "tb3",
        );
        assert_eq!(first, again);
        assert_eq!(g.active(), &GainEvaluator::RayCast);
    }
}

//! The sampling-based local planner (docs/original-code.md §5, §8.2) and its classical parts: the uniform
//! sampler and the ray-cast gain.

use super::{
    Candidate, GainEvaluator, LocalPlan, LocalPlanner, PlanContext, PlannerError, Sampler,
    ScoredCandidate,
};
use crate::sensor::GainScratch;
use rand::{Rng, RngCore};
use std::f64::consts::TAU;

/// Uniform samples: integer offsets in `[−h, h]²` (h = half the local map, 25 voxels in the paper; the
/// authors' 51 × 51 square) and a uniform yaw in `[0, 2π)`.
#[derive(Clone, Debug, Default)]
pub struct UniformSampler;

impl Sampler for UniformSampler {
    fn name(&self) -> &str {
        "uniform"
    }

    fn propose(
        &mut self,
        ctx: &PlanContext<'_>,
        count: usize,
        rng: &mut dyn RngCore,
        out: &mut Vec<Candidate>,
    ) -> Result<(), PlannerError> {
        let h = ctx.half_extent_vox;
        for _ in 0..count {
            let dx = rng.gen_range(-h..=h) as f64;
            let dy = rng.gen_range(-h..=h) as f64;
            let yaw = rng.gen_range(0.0..TAU);
            out.push(Candidate::new(dx, dy, yaw));
        }
        Ok(())
    }
}

/// The ray-cast gain: distinct unknown cells the camera would see from the candidate, unknown space
/// transparent (the paper's g(P)).
#[derive(Clone, Debug, Default)]
pub struct RaycastGain {
    scratch: GainScratch,
}

impl RaycastGain {
    /// The ray-cast gain of one candidate (cells).
    pub fn gain_of(&mut self, ctx: &PlanContext<'_>, c: &Candidate) -> usize {
        ctx.sensor
            .visible_unknown(ctx.observed, &c.pose_from(&ctx.pose), &mut self.scratch)
    }
}

impl GainEvaluator for RaycastGain {
    fn name(&self) -> &str {
        "raycast"
    }

    fn evaluate(
        &mut self,
        ctx: &PlanContext<'_>,
        candidates: &[Candidate],
        gains: &mut Vec<f64>,
    ) -> Result<(), PlannerError> {
        gains.clear();
        gains.extend(candidates.iter().map(|c| self.gain_of(ctx, c) as f64));
        Ok(())
    }
}

/// Draw `N` feasible samples, score them, pick the best utility.
pub struct SamplingPlanner {
    /// Where candidates come from.
    pub sampler: Box<dyn Sampler>,
    /// How candidates are scored.
    pub gain: Box<dyn GainEvaluator>,
    /// Number of feasible samples per step (N).
    pub n_samples: usize,
    /// Cap on drawn samples per step; the step uses what it has when reached (10 000 for uniform, 1000
    /// for learned samplers, as in the original).
    pub max_tries: usize,
    /// Orientation optimisation: yaws tried per feasible position (stratified over [0, 2π)); 1 keeps the
    /// sampler's yaw (the original's evaluation setting).
    pub yaws_per_position: usize,
    /// Utility = gain / time to reach (the paper) instead of the gain alone.
    pub normalize_by_time: bool,
    /// Name in tables.
    pub method: String,
    batch: Vec<Candidate>,
    gains: Vec<f64>,
}

impl SamplingPlanner {
    /// A planner with the paper's selection rule (utility = gain / time, no orientation optimisation).
    pub fn new(
        method: impl Into<String>,
        sampler: Box<dyn Sampler>,
        gain: Box<dyn GainEvaluator>,
        n_samples: usize,
        max_tries: usize,
    ) -> Self {
        Self {
            sampler,
            gain,
            n_samples,
            max_tries,
            yaws_per_position: 1,
            normalize_by_time: true,
            method: method.into(),
            batch: Vec::new(),
            gains: Vec::new(),
        }
    }

    /// The paper's Uniform planner with `n` samples.
    pub fn uniform(n: usize) -> Self {
        Self::new(
            "uniform",
            Box::new(UniformSampler),
            Box::new(RaycastGain::default()),
            n,
            10_000,
        )
    }

    /// Enables orientation optimisation with `k` yaws per position.
    pub fn with_orientation_optimisation(mut self, k: usize) -> Self {
        self.yaws_per_position = k.max(1);
        self
    }

    fn expand_orientations(
        &self,
        feasible: Vec<Candidate>,
        rng: &mut dyn RngCore,
    ) -> Vec<Candidate> {
        let k = self.yaws_per_position;
        if k <= 1 {
            return feasible;
        }
        feasible
            .iter()
            .flat_map(|c| {
                (0..k)
                    .map(|i| Candidate {
                        yaw_rad: (i as f64 + rng.gen_range(0.0..1.0)) * TAU / k as f64,
                        ..*c
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}

/// Draws from `sampler` until `n` candidates are feasible on `ctx` or `max_tries` draws are made (the
/// paper's bounded sampling; a sampler that proposes nothing ends it early). Returns the feasible
/// candidates in the order drawn — for a 360° sensor with the yaw that costs no turn
/// ([`PlanContext::settle_yaw`]) — and the number of draws. `batch` is scratch space kept between
/// steps.
pub fn draw_feasible(
    sampler: &mut dyn Sampler,
    ctx: &PlanContext<'_>,
    n: usize,
    max_tries: usize,
    rng: &mut dyn RngCore,
    batch: &mut Vec<Candidate>,
) -> Result<(Vec<Candidate>, usize), PlannerError> {
    let mut feasible = Vec::with_capacity(n);
    let mut tries = 0;
    while feasible.len() < n && tries < max_tries {
        batch.clear();
        let want = (n - feasible.len()).min(max_tries - tries);
        sampler.propose(ctx, want, rng, batch)?;
        if batch.is_empty() {
            break;
        }
        for c in batch.iter() {
            tries += 1;
            if ctx.is_feasible(c) {
                feasible.push(ctx.settle_yaw(*c));
            }
        }
    }
    Ok((feasible, tries))
}

/// Scores `candidates` with their `gains` (one per candidate, same order; a sampler-predicted gain
/// takes precedence): utility = gain / time to reach when `normalize_by_time`, else the gain.
pub fn score_candidates(
    ctx: &PlanContext<'_>,
    candidates: &[Candidate],
    gains: &[f64],
    normalize_by_time: bool,
) -> Vec<ScoredCandidate> {
    candidates
        .iter()
        .zip(gains)
        .map(|(c, &g)| {
            let gain = c.predicted_gain.unwrap_or(g);
            let utility = if normalize_by_time {
                time_normalised_utility(gain, ctx.time_to(c))
            } else {
                gain
            };
            ScoredCandidate {
                candidate: *c,
                gain,
                utility,
            }
        })
        .collect()
}

/// The index of the best utility: the first strictly better one wins (the original's
/// `gain > best_gain`), NaN never wins over a number. `None` for no candidates.
pub fn best_candidate(scored: &[ScoredCandidate]) -> Option<usize> {
    if scored.is_empty() {
        return None;
    }
    let mut best = 0;
    for (i, s) in scored.iter().enumerate() {
        if s.utility > scored[best].utility || scored[best].utility.is_nan() {
            best = i;
        }
    }
    Some(best)
}

/// Utility of a gain for a move of duration `t_s`: gain / t, and 0 for a zero-duration non-move.
pub fn time_normalised_utility(gain: f64, t_s: f64) -> f64 {
    if t_s > 0.0 {
        gain / t_s
    } else {
        0.0
    }
}

impl LocalPlanner for SamplingPlanner {
    fn name(&self) -> String {
        self.method.clone()
    }

    fn plan(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut dyn RngCore,
    ) -> Result<Option<LocalPlan>, PlannerError> {
        let (feasible, tries) = draw_feasible(
            self.sampler.as_mut(),
            ctx,
            self.n_samples,
            self.max_tries,
            rng,
            &mut self.batch,
        )?;
        if feasible.is_empty() {
            return Ok(None);
        }
        let candidates = if ctx.sensor.is_panoramic() {
            // A 360° view has no yaw to choose ([`draw_feasible`] gave each the cheapest).
            feasible
        } else {
            self.expand_orientations(feasible, rng)
        };
        self.gain.evaluate(ctx, &candidates, &mut self.gains)?;
        let scored = score_candidates(ctx, &candidates, &self.gains, self.normalize_by_time);
        let Some(best) = best_candidate(&scored) else {
            return Ok(None);
        };
        Ok(Some(LocalPlan {
            chosen: scored[best],
            candidates: scored,
            tries,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoding::LocalMap;
    use crate::grid::{Cell, GridPose, OccupancyGrid};
    use crate::motion::{MotionModel, RobotProfile};
    use crate::sensor::{Sensor, SensorModel};
    use crate::sim::SegmentCheck;
    use nalgebra::Point2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn situation() -> (OccupancyGrid, Sensor, MotionModel) {
        // Known free square around the robot, unknown elsewhere.
        let mut map = OccupancyGrid::new(100, 100, 0.2, Point2::origin(), Cell::Unknown);
        for x in 40..60 {
            for y in 40..60 {
                map.set(x, y, Cell::Free);
            }
        }
        let p = RobotProfile::paper();
        (
            map,
            Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled),
            MotionModel::for_resolution(&p, 0.2),
        )
    }

    #[test]
    fn uniform_planner_returns_n_feasible_candidates_and_the_best() {
        let (map, sensor, motion) = situation();
        let pose = GridPose::new(Point2::new(50.0, 50.0), 0.0);
        let local = LocalMap::crop(&map, &pose, 50);
        let ctx = PlanContext {
            observed: &map,
            free_space: &map,
            local: &local,
            pose,
            sensor: &sensor,
            motion: &motion,
            segment_check: SegmentCheck::PaperSampled,
            half_extent_vox: 25,
        };
        let mut planner = SamplingPlanner::uniform(10);
        let plan = planner
            .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(1))
            .unwrap()
            .expect("a feasible view exists");
        assert_eq!(plan.candidates.len(), 10);
        assert!(plan.tries >= 10);
        for s in &plan.candidates {
            assert!(ctx.is_feasible(&s.candidate));
            assert!(s.utility <= plan.chosen.utility);
        }
        let with_yaws = SamplingPlanner::uniform(10).with_orientation_optimisation(4);
        let mut with_yaws = with_yaws;
        let p4 = with_yaws
            .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(1))
            .unwrap()
            .unwrap();
        assert_eq!(p4.candidates.len(), 40);
    }

    #[test]
    fn a_360_degree_sensor_takes_the_heading_of_travel_and_tries_no_other_yaw() {
        let (map, _, _) = situation();
        let burger = RobotProfile::turtlebot3_burger();
        let sensor = Sensor::new(
            burger.fov_deg,
            burger.range_m,
            0.2,
            SensorModel::ExactTraversal,
        );
        let motion = MotionModel::for_resolution(&burger, 0.2);
        let pose = GridPose::new(Point2::new(50.0, 50.0), 1.0);
        let local = LocalMap::crop(&map, &pose, 36);
        let ctx = PlanContext {
            observed: &map,
            free_space: &map,
            local: &local,
            pose,
            sensor: &sensor,
            motion: &motion,
            segment_check: SegmentCheck::ExactTraversal,
            half_extent_vox: 18,
        };
        let mut planner = SamplingPlanner::uniform(10).with_orientation_optimisation(4);
        let plan = planner
            .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap()
            .expect("a feasible view exists");
        assert_eq!(plan.candidates.len(), 10, "no yaws to try for a 360° view");
        for s in &plan.candidates {
            let o = s.candidate.offset_vox;
            let heading = if o.norm() > 0.0 {
                o.y.atan2(o.x).rem_euclid(TAU)
            } else {
                1.0
            };
            assert!((s.candidate.yaw_rad - heading).abs() < 1e-12, "{s:?}");
            // The unicycle's time is then turn + drive only.
            let t = ctx.time_to(&s.candidate);
            let turn = crate::motion::shortest_yaw_diff(1.0, heading).abs();
            let expected = motion.yaw.duration(turn) + motion.position.duration(o.norm());
            assert!((t - expected).abs() < 1e-9);
        }
    }

    #[test]
    fn no_feasible_sample_means_no_plan() {
        let (mut map, sensor, motion) = situation();
        map = map.like(Cell::Unknown);
        let pose = GridPose::new(Point2::new(50.0, 50.0), 0.0);
        let local = LocalMap::crop(&map, &pose, 50);
        let ctx = PlanContext {
            observed: &map,
            free_space: &map,
            local: &local,
            pose,
            sensor: &sensor,
            motion: &motion,
            segment_check: SegmentCheck::ExactTraversal,
            half_extent_vox: 25,
        };
        let mut planner = SamplingPlanner::uniform(5);
        planner.max_tries = 500;
        assert!(planner
            .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(2))
            .unwrap()
            .is_none());
    }

    #[test]
    fn the_first_strictly_better_utility_wins_and_nan_never_does() {
        let s = |u: f64| ScoredCandidate {
            candidate: Candidate::new(0.0, 0.0, 0.0),
            gain: u,
            utility: u,
        };
        assert_eq!(best_candidate(&[]), None);
        assert_eq!(best_candidate(&[s(1.0), s(3.0), s(3.0), s(2.0)]), Some(1));
        assert_eq!(best_candidate(&[s(f64::NAN), s(0.5), s(f64::NAN)]), Some(1));
        assert_eq!(best_candidate(&[s(f64::NAN)]), Some(0));
    }
}

//! Local planners and the two seams that learned components plug into.
//!
//! * [`Sampler`] proposes candidate views (robot-relative offsets in voxels + absolute yaw) for a local
//!   map: uniform here, the CVAE or the imitation network in `vantage-learn`.
//! * [`GainEvaluator`] scores candidates: ray casting here, the gain MLP / CNN in `vantage-learn`.
//! * [`SamplingPlanner`] combines one of each into the paper's sampling-based planner: draw until `N`
//!   feasible samples (bounded tries), optionally several yaws per position, utility = gain / time,
//!   argmax. [`nbvp::NbvpPlanner`] is the RH-NBVP baseline. Both implement [`LocalPlanner`], which is all
//!   the episode runner knows.

pub mod nbvp;
mod sampling;

pub use sampling::{
    best_candidate, draw_feasible, score_candidates, time_normalised_utility, RaycastGain,
    SamplingPlanner, UniformSampler,
};

use crate::encoding::LocalMap;
use crate::grid::{GridPose, OccupancyGrid};
use crate::motion::MotionModel;
use crate::sensor::Sensor;
use crate::sim::SegmentCheck;
use nalgebra::Vector2;
use rand::RngCore;
use serde::{Deserialize, Serialize};

/// A candidate view: a robot-relative offset in voxels (map-aligned axes) and an absolute target yaw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Offset from the robot position (voxels, map axes).
    pub offset_vox: Vector2<f64>,
    /// Target heading (rad, map frame).
    pub yaw_rad: f64,
    /// A gain the sampler predicted itself (CVAE+GJ's fourth output), if any.
    pub predicted_gain: Option<f64>,
}

impl Candidate {
    /// A candidate with no sampler-predicted gain.
    pub fn new(dx_vox: f64, dy_vox: f64, yaw_rad: f64) -> Self {
        Self {
            offset_vox: Vector2::new(dx_vox, dy_vox),
            yaw_rad,
            predicted_gain: None,
        }
    }

    /// The candidate's pose in grid coordinates for a robot at `robot`.
    pub fn pose_from(&self, robot: &GridPose) -> GridPose {
        GridPose::new(robot.position + self.offset_vox, self.yaw_rad)
    }
}

/// A candidate with its gain (cells) and utility (cells / s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoredCandidate {
    /// The candidate.
    pub candidate: Candidate,
    /// Gain as the evaluator estimated it (cells; learned models may use other units).
    pub gain: f64,
    /// Gain divided by the time to reach the view (per second), or the gain itself when not normalised.
    pub utility: f64,
}

/// The result of one local planning step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalPlan {
    /// The chosen view.
    pub chosen: ScoredCandidate,
    /// Every scored feasible candidate of this step (for pictures and Table I statistics).
    pub candidates: Vec<ScoredCandidate>,
    /// Number of samples drawn, feasible or not.
    pub tries: usize,
}

/// Everything a planner may read about the robot's situation. Borrowed, never owned: planners keep no
/// reference to the map between steps.
#[derive(Clone, Copy, Debug)]
pub struct PlanContext<'a> {
    /// The robot's observed map.
    pub observed: &'a OccupancyGrid,
    /// Where the robot's centre may go: `observed` itself for a point robot, else its configuration
    /// space for the profile's radius and margin ([`crate::footprint::free_space`]). Every
    /// feasibility check reads this, every gain reads `observed`.
    pub free_space: &'a OccupancyGrid,
    /// L_t around the robot.
    pub local: &'a LocalMap,
    /// Robot pose (grid coordinates).
    pub pose: GridPose,
    /// The camera (for ray-cast gains).
    pub sensor: &'a Sensor,
    /// The ramps (for time-normalised utility).
    pub motion: &'a MotionModel,
    /// How a move's feasibility is checked on the observed map.
    pub segment_check: SegmentCheck,
    /// Half the local map's edge (voxels): the sampling bound for uniform samples.
    pub half_extent_vox: i64,
}

impl PlanContext<'_> {
    /// Whether moving to `c` keeps the robot's body in known free space.
    pub fn is_feasible(&self, c: &Candidate) -> bool {
        c.offset_vox.x.is_finite()
            && c.offset_vox.y.is_finite()
            && c.yaw_rad.is_finite()
            && crate::sim::is_safe(
                self.free_space,
                self.pose.position,
                c.offset_vox,
                self.segment_check,
            )
    }

    /// `c` with the yaw a 360° sensor should take there, the one that costs no turn: the heading of
    /// travel for a differential drive (the current yaw for a move shorter than 1e-9 voxel), the
    /// current yaw for an omnidirectional robot. A panoramic view sees the same whatever its yaw;
    /// candidates for a narrower camera keep theirs.
    pub fn settle_yaw(&self, c: Candidate) -> Candidate {
        if !self.sensor.is_panoramic() {
            return c;
        }
        let o = c.offset_vox;
        let yaw = match self.motion.drive {
            crate::motion::Drive::Differential if o.norm() > 1e-9 => {
                o.y.atan2(o.x).rem_euclid(std::f64::consts::TAU)
            }
            _ => self.pose.yaw_rad,
        };
        Candidate { yaw_rad: yaw, ..c }
    }

    /// Time (s) to reach `c` from the robot pose.
    pub fn time_to(&self, c: &Candidate) -> f64 {
        self.motion
            .time_to_reach(c.offset_vox.x, c.offset_vox.y, self.pose.yaw_rad, c.yaw_rad)
    }
}

/// Failure of a learned component inside a planning step (a model that cannot run).
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// A model failed to run; the message names the model and the cause.
    #[error("planner component `{component}` failed: {message}")]
    Component {
        /// Which sampler or evaluator failed.
        component: String,
        /// What went wrong.
        message: String,
    },
}

/// Proposes candidate views for the current situation.
pub trait Sampler: Send {
    /// Short name (`uniform`, `cvae`).
    fn name(&self) -> &str;
    /// Appends up to `count` candidates to `out` (all at once, so a network can run them batched).
    /// Proposing none means the sampler cannot help here.
    fn propose(
        &mut self,
        ctx: &PlanContext<'_>,
        count: usize,
        rng: &mut dyn RngCore,
        out: &mut Vec<Candidate>,
    ) -> Result<(), PlannerError>;
}

/// Estimates the information gain of candidate views.
pub trait GainEvaluator: Send {
    /// Short name (`raycast`, `gain-mlp`).
    fn name(&self) -> &str;
    /// Writes one gain per candidate into `gains` (cleared first), in the candidates' order.
    fn evaluate(
        &mut self,
        ctx: &PlanContext<'_>,
        candidates: &[Candidate],
        gains: &mut Vec<f64>,
    ) -> Result<(), PlannerError>;
}

/// A local planner as the episode runner sees it.
pub trait LocalPlanner: Send {
    /// Method name as used in tables (`uniform`, `nbvp`).
    fn name(&self) -> String;
    /// Plans one step; `Ok(None)` when no feasible view was found (the runner then calls the global
    /// planner with reason "failed").
    fn plan(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut dyn RngCore,
    ) -> Result<Option<LocalPlan>, PlannerError>;
    /// Called after the chosen local move was executed, with the updated situation.
    fn after_move(&mut self, _ctx: &PlanContext<'_>, _plan: &LocalPlan) {}
    /// Called after every global move (a planner with state across steps starts over).
    fn reset(&mut self) {}
}

//! Planning messages: candidate views (`geometry_msgs/PoseArray`), the chosen next-best view,
//! paths (`nav_msgs/Path`), plan requests and the tracker's progress.

use nalgebra::Isometry2;
use serde::{Deserialize, Serialize};

use crate::control::GainEvaluator;
use crate::header::Header;
use crate::sensor::wire_message;
use crate::validate::{check_finite, check_pose, check_poses, InvalidField};

/// Candidate view poses sampled from one local map (`geometry_msgs/PoseArray`). Frame `map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    /// Frame = `map`.
    pub header: Header,
    /// The plan this sampling belongs to (from the [`PlanRequest`] that started it).
    pub plan_seq: u64,
    /// `header.seq` of the [`crate::LocalMap`] the candidates were sampled from.
    pub local_map_seq: u64,
    /// Candidate poses, `map_from_candidate` each.
    pub poses: Vec<Isometry2<f64>>,
}

impl PoseArray {
    fn check(&self) -> Result<(), InvalidField> {
        check_poses("poses", &self.poses)
    }
}
wire_message!(PoseArray, 20);

/// The next-best view the gain evaluator picked: utility = gain / time to reach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NextBestView {
    /// Frame = `map`.
    pub header: Header,
    /// The plan this view answers.
    pub plan_seq: u64,
    /// Goal pose in the map frame (`map_from_goal`).
    pub map_from_goal: Isometry2<f64>,
    /// Expected newly observed area from the goal, m² (unknown cells seen × cell area).
    pub gain_m2: f64,
    /// Estimated time to reach the goal from the current pose, seconds.
    pub time_to_reach_s: f64,
    /// `gain_m2 / time_to_reach_s`, m²/s.
    pub utility_m2_per_s: f64,
    /// The evaluator that scored it.
    pub evaluator: GainEvaluator,
}

impl NextBestView {
    fn check(&self) -> Result<(), InvalidField> {
        check_pose("map_from_goal", &self.map_from_goal)?;
        check_finite("gain_m2", self.gain_m2)?;
        check_finite("time_to_reach_s", self.time_to_reach_s)?;
        check_finite("utility_m2_per_s", self.utility_m2_per_s)?;
        self.evaluator.check("evaluator")
    }
}
wire_message!(NextBestView, 21);

/// Who made a [`Path`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PathKind {
    /// Towards a local next-best view.
    Local,
    /// Through known free space to a frontier (the global planner, after a local minimum).
    GlobalFrontier,
    /// Through known free space back to the start, after the exploration (`tracker.return_to_start`).
    Home,
}

/// A path to follow (`nav_msgs/Path`, with poses instead of stamped poses). Frame `map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Frame = `map`.
    pub header: Header,
    /// The plan this path answers.
    pub plan_seq: u64,
    /// Who made it.
    pub kind: PathKind,
    /// Waypoints from the robot to the goal, `map_from_waypoint` each.
    pub poses: Vec<Isometry2<f64>>,
}

impl Path {
    fn check(&self) -> Result<(), InvalidField> {
        check_poses("poses", &self.poses)
    }
}
wire_message!(Path, 22);

/// Why a new plan is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanReason {
    /// First plan of the episode.
    Start,
    /// The previous goal was reached.
    GoalReached,
    /// The previous goal could not be reached.
    GoalUnreachable,
    /// The robot stopped making progress.
    Stuck,
    /// The previous plan took too long.
    Timeout,
    /// Asked for by an operator or a test (a start or resume request).
    Manual,
    /// The exploration is over and the robot returns to its start (`tracker.return_to_start`).
    ReturnToStart,
}

/// Which planner a [`PlanRequest`] is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanScope {
    /// Sample and score local candidates on L_t.
    Local,
    /// Local minimum: plan to a frontier on the full map.
    Global,
    /// A path on the full map to [`PlanRequest::goal`] (the frontier planner answers it).
    Home,
}

/// The trigger for the next plan (from the tracker, or the cropper on a local minimum).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRequest {
    /// Frame = `map`.
    pub header: Header,
    /// Number of this plan; answers ([`PoseArray`], [`NextBestView`], [`Path`]) carry it back.
    pub plan_seq: u64,
    /// Why.
    pub reason: PlanReason,
    /// For which planner.
    pub scope: PlanScope,
    /// Where to go, map frame: set for [`PlanScope::Home`] only (the pose to return to).
    pub goal: Option<Isometry2<f64>>,
}

impl PlanRequest {
    fn check(&self) -> Result<(), InvalidField> {
        match (&self.scope, &self.goal) {
            (PlanScope::Home, Some(g)) => check_pose("goal", g),
            (PlanScope::Home, None) => Err(InvalidField::new("goal", "missing for scope Home")),
            (_, Some(_)) => Err(InvalidField::new("goal", "set for a scope other than Home")),
            (_, None) => Ok(()),
        }
    }
}
wire_message!(PlanRequest, 23);

/// What the tracker is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackState {
    /// No goal.
    Idle,
    /// Driving towards the goal.
    Following,
    /// Goal reached.
    Reached,
    /// No progress; counts as a stuck move.
    Stuck,
}

/// Where the exploration stands, as the tracker runs it (the operator's view: `vantage-ctl
/// status`, the ROS 2 bridge's `/vantage/status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Exploration {
    /// Waiting for the services, or for a start request (`tracker.autostart = false`).
    Waiting,
    /// Driving to local next-best views (and asking for them).
    Exploring,
    /// Driving a global path to a frontier.
    Global,
    /// Stopped by a request: the robot is held still until a resume request.
    Stopped,
    /// A service it waits for fell silent: the robot is held still until it is heard again.
    Halted,
    /// No frontier left; driving back to the start (`tracker.return_to_start`).
    Returning,
    /// Done: no frontier left (and back at the start where asked).
    Complete,
}

impl Exploration {
    /// The word operators read (`waiting`, `exploring`, `global`, `stopped`, `halted`,
    /// `returning`, `complete`).
    pub fn word(&self) -> &'static str {
        match self {
            Self::Waiting => "waiting",
            Self::Exploring => "exploring",
            Self::Global => "global",
            Self::Stopped => "stopped",
            Self::Halted => "halted",
            Self::Returning => "returning",
            Self::Complete => "complete",
        }
    }
}

/// What an [`ExploreRequest`] asks of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExploreCommand {
    /// Start exploring (with `tracker.autostart = false` the tracker waits for this); resumes a
    /// stopped exploration too.
    Start,
    /// Stop the robot now and hold it still; the plan is given up.
    Stop,
    /// Go on after a stop, with a new local plan.
    Resume,
}

impl ExploreCommand {
    /// The command named by `word` (`start`, `stop`, `resume`; case and surrounding blanks
    /// ignored), or `None`.
    pub fn parse(word: &str) -> Option<Self> {
        match word.trim().to_ascii_lowercase().as_str() {
            "start" => Some(Self::Start),
            "stop" => Some(Self::Stop),
            "resume" => Some(Self::Resume),
            _ => None,
        }
    }
}

/// An operator's request to start, stop or resume the exploration (from `vantage-ctl explore`
/// or the ROS 2 bridge's control topic). The tracker echoes `request_id` in its
/// [`TrackerStatus`] once it has acted on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExploreRequest {
    /// Sender's header.
    pub header: Header,
    /// Chosen by the sender, non-zero; echoed in [`TrackerStatus::request_id`].
    pub request_id: u64,
    /// What to do.
    pub command: ExploreCommand,
}

impl ExploreRequest {
    fn check(&self) -> Result<(), InvalidField> {
        if self.request_id == 0 {
            return Err(InvalidField::new(
                "request_id",
                "0 is reserved for no request",
            ));
        }
        Ok(())
    }
}
wire_message!(ExploreRequest, 25);

/// The tracker's progress on the current plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackerStatus {
    /// Frame = `map`.
    pub header: Header,
    /// The plan being followed.
    pub plan_seq: u64,
    /// State.
    pub state: TrackState,
    /// Straight-line distance from the robot to the goal, metres.
    pub distance_to_goal_m: f64,
    /// Stuck moves counted in this episode so far.
    pub stuck_moves: u32,
    /// Where the exploration stands.
    pub exploration: Exploration,
    /// The last [`ExploreRequest`] received (0: none yet), whether or not it changed anything (a
    /// `start` after the end, a `resume` while running).
    pub request_id: u64,
    /// Where the exploration started (map frame), once it has: where `return_to_start` goes.
    pub home: Option<Isometry2<f64>>,
}

impl TrackerStatus {
    fn check(&self) -> Result<(), InvalidField> {
        check_finite("distance_to_goal_m", self.distance_to_goal_m)?;
        match &self.home {
            Some(h) => check_pose("home", h),
            None => Ok(()),
        }
    }
}
wire_message!(TrackerStatus, 24);

//! The episode runner (the authors' `evaluate.py:run_planner`, fast): local planning steps, the
//! triggers of the global planner, termination, and every metric of the paper's tables.
//!
//! Presets: [`Preset::Paper`] reproduces the authors' code (sampled rays, teleporting global moves,
//! stuck after 20 zero-gain moves, 20 min limit extended by zero-gain moves). [`Preset::Default`] is what
//! a real robot needs: exact ray traversal, global paths that are driven and timed, stuck after 5 (the
//! paper's value), a fixed time limit.

use crate::encoding::LocalMap;
use crate::footprint::{body_radius_vox, free_space, local_free_space, planning_radius_vox};
use crate::frontier::{is_local_minimum, ReachableFrom};
use crate::global::{plan_teleport, GlobalParams, GlobalPlanner};
use crate::grid::{Cell, GridPose, OccupancyGrid};
use crate::motion::{MotionModel, RobotProfile};
use crate::planner::{LocalPlan, LocalPlanner, PlanContext, RaycastGain};
use crate::sensor::{Sensor, SensorModel};
use crate::sim::{Robot, SegmentCheck};
use crate::world::World;
use crate::CoreError;
use rand::RngCore;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::time::Instant;

/// A named bundle of episode settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Reproduces the authors' code and the golden values.
    Paper,
    /// For a real robot: exact sensing, driven global paths.
    Default,
}

impl std::str::FromStr for Preset {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(Self::Paper),
            "default" => Ok(Self::Default),
            _ => Err(CoreError::InvalidParameter(format!(
                "unknown preset `{s}` (paper, default)"
            ))),
        }
    }
}

/// How the robot gets to a global goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GlobalMove {
    /// The authors' teleport: no time, no distance, random yaw.
    Teleport,
    /// Drive a collision-free path through known free space; time and distance count.
    Drive,
}

/// Everything that configures one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeConfig {
    /// The preset these settings came from.
    pub preset: Preset,
    /// Robot limits and camera.
    pub robot: RobotProfile,
    /// Ray traversal.
    pub sensor_model: SensorModel,
    /// Move feasibility check.
    pub segment_check: SegmentCheck,
    /// Global move execution.
    pub global_move: GlobalMove,
    /// Where reachable free space grows from in frontier detection.
    pub frontier_rule: ReachableFrom,
    /// Global planner parameters.
    pub global: GlobalParams,
    /// Edge of L_t in cells (2 × range / resolution; 50 in the paper).
    pub local_map_cells: usize,
    /// Consecutive executed moves without a new cell before the global planner is called.
    pub stuck_threshold: u32,
    /// Time limit (s of simulated time).
    pub time_limit_s: f64,
    /// The authors' rule: every zero-gain move extends the time limit by its duration.
    pub extend_limit_on_zero_gain: bool,
    /// Start-up 360° scan range (m; the authors' initial safety margin); 0 disables it.
    pub startup_scan_m: f64,
    /// Safety cap on loop iterations.
    pub max_iterations: usize,
}

impl EpisodeConfig {
    /// The settings of a preset for a grid of `resolution_m` metres per cell.
    pub fn preset(preset: Preset, resolution_m: f64) -> Self {
        let robot = RobotProfile::paper();
        let local_map_cells = local_map_cells(&robot, resolution_m);
        match preset {
            Preset::Paper => Self {
                preset,
                robot,
                sensor_model: SensorModel::PaperSampled,
                segment_check: SegmentCheck::PaperSampled,
                global_move: GlobalMove::Teleport,
                frontier_rule: ReachableFrom::FlooredCellPaperQuirk,
                global: GlobalParams::default(),
                local_map_cells,
                stuck_threshold: 20,
                time_limit_s: 20.0 * 60.0,
                extend_limit_on_zero_gain: true,
                startup_scan_m: 2.0,
                max_iterations: 100_000,
            },
            Preset::Default => Self {
                preset,
                robot,
                sensor_model: SensorModel::ExactTraversal,
                segment_check: SegmentCheck::ExactTraversal,
                global_move: GlobalMove::Drive,
                frontier_rule: ReachableFrom::Cell,
                global: GlobalParams::default(),
                local_map_cells,
                stuck_threshold: 5,
                time_limit_s: 60.0 * 60.0,
                extend_limit_on_zero_gain: false,
                startup_scan_m: 2.0,
                max_iterations: 100_000,
            },
        }
    }

    /// Replaces the robot profile (and the local map size that follows from its range).
    pub fn with_robot(mut self, robot: RobotProfile, resolution_m: f64) -> Self {
        self.local_map_cells = local_map_cells(&robot, resolution_m);
        self.robot = robot;
        self
    }

    /// Checks every value; the error names the offending key.
    pub fn validate(&self) -> Result<(), CoreError> {
        self.robot.validate().map_err(CoreError::InvalidParameter)?;
        let bad = |key: &str, why: String| {
            Err(CoreError::InvalidParameter(format!(
                "episode config `{key}`: {why}"
            )))
        };
        if self.local_map_cells < 4 {
            return bad(
                "local_map_cells",
                format!("must be ≥ 4, got {}", self.local_map_cells),
            );
        }
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return bad(
                "time_limit_s",
                format!("must be finite and > 0, got {}", self.time_limit_s),
            );
        }
        if self.stuck_threshold == 0 {
            return bad("stuck_threshold", "must be ≥ 1".into());
        }
        if !(self.startup_scan_m.is_finite() && self.startup_scan_m >= 0.0) {
            return bad(
                "startup_scan_m",
                format!("must be finite and ≥ 0, got {}", self.startup_scan_m),
            );
        }
        if self.global.min_frontier_cells == 0 {
            return bad("global.min_frontier_cells", "must be ≥ 1".into());
        }
        for (key, v) in [
            (
                "global.consolidation_radius_m",
                self.global.consolidation_radius_m,
            ),
            ("global.goal_radius_m", self.global.goal_radius_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("must be finite and ≥ 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// L_t edge in cells: twice the sensor range, rounded to an even number of cells.
pub fn local_map_cells(robot: &RobotProfile, resolution_m: f64) -> usize {
    ((robot.range_m / resolution_m).round() as usize).max(2) * 2
}

/// Why the global planner was called.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GlobalReason {
    /// No reachable unknown space in L_t.
    Minimum,
    /// Too many consecutive moves without a new cell.
    Stuck,
    /// The local planner found no feasible view.
    Failed,
}

/// Global planner calls by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GlobalCalls {
    /// Local minimum.
    pub minimum: usize,
    /// Stuck.
    pub stuck: usize,
    /// Local planning failure.
    pub failed: usize,
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// No frontier left: exploration complete.
    Complete,
    /// Simulated time ran past the limit.
    TimeLimit,
    /// The iteration cap was hit.
    IterationLimit,
    /// Frontiers remain, but the global planner found no goal for the robot's body (every way to
    /// them is narrower than the disc plus its margin; with teleports, none of its random goals near
    /// the frontier had room for the disc): as complete as this robot can make it.
    OutOfReach,
}

/// One point of the progress curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProgressPoint {
    /// Simulated time (s).
    pub time_s: f64,
    /// Known cells of the explorable area (the authors' "explored area" counts known cells
    /// anywhere; here cells outside the explorable area do not count, so the fraction is ≤ 1).
    pub known_cells: usize,
}

/// A pose the robot reached, and whether it got there by teleport.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Pose (grid coordinates).
    pub pose: GridPose,
    /// Reached by a global teleport (not driven).
    pub teleported: bool,
}

/// Everything one episode produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Method name.
    pub method: String,
    /// World name.
    pub world: String,
    /// The settings used.
    pub config: EpisodeConfig,
    /// Explorable cells from the start.
    pub explorable_cells: usize,
    /// Progress curve (one point per loop iteration, and the end).
    pub series: Vec<ProgressPoint>,
    /// Why it ended.
    pub end_reason: EndReason,
    /// Simulated time at the end (s).
    pub end_time_s: f64,
    /// Travelled distance (voxels; global teleports count nothing).
    pub distance_vox: f64,
    /// Executed local moves.
    pub local_steps: usize,
    /// Global planner calls.
    pub global_calls: GlobalCalls,
    /// Wall-clock compute per local planning step (ms).
    pub plan_ms: Vec<f64>,
    /// True utility of each chosen local action: ray-cast gain (cells) / time to reach (s).
    pub true_utility: Vec<f64>,
    /// Moves refused because they crossed a ground-truth obstacle (must be 0).
    pub collisions: usize,
    /// Poses after each executed move.
    pub trajectory: Vec<TrajectoryPoint>,
    /// The robot pose at the last local plan and that plan (for pictures).
    pub last_plan: Option<(GridPose, LocalPlan)>,
    /// The robot's map at the end.
    pub final_map: OccupancyGrid,
}

impl EpisodeResult {
    /// Explored fraction at the end: known cells of the explorable area / its size (never above 1).
    pub fn explored_fraction(&self) -> f64 {
        self.series.last().map_or(0.0, |p| {
            p.known_cells as f64 / self.explorable_cells.max(1) as f64
        })
    }

    /// First simulated time (s) at which the explored fraction reached `fraction`.
    pub fn time_to_fraction(&self, fraction: f64) -> Option<f64> {
        let need = fraction * self.explorable_cells as f64;
        self.series
            .iter()
            .find(|p| p.known_cells as f64 >= need)
            .map(|p| p.time_s)
    }

    /// Time (s) to complete exploration, if it completed.
    pub fn time_to_complete_s(&self) -> Option<f64> {
        (self.end_reason == EndReason::Complete).then_some(self.end_time_s)
    }

    /// Travelled distance (m).
    pub fn distance_m(&self) -> f64 {
        self.distance_vox * self.final_map.resolution_m()
    }

    /// Mean compute per local planning step (ms).
    pub fn mean_plan_ms(&self) -> f64 {
        mean(&self.plan_ms)
    }

    /// Mean true utility of the chosen actions (cells/s).
    pub fn mean_true_utility(&self) -> f64 {
        mean(&self.true_utility)
    }

    /// Explored fraction at simulated time `t_s` (linear interpolation, held after the end).
    pub fn fraction_at(&self, t_s: f64) -> f64 {
        let total = self.explorable_cells.max(1) as f64;
        let s = &self.series;
        match s.iter().position(|p| p.time_s >= t_s) {
            None => s.last().map_or(0.0, |p| p.known_cells as f64 / total),
            Some(0) => s[0].known_cells as f64 / total,
            Some(i) => {
                let (a, b) = (s[i - 1], s[i]);
                let w = if b.time_s > a.time_s {
                    (t_s - a.time_s) / (b.time_s - a.time_s)
                } else {
                    1.0
                };
                (a.known_cells as f64 + w * (b.known_cells as f64 - a.known_cells as f64)) / total
            }
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// What an observer sees once per loop iteration and once at the end (progress bars, the
/// recorder): numbers, and the running episode's state borrowed for the call.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// Simulated time (s).
    pub time_s: f64,
    /// Explored fraction.
    pub fraction: f64,
    /// Known cells of the explorable area.
    pub known_cells: usize,
    /// Explorable cells from the start.
    pub explorable_cells: usize,
    /// The robot's pose (grid coordinates).
    pub pose: GridPose,
    /// The robot's map.
    pub map: &'a OccupancyGrid,
    /// Which cells are explorable, indexed as `map.cells()`.
    pub explorable: &'a [bool],
    /// The last local plan and the pose it was made from, if any.
    pub last_plan: Option<&'a (GridPose, LocalPlan)>,
    /// The poses of the last global move (a drive's legs, or a teleport's goal), robot first;
    /// empty before any.
    pub global_path: &'a [GridPose],
    /// Whether this is the last call (the episode has ended).
    pub done: bool,
}

/// Runs one episode of `planner` in `world` from `start` (grid coordinates), with every random draw from
/// `rng`. `observe` is called once per loop iteration and once at the end ([`Progress::done`]).
pub fn run_episode(
    world: &World,
    start: GridPose,
    planner: &mut dyn LocalPlanner,
    config: &EpisodeConfig,
    rng: &mut dyn RngCore,
    observe: &mut dyn FnMut(Progress<'_>),
) -> Result<EpisodeResult, CoreError> {
    config.validate()?;
    world.check_start(&start)?;
    let res = world.truth.resolution_m();
    let sensor = Sensor::new(
        config.robot.fov_deg,
        config.robot.range_m,
        res,
        config.sensor_model,
    );
    let motion = MotionModel::for_resolution(&config.robot, res);
    let body = body_radius_vox(&config.robot, res);
    if body > 0.0 && !crate::footprint::disc_clear_of_walls(&world.truth, start.position, body) {
        return Err(CoreError::InvalidStart(format!(
            "the robot's body (radius {} m) at ({:.2}, {:.2}) m overlaps a wall",
            config.robot.radius_m,
            world.truth.map_from_grid(start.position).x,
            world.truth.map_from_grid(start.position).y,
        )));
    }
    let mut robot = Robot::start_with_body(
        world,
        start,
        sensor,
        motion,
        config.segment_check,
        config.startup_scan_m,
        body,
    );
    // The explored count is the known cells *of the explorable area*: the authors count every
    // known cell, so wall corners seen diagonally (outside the dilated free component) pushed
    // their fraction past 100 % (100.06 % on the demo maze, docs/original-code.md §1.5).
    let mask = world.explorable_mask(&start);
    let explorable = mask.iter().filter(|b| **b).count();
    let explored = |robot: &Robot| -> usize {
        robot
            .observed
            .cells()
            .iter()
            .zip(&mask)
            .filter(|(c, m)| **m && **c != Cell::Unknown)
            .count()
    };
    let mut state = Runner {
        series: Vec::new(),
        time_s: 0.0,
        max_time_s: config.time_limit_s,
        distance_vox: 0.0,
        stuck: StuckCounter::default(),
        local_steps: 0,
        global_calls: GlobalCalls::default(),
        plan_ms: Vec::new(),
        true_utility: Vec::new(),
        collisions: 0,
        trajectory: vec![TrajectoryPoint {
            pose: start,
            teleported: false,
        }],
        last_plan: None,
        last_global: Vec::new(),
        global_planner: GlobalPlanner::new(),
    };
    let mut raycast = RaycastGain::default();
    let mut free_space_cache = FreeSpaceCache::default();
    let mut iterations = 0;
    let end_reason = loop {
        iterations += 1;
        let known = explored(&robot);
        state.series.push(ProgressPoint {
            time_s: state.time_s,
            known_cells: known,
        });
        observe(state.progress(&robot, known, &mask, explorable, false));
        if state.time_s > state.max_time_s {
            break EndReason::TimeLimit;
        }
        if iterations > config.max_iterations {
            break EndReason::IterationLimit;
        }
        let local = LocalMap::crop(&robot.observed, &robot.pose, config.local_map_cells);
        let mut reason = if state.stuck.is_stuck(config.stuck_threshold) {
            Some(GlobalReason::Stuck)
        } else if is_local_minimum(
            &local.grid,
            config.frontier_rule,
            config.global.min_frontier_cells,
        ) {
            Some(GlobalReason::Minimum)
        } else {
            None
        };
        if reason.is_none() {
            let t0 = Instant::now();
            let fs = free_space_cache.local(&robot, config);
            let ctx = plan_context(&robot, &local, fs, config);
            let plan = planner.plan(&ctx, rng)?;
            state.plan_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            match plan {
                None => reason = Some(GlobalReason::Failed),
                Some(plan) => {
                    let c = plan.chosen.candidate;
                    let t = ctx.time_to(&c);
                    state
                        .true_utility
                        .push(crate::planner::time_normalised_utility(
                            raycast.gain_of(&ctx, &c) as f64,
                            t,
                        ));
                    let pose_before = robot.pose;
                    state.execute_local(&mut robot, world, &c, config);
                    let after_local =
                        LocalMap::crop(&robot.observed, &robot.pose, config.local_map_cells);
                    // The free space after the move is the next step's (cached): its cost counts
                    // in this step's compute.
                    let t_after = Instant::now();
                    let fs_after = free_space_cache.local(&robot, config);
                    if let Some(ms) = state.plan_ms.last_mut() {
                        *ms += t_after.elapsed().as_secs_f64() * 1e3;
                    }
                    let ctx_after = plan_context(&robot, &after_local, fs_after, config);
                    planner.after_move(&ctx_after, &plan);
                    state.last_plan = Some((pose_before, plan));
                }
            }
        }
        let Some(reason) = reason else { continue };
        match reason {
            GlobalReason::Minimum => state.global_calls.minimum += 1,
            GlobalReason::Stuck => state.global_calls.stuck += 1,
            GlobalReason::Failed => state.global_calls.failed += 1,
        }
        planner.reset();
        state.stuck.reset();
        match state.execute_global(&mut robot, world, config, rng) {
            GlobalOutcome::Moved => {}
            GlobalOutcome::NoFrontier => break EndReason::Complete,
            GlobalOutcome::OutOfReach => break EndReason::OutOfReach,
        }
    };
    let known = explored(&robot);
    state.series.push(ProgressPoint {
        time_s: state.time_s,
        known_cells: known,
    });
    observe(state.progress(&robot, known, &mask, explorable, true));
    Ok(EpisodeResult {
        method: planner.name(),
        world: world.name.clone(),
        config: config.clone(),
        explorable_cells: explorable,
        series: state.series,
        end_reason,
        end_time_s: state.time_s,
        distance_vox: state.distance_vox,
        local_steps: state.local_steps,
        global_calls: state.global_calls,
        plan_ms: state.plan_ms,
        true_utility: state.true_utility,
        collisions: state.collisions,
        trajectory: state.trajectory,
        last_plan: state.last_plan,
        final_map: robot.observed,
    })
}

/// What a planner sees of `robot` with local map `local` and the robot's free space `free_space`
/// ([`free_space_of`]).
fn plan_context<'a>(
    robot: &'a Robot,
    local: &'a LocalMap,
    free_space: &'a OccupancyGrid,
    config: &EpisodeConfig,
) -> PlanContext<'a> {
    PlanContext {
        observed: &robot.observed,
        free_space,
        local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: segment_check_for(config),
        half_extent_vox: (config.local_map_cells / 2) as i64,
    }
}

/// Where `robot`'s centre may go on its observed map: the configuration space of its disc plus the
/// profile's safety margin (the observed map itself for a point robot).
fn free_space_of<'a>(robot: &'a Robot, config: &EpisodeConfig) -> Cow<'a, OccupancyGrid> {
    let radius = planning_radius_vox(&config.robot, robot.observed.resolution_m());
    free_space(&robot.observed, radius, Some(robot.pose.position))
}

/// The robot's free space within its local map, kept while the map and the pose stay the same (the
/// situation after a move is the next step's): a local step pays for the window once, not the map
/// twice. The key is the known-cell count and the position: in the lab a known cell never changes
/// (measurements copy a static ground truth), so the count is the map's version.
#[derive(Default)]
struct FreeSpaceCache {
    /// Known cells and position bits of the situation `grid` belongs to.
    key: Option<(usize, u64, u64)>,
    grid: Option<OccupancyGrid>,
}

impl FreeSpaceCache {
    fn local<'a>(&'a mut self, robot: &'a Robot, config: &EpisodeConfig) -> &'a OccupancyGrid {
        let radius = planning_radius_vox(&config.robot, robot.observed.resolution_m());
        if radius.is_nan() || radius <= 0.0 {
            return &robot.observed;
        }
        let p = robot.pose.position;
        let key = Some((robot.known_cells(), p.x.to_bits(), p.y.to_bits()));
        if self.key != key || self.grid.is_none() {
            let half = (config.local_map_cells / 2) as i64;
            self.grid = Some(local_free_space(&robot.observed, radius, p, half).into_owned());
            self.key = key;
        }
        self.grid.as_ref().unwrap_or(&robot.observed)
    }
}

/// What a global planning call did.
enum GlobalOutcome {
    /// The robot drove (or teleported) towards a frontier.
    Moved,
    /// No frontier is left.
    NoFrontier,
    /// Frontiers remain, but the robot's body fits no way to any of them.
    OutOfReach,
}

/// Why a global planner found no goal: no frontier at all, or (for a robot with a body) none that
/// the body can reach — judged on the frontiers the failing planner looked at (`rule`: the
/// teleport's floored cell or the drive's own cell).
fn why_no_goal(robot: &Robot, config: &EpisodeConfig, rule: ReachableFrom) -> GlobalOutcome {
    if config.robot.inflation_m() <= 0.0 {
        return GlobalOutcome::NoFrontier;
    }
    let left = crate::frontier::frontier_cells_in_known(
        &robot.observed,
        (robot.pose.position.x, robot.pose.position.y),
        rule,
        config.global.min_frontier_cells,
    );
    if left.is_empty() {
        GlobalOutcome::NoFrontier
    } else {
        GlobalOutcome::OutOfReach
    }
}

/// The segment check planners use: the preset's for a point robot; exact traversal for a robot
/// with a body, whose free space the sampled check could cut a corner of.
fn segment_check_for(config: &EpisodeConfig) -> SegmentCheck {
    if config.robot.inflation_m() > 0.0 {
        SegmentCheck::ExactTraversal
    } else {
        config.segment_check
    }
}

/// The "stuck" trigger: local moves in a row that revealed no cell. The lab's runner and the
/// runtime's tracker both count with it; after `threshold` such moves the next plan is global.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StuckCounter {
    in_a_row: u32,
    total: u32,
}

impl StuckCounter {
    /// Records a finished local move that revealed `newly_observed` cells; `true` when it revealed
    /// none (a stuck move).
    pub fn record_move(&mut self, newly_observed: usize) -> bool {
        if newly_observed == 0 {
            self.in_a_row += 1;
            self.total += 1;
            true
        } else {
            self.in_a_row = 0;
            false
        }
    }

    /// Whether `threshold` stuck moves came in a row.
    pub fn is_stuck(&self, threshold: u32) -> bool {
        self.in_a_row >= threshold
    }

    /// Starts counting afresh (after a global move).
    pub fn reset(&mut self) {
        self.in_a_row = 0;
    }

    /// Stuck moves in a row so far.
    pub fn in_a_row(&self) -> u32 {
        self.in_a_row
    }

    /// Stuck moves over the whole run.
    pub fn total(&self) -> u32 {
        self.total
    }
}

/// The mutable bookkeeping of a running episode.
struct Runner {
    series: Vec<ProgressPoint>,
    time_s: f64,
    max_time_s: f64,
    distance_vox: f64,
    stuck: StuckCounter,
    local_steps: usize,
    global_calls: GlobalCalls,
    plan_ms: Vec<f64>,
    true_utility: Vec<f64>,
    collisions: usize,
    trajectory: Vec<TrajectoryPoint>,
    last_plan: Option<(GridPose, LocalPlan)>,
    last_global: Vec<GridPose>,
    /// The drive's global planner, which keeps what it derived from the map between calls.
    global_planner: GlobalPlanner,
}

impl Runner {
    /// What the observer is shown now.
    fn progress<'a>(
        &'a self,
        robot: &'a Robot,
        known: usize,
        mask: &'a [bool],
        explorable: usize,
        done: bool,
    ) -> Progress<'a> {
        Progress {
            time_s: self.time_s,
            fraction: known as f64 / explorable.max(1) as f64,
            known_cells: known,
            explorable_cells: explorable,
            pose: robot.pose,
            map: &robot.observed,
            explorable: mask,
            last_plan: self.last_plan.as_ref(),
            global_path: &self.last_global,
            done,
        }
    }

    fn execute_local(
        &mut self,
        robot: &mut Robot,
        world: &World,
        c: &crate::planner::Candidate,
        config: &EpisodeConfig,
    ) {
        let out = robot.execute_move(&world.truth, c.offset_vox, c.yaw_rad);
        self.local_steps += 1;
        if out.collided {
            self.collisions += 1;
        }
        self.time_s += out.duration_s;
        self.distance_vox += out.distance_vox;
        if self.stuck.record_move(out.newly_observed) && config.extend_limit_on_zero_gain {
            self.max_time_s += out.duration_s;
        }
        self.trajectory.push(TrajectoryPoint {
            pose: robot.pose,
            teleported: false,
        });
    }

    /// Plans and executes a global move, or says why there is none.
    fn execute_global(
        &mut self,
        robot: &mut Robot,
        world: &World,
        config: &EpisodeConfig,
        rng: &mut dyn RngCore,
    ) -> GlobalOutcome {
        match config.global_move {
            GlobalMove::Teleport => {
                let fs = free_space_of(robot, config);
                let Some(goal) =
                    plan_teleport(&robot.observed, &fs, &robot.pose, &config.global, rng)
                else {
                    return why_no_goal(robot, config, ReachableFrom::FlooredCellPaperQuirk);
                };
                self.last_global = vec![robot.pose, goal];
                robot.teleport(&world.truth, goal);
                self.trajectory.push(TrajectoryPoint {
                    pose: goal,
                    teleported: true,
                });
            }
            GlobalMove::Drive => {
                // On the known part of the map only, its layers brought up to date where the map
                // changed since the last call: the cost of the change and of the search (plus a
                // pass over the map for its known box), not of deriving the explored area anew.
                let Some(path) = self.global_planner.plan(
                    &robot.observed,
                    planning_radius_vox(&config.robot, robot.observed.resolution_m()),
                    &robot.pose,
                    &config.global,
                    segment_check_for(config),
                ) else {
                    return why_no_goal(robot, config, ReachableFrom::Cell);
                };
                let legs = path.legs();
                self.last_global = std::iter::once(robot.pose)
                    .chain(legs.iter().copied())
                    .collect();
                for leg in legs {
                    let delta = leg.position - robot.pose.position;
                    let out = robot.execute_move(&world.truth, delta, leg.yaw_rad);
                    if out.collided {
                        self.collisions += 1;
                        break;
                    }
                    self.time_s += out.duration_s;
                    self.distance_vox += out.distance_vox;
                    self.trajectory.push(TrajectoryPoint {
                        pose: robot.pose,
                        teleported: false,
                    });
                }
            }
        }
        GlobalOutcome::Moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_global_radius_is_refused_naming_its_key() {
        let good = EpisodeConfig::preset(Preset::Paper, 0.2);
        good.validate().expect("the paper preset is valid");
        for (key, v) in [
            ("consolidation_radius_m", f64::NAN),
            ("consolidation_radius_m", -1.0),
            ("goal_radius_m", f64::INFINITY),
        ] {
            let mut c = good.clone();
            match key {
                "consolidation_radius_m" => c.global.consolidation_radius_m = v,
                _ => c.global.goal_radius_m = v,
            }
            let e = c.validate().expect_err(key).to_string();
            assert!(e.contains(&format!("global.{key}")), "{e}");
        }
    }

    #[test]
    fn stuck_counts_zero_gain_moves_in_a_row_and_resets() {
        let mut s = StuckCounter::default();
        assert!(s.record_move(0));
        assert!(s.record_move(0));
        assert!(s.is_stuck(2) && !s.is_stuck(3));
        assert!(!s.record_move(7));
        assert_eq!((s.in_a_row(), s.total()), (0, 2));
        s.record_move(0);
        s.reset();
        assert_eq!((s.in_a_row(), s.total()), (0, 3));
        assert!(!s.is_stuck(1));
    }
}

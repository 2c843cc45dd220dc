//! The tracker's decisions as a pure state machine: [`TrackerMachine::step`] takes one [`Event`]
//! (a message, a liveliness answer, a timer tick) and the wall time, and returns the [`Command`]s
//! for the async loop to carry out (publish a plan request, a velocity, ask who is alive). No bus,
//! no clock, no I/O: every rule is unit-tested here with made-up events.
//!
//! Cycle: wait for the services → grace → request (a new `plan_seq` each time) → answer
//! (`next_best_view` or `global_path` with that seq; others are ignored) → follow each pose in turn,
//! rest to rest → settle: wait for a map at least as new as the arrival, count the move as stuck
//! when it revealed no cell (the core's [`StuckCounter`]) → next request. `stuck_threshold` stuck
//! moves in a row make the next request global (reason `Stuck`); a leg that overruns
//! `move_timeout_factor` × its ramp time (+ 2 s, simulated) counts as unreachable; an unanswered
//! request is repeated after `plan_timeout_s` (wall) with a new seq. An empty global path ends the
//! exploration.
//!
//! Operator requests ([`Event::Explore`]): `Stop` holds the robot still at once (zero velocity,
//! repeated every [`HALT_STOP_PERIOD_S`]) and gives the plan up; `Resume` (or `Start`) goes on with
//! a new local plan. With `autostart = false` the tracker waits for a `Start` once the services are
//! up. With `return_to_start`, an empty global path does not end the exploration: the tracker asks
//! the frontier planner for a path back to where the exploration started (scope `Home`), drives it
//! and then ends (after [`HOME_ATTEMPTS`] failed tries, or at once when no way back is known).
//!
//! Watchdog: once the services are up, a service of `wait_for` that sends no heartbeat for
//! `heartbeat_timeout_s` (wall; a planner on a laptop whose link is gone, a crashed mapper) halts
//! the robot: zero velocity at once and every [`HALT_STOP_PERIOD_S`] while halted, the plan given
//! up. When every one is heard again the cycle restarts with a new local plan.

use std::collections::BTreeMap;

use nalgebra::{Isometry2, Vector2};
use vantage_core::episode::StuckCounter;
use vantage_core::motion::shortest_yaw_diff;
use vantage_msgs::{
    Exploration, ExploreCommand, Odometry, PathKind, PlanReason, PlanScope, TrackState,
};

use crate::control::{control, ramp_time_s};
use crate::TrackerConfig;

/// Wall seconds between two liveliness checks while waiting for the services.
const ALIVE_CHECK_PERIOD_S: f64 = 0.25;

/// Wall seconds between two zero-velocity commands while halted.
pub const HALT_STOP_PERIOD_S: f64 = 0.05;

/// Wall seconds between two "still halted" warnings.
const HALT_LOG_PERIOD_S: f64 = 5.0;

/// Operator request ids remembered, so that repeated copies of one are acted on once.
const RECENT_REQUESTS: usize = 32;

/// Tries at driving back to the start before the exploration ends away from it.
pub const HOME_ATTEMPTS: u32 = 3;

/// Below these speeds the robot counts as at rest (m/s, rad/s).
const AT_REST_MPS: f64 = 0.05;
const AT_REST_RADPS: f64 = 0.1;

/// What the tracker reacts to.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A new odometry (its stamp is the sim time).
    Odometry(Odometry),
    /// A new map: its known cells and stamp (sim seconds).
    Map {
        /// Cells not unknown.
        known_cells: usize,
        /// The map's stamp, sim seconds.
        stamp_s: f64,
    },
    /// A next-best view answering `plan_seq`.
    NextBestView {
        /// The plan it answers.
        plan_seq: u64,
        /// The goal, map frame.
        map_from_goal: Isometry2<f64>,
    },
    /// A global path answering `plan_seq` (empty: no frontier left).
    GlobalPath {
        /// The plan it answers.
        plan_seq: u64,
        /// Who made it.
        kind: PathKind,
        /// Poses to follow in turn, map frame.
        poses: Vec<Isometry2<f64>>,
    },
    /// The answer to [`Command::CheckServices`]: the services alive now.
    ServicesAlive(Vec<String>),
    /// A heartbeat of `service` arrived.
    Heartbeat {
        /// Its name.
        service: String,
    },
    /// An operator's request (`vantage-ctl explore`, the ROS 2 bridge's control topic).
    Explore {
        /// The request's id, echoed in the status.
        request_id: u64,
        /// What to do.
        command: ExploreCommand,
    },
    /// A timer tick (the control period).
    Tick,
}

/// What the loop must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Publish a `plan_request`.
    Request {
        /// The new plan's seq.
        plan_seq: u64,
        /// Local or global.
        scope: PlanScope,
        /// Why.
        reason: PlanReason,
        /// Where to go (map frame): the start, for scope `Home` only.
        goal: Option<Isometry2<f64>>,
    },
    /// Publish a `cmd_vel` (base frame; zero = stop).
    Velocity {
        /// Linear velocity, base frame, m/s.
        linear_mps: Vector2<f64>,
        /// Yaw rate, rad/s.
        angular_radps: f64,
    },
    /// Find out which services are alive and answer with [`Event::ServicesAlive`].
    CheckServices,
}

impl Command {
    /// The zero velocity.
    pub fn stop() -> Self {
        Self::Velocity {
            linear_mps: Vector2::zeros(),
            angular_radps: 0.0,
        }
    }
}

/// Where the tracker is in its cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Waiting for the services in `wait_for` (since wall second `since_s`).
    WaitServices {
        /// Wall seconds.
        since_s: f64,
    },
    /// They are alive and no start request is wanted yet (`autostart = false`).
    Waiting,
    /// They are alive; the first request goes out at wall second `until_s` (once odometry and a
    /// map have arrived), for `reason`.
    Grace {
        /// Wall seconds.
        until_s: f64,
        /// Why the request will be made (`Start`, or `Manual` after a start / resume request).
        reason: PlanReason,
    },
    /// Waiting for the answer to plan `seq`, asked at wall second `at_s`.
    Requested {
        /// The plan.
        seq: u64,
        /// Its scope.
        scope: PlanScope,
        /// Its reason.
        reason: PlanReason,
        /// Wall seconds.
        at_s: f64,
    },
    /// Following the poses of plan `seq`, pose `idx` now.
    Following {
        /// The plan.
        seq: u64,
        /// Local view or global path.
        kind: PathKind,
        /// The poses, map frame.
        goals: Vec<Isometry2<f64>>,
        /// The pose being driven to.
        idx: usize,
        /// Sim second the leg started.
        leg_start_s: f64,
        /// Sim seconds the leg may take.
        leg_budget_s: f64,
        /// Where the leg started (map frame, metres): the line to stay on.
        from: Vector2<f64>,
    },
    /// Stopped after plan `seq`; waiting for a map at least as new as sim second `since_s`.
    Settling {
        /// The plan.
        seq: u64,
        /// Local view or global path.
        kind: PathKind,
        /// Sim seconds.
        since_s: f64,
        /// Whether the goal was reached (else it was unreachable in time).
        reached: bool,
    },
    /// A service of `wait_for` fell silent at wall second `since_s`: the robot is held still.
    Halted {
        /// Wall seconds.
        since_s: f64,
        /// The silent services.
        silent: Vec<String>,
    },
    /// Stopped by an operator's request at wall second `since_s`: the robot is held still.
    Stopped {
        /// Wall seconds.
        since_s: f64,
    },
    /// No frontier left (and back at the start, where asked): exploration complete.
    Complete,
}

/// The tracker's state and rules.
#[derive(Debug, Clone)]
pub struct TrackerMachine {
    cfg: TrackerConfig,
    phase: Phase,
    next_seq: u64,
    stuck: StuckCounter,
    known_at_decision: usize,
    odom: Option<Odometry>,
    period_s: f64,
    map_known: usize,
    map_stamp_s: f64,
    have_map: bool,
    last_alive_check_s: f64,
    /// Wall second of the last heartbeat of each service.
    last_heard_s: BTreeMap<String, f64>,
    /// Wall second the watchdog started (the services were up).
    watch_since_s: Option<f64>,
    last_halt_stop_s: f64,
    last_halt_log_s: f64,
    /// Whether the operator wants the exploration to run (`autostart`, then start / stop).
    start_wanted: bool,
    /// The last operator request received (0: none).
    last_request_id: u64,
    /// Where the exploration started (map frame): the first plan's pose.
    home: Option<Isometry2<f64>>,
    /// No frontier is left; what remains is the way back to the start.
    frontiers_done: bool,
    /// Failed tries at driving back to the start.
    home_attempts: u32,
    /// The ids of the last operator requests acted on.
    recent_requests: std::collections::VecDeque<u64>,
}

impl TrackerMachine {
    /// A tracker starting at wall second `now_s`, waiting for its services.
    pub fn new(cfg: TrackerConfig, now_s: f64) -> Self {
        Self {
            start_wanted: cfg.autostart,
            last_request_id: 0,
            home: cfg.home,
            frontiers_done: false,
            home_attempts: 0,
            recent_requests: std::collections::VecDeque::new(),
            cfg,
            phase: Phase::WaitServices { since_s: now_s },
            next_seq: 1,
            stuck: StuckCounter::default(),
            known_at_decision: 0,
            odom: None,
            period_s: 0.02,
            map_known: 0,
            map_stamp_s: f64::NEG_INFINITY,
            have_map: false,
            last_alive_check_s: f64::NEG_INFINITY,
            last_heard_s: BTreeMap::new(),
            watch_since_s: None,
            last_halt_stop_s: f64::NEG_INFINITY,
            last_halt_log_s: f64::NEG_INFINITY,
        }
    }

    /// The phase.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// Sim time of the last odometry (0 before any).
    pub fn sim_time_s(&self) -> f64 {
        self.odom.as_ref().map_or(0.0, |o| o.header.stamp.time_s)
    }

    /// Whether exploration is complete.
    pub fn is_complete(&self) -> bool {
        self.phase == Phase::Complete
    }

    /// Where the exploration stands (for the status report).
    pub fn exploration(&self) -> Exploration {
        let by_kind = |k: PathKind| match k {
            PathKind::Local => Exploration::Exploring,
            PathKind::GlobalFrontier => Exploration::Global,
            PathKind::Home => Exploration::Returning,
        };
        match &self.phase {
            Phase::WaitServices { .. } | Phase::Waiting => Exploration::Waiting,
            Phase::Grace { .. } if self.frontiers_done => Exploration::Returning,
            Phase::Grace { .. } => Exploration::Exploring,
            Phase::Requested { scope, .. } => match scope {
                PlanScope::Local => Exploration::Exploring,
                PlanScope::Global => Exploration::Global,
                PlanScope::Home => Exploration::Returning,
            },
            Phase::Following { kind, .. } | Phase::Settling { kind, .. } => by_kind(*kind),
            Phase::Stopped { .. } => Exploration::Stopped,
            Phase::Halted { .. } => Exploration::Halted,
            Phase::Complete => Exploration::Complete,
        }
    }

    /// The last operator request received (0: none yet), whether or not it changed anything.
    pub fn last_request_id(&self) -> u64 {
        self.last_request_id
    }

    /// Where the exploration started (map frame), once it has.
    pub fn home(&self) -> Option<Isometry2<f64>> {
        self.home
    }

    /// What the status report says now: plan seq, state, distance to the goal (m), stuck moves
    /// over the run.
    pub fn status(&self) -> (u64, TrackState, f64, u32) {
        let (seq, state, dist) = match &self.phase {
            Phase::Following {
                seq, goals, idx, ..
            } => {
                let d = match (self.odom.as_ref(), goals.get(*idx)) {
                    (Some(o), Some(g)) => {
                        (g.translation.vector - o.map_from_robot.translation.vector).norm()
                    }
                    _ => 0.0,
                };
                (*seq, TrackState::Following, d)
            }
            Phase::Settling { seq, .. } => (*seq, TrackState::Reached, 0.0),
            Phase::Requested { seq, .. } => (
                *seq,
                if self.stuck.in_a_row() > 0 {
                    TrackState::Stuck
                } else {
                    TrackState::Idle
                },
                0.0,
            ),
            _ => (0, TrackState::Idle, 0.0),
        };
        (seq, state, dist, self.stuck.total())
    }

    /// Takes `event` at wall second `now_s`; the commands to carry out, in order.
    pub fn step(&mut self, event: Event, now_s: f64) -> Vec<Command> {
        let mut out = Vec::new();
        self.absorb(event, now_s, &mut out);
        self.watch(now_s, &mut out);
        self.progress(now_s, &mut out);
        out
    }

    /// Updates the state from the event itself.
    fn absorb(&mut self, event: Event, now_s: f64, out: &mut Vec<Command>) {
        match event {
            Event::Odometry(o) => {
                if let Some(prev) = &self.odom {
                    let dt = o.header.stamp.time_s - prev.header.stamp.time_s;
                    if dt > 1e-6 && dt < 1.0 {
                        self.period_s = 0.8 * self.period_s + 0.2 * dt;
                    }
                }
                self.odom = Some(o);
            }
            Event::Map {
                known_cells,
                stamp_s,
            } => {
                self.map_known = known_cells;
                self.map_stamp_s = stamp_s;
                self.have_map = true;
            }
            Event::NextBestView {
                plan_seq,
                map_from_goal,
            } => {
                if self.awaits(plan_seq) {
                    self.follow(plan_seq, PathKind::Local, vec![map_from_goal]);
                }
            }
            Event::GlobalPath {
                plan_seq,
                kind,
                poses,
            } => {
                let home = matches!(self.phase, Phase::Requested { scope: PlanScope::Home, seq, .. } if seq == plan_seq);
                if !self.awaits(plan_seq) {
                } else if home && poses.is_empty() {
                    tracing::warn!(
                        plan = plan_seq,
                        "no way back to the start through known free space: exploration complete here"
                    );
                    out.push(Command::stop());
                    self.phase = Phase::Complete;
                } else if home {
                    self.follow(plan_seq, PathKind::Home, poses);
                } else if poses.is_empty() {
                    tracing::info!(
                        plan = plan_seq,
                        sim_time_s = self.sim_time_s(),
                        "no frontier left"
                    );
                    out.push(Command::stop());
                    self.frontiers_done = true;
                    self.go_home_or_finish(now_s, out);
                } else {
                    // The kind follows what was asked: only a home request is driven as the way home.
                    let kind = match kind {
                        PathKind::Home => PathKind::GlobalFrontier,
                        k => k,
                    };
                    self.stuck.reset();
                    self.follow(plan_seq, kind, poses);
                }
            }
            Event::ServicesAlive(alive) => {
                if let Phase::WaitServices { since_s } = self.phase {
                    let missing: Vec<&String> = self
                        .cfg
                        .wait_for
                        .iter()
                        .filter(|w| !alive.contains(w))
                        .collect();
                    let timed_out = now_s - since_s > self.cfg.wait_for_timeout_s;
                    if missing.is_empty() || timed_out {
                        if !missing.is_empty() {
                            tracing::warn!(?missing, "services still missing: starting anyway");
                        }
                        self.phase = if self.start_wanted {
                            Phase::Grace {
                                until_s: now_s + self.cfg.startup_grace_s,
                                reason: PlanReason::Start,
                            }
                        } else {
                            tracing::info!("services up: waiting for a start request (vantage-ctl explore start, or the ROS 2 control topic)");
                            Phase::Waiting
                        };
                        self.watch_since_s = Some(now_s);
                    }
                }
            }
            Event::Heartbeat { service } => {
                self.last_heard_s.insert(service, now_s);
            }
            Event::Explore {
                request_id,
                command,
            } => {
                self.last_request_id = request_id;
                // A sender repeats its request until the status echoes it: act on each id once,
                // so a late copy of an old resume cannot undo a newer stop.
                if self.recent_requests.contains(&request_id) {
                    return;
                }
                if self.recent_requests.len() >= RECENT_REQUESTS {
                    self.recent_requests.pop_front();
                }
                self.recent_requests.push_back(request_id);
                match command {
                    ExploreCommand::Stop => self.stop_by_request(now_s, out),
                    ExploreCommand::Start | ExploreCommand::Resume => {
                        self.resume_by_request(command, now_s)
                    }
                }
            }
            Event::Tick => {}
        }
    }

    /// An operator's stop: hold the robot still, give the plan up.
    fn stop_by_request(&mut self, now_s: f64, out: &mut Vec<Command>) {
        self.start_wanted = false;
        match self.phase {
            Phase::Complete => tracing::info!("stop request: the exploration is already complete"),
            Phase::WaitServices { .. } | Phase::Waiting | Phase::Stopped { .. } => {}
            _ => {
                tracing::info!(
                    sim_time_s = self.sim_time_s(),
                    exploration = self.exploration().word(),
                    "stop request: holding the robot still"
                );
                out.push(Command::stop());
                self.last_halt_stop_s = now_s;
                self.phase = Phase::Stopped { since_s: now_s };
            }
        }
    }

    /// An operator's start or resume: go on with a new plan where the robot is stopped or waiting.
    fn resume_by_request(&mut self, command: ExploreCommand, now_s: f64) {
        self.start_wanted = true;
        match self.phase {
            Phase::Stopped { since_s } => {
                tracing::info!(
                    ?command,
                    stopped_s = now_s - since_s,
                    "resuming with a new plan"
                );
                self.phase = Phase::Grace {
                    until_s: now_s,
                    reason: PlanReason::Manual,
                };
            }
            Phase::Waiting => {
                tracing::info!(?command, "starting the exploration");
                self.phase = Phase::Grace {
                    until_s: now_s,
                    reason: PlanReason::Manual,
                };
            }
            Phase::Complete => {
                tracing::info!(?command, "the exploration is complete: nothing to start")
            }
            _ => tracing::debug!(?command, "already running"),
        }
    }

    /// No frontier is left: drive back to the start (`return_to_start`) or end here.
    fn go_home_or_finish(&mut self, now_s: f64, out: &mut Vec<Command>) {
        let away = match (self.home, self.odom.as_ref()) {
            (Some(h), Some(o)) if self.cfg.return_to_start => {
                let p = o.map_from_robot;
                let d = (h.translation.vector - p.translation.vector).norm();
                let dpsi = shortest_yaw_diff(p.rotation.angle(), h.rotation.angle()).abs();
                d >= self.cfg.goal_tolerance_m || dpsi >= self.cfg.yaw_tolerance_rad
            }
            _ => false,
        };
        if away && self.home_attempts < HOME_ATTEMPTS {
            tracing::info!(sim_time_s = self.sim_time_s(), "returning to the start");
            self.request(PlanScope::Home, PlanReason::ReturnToStart, now_s, out);
        } else {
            if away {
                tracing::warn!(
                    attempts = self.home_attempts,
                    "the start was not reached: exploration complete here"
                );
            }
            tracing::info!(sim_time_s = self.sim_time_s(), "exploration complete");
            self.phase = Phase::Complete;
        }
    }

    /// The services of `wait_for` not heard for `heartbeat_timeout_s` at wall second `now_s`.
    fn silent(&self, now_s: f64, since_s: f64) -> Vec<String> {
        self.cfg
            .wait_for
            .iter()
            .filter(|w| {
                let heard = self.last_heard_s.get(*w).copied().unwrap_or(since_s);
                now_s - heard.max(since_s) > self.cfg.heartbeat_timeout_s
            })
            .cloned()
            .collect()
    }

    /// The watchdog: halts when a service falls silent, resumes when all are heard again.
    fn watch(&mut self, now_s: f64, out: &mut Vec<Command>) {
        let Some(since_s) = self.watch_since_s else {
            return;
        };
        if self.cfg.heartbeat_timeout_s <= 0.0 {
            return;
        }
        let silent = self.silent(now_s, since_s);
        match &self.phase {
            Phase::Complete
            | Phase::WaitServices { .. }
            | Phase::Waiting
            | Phase::Stopped { .. } => {}
            Phase::Halted { since_s: at, .. } if silent.is_empty() => {
                tracing::info!(
                    halted_s = now_s - at,
                    "every service is heard again: resuming with a new plan"
                );
                self.phase = Phase::Grace {
                    until_s: now_s,
                    reason: PlanReason::Start,
                };
            }
            Phase::Halted { since_s: at, .. }
                if now_s - self.last_halt_log_s >= HALT_LOG_PERIOD_S =>
            {
                tracing::warn!(?silent, halted_s = now_s - at, "still halted: no heartbeat");
                self.last_halt_log_s = now_s;
            }
            Phase::Halted { .. } => {}
            _ if !silent.is_empty() => {
                tracing::warn!(
                    ?silent,
                    timeout_s = self.cfg.heartbeat_timeout_s,
                    sim_time_s = self.sim_time_s(),
                    "no heartbeat: stopping the robot until they are back"
                );
                out.push(Command::stop());
                self.last_halt_stop_s = now_s;
                self.last_halt_log_s = now_s;
                self.phase = Phase::Halted {
                    since_s: now_s,
                    silent,
                };
            }
            _ => {}
        }
    }

    /// Whether the tracker waits for the answer to plan `seq`.
    fn awaits(&self, seq: u64) -> bool {
        matches!(self.phase, Phase::Requested { seq: s, .. } if s == seq)
    }

    /// Moves the state machine on after an event.
    fn progress(&mut self, now_s: f64, out: &mut Vec<Command>) {
        match self.phase.clone() {
            Phase::WaitServices { .. } => {
                if now_s - self.last_alive_check_s >= ALIVE_CHECK_PERIOD_S {
                    self.last_alive_check_s = now_s;
                    out.push(Command::CheckServices);
                }
            }
            Phase::Waiting => {}
            Phase::Grace { until_s, reason } => {
                if now_s >= until_s && self.odom.is_some() && self.have_map {
                    self.known_at_decision = self.map_known;
                    if self.home.is_none() {
                        self.home = self.odom.as_ref().map(|o| o.map_from_robot);
                    }
                    if self.frontiers_done {
                        self.go_home_or_finish(now_s, out);
                    } else {
                        self.request(PlanScope::Local, reason, now_s, out);
                    }
                }
            }
            Phase::Requested {
                seq,
                scope,
                reason,
                at_s,
            } => {
                if now_s - at_s > self.cfg.plan_timeout_s {
                    tracing::warn!(plan = seq, ?scope, ?reason, "no answer: asking again");
                    self.request(scope, PlanReason::Timeout, now_s, out);
                }
            }
            Phase::Following {
                seq,
                kind,
                goals,
                idx,
                leg_start_s,
                leg_budget_s,
                from,
            } => self.drive(seq, kind, &goals, idx, leg_start_s, leg_budget_s, from, out),
            Phase::Settling {
                seq,
                kind,
                since_s,
                reached,
            } => {
                if self.map_stamp_s >= since_s {
                    self.after_move(seq, kind, reached, now_s, out);
                }
            }
            Phase::Halted { .. } | Phase::Stopped { .. } => {
                if now_s - self.last_halt_stop_s >= HALT_STOP_PERIOD_S {
                    self.last_halt_stop_s = now_s;
                    out.push(Command::stop());
                }
            }
            Phase::Complete => {}
        }
    }

    /// One control period of following: arrive, give up on the leg, or command a velocity.
    #[allow(clippy::too_many_arguments)]
    fn drive(
        &mut self,
        seq: u64,
        kind: PathKind,
        goals: &[Isometry2<f64>],
        idx: usize,
        leg_start_s: f64,
        leg_budget_s: f64,
        from: Vector2<f64>,
        out: &mut Vec<Command>,
    ) {
        let Some(o) = self.odom.clone() else { return };
        let Some(goal) = goals.get(idx).copied() else {
            // Nothing left to drive to (an empty plan): the move is over, unreached.
            out.push(Command::stop());
            self.settle(seq, kind, false);
            return;
        };
        let cfg = &self.cfg;
        let pose = o.map_from_robot;
        let d = (goal.translation.vector - pose.translation.vector).norm();
        let dpsi = shortest_yaw_diff(pose.rotation.angle(), goal.rotation.angle()).abs();
        let at_rest = o.linear_mps.norm() < AT_REST_MPS && o.angular_radps.abs() < AT_REST_RADPS;
        let now = self.sim_time_s();
        if d < cfg.goal_tolerance_m && dpsi < cfg.yaw_tolerance_rad && at_rest {
            if let Some(next) = goals.get(idx + 1) {
                self.phase = Phase::Following {
                    seq,
                    kind,
                    goals: goals.to_vec(),
                    idx: idx + 1,
                    leg_start_s: now,
                    leg_budget_s: self.leg_budget_s(&pose, next),
                    from: goal.translation.vector,
                };
            } else {
                out.push(Command::stop());
                self.settle(seq, kind, true);
            }
        } else if now - leg_start_s > leg_budget_s {
            tracing::warn!(
                plan = seq,
                distance_m = d,
                "goal not reached in time: unreachable"
            );
            out.push(Command::stop());
            self.settle(seq, kind, false);
        } else {
            let (v, w) = control(
                &cfg.profile,
                &pose,
                o.angular_radps,
                &from,
                &goal,
                self.period_s,
                cfg.goal_tolerance_m,
                cfg.yaw_tolerance_rad,
            );
            out.push(Command::Velocity {
                linear_mps: v,
                angular_radps: w,
            });
        }
    }

    /// The move of plan `seq` is over and the map has caught up: count it, ask for the next plan.
    fn after_move(
        &mut self,
        seq: u64,
        kind: PathKind,
        reached: bool,
        now_s: f64,
        out: &mut Vec<Command>,
    ) {
        let newly = self.map_known.saturating_sub(self.known_at_decision);
        self.known_at_decision = self.map_known;
        if kind == PathKind::Home {
            if reached {
                tracing::info!(plan = seq, "back at the start");
                self.home_attempts = 0;
                self.phase = Phase::Complete;
                tracing::info!(sim_time_s = self.sim_time_s(), "exploration complete");
            } else {
                self.home_attempts += 1;
                self.go_home_or_finish(now_s, out);
            }
            return;
        }
        if kind == PathKind::Local {
            self.stuck.record_move(newly);
        }
        tracing::debug!(
            plan = seq,
            newly,
            stuck = self.stuck.in_a_row(),
            "move done"
        );
        if self.stuck.is_stuck(self.cfg.stuck_threshold) {
            self.stuck.reset();
            self.request(PlanScope::Global, PlanReason::Stuck, now_s, out);
        } else {
            let reason = if reached {
                PlanReason::GoalReached
            } else {
                PlanReason::GoalUnreachable
            };
            self.request(PlanScope::Local, reason, now_s, out);
        }
    }

    fn settle(&mut self, seq: u64, kind: PathKind, reached: bool) {
        self.phase = Phase::Settling {
            seq,
            kind,
            since_s: self.sim_time_s(),
            reached,
        };
    }

    fn request(
        &mut self,
        scope: PlanScope,
        reason: PlanReason,
        now_s: f64,
        out: &mut Vec<Command>,
    ) {
        let seq = self.next_seq;
        self.next_seq += 1;
        tracing::debug!(plan = seq, ?scope, ?reason, "plan requested");
        out.push(Command::Request {
            plan_seq: seq,
            scope,
            reason,
            goal: if scope == PlanScope::Home {
                self.home
            } else {
                None
            },
        });
        self.phase = Phase::Requested {
            seq,
            scope,
            reason,
            at_s: now_s,
        };
    }

    /// Sim seconds a leg from `a` to `b` may take before it counts as unreachable.
    fn leg_budget_s(&self, a: &Isometry2<f64>, b: &Isometry2<f64>) -> f64 {
        self.cfg.move_timeout_factor * ramp_time_s(&self.cfg.profile, a, b) + 2.0
    }

    fn follow(&mut self, seq: u64, kind: PathKind, goals: Vec<Isometry2<f64>>) {
        let start = self
            .odom
            .as_ref()
            .map_or(Isometry2::identity(), |o| o.map_from_robot);
        let budget = goals.first().map_or(0.0, |g| self.leg_budget_s(&start, g));
        self.phase = Phase::Following {
            seq,
            kind,
            goals,
            idx: 0,
            leg_start_s: self.sim_time_s(),
            leg_budget_s: budget,
            from: start.translation.vector,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_core::motion::RobotProfile;
    use vantage_msgs::{frames, Header, Stamp};

    fn cfg() -> TrackerConfig {
        TrackerConfig {
            goal_tolerance_m: 0.05,
            yaw_tolerance_rad: 0.05,
            stuck_threshold: 2,
            plan_timeout_s: 3.0,
            move_timeout_factor: 3.0,
            wait_for: vec!["mapper".into(), "gain".into()],
            wait_for_timeout_s: 60.0,
            startup_grace_s: 1.0,
            status_period_s: 0.5,
            heartbeat_timeout_s: 0.0,
            autostart: true,
            return_to_start: false,
            home: None,
            profile: RobotProfile::paper(),
        }
    }

    fn odom(x: f64, y: f64, yaw: f64, t: f64, moving: bool) -> Event {
        Event::Odometry(Odometry {
            header: Header::new("r", 0, Stamp::sim(t), frames::MAP),
            child_frame_id: frames::BASE_LINK.into(),
            map_from_robot: Isometry2::new(Vector2::new(x, y), yaw),
            linear_mps: if moving {
                Vector2::new(0.5, 0.0)
            } else {
                Vector2::zeros()
            },
            angular_radps: 0.0,
        })
    }

    fn map(known: usize, t: f64) -> Event {
        Event::Map {
            known_cells: known,
            stamp_s: t,
        }
    }

    fn requests(cmds: &[Command]) -> Vec<(u64, PlanScope, PlanReason)> {
        cmds.iter()
            .filter_map(|c| match c {
                Command::Request {
                    plan_seq,
                    scope,
                    reason,
                    ..
                } => Some((*plan_seq, *scope, *reason)),
                _ => None,
            })
            .collect()
    }

    /// A tracker that has asked for plan 1 (local, start) at wall second 2.
    fn started() -> TrackerMachine {
        let mut m = TrackerMachine::new(cfg(), 0.0);
        assert_eq!(m.step(Event::Tick, 0.0), vec![Command::CheckServices]);
        // Only one of two services alive: still waiting; no second check within the period.
        assert!(m
            .step(Event::ServicesAlive(vec!["mapper".into()]), 0.1)
            .is_empty());
        assert!(matches!(m.phase(), Phase::WaitServices { .. }));
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        assert_eq!(
            m.phase(),
            &Phase::Grace {
                until_s: 1.5,
                reason: PlanReason::Start
            }
        );
        // Grace over, but no odometry or map yet: nothing.
        assert!(m.step(Event::Tick, 1.6).is_empty());
        m.step(odom(1.0, 1.0, 0.0, 0.0, false), 1.7);
        let cmds = m.step(map(100, 0.0), 2.0);
        assert_eq!(
            requests(&cmds),
            vec![(1, PlanScope::Local, PlanReason::Start)]
        );
        m
    }

    /// Drives `m` to the goal of its current leg and lets it settle with `known` cells mapped.
    fn arrive(
        m: &mut TrackerMachine,
        x: f64,
        y: f64,
        yaw: f64,
        t: f64,
        known: usize,
    ) -> Vec<Command> {
        let cmds = m.step(odom(x, y, yaw, t, false), 10.0);
        assert!(cmds.contains(&Command::stop()), "{cmds:?}");
        assert!(matches!(m.phase(), Phase::Settling { reached: true, .. }));
        // A map older than the arrival does not end the settling.
        assert!(m.step(map(known, t - 0.5), 10.1).is_empty());
        m.step(map(known, t), 10.2)
    }

    #[test]
    fn it_waits_for_its_services_and_then_asks_for_a_first_plan() {
        let m = started();
        assert!(matches!(m.phase(), Phase::Requested { seq: 1, .. }));
    }

    #[test]
    fn missing_services_are_waited_for_only_until_the_timeout() {
        let mut m = TrackerMachine::new(cfg(), 0.0);
        m.step(Event::ServicesAlive(vec![]), 30.0);
        assert!(matches!(m.phase(), Phase::WaitServices { .. }));
        m.step(Event::ServicesAlive(vec![]), 61.0);
        assert_eq!(
            m.phase(),
            &Phase::Grace {
                until_s: 62.0,
                reason: PlanReason::Start
            }
        );
    }

    #[test]
    fn a_view_is_driven_to_and_arrival_asks_for_the_next_local_plan() {
        let mut m = started();
        // An answer to another plan is ignored.
        let goal = Isometry2::new(Vector2::new(3.0, 1.0), 0.0);
        m.step(
            Event::NextBestView {
                plan_seq: 7,
                map_from_goal: goal,
            },
            2.1,
        );
        assert!(matches!(m.phase(), Phase::Requested { seq: 1, .. }));
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: goal,
            },
            2.1,
        );
        // Driving: a velocity towards the goal (+x), within the limits.
        let cmds = m.step(odom(1.5, 1.0, 0.0, 1.0, true), 2.2);
        match cmds.as_slice() {
            [Command::Velocity { linear_mps, .. }] => {
                assert!(linear_mps.x > 0.0 && linear_mps.norm() <= 1.0 + 1e-9)
            }
            other => panic!("expected one velocity, got {other:?}"),
        }
        assert_eq!(m.status().1, TrackState::Following);
        let cmds = arrive(&mut m, 3.0, 1.0, 0.0, 3.0, 150);
        assert_eq!(
            requests(&cmds),
            vec![(2, PlanScope::Local, PlanReason::GoalReached)]
        );
        assert_eq!(m.status().3, 0, "the move revealed cells: not stuck");
    }

    #[test]
    fn moves_that_reveal_nothing_make_the_next_plan_global() {
        let mut m = started();
        // Back and forth between (2, 1) and the start (1, 1); the map never grows.
        for (plan, x, t) in [(1u64, 2.0, 1.0), (2, 1.0, 2.0)] {
            let goal = Isometry2::new(Vector2::new(x, 1.0), 0.0);
            m.step(
                Event::NextBestView {
                    plan_seq: plan,
                    map_from_goal: goal,
                },
                3.0,
            );
            assert!(
                matches!(m.phase(), Phase::Following { .. }),
                "{:?}",
                m.phase()
            );
            let cmds = arrive(&mut m, x, 1.0, 0.0, t, 100);
            let want = if plan == 1 {
                (2, PlanScope::Local, PlanReason::GoalReached)
            } else {
                (3, PlanScope::Global, PlanReason::Stuck)
            };
            assert_eq!(requests(&cmds), vec![want]);
        }
        assert_eq!(m.status().3, 2);
    }

    #[test]
    fn an_unanswered_request_is_repeated_with_a_new_seq() {
        let mut m = started();
        assert!(requests(&m.step(Event::Tick, 4.9)).is_empty());
        assert_eq!(
            requests(&m.step(Event::Tick, 5.1)),
            vec![(2, PlanScope::Local, PlanReason::Timeout)]
        );
        // The late answer to plan 1 is ignored.
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: Isometry2::identity(),
            },
            5.2,
        );
        assert!(matches!(m.phase(), Phase::Requested { seq: 2, .. }));
    }

    #[test]
    fn a_leg_that_overruns_its_budget_is_unreachable() {
        let mut m = started();
        let goal = Isometry2::new(Vector2::new(2.0, 1.0), 0.0);
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: goal,
            },
            2.1,
        );
        let budget = match m.phase() {
            Phase::Following { leg_budget_s, .. } => *leg_budget_s,
            other => panic!("{other:?}"),
        };
        let cmds = m.step(odom(1.2, 1.0, 0.0, budget + 0.1, false), 3.0);
        assert_eq!(cmds, vec![Command::stop()]);
        assert!(matches!(m.phase(), Phase::Settling { reached: false, .. }));
        let cmds = m.step(map(120, budget + 0.1), 3.1);
        assert_eq!(
            requests(&cmds),
            vec![(2, PlanScope::Local, PlanReason::GoalUnreachable)]
        );
    }

    #[test]
    fn a_global_path_is_followed_pose_by_pose_and_an_empty_one_completes() {
        let mut m = started();
        // Time out into a global request is not needed: answer plan 1 with a global path.
        let a = Isometry2::new(Vector2::new(2.0, 1.0), 0.0);
        let b = Isometry2::new(Vector2::new(2.0, 3.0), 1.5);
        m.step(
            Event::GlobalPath {
                plan_seq: 1,
                kind: PathKind::GlobalFrontier,
                poses: vec![a, b],
            },
            2.1,
        );
        let cmds = m.step(odom(2.0, 1.0, 0.0, 1.0, false), 2.2);
        assert!(requests(&cmds).is_empty());
        match m.phase() {
            Phase::Following { idx, from, .. } => {
                assert_eq!(*idx, 1);
                assert_eq!(*from, a.translation.vector);
            }
            other => panic!("{other:?}"),
        }
        let cmds = arrive(&mut m, 2.0, 3.0, 1.5, 2.0, 100);
        // Global moves never count as stuck.
        assert_eq!(
            requests(&cmds),
            vec![(2, PlanScope::Local, PlanReason::GoalReached)]
        );
        assert_eq!(m.status().3, 0);
        let cmds = m.step(
            Event::GlobalPath {
                plan_seq: 2,
                kind: PathKind::GlobalFrontier,
                poses: vec![],
            },
            11.0,
        );
        assert_eq!(cmds, vec![Command::stop()]);
        assert!(m.is_complete());
        assert!(m.step(Event::Tick, 100.0).is_empty());
    }

    #[test]
    fn after_a_stuck_global_plan_the_count_starts_afresh() {
        let mut m = started();
        for (plan, x, t) in [(1u64, 2.0, 1.0), (2, 1.0, 2.0)] {
            m.step(
                Event::NextBestView {
                    plan_seq: plan,
                    map_from_goal: Isometry2::new(Vector2::new(x, 1.0), 0.0),
                },
                3.0,
            );
            arrive(&mut m, x, 1.0, 0.0, t, 100);
        }
        // Plan 3 is the global request (stuck). The count was reset when it was asked for, so
        // the status no longer says stuck while it waits.
        assert!(matches!(
            m.phase(),
            Phase::Requested {
                seq: 3,
                scope: PlanScope::Global,
                ..
            }
        ));
        assert_eq!(m.status().1, TrackState::Idle);
        // A path for another plan is ignored; the one for plan 3 is followed.
        let goal = Isometry2::new(Vector2::new(2.0, 1.0), 0.0);
        m.step(
            Event::GlobalPath {
                plan_seq: 9,
                kind: PathKind::GlobalFrontier,
                poses: vec![goal],
            },
            4.0,
        );
        assert!(matches!(m.phase(), Phase::Requested { seq: 3, .. }));
        m.step(
            Event::GlobalPath {
                plan_seq: 3,
                kind: PathKind::GlobalFrontier,
                poses: vec![goal],
            },
            4.0,
        );
        let cmds = arrive(&mut m, 2.0, 1.0, 0.0, 3.0, 100);
        assert_eq!(
            requests(&cmds),
            vec![(4, PlanScope::Local, PlanReason::GoalReached)]
        );
        // One more zero-gain local move is the first of a new count, not a second global plan.
        m.step(
            Event::NextBestView {
                plan_seq: 4,
                map_from_goal: Isometry2::new(Vector2::new(1.0, 1.0), 0.0),
            },
            11.0,
        );
        let cmds = arrive(&mut m, 1.0, 1.0, 0.0, 4.0, 100);
        assert_eq!(
            requests(&cmds),
            vec![(5, PlanScope::Local, PlanReason::GoalReached)]
        );
        assert_eq!(m.status().1, TrackState::Stuck, "one stuck move in a row");
        assert_eq!(m.status().3, 3);
    }

    #[test]
    fn the_status_reports_the_distance_to_the_goal_while_following() {
        let mut m = started();
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: Isometry2::new(Vector2::new(4.0, 5.0), 0.0),
            },
            2.1,
        );
        let (seq, state, d, _) = m.status();
        assert_eq!((seq, state), (1, TrackState::Following));
        assert!((d - 5.0).abs() < 1e-9, "{d}");
    }

    fn moving(cmds: &[Command]) -> bool {
        cmds.iter().any(|c| {
            matches!(c, Command::Velocity { linear_mps, angular_radps }
                if linear_mps.norm() > 0.0 || angular_radps.abs() > 0.0)
        })
    }

    #[test]
    fn a_silent_service_halts_the_robot_until_it_is_heard_again() {
        let mut c = cfg();
        c.heartbeat_timeout_s = 1.0;
        let mut m = TrackerMachine::new(c, 0.0);
        m.step(Event::Tick, 0.0);
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        let beat = |m: &mut TrackerMachine, s: &str, t: f64| {
            m.step(
                Event::Heartbeat {
                    service: s.to_string(),
                },
                t,
            )
        };
        beat(&mut m, "mapper", 1.5);
        beat(&mut m, "gain", 1.5);
        m.step(odom(1.0, 1.0, 0.0, 0.0, false), 1.6);
        let cmds = m.step(map(100, 0.0), 1.6);
        assert_eq!(
            requests(&cmds),
            vec![(1, PlanScope::Local, PlanReason::Start)]
        );
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: Isometry2::new(Vector2::new(3.0, 1.0), 0.0),
            },
            1.7,
        );
        assert!(moving(&m.step(odom(1.2, 1.0, 0.0, 0.5, true), 1.8)));
        // The mapper keeps beating, the gain service (a planner) falls silent after 1.5.
        beat(&mut m, "mapper", 2.4);
        assert!(moving(&m.step(odom(1.3, 1.0, 0.0, 0.6, true), 2.45)));
        let cmds = m.step(odom(1.4, 1.0, 0.0, 0.7, true), 2.6);
        assert_eq!(cmds, vec![Command::stop()], "halt at once");
        assert_eq!(
            m.phase(),
            &Phase::Halted {
                since_s: 2.6,
                silent: vec!["gain".into()]
            }
        );
        // Held still while halted: zero velocity every HALT_STOP_PERIOD_S, nothing else.
        assert!(m.step(Event::Tick, 2.62).is_empty());
        assert_eq!(m.step(Event::Tick, 2.7), vec![Command::stop()]);
        let cmds = m.step(odom(1.45, 1.0, 0.0, 0.8, true), 2.8);
        assert_eq!(cmds, vec![Command::stop()]);
        // A late answer to the given-up plan does not move it.
        let cmds = m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: Isometry2::new(Vector2::new(3.0, 1.0), 0.0),
            },
            2.81,
        );
        assert!(!moving(&cmds));
        // Heard again: a new local plan.
        beat(&mut m, "mapper", 2.9);
        let cmds = beat(&mut m, "gain", 3.0);
        assert_eq!(
            requests(&cmds),
            vec![(2, PlanScope::Local, PlanReason::Start)]
        );
    }

    fn explore(command: ExploreCommand, request_id: u64) -> Event {
        Event::Explore {
            request_id,
            command,
        }
    }

    fn velocities(cmds: &[Command]) -> Vec<(Vector2<f64>, f64)> {
        cmds.iter()
            .filter_map(|c| match c {
                Command::Velocity {
                    linear_mps,
                    angular_radps,
                } => Some((*linear_mps, *angular_radps)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_stop_request_holds_the_robot_mid_move_and_resume_asks_a_new_plan() {
        let mut m = started();
        let goal = Isometry2::new(Vector2::new(3.0, 1.0), 0.0);
        m.step(
            Event::NextBestView {
                plan_seq: 1,
                map_from_goal: goal,
            },
            2.1,
        );
        let driving = m.step(odom(1.5, 1.0, 0.0, 0.5, true), 2.2);
        assert!(
            velocities(&driving).iter().any(|(v, _)| v.norm() > 0.0),
            "{driving:?}"
        );
        assert_eq!(m.exploration(), Exploration::Exploring);
        let cmds = m.step(explore(ExploreCommand::Stop, 41), 2.3);
        assert_eq!(cmds, vec![Command::stop()]);
        assert_eq!(m.exploration(), Exploration::Stopped);
        assert_eq!(m.last_request_id(), 41);
        // Held: only zero velocities, no plan, whatever arrives (the old plan's answer too).
        for k in 0..40 {
            let t = 2.4 + 0.05 * k as f64;
            let mut cmds = m.step(odom(1.5, 1.0, 0.0, 0.5 + 0.05 * k as f64, false), t);
            cmds.extend(m.step(
                Event::NextBestView {
                    plan_seq: 1,
                    map_from_goal: goal,
                },
                t,
            ));
            assert!(requests(&cmds).is_empty(), "{cmds:?}");
            assert!(velocities(&cmds)
                .iter()
                .all(|(v, w)| v.norm() == 0.0 && *w == 0.0));
        }
        let zeros = m.step(Event::Tick, 10.0);
        assert_eq!(zeros, vec![Command::stop()], "the hold repeats its zero");
        // A second stop and a start while stopped of the wrong kind change nothing else.
        assert!(requests(&m.step(explore(ExploreCommand::Stop, 42), 10.01)).is_empty());
        let cmds = m.step(explore(ExploreCommand::Resume, 43), 10.1);
        assert_eq!(
            requests(&cmds),
            vec![(2, PlanScope::Local, PlanReason::Manual)]
        );
        assert_eq!(m.exploration(), Exploration::Exploring);
        assert_eq!(m.last_request_id(), 43);
        // Resume while running is a no-op.
        assert!(m.step(explore(ExploreCommand::Resume, 44), 10.2).is_empty());
        assert!(matches!(m.phase(), Phase::Requested { seq: 2, .. }));
    }

    #[test]
    fn a_late_copy_of_a_resume_does_not_undo_a_newer_stop_and_only_a_home_request_drives_home() {
        let mut m = started();
        m.step(explore(ExploreCommand::Stop, 45), 2.1);
        m.step(explore(ExploreCommand::Resume, 46), 2.2);
        assert_eq!(m.exploration(), Exploration::Exploring);
        m.step(explore(ExploreCommand::Stop, 47), 2.3);
        // The sender of 46 resends it: acted on once already, so the robot stays stopped.
        let cmds = m.step(explore(ExploreCommand::Resume, 46), 2.4);
        assert!(requests(&cmds).is_empty(), "{cmds:?}");
        assert_eq!(m.exploration(), Exploration::Stopped);
        assert_eq!(m.last_request_id(), 46, "still echoed");
        // An answer to a global request that calls itself Home is driven as a frontier path.
        let cmds = m.step(explore(ExploreCommand::Resume, 48), 2.5);
        let (seq, _, _) = requests(&cmds)[0];
        let goal = Isometry2::new(Vector2::new(3.0, 1.0), 0.0);
        m.step(
            Event::GlobalPath {
                plan_seq: seq,
                kind: PathKind::Home,
                poses: vec![goal],
            },
            2.6,
        );
        assert_eq!(m.exploration(), Exploration::Global);
        assert!(matches!(
            m.phase(),
            Phase::Following {
                kind: PathKind::GlobalFrontier,
                ..
            }
        ));
    }

    #[test]
    fn without_autostart_it_waits_for_a_start_request() {
        let mut c = cfg();
        c.autostart = false;
        let mut m = TrackerMachine::new(c, 0.0);
        m.step(odom(1.0, 1.0, 0.0, 0.0, false), 0.1);
        m.step(map(100, 0.0), 0.2);
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        assert_eq!(m.phase(), &Phase::Waiting);
        assert_eq!(m.exploration(), Exploration::Waiting);
        for t in [1.0, 5.0, 100.0] {
            assert!(
                m.step(Event::Tick, t).is_empty(),
                "nothing before the start"
            );
        }
        // A stop while waiting keeps it waiting.
        assert!(m.step(explore(ExploreCommand::Stop, 1), 100.1).is_empty());
        let cmds = m.step(explore(ExploreCommand::Start, 2), 101.0);
        assert_eq!(
            requests(&cmds),
            vec![(1, PlanScope::Local, PlanReason::Manual)]
        );
        assert_eq!(m.home().map(|h| h.translation.x), Some(1.0));
        // A start that comes before the services are up is remembered.
        let mut c = cfg();
        c.autostart = false;
        let mut m = TrackerMachine::new(c, 0.0);
        m.step(explore(ExploreCommand::Start, 3), 0.1);
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        assert!(matches!(m.phase(), Phase::Grace { .. }));
    }

    /// A tracker with `return_to_start` that has explored to (4, 1) and hears there is no frontier
    /// left: it asks for the way home (plan 2) and returns the request's commands.
    fn no_frontier_left_away_from_home() -> (TrackerMachine, Vec<Command>) {
        let mut c = cfg();
        c.return_to_start = true;
        let mut m = TrackerMachine::new(c, 0.0);
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        m.step(odom(1.0, 1.0, 0.5, 0.0, false), 1.6);
        let cmds = m.step(map(100, 0.0), 2.0);
        assert_eq!(
            requests(&cmds),
            vec![(1, PlanScope::Local, PlanReason::Start)]
        );
        m.step(odom(4.0, 1.0, 0.0, 9.0, false), 2.1);
        let cmds = m.step(
            Event::GlobalPath {
                plan_seq: 1,
                kind: PathKind::GlobalFrontier,
                poses: vec![],
            },
            2.2,
        );
        (m, cmds)
    }

    #[test]
    fn with_return_to_start_it_drives_home_before_it_completes() {
        let (mut m, cmds) = no_frontier_left_away_from_home();
        assert!(cmds.contains(&Command::stop()));
        let home = Isometry2::new(Vector2::new(1.0, 1.0), 0.5);
        assert!(
            cmds.contains(&Command::Request {
                plan_seq: 2,
                scope: PlanScope::Home,
                reason: PlanReason::ReturnToStart,
                goal: Some(home),
            }),
            "{cmds:?}"
        );
        assert!(!m.is_complete());
        assert_eq!(m.exploration(), Exploration::Returning);
        // A stop on the way home, then resume: it asks for the way home again, not a view.
        m.step(explore(ExploreCommand::Stop, 5), 2.3);
        assert_eq!(m.exploration(), Exploration::Stopped);
        let cmds = m.step(explore(ExploreCommand::Resume, 6), 2.4);
        assert_eq!(
            requests(&cmds),
            vec![(3, PlanScope::Home, PlanReason::ReturnToStart)]
        );
        m.step(
            Event::GlobalPath {
                plan_seq: 3,
                kind: PathKind::Home,
                poses: vec![home],
            },
            2.5,
        );
        assert_eq!(m.exploration(), Exploration::Returning);
        let cmds = arrive(&mut m, 1.0, 1.0, 0.5, 20.0, 100);
        assert!(requests(&cmds).is_empty(), "{cmds:?}");
        assert!(m.is_complete());
        assert_eq!(m.exploration(), Exploration::Complete);
    }

    #[test]
    fn no_way_home_or_failed_tries_end_the_exploration_where_the_robot_is() {
        let (mut m, _) = no_frontier_left_away_from_home();
        m.step(
            Event::GlobalPath {
                plan_seq: 2,
                kind: PathKind::Home,
                poses: vec![],
            },
            2.3,
        );
        assert!(m.is_complete(), "{:?}", m.phase());
        // Tries that end short of home count; after HOME_ATTEMPTS the exploration ends.
        let (mut m, _) = no_frontier_left_away_from_home();
        let far = Isometry2::new(Vector2::new(1.0, 1.0), 0.5);
        for attempt in 0..HOME_ATTEMPTS {
            let seq = 2 + u64::from(attempt);
            assert!(
                matches!(m.phase(), Phase::Requested { seq: s, scope: PlanScope::Home, .. } if *s == seq),
                "{:?}",
                m.phase()
            );
            m.step(
                Event::GlobalPath {
                    plan_seq: seq,
                    kind: PathKind::Home,
                    poses: vec![far],
                },
                3.0,
            );
            // The leg overruns its budget where it stands: unreachable.
            m.step(
                odom(4.0, 1.0, 0.0, 9.0 + 100.0 * f64::from(attempt + 1), false),
                4.0,
            );
            assert!(
                matches!(m.phase(), Phase::Settling { reached: false, .. }),
                "{:?}",
                m.phase()
            );
            m.step(map(100, 9.0 + 100.0 * f64::from(attempt + 1)), 4.1);
        }
        assert!(m.is_complete(), "{:?}", m.phase());
        // Already home when the frontiers run out: complete at once.
        let mut c = cfg();
        c.return_to_start = true;
        let mut m = TrackerMachine::new(c, 0.0);
        m.step(
            Event::ServicesAlive(vec!["mapper".into(), "gain".into()]),
            0.5,
        );
        m.step(odom(1.0, 1.0, 0.5, 0.0, false), 1.6);
        m.step(map(100, 0.0), 2.0);
        let cmds = m.step(
            Event::GlobalPath {
                plan_seq: 1,
                kind: PathKind::GlobalFrontier,
                poses: vec![],
            },
            2.2,
        );
        assert!(requests(&cmds).is_empty());
        assert!(m.is_complete());
    }
}

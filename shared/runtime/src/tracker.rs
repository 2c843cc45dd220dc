//! The tracker: asks for plans, follows the chosen view or the global path with a velocity
//! controller within the robot's limits, counts stuck moves and reports its state.
//!
//! Cycle: request (`plan_request`, a new `plan_seq` each time) → answer (`next_best_view` or
//! `global_path` with that seq) → follow each pose in turn, rest to rest (translation and rotation
//! together, each on a `sqrt(2·a·d)` braking profile) → settle: wait for a map at least as new as the
//! arrival, count the move as stuck when it revealed no cell → next request. `stuck_threshold`
//! stuck moves in a row make the next request global (reason `Stuck`); a move that overruns
//! `move_timeout_factor` × its ramp time counts as unreachable; an unanswered request is repeated
//! after `plan_timeout_s` (wall) with a new seq. An empty global path ends the exploration.
//!
//! Before the first request it waits until the services in `wait_for` are alive (liveliness tokens),
//! then `startup_grace_s`, so no request is lost to a subscriber that is not there yet.

use std::time::{Duration, Instant};

use nalgebra::{Isometry2, Rotation2, Vector2};
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::{shortest_yaw_diff, RobotProfile, VelocityRamp};
use vantage_msgs::{
    frames, topics, Header, Odometry, PathKind, PlanReason, PlanRequest, PlanScope, Stamp,
    TrackState, TrackerStatus, Twist,
};

use crate::convert::{known_cells, xy_yaw};
use crate::settings::{positive, robot_profile, section};
use crate::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    goal_tolerance_m: f64,
    yaw_tolerance_rad: f64,
    stuck_threshold: u32,
    plan_timeout_s: f64,
    move_timeout_factor: f64,
    wait_for: Vec<String>,
    wait_for_timeout_s: f64,
    startup_grace_s: f64,
    status_period_s: f64,
}

/// `[tracker]`, validated.
#[derive(Debug, Clone)]
pub struct TrackerConfig {
    /// Position tolerance at a goal, metres.
    pub goal_tolerance_m: f64,
    /// Heading tolerance at a goal, radians.
    pub yaw_tolerance_rad: f64,
    /// Stuck moves in a row before a global plan.
    pub stuck_threshold: u32,
    /// Wall seconds before an unanswered request is repeated.
    pub plan_timeout_s: f64,
    /// A move may take this many times its ramp time (+ 2 s) before it counts as unreachable.
    pub move_timeout_factor: f64,
    /// Services that must be alive before the first request.
    pub wait_for: Vec<String>,
    /// Wall seconds to wait for them before starting anyway.
    pub wait_for_timeout_s: f64,
    /// Wall seconds after they are alive before the first request.
    pub startup_grace_s: f64,
    /// Wall seconds between status reports.
    pub status_period_s: f64,
    /// Limits.
    pub profile: RobotProfile,
}

impl TrackerConfig {
    /// Reads and checks `[tracker]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "tracker")?;
        for (i, w) in r.wait_for.iter().enumerate() {
            if !crate::ALL_SERVICES.contains(&w.as_str()) {
                return Err(RuntimeError::config(
                    format!("tracker.wait_for[{i}]"),
                    format!(
                        "unknown service {w:?} (known: {})",
                        crate::ALL_SERVICES.join(", ")
                    ),
                ));
            }
        }
        if r.stuck_threshold == 0 {
            return Err(RuntimeError::config(
                "tracker.stuck_threshold",
                "must be ≥ 1",
            ));
        }
        if !(r.startup_grace_s >= 0.0 && r.startup_grace_s.is_finite()) {
            return Err(RuntimeError::config(
                "tracker.startup_grace_s",
                "must be ≥ 0",
            ));
        }
        Ok(Self {
            goal_tolerance_m: positive("tracker.goal_tolerance_m", r.goal_tolerance_m)?,
            yaw_tolerance_rad: positive("tracker.yaw_tolerance_rad", r.yaw_tolerance_rad)?,
            stuck_threshold: r.stuck_threshold,
            plan_timeout_s: positive("tracker.plan_timeout_s", r.plan_timeout_s)?,
            move_timeout_factor: positive("tracker.move_timeout_factor", r.move_timeout_factor)?,
            wait_for: r.wait_for,
            wait_for_timeout_s: positive("tracker.wait_for_timeout_s", r.wait_for_timeout_s)?,
            startup_grace_s: r.startup_grace_s,
            status_period_s: positive("tracker.status_period_s", r.status_period_s)?,
            profile: robot_profile(s)?,
        })
    }
}

/// The velocity command (base frame) that drives `pose` from `from` along the straight line to
/// `goal` within the profile's limits. `period_s` is the control period: speeds never overshoot
/// within one period, and the base-frame command is rotated for the yaw the robot will have while
/// it applies it (`yaw_rate_radps` × 1.5 periods ahead), so turning while driving stays on the line.
/// A cross-track error is pulled back at 5 /s.
#[allow(clippy::too_many_arguments)]
pub fn control(
    p: &RobotProfile,
    pose: &Isometry2<f64>,
    yaw_rate_radps: f64,
    from: &Vector2<f64>,
    goal: &Isometry2<f64>,
    period_s: f64,
    tol_m: f64,
    tol_rad: f64,
) -> (Vector2<f64>, f64) {
    let here = pose.translation.vector;
    let e = goal.translation.vector - here;
    let d = e.norm();
    let speed = if d < tol_m * 0.5 {
        0.0
    } else {
        p.max_speed_mps
            .min(0.9 * (2.0 * p.max_accel_mps2 * d).sqrt())
            .min(d / (2.0 * period_s))
    };
    let mut v_map = if d > 0.0 {
        e * (speed / d)
    } else {
        Vector2::zeros()
    };
    let line = goal.translation.vector - from;
    if line.norm() > 1e-6 && speed > 0.0 {
        let u = line / line.norm();
        let off = here - from;
        let cross = off - u * off.dot(&u);
        v_map = u * v_map.dot(&u) - cross * 5.0;
        if v_map.norm() > p.max_speed_mps {
            v_map *= p.max_speed_mps / v_map.norm();
        }
    }
    let yaw = pose.rotation.angle();
    let dpsi = shortest_yaw_diff(yaw, goal.rotation.angle());
    let w = if dpsi.abs() < tol_rad * 0.5 {
        0.0
    } else {
        dpsi.signum()
            * p.max_yaw_rate_radps
                .min(0.9 * (2.0 * p.max_yaw_accel_radps2 * dpsi.abs()).sqrt())
                .min(dpsi.abs() / (2.0 * period_s))
    };
    let yaw_ahead = yaw + yaw_rate_radps * 1.5 * period_s;
    (Rotation2::new(-yaw_ahead) * v_map, w)
}

/// Ramp time (s) of a rest-to-rest move from `a` to `b` with the profile's limits.
pub fn ramp_time_s(p: &RobotProfile, a: &Isometry2<f64>, b: &Isometry2<f64>) -> f64 {
    let pos = VelocityRamp {
        v_max: p.max_speed_mps,
        a_max: p.max_accel_mps2,
    };
    let yaw = VelocityRamp {
        v_max: p.max_yaw_rate_radps,
        a_max: p.max_yaw_accel_radps2,
    };
    let d = (b.translation.vector - a.translation.vector).norm();
    let dpsi = shortest_yaw_diff(a.rotation.angle(), b.rotation.angle()).abs();
    pos.duration(d).max(yaw.duration(dpsi))
}

#[derive(Debug, Clone)]
enum Phase {
    WaitServices {
        since: Instant,
    },
    Grace {
        until: Instant,
    },
    Ready,
    Requested {
        seq: u64,
        scope: PlanScope,
        reason: PlanReason,
        at: Instant,
    },
    Following {
        seq: u64,
        kind: PathKind,
        goals: Vec<Isometry2<f64>>,
        idx: usize,
        leg_start_s: f64,
        leg_budget_s: f64,
        from: Vector2<f64>,
    },
    Settling {
        seq: u64,
        kind: PathKind,
        since_s: f64,
        reached: bool,
    },
    Complete,
}

/// The tracker service.
pub struct Tracker {
    cfg: TrackerConfig,
}

impl Tracker {
    /// A tracker with `cfg`.
    pub fn new(cfg: TrackerConfig) -> Self {
        Self { cfg }
    }

    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        Ok(Self::new(TrackerConfig::from_settings(s)?))
    }
}

struct State {
    robot: String,
    phase: Phase,
    next_seq: u64,
    stuck: u32,
    stuck_total: u32,
    known_at_decision: usize,
    odom: Option<Odometry>,
    period_s: f64,
    map_known: usize,
    map_stamp_s: f64,
    have_map: bool,
    status_seq: u64,
    cmd_seq: u64,
    req_seq: u64,
}

impl State {
    fn now_s(&self) -> f64 {
        self.odom.as_ref().map_or(0.0, |o| o.header.stamp.time_s)
    }

    fn header(&self, seq: u64) -> Header {
        Header::new(&self.robot, seq, Stamp::sim(self.now_s()), frames::MAP)
    }

    fn goal(&self) -> Option<(u64, Isometry2<f64>)> {
        match &self.phase {
            Phase::Following {
                seq, goals, idx, ..
            } => goals.get(*idx).map(|g| (*seq, *g)),
            _ => None,
        }
    }
}

impl Service for Tracker {
    fn name(&self) -> &str {
        "tracker"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![
                topics::ODOM.name(),
                topics::MAP.name(),
                topics::NEXT_BEST_VIEW.name(),
                topics::GLOBAL_PATH.name(),
            ],
            publishes: vec![
                topics::PLAN_REQUEST.name(),
                topics::CMD_VEL.name(),
                topics::TRACKER_STATUS.name(),
            ],
            waits_for: vec![format!("services alive: {}", self.cfg.wait_for.join(", "))],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let cfg = &self.cfg;
        let p = &cfg.profile;
        let bus = &ctx.bus;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let mut maps = bus.subscriber(topics::MAP).await?;
        let mut nbvs = bus.subscriber(topics::NEXT_BEST_VIEW).await?;
        let mut paths = bus.subscriber(topics::GLOBAL_PATH).await?;
        let req_pub = bus.publisher(topics::PLAN_REQUEST).await?;
        let cmd_pub = bus.publisher(topics::CMD_VEL).await?;
        let status_pub = bus.publisher(topics::TRACKER_STATUS).await?;
        let mut st = State {
            robot: bus.robot_id().to_string(),
            phase: Phase::WaitServices {
                since: Instant::now(),
            },
            next_seq: 1,
            stuck: 0,
            stuck_total: 0,
            known_at_decision: 0,
            odom: None,
            period_s: 0.02,
            map_known: 0,
            map_stamp_s: f64::NEG_INFINITY,
            have_map: false,
            status_seq: 0,
            cmd_seq: 0,
            req_seq: 0,
        };
        let mut tick = tokio::time::interval(Duration::from_millis(20));
        let mut last_status = Instant::now();
        let mut last_alive_check = Instant::now() - Duration::from_secs(1);

        let request =
            |st: &mut State, scope: PlanScope, reason: PlanReason| -> Result<(), ServiceError> {
                let seq = st.next_seq;
                st.next_seq += 1;
                let msg = PlanRequest {
                    header: st.header(st.req_seq),
                    plan_seq: seq,
                    reason,
                    scope,
                };
                st.req_seq += 1;
                req_pub.publish(&msg)?;
                tracing::debug!(plan = seq, ?scope, ?reason, "plan requested");
                st.phase = Phase::Requested {
                    seq,
                    scope,
                    reason,
                    at: Instant::now(),
                };
                Ok(())
            };
        let stop = |st: &mut State| -> Result<(), ServiceError> {
            let h = Header::new(
                &st.robot,
                st.cmd_seq,
                Stamp::sim(st.now_s()),
                frames::BASE_LINK,
            );
            st.cmd_seq += 1;
            cmd_pub.publish(&Twist {
                header: h,
                linear_mps: Vector2::zeros(),
                angular_radps: 0.0,
            })?;
            Ok(())
        };
        let follow = |st: &mut State, seq: u64, kind: PathKind, goals: Vec<Isometry2<f64>>| {
            let start = st
                .odom
                .as_ref()
                .map_or(Isometry2::identity(), |o| o.map_from_robot);
            let budget = goals.first().map_or(0.0, |g| ramp_time_s(p, &start, g));
            st.phase = Phase::Following {
                seq,
                kind,
                goals,
                idx: 0,
                leg_start_s: st.now_s(),
                leg_budget_s: cfg.move_timeout_factor * budget + 2.0,
                from: start.translation.vector,
            };
        };

        loop {
            tokio::select! {
                o = odoms.recv() => {
                    let Some(o) = o else { break };
                    if let Some(prev) = &st.odom {
                        let dt = o.header.stamp.time_s - prev.header.stamp.time_s;
                        if dt > 1e-6 && dt < 1.0 {
                            st.period_s = 0.8 * st.period_s + 0.2 * dt;
                        }
                    }
                    st.odom = Some(o);
                }
                m = maps.recv() => {
                    let Some(m) = m else { break };
                    st.map_known = known_cells(&m);
                    st.map_stamp_s = m.header.stamp.time_s;
                    st.have_map = true;
                }
                n = nbvs.recv() => {
                    let Some(n) = n else { break };
                    if matches!(st.phase, Phase::Requested { seq, .. } if seq == n.plan_seq) {
                        tracing::debug!(plan = n.plan_seq, goal = ?xy_yaw(&n.map_from_goal), utility = n.utility_m2_per_s, "next-best view");
                        follow(&mut st, n.plan_seq, PathKind::Local, vec![n.map_from_goal]);
                    }
                }
                g = paths.recv() => {
                    let Some(g) = g else { break };
                    if matches!(st.phase, Phase::Requested { seq, .. } if seq == g.plan_seq) {
                        if g.poses.is_empty() {
                            tracing::info!(plan = g.plan_seq, sim_time_s = st.now_s(), "exploration complete: no frontier left");
                            stop(&mut st)?;
                            st.phase = Phase::Complete;
                        } else {
                            st.stuck = 0;
                            follow(&mut st, g.plan_seq, g.kind, g.poses);
                        }
                    }
                }
                _ = tick.tick() => {}
                _ = ctx.shutdown.wait() => break,
            }

            // Progress the state machine.
            match st.phase.clone() {
                Phase::WaitServices { since } => {
                    if last_alive_check.elapsed() >= Duration::from_millis(250) {
                        last_alive_check = Instant::now();
                        let alive = bus
                            .alive_services(Duration::from_millis(200))
                            .await
                            .unwrap_or_default();
                        let missing: Vec<&String> =
                            cfg.wait_for.iter().filter(|w| !alive.contains(w)).collect();
                        if missing.is_empty()
                            || since.elapsed().as_secs_f64() > cfg.wait_for_timeout_s
                        {
                            if !missing.is_empty() {
                                tracing::warn!(?missing, "services still missing: starting anyway");
                            }
                            st.phase = Phase::Grace {
                                until: Instant::now()
                                    + Duration::from_secs_f64(cfg.startup_grace_s),
                            };
                        }
                    }
                }
                Phase::Grace { until } => {
                    if Instant::now() >= until && st.odom.is_some() && st.have_map {
                        st.phase = Phase::Ready;
                        st.known_at_decision = st.map_known;
                        request(&mut st, PlanScope::Local, PlanReason::Start)?;
                    }
                }
                Phase::Ready => request(&mut st, PlanScope::Local, PlanReason::Start)?,
                Phase::Requested {
                    seq,
                    scope,
                    reason,
                    at,
                } => {
                    if at.elapsed().as_secs_f64() > cfg.plan_timeout_s {
                        tracing::warn!(plan = seq, ?scope, ?reason, "no answer: asking again");
                        request(&mut st, scope, PlanReason::Timeout)?;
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
                } => {
                    let Some(o) = st.odom.clone() else { continue };
                    let goal = goals[idx];
                    let pose = o.map_from_robot;
                    let d = (goal.translation.vector - pose.translation.vector).norm();
                    let dpsi =
                        shortest_yaw_diff(pose.rotation.angle(), goal.rotation.angle()).abs();
                    let at_rest = o.linear_mps.norm() < 0.05 && o.angular_radps.abs() < 0.1;
                    if d < cfg.goal_tolerance_m && dpsi < cfg.yaw_tolerance_rad && at_rest {
                        if idx + 1 < goals.len() {
                            let budget = ramp_time_s(p, &pose, &goals[idx + 1]);
                            st.phase = Phase::Following {
                                seq,
                                kind,
                                goals,
                                idx: idx + 1,
                                leg_start_s: st.now_s(),
                                leg_budget_s: cfg.move_timeout_factor * budget + 2.0,
                                from: goal.translation.vector,
                            };
                        } else {
                            stop(&mut st)?;
                            st.phase = Phase::Settling {
                                seq,
                                kind,
                                since_s: st.now_s(),
                                reached: true,
                            };
                        }
                    } else if st.now_s() - leg_start_s > leg_budget_s {
                        tracing::warn!(
                            plan = seq,
                            distance_m = d,
                            "goal not reached in time: unreachable"
                        );
                        stop(&mut st)?;
                        st.phase = Phase::Settling {
                            seq,
                            kind,
                            since_s: st.now_s(),
                            reached: false,
                        };
                    } else if let Some((_, g)) = st.goal() {
                        let (v, w) = control(
                            p,
                            &pose,
                            o.angular_radps,
                            &from,
                            &g,
                            st.period_s,
                            cfg.goal_tolerance_m,
                            cfg.yaw_tolerance_rad,
                        );
                        let h = Header::new(
                            &st.robot,
                            st.cmd_seq,
                            Stamp::sim(st.now_s()),
                            frames::BASE_LINK,
                        );
                        st.cmd_seq += 1;
                        cmd_pub.publish(&Twist {
                            header: h,
                            linear_mps: v,
                            angular_radps: w,
                        })?;
                    }
                }
                Phase::Settling {
                    seq,
                    kind,
                    since_s,
                    reached,
                } => {
                    if st.map_stamp_s >= since_s {
                        let newly = st.map_known.saturating_sub(st.known_at_decision);
                        st.known_at_decision = st.map_known;
                        let reason = if reached {
                            PlanReason::GoalReached
                        } else {
                            PlanReason::GoalUnreachable
                        };
                        if kind == PathKind::Local {
                            if newly == 0 {
                                st.stuck += 1;
                                st.stuck_total += 1;
                            } else {
                                st.stuck = 0;
                            }
                        }
                        tracing::debug!(plan = seq, newly, stuck = st.stuck, "move done");
                        if st.stuck >= cfg.stuck_threshold {
                            st.stuck = 0;
                            request(&mut st, PlanScope::Global, PlanReason::Stuck)?;
                        } else {
                            request(&mut st, PlanScope::Local, reason)?;
                        }
                    }
                }
                Phase::Complete => {}
            }

            if last_status.elapsed().as_secs_f64() >= cfg.status_period_s {
                last_status = Instant::now();
                let (plan_seq, state, dist) = match &st.phase {
                    Phase::Following {
                        seq, goals, idx, ..
                    } => {
                        let d = st.odom.as_ref().map_or(0.0, |o| {
                            (goals[*idx].translation.vector - o.map_from_robot.translation.vector)
                                .norm()
                        });
                        (*seq, TrackState::Following, d)
                    }
                    Phase::Settling { seq, .. } => (*seq, TrackState::Reached, 0.0),
                    Phase::Requested { seq, .. } => (
                        *seq,
                        if st.stuck > 0 {
                            TrackState::Stuck
                        } else {
                            TrackState::Idle
                        },
                        0.0,
                    ),
                    _ => (0, TrackState::Idle, 0.0),
                };
                let msg = TrackerStatus {
                    header: st.header(st.status_seq),
                    plan_seq,
                    state,
                    distance_to_goal_m: dist,
                    stuck_moves: st.stuck_total,
                };
                st.status_seq += 1;
                if let Err(e) = status_pub.publish(&msg) {
                    tracing::warn!(error = %e, "status not sent");
                }
            }
        }
        Ok(())
    }
}

//! The tracker service: asks for plans, follows the chosen view or the global path with a velocity
//! controller within the robot's limits, counts stuck moves and reports its state.
//!
//! * [`machine`] — every decision, as a pure state machine (`step(event) -> commands`), with its
//!   unit tests; the cycle is described there.
//! * [`control`] — the control law and the ramp time of a move.
//! * [`Tracker`] — the async loop: bus messages in as [`machine::Event`]s, [`machine::Command`]s
//!   out as `plan_request` / `cmd_vel`, a status report every `status_period_s`.
//!
//! Before the first request it waits until the services in `wait_for` are alive (liveliness tokens),
//! then `startup_grace_s`, so no request is lost to a subscriber that is not there yet. Afterwards
//! it listens to their heartbeats and holds the robot still while one is silent for
//! `heartbeat_timeout_s` (the machine's watchdog).

pub mod control;
pub mod machine;

use std::time::{Duration, Instant};

use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::RobotProfile;
use vantage_msgs::{frames, topics, Header, PlanRequest, Stamp, TrackerStatus, Twist};
use vantage_runtime::convert::{known_cells, xy_yaw};
use vantage_runtime::settings::{positive, robot_profile, section};
use vantage_runtime::RuntimeError;

use machine::{Command, Event, TrackerMachine};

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
    heartbeat_timeout_s: f64,
    autostart: bool,
    return_to_start: bool,
    home: Vec<Number>,
}

/// A number in the settings: TOML's, or the text of one (a list from the environment,
/// `VANTAGE_TRACKER__HOME=1.5,2,0.3`, arrives as strings).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Number {
    Value(f64),
    Text(String),
}

impl Number {
    fn value(&self) -> Option<f64> {
        match self {
            Self::Value(v) => Some(*v),
            Self::Text(t) => t.trim().parse().ok(),
        }
    }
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
    /// Wall seconds without a heartbeat from a service of `wait_for` before the robot is halted
    /// (0: never).
    pub heartbeat_timeout_s: f64,
    /// Start exploring as soon as the services are up (false: wait for a start request).
    pub autostart: bool,
    /// When no frontier is left, drive back to where the exploration started before ending.
    pub return_to_start: bool,
    /// Where the exploration started (map frame), when it is known before this tracker starts:
    /// `vantage up` passes a restarted tracker the home its predecessor reported.
    pub home: Option<nalgebra::Isometry2<f64>>,
    /// Limits.
    pub profile: RobotProfile,
}

impl TrackerConfig {
    /// Reads and checks `[tracker]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "tracker")?;
        for (i, w) in r.wait_for.iter().enumerate() {
            if !vantage_runtime::ALL_SERVICES.contains(&w.as_str()) {
                return Err(RuntimeError::config(
                    format!("tracker.wait_for[{i}]"),
                    format!(
                        "unknown service {w:?} (known: {})",
                        vantage_runtime::ALL_SERVICES.join(", ")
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
        let health_period_s: f64 = section(s, "bus.health_period_s")?;
        let t = r.heartbeat_timeout_s;
        if !(t.is_finite() && (t == 0.0 || t > 2.0 * health_period_s)) {
            return Err(RuntimeError::config(
                "tracker.heartbeat_timeout_s",
                format!("{t} must be 0 (no watchdog) or more than twice bus.health_period_s ({health_period_s} s)"),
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
            heartbeat_timeout_s: t,
            autostart: r.autostart,
            return_to_start: r.return_to_start,
            home: match r
                .home
                .iter()
                .map(Number::value)
                .collect::<Vec<_>>()
                .as_slice()
            {
                [] => None,
                [Some(x), Some(y), Some(yaw)] if [x, y, yaw].iter().all(|v| v.is_finite()) => Some(
                    nalgebra::Isometry2::new(nalgebra::Vector2::new(*x, *y), *yaw),
                ),
                _ => {
                    return Err(RuntimeError::config(
                        "tracker.home",
                        format!("{:?}: [] or [x_m, y_m, yaw_rad], finite numbers", r.home),
                    ))
                }
            },
            profile: robot_profile(s)?,
        })
    }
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

/// Sequence numbers of what the tracker publishes.
#[derive(Default)]
struct Seqs {
    request: u64,
    cmd: u64,
    status: u64,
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
                topics::MAP_DELTA.name(),
                topics::NEXT_BEST_VIEW.name(),
                topics::GLOBAL_PATH.name(),
                topics::HEALTH.name(),
                topics::EXPLORE_REQUEST.name(),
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
        let status_period = Duration::from_secs_f64(self.cfg.status_period_s);
        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let mut nbvs = bus.subscriber(topics::NEXT_BEST_VIEW).await?;
        let mut paths = bus.subscriber(topics::GLOBAL_PATH).await?;
        let mut beats = bus.subscriber(topics::HEALTH).await?;
        let mut explore = bus.subscriber(topics::EXPLORE_REQUEST).await?;
        let req_pub = bus.publisher(topics::PLAN_REQUEST).await?;
        let cmd_pub = bus.publisher(topics::CMD_VEL).await?;
        let status_pub = bus.publisher(topics::TRACKER_STATUS).await?;
        let t0 = Instant::now();
        let wall_s = || t0.elapsed().as_secs_f64();
        let mut machine = TrackerMachine::new(self.cfg, wall_s());
        let mut seqs = Seqs::default();
        let mut tick = tokio::time::interval(Duration::from_millis(20));
        let mut last_status = Instant::now();
        let mut status_due = false;
        let mut last_exploration = machine.exploration();
        let mut pending = vec![Event::Tick];
        loop {
            while let Some(event) = pending.pop() {
                for command in machine.step(event, wall_s()) {
                    let now = Stamp::sim(machine.sim_time_s());
                    match command {
                        Command::Request {
                            plan_seq,
                            scope,
                            reason,
                            goal,
                        } => {
                            req_pub.publish_or_count(&PlanRequest {
                                header: Header::new(&robot, seqs.request, now, frames::MAP),
                                plan_seq,
                                reason,
                                scope,
                                goal,
                            });
                            seqs.request += 1;
                        }
                        Command::Velocity {
                            linear_mps,
                            angular_radps,
                        } => {
                            cmd_pub.publish_or_count(&Twist {
                                header: Header::new(&robot, seqs.cmd, now, frames::BASE_LINK),
                                linear_mps,
                                angular_radps,
                            });
                            seqs.cmd += 1;
                        }
                        Command::CheckServices => {
                            let alive = bus
                                .alive_services(Duration::from_millis(200))
                                .await
                                .unwrap_or_default();
                            pending.push(Event::ServicesAlive(alive));
                        }
                    }
                }
            }
            // After an operator's request, and when the exploration changes (stopped, complete,
            // …), the status goes out at once: it acknowledges the request and ends the run.
            if status_due
                || last_status.elapsed() >= status_period
                || machine.exploration() != last_exploration
            {
                status_due = false;
                last_exploration = machine.exploration();
                last_status = Instant::now();
                let (plan_seq, state, distance_to_goal_m, stuck_moves) = machine.status();
                let msg = TrackerStatus {
                    header: Header::new(
                        &robot,
                        seqs.status,
                        Stamp::sim(machine.sim_time_s()),
                        frames::MAP,
                    ),
                    plan_seq,
                    state,
                    distance_to_goal_m,
                    stuck_moves,
                    exploration: machine.exploration(),
                    request_id: machine.last_request_id(),
                    home: machine.home(),
                };
                seqs.status += 1;
                status_pub.publish_or_count(&msg);
            }
            let event = tokio::select! {
                o = odoms.recv() => match o { Some(o) => Event::Odometry(o), None => break },
                m = maps.recv() => match m {
                    Some(m) => Event::Map { known_cells: known_cells(&m), stamp_s: m.header.stamp.time_s },
                    None => break,
                },
                n = nbvs.recv() => match n {
                    Some(n) => {
                        tracing::debug!(plan = n.plan_seq, goal = ?xy_yaw(&n.map_from_goal), utility = n.utility_m2_per_s, "next-best view");
                        Event::NextBestView { plan_seq: n.plan_seq, map_from_goal: n.map_from_goal }
                    }
                    None => break,
                },
                g = paths.recv() => match g {
                    Some(g) => Event::GlobalPath { plan_seq: g.plan_seq, kind: g.kind, poses: g.poses },
                    None => break,
                },
                h = beats.recv() => match h {
                    Some(h) => Event::Heartbeat { service: h.service },
                    None => break,
                },
                e = explore.recv() => match e {
                    Some(e) => {
                        status_due = true;
                        Event::Explore { request_id: e.request_id, command: e.command }
                    }
                    None => break,
                },
                _ = tick.tick() => Event::Tick,
                _ = ctx.shutdown.wait() => break,
            };
            pending.push(event);
        }
        // Stopping: leave the robot at rest, not on its last command (asked again a few times if
        // the transport refuses; the bridge's command timeout stops the robot in any case).
        let rest = Twist {
            header: Header::new(
                &robot,
                seqs.cmd,
                Stamp::sim(machine.sim_time_s()),
                frames::BASE_LINK,
            ),
            linear_mps: nalgebra::Vector2::zeros(),
            angular_radps: 0.0,
        };
        for attempt in 1..=3 {
            if cmd_pub.publish_or_count(&rest) {
                break;
            }
            if attempt == 3 {
                tracing::error!("zero velocity on stop not sent: the bridge's command timeout will stop the robot");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(tracker: &str) -> Result<TrackerConfig, RuntimeError> {
        let s = vantage_runtime::settings::from_toml(&format!("[tracker]\n{tracker}"))?;
        TrackerConfig::from_settings(&s)
    }

    #[test]
    fn home_is_none_three_numbers_or_their_text_and_nothing_else() {
        assert_eq!(config("").expect("defaults").home, None);
        let h = config("home = [1.5, -2, 0.25]").expect("numbers").home;
        assert_eq!(
            h,
            Some(nalgebra::Isometry2::new(
                nalgebra::Vector2::new(1.5, -2.0),
                0.25
            ))
        );
        // As a list from the environment arrives: text.
        let h = config("home = [\"1.5\", \" -2\", \"0.25\"]")
            .expect("text")
            .home;
        assert_eq!(
            h,
            Some(nalgebra::Isometry2::new(
                nalgebra::Vector2::new(1.5, -2.0),
                0.25
            ))
        );
        for bad in [
            "home = [1.0, 2.0]",
            "home = [\"x\", 1, 2]",
            "home = [1, 2, nan]",
        ] {
            let e = config(bad).expect_err(bad).to_string();
            assert!(e.contains("tracker.home"), "{bad}: {e}");
        }
    }
}

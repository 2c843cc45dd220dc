//! The progress watchdog of `vantage up`: decides, from when each stage of the pipeline was last
//! heard, whether the exploration has stopped making progress and which stage stopped answering.
//!
//! Progress is the robot moving (≥ [`MOVED_M`] or ≥ [`TURNED_RAD`] since the last progress) or a
//! plan answered (a next-best view or a global path). With none for `up.watchdog_s` wall seconds
//! (before the first progress: a longer start-up allowance, which covers the tracker's own wait
//! for the services; after a service restart: the timeout again from the restart), the run is
//! stalled; the stage named is the first, along the pipeline, that went quiet: the
//! sim bridge (odometry), the mapper (map), the tracker (plan requests), then for the pending
//! request the cropper (local map), the sampler (candidates) and the gain service (next-best view),
//! or the frontier planner (global path). A service whose heartbeat stopped (hung, or cut off) is
//! named before all of these: the tracker halts the robot when a service it waits for goes silent,
//! so the pipeline rule alone would blame the tracker. Pure: times are wall seconds given by the
//! caller.

/// Motion that counts as progress, metres.
pub const MOVED_M: f64 = 0.05;
/// Turning that counts as progress, radians.
pub const TURNED_RAD: f64 = 0.1;

/// What the watchdog hears of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heard {
    /// Odometry (sim bridge / robot bridge).
    Odometry,
    /// A map (mapper).
    Map,
    /// A local plan request (tracker).
    LocalRequest,
    /// A global plan request (tracker, cropper, sampler).
    GlobalRequest,
    /// A local map (cropper).
    LocalMap,
    /// Candidates (sampler).
    Candidates,
    /// A next-best view (gain): progress.
    NextBestView,
    /// A global path (frontier): progress.
    GlobalPath,
}

const STAGES: usize = 8;

impl Heard {
    fn index(self) -> usize {
        self as usize
    }
}

/// A stalled run: who stopped answering and for how long nothing progressed.
#[derive(Debug, Clone, PartialEq)]
pub struct Stall {
    /// The service that stopped answering (`sim-bridge`, `mapper`, `tracker`, `cropper`,
    /// `sampler`, `gain`, `frontier`, or `planner` when the chain cannot be seen from here).
    pub stage: &'static str,
    /// What it stopped doing, for the log and metrics.
    pub why: String,
    /// Wall seconds since the last progress.
    pub quiet_s: f64,
}

/// When each stage was last heard and when the run last progressed.
#[derive(Debug, Clone)]
pub struct Watchdog {
    timeout_s: f64,
    startup_s: f64,
    progressed: bool,
    heard: [Option<f64>; STAGES],
    progress_s: f64,
    anchor: Option<(f64, f64, f64)>,
    heartbeats: Vec<(String, f64)>,
}

impl Watchdog {
    /// A watchdog that calls a run stalled after `timeout_s` wall seconds without progress, and
    /// before the first progress after `startup_s` (at least `timeout_s`) from `now_s` (the start).
    pub fn new(timeout_s: f64, startup_s: f64, now_s: f64) -> Self {
        Self {
            timeout_s,
            startup_s: startup_s.max(timeout_s),
            progressed: false,
            heard: [None; STAGES],
            progress_s: now_s,
            anchor: None,
            heartbeats: Vec::new(),
        }
    }

    /// Notes a heartbeat of `service` at `now_s`.
    pub fn heartbeat(&mut self, service: &str, now_s: f64) {
        if let Some((_, t)) = self.heartbeats.iter_mut().find(|(s, _)| s == service) {
            *t = now_s;
        } else if self.heartbeats.len() < 64 {
            self.heartbeats.push((service.to_string(), now_s));
        }
    }

    /// Notes that `what` was heard at `now_s`.
    pub fn heard(&mut self, what: Heard, now_s: f64) {
        self.heard[what.index()] = Some(now_s);
        if matches!(what, Heard::NextBestView | Heard::GlobalPath) {
            self.progressed(now_s);
        }
    }

    fn progressed(&mut self, now_s: f64) {
        self.progress_s = now_s;
        self.progressed = true;
    }

    /// A service was restarted (or died) at `now_s`: it gets a whole timeout to answer again.
    pub fn grace(&mut self, now_s: f64) {
        self.progress_s = self.progress_s.max(now_s);
    }

    /// Notes the robot's pose (map frame: x, y metres, yaw radians) at `now_s`; moving or turning
    /// far enough from the pose of the last progress is progress.
    pub fn pose(&mut self, x: f64, y: f64, yaw: f64, now_s: f64) {
        self.heard(Heard::Odometry, now_s);
        match self.anchor {
            None => self.anchor = Some((x, y, yaw)),
            Some((ax, ay, ayaw)) => {
                let turned = (yaw - ayaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                if (x - ax).hypot(y - ay) >= MOVED_M || turned.abs() >= TURNED_RAD {
                    self.anchor = Some((x, y, yaw));
                    self.progressed(now_s);
                }
            }
        }
    }

    fn last(&self, what: Heard) -> Option<f64> {
        self.heard[what.index()]
    }

    /// The stall at `now_s`, if nothing progressed for the timeout.
    pub fn check(&self, now_s: f64) -> Option<Stall> {
        let quiet_s = now_s - self.progress_s;
        let limit = if self.progressed {
            self.timeout_s
        } else {
            self.startup_s
        };
        if quiet_s <= limit {
            return None;
        }
        let stall = |stage: &'static str, why: String| {
            Some(Stall {
                stage,
                why,
                quiet_s,
            })
        };
        let silent = |what: Heard| self.last(what).is_none_or(|t| now_s - t > self.timeout_s);
        let t = self.timeout_s;
        // A service heard once whose heartbeat stopped, first along the pipeline.
        // The ROS 2 bridge comes first along the pipeline, where the sim bridge would.
        let order = |s: &str| match s {
            "ros2-bridge" => 0,
            _ => crate::ALL_SERVICES
                .iter()
                .position(|x| *x == s)
                .unwrap_or(usize::MAX),
        };
        if let Some((service, last)) = self
            .heartbeats
            .iter()
            .filter(|(_, last)| now_s - last > t)
            .min_by_key(|(s, _)| order(s))
        {
            let stage = crate::ALL_SERVICES
                .iter()
                .find(|x| **x == service.as_str())
                .copied()
                .unwrap_or("planner");
            return stall(
                stage,
                format!(
                    "{service} sent no heartbeat for {:.0} s (hung, or cut off)",
                    now_s - last
                ),
            );
        }
        if silent(Heard::Odometry) {
            // The robot's bridge: the ROS 2 one once it has been heard, else the sim bridge.
            let bridge = if self.heartbeats.iter().any(|(s, _)| s == "ros2-bridge") {
                "ros2-bridge"
            } else {
                "sim-bridge"
            };
            return stall(bridge, format!("no odometry for {t:.0} s"));
        }
        if silent(Heard::Map) {
            return stall("mapper", format!("no map for {t:.0} s"));
        }
        let local = self.last(Heard::LocalRequest);
        let global = self.last(Heard::GlobalRequest);
        let request = match (local, global) {
            (None, None) => None,
            (l, g) => Some(l.unwrap_or(f64::MIN).max(g.unwrap_or(f64::MIN))),
        };
        let Some(request) = request.filter(|r| now_s - r <= t) else {
            return stall("tracker", format!("no plan request for {t:.0} s"));
        };
        if global >= local {
            return stall(
                "frontier",
                format!("global plan requests for {quiet_s:.0} s without a global path"),
            );
        }
        // The local chain: the first stage whose last answer is older than the newest request.
        let answered = |what: Heard| self.last(what).map(|a| a >= request);
        let chain = [
            ("cropper", Heard::LocalMap, "a local map"),
            ("sampler", Heard::Candidates, "candidates"),
            ("gain", Heard::NextBestView, "a next-best view"),
        ];
        for (stage, what, answer) in chain {
            match answered(what) {
                Some(true) => continue,
                Some(false) => {
                    return stall(
                        stage,
                        format!("plan requests for {quiet_s:.0} s without {answer}"),
                    )
                }
                // Not visible from this host (another host's shared memory): say what is known.
                None => {
                    return stall(
                        "planner",
                        format!("plan requests for {quiet_s:.0} s without a next-best view (the {stage} and the stages after it are not visible from this host)"),
                    )
                }
            }
        }
        // Unreachable in practice (an answer after the newest request would be progress within
        // the timeout); kept so that a stall always names a stage.
        stall(
            "tracker",
            format!("no plan request answered for {quiet_s:.0} s"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A watchdog of 10 s that heard the whole local chain once at t = 1 and the robot at rest.
    fn running() -> Watchdog {
        let mut w = Watchdog::new(10.0, 0.0, 0.0);
        w.pose(0.0, 0.0, 0.0, 1.0);
        for h in [
            Heard::Map,
            Heard::LocalRequest,
            Heard::LocalMap,
            Heard::Candidates,
            Heard::NextBestView,
        ] {
            w.heard(h, 1.0);
        }
        w
    }

    #[test]
    fn motion_and_answers_are_progress_and_nothing_else_is() {
        let mut w = running();
        assert_eq!(w.check(11.0), None);
        // Odometry, maps and requests alone are not progress.
        for t in [5.0, 9.0, 11.5] {
            w.pose(0.01, 0.0, 0.0, t);
            w.heard(Heard::Map, t);
            w.heard(Heard::LocalRequest, t);
        }
        assert!(w.check(11.5).is_some());
        // Moving 5 cm is.
        w.pose(0.06, 0.0, 0.0, 12.0);
        assert_eq!(w.check(21.0), None);
        // So is turning in place.
        w.pose(0.06, 0.0, 0.2, 21.5);
        assert_eq!(w.check(31.0), None);
        assert!(w.check(31.6).is_some());
        // And a global path.
        w.heard(Heard::GlobalPath, 31.6);
        assert_eq!(w.check(41.0), None);
    }

    #[test]
    fn the_first_quiet_stage_of_the_pipeline_is_named() {
        let stage = |w: &Watchdog, now: f64| w.check(now).map(|s| s.stage);
        // Everything quiet: the sim bridge is first.
        assert_eq!(stage(&running(), 20.0), Some("sim-bridge"));
        // On a real robot, the ROS 2 bridge whose heartbeats still come (its robot went quiet).
        let mut ros = running();
        ros.heartbeat("ros2-bridge", 19.5);
        let s = ros.check(20.0).expect("stalled");
        assert_eq!(
            (s.stage, s.why.contains("no odometry")),
            ("ros2-bridge", true),
            "{}",
            s.why
        );
        // Odometry and maps flow, no requests: the tracker.
        let mut w = running();
        w.pose(0.0, 0.0, 0.0, 19.0);
        w.heard(Heard::Map, 19.0);
        assert_eq!(stage(&w, 20.0), Some("tracker"));
        // Requests, no local map for the newest: the cropper; then the sampler; then the gain.
        w.heard(Heard::LocalRequest, 15.0);
        assert_eq!(stage(&w, 20.0), Some("cropper"));
        w.heard(Heard::LocalMap, 15.5);
        assert_eq!(stage(&w, 20.0), Some("sampler"));
        w.heard(Heard::Candidates, 15.6);
        assert_eq!(stage(&w, 20.0), Some("gain"));
        // A global request after the local one: the frontier planner.
        w.heard(Heard::GlobalRequest, 16.0);
        assert_eq!(stage(&w, 20.0), Some("frontier"));
    }

    #[test]
    fn a_service_whose_heartbeat_stopped_is_named_first() {
        let mut w = running();
        for s in ["sim-bridge", "mapper", "gain", "tracker"] {
            w.heartbeat(s, 1.0);
        }
        // The tracker halted (no requests) because the gain service went silent: gain is named.
        for s in ["sim-bridge", "mapper", "tracker"] {
            w.heartbeat(s, 19.0);
        }
        w.pose(0.0, 0.0, 0.0, 19.0);
        w.heard(Heard::Map, 19.0);
        let s = w.check(20.0).expect("stalled");
        assert_eq!(s.stage, "gain");
        assert!(s.why.contains("heartbeat"), "{}", s.why);
        // Two silent: the first along the pipeline.
        w.heartbeat("tracker", 1.0);
        assert_eq!(w.check(20.0).map(|s| s.stage), Some("gain"));
        w.heartbeat("mapper", 1.0);
        assert_eq!(w.check(20.0).map(|s| s.stage), Some("mapper"));
    }

    #[test]
    fn a_chain_not_visible_from_this_host_is_named_the_planner() {
        let mut w = Watchdog::new(10.0, 0.0, 0.0);
        w.pose(0.0, 0.0, 0.0, 19.0);
        w.heard(Heard::Map, 19.0);
        w.heard(Heard::LocalRequest, 18.0);
        let s = w.check(20.0).expect("stalled");
        assert_eq!(s.stage, "planner");
        assert!(s.why.contains("not visible"), "{}", s.why);
        assert!((s.quiet_s - 20.0).abs() < 1e-9);
    }

    #[test]
    fn nothing_is_stalled_before_the_timeout_even_at_startup() {
        let w = Watchdog::new(10.0, 0.0, 100.0);
        assert_eq!(w.check(109.9), None);
        assert_eq!(w.check(110.1).map(|s| s.stage), Some("sim-bridge"));
        // A longer start-up allowance holds until the first progress, then the timeout applies.
        let mut w = Watchdog::new(10.0, 60.0, 0.0);
        assert_eq!(w.check(59.0), None);
        assert!(w.check(61.0).is_some());
        w.heard(Heard::NextBestView, 61.0);
        assert_eq!(w.check(70.0), None);
        assert!(w.check(71.5).is_some());
    }

    #[test]
    fn a_restart_gets_a_whole_timeout() {
        let mut w = running();
        w.grace(8.0);
        assert_eq!(w.check(17.0), None);
        assert!(w.check(18.5).is_some());
        // A grace in the past changes nothing.
        w.grace(2.0);
        assert!(w.check(18.5).is_some());
    }
}

//! `vantage up`'s view of the exploration: it listens to the map, odometry, plans and paths,
//! notices the end (an empty global path), checks that a restarted mapper kept every known cell, and
//! writes the result folder (`metrics.json`, and the final map as `map.yaml` + `map.pgm`).

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;
use tokio::sync::watch;
use vantage_bus::Bus;
use vantage_msgs::{topics, Exploration, OccupancyGrid};

use crate::convert::{grid_from_msg, known_cells};
use crate::watchdog::{Heard, Stall, Watchdog};
use crate::RuntimeError;

/// One restart check of the mapper.
#[derive(Debug, Clone, Serialize)]
pub struct MapperRestartCheck {
    /// Known cells of the last map seen before the mapper died.
    pub known_before: usize,
    /// Known cells of the first map of the restarted mapper.
    pub known_after: usize,
    /// Cells known before and unknown after (must be 0).
    pub lost: usize,
}

/// A restart done by the supervisor.
#[derive(Debug, Clone, Serialize)]
pub struct RestartRecord {
    /// Service.
    pub service: String,
    /// How it ended.
    pub exit: String,
    /// Wall seconds since `vantage up` started.
    pub at_wall_s: f64,
}

#[derive(Debug, Default)]
struct State {
    series: Vec<(f64, usize)>,
    last_map: Option<OccupancyGrid>,
    odom_last: Option<(f64, f64)>,
    end_pose: Option<[f64; 3]>,
    exploration: Option<Exploration>,
    tracker_home: Option<nalgebra::Isometry2<f64>>,
    /// Whether a restarted tracker must hold (an operator's stop stands) or go on (it was
    /// running); `None` before it ever ran.
    tracker_held: Option<bool>,
    stops_by_request: usize,
    distance_m: f64,
    local_plans: usize,
    global_paths: usize,
    home_paths: usize,
    plan_evaluators: Vec<(u64, String)>,
    end_time_s: f64,
    complete: bool,
    /// The map when the mapper died, checked against the next whole map (the restarted one's).
    mapper_before: Option<OccupancyGrid>,
    /// Whether the mapper died and its restart's first whole map is still to be checked.
    mapper_respawned: bool,
    checks: Vec<MapperRestartCheck>,
    restarts: Vec<RestartRecord>,
    swaps: Vec<String>,
    watchdog: Option<Watchdog>,
}

/// The monitor: a background task on the bus and its shared state.
pub struct Monitor {
    state: Arc<Mutex<State>>,
    complete: watch::Receiver<bool>,
    started: Instant,
    stop_pub: vantage_bus::Publisher<vantage_msgs::Twist>,
    robot: String,
    _task: tokio::task::JoinHandle<()>,
}

/// Settings (environment) for a service that is started again, computed at its restart.
pub type RestartEnv = std::sync::Arc<dyn Fn() -> Vec<(String, String)> + Send + Sync>;

fn lock(s: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

fn mask_lost(before: &OccupancyGrid, after: &OccupancyGrid) -> usize {
    if before.data.len() != after.data.len() {
        return before.data.iter().filter(|v| **v >= 0).count();
    }
    before
        .data
        .iter()
        .zip(&after.data)
        .filter(|(b, a)| **b >= 0 && **a < 0)
        .count()
}

impl State {
    /// Arms the restart check: the map as it was when the mapper died is compared with the first
    /// whole map newer than it ([`crate::map_stream::newer`]: later in `seq` or stamp), which the
    /// restarted mapper sends after its first scan. Armed at once (a restored map goes out before the supervisor may have
    /// noted the respawn); not newer are the restored map itself, which may be the very version
    /// the old mapper last sent, and the old mapper's own late keyframes. Limit: a keyframe the old
    /// mapper sent just before it died, newer than the monitor's map and still on its way, would
    /// be taken for the new one's (and the check would compare the old mapper with itself).
    fn mapper_died(&mut self) {
        self.mapper_before = self.last_map.clone();
        self.mapper_respawned = true;
    }

    /// The restart check on whole map `k`, if one is armed (recorded in `checks`).
    fn check_restarted_mapper(&mut self, k: &OccupancyGrid) -> Option<MapperRestartCheck> {
        if !self.mapper_respawned {
            return None;
        }
        if let Some(before) = &self.mapper_before {
            if k.info == before.info && !crate::map_stream::newer(&k.header, &before.header) {
                return None;
            }
        }
        self.mapper_respawned = false;
        let before = self.mapper_before.take()?;
        let check = MapperRestartCheck {
            known_before: known_cells(&before),
            known_after: known_cells(k),
            lost: mask_lost(&before, k),
        };
        self.checks.push(check.clone());
        Some(check)
    }

    /// The tracker's `status` at `now_s` (wall seconds of the run).
    fn note_status(&mut self, t: &vantage_msgs::TrackerStatus, now_s: f64) {
        if matches!(t.exploration, Exploration::Stopped | Exploration::Waiting) {
            if let Some(w) = self.watchdog.as_mut() {
                w.grace(now_s);
            }
        }
        if t.exploration == Exploration::Stopped && self.exploration != Some(Exploration::Stopped) {
            self.stops_by_request += 1;
        }
        // What a restarted tracker must do: hold while an operator's stop stands (a restarted
        // tracker reports waiting), go on while it was running.
        match t.exploration {
            Exploration::Stopped => self.tracker_held = Some(true),
            Exploration::Exploring
            | Exploration::Global
            | Exploration::Returning
            | Exploration::Halted => self.tracker_held = Some(false),
            Exploration::Waiting | Exploration::Complete => {}
        }
        self.exploration = Some(t.exploration);
        if t.home.is_some() {
            self.tracker_home = t.home;
        }
    }

    /// The settings a restarted tracker gets (see [`Monitor::tracker_restart_env`]).
    fn tracker_restart_env(&self) -> Vec<(String, String)> {
        let mut env = Vec::new();
        if let Some(held) = self.tracker_held {
            env.push((
                "VANTAGE_TRACKER__AUTOSTART".to_string(),
                (!held).to_string(),
            ));
        }
        if let Some(h) = self.tracker_home {
            env.push((
                "VANTAGE_TRACKER__HOME".to_string(),
                format!(
                    "{},{},{}",
                    h.translation.x,
                    h.translation.y,
                    h.rotation.angle()
                ),
            ));
        }
        env
    }
}

impl Monitor {
    /// Subscribes on `bus` and starts watching; `watchdog_s` > 0 arms the progress watchdog
    /// ([`Monitor::stalled`]) with that many wall seconds, `startup_s` before the first progress.
    /// The exploration is complete when the tracker's status says so, or at once on an empty
    /// global path unless `return_to_start` (the tracker then drives back first). While the
    /// tracker holds the robot by an operator's request (stopped, or waiting for a start) the
    /// watchdog does not count the time.
    pub async fn start(
        bus: Bus,
        watchdog_s: f64,
        startup_s: f64,
        return_to_start: bool,
    ) -> Result<Self, vantage_bus::BusError> {
        let started = Instant::now();
        let mut requests = bus.subscriber(topics::PLAN_REQUEST).await?;
        let mut locals = bus.subscriber(topics::LOCAL_MAP).await?;
        let mut cands = bus.subscriber(topics::CANDIDATES).await?;
        let mut health = bus.subscriber(topics::HEALTH).await?;
        let stop_pub = bus.publisher(topics::CMD_VEL).await?;
        let robot = bus.robot_id().to_string();
        let mut maps = crate::map_stream::MapStream::subscribe(&bus).await?;
        // The whole maps as the mapper sends them, for the restart check: the first one a
        // restarted mapper sends is its own map (a stream's follower could still be showing the
        // old mapper's).
        let mut keyframes = bus.subscriber(topics::MAP).await?;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let mut paths = bus.subscriber(topics::GLOBAL_PATH).await?;
        let mut nbvs = bus.subscriber(topics::NEXT_BEST_VIEW).await?;
        let mut acks = bus.subscriber(topics::GAIN_SWAP_ACK).await?;
        let mut statuses = bus.subscriber(topics::TRACKER_STATUS).await?;
        let state = Arc::new(Mutex::new(State {
            watchdog: (watchdog_s > 0.0).then(|| Watchdog::new(watchdog_s, startup_s, 0.0)),
            ..State::default()
        }));
        let (tx, rx) = watch::channel(false);
        let st = state.clone();
        let task = tokio::spawn(async move {
            let _bus = bus;
            let now = || started.elapsed().as_secs_f64();
            let heard = |st: &Mutex<State>, what: Heard| {
                if let Some(w) = lock(st).watchdog.as_mut() {
                    w.heard(what, now());
                }
            };
            loop {
                tokio::select! {
                    r = requests.recv() => {
                        let Some(r) = r else { break };
                        heard(&st, match r.scope {
                            vantage_msgs::PlanScope::Local => Heard::LocalRequest,
                            vantage_msgs::PlanScope::Global | vantage_msgs::PlanScope::Home => Heard::GlobalRequest,
                        });
                    }
                    l = locals.recv() => { if l.is_none() { break } heard(&st, Heard::LocalMap); }
                    c = cands.recv() => { if c.is_none() { break } heard(&st, Heard::Candidates); }
                    h = health.recv() => {
                        let Some(h) = h else { break };
                        if let Some(w) = lock(&st).watchdog.as_mut() {
                            w.heartbeat(&h.service, now());
                        }
                    }
                    m = maps.recv() => {
                        let Some(m) = m else { break };
                        let mut s = lock(&st);
                        let t = m.header.stamp.time_s;
                        let k = known_cells(&m);
                        if s.series.last().is_none_or(|(_, last)| *last != k) {
                            s.series.push((t, k));
                        }
                        s.end_time_s = s.end_time_s.max(t);
                        if let Some(w) = s.watchdog.as_mut() {
                            w.heard(Heard::Map, now());
                        }
                        s.last_map = Some(m);
                    }
                    k = keyframes.recv() => {
                        let Some(k) = k else { break };
                        if let Some(check) = lock(&st).check_restarted_mapper(&k) {
                            if check.lost == 0 {
                                tracing::info!(known_before = check.known_before, known_after = check.known_after, "restarted mapper kept every known cell");
                            } else {
                                tracing::error!(lost = check.lost, "restarted mapper LOST known cells");
                            }
                        }
                    }
                    o = odoms.recv() => {
                        let Some(o) = o else { break };
                        let mut s = lock(&st);
                        let (x, y) = (o.map_from_robot.translation.x, o.map_from_robot.translation.y);
                        if let Some((px, py)) = s.odom_last {
                            s.distance_m += ((x - px).powi(2) + (y - py).powi(2)).sqrt();
                        }
                        s.odom_last = Some((x, y));
                        s.end_pose = Some([x, y, o.map_from_robot.rotation.angle()]);
                        s.end_time_s = s.end_time_s.max(o.header.stamp.time_s);
                        if let Some(w) = s.watchdog.as_mut() {
                            w.pose(x, y, o.map_from_robot.rotation.angle(), now());
                        }
                    }
                    p = paths.recv() => {
                        let Some(p) = p else { break };
                        let mut s = lock(&st);
                        if let Some(w) = s.watchdog.as_mut() {
                            w.heard(Heard::GlobalPath, now());
                        }
                        if p.poses.is_empty() && !return_to_start {
                            s.complete = true;
                            let _ = tx.send(true);
                        } else if p.kind == vantage_msgs::PathKind::Home {
                            s.home_paths += usize::from(!p.poses.is_empty());
                        } else if !p.poses.is_empty() {
                            s.global_paths += 1;
                        }
                    }
                    n = nbvs.recv() => {
                        let Some(n) = n else { break };
                        let mut s = lock(&st);
                        if let Some(w) = s.watchdog.as_mut() {
                            w.heard(Heard::NextBestView, now());
                        }
                        s.local_plans += 1;
                        s.plan_evaluators.push((n.plan_seq, format!("{:?}", n.evaluator)));
                    }
                    t = statuses.recv() => {
                        let Some(t) = t else { break };
                        let mut s = lock(&st);
                        s.note_status(&t, now());
                        if t.exploration == Exploration::Complete && !s.complete {
                            s.complete = true;
                            let _ = tx.send(true);
                        }
                    }
                    a = acks.recv() => {
                        let Some(a) = a else { break };
                        lock(&st).swaps.push(format!("request {}: {:?} (active {:?})", a.request_id, a.outcome, a.active));
                    }
                }
            }
        });
        Ok(Self {
            state,
            complete: rx,
            started,
            stop_pub,
            robot,
            _task: task,
        })
    }

    /// What a restarted tracker must be told so that the run goes on as it was: hold still while
    /// an operator's stop stands (`tracker.autostart = false`: it waits for a resume, however often
    /// it is restarted), go on if it was running (`true`, whatever the deploy file says), and where
    /// the exploration started (`tracker.home`), as its predecessors' statuses said. Only the host
    /// that runs the monitor (`up.end_on_complete`, the tracker's) restarts it so.
    pub fn tracker_restart_env(&self) -> RestartEnv {
        let state = self.state.clone();
        std::sync::Arc::new(move || lock(&state).tracker_restart_env())
    }

    /// The stall, if the watchdog is armed and nothing progressed for its timeout.
    pub fn stalled(&self) -> Option<Stall> {
        let now = self.started.elapsed().as_secs_f64();
        lock(&self.state).watchdog.as_ref()?.check(now)
    }

    /// Commands zero velocity once, before the services are stopped: it holds if the tracker is the
    /// stage that hangs; a running tracker's next command replaces it, and the tracker then sends
    /// zero itself on stop. The bridge's `cmd_timeout_s` stops the robot whatever happens here.
    pub fn stop_robot(&self) {
        let rest = vantage_msgs::Twist {
            header: vantage_msgs::Header::new(
                self.robot.as_str(),
                0,
                vantage_msgs::Stamp::sim(lock(&self.state).end_time_s),
                vantage_msgs::frames::BASE_LINK,
            ),
            linear_mps: nalgebra::Vector2::zeros(),
            angular_radps: 0.0,
        };
        self.stop_pub.publish_or_count(&rest);
    }

    /// Resolves when the exploration is complete.
    pub async fn wait_complete(&mut self) {
        let _ = self.complete.wait_for(|c| *c).await;
    }

    /// Notes that `service` died and is being restarted.
    pub fn died(&self, service: &str, exit: String) {
        let now = self.started.elapsed().as_secs_f64();
        let mut s = lock(&self.state);
        if let Some(w) = s.watchdog.as_mut() {
            w.grace(now);
        }
        s.restarts.push(RestartRecord {
            service: service.into(),
            exit,
            at_wall_s: self.started.elapsed().as_secs_f64(),
        });
        if service == "mapper" {
            s.mapper_died();
        }
    }

    /// Notes that `service` was started again.
    pub fn respawned(&self, service: &str) {
        tracing::debug!(service, "monitor: restarted");
        let now = self.started.elapsed().as_secs_f64();
        let mut s = lock(&self.state);
        if let Some(w) = s.watchdog.as_mut() {
            w.grace(now);
        }
    }

    /// Writes `metrics.json` (and the final map) into `dir`. `explorable` = explorable cells of the
    /// world from the start, `None` for a real robot (no ground truth: the fractions and times to
    /// a fraction are `null`, the known cells and area are reported); `end_reason`: `complete`,
    /// `time_budget`, `stopped`, `failed` or `stalled`.
    pub fn write_results(
        &self,
        dir: &Path,
        world: &str,
        explorable: Option<usize>,
        end_reason: &str,
        extra: serde_json::Value,
    ) -> Result<serde_json::Value, RuntimeError> {
        let s = lock(&self.state);
        let progress: Vec<(f64, f64)> = match explorable {
            Some(cells) => s
                .series
                .iter()
                .map(|(t, k)| (*t, *k as f64 / cells.max(1) as f64))
                .collect(),
            None => Vec::new(),
        };
        let frac = explorable.map(|_| progress.last().map_or(0.0, |p| p.1));
        let time_to = |f: f64| progress.iter().find(|p| p.1 >= f).map(|p| p.0);
        let known = s.last_map.as_ref().map_or(0, known_cells);
        let cell_m2 = s
            .last_map
            .as_ref()
            .map_or(0.0, |m| m.info.resolution_m.powi(2));
        let summary = serde_json::json!({
            "world": world,
            "end_reason": end_reason,
            "explored_fraction": frac,
            "explorable_cells": explorable,
            "known_cells": known,
            "known_area_m2": known as f64 * cell_m2,
            "time_to_90_s": time_to(0.90),
            "time_to_95_s": time_to(0.95),
            "time_to_99_s": time_to(0.99),
            "time_to_complete_s": if s.complete { Some(s.end_time_s) } else { None },
            "end_time_s": s.end_time_s,
            "distance_m": s.distance_m,
            "local_steps": s.local_plans,
            "global_paths": s.global_paths,
            "home_paths": s.home_paths,
            "end_pose": s.end_pose,
            "last_exploration": s.exploration.map(|e| e.word()),
            "stops_by_request": s.stops_by_request,
            "wall_s": self.started.elapsed().as_secs_f64(),
            "restarts": s.restarts.len(),
        });
        let metrics = serde_json::json!({
            "summary": summary,
            "progress": progress,
            "restarts": s.restarts,
            "mapper_restart_checks": s.checks,
            "gain_swaps": s.swaps,
            "plan_evaluators": s.plan_evaluators,
            "runtime": extra,
        });
        std::fs::create_dir_all(dir).map_err(|source| RuntimeError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let path = dir.join("metrics.json");
        let text = serde_json::to_string_pretty(&metrics).unwrap_or_default();
        std::fs::write(&path, text).map_err(|source| RuntimeError::Io {
            path: path.display().to_string(),
            source,
        })?;
        if let Some(m) = &s.last_map {
            if let Ok(g) = grid_from_msg(m) {
                let _ = vantage_core::mapfile::save_map_yaml(&g, &dir.join("map.yaml"));
            }
        }
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_msgs::fixtures;

    fn status(e: Exploration) -> vantage_msgs::TrackerStatus {
        let mut t = fixtures::tracker_status("tb3", 1);
        t.exploration = e;
        t
    }

    #[test]
    fn the_restart_check_compares_the_map_at_the_mappers_death_with_the_next_whole_map() {
        let mut s = State::default();
        let known = fixtures::occupancy_grid("tb3", 5);
        assert!(s.check_restarted_mapper(&known).is_none(), "not armed");
        s.last_map = Some(known.clone());
        s.mapper_died();
        // The old mapper's late keyframe and the restored map (the version held at the death):
        // not the restarted mapper's first scan, not checked.
        let mut late = known.clone();
        late.header.seq -= 1;
        late.header.stamp.time_s -= 1.0;
        late.data.fill(-1);
        assert!(s.check_restarted_mapper(&late).is_none(), "older");
        assert!(
            s.check_restarted_mapper(&known).is_none(),
            "the same version"
        );
        // A mapper restarted without its map: its first scan's map, an empty one of the same grid
        // (seq 1, stamped later), loses every known cell.
        let mut empty = known.clone();
        empty.data.fill(-1);
        empty.header.seq = 1;
        empty.header.stamp.time_s += 10.0;
        let check = s.check_restarted_mapper(&empty).expect("armed");
        assert_eq!(check.known_before, known_cells(&known));
        assert!(check.known_before > 0);
        assert_eq!(check.lost, check.known_before);
        assert!(
            s.check_restarted_mapper(&empty).is_none(),
            "one check per restart"
        );
        // One that kept its map loses nothing.
        s.mapper_died();
        let mut kept = known.clone();
        kept.header.seq += 1;
        kept.header.stamp.time_s += 0.2;
        let check = s.check_restarted_mapper(&kept).expect("armed");
        assert_eq!(check.lost, 0);
        assert_eq!(s.checks.len(), 2);
    }

    #[test]
    fn a_restarted_tracker_holds_while_a_stop_stands_and_goes_on_when_it_was_running() {
        let mut s = State::default();
        // Before it ever ran: the deploy file's autostart; no home yet.
        s.note_status(
            &vantage_msgs::TrackerStatus {
                home: None,
                ..status(Exploration::Waiting)
            },
            0.0,
        );
        assert!(s.tracker_restart_env().is_empty());
        s.note_status(&status(Exploration::Exploring), 1.0);
        let env = s.tracker_restart_env();
        assert_eq!(env[0], ("VANTAGE_TRACKER__AUTOSTART".into(), "true".into()));
        assert!(env[1].1.starts_with("0.5,-1,"), "{env:?}");
        s.note_status(&status(Exploration::Stopped), 2.0);
        assert_eq!(s.tracker_restart_env()[0].1, "false");
        // The restarted tracker reports waiting: the stop still stands at the next restart.
        s.note_status(&status(Exploration::Waiting), 3.0);
        assert_eq!(s.tracker_restart_env()[0].1, "false");
        assert_eq!(s.stops_by_request, 1);
        s.note_status(&status(Exploration::Global), 4.0);
        assert_eq!(s.tracker_restart_env()[0].1, "true");
    }
}

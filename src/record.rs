//! `--record FILE.mcap` and `--view [HOST:PORT]` of `vantage explore`: a lab episode as ROS 2
//! messages, stamped with simulated time, through `vantage-record`'s recorder (which writes the
//! MCAP file and serves the live view off this thread).
//!
//! What a call of the episode's observer becomes (map frame `map`, body `base_link`):
//! `/map` and `/vantage/explored_fraction` when the map changed, `/odom`, `/tf` and `/scan` (the
//! profile's sensor ray-cast on the ground truth: what the robot saw there) when the robot
//! moved, `/vantage/candidates` and `/vantage/next_best_view` for each new local plan,
//! `/vantage/global_path` for each global move, `/vantage/status` (JSON) with every new map;
//! once, `/vantage/run` (what ran) and `/vantage/explorable` (the ground truth's explorable area);
//! at the end, `/vantage/metrics` (the summary). The lab has no velocity commands: its moves are
//! whole (no `/cmd_vel`).

use anyhow::Result;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use nalgebra::Isometry2;
use vantage_core::episode::Progress;
use vantage_core::planner::LocalPlan;
use vantage_core::scan::{laser_ranges, ScanAngles};
use vantage_core::{Cell, EpisodeConfig, GridPose, OccupancyGrid, World};
use vantage_record::topics;
use vantage_record::{RecordOptions, RecordStats, Recorder};
use vantage_ros2::convert::{header, ros_pose, ros_tf};
use vantage_ros2::msg as ros;

/// The recorder of `--record` / `--view`, if either was given; says where the live view listens.
pub fn start(record: Option<PathBuf>, view: Option<&str>) -> Result<Option<Recorder>> {
    let options = RecordOptions {
        mcap: record,
        view: view
            .map(vantage_record::parse_view_addr)
            .transpose()
            .map_err(anyhow::Error::msg)?,
        queue: 0,
        // The lab's simulated time stands still while the recorder catches up: keep everything.
        lossless: true,
    };
    if !options.is_active() {
        return Ok(None);
    }
    let recorder = Recorder::start(options.clone())?;
    if let (Some((host, _)), Some(port)) = (&options.view, recorder.view_port()) {
        eprintln!("live view: open ws://{host}:{port} in Foxglove (Open connection → Foxglove WebSocket); layout docs/foxglove-layout.json");
    }
    Ok(Some(recorder))
}

/// One line on what a recording took in.
pub fn describe(stats: &RecordStats, file: Option<&std::path::Path>) -> String {
    let place = file.map_or_else(|| "the live view".to_string(), |f| f.display().to_string());
    format!("recorded {stats} to {place}")
}

/// Turns the episode's observer calls into recorded messages.
pub struct LabRecorder<'a> {
    recorder: &'a Recorder,
    world: &'a World,
    config: &'a EpisodeConfig,
    run_info: serde_json::Value,
    started: bool,
    last_known: Option<usize>,
    last_pose: Option<GridPose>,
    last_plan: Option<(GridPose, f64, f64)>,
    last_global: Option<(usize, GridPose)>,
}

impl<'a> LabRecorder<'a> {
    /// A recorder of `world` explored with `config`; `run_info` (world, method, seed, ...) is
    /// recorded once as `/vantage/run`.
    pub fn new(
        recorder: &'a Recorder,
        world: &'a World,
        config: &'a EpisodeConfig,
        run_info: serde_json::Value,
    ) -> Self {
        Self {
            recorder,
            world,
            config,
            run_info,
            started: false,
            last_known: None,
            last_pose: None,
            last_plan: None,
            last_global: None,
        }
    }

    /// Records what changed since the last call.
    pub fn observe(&mut self, p: &Progress<'_>) {
        let t = p.time_s;
        let r = self.recorder;
        if !self.started {
            self.started = true;
            let mut info = self.run_info.clone();
            if let Some(o) = info.as_object_mut() {
                o.insert("explorable_cells".into(), p.explorable_cells.into());
                o.insert("source".into(), "vantage explore".into());
            }
            r.log_text(topics::RUN, t, info.to_string());
            let area = explorable_grid(p.map, p.explorable);
            r.log(topics::EXPLORABLE, t, &ros_grid(&area, t));
        }
        if self.last_pose != Some(p.pose) {
            self.last_pose = Some(p.pose);
            self.record_pose(p.map, &p.pose, t);
        }
        if let Some((from, plan)) = p.last_plan {
            let c = &plan.chosen.candidate;
            let key = (*from, c.offset_vox.x, c.offset_vox.y);
            if self.last_plan != Some(key) {
                self.last_plan = Some(key);
                self.record_plan(p.map, from, plan, t);
            }
        }
        if let Some(first) = p.global_path.first() {
            let key = (p.global_path.len(), *first);
            if self.last_global != Some(key) {
                self.last_global = Some(key);
                let poses: Vec<Isometry2<f64>> = p
                    .global_path
                    .iter()
                    .map(|g| p.map.map_pose_from_grid(g))
                    .collect();
                r.log(
                    topics::GLOBAL_PATH,
                    t,
                    &vantage_ros2::convert::ros_path_of_poses(&poses, header(t, topics::MAP_FRAME)),
                );
            }
        }
        // Every change of the map (walls seen outside the explorable area too): its known cells.
        let known_all = p
            .map
            .cells()
            .iter()
            .filter(|c| **c != Cell::Unknown)
            .count();
        if self.last_known != Some(known_all) || p.done {
            self.last_known = Some(known_all);
            r.log(topics::MAP, t, &ros_grid(p.map, t));
            r.log(
                topics::EXPLORED_FRACTION,
                t,
                &ros::Float64 { data: p.fraction },
            );
            let status = serde_json::json!({
                "time_s": t,
                "exploration": if p.done { "ended" } else { "exploring" },
                "known_cells": p.known_cells,
                "explorable_cells": p.explorable_cells,
                "explored_fraction": p.fraction,
            });
            r.log_text(topics::STATUS, t, status.to_string());
        }
    }

    /// Records the run's end: the summary as `/vantage/metrics` at simulated time `t`.
    pub fn finish(&self, t: f64, summary: &impl serde::Serialize) {
        if let Ok(text) = serde_json::to_string(summary) {
            self.recorder.log_text(topics::METRICS, t, text);
        }
    }

    fn record_pose(&self, map: &OccupancyGrid, pose: &GridPose, t: f64) {
        let r = self.recorder;
        let map_from_body = map.map_pose_from_grid(pose);
        let odom = ros::Odometry {
            header: header(t, topics::MAP_FRAME),
            child_frame_id: topics::BODY_FRAME.into(),
            pose: ros::PoseWithCovariance {
                pose: ros_pose(&map_from_body),
                covariance: ros::Covariance::default(),
            },
            twist: ros::TwistWithCovariance::default(),
        };
        r.log(topics::ODOM, t, &odom);
        r.log(
            topics::TF,
            t,
            &ros_tf(
                &map_from_body,
                header(t, topics::MAP_FRAME),
                topics::BODY_FRAME,
            ),
        );
        r.log(topics::SCAN, t, &self.scan_at(&map_from_body, t));
    }

    /// What the profile's sensor saw from `map_from_body` (ray-cast on the ground truth, one ray a
    /// degree), in the scanner's frame at the body's origin.
    fn scan_at(&self, map_from_body: &Isometry2<f64>, t: f64) -> ros::LaserScan {
        let profile = &self.config.robot;
        let fov = profile.fov_deg.to_radians();
        let n = (profile.fov_deg.round() as usize).max(2);
        let angles = ScanAngles::spread(fov, n);
        let ranges = laser_ranges(&self.world.truth, map_from_body, angles, n, profile.range_m);
        ros::LaserScan {
            header: header(t, topics::BODY_FRAME),
            angle_min: angles.angle_min_rad as f32,
            angle_max: (angles.angle_min_rad + (n - 1) as f64 * angles.angle_increment_rad) as f32,
            angle_increment: angles.angle_increment_rad as f32,
            time_increment: 0.0,
            scan_time: 0.0,
            range_min: 0.0,
            range_max: profile.range_m as f32,
            ranges,
            intensities: Vec::new(),
        }
    }

    fn record_plan(&self, map: &OccupancyGrid, from: &GridPose, plan: &LocalPlan, t: f64) {
        let view = |c: &vantage_core::planner::Candidate| {
            map.map_pose_from_grid(&GridPose::new(from.position + c.offset_vox, c.yaw_rad))
        };
        let candidates = ros::PoseArray {
            header: header(t, topics::MAP_FRAME),
            poses: plan
                .candidates
                .iter()
                .map(|c| ros_pose(&view(&c.candidate)))
                .collect(),
        };
        self.recorder.log(topics::CANDIDATES, t, &candidates);
        let goal = ros::PoseStamped {
            header: header(t, topics::MAP_FRAME),
            pose: ros_pose(&view(&plan.chosen.candidate)),
        };
        self.recorder.log(topics::NEXT_BEST_VIEW, t, &goal);
    }
}

/// The ROS map of a core grid at simulated time `t` (the core's occupancy values).
fn ros_grid(g: &OccupancyGrid, t: f64) -> ros::OccupancyGrid {
    let o = g.origin_m();
    ros::OccupancyGrid {
        header: header(t, topics::MAP_FRAME),
        info: ros::MapMetaData {
            map_load_time: ros::Time::default(),
            resolution: g.resolution_m() as f32,
            width: g.size_x() as u32,
            height: g.size_y() as u32,
            origin: ros::Pose::planar(o.x, o.y, 0.0),
        },
        data: g.occupancy_row_major(),
    }
}

/// The explorable area as a grid: free where explorable, unknown elsewhere.
fn explorable_grid(map: &OccupancyGrid, mask: &[bool]) -> OccupancyGrid {
    let mut g = OccupancyGrid::new(
        map.size_x(),
        map.size_y(),
        map.resolution_m(),
        map.origin_m(),
        Cell::Unknown,
    );
    for x in 0..map.size_x() {
        for y in 0..map.size_y() {
            if mask.get(map.index(x, y)).copied().unwrap_or(false) {
                g.set(x, y, Cell::Free);
            }
        }
    }
    g
}

/// Sleeps so that simulated time runs at most `pace` times wall-clock time (for a live view).
pub fn pace(started: Instant, sim_s: f64, pace: f64) {
    if !(pace.is_finite() && pace > 0.0) {
        return;
    }
    let due = Duration::from_secs_f64((sim_s / pace).max(0.0));
    if let Some(wait) = due.checked_sub(started.elapsed()) {
        std::thread::sleep(wait.min(Duration::from_secs(5)));
    }
}

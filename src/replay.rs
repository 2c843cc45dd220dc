//! `vantage replay FILE.mcap --out DIR`: a recording (`vantage explore/up --record`, or a rosbag2
//! MCAP of a real robot) turned into the result folder `vantage explore` writes: `metrics.json`
//! (explored fraction, times to 90/95/99 %, distance, the progress curve), `map.png` (the last
//! map, the path, the curve beside it) and `map.yaml`/`.pgm`, so that robot runs and lab runs are
//! compared with one tool.
//!
//! What it reads, by topic (`--map-topic` etc. rename them):
//! - `/map` (`nav_msgs/OccupancyGrid`): the map over time; known cells are those ≥ 0. Without
//!   any map, `/scan` + a pose source are fused into one (log-odds, the mapper's rule) instead.
//! - the pose: `/odom` (`nav_msgs/Odometry`), else `/tf` (`map → base_link|base_footprint`,
//!   directly or through `odom`).
//! - what there was to explore: `/vantage/explorable` (a simulated world's ground truth, lab
//!   recordings: the fraction counts known cells inside it, as `vantage explore` does), else
//!   `explorable_cells` of `/vantage/run` (`vantage up` with the sim bridge: known cells over
//!   that count, as `vantage up` does), else the cells known at the end (a real robot).
//!
//! Time is the recording's log time from its first message (simulated seconds for ours).

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::{Isometry2, Point2, Vector2};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use vantage_core::scan::{FusionRule, LogOddsModel, RangeLimits, RangeScan, ScanAngles, ScanFuser};
use vantage_core::{Cell, GridPose, OccupancyGrid};
use vantage_record::replay::{read_messages, ReadSummary, RecordedMessage};
use vantage_record::topics;
use vantage_ros2::msg as ros;

use crate::render;

/// Arguments of `vantage replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The recording (MCAP of ROS 2 messages, CDR).
    pub recording: PathBuf,
    /// Folder for metrics.json, map.png and map.yaml/.pgm (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// The map's topic.
    #[arg(long, default_value = topics::MAP)]
    pub map_topic: String,
    /// The odometry's topic.
    #[arg(long, default_value = topics::ODOM)]
    pub odom_topic: String,
    /// The scans' topic (fused into a map when the recording has none).
    #[arg(long, default_value = topics::SCAN)]
    pub scan_topic: String,
    /// Cell size of a map fused from scans, metres.
    #[arg(long, default_value_t = 0.05)]
    pub resolution: f64,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// What one pass over a recording gathered.
#[derive(Default)]
struct Gathered {
    t0_ns: Option<u64>,
    end_s: f64,
    run_info: Option<serde_json::Value>,
    recorded_metrics: Option<serde_json::Value>,
    mask: Option<OccupancyGrid>,
    /// (time s, known cells of the whole map, known cells inside the mask).
    series: Vec<(f64, usize, usize)>,
    last_map: Option<OccupancyGrid>,
    maps: u64,
    odom: Vec<(f64, Isometry2<f64>)>,
    tf: Vec<(f64, Isometry2<f64>)>,
    map_from_odom: Option<Isometry2<f64>>,
    scans: u64,
    range_max_m: f64,
    bad: BTreeMap<String, (u64, String)>,
}

impl Gathered {
    fn time_s(&mut self, log_time_ns: u64) -> f64 {
        let t0 = *self.t0_ns.get_or_insert(log_time_ns);
        log_time_ns.saturating_sub(t0) as f64 * 1e-9
    }

    fn bad(&mut self, topic: &str, why: String) {
        let e = self.bad.entry(topic.to_string()).or_insert((0, why));
        e.0 += 1;
    }

    fn take(&mut self, m: RecordedMessage<'_>, args: &ReplayArgs) {
        let t = self.time_s(m.log_time_ns);
        self.end_s = self.end_s.max(t);
        if m.encoding != "cdr" {
            return;
        }
        let topic = m.topic;
        let r = if topic == args.map_topic {
            self.take_map(m.data, t)
        } else if topic == args.odom_topic {
            vantage_ros2::decode::<ros::Odometry>(m.data)
                .map_err(|e| e.to_string())
                .and_then(|o| {
                    let p = vantage_ros2::convert::planar_pose(&o.pose.pose)
                        .ok_or("a pose that is not finite")?;
                    // A robot's odometry is in `odom`: into the map frame through SLAM's latest
                    // `map → odom`, where the recording has one.
                    let in_odom = o.header.frame_id.trim_start_matches('/') == "odom";
                    let p = match self.map_from_odom {
                        Some(m) if in_odom => m * p,
                        _ => p,
                    };
                    self.odom.push((t, p));
                    Ok(())
                })
        } else if topic == topics::TF {
            vantage_ros2::decode::<ros::TfMessage>(m.data)
                .map_err(|e| e.to_string())
                .map(|tf| self.take_tf(&tf, t))
        } else if topic == args.scan_topic {
            vantage_ros2::decode::<ros::LaserScan>(m.data)
                .map_err(|e| e.to_string())
                .map(|s| {
                    self.scans += 1;
                    if s.range_max.is_finite() {
                        self.range_max_m = self.range_max_m.max(f64::from(s.range_max));
                    }
                })
        } else if topic == topics::EXPLORABLE {
            decode_grid(m.data, t).map(|g| self.mask = Some(g))
        } else if topic == topics::RUN || topic == topics::METRICS {
            vantage_ros2::decode::<ros::StringMsg>(m.data)
                .map_err(|e| e.to_string())
                .and_then(|s| serde_json::from_str(&s.data).map_err(|e| e.to_string()))
                .map(|v| {
                    if topic == topics::RUN {
                        self.run_info = Some(v);
                    } else {
                        self.recorded_metrics = Some(v);
                    }
                })
        } else {
            Ok(())
        };
        if let Err(why) = r {
            self.bad(topic, why);
        }
    }

    fn take_map(&mut self, data: &[u8], t: f64) -> Result<(), String> {
        let g = decode_grid(data, t)?;
        self.maps += 1;
        let known = g.cells().iter().filter(|c| **c != Cell::Unknown).count();
        let inside = self
            .mask
            .as_ref()
            .map_or(known, |mask| known_inside(&g, mask));
        if self
            .series
            .last()
            .is_none_or(|p| (p.1, p.2) != (known, inside))
        {
            self.series.push((t, known, inside));
        }
        self.last_map = Some(g);
        Ok(())
    }

    fn take_tf(&mut self, tf: &ros::TfMessage, t: f64) {
        for x in &tf.transforms {
            let parent = x.header.frame_id.trim_start_matches('/');
            let child = x.child_frame_id.trim_start_matches('/');
            let tr = &x.transform;
            let Some(p) = vantage_ros2::convert::planar_pose(&ros::Pose {
                position: ros::Point {
                    x: tr.translation.x,
                    y: tr.translation.y,
                    z: 0.0,
                },
                orientation: tr.rotation,
            }) else {
                continue;
            };
            let body = matches!(child, "base_link" | "base_footprint");
            match (parent, child) {
                ("map", "odom") => self.map_from_odom = Some(p),
                ("map", _) if body => self.tf.push((t, p)),
                ("odom", _) if body => self.tf.push((
                    t,
                    self.map_from_odom.unwrap_or_else(Isometry2::identity) * p,
                )),
                _ => {}
            }
        }
    }

    /// The robot's poses over time in the map frame: the transforms (`map → base_*`, directly or
    /// through `odom`) if recorded, else odometry (through `map → odom` where known).
    fn poses(&self) -> &[(f64, Isometry2<f64>)] {
        if self.tf.is_empty() {
            &self.odom
        } else {
            &self.tf
        }
    }
}

/// The most cells a replayed map may have (a 400 m × 400 m floor at 0.05 m).
const MAX_MAP_CELLS: usize = 64_000_000;

/// A core grid of a recorded `nav_msgs/OccupancyGrid` (the core's occupancy rule: ≥ 65 occupied).
fn decode_grid(data: &[u8], t: f64) -> Result<OccupancyGrid, String> {
    let m = vantage_ros2::decode::<ros::OccupancyGrid>(data).map_err(|e| e.to_string())?;
    if m.data.len() > MAX_MAP_CELLS {
        return Err(format!(
            "a map of {} cells (at most {MAX_MAP_CELLS})",
            m.data.len()
        ));
    }
    let wire = vantage_ros2::convert::wire_map(&m, t)?;
    if wire.info.map_from_grid.rotation.angle().abs() > 1e-9 {
        return Err(format!(
            "a map rotated by {} rad (only axis-aligned maps are replayed)",
            wire.info.map_from_grid.rotation.angle()
        ));
    }
    let o = wire.info.map_from_grid.translation.vector;
    OccupancyGrid::from_occupancy_row_major(
        wire.info.width as usize,
        wire.info.height as usize,
        wire.info.resolution_m,
        Point2::new(o.x, o.y),
        &wire.data,
    )
    .ok_or_else(|| "a map whose data does not fill it".to_string())
}

/// Known cells of `map` inside the explorable cells (free) of `mask`, matched by position.
fn known_inside(map: &OccupancyGrid, mask: &OccupancyGrid) -> usize {
    let same = map.size_x() == mask.size_x()
        && map.size_y() == mask.size_y()
        && (map.origin_m() - mask.origin_m()).norm() < 1e-9
        && (map.resolution_m() - mask.resolution_m()).abs() < 1e-12;
    if same {
        return map
            .cells()
            .iter()
            .zip(mask.cells())
            .filter(|(c, m)| **c != Cell::Unknown && **m == Cell::Free)
            .count();
    }
    let mut n = 0;
    for x in 0..mask.size_x() {
        for y in 0..mask.size_y() {
            if mask.get(x, y) != Cell::Free {
                continue;
            }
            let at = mask.map_from_grid(Point2::new(x as f64, y as f64));
            let g = (at - map.origin_m()) / map.resolution_m();
            let (gx, gy) = (g.x.floor() as i64, g.y.floor() as i64);
            if map.get_checked(gx, gy).is_some_and(|c| c != Cell::Unknown) {
                n += 1;
            }
        }
    }
    n
}

/// A scan is fused only with a pose at most this far from it in time, seconds.
const MAX_POSE_GAP_S: f64 = 0.25;

/// The pose nearest in time to `t`, if one is within [`MAX_POSE_GAP_S`].
fn pose_at(poses: &[(f64, Isometry2<f64>)], t: f64) -> Option<Isometry2<f64>> {
    let i = poses.partition_point(|p| p.0 <= t);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| poses.get(j))
        .filter(|p| (p.0 - t).abs() <= MAX_POSE_GAP_S)
        .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
        .map(|p| p.1)
}

/// Fuses the recording's scans into a map (second pass), for a recording without one.
fn fuse_scans(args: &ReplayArgs, g: &mut Gathered) -> Result<()> {
    let poses = g.poses().to_vec();
    if poses.is_empty() {
        bail!(
            "{}: no {} and no pose ({} or /tf map → base_link) to fuse its {} scans with",
            args.recording.display(),
            args.map_topic,
            args.odom_topic,
            g.scans
        );
    }
    if !(args.resolution.is_finite() && args.resolution > 0.0) {
        bail!(
            "--resolution {}: expected a positive size in metres",
            args.resolution
        );
    }
    let reach = g.range_max_m.clamp(1.0, 30.0) + 1.0;
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for (_, p) in &poses {
        lo = lo.inf(&p.translation.vector);
        hi = hi.sup(&p.translation.vector);
    }
    let (lo, hi) = (lo.add_scalar(-reach), hi.add_scalar(reach));
    let cells = ((hi - lo) / args.resolution).map(|v| v.ceil() + 1.0);
    let n = cells.x * cells.y;
    if n.is_nan() || n > MAX_MAP_CELLS as f64 {
        bail!(
            "a map fused from these scans would be {:.0}×{:.0} cells at {} m: the poses span too far",
            cells.x,
            cells.y,
            args.resolution
        );
    }
    let size = cells.map(|v| v as usize);
    let mut map = OccupancyGrid::new(
        size.x,
        size.y,
        args.resolution,
        Point2::from(lo),
        Cell::Unknown,
    );
    let mut fuser = ScanFuser::new(FusionRule::LogOdds(LogOddsModel::default()), &map);
    let mut series = Vec::new();
    let (mut t0, mut bad) = (None, 0u64);
    read_messages(&args.recording, |m| {
        let t0 = *t0.get_or_insert(m.log_time_ns);
        if m.topic != args.scan_topic {
            return;
        }
        let t = m.log_time_ns.saturating_sub(t0) as f64 * 1e-9;
        let (Ok(s), Some(pose)) = (
            vantage_ros2::decode::<ros::LaserScan>(m.data),
            pose_at(&poses, t),
        ) else {
            bad += 1;
            return;
        };
        let scan = RangeScan {
            map_from_sensor: pose,
            angles: ScanAngles {
                angle_min_rad: f64::from(s.angle_min),
                angle_increment_rad: f64::from(s.angle_increment),
            },
            limits: RangeLimits {
                range_min_m: f64::from(s.range_min).max(0.0),
                range_max_m: f64::from(s.range_max),
                zero_is_no_return: false,
            },
            ranges_m: &s.ranges,
        };
        if fuser.fuse(&mut map, &scan).newly_known > 0 || series.is_empty() {
            let known = map.cells().iter().filter(|c| **c != Cell::Unknown).count();
            series.push((t, known, known));
        }
    })?;
    if bad > 0 {
        g.bad(
            &args.scan_topic,
            format!("{bad} scans undecodable or without a pose within {MAX_POSE_GAP_S} s"),
        );
    }
    g.series = series;
    g.last_map = Some(map);
    Ok(())
}

/// Runs `vantage replay`.
pub fn run(args: ReplayArgs) -> Result<()> {
    let mut g = Gathered::default();
    let read: ReadSummary = read_messages(&args.recording, |m| g.take(m, &args))?;
    if g.maps == 0 {
        if g.scans == 0 {
            bail!(
                "{}: no {} and no {} to replay ({} messages on {} channels)",
                args.recording.display(),
                args.map_topic,
                args.scan_topic,
                read.messages,
                read.channels
            );
        }
        fuse_scans(&args, &mut g)?;
    }
    let map = g.last_map.clone().context("no map")?;
    let (explorable, explorable_from) = match (
        &g.mask,
        g.run_info
            .as_ref()
            .and_then(|r| r["explorable_cells"].as_u64()),
    ) {
        (Some(mask), _) => (
            mask.cells().iter().filter(|c| **c == Cell::Free).count(),
            "the world's explorable area (/vantage/explorable)",
        ),
        (None, Some(n)) if n > 0 => (n as usize, "explorable_cells of /vantage/run"),
        _ => (
            g.series.last().map_or(0, |p| p.1),
            "the cells known at the end (no ground truth)",
        ),
    };
    let masked = g.mask.is_some();
    let progress: Vec<(f64, f64)> = g
        .series
        .iter()
        .map(|(t, all, inside)| {
            (
                *t,
                (if masked { *inside } else { *all }) as f64 / explorable.max(1) as f64,
            )
        })
        .collect();
    let need_known = |f: f64| {
        g.series
            .iter()
            .find(|(_, all, inside)| {
                (if masked { *inside } else { *all }) as f64 >= f * explorable as f64
            })
            .map(|p| p.0)
    };
    let poses = g.poses();
    let distance_m: f64 = poses
        .windows(2)
        .map(|w| (w[1].1.translation.vector - w[0].1.translation.vector).norm())
        .sum();
    let known = map.cells().iter().filter(|c| **c != Cell::Unknown).count();
    let summary = json!({
        "recording": args.recording.display().to_string(),
        "source": g.run_info.as_ref().and_then(|r| r.get("source").cloned()),
        "world": g.run_info.as_ref().and_then(|r| r.get("world").cloned()),
        "explored_fraction": progress.last().map_or(0.0, |p| p.1),
        "explorable_cells": explorable,
        "explorable_from": explorable_from,
        "time_to_90_s": need_known(0.90),
        "time_to_95_s": need_known(0.95),
        "time_to_99_s": need_known(0.99),
        "end_time_s": g.end_s,
        "known_cells": known,
        "known_area_m2": known as f64 * map.resolution_m().powi(2),
        "distance_m": distance_m,
        "maps": g.maps,
        "map_fused_from_scans": g.maps == 0,
        "scans": g.scans,
        "poses": poses.len(),
        "messages": read.messages,
        "cut_short": read.cut_short,
        "undecodable": g.bad.iter().map(|(k, (n, why))| (k.clone(), json!({"count": n, "first": why}))).collect::<serde_json::Map<_, _>>(),
    });
    let metrics = json!({
        "summary": summary,
        "progress": progress,
        "trajectory_m": poses.iter().map(|(t, p)| (*t, p.translation.x, p.translation.y, p.rotation.angle())).collect::<Vec<_>>(),
        "recorded_run": g.run_info,
        "recorded_metrics": g.recorded_metrics,
    });
    write_folder(&args.out, &metrics, &map, poses, &progress)?;
    if args.json {
        println!("{summary}");
    } else {
        print_summary(&args, &summary);
    }
    if let Some(why) = &read.cut_short {
        eprintln!(
            "warning: {} ends early ({why}): replayed up to its last whole chunk",
            args.recording.display()
        );
    }
    Ok(())
}

fn write_folder(
    dir: &Path,
    metrics: &serde_json::Value,
    map: &OccupancyGrid,
    poses: &[(f64, Isometry2<f64>)],
    progress: &[(f64, f64)],
) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let path = dir.join("metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(metrics)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    // At most one pose a cell moved: a long recording's odometry draws the same path.
    let mut trajectory: Vec<(GridPose, bool)> = Vec::new();
    for (_, p) in poses {
        let g = map.grid_pose_from_map(p);
        if trajectory
            .last()
            .is_none_or(|(q, _)| (q.position - g.position).norm() >= 0.5)
        {
            trajectory.push((g, false));
        }
    }
    let png = render::render_run(&render::RunPicture {
        map,
        truth: None,
        trajectory,
        last_plan: None,
        body_radius_m: 0.0,
        progress,
    });
    png.save(&dir.join("map.png"))?;
    vantage_core::mapfile::save_map_yaml(map, &dir.join("map.yaml"))
        .with_context(|| format!("cannot write {}/map.yaml", dir.display()))?;
    Ok(())
}

fn print_summary(args: &ReplayArgs, s: &serde_json::Value) {
    let min = |k: &str| {
        s[k].as_f64()
            .map_or_else(|| "–".to_string(), |v| format!("{:.1} min", v / 60.0))
    };
    println!("replay of {}", args.recording.display());
    println!(
        "  explored     {:.1} % of {} cells ({})",
        100.0 * s["explored_fraction"].as_f64().unwrap_or(0.0),
        s["explorable_cells"],
        s["explorable_from"].as_str().unwrap_or_default()
    );
    println!(
        "  time to      90 %: {}, 95 %: {}, 99 %: {}",
        min("time_to_90_s"),
        min("time_to_95_s"),
        min("time_to_99_s")
    );
    println!(
        "  recording    {:.1} s, {} maps, {} scans, {} poses, {:.1} m driven",
        s["end_time_s"].as_f64().unwrap_or(0.0),
        s["maps"],
        s["scans"],
        s["poses"],
        s["distance_m"].as_f64().unwrap_or(0.0)
    );
    println!(
        "  wrote        {0}/metrics.json, {0}/map.png, {0}/map.yaml",
        args.out.display()
    );
}

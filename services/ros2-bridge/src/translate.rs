//! The bridge's translations between ROS 2 messages and Vantage's, pure and tested here:
//!
//! * time: ROS stamps (ns since the robot clock's epoch) → run seconds since the bridge's first
//!   message ([`RunClock`]);
//! * odometry: the `odom` pose of `base_footprint`, checked for jumps ([`OdomFilter`]), kept in a
//!   short history ([`PoseHistory`]) so each beam of a scan gets the pose at its own time;
//! * scans: a spinning lidar takes its beams over `scan_time` (0.2 s for an LDS-01 at 5 Hz; a
//!   Burger turning at 2.84 rad/s turns 0.57 rad meanwhile). [`deskew`] moves every return into
//!   the sensor frame at the scan's middle and bins it back on the scan's angles, so the mapper
//!   fuses one consistent scan from one pose;
//! * commands: Vantage's `cmd_vel` → `linear.x` and `angular.z` within the profile's limits;
//! * views: Vantage's map, candidates, next-best view and path → rviz2's message types;
//! * SLAM mode: `map → odom` from `/tf` ([`map_from_odom`]) and SLAM's `/map` as Vantage's map
//!   ([`vantage_map`]).
//!
//! Frames: Vantage's `map` frame is ROS's `odom` frame in odometry mode (the map is built in the
//! frame the robot's odometry is in), and ROS's `map` frame in SLAM mode.

use std::collections::{BTreeMap, VecDeque};
use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry2, Point2};
use vantage_core::motion::RobotProfile;
use vantage_msgs::Exploration;
use vantage_ros2::msg as ros;

pub use vantage_ros2::convert::{planar_pose, ros_map, ros_path, ros_pose, ros_pose_array};

/// Run time from ROS stamps: seconds since the first stamp the bridge saw.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunClock {
    epoch_ns: Option<i64>,
}

impl RunClock {
    /// Seconds of `stamp` since the first stamp passed here (which becomes 0).
    pub fn run_time_s(&mut self, stamp: &ros::Time) -> f64 {
        let ns = stamp.as_nanos();
        let epoch = *self.epoch_ns.get_or_insert(ns);
        (ns - epoch) as f64 * 1e-9
    }

    /// The ROS time of run time `t_s` (for outgoing stamps); the Unix epoch before any stamp.
    pub fn ros_time(&self, t_s: f64) -> ros::Time {
        let ns = self.epoch_ns.unwrap_or(0) as f64 + t_s * 1e9;
        ros::Time::from_secs_f64(ns * 1e-9)
    }
}

/// A pose at a time, interpolated in a short history.
#[derive(Debug, Clone, Default)]
pub struct PoseHistory {
    poses: VecDeque<(f64, Isometry2<f64>)>,
}

/// Seconds of history kept.
const HISTORY_S: f64 = 2.0;

impl PoseHistory {
    /// Adds the pose at run time `t_s` (older or equal times are ignored).
    pub fn push(&mut self, t_s: f64, pose: Isometry2<f64>) {
        if self.poses.back().is_some_and(|(t, _)| *t >= t_s) {
            return;
        }
        self.poses.push_back((t_s, pose));
        while self.poses.front().is_some_and(|(t, _)| t_s - t > HISTORY_S) {
            self.poses.pop_front();
        }
    }

    /// Forgets every pose (after an odometry reset).
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// How far `t_s` lies outside the history (0 inside it), s; infinite when it is empty.
    pub fn outside_by(&self, t_s: f64) -> f64 {
        match (self.poses.front(), self.poses.back()) {
            (Some(first), Some(last)) => (first.0 - t_s).max(t_s - last.0).max(0.0),
            _ => f64::INFINITY,
        }
    }

    /// The newest pose and its time.
    pub fn latest(&self) -> Option<(f64, Isometry2<f64>)> {
        self.poses.back().copied()
    }

    /// The pose at `t_s`: interpolated between the poses around it, the nearest end outside.
    pub fn at(&self, t_s: f64) -> Option<Isometry2<f64>> {
        if !t_s.is_finite() {
            return None;
        }
        let (first, last) = (self.poses.front()?, self.poses.back()?);
        if t_s <= first.0 {
            return Some(first.1);
        }
        if t_s >= last.0 {
            return Some(last.1);
        }
        let i = self.poses.partition_point(|(t, _)| *t <= t_s);
        let ((t0, a), (t1, b)) = (self.poses[i - 1], self.poses[i]);
        let s = ((t_s - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let xy = a.translation.vector.lerp(&b.translation.vector, s);
        let turn = (b.rotation * a.rotation.inverse()).angle();
        Some(Isometry2::new(xy, a.rotation.angle() + s * turn))
    }
}

/// Drops odometry that jumps (a pose the robot cannot have reached since the last one), and
/// accepts a new origin after [`RESET_AFTER`] consistent jumped samples (the base restarted).
#[derive(Debug, Clone)]
pub struct OdomFilter {
    last: Option<(f64, Isometry2<f64>)>,
    rejected: u32,
    max_speed_mps: f64,
    max_yaw_rate_radps: f64,
}

/// Consecutive jumped samples after which the odometry is taken as reset.
pub const RESET_AFTER: u32 = 5;

/// What [`OdomFilter::check`] says of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdomVerdict {
    /// Plausible: use it.
    Accept,
    /// A jump: drop it.
    Jump,
    /// The odometry restarted from another origin: use it, and forget the old poses.
    Reset,
    /// The stamp went backwards: drop it.
    Backwards,
}

impl OdomFilter {
    /// A filter for a robot with these limits.
    pub fn new(profile: &RobotProfile) -> Self {
        Self {
            last: None,
            rejected: 0,
            max_speed_mps: profile.max_speed_mps,
            max_yaw_rate_radps: profile.max_yaw_rate_radps,
        }
    }

    /// Judges the pose at run time `t_s`. Slack: twice the limits, plus 0.25 m and 0.5 rad.
    pub fn check(&mut self, t_s: f64, pose: Isometry2<f64>) -> OdomVerdict {
        let Some((t0, p0)) = self.last else {
            self.last = Some((t_s, pose));
            return OdomVerdict::Accept;
        };
        if t_s < t0 {
            // A clock that went back for good (the robot or the simulator restarted) is a reset too.
            self.rejected += 1;
            if self.rejected >= RESET_AFTER {
                self.last = Some((t_s, pose));
                self.rejected = 0;
                return OdomVerdict::Reset;
            }
            return OdomVerdict::Backwards;
        }
        let dt = t_s - t0;
        let moved = (pose.translation.vector - p0.translation.vector).norm();
        let turned = (pose.rotation * p0.rotation.inverse()).angle().abs();
        let plausible = moved <= 2.0 * self.max_speed_mps * dt + 0.25
            && turned <= 2.0 * self.max_yaw_rate_radps * dt + 0.5;
        if plausible {
            self.last = Some((t_s, pose));
            self.rejected = 0;
            return OdomVerdict::Accept;
        }
        self.rejected += 1;
        if self.rejected >= RESET_AFTER {
            self.last = Some((t_s, pose));
            self.rejected = 0;
            return OdomVerdict::Reset;
        }
        OdomVerdict::Jump
    }
}

/// Why a ROS scan is not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanFault {
    /// No beams.
    NoBeams,
    /// More beams than any lidar has.
    TooManyBeams,
    /// A non-finite or zero angle increment, a non-finite angle or time, or range limits that are
    /// not `0 ≤ min < max`.
    BadGeometry,
    /// `intensities` is neither empty nor one per beam.
    IntensityCount,
    /// No odometry yet to place the scan.
    NoPose,
    /// The scan's middle lies more than [`MAX_OUTSIDE_HISTORY_S`] outside the odometry history
    /// (odometry lagging or stopped, or stamps from another clock).
    OutsideHistory,
}

/// How far (s) a scan's middle may lie outside the odometry history and still be placed at the
/// history's nearest end.
pub const MAX_OUTSIDE_HISTORY_S: f64 = 0.25;

impl ScanFault {
    /// A short name, for the fault counters.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::NoBeams => "scan with no beams",
            Self::TooManyBeams => "scan with more than 100 000 beams",
            Self::BadGeometry => "scan with non-finite or inconsistent angles or limits",
            Self::IntensityCount => "scan whose intensities do not match its ranges",
            Self::NoPose => "scan before any odometry",
            Self::OutsideHistory => "scan whose time is outside the odometry history",
        }
    }
}

/// A scan placed in Vantage's map frame: the sensor's pose at the reference time and the ranges
/// on the scan's own angles, as seen from there.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedScan {
    /// Run time the scan is stamped with (its middle), s.
    pub t_s: f64,
    /// Sensor pose in the map frame at `t_s`.
    pub map_from_sensor: Isometry2<f64>,
    /// Ranges, m, one per beam of the original scan (NaN where a moved return left a gap).
    pub ranges_m: Vec<f32>,
}

/// The largest beam count accepted.
const MAX_BEAMS: usize = 100_000;

/// Checks `scan` and places it: each return at the pose of its own beam time
/// (`t_first_s + i · time_increment`), re-expressed from the sensor pose at the scan's middle and
/// binned back on the scan's angles (nearest bin, the nearer return wins; a full-turn scan wraps).
/// Beams without a usable return (0, ∞, NaN, out of limits) keep their reading in their own bin.
pub fn deskew(
    scan: &ros::LaserScan,
    t_first_s: f64,
    history: &PoseHistory,
    base_from_sensor: &Isometry2<f64>,
) -> Result<PlacedScan, ScanFault> {
    let n = scan.ranges.len();
    if n == 0 {
        return Err(ScanFault::NoBeams);
    }
    if n > MAX_BEAMS {
        return Err(ScanFault::TooManyBeams);
    }
    if !scan.intensities.is_empty() && scan.intensities.len() != n {
        return Err(ScanFault::IntensityCount);
    }
    let (a0, inc) = (f64::from(scan.angle_min), f64::from(scan.angle_increment));
    let dt = f64::from(scan.time_increment);
    let (rmin, rmax) = (scan.range_min, scan.range_max);
    let geometry_ok = a0.is_finite()
        && inc.is_finite()
        && inc != 0.0
        && (inc * n as f64).abs() <= TAU + inc.abs() + 1e-3
        && dt.is_finite()
        && rmin.is_finite()
        && rmax.is_finite()
        && rmin >= 0.0
        && rmin < rmax;
    if !geometry_ok {
        return Err(ScanFault::BadGeometry);
    }
    let duration = dt.abs() * (n - 1) as f64;
    let t_mid = t_first_s + duration / 2.0;
    let sensor_at = |t: f64| history.at(t).map(|p| p * base_from_sensor);
    let reference = sensor_at(t_mid).ok_or(ScanFault::NoPose)?;
    if history.outside_by(t_mid) > MAX_OUTSIDE_HISTORY_S {
        return Err(ScanFault::OutsideHistory);
    }
    if duration == 0.0 {
        return Ok(PlacedScan {
            t_s: t_mid,
            map_from_sensor: reference,
            ranges_m: scan.ranges.clone(),
        });
    }
    let full_turn = (inc * n as f64).abs() >= TAU - inc.abs() * 1.5;
    let a_mid = a0 + inc * (n - 1) as f64 / 2.0;
    let ref_from_map = reference.inverse();
    let hit = |r: f32| r.is_finite() && r >= rmin && r <= rmax && r > 0.0;
    let no_return = |r: f32| r == f32::INFINITY || (r.is_finite() && r > rmax);
    // Returns and no-return beams move to their bin as seen from the middle pose (a no-return
    // beam along its direction at range_max); invalid beams (0, NaN, too near) mark nothing
    // wherever they are, so they stay.
    let mut out: Vec<f32> = scan
        .ranges
        .iter()
        .map(|&r| if hit(r) || no_return(r) { f32::NAN } else { r })
        .collect();
    let mut place = |i: usize, r: f64, no_return_reading: Option<f32>| {
        let Some(sensor) = sensor_at(t_first_s + dt.abs() * i as f64) else {
            return;
        };
        let a = a0 + inc * i as f64;
        let p = ref_from_map * (sensor * Point2::new(r * a.cos(), r * a.sin()));
        // The bin of p's direction, its angle taken within half a turn of the scan's middle.
        let rel = (p.y.atan2(p.x) - a_mid + PI).rem_euclid(TAU) - PI;
        let mut k = ((a_mid + rel - a0) / inc).round();
        if full_turn {
            k = k.rem_euclid(n as f64);
        }
        if !(0.0..n as f64).contains(&k) {
            return;
        }
        let slot = &mut out[k as usize];
        match no_return_reading {
            // A return: the nearer wins; one that moved outside the limits marks nothing.
            None => {
                let range = p.coords.norm() as f32;
                let keep = range >= rmin && range <= rmax;
                if keep && (slot.is_nan() || !hit(*slot) || range < *slot) {
                    *slot = range;
                }
            }
            // No return: only into a bin that nothing else reached.
            Some(v) => {
                if slot.is_nan() {
                    *slot = v;
                }
            }
        }
    };
    for (i, &r) in scan.ranges.iter().enumerate() {
        if hit(r) {
            place(i, f64::from(r), None);
        }
    }
    for (i, &r) in scan.ranges.iter().enumerate() {
        if no_return(r) {
            place(i, f64::from(rmax), Some(r));
        }
    }
    Ok(PlacedScan {
        t_s: t_mid,
        map_from_sensor: reference,
        ranges_m: out,
    })
}

/// The bridge hop of a scan: wall time from its arrival at the bridge to the first Vantage map
/// that holds it (the mapper stamps each map with its newest scan's time, so a map answers every
/// forwarded scan up to its stamp). For the p50 / p95 the bridge logs when it stops.
#[derive(Debug, Clone, Default)]
pub struct HopLatency {
    pending: VecDeque<(f64, std::time::Instant)>,
    samples_ms: Vec<f64>,
}

/// Forwarded scans awaiting their map (older ones are dropped: the mapper fell behind or lost them).
const HOP_PENDING: usize = 64;
/// Samples kept (about 55 h at 5 Hz).
const HOP_SAMPLES: usize = 1 << 20;

impl HopLatency {
    /// A scan stamped `stamp_s` (Vantage's seconds) that arrived at `arrived` went to the mapper.
    pub fn scan_forwarded(&mut self, stamp_s: f64, arrived: std::time::Instant) {
        if self.pending.len() >= HOP_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back((stamp_s, arrived));
    }

    /// A map stamped `stamp_s` came back at `at`: every pending scan up to that stamp is in it.
    pub fn map_received(&mut self, stamp_s: f64, at: std::time::Instant) {
        while let Some(&(t, arrived)) = self.pending.front() {
            if t > stamp_s {
                break;
            }
            self.pending.pop_front();
            if self.samples_ms.len() < HOP_SAMPLES {
                self.samples_ms
                    .push(at.saturating_duration_since(arrived).as_secs_f64() * 1e3);
            }
        }
    }

    /// (scans measured, p50 ms, p95 ms, max ms), or `None` before any.
    pub fn summary(&self) -> Option<(usize, f64, f64, f64)> {
        if self.samples_ms.is_empty() {
            return None;
        }
        let mut s = self.samples_ms.clone();
        s.sort_by(f64::total_cmp);
        let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
        Some((s.len(), at(0.5), at(0.95), s[s.len() - 1]))
    }
}

/// Counts bad input by kind and says when to log: the first of each kind, then at every power
/// of two (so a flood logs a handful of lines, and every kind is seen).
#[derive(Debug, Clone, Default)]
pub struct Faults {
    counts: BTreeMap<&'static str, u64>,
}

impl Faults {
    /// Counts one fault of `kind`; true when it should be logged.
    pub fn count(&mut self, kind: &'static str) -> bool {
        let c = self.counts.entry(kind).or_insert(0);
        *c += 1;
        c.is_power_of_two()
    }

    /// How many of `kind` were counted.
    pub fn of(&self, kind: &str) -> u64 {
        self.counts.get(kind).copied().unwrap_or(0)
    }

    /// Every kind with its count.
    pub fn all(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }
}

/// The ROS command for Vantage's `cmd_vel`: forward speed and yaw rate within the profile's
/// limits (a unicycle: the sideways part is dropped); anything non-finite is 0.
pub fn ros_command(cmd: &vantage_msgs::Twist, profile: &RobotProfile) -> ros::Twist {
    let clamp = |v: f64, max: f64| {
        if v.is_finite() {
            v.clamp(-max, max)
        } else {
            0.0
        }
    };
    ros::Twist::planar(
        clamp(cmd.linear_mps.x, profile.max_speed_mps),
        clamp(cmd.angular_radps, profile.max_yaw_rate_radps),
    )
}

/// The `/vantage/status` word: the tracker's word on the exploration
/// ([`Exploration::word`]: `waiting`, `exploring`, `global`, `stopped`, `halted`, `returning`,
/// `complete`), but `stopped` while the robot's input is stale (the bridge holds the robot) or no
/// tracker is heard; `complete` stays `complete`.
pub fn status_word(tracker: Option<Exploration>, input_stale: bool) -> &'static str {
    match tracker {
        Some(Exploration::Complete) => Exploration::Complete.word(),
        _ if input_stale => Exploration::Stopped.word(),
        Some(e) => e.word(),
        None => Exploration::Stopped.word(),
    }
}

/// The `/vantage/status` text: `<phase> explored_m2=<area> known_cells=<n>` (one line, stable
/// keys, so `ros2 topic echo` and scripts read it alike).
pub fn status_text(word: &str, map: Option<&vantage_msgs::OccupancyGrid>) -> String {
    let (known, area) = map.map_or((0, 0.0), |m| {
        let known = m.data.iter().filter(|v| **v >= 0).count();
        (
            known,
            known as f64 * m.info.resolution_m * m.info.resolution_m,
        )
    });
    format!("{word} explored_m2={area:.2} known_cells={known}")
}

/// The planar `map → odom` transform in a `/tf` message (the last one from `map_frame` to
/// `odom_frame`; frame names compared without a leading '/'), if any, and finite.
pub fn map_from_odom(
    tf: &ros::TfMessage,
    map_frame: &str,
    odom_frame: &str,
) -> Option<Isometry2<f64>> {
    let bare = |f: &str| f.trim_start_matches('/').to_owned();
    let (parent, child) = (bare(map_frame), bare(odom_frame));
    tf.transforms
        .iter()
        .rev()
        .find(|t| bare(&t.header.frame_id) == parent && bare(&t.child_frame_id) == child)
        .and_then(|t| {
            let pose = ros::Pose {
                position: ros::Point {
                    x: t.transform.translation.x,
                    y: t.transform.translation.y,
                    z: 0.0,
                },
                orientation: t.transform.rotation,
            };
            planar_pose(&pose)
        })
}

/// Why a SLAM map is not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapFault {
    /// `data` does not hold `width × height` cells.
    DataLength,
    /// No cells, or more than [`MAX_MAP_SIDE`] a side.
    Size,
    /// A resolution that is not finite and in (0, 10] m, or an origin that is not finite.
    Geometry,
}

impl MapFault {
    /// A short name, for the fault counters.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::DataLength => "map whose data length is not width × height",
            Self::Size => "map with no cells or more than 10 000 a side",
            Self::Geometry => "map with a bad resolution or origin",
        }
    }
}

/// The largest SLAM map side accepted, cells (500 m at 0.05 m).
pub const MAX_MAP_SIDE: u32 = 10_000;

/// Vantage's map of a SLAM map (`/map`): the same cells, values made conservative as map_server
/// reads them — ≥ 65 occupied (100), ≤ 25 free (0), anything between or negative unknown (−1).
pub fn vantage_map(
    m: &ros::OccupancyGrid,
    robot_id: &str,
    seq: u64,
    t_s: f64,
) -> Result<vantage_msgs::OccupancyGrid, MapFault> {
    let (w, h) = (m.info.width, m.info.height);
    if w == 0 || h == 0 || w > MAX_MAP_SIDE || h > MAX_MAP_SIDE {
        return Err(MapFault::Size);
    }
    if m.data.len() != w as usize * h as usize {
        return Err(MapFault::DataLength);
    }
    let res = f64::from(m.info.resolution);
    let origin = planar_pose(&m.info.origin).ok_or(MapFault::Geometry)?;
    if origin.translation.vector.norm() > 1e6 {
        return Err(MapFault::Geometry);
    }
    // Vantage's planners take axis-aligned grids (SLAM maps are).
    if !(res.is_finite() && res > 0.0 && res <= 10.0) || origin.rotation.angle().abs() > 1e-9 {
        return Err(MapFault::Geometry);
    }
    let data = m
        .data
        .iter()
        .map(|&v| match v {
            65..=100 => 100,
            0..=25 => 0,
            _ => -1,
        })
        .collect();
    Ok(vantage_msgs::OccupancyGrid {
        header: vantage_msgs::Header::new(
            robot_id,
            seq,
            vantage_msgs::Stamp::sim(t_s),
            vantage_msgs::frames::MAP,
        ),
        info: vantage_msgs::MapMetaData {
            resolution_m: res,
            width: w,
            height: h,
            map_from_grid: origin,
        },
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn a_map_answers_every_forwarded_scan_up_to_its_stamp() {
        let t0 = std::time::Instant::now();
        let ms = |k: u64| t0 + std::time::Duration::from_millis(k);
        let mut h = HopLatency::default();
        assert_eq!(h.summary(), None);
        h.scan_forwarded(1.0, ms(0));
        h.scan_forwarded(1.2, ms(200));
        h.scan_forwarded(1.4, ms(400));
        // A map of scan 1.2 (the mapper fused two at once): scans 1.0 and 1.2 measured.
        h.map_received(1.2, ms(210));
        // An older map again measures nothing; scan 1.4's map does.
        h.map_received(1.2, ms(300));
        h.map_received(1.4, ms(430));
        let (n, p50, p95, max) = h.summary().expect("three");
        assert_eq!(n, 3);
        assert!((p50 - 30.0).abs() < 1e-6, "{p50}");
        assert!(
            (max - 210.0).abs() < 1e-6 && (p95 - 210.0).abs() < 1e-6,
            "{p95} {max}"
        );
    }
    use std::f64::consts::{PI, TAU};

    fn scan_of(ranges: Vec<f32>, time_increment: f32) -> ros::LaserScan {
        let n = ranges.len();
        ros::LaserScan {
            angle_min: 0.0,
            angle_max: (TAU - TAU / n as f64) as f32,
            angle_increment: (TAU / n as f64) as f32,
            time_increment,
            scan_time: 0.2,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..ros::LaserScan::default()
        }
    }

    #[test]
    fn history_interpolates_position_and_the_short_way_round() {
        let mut h = PoseHistory::default();
        h.push(0.0, Isometry2::new(Vector2::new(0.0, 0.0), PI - 0.1));
        h.push(1.0, Isometry2::new(Vector2::new(1.0, 2.0), -PI + 0.1));
        let mid = h.at(0.5).unwrap();
        assert!((mid.translation.vector - Vector2::new(0.5, 1.0)).norm() < 1e-12);
        // Through ±π, not through 0.
        assert!(
            mid.rotation.angle().abs() > PI - 1e-9,
            "{}",
            mid.rotation.angle()
        );
        assert_eq!(h.at(-5.0).unwrap().translation.x, 0.0);
        assert_eq!(h.at(5.0).unwrap().translation.x, 1.0);
        h.push(0.5, Isometry2::identity()); // older than the newest: ignored
        assert_eq!(h.latest().unwrap().0, 1.0);
        assert!(PoseHistory::default().at(0.0).is_none());
    }

    #[test]
    fn a_turning_robot_sees_a_round_room_round_after_deskewing() {
        // A 2 m round room around the robot, 360 beams over 0.2 s while it turns at 2.84 rad/s.
        let n = 360;
        let dt = 0.2 / n as f64;
        let w = 2.84;
        let mut h = PoseHistory::default();
        for k in 0..=30 {
            let t = k as f64 * 0.01;
            h.push(t, Isometry2::new(Vector2::new(1.0, 1.0), w * t));
        }
        // The beam at angle a, taken at t_i, points at world angle yaw(t_i) + a; the wall at 2 m
        // from (1, 1) is 2 m away whatever the angle: every range is 2. To see the skew, put a
        // corner: the wall is at 1 m for world angles in [0, π/2), else 2 m.
        let world_range = |world_angle: f64| {
            if world_angle.rem_euclid(TAU) < PI / 2.0 {
                1.0
            } else {
                2.0
            }
        };
        let ranges: Vec<f32> = (0..n)
            .map(|i| {
                let a = TAU * i as f64 / n as f64;
                world_range(w * dt * i as f64 + a) as f32
            })
            .collect();
        let scan = scan_of(ranges.clone(), dt as f32);
        let placed = deskew(&scan, 0.0, &h, &Isometry2::identity()).unwrap();
        let yaw_mid = w * 0.1 * (n - 1) as f64 / n as f64;
        assert!((placed.map_from_sensor.rotation.angle() - yaw_mid).abs() < 1e-6);
        assert!((placed.t_s - 0.1 * (n - 1) as f64 / n as f64).abs() < 1e-6);
        // Every placed range agrees with the world seen from the middle pose (bins off by one
        // at the corner's edges aside), while the raw scan is off by up to 0.57 rad.
        let wrong = |r: &[f32]| {
            (0..n)
                .filter(|&k| {
                    let a = TAU * k as f64 / n as f64;
                    !r[k].is_nan() && (f64::from(r[k]) - world_range(yaw_mid + a)).abs() > 1e-3
                })
                .count()
        };
        assert!(
            wrong(&placed.ranges_m) <= 4,
            "deskewed: {} wrong",
            wrong(&placed.ranges_m)
        );
        assert!(wrong(&ranges) > 15, "raw: {} wrong", wrong(&ranges));
        // Turning with the spin, the beams spread over 1.09 turns: about one bin in eleven is
        // left empty (NaN: marks nothing) and the overlap at the wrap keeps the nearer return.
        let gaps = placed.ranges_m.iter().filter(|r| r.is_nan()).count();
        assert!(gaps <= n / 10, "{gaps} gaps");
    }

    #[test]
    fn a_scan_at_rest_is_unchanged_and_markers_keep_their_bins() {
        let mut h = PoseHistory::default();
        h.push(0.0, Isometry2::new(Vector2::new(2.0, 3.0), 0.5));
        let mut ranges = vec![1.5f32; 360];
        ranges[10] = f32::INFINITY;
        ranges[11] = 0.0;
        ranges[12] = f32::NAN;
        ranges[13] = 0.05; // below range_min
        let placed = deskew(
            &scan_of(ranges.clone(), 0.0005),
            0.0,
            &h,
            &Isometry2::identity(),
        )
        .unwrap();
        for (i, (a, b)) in ranges.iter().zip(&placed.ranges_m).enumerate() {
            assert!(
                a.to_bits() == b.to_bits() || (a - b).abs() < 1e-5,
                "beam {i}: {a} → {b}"
            );
        }
        let offset = Isometry2::new(Vector2::new(-0.032, 0.0), 0.0);
        let placed = deskew(&scan_of(ranges, 0.0), 0.0, &h, &offset).unwrap();
        assert!(
            (placed.map_from_sensor.translation.vector
                - Vector2::new(2.0 - 0.032 * 0.5f64.cos(), 3.0 - 0.032 * 0.5f64.sin()))
            .norm()
                < 1e-12
        );
    }

    #[test]
    fn bad_scans_are_refused_by_kind() {
        let mut h = PoseHistory::default();
        let id = Isometry2::identity();
        assert_eq!(
            deskew(&scan_of(vec![1.0; 4], 0.0), 0.0, &h, &id),
            Err(ScanFault::NoPose)
        );
        h.push(0.0, id);
        assert_eq!(
            deskew(&scan_of(vec![], 0.0), 0.0, &h, &id),
            Err(ScanFault::NoBeams)
        );
        let mut s = scan_of(vec![1.0; 4], 0.0);
        s.angle_increment = 0.0;
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::BadGeometry));
        s.angle_increment = f32::NAN;
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::BadGeometry));
        let mut s = scan_of(vec![1.0; 4], 0.0);
        s.range_max = 0.1;
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::BadGeometry));
        let mut s = scan_of(vec![1.0; 4], 0.0);
        s.angle_increment = 3.0; // 4 beams × 3 rad: more than a turn
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::BadGeometry));
        let mut s = scan_of(vec![1.0; 4], 0.0);
        s.intensities = vec![1.0; 3];
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::IntensityCount));
        let mut s = scan_of(vec![1.0; 4], f32::INFINITY);
        s.time_increment = f32::INFINITY;
        assert_eq!(deskew(&s, 0.0, &h, &id), Err(ScanFault::BadGeometry));
    }

    #[test]
    fn odometry_jumps_are_dropped_and_a_restart_is_taken_after_five() {
        let p = RobotProfile::turtlebot3_burger();
        let mut f = OdomFilter::new(&p);
        let at = |x: f64| Isometry2::new(Vector2::new(x, 0.0), 0.0);
        assert_eq!(f.check(0.0, at(0.0)), OdomVerdict::Accept);
        assert_eq!(f.check(0.1, at(0.02)), OdomVerdict::Accept);
        assert_eq!(f.check(0.05, at(0.02)), OdomVerdict::Backwards);
        assert_eq!(f.check(0.12, at(0.02)), OdomVerdict::Accept);
        for k in 1..RESET_AFTER {
            assert_eq!(
                f.check(0.1 + 0.1 * f64::from(k), at(5.0)),
                OdomVerdict::Jump
            );
        }
        assert_eq!(f.check(1.0, at(5.0)), OdomVerdict::Reset);
        assert_eq!(f.check(1.1, at(5.02)), OdomVerdict::Accept);
        // A jump in yaw alone counts too.
        assert_eq!(
            f.check(1.2, Isometry2::new(Vector2::new(5.02, 0.0), 2.0)),
            OdomVerdict::Jump
        );
    }

    #[test]
    fn commands_stay_within_the_profile_and_drop_sideways_and_nan() {
        let p = RobotProfile::turtlebot3_burger();
        let cmd = |vx: f64, vy: f64, w: f64| vantage_msgs::Twist {
            header: vantage_msgs::Header::new("tb3", 0, vantage_msgs::Stamp::sim(0.0), "base_link"),
            linear_mps: Vector2::new(vx, vy),
            angular_radps: w,
        };
        let t = ros_command(&cmd(1.0, 0.5, -9.0), &p);
        assert_eq!(
            (t.linear.x, t.linear.y, t.angular.z),
            (p.max_speed_mps, 0.0, -p.max_yaw_rate_radps)
        );
        let t = ros_command(&cmd(f64::NAN, 0.0, f64::INFINITY), &p);
        assert_eq!((t.linear.x, t.angular.z), (0.0, 0.0));
        let t = ros_command(&cmd(0.1, 0.0, 0.2), &p);
        assert_eq!((t.linear.x, t.angular.z), (0.1, 0.2));
    }

    #[test]
    fn run_time_counts_from_the_first_stamp_and_maps_back() {
        let mut c = RunClock::default();
        let t0 = ros::Time {
            sec: 1_700_000_000,
            nanosec: 500_000_000,
        };
        assert_eq!(c.run_time_s(&t0), 0.0);
        let t1 = ros::Time {
            sec: 1_700_000_002,
            nanosec: 0,
        };
        assert!((c.run_time_s(&t1) - 1.5).abs() < 1e-9);
        assert_eq!(c.ros_time(1.5), t1);
    }

    #[test]
    fn a_clock_that_goes_back_for_good_is_taken_as_a_reset() {
        let mut f = OdomFilter::new(&RobotProfile::turtlebot3_burger());
        let at = Isometry2::identity();
        assert_eq!(f.check(100.0, at), OdomVerdict::Accept);
        for k in 1..RESET_AFTER {
            assert_eq!(f.check(f64::from(k) * 0.05, at), OdomVerdict::Backwards);
        }
        assert_eq!(f.check(0.3, at), OdomVerdict::Reset);
        assert_eq!(f.check(0.35, at), OdomVerdict::Accept);
    }

    #[test]
    fn scans_outside_the_odometry_history_are_refused() {
        let mut h = PoseHistory::default();
        h.push(0.0, Isometry2::identity());
        h.push(1.0, Isometry2::identity());
        let id = Isometry2::identity();
        assert!(deskew(&scan_of(vec![1.0; 360], 0.0), 1.2, &h, &id).is_ok());
        assert_eq!(
            deskew(&scan_of(vec![1.0; 360], 0.0), 1.5, &h, &id),
            Err(ScanFault::OutsideHistory)
        );
        assert_eq!(
            deskew(&scan_of(vec![1.0; 360], 0.0), -0.5, &h, &id),
            Err(ScanFault::OutsideHistory)
        );
        assert_eq!(h.outside_by(0.5), 0.0);
        assert!(PoseHistory::default().at(f64::NAN).is_none());
        assert!(h.at(f64::NAN).is_none());
    }

    #[test]
    fn a_partial_scan_past_pi_and_its_no_return_beams_move_with_the_turn() {
        // 270° from angle 0 (so past π), 270 beams over 0.2 s while turning at 2 rad/s.
        let n = 270;
        let inc = (1.5 * PI / (n - 1) as f64) as f32;
        let dt = 0.2 / n as f64;
        let mut h = PoseHistory::default();
        for k in 0..=30 {
            let t = f64::from(k) * 0.01;
            h.push(t, Isometry2::new(Vector2::zeros(), 2.0 * t));
        }
        let mut ranges = vec![2.0f32; n];
        for r in ranges.iter_mut().skip(200).take(20) {
            *r = f32::INFINITY;
        }
        let scan = ros::LaserScan {
            angle_min: 0.0,
            angle_increment: inc,
            time_increment: dt as f32,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..ros::LaserScan::default()
        };
        let placed = deskew(&scan, 0.0, &h, &Isometry2::identity()).expect("placed");
        // Returns beyond π (beams 181–269) are kept, not lost to the atan2 wrap.
        let beyond_pi = placed.ranges_m[181..].iter().filter(|r| **r == 2.0).count();
        assert!(beyond_pi > 40, "{beyond_pi} returns kept past π");
        // The no-return run moved by the turn (before the middle: later bins; after: earlier).
        let inf: Vec<usize> = (0..n)
            .filter(|&k| placed.ranges_m[k] == f32::INFINITY)
            .collect();
        assert!(!inf.is_empty());
        let shift = (2.0 * (200.0 * dt - 0.1) / f64::from(inc)).round() as usize;
        assert!(
            inf[0] >= 200 + shift - 1 && inf[0] <= 200 + shift + 1,
            "{inf:?} (shift {shift})"
        );
    }

    #[test]
    fn the_yaw_of_a_quaternion_that_is_not_unit() {
        let q = ros::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.5,
            w: 0.5,
        };
        assert!((q.yaw() - PI / 2.0).abs() < 1e-12);
        let q = ros::Quaternion::from_yaw(-2.5);
        let scaled = ros::Quaternion {
            x: q.x * 3.0,
            y: q.y * 3.0,
            z: q.z * 3.0,
            w: q.w * 3.0,
        };
        assert!((scaled.yaw() + 2.5).abs() < 1e-12);
    }

    #[test]
    fn slam_maps_are_checked_and_made_conservative() {
        let mut m = ros::OccupancyGrid::default();
        m.info.width = 3;
        m.info.height = 2;
        m.info.resolution = 0.05;
        m.info.origin = ros::Pose::planar(-1.0, 2.0, 0.0);
        m.data = vec![-1, 0, 25, 26, 64, 100];
        let v = vantage_map(&m, "tb3", 4, 1.5).expect("map");
        assert_eq!(v.data, [-1, 0, 0, -1, -1, 100]);
        assert_eq!(
            (v.header.seq, v.header.stamp.time_s, v.info.width),
            (4, 1.5, 3)
        );
        assert!((v.info.map_from_grid.translation.x + 1.0).abs() < 1e-12);
        let mut short = m.clone();
        short.data.pop();
        assert_eq!(
            vantage_map(&short, "tb3", 0, 0.0),
            Err(MapFault::DataLength)
        );
        let mut huge = m.clone();
        huge.info.width = MAX_MAP_SIDE + 1;
        assert_eq!(vantage_map(&huge, "tb3", 0, 0.0), Err(MapFault::Size));
        let mut bad = m.clone();
        bad.info.resolution = f32::NAN;
        assert_eq!(vantage_map(&bad, "tb3", 0, 0.0), Err(MapFault::Geometry));
        let mut turned = m;
        turned.info.origin = ros::Pose::planar(0.0, 0.0, 0.3);
        assert_eq!(vantage_map(&turned, "tb3", 0, 0.0), Err(MapFault::Geometry));
    }

    #[test]
    fn map_to_odom_is_read_from_tf() {
        let t = |parent: &str, child: &str, x: f64| ros::TransformStamped {
            header: ros::Header {
                frame_id: parent.into(),
                ..Default::default()
            },
            child_frame_id: child.into(),
            transform: ros::Transform {
                translation: ros::Vector3 { x, y: 0.5, z: 0.0 },
                rotation: ros::Quaternion::from_yaw(0.2),
            },
        };
        let tf = ros::TfMessage {
            transforms: vec![t("odom", "base_footprint", 9.0), t("/map", "odom", 1.0)],
        };
        let mo = map_from_odom(&tf, "map", "odom").expect("map → odom");
        assert!(
            (mo.translation.x - 1.0).abs() < 1e-12 && (mo.rotation.angle() - 0.2).abs() < 1e-12
        );
        assert!(map_from_odom(&tf, "map", "base_link").is_none());
        let mut nan = tf.clone();
        nan.transforms[1].transform.translation.x = f64::NAN;
        assert!(map_from_odom(&nan, "map", "odom").is_none());
    }

    #[test]
    fn faults_log_the_first_of_each_kind_then_powers_of_two() {
        let mut f = Faults::default();
        let logged: Vec<bool> = (0..9).map(|_| f.count("a")).collect();
        assert_eq!(
            logged,
            [true, true, false, true, false, false, false, true, false]
        );
        assert!(f.count("b"));
        assert_eq!((f.of("a"), f.of("b"), f.of("c")), (9, 1, 0));
    }
}

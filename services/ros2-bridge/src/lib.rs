//! The ROS 2 bridge: stands for a real ROS 2 robot (a TurtleBot3 on Jazzy/Kilted with
//! rmw_zenoh, or Humble behind zenoh-bridge-ros2dds) where the sim bridge stands for the
//! simulated one. No ROS installation: the wire is `vantage-ros2`'s.
//!
//! * In from ROS: `/scan` (`sensor_msgs/LaserScan`, best effort) and `/odom`
//!   (`nav_msgs/Odometry`). Odometry is checked for jumps and kept as a short pose history; each
//!   scan is deskewed on it (every beam at the pose of its own time) and published on Vantage's
//!   `scan` with the sensor pose at the scan's middle; odometry goes out on `odom`. Vantage's map
//!   frame is ROS's `odom` frame.
//! * Out to ROS: Vantage's `cmd_vel` as `/cmd_vel` (`geometry_msgs/TwistStamped`, or `Twist` for
//!   Humble), forward speed and yaw rate only, within the profile's limits. A zero command goes
//!   out when Vantage's commands stop coming (`cmd_timeout_s`), when `/scan` or `/odom` go stale
//!   (`input_timeout_s`; commands are then held back) and on shutdown.
//! * Out for rviz2 / Foxglove: `/vantage/map` (`OccupancyGrid`, transient local),
//!   `/vantage/candidates` (`PoseArray`), `/vantage/next_best_view` (`PoseStamped`),
//!   `/vantage/global_path` (`nav_msgs/Path`), `/vantage/status` (`std_msgs/String`:
//!   `exploring|global|complete|stopped explored_m2=… known_cells=…`).
//!
//! Bad input on any ROS topic (CDR that does not decode, a wrong encapsulation, a missing or
//! malformed attachment under rmw_zenoh, a scan with no beams or broken geometry, an odometry jump)
//! is counted by kind, logged at the first and every power of two, and dropped.

pub mod node;
pub mod translate;

use std::time::{Duration, Instant};

use nalgebra::{Isometry2, Vector2};
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::RobotProfile;
use vantage_msgs::{frames, topics, Exploration, Header, Stamp};
use vantage_ros2::msg as ros;
use vantage_ros2::rmw::{check_name, qualified_topic, Attachment, KeyMode, Qos};
use vantage_ros2::{decode, RosMessage};
use vantage_runtime::settings::{positive, robot_profile, section};
use vantage_runtime::RuntimeError;

use crate::node::{session_config, RawSample, RosNode, RosPublisher, RosSubscriber};
use crate::translate::{
    deskew, map_from_odom, planar_pose, ros_command, ros_map, ros_path, ros_pose, ros_pose_array,
    status_text, status_word, vantage_map, Faults, HopLatency, OdomFilter, OdomVerdict,
    PoseHistory, RunClock,
};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    key_mode: String,
    domain_id: u32,
    namespace: String,
    node_name: String,
    connect: Vec<String>,
    listen: Vec<String>,
    scan_topic: String,
    odom_topic: String,
    cmd_vel_topic: String,
    cmd_vel_stamped: bool,
    base_frame: String,
    scan_from_base: Vec<f64>,
    scan_stamp: String,
    cmd_timeout_s: f64,
    input_timeout_s: f64,
    publish_views: bool,
    view_prefix: String,
    view_frame: String,
    status_period_s: f64,
    map_period_s: f64,
    pose_source: String,
    map_topic: String,
    tf_topic: String,
    map_frame: String,
    odom_frame: String,
    slam_map_timeout_s: f64,
    control_topic: String,
}

/// `[ros2_bridge]`, validated.
#[derive(Debug, Clone)]
pub struct Ros2BridgeConfig {
    /// rmw_zenoh (domain in the key) or zenoh-bridge-ros2dds (plain keys).
    pub key_mode: KeyMode,
    /// The node's namespace (absolute), also the namespace of relative topic names.
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Zenoh endpoints to dial (the rmw_zenoh router: `tcp/127.0.0.1:7447`).
    pub connect: Vec<String>,
    /// Zenoh endpoints to listen on (none by default: the router relays).
    pub listen: Vec<String>,
    /// Fully qualified topics.
    pub scan_topic: String,
    /// Fully qualified odometry topic.
    pub odom_topic: String,
    /// Fully qualified command topic.
    pub cmd_vel_topic: String,
    /// `TwistStamped` (Jazzy and later) or `Twist` (Humble).
    pub cmd_vel_stamped: bool,
    /// `frame_id` of the outgoing commands.
    pub base_frame: String,
    /// The lidar's pose on the base (x m, y m, yaw rad): TurtleBot3's `base_scan` is 3.2 cm
    /// behind `base_footprint`'s origin (URDF); the height does not matter.
    pub base_from_scan: Isometry2<f64>,
    /// What a scan's `header.stamp` is: the first beam's time (the message definition; true of
    /// most drivers) or the last beam's (a driver stamping when the turn is complete).
    pub scan_stamp_is_last_beam: bool,
    /// No Vantage command for this long (s): send zero.
    pub cmd_timeout_s: f64,
    /// No `/scan` or `/odom` for this long (s): send zero and hold commands.
    pub input_timeout_s: f64,
    /// Publish `/vantage/*` for rviz2.
    pub publish_views: bool,
    /// Namespace of the view topics (fully qualified).
    pub view_prefix: String,
    /// Frame of the view topics (Vantage's map frame as ROS knows it: `odom`).
    pub view_frame: String,
    /// Period of `/vantage/status`, s.
    pub status_period_s: f64,
    /// Shortest time between two `/vantage/map` (s): a 400² map is 160 kB, and rviz2 over Wi-Fi
    /// needs no more than one a second.
    pub map_period_s: f64,
    /// SLAM mode (`pose_source = "slam"`): plan on SLAM's `/map` and the `map → odom` of `/tf`
    /// (explore_lite's contract) instead of Vantage's mapper on `/scan`; `None`: odometry mode.
    pub slam: Option<SlamTopics>,
    /// Fully qualified `std_msgs/String` topic of operators' `start` / `stop` / `resume`
    /// (`None`: the bridge takes no requests from ROS).
    pub control_topic: Option<String>,
    /// The tracker's `return_to_start`: without it an empty global path is the end (the bridge
    /// says `complete` at once, as `vantage up` ends the run), with it the tracker's status says when.
    pub return_to_start: bool,
    /// Limits, body and sensor.
    pub profile: RobotProfile,
}

fn bad(key: &str, e: impl std::fmt::Display) -> RuntimeError {
    RuntimeError::config(key, e.to_string())
}

/// The longest timeout or period accepted, s.
const MAX_PERIOD_S: f64 = 3600.0;

/// A timeout or period: positive and at most an hour.
fn seconds(key: &str, v: f64) -> Result<f64, RuntimeError> {
    let v = positive(key, v)?;
    if v > MAX_PERIOD_S {
        return Err(bad(key, format!("{v} s is more than {MAX_PERIOD_S} s")));
    }
    Ok(v)
}

impl Ros2BridgeConfig {
    /// Reads and checks `[ros2_bridge]` and `[robot]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "ros2_bridge")?;
        check_name("namespace", &r.namespace).map_err(|e| bad("ros2_bridge.namespace", e))?;
        if !r.namespace.starts_with('/') {
            return Err(bad(
                "ros2_bridge.namespace",
                "must be absolute (start with '/')",
            ));
        }
        if r.node_name.is_empty()
            || r.node_name.starts_with(|c: char| c.is_ascii_digit())
            || !r
                .node_name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return Err(bad(
                "ros2_bridge.node_name",
                format!(
                    "{:?}: letters, digits and '_', not starting with a digit",
                    r.node_name
                ),
            ));
        }
        let topic = |key: &str, t: &str| {
            qualified_topic(&r.namespace, t).map_err(|e| bad(&format!("ros2_bridge.{key}"), e))
        };
        let key_mode = match r.key_mode.as_str() {
            "rmw_zenoh" => {
                if r.domain_id > 232 {
                    return Err(bad("ros2_bridge.domain_id", format!("{} is not a ROS domain id (0–232)", r.domain_id)));
                }
                KeyMode::RmwZenoh { domain_id: r.domain_id }
            }
            "ros2dds" => KeyMode::Ros2Dds { namespace: String::new() },
            other => {
                return Err(bad("ros2_bridge.key_mode", format!("{other:?}: \"rmw_zenoh\" (Jazzy, Kilted) or \"ros2dds\" (zenoh-bridge-ros2dds)")))
            }
        };
        if r.connect.is_empty() && r.listen.is_empty() {
            return Err(bad(
                "ros2_bridge.connect",
                "no endpoint: the router's, e.g. [\"tcp/127.0.0.1:7447\"]",
            ));
        }
        let [x, y, yaw] = r.scan_from_base[..] else {
            return Err(bad("ros2_bridge.scan_from_base", "[x_m, y_m, yaw_rad]"));
        };
        if ![x, y, yaw].iter().all(|v| v.is_finite()) || x.abs() > 5.0 || y.abs() > 5.0 {
            return Err(bad(
                "ros2_bridge.scan_from_base",
                "finite, within 5 m of the base",
            ));
        }
        let frame_ok = |f: &str| {
            !f.is_empty()
                && f.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
        };
        let frame = |key: &str, f: &str| {
            if frame_ok(f) {
                Ok(f.to_owned())
            } else {
                Err(bad(
                    &format!("ros2_bridge.{key}"),
                    format!("{f:?} is not a frame id"),
                ))
            }
        };
        if !frame_ok(&r.base_frame) {
            return Err(bad(
                "ros2_bridge.base_frame",
                format!("{:?} is not a frame id", r.base_frame),
            ));
        }
        if !frame_ok(&r.view_frame) {
            return Err(bad(
                "ros2_bridge.view_frame",
                format!("{:?} is not a frame id", r.view_frame),
            ));
        }
        let slam = match r.pose_source.as_str() {
                "odometry" => None,
                "slam" => Some(SlamTopics {
                    map_topic: topic("map_topic", &r.map_topic)?,
                    tf_topic: topic("tf_topic", &r.tf_topic)?,
                    map_frame: frame("map_frame", &r.map_frame)?,
                    odom_frame: frame("odom_frame", &r.odom_frame)?,
                    map_timeout_s: seconds("ros2_bridge.slam_map_timeout_s", r.slam_map_timeout_s)?,
                }),
                other => {
                    return Err(bad(
                        "ros2_bridge.pose_source",
                        format!("{other:?}: \"odometry\" (Vantage maps /scan) or \"slam\" (plan on /map and /tf)"),
                    ))
                }
            };
        if let Some(sl) = &slam {
            if r.view_frame != sl.map_frame {
                return Err(bad(
                    "ros2_bridge.view_frame",
                    format!(
                        "{:?}: in SLAM mode Vantage's map frame is SLAM's ({:?})",
                        r.view_frame, sl.map_frame
                    ),
                ));
            }
        }
        let control_topic = if r.control_topic.is_empty() {
            None
        } else {
            Some(topic("control_topic", &r.control_topic)?)
        };
        let cfg = Self {
            key_mode,
            scan_topic: topic("scan_topic", &r.scan_topic)?,
            odom_topic: topic("odom_topic", &r.odom_topic)?,
            cmd_vel_topic: topic("cmd_vel_topic", &r.cmd_vel_topic)?,
            view_prefix: topic("view_prefix", &r.view_prefix)?,
            namespace: r.namespace,
            node_name: r.node_name,
            connect: r.connect,
            listen: r.listen,
            cmd_vel_stamped: r.cmd_vel_stamped,
            base_frame: r.base_frame,
            base_from_scan: Isometry2::new(Vector2::new(x, y), yaw),
            scan_stamp_is_last_beam: match r.scan_stamp.as_str() {
                "first_beam" => false,
                "last_beam" => true,
                other => {
                    return Err(bad(
                        "ros2_bridge.scan_stamp",
                        format!("{other:?}: \"first_beam\" or \"last_beam\""),
                    ))
                }
            },
            cmd_timeout_s: seconds("ros2_bridge.cmd_timeout_s", r.cmd_timeout_s)?,
            input_timeout_s: seconds("ros2_bridge.input_timeout_s", r.input_timeout_s)?,
            publish_views: r.publish_views,
            view_frame: r.view_frame,
            status_period_s: seconds("ros2_bridge.status_period_s", r.status_period_s)?,
            map_period_s: if (0.0..=MAX_PERIOD_S).contains(&r.map_period_s) {
                r.map_period_s
            } else {
                return Err(bad("ros2_bridge.map_period_s", "must be 0–3600 s"));
            },
            slam,
            control_topic,
            return_to_start: section(s, "tracker.return_to_start")?,
            profile: robot_profile(s)?,
        };
        cfg.check_topics_apart()?;
        cfg.check_host(s)?;
        Ok(cfg)
    }

    /// The `/vantage/*` topics must not be any topic the bridge reads (a `view_prefix` of `/`
    /// would publish `/map` onto SLAM's own).
    fn check_topics_apart(&self) -> Result<(), RuntimeError> {
        let mut read = vec![
            self.scan_topic.as_str(),
            self.odom_topic.as_str(),
            self.cmd_vel_topic.as_str(),
        ];
        if let Some(sl) = &self.slam {
            read.extend([sl.map_topic.as_str(), sl.tf_topic.as_str()]);
        }
        if let Some(c) = &self.control_topic {
            read.push(c.as_str());
        }
        for view in VIEWS {
            let t = self.view_topic(view);
            if read.contains(&t.as_str()) {
                return Err(bad(
                    "ros2_bridge.view_prefix",
                    format!("{t} is also a topic the bridge reads or commands"),
                ));
            }
        }
        Ok(())
    }

    /// On the host that runs the bridge: odometry mode needs Vantage's mapper beside it, SLAM mode
    /// must not run one (SLAM's map is the map).
    fn check_host(&self, s: &Settings) -> Result<(), RuntimeError> {
        let Ok(up) = vantage_runtime::deploy::UpSpec::from_settings(s) else {
            return Ok(());
        };
        let runs = |name: &str| up.services.iter().any(|x| x == name);
        if !runs("ros2-bridge") {
            return Ok(());
        }
        match (&self.slam, runs("mapper")) {
            (None, false) => Err(bad(
                "ros2_bridge.pose_source",
                "\"odometry\" needs the mapper on this host (up.services), or \"slam\"",
            )),
            (Some(_), true) => Err(bad(
                "ros2_bridge.pose_source",
                "\"slam\" plans on SLAM's map: leave the mapper out of up.services",
            )),
            _ => Ok(()),
        }
    }

    /// The fully qualified name of view topic `name` (`map` → `/vantage/map`).
    pub fn view_topic(&self, name: &str) -> String {
        if self.view_prefix == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.view_prefix)
        }
    }
}

/// What SLAM mode reads.
#[derive(Debug, Clone, PartialEq)]
pub struct SlamTopics {
    /// `nav_msgs/OccupancyGrid`, transient local (slam_toolbox, cartographer).
    pub map_topic: String,
    /// `tf2_msgs/TFMessage` carrying `map → odom`.
    pub tf_topic: String,
    /// The SLAM map's frame.
    pub map_frame: String,
    /// The odometry frame.
    pub odom_frame: String,
    /// No map from SLAM for this long (s): the robot is stopped (SLAM died, or stopped mapping).
    pub map_timeout_s: f64,
}

/// The ROS 2 bridge service.
pub struct Ros2Bridge {
    cfg: Ros2BridgeConfig,
}

impl Ros2Bridge {
    /// A bridge with this configuration.
    pub fn new(cfg: Ros2BridgeConfig) -> Self {
        Self { cfg }
    }

    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        Ok(Self::new(Ros2BridgeConfig::from_settings(s)?))
    }
}

/// How the robot is commanded.
enum CmdPublisher {
    Stamped(RosPublisher<ros::TwistStamped>),
    Plain(RosPublisher<ros::Twist>),
}

impl CmdPublisher {
    fn send(&self, twist: ros::Twist, header: ros::Header) -> Result<(), String> {
        match self {
            Self::Stamped(p) => p.publish(&ros::TwistStamped { header, twist }),
            Self::Plain(p) => p.publish(&twist),
        }
    }
}

/// Sends a zero command when dropped: the robot is stopped however the service loop ends, a
/// panic included.
struct StopOnDrop<'a>(&'a CmdPublisher, &'a str);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        let header = ros::Header {
            stamp: ros::Time::from_secs_f64(wall_s()),
            frame_id: self.1.to_owned(),
        };
        if let Err(e) = self.0.send(ros::Twist::default(), header) {
            tracing::warn!("/cmd_vel (stop): {e}");
        }
    }
}

/// The `/vantage/*` publishers.
struct Views {
    map: RosPublisher<ros::OccupancyGrid>,
    candidates: RosPublisher<ros::PoseArray>,
    next_best_view: RosPublisher<ros::PoseStamped>,
    global_path: RosPublisher<ros::Path>,
    status: RosPublisher<ros::StringMsg>,
}

/// A decoded ROS sample, or the fault kind.
fn take<T: RosMessage>(sample: &RawSample, rmw: bool) -> Result<T, &'static str> {
    if rmw {
        match sample.attachment.as_deref() {
            None => return Err("sample without the rmw_zenoh attachment"),
            Some(a) if Attachment::decode(a).is_err() => return Err("malformed attachment"),
            Some(_) => {}
        }
    }
    decode::<T>(&sample.payload).map_err(|e| match e {
        vantage_ros2::CdrError::NoHeader(_) => "payload shorter than the CDR header",
        vantage_ros2::CdrError::Encapsulation(..) => "payload not plain CDR (wrong encapsulation)",
        vantage_ros2::CdrError::TooLarge(_) => "payload over the size limit",
        vantage_ros2::CdrError::Body { .. } => "CDR that does not decode as the type",
        vantage_ros2::CdrError::Trailing { .. } => "CDR with bytes after the message",
    })
}

struct State {
    clock: RunClock,
    history: PoseHistory,
    odom_filter: OdomFilter,
    faults: Faults,
    last_scan: Option<Instant>,
    last_odom: Option<Instant>,
    last_cmd: Option<Instant>,
    zero_sends_left: u32,
    stopped_why: Option<&'static str>,
    odometry_reset: bool,
    /// The tracker's last word on the exploration, and when it came.
    tracker: Option<(Exploration, Instant)>,
    /// Scan arrival → fused map (odometry mode).
    hop: HopLatency,
    last_map: Option<vantage_msgs::OccupancyGrid>,
    scan_seq: u64,
    odom_seq: u64,
    map_seq: u64,
    map_from_odom: Option<Isometry2<f64>>,
    last_tf: Option<Instant>,
    last_slam_map: Option<Instant>,
    slam_map_timeout: Duration,
    slam: bool,
}

impl State {
    /// The `/vantage/status` word now: the tracker's (a status older than
    /// [`TRACKER_STATUS_STALE_S`] counts as none, but `complete` stays), `stopped` while the
    /// robot's input is stale.
    fn status_word(&self, input_timeout: Duration) -> &'static str {
        // `complete` stays; anything else from a tracker gone quiet says nothing.
        let tracker = self
            .tracker
            .filter(|(e, at)| {
                *e == Exploration::Complete || at.elapsed().as_secs_f64() < TRACKER_STATUS_STALE_S
            })
            .map(|(e, _)| e);
        status_word(tracker, self.hold_reason(input_timeout).is_some())
    }

    fn fault(&mut self, topic: &str, kind: &'static str) {
        if self.faults.count(kind) {
            tracing::warn!(topic, count = self.faults.of(kind), "dropped: {kind}");
        }
    }

    /// A SLAM map sample (live or from its history) as Vantage's map: decoded, in `map_frame`,
    /// checked and made conservative ([`vantage_map`]), stamped "as known now" — the planners wait
    /// for a map at least as new as their request, and SLAM's own stamps lag by its update period.
    /// A bad one is counted as a fault.
    fn slam_map(
        &mut self,
        raw: &RawSample,
        rmw: bool,
        sl: &SlamTopics,
        robot: &str,
    ) -> Option<vantage_msgs::OccupancyGrid> {
        let grid = match take::<ros::OccupancyGrid>(raw, rmw) {
            Ok(m) => m,
            Err(kind) => {
                self.fault(&sl.map_topic, kind);
                return None;
            }
        };
        if grid.header.frame_id.trim_start_matches('/') != sl.map_frame.trim_start_matches('/') {
            self.fault(&sl.map_topic, "map in another frame than map_frame");
            return None;
        }
        let now = self.history.latest().map_or(0.0, |(t, _)| t);
        match vantage_map(&grid, robot, self.map_seq, now) {
            Ok(m) => {
                if self.last_slam_map.is_none() {
                    tracing::info!(cells = %format!("{}×{}", m.info.width, m.info.height),
                        resolution_m = m.info.resolution_m, "first map from SLAM");
                }
                self.map_seq += 1;
                self.last_slam_map = Some(Instant::now());
                Some(m)
            }
            Err(f) => {
                self.fault(&sl.map_topic, f.kind());
                None
            }
        }
    }

    /// Why commands are held back now, if they are.
    fn hold_reason(&self, input_timeout: Duration) -> Option<&'static str> {
        let stale = |t: Option<Instant>| t.is_none_or(|t| t.elapsed() > input_timeout);
        if self.odometry_reset {
            Some("odometry restarted from another origin: the map no longer lines up (restart the run)")
        } else if stale(self.last_odom) {
            Some("no /odom")
        } else if stale(self.last_scan) {
            Some("no /scan")
        } else if self.slam && self.last_slam_map.is_none() {
            Some("no /map from SLAM yet")
        } else if self.slam
            && self
                .last_slam_map
                .is_some_and(|t| t.elapsed() > self.slam_map_timeout)
        {
            Some("no /map from SLAM for slam_map_timeout_s")
        } else if self.slam && stale(self.last_tf) {
            Some("no map → odom on /tf")
        } else {
            None
        }
    }
}

/// Zero commands sent when the planner stops commanding (then the bridge is quiet, so a person
/// may take over with a teleop); while the robot's input is stale, zero goes out at every tick.
const ZERO_SENDS: u32 = 3;

/// The largest `/scan` sample accepted: 100 000 beams of range and intensity, with room.
const MAX_SCAN_BYTES: usize = 1 << 20;
/// The largest `/odom` sample accepted (one is 700 bytes with frame names).
const MAX_ODOM_BYTES: usize = 64 << 10;
/// The `/vantage/*` topics, under `view_prefix`.
const VIEWS: [&str; 5] = [
    "map",
    "candidates",
    "next_best_view",
    "global_path",
    "status",
];

/// The largest control sample accepted (a word).
const MAX_CONTROL_BYTES: usize = 4 << 10;
/// A tracker status older than this (s) says nothing: the tracker is gone.
const TRACKER_STATUS_STALE_S: f64 = 5.0;

/// The largest SLAM `/map` accepted: the decoder's 64 MiB (about 8000² cells).
const MAX_MAP_BYTES: usize = vantage_ros2::cdr::MAX_MESSAGE_BYTES;
/// The largest `/tf` sample accepted.
const MAX_TF_BYTES: usize = 256 << 10;

/// The next sample of an optional subscription (never, without one).
async fn next_sample(sub: Option<&mut RosSubscriber>) -> Option<RawSample> {
    match sub {
        Some(s) => s.recv().await,
        None => std::future::pending().await,
    }
}

impl Service for Ros2Bridge {
    fn name(&self) -> &str {
        "ros2-bridge"
    }

    fn ports(&self) -> ServicePorts {
        let mut subscribes = vec![topics::CMD_VEL.name()];
        if self.cfg.publish_views {
            subscribes.extend([
                topics::MAP.name(),
                topics::MAP_DELTA.name(),
                topics::CANDIDATES.name(),
                topics::NEXT_BEST_VIEW.name(),
                topics::GLOBAL_PATH.name(),
                topics::TRACKER_STATUS.name(),
            ]);
        }
        let mut publishes = if self.cfg.slam.is_some() {
            vec![topics::ODOM.name(), topics::MAP.name()]
        } else {
            vec![topics::SCAN.name(), topics::ODOM.name()]
        };
        if self.cfg.control_topic.is_some() {
            publishes.push(topics::EXPLORE_REQUEST.name());
        }
        ServicePorts {
            subscribes,
            publishes,
            waits_for: vec![format!(
                "{} and {} from the robot (via {})",
                self.cfg.scan_topic,
                self.cfg.odom_topic,
                self.cfg.connect.join(", ")
            )],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let cfg = &self.cfg;
        let fail = |e: node::NodeError| ServiceError::Failed(e.to_string());
        let rmw = cfg.key_mode.is_rmw_zenoh();
        let config = session_config(&cfg.connect, &cfg.listen).map_err(fail)?;
        let ros = RosNode::open(config, cfg.key_mode.clone(), &cfg.namespace, &cfg.node_name)
            .await
            .map_err(fail)?;
        let mut scans = ros
            .subscriber::<ros::LaserScan>(&cfg.scan_topic, Qos::SENSOR_DATA, MAX_SCAN_BYTES)
            .await
            .map_err(fail)?;
        let mut odoms = ros
            .subscriber::<ros::Odometry>(&cfg.odom_topic, Qos::DEFAULT, MAX_ODOM_BYTES)
            .await
            .map_err(fail)?;
        let cmd_out = if cfg.cmd_vel_stamped {
            CmdPublisher::Stamped(
                ros.command_publisher(&cfg.cmd_vel_topic, Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
            )
        } else {
            CmdPublisher::Plain(
                ros.command_publisher(&cfg.cmd_vel_topic, Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
            )
        };
        let views = if cfg.publish_views {
            Some(Views {
                map: ros
                    .publisher(&cfg.view_topic("map"), Qos::MAP)
                    .await
                    .map_err(fail)?,
                candidates: ros
                    .publisher(&cfg.view_topic("candidates"), Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
                next_best_view: ros
                    .publisher(&cfg.view_topic("next_best_view"), Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
                global_path: ros
                    .publisher(&cfg.view_topic("global_path"), Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
                status: ros
                    .publisher(&cfg.view_topic("status"), Qos::DEFAULT)
                    .await
                    .map_err(fail)?,
            })
        } else {
            None
        };
        tracing::info!(zid = %ros.zid(), mode = ?cfg.key_mode, scan = %scans.key(), odom = %odoms.key(),
            "ROS 2 node {}{}{} up", cfg.namespace, if cfg.namespace == "/" { "" } else { "/" }, cfg.node_name);

        let mut controls = match &cfg.control_topic {
            Some(t) => Some(
                ros.subscriber::<ros::StringMsg>(t, Qos::DEFAULT, MAX_CONTROL_BYTES)
                    .await
                    .map_err(fail)?,
            ),
            None => None,
        };

        let bus = &ctx.bus;
        let robot = bus.robot_id().to_string();
        let explore_pub = match &cfg.control_topic {
            Some(_) => Some(bus.publisher(topics::EXPLORE_REQUEST).await?),
            None => None,
        };
        let mut explore_seq = 0u64;
        let scan_pub = bus.publisher(topics::SCAN).await?;
        let odom_pub = bus.publisher(topics::ODOM).await?;
        // SLAM mode: SLAM's map and map → odom in, Vantage's map out (no mapper runs).
        let (mut slam_maps, mut slam_tfs, map_pub) = match &cfg.slam {
            Some(sl) => (
                Some(
                    ros.subscriber::<ros::OccupancyGrid>(&sl.map_topic, Qos::MAP, MAX_MAP_BYTES)
                        .await
                        .map_err(fail)?,
                ),
                Some(
                    ros.subscriber::<ros::TfMessage>(
                        &sl.tf_topic,
                        Qos {
                            depth: 100,
                            ..Qos::DEFAULT
                        },
                        MAX_TF_BYTES,
                    )
                    .await
                    .map_err(fail)?,
                ),
                Some(bus.publisher(topics::MAP).await?),
            ),
            None => (None, None, None),
        };
        let mut next_latched_ask = Instant::now();
        let mut cmd_in = bus.subscriber(topics::CMD_VEL).await?;
        let mut maps = vantage_runtime::map_stream::MapStream::subscribe(bus).await?;
        let mut candidates = bus.subscriber(topics::CANDIDATES).await?;
        let mut nbvs = bus.subscriber(topics::NEXT_BEST_VIEW).await?;
        let mut paths = bus.subscriber(topics::GLOBAL_PATH).await?;
        let mut statuses = bus.subscriber(topics::TRACKER_STATUS).await?;

        let input_timeout = Duration::from_secs_f64(cfg.input_timeout_s);
        let cmd_timeout = Duration::from_secs_f64(cfg.cmd_timeout_s);
        let mut st = State {
            clock: RunClock::default(),
            history: PoseHistory::default(),
            odom_filter: OdomFilter::new(&cfg.profile),
            faults: Faults::default(),
            last_scan: None,
            last_odom: None,
            last_cmd: None,
            zero_sends_left: 0,
            stopped_why: Some("waiting for /scan and /odom"),
            odometry_reset: false,
            tracker: None,
            hop: HopLatency::default(),
            last_map: None,
            scan_seq: 0,
            odom_seq: 0,
            map_seq: 0,
            map_from_odom: None,
            last_tf: None,
            last_slam_map: None,
            slam_map_timeout: Duration::from_secs_f64(
                cfg.slam.as_ref().map_or(MAX_PERIOD_S, |s| s.map_timeout_s),
            ),
            slam: cfg.slam.is_some(),
        };
        let header = |st: &State, frame: &str| ros::Header {
            stamp: st.history.latest().map_or_else(
                || ros::Time::from_secs_f64(wall_s()),
                |(t, _)| st.clock.ros_time(t),
            ),
            frame_id: frame.to_owned(),
        };
        let send_cmd = |st: &State, twist: ros::Twist| {
            if let Err(e) = cmd_out.send(twist, header(st, &cfg.base_frame)) {
                tracing::warn!("/cmd_vel: {e}");
            }
        };
        let _stop_on_drop = StopOnDrop(&cmd_out, &cfg.base_frame);
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut next_status = Instant::now();
        let mut first_input_logged = false;
        let map_period = Duration::from_secs_f64(cfg.map_period_s);
        let mut last_map_sent: Option<Instant> = None;
        // The newest map goes out at most every map_period; one held back goes out at the next
        // tick that is due, so the last map (the transient-local history) is always the newest.
        let mut map_pending = false;
        let send_map_if_due = |st: &State, pending: &mut bool, sent: &mut Option<Instant>| {
            let due = sent.is_none_or(|t| t.elapsed() >= map_period);
            if let (Some(v), Some(m), true, true) = (&views, &st.last_map, *pending, due) {
                *sent = Some(Instant::now());
                *pending = false;
                if let Err(e) = v.map.publish(&ros_map(m, header(st, &cfg.view_frame))) {
                    tracing::debug!("{e}");
                }
            }
        };
        // `/vantage/status` now; a change of the exploration's state is logged too.
        let publish_status = |st: &State, changed: bool| {
            let text = status_text(st.status_word(input_timeout), st.last_map.as_ref());
            if changed {
                tracing::info!("exploration: {text}");
            }
            if let Some(v) = &views {
                let _ = v.status.publish(&ros::StringMsg { data: text });
            }
        };
        loop {
            tokio::select! {
                _ = ctx.shutdown.wait() => break,
                s = scans.recv() => {
                    let Some(s) = s else { break };
                    let arrived = Instant::now();
                    let scan = match take::<ros::LaserScan>(&s, rmw) {
                        Ok(m) => m,
                        Err(kind) => { st.fault(&cfg.scan_topic, kind); continue }
                    };
                    if cfg.slam.is_some() {
                        // SLAM maps the scans; they only tell that the robot still sees.
                        st.last_scan = Some(Instant::now());
                        continue;
                    }
                    let t_stamp = st.clock.run_time_s(&scan.header.stamp);
                    let span = f64::from(scan.time_increment).abs() * scan.ranges.len().saturating_sub(1) as f64;
                    let t_first = if cfg.scan_stamp_is_last_beam && span.is_finite() { t_stamp - span } else { t_stamp };
                    match deskew(&scan, t_first, &st.history, &cfg.base_from_scan) {
                        Ok(placed) => {
                            let n = placed.ranges_m.len();
                            let inc = f64::from(scan.angle_increment);
                            let msg = vantage_msgs::LaserScan {
                                header: Header::new(&robot, st.scan_seq, Stamp::sim(placed.t_s), frames::SENSOR),
                                map_from_sensor: placed.map_from_sensor,
                                angle_min_rad: f64::from(scan.angle_min),
                                angle_max_rad: f64::from(scan.angle_min) + inc * (n - 1) as f64,
                                angle_increment_rad: inc,
                                time_increment_s: 0.0,
                                scan_time_s: f64::from(scan.scan_time).max(0.0),
                                range_min_m: scan.range_min,
                                range_max_m: scan.range_max,
                                ranges_m: placed.ranges_m,
                            };
                            st.scan_seq += 1;
                            st.last_scan = Some(Instant::now());
                            st.hop.scan_forwarded(placed.t_s, arrived);
                            scan_pub.publish_or_count(&msg);
                        }
                        Err(f) => st.fault(&cfg.scan_topic, f.kind()),
                    }
                }
                o = odoms.recv() => {
                    let Some(o) = o else { break };
                    let odom = match take::<ros::Odometry>(&o, rmw) {
                        Ok(m) => m,
                        Err(kind) => { st.fault(&cfg.odom_topic, kind); continue }
                    };
                    let Some(pose) = planar_pose(&odom.pose.pose) else {
                        st.fault(&cfg.odom_topic, "odometry with a non-finite pose");
                        continue;
                    };
                    let tw = &odom.twist.twist;
                    if ![tw.linear.x, tw.linear.y, tw.angular.z].iter().all(|v| v.is_finite()) {
                        st.fault(&cfg.odom_topic, "odometry with a non-finite twist");
                        continue;
                    }
                    let t = st.clock.run_time_s(&odom.header.stamp);
                    match st.odom_filter.check(t, pose) {
                        OdomVerdict::Accept => {}
                        OdomVerdict::Jump => { st.fault(&cfg.odom_topic, "odometry jump"); continue }
                        OdomVerdict::Backwards => { st.fault(&cfg.odom_topic, "odometry stamp going backwards"); continue }
                        OdomVerdict::Reset => {
                            tracing::warn!(x = pose.translation.x, y = pose.translation.y, "odometry restarted from another origin: the map no longer lines up with it");
                            st.history.clear();
                            st.odometry_reset = true;
                        }
                    }
                    // The pose in Vantage's map frame: odom itself, or SLAM's map through map → odom.
                    let pose = match (&cfg.slam, st.map_from_odom) {
                        (None, _) => pose,
                        (Some(_), Some(map_from_odom)) => map_from_odom * pose,
                        (Some(_), None) => {
                            st.last_odom = Some(Instant::now());
                            continue;
                        }
                    };
                    st.history.push(t, pose);
                    st.last_odom = Some(Instant::now());
                    let msg = vantage_msgs::Odometry {
                        header: Header::new(&robot, st.odom_seq, Stamp::sim(t), frames::MAP),
                        child_frame_id: frames::BASE_LINK.into(),
                        map_from_robot: pose,
                        linear_mps: Vector2::new(tw.linear.x, tw.linear.y),
                        angular_radps: tw.angular.z,
                    };
                    st.odom_seq += 1;
                    odom_pub.publish_or_count(&msg);
                    if !first_input_logged && st.last_scan.is_some() {
                        first_input_logged = true;
                        tracing::info!("first /scan and /odom received: the robot is connected");
                    }
                }
                c = cmd_in.recv() => {
                    let Some(c) = c else { break };
                    st.last_cmd = Some(Instant::now());
                    if let Some(why) = st.hold_reason(input_timeout) {
                        if st.faults.count("command held back: robot input stale") {
                            tracing::warn!("command held back: {why}");
                        }
                        continue;
                    }
                    send_cmd(&st, ros_command(&c, &cfg.profile));
                    st.zero_sends_left = 0;
                    st.stopped_why = None;
                }
                m = maps.recv() => {
                    let Some(m) = m else { break };
                    st.hop.map_received(m.header.stamp.time_s, Instant::now());
                    st.last_map = Some(m);
                    map_pending = true;
                    send_map_if_due(&st, &mut map_pending, &mut last_map_sent);
                }
                c = candidates.recv() => {
                    let Some(c) = c else { break };
                    if let Some(v) = &views {
                        let _ = v.candidates.publish(&ros_pose_array(&c, header(&st, &cfg.view_frame)));
                    }
                }
                n = nbvs.recv() => {
                    let Some(n) = n else { break };
                    if let Some(v) = &views {
                        let msg = ros::PoseStamped { header: header(&st, &cfg.view_frame), pose: ros_pose(&n.map_from_goal) };
                        let _ = v.next_best_view.publish(&msg);
                    }
                }
                p = paths.recv() => {
                    let Some(p) = p else { break };
                    if p.poses.is_empty() && !cfg.return_to_start {
                        // No frontier left is the end: say so now, before `vantage up` stops us.
                        st.tracker = Some((Exploration::Complete, Instant::now()));
                        publish_status(&st, true);
                    }
                    if let Some(v) = &views {
                        let _ = v.global_path.publish(&ros_path(&p, header(&st, &cfg.view_frame)));
                    }
                }
                s = statuses.recv() => {
                    let Some(s) = s else { break };
                    // The tracker's word replaces the bridge's own guess (`complete` from an
                    // empty path) too.
                    let was = st.tracker.map(|(e, _)| e);
                    st.tracker = Some((s.exploration, Instant::now()));
                    if was != Some(s.exploration) {
                        // A change goes out at once (rviz2, scripts and the operator see it now).
                        publish_status(&st, true);
                    }
                }
                Some(raw) = next_sample(controls.as_mut()) => {
                    let (Some(topic), Some(out)) = (&cfg.control_topic, &explore_pub) else { continue };
                    let word = match take::<ros::StringMsg>(&raw, rmw) {
                        Ok(m) => m.data,
                        Err(kind) => { st.fault(topic, kind); continue }
                    };
                    let Some(command) = vantage_msgs::ExploreCommand::parse(&word) else {
                        st.fault(topic, "control word not start, stop or resume");
                        continue;
                    };
                    explore_seq += 1;
                    let id = (wall_s() * 1e9) as u64 ^ explore_seq;
                    tracing::info!(?command, "{topic}: operator request");
                    out.publish_or_count(&vantage_msgs::ExploreRequest {
                        header: Header::new(&robot, explore_seq, Stamp::wall(wall_s()), frames::MAP),
                        request_id: id.max(1),
                        command,
                    });
                }
                Some(raw) = next_sample(slam_maps.as_mut()) => {
                    let Some(sl) = &cfg.slam else { continue };
                    if let (Some(m), Some(p)) = (st.slam_map(&raw, rmw, sl, &robot), &map_pub) {
                        p.publish_or_count(&m);
                    }
                }
                Some(raw) = next_sample(slam_tfs.as_mut()) => {
                    let Some(sl) = &cfg.slam else { continue };
                    match take::<ros::TfMessage>(&raw, rmw) {
                        Ok(tf) => {
                            if let Some(m) = map_from_odom(&tf, &sl.map_frame, &sl.odom_frame) {
                                st.map_from_odom = Some(m);
                                st.last_tf = Some(Instant::now());
                            }
                        }
                        Err(kind) => st.fault(&sl.tf_topic, kind),
                    }
                }
                _ = tick.tick() => {
                    // A map SLAM published before the bridge listened: ask its history.
                    if let (Some(sl), None) = (&cfg.slam, st.last_slam_map) {
                        if Instant::now() >= next_latched_ask {
                            next_latched_ask = Instant::now() + Duration::from_secs(2);
                            for raw in ros.latched::<ros::OccupancyGrid>(&sl.map_topic, MAX_MAP_BYTES).await {
                                if let (Some(m), Some(p)) = (st.slam_map(&raw, rmw, sl, &robot), &map_pub) {
                                    p.publish_or_count(&m);
                                }
                            }
                        }
                    }
                    let why = st.hold_reason(input_timeout).or_else(|| {
                        st.last_cmd.is_some_and(|t| t.elapsed() > cmd_timeout).then_some("no command from the planner")
                    });
                    if let Some(why) = why {
                        if st.stopped_why.is_none() {
                            tracing::warn!("stopping the robot: {why}");
                            st.zero_sends_left = ZERO_SENDS;
                            st.stopped_why = Some(why);
                        }
                    }
                    send_map_if_due(&st, &mut map_pending, &mut last_map_sent);
                    let blind = st.hold_reason(input_timeout).is_some() && st.last_cmd.is_some();
                    if st.zero_sends_left > 0 || blind {
                        st.zero_sends_left = st.zero_sends_left.saturating_sub(1);
                        send_cmd(&st, ros::Twist::default());
                    }
                    let slam_subs = [("map", slam_maps.as_ref()), ("tf", slam_tfs.as_ref())];
                    let extra = slam_subs.into_iter().filter_map(|(w, s)| s.map(|s| (w, s)));
                    for (what, sub) in [("scan", &scans), ("odom", &odoms)].into_iter().chain(extra) {
                        let lost = sub.take_dropped();
                        if lost > 0 {
                            tracing::warn!(topic = what, lost, "ROS samples dropped: the bridge fell behind");
                        }
                        for _ in 0..sub.take_oversize() {
                            st.fault(what, "sample over the size limit");
                        }
                    }
                    if Instant::now() >= next_status {
                        next_status = Instant::now() + Duration::from_secs_f64(cfg.status_period_s);
                        publish_status(&st, false);
                    }
                }
            }
        }
        // Stop the robot on the way out, whatever stopped the loop.
        for _ in 0..ZERO_SENDS {
            send_cmd(&st, ros::Twist::default());
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // What came with the stop counts: the tracker's `complete` (it ends the run), or the empty
        // global path that is the end without return_to_start.
        let settle = Instant::now() + Duration::from_millis(300);
        while st.tracker.map(|(e, _)| e) != Some(Exploration::Complete) && Instant::now() < settle {
            if let Some(s) = statuses.try_recv() {
                st.tracker = Some((s.exploration, Instant::now()));
            } else if let Some(p) = paths.try_recv() {
                if p.poses.is_empty() && !cfg.return_to_start {
                    st.tracker = Some((Exploration::Complete, Instant::now()));
                }
            } else {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
        if let Some(v) = &views {
            let last = match st.tracker {
                Some((Exploration::Complete, _)) => "complete",
                _ => "stopped",
            };
            let _ = v.status.publish(&ros::StringMsg {
                data: status_text(last, st.last_map.as_ref()),
            });
        }
        if let Some((n, p50, p95, max)) = st.hop.summary() {
            tracing::info!(
                scans = n,
                "scan → map hop (a /scan sample in → the mapper's map with it back at the bridge): p50 {p50:.1} ms, p95 {p95:.1} ms, max {max:.1} ms"
            );
        }
        tracing::info!(faults = ?st.faults.all(), "ros2 bridge stopping: zero /cmd_vel sent");
        Ok(())
    }
}

fn wall_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_runtime::settings::from_toml;

    #[test]
    fn the_turtlebot_deploy_files_configure_the_bridge() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for f in [
            "deploy/turtlebot-single.toml",
            "deploy/turtlebot.toml",
            "deploy/turtlebot-slam.toml",
        ] {
            let s = vantage_runtime::settings::load(Some(&root.join(f))).expect(f);
            let c = Ros2BridgeConfig::from_settings(&s).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert_eq!(c.key_mode, KeyMode::RmwZenoh { domain_id: 0 }, "{f}");
            assert_eq!(
                (c.scan_topic.as_str(), c.cmd_vel_topic.as_str()),
                ("/scan", "/cmd_vel")
            );
            assert_eq!(c.profile.name, "turtlebot3-burger", "{f}");
            assert!(c.cmd_vel_stamped);
            let up = vantage_runtime::deploy::UpSpec::from_settings(&s).expect(f);
            assert!(up.services.iter().any(|s| s == "ros2-bridge"), "{f}");
            // SLAM mode runs no mapper (the bridge publishes SLAM's map); odometry mode needs one.
            let mapper = up.services.iter().any(|s| s == "mapper");
            assert_eq!(c.slam.is_some(), f.ends_with("slam.toml"), "{f}");
            assert_eq!(mapper, c.slam.is_none(), "{f}");
        }
    }

    #[test]
    fn bad_settings_name_their_key() {
        for (toml, key) in [
            (
                "[ros2_bridge]\npose_source = \"gps\"",
                "ros2_bridge.pose_source",
            ),
            (
                "[ros2_bridge]\npose_source = \"slam\"\nmap_frame = \"\"",
                "ros2_bridge.map_frame",
            ),
            (
                "[ros2_bridge]\npose_source = \"slam\"\ntf_topic = \"/tf/\"",
                "ros2_bridge.tf_topic",
            ),
            ("[ros2_bridge]\nkey_mode = \"dds\"", "ros2_bridge.key_mode"),
            ("[ros2_bridge]\ndomain_id = 300", "ros2_bridge.domain_id"),
            (
                "[ros2_bridge]\nnamespace = \"tb3\"",
                "ros2_bridge.namespace",
            ),
            (
                "[ros2_bridge]\nnamespace = \"/tb3/\"",
                "ros2_bridge.namespace",
            ),
            (
                "[ros2_bridge]\nnode_name = \"vantage-bridge\"",
                "ros2_bridge.node_name",
            ),
            (
                "[ros2_bridge]\nscan_topic = \"scan//x\"",
                "ros2_bridge.scan_topic",
            ),
            ("[ros2_bridge]\nconnect = []", "ros2_bridge.connect"),
            (
                "[ros2_bridge]\nscan_from_base = [0.0, 0.0]",
                "ros2_bridge.scan_from_base",
            ),
            (
                "[ros2_bridge]\nscan_from_base = [0.0, 0.0, nan]",
                "ros2_bridge.scan_from_base",
            ),
            (
                "[ros2_bridge]\ncmd_timeout_s = 0.0",
                "ros2_bridge.cmd_timeout_s",
            ),
            (
                "[ros2_bridge]\ninput_timeout_s = -1.0",
                "ros2_bridge.input_timeout_s",
            ),
            (
                "[ros2_bridge]\nmap_period_s = inf",
                "ros2_bridge.map_period_s",
            ),
            ("[ros2_bridge]\nview_frame = \"\"", "ros2_bridge.view_frame"),
            (
                "[ros2_bridge]\nscan_stamp = \"middle\"",
                "ros2_bridge.scan_stamp",
            ),
            (
                "[ros2_bridge]\ncmd_timeout_s = 1e300",
                "ros2_bridge.cmd_timeout_s",
            ),
            (
                "[ros2_bridge]\nstatus_period_s = 7200.0",
                "ros2_bridge.status_period_s",
            ),
            ("[ros2_bridge]\nunknown_key = 1", "unknown_key"),
        ] {
            let s = from_toml(toml).expect("toml");
            let e = Ros2BridgeConfig::from_settings(&s)
                .err()
                .unwrap_or_else(|| panic!("{toml} accepted"))
                .to_string();
            assert!(e.contains(key), "{toml}: {e}");
        }
        // A view topic onto an input, SLAM views in another frame, a host without its mapper.
        for (toml, key) in [
            ("[ros2_bridge]\npose_source = \"slam\"\nview_frame = \"map\"\nview_prefix = \"/\"", "ros2_bridge.view_prefix"),
            ("[ros2_bridge]\npose_source = \"slam\"", "ros2_bridge.view_frame"),
            ("[ros2_bridge]\npose_source = \"slam\"\nview_frame = \"map\"\nslam_map_timeout_s = 0.0", "ros2_bridge.slam_map_timeout_s"),
            ("[up]\nservices = [\"ros2-bridge\", \"cropper\"]\n", "ros2_bridge.pose_source"),
            ("[up]\nservices = [\"ros2-bridge\", \"mapper\"]\n[ros2_bridge]\npose_source = \"slam\"\nview_frame = \"map\"", "ros2_bridge.pose_source"),
        ] {
            let s = from_toml(toml).expect("toml");
            let e = Ros2BridgeConfig::from_settings(&s).err().unwrap_or_else(|| panic!("{toml} accepted")).to_string();
            assert!(e.contains(key), "{toml}: {e}");
        }
        let s =
            from_toml("[ros2_bridge]\nnamespace = \"/tb3\"\nodom_topic = \"/odom\"").expect("toml");
        let c = Ros2BridgeConfig::from_settings(&s).expect("valid");
        assert_eq!(
            (c.scan_topic.as_str(), c.odom_topic.as_str()),
            ("/tb3/scan", "/odom")
        );
        assert_eq!(c.view_prefix, "/vantage");
    }

    fn raw(payload: Vec<u8>, attachment: Option<Vec<u8>>) -> RawSample {
        RawSample {
            payload,
            attachment,
        }
    }

    #[test]
    fn samples_without_the_attachment_or_with_bad_cdr_are_refused_by_kind() {
        let good = vantage_ros2::encode(&ros::Odometry::default());
        let att = Attachment {
            sequence: 1,
            source_timestamp_ns: 0,
            gid: [1; 16],
        }
        .encode()
        .to_vec();
        assert!(take::<ros::Odometry>(&raw(good.clone(), Some(att.clone())), true).is_ok());
        assert!(
            take::<ros::Odometry>(&raw(good.clone(), None), false).is_ok(),
            "ros2dds: no attachment"
        );
        assert_eq!(
            take::<ros::Odometry>(&raw(good.clone(), None), true).err(),
            Some("sample without the rmw_zenoh attachment")
        );
        assert_eq!(
            take::<ros::Odometry>(&raw(good.clone(), Some(att[..20].to_vec())), true).err(),
            Some("malformed attachment")
        );
        assert_eq!(
            take::<ros::Odometry>(&raw(good[..40].to_vec(), Some(att.clone())), true).err(),
            Some("CDR that does not decode as the type")
        );
        let mut other = good.clone();
        other[1] = 3;
        assert_eq!(
            take::<ros::Odometry>(&raw(other, Some(att.clone())), true).err(),
            Some("payload not plain CDR (wrong encapsulation)")
        );
        assert_eq!(
            take::<ros::Odometry>(&raw(vec![0, 1], Some(att)), true).err(),
            Some("payload shorter than the CDR header")
        );
    }
}

//! The recorder's channels: ROS 2 topic names (as the ROS 2 bridge publishes them) and types.

/// `nav_msgs/msg/OccupancyGrid`: the robot's map (frame `map`).
pub const MAP: &str = "/map";
/// `nav_msgs/msg/Odometry`: the robot's pose in `map` and its velocity in `base_link`.
pub const ODOM: &str = "/odom";
/// `sensor_msgs/msg/LaserScan`: the scan, in the sensor's frame.
pub const SCAN: &str = "/scan";
/// `tf2_msgs/msg/TFMessage`: `map → base_link` (and, at run time, `map → base_scan` from each
/// scan's sensor pose).
pub const TF: &str = "/tf";
/// `geometry_msgs/msg/TwistStamped`: the velocity command (body frame).
pub const CMD_VEL: &str = "/cmd_vel";
/// `geometry_msgs/msg/PoseArray`: the sampled candidate views of a plan.
pub const CANDIDATES: &str = "/vantage/candidates";
/// `geometry_msgs/msg/PoseStamped`: the chosen view.
pub const NEXT_BEST_VIEW: &str = "/vantage/next_best_view";
/// `nav_msgs/msg/Path`: the global planner's path.
pub const GLOBAL_PATH: &str = "/vantage/global_path";
/// `std_msgs/msg/String`: the run's status, one JSON object a message
/// (`{"time_s", "exploration", "known_cells", "explored_fraction", ...}`).
pub const STATUS: &str = "/vantage/status";
/// `std_msgs/msg/String`: the run's metrics at its end (the `metrics.json` summary, JSON).
pub const METRICS: &str = "/vantage/metrics";
/// `std_msgs/msg/String`, once at the start: what runs (JSON: `source`, `world`, `method`,
/// `explorable_cells`, ...).
pub const RUN: &str = "/vantage/run";
/// `std_msgs/msg/Float64`: explored fraction, 0–1 (a number Foxglove's Plot panel draws).
pub const EXPLORED_FRACTION: &str = "/vantage/explored_fraction";
/// `nav_msgs/msg/OccupancyGrid`, once: the area there is to explore (0 = explorable, −1 = not),
/// from a simulated world's ground truth; a real robot's recording has none.
pub const EXPLORABLE: &str = "/vantage/explorable";

/// The frame of the map and of every plan.
pub const MAP_FRAME: &str = "map";
/// The robot's body frame.
pub const BODY_FRAME: &str = "base_link";
/// The scanner's frame (at the body's origin in the lab).
pub const SCAN_FRAME: &str = "base_scan";

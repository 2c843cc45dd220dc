//! Sensor, pose, velocity and clock messages (mirrors of `sensor_msgs/LaserScan`,
//! `nav_msgs/Odometry`, `geometry_msgs/PoseStamped`, `geometry_msgs/TwistStamped`,
//! `rosgraph_msgs/Clock`).

use nalgebra::{Isometry2, Vector2};
use serde::{Deserialize, Serialize};

use crate::header::Header;
use crate::validate::{
    check_finite, check_name, check_pose, check_positive, check_vector, InvalidField,
};

/// Implements [`crate::WireMessage`] for a type with a `header` field and a `check` method.
macro_rules! wire_message {
    ($ty:ty, $id:expr) => {
        impl $crate::codec::WireMessage for $ty {
            const WIRE_ID: u8 = $id;
            const NAME: &'static str = stringify!($ty);
            fn header(&self) -> &$crate::header::Header {
                &self.header
            }
            fn validate(&self) -> Result<(), $crate::validate::InvalidField> {
                self.header.validate()?;
                self.check()
            }
        }
    };
}
pub(crate) use wire_message;

/// One planar range scan (`sensor_msgs/LaserScan`; the 2-D camera of the paper is one too).
///
/// Ray `i` points at `angle_min_rad + i * angle_increment_rad` in the sensor frame (counter-clockwise
/// from the sensor's x axis) and measured `ranges_m[i]` metres. `header.frame_id` is `sensor`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Stamp = when the scan was taken; frame = `sensor`.
    pub header: Header,
    /// Sensor pose in the map frame when the scan was taken (a ROS gateway publishes it as a tf).
    pub map_from_sensor: Isometry2<f64>,
    /// Angle of the first ray, radians, sensor frame.
    pub angle_min_rad: f64,
    /// Angle of the last ray, radians, sensor frame.
    pub angle_max_rad: f64,
    /// Angle between consecutive rays, radians.
    pub angle_increment_rad: f64,
    /// Time between consecutive rays, seconds (0 for a camera that sees all rays at once).
    pub time_increment_s: f64,
    /// Time between scans, seconds.
    pub scan_time_s: f64,
    /// Shortest valid range, metres.
    pub range_min_m: f32,
    /// Longest valid range, metres; a ray that hit nothing reads `f32::INFINITY`.
    pub range_max_m: f32,
    /// Measured range per ray, metres (`>= 0`; `+inf` = no return, `-inf` = too close, NaN =
    /// erroneous, as REP 117 says; the LDS-01 sends `0` for a beam with no usable return).
    pub ranges_m: Vec<f32>,
}

impl LaserScan {
    fn check(&self) -> Result<(), InvalidField> {
        check_pose("map_from_sensor", &self.map_from_sensor)?;
        check_finite("angle_min_rad", self.angle_min_rad)?;
        check_finite("angle_max_rad", self.angle_max_rad)?;
        check_finite("angle_increment_rad", self.angle_increment_rad)?;
        check_finite("time_increment_s", self.time_increment_s)?;
        check_finite("scan_time_s", self.scan_time_s)?;
        check_finite("range_min_m", self.range_min_m.into())?;
        check_positive("range_max_m", self.range_max_m.into())?;
        if let Some(n) = self.ranges_m.len().checked_sub(1) {
            let last = self.angle_min_rad + self.angle_increment_rad * n as f64;
            if (last - self.angle_max_rad).abs() > self.angle_increment_rad.abs() * 0.5 + 1e-9 {
                return Err(InvalidField::new(
                    "angle_max_rad",
                    format!(
                        "{} rays from {} by {} end at {last}, not {}",
                        n + 1,
                        self.angle_min_rad,
                        self.angle_increment_rad,
                        self.angle_max_rad
                    ),
                ));
            }
        }
        // NaN (an erroneous reading) and ±inf (no return / too close) are what REP 117 lets a
        // scanner send: the mapper classifies them (`vantage_core::scan::classify_range`). Only a
        // finite negative distance is malformed.
        match self.ranges_m.iter().position(|r| r.is_finite() && *r < 0.0) {
            None => Ok(()),
            Some(i) => Err(InvalidField::new(
                format!("ranges_m[{i}]"),
                format!("{} is a negative distance", self.ranges_m[i]),
            )),
        }
    }
}
wire_message!(LaserScan, 1);

/// Robot pose and velocity (`nav_msgs/Odometry` without covariances). `header.frame_id` is `map`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp = when the pose was valid; frame = `map`.
    pub header: Header,
    /// The body frame the pose is of, normally `base_link`.
    pub child_frame_id: String,
    /// Robot pose in the map frame.
    pub map_from_robot: Isometry2<f64>,
    /// Linear velocity in the robot frame, m/s (x forward).
    pub linear_mps: Vector2<f64>,
    /// Angular velocity about z, rad/s (counter-clockwise positive).
    pub angular_radps: f64,
}

impl Odometry {
    fn check(&self) -> Result<(), InvalidField> {
        check_name("child_frame_id", &self.child_frame_id, true)?;
        check_pose("map_from_robot", &self.map_from_robot)?;
        check_vector("linear_mps", &self.linear_mps)?;
        check_finite("angular_radps", self.angular_radps)
    }
}
wire_message!(Odometry, 2);

/// A pose (`geometry_msgs/PoseStamped`): `pose` maps the target frame into `header.frame_id`.
/// On `cmd_pose` it is a pose command (the paper preset's teleport) in the `map` frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Frame of the pose (normally `map`).
    pub header: Header,
    /// `<header.frame_id>_from_target`, metres and radians.
    pub pose: Isometry2<f64>,
}

impl PoseStamped {
    fn check(&self) -> Result<(), InvalidField> {
        check_pose("pose", &self.pose)
    }
}
wire_message!(PoseStamped, 3);

/// A velocity command on `cmd_vel` (`geometry_msgs/TwistStamped`, planar). Frame `base_link`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Frame = `base_link`.
    pub header: Header,
    /// Linear velocity in the robot frame, m/s (x forward; y is 0 for a differential drive).
    pub linear_mps: Vector2<f64>,
    /// Angular velocity about z, rad/s (counter-clockwise positive).
    pub angular_radps: f64,
}

impl Twist {
    fn check(&self) -> Result<(), InvalidField> {
        check_vector("linear_mps", &self.linear_mps)?;
        check_finite("angular_radps", self.angular_radps)
    }
}
wire_message!(Twist, 4);

/// Simulated time (`rosgraph_msgs/Clock`), published by the sim bridge. The header stamp is wall time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Stamp = wall time when the tick was published.
    pub header: Header,
    /// Simulated seconds since the sim started.
    pub sim_time_s: f64,
    /// Simulated seconds per wall second (e.g. 20 for tests).
    pub real_time_factor: f64,
}

impl Clock {
    fn check(&self) -> Result<(), InvalidField> {
        check_finite("sim_time_s", self.sim_time_s)?;
        check_positive("real_time_factor", self.real_time_factor)
    }
}
wire_message!(Clock, 5);

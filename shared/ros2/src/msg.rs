//! ROS 2 message structs, field for field as the IDL has them (names, order, widths), so that
//! CDR of a struct is the CDR of the message. Frames and units are ROS's: REP 103 (x forward,
//! metres, radians, counter-clockwise positive), REP 105 (`map`, `odom`, `base_link`).
//!
//! Every struct derives serde; [`crate::cdr`] writes and reads them. The field types follow the
//! IDL mapping: `float32` → `f32`, `float64` → `f64`, `string` → `String`, `T[]` → `Vec<T>`,
//! `T[N]` → `[T; N]`.

use serde::{Deserialize, Serialize};

/// A message type: its full ROS 2 name, whose definition is in [`crate::definitions`].
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> {
    /// `pkg/msg/Type`.
    const TYPE_NAME: &'static str;
}

macro_rules! ros_message {
    ($ty:ty, $name:literal) => {
        impl RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the clock's epoch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, [0, 1e9).
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces/msg/Time");

impl Time {
    /// The time of `seconds` (rounded down to the nanosecond; saturating at the i32 range).
    pub fn from_secs_f64(seconds: f64) -> Self {
        if !seconds.is_finite() {
            return Self::default();
        }
        let whole = seconds
            .floor()
            .clamp(f64::from(i32::MIN), f64::from(i32::MAX));
        let nanosec = ((seconds - whole) * 1e9).clamp(0.0, 999_999_999.0) as u32;
        Self {
            sec: whole as i32,
            nanosec,
        }
    }

    /// Seconds as `f64`.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`: when and in which frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// The frame the data is in (`base_scan`, `odom`, `map`, ...).
    pub frame_id: String,
}
ros_message!(Header, "std_msgs/msg/Header");

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
ros_message!(StringMsg, "std_msgs/msg/String");

/// `std_msgs/msg/Float64`: one number (the recorder's explored fraction, which Foxglove plots).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The number.
    pub data: f64,
}
ros_message!(Float64, "std_msgs/msg/Float64");

/// `geometry_msgs/msg/Point`, metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}
ros_message!(Point, "geometry_msgs/msg/Point");

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}
ros_message!(Vector3, "geometry_msgs/msg/Vector3");

/// `geometry_msgs/msg/Quaternion` (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}
ros_message!(Quaternion, "geometry_msgs/msg/Quaternion");

impl Default for Quaternion {
    /// The identity, as the definition's defaults say.
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// The rotation by `yaw` radians about z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The yaw (rotation about z) of this rotation, radians in (−π, π]; the roll and pitch of a
    /// ground robot are ignored. Correct for a quaternion of any norm (both terms scale alike).
    pub fn yaw(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = self.w * self.w + self.x * self.x - self.y * self.y - self.z * self.z;
        siny.atan2(cosy)
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}
ros_message!(Pose, "geometry_msgs/msg/Pose");

impl Pose {
    /// The planar pose (x, y, yaw) in metres and radians.
    pub fn planar(x: f64, y: f64, yaw: f64) -> Self {
        Self {
            position: Point { x, y, z: 0.0 },
            orientation: Quaternion::from_yaw(yaw),
        }
    }
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Time and frame.
    pub header: Header,
    /// The pose in `header.frame_id`.
    pub pose: Pose,
}
ros_message!(PoseStamped, "geometry_msgs/msg/PoseStamped");

/// `geometry_msgs/msg/PoseArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    /// Time and frame.
    pub header: Header,
    /// The poses in `header.frame_id`.
    pub poses: Vec<Pose>,
}
ros_message!(PoseArray, "geometry_msgs/msg/PoseArray");

/// A row-major 6×6 covariance (x, y, z, rotation about x, y, z), the `float64[36]` of the
/// `*WithCovariance` messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        d.deserialize_tuple(36, Visitor)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance.
    pub covariance: Covariance,
}
ros_message!(PoseWithCovariance, "geometry_msgs/msg/PoseWithCovariance");

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// m/s.
    pub linear: Vector3,
    /// rad/s.
    pub angular: Vector3,
}
ros_message!(Twist, "geometry_msgs/msg/Twist");

impl Twist {
    /// A ground robot's command: `forward` m/s along x and `yaw_rate` rad/s about z.
    pub fn planar(forward: f64, yaw_rate: f64) -> Self {
        Self {
            linear: Vector3 {
                x: forward,
                ..Vector3::default()
            },
            angular: Vector3 {
                z: yaw_rate,
                ..Vector3::default()
            },
        }
    }
}

/// `geometry_msgs/msg/TwistStamped` (what TurtleBot3 on Jazzy reads on `/cmd_vel`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Time and frame (`base_link`).
    pub header: Header,
    /// The velocity.
    pub twist: Twist,
}
ros_message!(TwistStamped, "geometry_msgs/msg/TwistStamped");

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The velocity.
    pub twist: Twist,
    /// Its covariance.
    pub covariance: Covariance,
}
ros_message!(TwistWithCovariance, "geometry_msgs/msg/TwistWithCovariance");

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation, m.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}
ros_message!(Transform, "geometry_msgs/msg/Transform");

/// `geometry_msgs/msg/TransformStamped`: `child_frame_id` expressed in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Time and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Parent from child.
    pub transform: Transform,
}
ros_message!(TransformStamped, "geometry_msgs/msg/TransformStamped");

/// `tf2_msgs/msg/TFMessage` (`/tf`, `/tf_static`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TfMessage, "tf2_msgs/msg/TFMessage");

/// `sensor_msgs/msg/LaserScan`: a planar scan, angles in the header's frame (radians,
/// counter-clockwise from x), ranges in metres (REP 117: `+inf` no return, NaN invalid).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Time of the first beam and the scanner's frame.
    pub header: Header,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Between beams, rad.
    pub angle_increment: f32,
    /// Between measurements, s.
    pub time_increment: f32,
    /// Between scans, s.
    pub scan_time: f32,
    /// Minimum valid range, m.
    pub range_min: f32,
    /// Maximum valid range, m.
    pub range_max: f32,
    /// One range per beam, m.
    pub ranges: Vec<f32>,
    /// One intensity per beam (device units), or none.
    pub intensities: Vec<f32>,
}
ros_message!(LaserScan, "sensor_msgs/msg/LaserScan");

/// `nav_msgs/msg/Odometry`: pose in `header.frame_id` (`odom`), twist in `child_frame_id`
/// (`base_footprint` / `base_link`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Time and the pose's frame.
    pub header: Header,
    /// The twist's frame.
    pub child_frame_id: String,
    /// The body's pose.
    pub pose: PoseWithCovariance,
    /// The body's velocity.
    pub twist: TwistWithCovariance,
}
ros_message!(Odometry, "nav_msgs/msg/Odometry");

/// `nav_msgs/msg/MapMetaData`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Cell side, m.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// The pose of cell (0, 0)'s corner in the map frame.
    pub origin: Pose,
}
ros_message!(MapMetaData, "nav_msgs/msg/MapMetaData");

/// `nav_msgs/msg/OccupancyGrid`: row-major from the origin, −1 unknown, 0–100 occupancy percent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Time and frame (`map`).
    pub header: Header,
    /// Size, resolution, origin.
    pub info: MapMetaData,
    /// width × height cells.
    pub data: Vec<i8>,
}
ros_message!(OccupancyGrid, "nav_msgs/msg/OccupancyGrid");

/// `nav_msgs/msg/Path`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Time and frame.
    pub header: Header,
    /// The poses along the path.
    pub poses: Vec<PoseStamped>,
}
ros_message!(Path, "nav_msgs/msg/Path");

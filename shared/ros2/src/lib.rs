//! vantage-ros2: the ROS 2 side of the wire, without a ROS installation. Pure: no I/O, no async.
//!
//! * [`msg`] — message structs mirroring the ROS 2 IDL field for field (`sensor_msgs/LaserScan`,
//!   `nav_msgs/Odometry`, `OccupancyGrid`, `Path`, `geometry_msgs/TwistStamped`, `PoseArray`,
//!   `PoseStamped`, `tf2_msgs/TFMessage`, ...).
//! * [`cdr`] — CDR with the 4-byte encapsulation header, as rmw implementations exchange it.
//! * [`definitions`] and [`typehash`] — the `.msg` definitions and their REP-2016 (RIHS01) type
//!   hashes, computed by the REP's algorithm.
//! * [`convert`] — Vantage's wire messages as ROS 2 messages (the bridge's view topics, the
//!   recorder's channels).
//! * [`rmw`] — rmw_zenoh's key expressions, the sample attachment and the liveliness tokens that
//!   make the bridge a ROS 2 node (`ros2 node list`, `ros2 topic info -v`), plus the plain keys of
//!   `zenoh-bridge-ros2dds`.
//!
//! The ros2-bridge service moves these over Zenoh; the recorder of the view/record work reuses
//! the types and the CDR. Invariant: decoding any byte string returns a message or a typed error,
//! never panics.

pub mod cdr;
pub mod convert;
pub mod definitions;
pub mod msg;
pub mod rmw;
pub mod typehash;

pub use cdr::{decode, encode, CdrError};
pub use msg::RosMessage;
pub use typehash::{type_hash, TypeHash, TypeHashError};

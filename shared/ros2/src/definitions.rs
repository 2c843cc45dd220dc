//! The message definitions the bridge speaks, in `.msg` syntax, fields only (comments and
//! constants dropped: neither enters a type hash or the wire).
//!
//! Source: ros2/common_interfaces (sensor_msgs, nav_msgs, geometry_msgs, std_msgs), ros2/rcl_interfaces
//! (builtin_interfaces) and ros2/geometry2 (tf2_msgs), as released for ROS 2 Jazzy. Default values
//! (`float64 w 1`) are kept where the upstream file has them: they are part of the definition but
//! not of the hash (REP-2016 drops them).

/// One message definition: its full name (`pkg/msg/Type`) and its fields, one per line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Definition {
    /// `pkg/msg/Type`, as in a type description.
    pub name: &'static str,
    /// The `.msg` text: `type name [default]` per line.
    pub text: &'static str,
}

/// Every definition known here, dependencies included.
pub const DEFINITIONS: &[Definition] = &[
    Definition {
        name: "builtin_interfaces/msg/Time",
        text: "int32 sec\nuint32 nanosec",
    },
    Definition {
        name: "std_msgs/msg/Header",
        text: "builtin_interfaces/Time stamp\nstring frame_id",
    },
    Definition {
        name: "std_msgs/msg/String",
        text: "string data",
    },
    Definition {
        name: "std_msgs/msg/Float64",
        text: "float64 data",
    },
    Definition {
        name: "geometry_msgs/msg/Point",
        text: "float64 x\nfloat64 y\nfloat64 z",
    },
    Definition {
        name: "geometry_msgs/msg/Vector3",
        text: "float64 x\nfloat64 y\nfloat64 z",
    },
    Definition {
        name: "geometry_msgs/msg/Quaternion",
        text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    },
    Definition {
        name: "geometry_msgs/msg/Pose",
        text: "Point position\nQuaternion orientation",
    },
    Definition {
        name: "geometry_msgs/msg/PoseStamped",
        text: "std_msgs/Header header\nPose pose",
    },
    Definition {
        name: "geometry_msgs/msg/PoseArray",
        text: "std_msgs/Header header\nPose[] poses",
    },
    Definition {
        name: "geometry_msgs/msg/PoseWithCovariance",
        text: "Pose pose\nfloat64[36] covariance",
    },
    Definition {
        name: "geometry_msgs/msg/Twist",
        text: "Vector3  linear\nVector3  angular",
    },
    Definition {
        name: "geometry_msgs/msg/TwistStamped",
        text: "std_msgs/Header header\nTwist twist",
    },
    Definition {
        name: "geometry_msgs/msg/TwistWithCovariance",
        text: "Twist twist\nfloat64[36] covariance",
    },
    Definition {
        name: "geometry_msgs/msg/Transform",
        text: "Vector3 translation\nQuaternion rotation",
    },
    Definition {
        name: "geometry_msgs/msg/TransformStamped",
        text: "std_msgs/Header header\nstring child_frame_id\nTransform transform",
    },
    Definition {
        name: "tf2_msgs/msg/TFMessage",
        text: "geometry_msgs/TransformStamped[] transforms",
    },
    Definition {
        name: "sensor_msgs/msg/LaserScan",
        text: "std_msgs/Header header\n\
               float32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
               float32 time_increment\nfloat32 scan_time\n\
               float32 range_min\nfloat32 range_max\n\
               float32[] ranges\nfloat32[] intensities",
    },
    Definition {
        name: "nav_msgs/msg/Odometry",
        text: "std_msgs/Header header\nstring child_frame_id\n\
               geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist",
    },
    Definition {
        name: "nav_msgs/msg/MapMetaData",
        text: "builtin_interfaces/Time map_load_time\nfloat32 resolution\n\
               uint32 width\nuint32 height\ngeometry_msgs/Pose origin",
    },
    Definition {
        name: "nav_msgs/msg/OccupancyGrid",
        text: "std_msgs/Header header\nMapMetaData info\nint8[] data",
    },
    Definition {
        name: "nav_msgs/msg/Path",
        text: "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    },
];

/// The definition of `name` (`pkg/msg/Type`), if known here.
pub fn definition(name: &str) -> Option<&'static Definition> {
    DEFINITIONS.iter().find(|d| d.name == name)
}

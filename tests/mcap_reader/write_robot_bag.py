#!/usr/bin/env python3
"""A stand-in for a real robot's rosbag2 recording, written by `mcap-ros2-support` (zstd chunks, as
rosbag2 writes them by default; nothing of Vantage's): a robot drives through a 6 m × 4 m room at
0.2 m/s with a 360° lidar (ranges computed exactly against the walls, noise-free, 3.5 m max,
`inf` beyond), as `/scan` + `/odom` only, or with SLAM's `/map` + `/tf` (map → odom → base_footprint)
instead of `/odom`.

usage: write_robot_bag.py OUT.mcap scan|map
"""
import math
import sys

from mcap_ros2.writer import Writer

TIME = "int32 sec\nuint32 nanosec"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id"
SEP = "\n" + "=" * 80 + "\nMSG: "
POSE = "Point position\nQuaternion orientation"
SCHEMAS = {
    "sensor_msgs/msg/LaserScan": "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities"
    + SEP + "std_msgs/Header\n" + HEADER + SEP + "builtin_interfaces/Time\n" + TIME,
    "nav_msgs/msg/Odometry": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist"
    + SEP + "std_msgs/Header\n" + HEADER + SEP + "builtin_interfaces/Time\n" + TIME
    + SEP + "geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance"
    + SEP + "geometry_msgs/Pose\n" + POSE
    + SEP + "geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z"
    + SEP + "geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"
    + SEP + "geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance"
    + SEP + "geometry_msgs/Twist\nVector3 linear\nVector3 angular"
    + SEP + "geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms"
    + SEP + "geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform"
    + SEP + "std_msgs/Header\n" + HEADER + SEP + "builtin_interfaces/Time\n" + TIME
    + SEP + "geometry_msgs/Transform\nVector3 translation\nQuaternion rotation"
    + SEP + "geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"
    + SEP + "geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "nav_msgs/msg/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data"
    + SEP + "std_msgs/Header\n" + HEADER + SEP + "builtin_interfaces/Time\n" + TIME
    + SEP + "nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin"
    + SEP + "geometry_msgs/Pose\n" + POSE
    + SEP + "geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z"
    + SEP + "geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
}
ROOM = (6.0, 4.0)  # walls at x = 0, 6 and y = 0, 4 (metres, odom frame)
EPOCH = 1_765_000_000  # a robot's clock: Unix time, not 0


def wall_range(x, y, a, max_r):
    """Distance from (x, y) along angle a to the room's walls, inf beyond max_r."""
    best = math.inf
    c, s = math.cos(a), math.sin(a)
    for (wall, along) in ((0.0, c), (ROOM[0], c)):
        if abs(along) > 1e-12:
            t = (wall - x) / along
            if t > 0:
                best = min(best, t)
    for (wall, along) in ((0.0, s), (ROOM[1], s)):
        if abs(along) > 1e-12:
            t = (wall - y) / along
            if t > 0:
                best = min(best, t)
    return best if best <= max_r else math.inf


def stamp(t):
    ns = int(round((EPOCH + t) * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, ns


def main():
    out, mode = sys.argv[1], sys.argv[2]
    with open(out, "wb") as f:
        w = Writer(f)
        schemas = {name: w.register_msgdef(name, text) for name, text in SCHEMAS.items()}
        n, dt, speed = 61, 0.5, 0.2  # 30 s, a scan and a pose every 0.5 s: 4 m along x, 2 m along y
        for i in range(n):
            t = i * dt
            x = 1.0 + speed * t if t <= 20.0 else 5.0
            y = 1.0 if t <= 20.0 else 1.0 + speed * (t - 20.0)
            yaw = 0.0 if t <= 20.0 else math.pi / 2
            st, ns = stamp(t)
            q = {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}
            beams = 360
            inc = 2 * math.pi / beams
            ranges = [wall_range(x, y, yaw - math.pi + k * inc, 3.5) for k in range(beams)]
            w.write_message("/scan", schemas["sensor_msgs/msg/LaserScan"], {
                "header": {"stamp": st, "frame_id": "base_scan"},
                "angle_min": -math.pi, "angle_max": math.pi - inc, "angle_increment": inc,
                "time_increment": 0.0, "scan_time": 0.2, "range_min": 0.12, "range_max": 3.5,
                "ranges": ranges, "intensities": []}, log_time=ns, publish_time=ns)
            if mode == "scan":
                w.write_message("/odom", schemas["nav_msgs/msg/Odometry"], {
                    "header": {"stamp": st, "frame_id": "odom"}, "child_frame_id": "base_footprint",
                    "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q},
                             "covariance": [0.0] * 36},
                    "twist": {"twist": {"linear": {"x": speed, "y": 0.0, "z": 0.0},
                                        "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                              "covariance": [0.0] * 36}}, log_time=ns, publish_time=ns)
            else:
                # SLAM: map → odom (offset 0.5, 0.25), odom → base_footprint, and a map that
                # reveals the room column by column as the robot drives.
                tf = {"transforms": [
                    {"header": {"stamp": st, "frame_id": "map"}, "child_frame_id": "odom",
                     "transform": {"translation": {"x": 0.5, "y": 0.25, "z": 0.0},
                                   "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
                    {"header": {"stamp": st, "frame_id": "odom"}, "child_frame_id": "base_footprint",
                     "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": q}}]}
                w.write_message("/tf", schemas["tf2_msgs/msg/TFMessage"], tf, log_time=ns, publish_time=ns)
                if i % 4 == 0:
                    res, width, height = 0.1, 70, 50
                    seen = min(width, int((x + 0.5 + 2.0) / res))
                    data = [(100 if (cx in (5, 65) or cy in (3, 43)) else 0) if cx < seen and 3 <= cy <= 43 and 5 <= cx <= 65 else -1
                            for cy in range(height) for cx in range(width)]
                    w.write_message("/map", schemas["nav_msgs/msg/OccupancyGrid"], {
                        "header": {"stamp": st, "frame_id": "map"},
                        "info": {"map_load_time": st, "resolution": res, "width": width, "height": height,
                                 "origin": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
                        "data": data}, log_time=ns, publish_time=ns)
        w.finish()


if __name__ == "__main__":
    main()

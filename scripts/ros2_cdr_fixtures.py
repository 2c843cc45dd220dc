#!/usr/bin/env python3
"""Writes shared/ros2/tests/fixtures/cdr_golden.json: the CDR bytes that an independent ROS 2
library (rosbags, its Jazzy type store) makes for fixed example values of every message type the
bridge speaks, and the RIHS01 hashes it computes. The Rust test `cdr_matches_rosbags` builds the
same values with vantage-ros2 and compares byte for byte.

    python3 -m venv /tmp/ros2-fixtures && /tmp/ros2-fixtures/bin/pip install rosbags==0.11.9
    /tmp/ros2-fixtures/bin/python scripts/ros2_cdr_fixtures.py

The values here and in shared/ros2/tests/cdr_golden.rs must stay the same.
"""
import json
import math
import pathlib

import numpy as np
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_JAZZY)
T = ts.types
Time = T["builtin_interfaces/msg/Time"]
Header = T["std_msgs/msg/Header"]
Point = T["geometry_msgs/msg/Point"]
Quaternion = T["geometry_msgs/msg/Quaternion"]
Pose = T["geometry_msgs/msg/Pose"]
Vector3 = T["geometry_msgs/msg/Vector3"]
Twist = T["geometry_msgs/msg/Twist"]


def header(sec, frame):
    return Header(stamp=Time(sec=sec, nanosec=123456789), frame_id=frame)


def pose(x, y, yaw):
    return Pose(position=Point(x=x, y=y, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def twist(v, w):
    return Twist(linear=Vector3(x=v, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=w))


cov = np.array([i * 0.5 for i in range(36)], dtype=np.float64)
samples = {
    "sensor_msgs/msg/LaserScan": T["sensor_msgs/msg/LaserScan"](
        header=header(7, "base_scan"), angle_min=0.0, angle_max=6.2657318, angle_increment=0.017453292,
        time_increment=0.0005592, scan_time=0.2, range_min=0.12, range_max=3.5,
        ranges=np.array([0.5, 1.25, float("inf"), 0.0, 3.4], dtype=np.float32),
        intensities=np.array([], dtype=np.float32)),
    "nav_msgs/msg/Odometry": T["nav_msgs/msg/Odometry"](
        header=header(8, "odom"), child_frame_id="base_footprint",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(1.5, -2.25, 0.75), covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(0.2, -0.5), covariance=cov)),
    "geometry_msgs/msg/Twist": twist(0.22, 2.84),
    "geometry_msgs/msg/TwistStamped": T["geometry_msgs/msg/TwistStamped"](
        header=header(9, "base_link"), twist=twist(-0.1, 0.3)),
    "nav_msgs/msg/OccupancyGrid": T["nav_msgs/msg/OccupancyGrid"](
        header=header(10, "map"),
        info=T["nav_msgs/msg/MapMetaData"](map_load_time=Time(sec=1, nanosec=2), resolution=0.05,
                                           width=3, height=2, origin=pose(-10.0, -10.0, 0.0)),
        data=np.array([-1, 0, 100, 0, -1, 50], dtype=np.int8)),
    "nav_msgs/msg/Path": T["nav_msgs/msg/Path"](
        header=header(11, "map"),
        poses=[T["geometry_msgs/msg/PoseStamped"](header=header(11, "map"), pose=pose(0.5, 0.5, 0.0)),
               T["geometry_msgs/msg/PoseStamped"](header=header(12, "map"), pose=pose(1.0, 2.0, 1.0))]),
    "geometry_msgs/msg/PoseArray": T["geometry_msgs/msg/PoseArray"](
        header=header(13, "map"), poses=[pose(1.0, 1.0, 0.5), pose(-3.0, 4.0, -2.0)]),
    "geometry_msgs/msg/PoseStamped": T["geometry_msgs/msg/PoseStamped"](
        header=header(14, "map"), pose=pose(2.0, 3.0, 3.0)),
    "tf2_msgs/msg/TFMessage": T["tf2_msgs/msg/TFMessage"](transforms=[
        T["geometry_msgs/msg/TransformStamped"](
            header=header(15, "map"), child_frame_id="odom",
            transform=T["geometry_msgs/msg/Transform"](translation=Vector3(x=0.1, y=-0.2, z=0.0),
                                                       rotation=Quaternion(x=0.0, y=0.0, z=math.sin(0.05), w=math.cos(0.05))))]),
    "std_msgs/msg/String": T["std_msgs/msg/String"](data="exploring 42.5 m2"),
}

out = {
    "generator": "rosbags 0.11.9, Stores.ROS2_JAZZY (scripts/ros2_cdr_fixtures.py)",
    "cdr": {name: ts.serialize_cdr(msg, name).hex() for name, msg in samples.items()},
    "rihs01": {name: ts.hash_rihs01(name) for name in samples},
}
path = pathlib.Path(__file__).resolve().parent.parent / "shared/ros2/tests/fixtures/cdr_golden.json"
path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
print(f"wrote {path}")

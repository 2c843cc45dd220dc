#!/usr/bin/env python3
"""A simulated TurtleBot3 Burger speaking ROS 2 over rmw_zenoh's wire protocol, written without any
of Vantage's code: Zenoh's Python binding for transport, rosbags for CDR and type hashes.

It is the rmw_zenoh router (listens on --listen) and a ROS 2 robot on it:
  * publishes /scan (sensor_msgs/LaserScan: 360 beams, 0.12-3.5 m, 5 Hz, beams taken one after the
    other over the scan while the robot moves, 1 cm noise, a few 0 readings) and /odom
    (nav_msgs/Odometry, odom frame = the start pose), with rmw_zenoh's 33-byte attachment;
  * subscribes /cmd_vel (geometry_msgs/TwistStamped) and integrates a unicycle within the Burger's
    limits; a step whose 0.105 m disc would overlap a wall (or unknown) cell of the ground truth is
    refused and counted;
  * subscribes every /vantage/* topic and decodes each sample with rosbags; /vantage/map with a
    transient-local AdvancedSubscriber declared late, as rmw_zenoh does;
  * reads the ROS graph (liveliness tokens) like `ros2 node list` / `ros2 topic list`.

With --slam it also plays slam_toolbox: its odometry drifts (3 % scale, a yaw bias), it publishes
/tf map→odom correcting the drift (map = the start pose, yaw 0) and a growing /map (every 2 s,
transient local: cells its beams crossed free, the cells they ended in occupied).

With --pause-at-s T it plays an operator: at simulated second T it publishes a word that is not a
command and then "stop" on /vantage/control (std_msgs/String), measures how far the robot moves
while held (from 3 s after the stop), and publishes "resume" --pause-for-s later.

Time runs --rtf times faster than the wall clock (like Gazebo with use_sim_time); stamps are
1.7e9 s + simulated seconds. Stops on SIGTERM/SIGINT, after --max-wall-s, or 3 s after
/vantage/status said "complete"; writes --stats (JSON).
"""
import argparse
import json
import math
import os
import random
import signal
import struct
import threading
import time
from collections import deque

import numpy as np
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types

RADIUS = 0.105
MAX_V, MAX_W = 0.22, 2.84
MAX_A, MAX_ALPHA = 2.5, 3.2
SCAN_OFFSET_X = -0.032
BEAMS, RANGE_MIN, RANGE_MAX, SCAN_PERIOD = 360, 0.12, 3.5, 0.2
ODOM_PERIOD, STEP = 0.05, 0.01
EPOCH = 1_700_000_000.0


def dds(type_name):
    pkg, _, name = type_name.split("/")
    return f"{pkg}::msg::dds_::{name}_"


def data_key(domain, topic, type_name):
    return f"{domain}/{topic.strip('/')}/{dds(type_name)}/{TS.hash_rihs01(type_name)}"


def load_map(yaml_path):
    """map_server YAML + PGM (P5) → (occupied bool grid [row 0 = bottom], resolution, origin)."""
    meta = {}
    for line in open(yaml_path):
        if ":" in line and not line.strip().startswith("#"):
            k, v = line.split(":", 1)
            meta[k.strip()] = v.strip()
    image = os.path.join(os.path.dirname(yaml_path), meta["image"])
    res = float(meta["resolution"])
    origin = [float(x) for x in meta["origin"].strip("[]").split(",")][:2]
    negate = int(meta.get("negate", "0"))
    occ_th, free_th = float(meta["occupied_thresh"]), float(meta["free_thresh"])
    data = open(image, "rb").read()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval (comments skipped)
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while data[pos:pos + 1] != b"\n":
                pos += 1
            continue
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        fields.append(data[start:pos])
    assert fields[0] == b"P5", f"{image}: not a binary PGM"
    w, h, maxval = int(fields[1]), int(fields[2]), int(fields[3])
    pix = np.frombuffer(data[pos + 1:pos + 1 + w * h], dtype=np.uint8).reshape(h, w).astype(float)
    p = pix / maxval if negate else (maxval - pix) / maxval
    occupied = p > occ_th
    free = p < free_th
    # Image row 0 is the top; grid row 0 the bottom. Unknown counts as a wall for the body.
    return np.flipud(~free | occupied), np.flipud(free & ~occupied), res, origin


class World:
    def __init__(self, yaml_path):
        self.blocked, self.free, self.res, self.origin = load_map(yaml_path)
        self.h, self.w = self.blocked.shape

    def cell(self, x, y):
        return int(math.floor((x - self.origin[0]) / self.res)), int(math.floor((y - self.origin[1]) / self.res))

    def blocked_at(self, cx, cy):
        return not (0 <= cx < self.w and 0 <= cy < self.h) or bool(self.blocked[cy, cx])

    def clearance(self, x, y, reach=0.4):
        """Distance from (x, y) to the nearest blocked cell (its square), up to reach; outside
        the map counts as blocked."""
        cx, cy = self.cell(x, y)
        k = int(math.ceil(reach / self.res)) + 1
        i0, j0 = cx - k, cy - k
        window = np.ones((2 * k + 1, 2 * k + 1), dtype=bool)
        a0, b0 = max(i0, 0), max(j0, 0)
        a1, b1 = min(cx + k + 1, self.w), min(cy + k + 1, self.h)
        if a0 < a1 and b0 < b1:
            window[b0 - j0:b1 - j0, a0 - i0:a1 - i0] = self.blocked[b0:b1, a0:a1]
        js, is_ = np.nonzero(window)
        if len(js) == 0:
            return reach
        x0 = self.origin[0] + (is_ + i0) * self.res
        y0 = self.origin[1] + (js + j0) * self.res
        dx = np.maximum(np.maximum(x0 - x, 0.0), x - (x0 + self.res))
        dy = np.maximum(np.maximum(y0 - y, 0.0), y - (y0 + self.res))
        return float(min(reach, np.min(np.hypot(dx, dy))))

    def ranges(self, xs, ys, angles):
        """First blocked cell along each ray (numpy), inf when none within RANGE_MAX."""
        steps = np.arange(0.0, RANGE_MAX + 0.005, 0.005)
        px = xs[:, None] + np.cos(angles)[:, None] * steps[None, :]
        py = ys[:, None] + np.sin(angles)[:, None] * steps[None, :]
        cx = np.floor((px - self.origin[0]) / self.res).astype(int)
        cy = np.floor((py - self.origin[1]) / self.res).astype(int)
        outside = (cx < 0) | (cy < 0) | (cx >= self.w) | (cy >= self.h)
        hit = outside.copy()
        inside = ~outside
        hit[inside] = self.blocked[cy[inside], cx[inside]]
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
        r = np.where(first >= 0, steps[np.maximum(first, 0)], np.inf)
        self.last_rays = (cx, cy, inside, first)
        return r

    def mark(self, grid):
        """What the last rays saw, into an occupancy grid (−1/0/100, row 0 = bottom)."""
        cx, cy, inside, first = self.last_rays
        idx = np.arange(cx.shape[1])[None, :]
        before = np.where(first[:, None] >= 0, idx < first[:, None], True) & inside
        grid[cy[before], cx[before]] = 0
        rows = np.nonzero(first >= 0)[0]
        hx, hy = cx[rows, first[rows]], cy[rows, first[rows]]
        ok = (hx >= 0) & (hy >= 0) & (hx < self.w) & (hy < self.h)
        grid[hy[ok], hx[ok]] = 100

    def reachable_free(self, x, y):
        """Free cells 4-connected to the start's cell (what can be explored)."""
        seen = np.zeros_like(self.free)
        cx, cy = self.cell(x, y)
        todo = deque([(cx, cy)])
        seen[cy, cx] = True
        while todo:
            i, j = todo.popleft()
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if 0 <= a < self.w and 0 <= b < self.h and not seen[b, a] and self.free[b, a]:
                    seen[b, a] = True
                    todo.append((a, b))
        return seen


def stamp(t_sim):
    total = EPOCH + t_sim
    sec = int(math.floor(total))
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((total - sec) * 1e9))


def header(t_sim, frame):
    return T["std_msgs/msg/Header"](stamp=stamp(t_sim), frame_id=frame)


def quat(yaw):
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class Robot:
    def __init__(self, args):
        self.args = args
        self.world = World(args.map)
        self.start = (args.start[0], args.start[1], args.start[2])
        self.x, self.y, self.yaw = self.start
        self.slam = args.slam
        assert not self.slam or self.start[2] == 0.0, "--slam needs a start yaw of 0 (map = start)"
        self.odom = [0.0, 0.0, 0.0]  # the odometry's own pose (drifts with --slam)
        self.slam_grid = np.full((self.world.h, self.world.w), -1, dtype=np.int8)
        self.v = self.w = 0.0
        self.cmd = (0.0, 0.0)
        self.t = 0.0
        self.lock = threading.Lock()
        self.poses = deque(maxlen=400)  # (t, x, y, yaw) for per-beam poses
        self.stats = {
            "cmd_vel_received": 0, "cmd_vel_bad": 0, "cmd_vel_without_attachment": 0,
            "max_cmd_v": 0.0, "max_cmd_w": 0.0, "blocked_steps": 0, "min_clearance_m": 1e9,
            "distance_m": 0.0, "sim_time_s": 0.0, "views": {}, "view_errors": {},
            "map_history_replies": 0, "status_complete": False, "last_status": "",
            "graph": [], "status_words": [], "pause_moved_m": None, "pause_turned_rad": None,
            "pause_moving_cmds": 0, "end_offset_m": None, "zeros_after_complete": 0, "moving_after_complete_s": 0.0, "last_cmd": None, "odom_drift_m": 0.0, "explored_fraction": 0.0, "scans": 0, "odoms": 0,
        }
        self.last_map = None
        self.noise = np.random.default_rng(7)
        self.complete_at = None
        self.pause = None  # (phase, sim second of the stop, held pose)
        self.seq = {}
        conf = zenoh.Config()
        conf.insert_json5("mode", '"router"')
        conf.insert_json5("listen/endpoints", json.dumps([args.listen]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("timestamping/enabled", "true")
        self.session = zenoh.open(conf)
        zid = str(self.session.info.zid())
        self.gids = {}
        d = args.domain
        self.tokens = [self.session.liveliness().declare_token(f"@ros2_lv/{d}/{zid}/0/0/NN/%/%/turtlebot3_node")]
        self.pubs = {}
        topics = [("/scan", "sensor_msgs/msg/LaserScan", "2::,5:,:,:,,"),
                  ("/odom", "nav_msgs/msg/Odometry", "::,10:,:,:,,")]
        if args.slam:
            topics += [("/map", "nav_msgs/msg/OccupancyGrid", ":1:,1:,:,:,,"),
                       ("/tf", "tf2_msgs/msg/TFMessage", "::,100:,:,:,,")]
        if args.pause_at_s > 0:
            topics += [("/vantage/control", "std_msgs/msg/String", "::,10:,:,:,,")]
        for eid, (topic, ty, qos) in enumerate(topics, start=1):
            token = f"@ros2_lv/{d}/{zid}/0/{eid}/MP/%/%/turtlebot3_node/{topic.replace('/', '%')}/{dds(ty)}/{TS.hash_rihs01(ty)}/{qos}"
            self.tokens.append(self.session.liveliness().declare_token(token))
            self.pubs[topic] = (self.session.declare_publisher(data_key(d, topic, ty)), ty, os.urandom(16))
            self.seq[topic] = 1
        self.subs = [self.session.declare_subscriber(
            data_key(d, "/cmd_vel", "geometry_msgs/msg/TwistStamped"), self.on_cmd)]
        self.view_types = {
            "candidates": "geometry_msgs/msg/PoseArray",
            "next_best_view": "geometry_msgs/msg/PoseStamped",
            "global_path": "nav_msgs/msg/Path",
            "status": "std_msgs/msg/String",
        }
        for name, ty in self.view_types.items():
            self.subs.append(self.session.declare_subscriber(
                data_key(d, f"/vantage/{name}", ty), lambda s, n=name, ty=ty: self.on_view(n, ty, s)))
        self.map_sub = None

    def publish(self, topic, msg):
        pub, ty, gid = self.pubs[topic]
        seq = self.seq[topic]
        self.seq[topic] = seq + 1
        attachment = struct.pack("<qqB", seq, time.time_ns(), 16) + gid
        pub.put(bytes(TS.serialize_cdr(msg, ty)), attachment=attachment)

    def on_cmd(self, sample):
        try:
            if sample.attachment is None or len(sample.attachment.to_bytes()) != 33:
                self.stats["cmd_vel_without_attachment"] += 1
                return
            msg = TS.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/TwistStamped")
        except Exception:
            self.stats["cmd_vel_bad"] += 1
            return
        v, w = msg.twist.linear.x, msg.twist.angular.z
        with self.lock:
            self.stats["cmd_vel_received"] += 1
            self.stats["max_cmd_v"] = max(self.stats["max_cmd_v"], abs(v))
            self.stats["max_cmd_w"] = max(self.stats["max_cmd_w"], abs(w))
            if self.complete_at is not None and v == 0.0 and w == 0.0:
                self.stats["zeros_after_complete"] += 1
            if self.pause is not None and self.pause[0] == "held" and (v != 0.0 or w != 0.0):
                self.stats["pause_moving_cmds"] += 1
            if self.complete_at is not None and (v != 0.0 or w != 0.0):
                self.stats["moving_after_complete_s"] = max(
                    self.stats["moving_after_complete_s"], time.monotonic() - self.complete_at)
            self.stats["last_cmd"] = [v, w]
            self.cmd = (v, w)

    def on_view(self, name, ty, sample):
        try:
            if sample.attachment is None or len(sample.attachment.to_bytes()) != 33:
                raise ValueError("no rmw_zenoh attachment")
            msg = TS.deserialize_cdr(sample.payload.to_bytes(), ty)
        except Exception as e:
            with self.lock:
                self.stats["view_errors"][name] = self.stats["view_errors"].get(name, 0) + 1
                self.stats.setdefault("view_error_text", str(e))
            return
        with self.lock:
            self.stats["views"][name] = self.stats["views"].get(name, 0) + 1
            if name == "status":
                self.stats["last_status"] = msg.data
                word = msg.data.split(" ")[0]
                if word not in self.stats["status_words"]:
                    self.stats["status_words"].append(word)
                if msg.data.startswith("complete") and self.complete_at is None:
                    self.stats["status_complete"] = True
                    self.complete_at = time.monotonic()
            if name == "map":
                self.last_map = msg

    def on_map(self, sample):
        self.on_view("map", "nav_msgs/msg/OccupancyGrid", sample)

    def declare_late_map_subscriber(self):
        key = data_key(self.args.domain, "/vantage/map", "nav_msgs/msg/OccupancyGrid")
        history = zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=1)
        self.map_sub = zenoh.ext.declare_advanced_subscriber(self.session, key, self.on_map, history=history)

    def query_map_history(self):
        """What an rmw_zenoh transient-local subscription asks a publisher at start: the last
        sample of <key>/@adv/**, replied on the data key."""
        key = data_key(self.args.domain, "/vantage/map", "nav_msgs/msg/OccupancyGrid")
        replies = self.session.get(f"{key}/@adv/**?_max=1", accept_replies=zenoh.ReplyKeyExpr.ANY, timeout=3.0)
        good = 0
        for r in replies:
            if r.ok is None or r.ok.attachment is None or len(r.ok.attachment.to_bytes()) != 33:
                continue
            if str(r.ok.key_expr) != key:
                continue
            TS.deserialize_cdr(r.ok.payload.to_bytes(), "nav_msgs/msg/OccupancyGrid")
            good += 1
        self.stats["map_history_replies"] = good

    def read_graph(self):
        replies = self.session.liveliness().get(f"@ros2_lv/{self.args.domain}/**", timeout=2.0)
        keys = sorted({str(r.ok.key_expr) for r in replies if r.ok is not None})
        self.stats["graph"] = keys

    def poses_at(self, ts):
        """The poses at sim times ts (numpy), interpolated in the step history."""
        if not self.poses:
            return np.full(len(ts), self.x), np.full(len(ts), self.y), np.full(len(ts), self.yaw)
        h = np.array(self.poses)
        yaw = np.unwrap(h[:, 3])
        return np.interp(ts, h[:, 0], h[:, 1]), np.interp(ts, h[:, 0], h[:, 2]), np.interp(ts, h[:, 0], yaw)

    def step(self, dt):
        with self.lock:
            cv, cw = self.cmd
        cv = max(-MAX_V, min(MAX_V, cv))
        cw = max(-MAX_W, min(MAX_W, cw))
        self.v += max(-MAX_A * dt, min(MAX_A * dt, cv - self.v))
        self.w += max(-MAX_ALPHA * dt, min(MAX_ALPHA * dt, cw - self.w))
        yaw = self.yaw + self.w * dt
        nx, ny = self.x + self.v * dt * math.cos(yaw), self.y + self.v * dt * math.sin(yaw)
        if self.v != 0.0 and self.world.clearance(nx, ny) < RADIUS:
            self.stats["blocked_steps"] += 1
            self.v = 0.0
            nx, ny = self.x, self.y
        moved = math.hypot(nx - self.x, ny - self.y)
        self.stats["distance_m"] += moved
        # The odometry integrates the wheels: exact, or with --slam 3 % long and a yaw bias.
        scale, bias = (1.03, 0.004) if self.slam else (1.0, 0.0)
        oyaw = self.odom[2] + self.w * dt + bias * dt
        step = scale * (moved if self.v >= 0.0 else -moved)
        self.odom = [self.odom[0] + step * math.cos(oyaw), self.odom[1] + step * math.sin(oyaw), wrap(oyaw)]
        if self.slam:  # how far the odometry alone would put the robot from the truth (start frame)
            drift = math.hypot(self.odom[0] - (self.x - self.start[0]), self.odom[1] - (self.y - self.start[1]))
            self.stats["odom_drift_m"] = max(self.stats["odom_drift_m"], drift)
        self.x, self.y, self.yaw = nx, ny, wrap(yaw)
        self.t += dt
        self.poses.append((self.t, self.x, self.y, self.yaw))
        c = self.world.clearance(self.x, self.y)
        self.stats["min_clearance_m"] = min(self.stats["min_clearance_m"], c)

    def odom_msg(self):
        sx, sy, syaw = self.start
        ox, oy, oyaw = self.odom
        cov = np.zeros(36)
        return T["nav_msgs/msg/Odometry"](
            header=header(self.t, "odom"), child_frame_id="base_footprint",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=ox, y=oy, z=0.0),
                                                 orientation=quat(oyaw)), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=self.v, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=self.w)),
                covariance=cov))

    def tf_msg(self):
        """map → odom: the true pose in the map (start) frame composed with the odometry's inverse."""
        mx, my, myaw = self.x - self.start[0], self.y - self.start[1], self.yaw
        ox, oy, oyaw = self.odom
        yaw = wrap(myaw - oyaw)
        tx = mx - (math.cos(yaw) * ox - math.sin(yaw) * oy)
        ty = my - (math.sin(yaw) * ox + math.cos(yaw) * oy)
        V3 = T["geometry_msgs/msg/Vector3"]
        tr = T["geometry_msgs/msg/TransformStamped"](
            header=header(self.t, "map"), child_frame_id="odom",
            transform=T["geometry_msgs/msg/Transform"](translation=V3(x=tx, y=ty, z=0.0), rotation=quat(yaw)))
        return T["tf2_msgs/msg/TFMessage"](transforms=[tr])

    def map_msg(self):
        w = self.world
        origin = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=w.origin[0] - self.start[0], y=w.origin[1] - self.start[1], z=0.0),
            orientation=quat(0.0))
        return T["nav_msgs/msg/OccupancyGrid"](
            header=header(self.t, "map"),
            info=T["nav_msgs/msg/MapMetaData"](map_load_time=stamp(0.0), resolution=w.res, width=w.w, height=w.h, origin=origin),
            data=self.slam_grid.reshape(-1).copy())

    def scan_msg(self, t0, rng):
        dt = SCAN_PERIOD / BEAMS
        inc = 2 * math.pi / BEAMS
        i = np.arange(BEAMS)
        x, y, yaw = self.poses_at(t0 + i * dt)
        xs = x + SCAN_OFFSET_X * np.cos(yaw)
        ys = y + SCAN_OFFSET_X * np.sin(yaw)
        angles = yaw + i * inc
        r = self.world.ranges(xs, ys, angles)
        if self.slam:
            self.world.mark(self.slam_grid)
        r = np.where(np.isfinite(r), r + self.noise.normal(0.0, 0.01, BEAMS), np.inf)
        r = np.where(r < RANGE_MIN, 0.0, r)
        r[[rng.randrange(BEAMS) for _ in range(3)]] = 0.0  # the LDS-01's failed returns
        return T["sensor_msgs/msg/LaserScan"](
            header=header(t0, "base_scan"), angle_min=0.0, angle_max=float(inc * (BEAMS - 1)),
            angle_increment=float(inc), time_increment=float(dt), scan_time=SCAN_PERIOD,
            range_min=RANGE_MIN, range_max=RANGE_MAX, ranges=r.astype(np.float32),
            intensities=np.zeros(0, dtype=np.float32))

    def coverage(self):
        with self.lock:
            m = self.last_map
        if m is None:
            return 0.0
        reach = self.world.reachable_free(self.start[0], self.start[1])
        js, is_ = np.nonzero(reach)
        wx = self.world.origin[0] + (is_ + 0.5) * self.world.res
        wy = self.world.origin[1] + (js + 0.5) * self.world.res
        sx, sy, syaw = self.start
        dx, dy = wx - sx, wy - sy
        ox = math.cos(-syaw) * dx - math.sin(-syaw) * dy
        oy = math.sin(-syaw) * dx + math.cos(-syaw) * dy
        info = m.info
        yaw0 = 2 * math.atan2(info.origin.orientation.z, info.origin.orientation.w)
        gx = math.cos(-yaw0) * (ox - info.origin.position.x) - math.sin(-yaw0) * (oy - info.origin.position.y)
        gy = math.sin(-yaw0) * (ox - info.origin.position.x) + math.cos(-yaw0) * (oy - info.origin.position.y)
        ci = np.floor(gx / info.resolution).astype(int)
        cj = np.floor(gy / info.resolution).astype(int)
        inside = (ci >= 0) & (cj >= 0) & (ci < info.width) & (cj < info.height)
        data = np.asarray(m.data).reshape(info.height, info.width)
        known = np.zeros(len(ci), dtype=bool)
        known[inside] = data[cj[inside], ci[inside]] >= 0
        return float(known.mean()) if len(known) else 0.0

    def operate(self):
        """The operator's stop and resume on /vantage/control (see --pause-at-s)."""
        a = self.args
        String = T["std_msgs/msg/String"]
        if a.pause_at_s <= 0:
            return
        if self.pause is None and self.t >= a.pause_at_s:
            self.publish("/vantage/control", String(data="dance"))
            self.publish("/vantage/control", String(data="stop"))
            with self.lock:
                self.stats["last_status"] = ""
            self.pause = ("stopping", self.t, time.monotonic())
        elif self.pause is not None and self.pause[0] == "stopping":
            # Held from when Vantage says so (its status), 3 s simulated and 0.5 s wall after the
            # stop: time to brake, however the simulation catches up in bursts.
            with self.lock:
                said = self.stats["last_status"].startswith("stopped")
            if said and self.t >= self.pause[1] + 3.0 and time.monotonic() - self.pause[2] >= 0.5:
                self.pause = ("held", self.t, (self.x, self.y, self.yaw))
        elif self.pause is not None and self.pause[0] == "held" and self.t >= self.pause[1] + a.pause_for_s - 3.0:
            x, y, yaw = self.pause[2]
            self.stats["pause_moved_m"] = math.hypot(self.x - x, self.y - y)
            self.stats["pause_turned_rad"] = abs(wrap(self.yaw - yaw))
            self.publish("/vantage/control", String(data="resume"))
            self.pause = ("resumed", self.pause[1], None)

    def run(self):
        args = self.args
        stop = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        rng = random.Random(7)
        wall0 = time.monotonic()
        next_odom, next_scan, next_map = 0.0, SCAN_PERIOD, 1.0
        graph_read = map_declared = history_asked = False
        while not stop.is_set():
            wall = time.monotonic() - wall0
            if wall > args.max_wall_s:
                break
            if self.complete_at is not None and time.monotonic() - self.complete_at > 3.0:
                break
            if not graph_read and wall > 4.0:
                self.read_graph()
                graph_read = True
            if not map_declared and wall > 6.0:
                self.declare_late_map_subscriber()
                map_declared = True
            if not history_asked and wall > 10.0:
                self.query_map_history()
                history_asked = True
            target = wall * args.rtf
            while self.t + STEP <= target:
                self.step(STEP)
                self.operate()
                if self.t >= next_odom:
                    next_odom += ODOM_PERIOD
                    self.publish("/odom", self.odom_msg())
                    self.stats["odoms"] += 1
                    if self.slam:
                        self.publish("/tf", self.tf_msg())
                if self.slam and self.t >= next_map:
                    next_map += 2.0
                    self.publish("/map", self.map_msg())
                if self.t >= next_scan:
                    self.publish("/scan", self.scan_msg(next_scan - SCAN_PERIOD, rng))
                    next_scan += SCAN_PERIOD
                    self.stats["scans"] += 1
            time.sleep(0.002)
        self.stats["sim_time_s"] = self.t
        self.stats["end_offset_m"] = math.hypot(self.x - self.start[0], self.y - self.start[1])
        self.stats["explored_fraction"] = self.coverage()
        with open(args.stats, "w") as f:
            json.dump(self.stats, f, indent=1)
        self.session.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--map", required=True)
    p.add_argument("--start", type=float, nargs=3, required=True)
    p.add_argument("--listen", default="tcp/127.0.0.1:7447")
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--rtf", type=float, default=1.0)
    p.add_argument("--max-wall-s", type=float, default=600.0)
    p.add_argument("--stats", required=True)
    p.add_argument("--slam", action="store_true", help="also publish /map and /tf, with drifting odometry")
    p.add_argument("--pause-at-s", type=float, default=0.0, help="send stop on /vantage/control at this sim second (0: never)")
    p.add_argument("--pause-for-s", type=float, default=30.0, help="sim seconds until resume")
    Robot(p.parse_args()).run()


if __name__ == "__main__":
    main()

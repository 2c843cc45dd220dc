#!/usr/bin/env python3
"""An independent reader of Vantage's recordings: the `mcap` and `mcap-ros2-support` packages from
PyPI (nothing of Vantage's) decode every message of an MCAP file with the ros2msg schemas it
carries, and print one JSON object of what was found, for tests/record.rs and tests/runtime.rs.

usage: read_mcap.py FILE.mcap [--linear]   (--linear: read front to back without the summary, as
a reader of a file cut short must)
"""
import json
import sys

from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory


def main():
    path = sys.argv[1]
    linear = "--linear" in sys.argv[2:]
    out = {"topics": {}, "schemas": {}, "encodings": {}, "errors": 0, "profile": None}
    first_map = last_map = last_odom = last_cands = last_nbv = last_path = None
    statuses, runs, metrics, fractions, tf_children = [], [], [], [], set()
    scans = {"count": 0, "beams": None, "range_max": None}
    cmd_vel = 0
    with open(path, "rb") as f:
        reader = (NonSeekingReader(f, decoder_factories=[DecoderFactory()])
                  if linear else make_reader(f, decoder_factories=[DecoderFactory()]))
        if not linear:  # a non-seeking reader answers one query: the messages
            out["profile"] = reader.get_header().profile
        try:
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=not linear):
                t = channel.topic
                out["topics"][t] = out["topics"].get(t, 0) + 1
                out["schemas"][t] = schema.name if schema else None
                out["encodings"][t] = [channel.message_encoding, schema.encoding if schema else None]
                stamp = message.log_time / 1e9
                if t == "/map":
                    m = {"width": decoded.info.width, "height": decoded.info.height,
                         "resolution": decoded.info.resolution,
                         "origin": [decoded.info.origin.position.x, decoded.info.origin.position.y],
                         "known": sum(1 for v in decoded.data if v >= 0),
                         "cells": len(decoded.data), "frame": decoded.header.frame_id,
                         "time_s": stamp,
                         "stamp_s": decoded.header.stamp.sec + decoded.header.stamp.nanosec / 1e9}
                    first_map = first_map or m
                    last_map = m
                elif t == "/odom":
                    p = decoded.pose.pose
                    last_odom = {"x": p.position.x, "y": p.position.y,
                                 "qz": p.orientation.z, "qw": p.orientation.w,
                                 "frame": decoded.header.frame_id, "child": decoded.child_frame_id,
                                 "time_s": stamp}
                elif t == "/vantage/candidates":
                    last_cands = {"poses": len(decoded.poses), "frame": decoded.header.frame_id}
                elif t == "/vantage/next_best_view":
                    last_nbv = {"x": decoded.pose.position.x, "y": decoded.pose.position.y}
                elif t == "/vantage/global_path":
                    last_path = {"poses": len(decoded.poses)}
                elif t == "/scan":
                    scans["count"] += 1
                    scans["beams"] = len(decoded.ranges)
                    scans["range_max"] = decoded.range_max
                elif t == "/tf":
                    for tr in decoded.transforms:
                        tf_children.add(tr.header.frame_id + "->" + tr.child_frame_id)
                elif t == "/cmd_vel":
                    cmd_vel += 1
                elif t == "/vantage/status":
                    statuses.append(json.loads(decoded.data))
                elif t == "/vantage/run":
                    runs.append(json.loads(decoded.data))
                elif t == "/vantage/metrics":
                    metrics.append(json.loads(decoded.data))
                elif t == "/vantage/explored_fraction":
                    fractions.append([stamp, decoded.data])
        except Exception as e:  # a file cut short ends here; report how far it got
            out["errors"] += 1
            out["error"] = repr(e)
    out.update({"first_map": first_map, "last_map": last_map, "last_odom": last_odom,
                "last_candidates": last_cands, "last_next_best_view": last_nbv,
                "last_global_path": last_path, "scans": scans, "tf": sorted(tf_children),
                "cmd_vel": cmd_vel, "statuses": len(statuses),
                "last_status": statuses[-1] if statuses else None,
                "run": runs[0] if runs else None, "metrics": metrics[-1] if metrics else None,
                "last_fraction": fractions[-1] if fractions else None})
    print(json.dumps(out))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Reads an MCAP file written by `socialteach export --format mcap` with two independent
readers, rosbags and mcap + mcap-ros2-support, and checks every message against the session
it came from (pixels, depth in millimetres, stamps, intrinsics). Prints a JSON summary; exits
1 on the first difference.

    check_mcap.py FILE.mcap SESSION_DIR
"""
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image as PILImage

COLOR = "/camera/camera/color/image_raw"
DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"
INFO = "/camera/camera/color/camera_info"


def fail(msg):
    print(msg, file=sys.stderr)
    sys.exit(1)


def session(root):
    m = json.loads((root / "manifest.json").read_text())
    frames = []
    for f in m["frames"]:
        rgb = np.asarray(PILImage.open(root / f["rgb"]).convert("RGB"))
        depth = np.asarray(PILImage.open(root / f["depth"])).astype(np.uint16)
        frames.append((f["timestamp_s"], rgb, depth))
    return m["intrinsics"], frames


def ns(t):
    return round(t * 1e9)


def check(reader, msgs, intr, frames):
    """msgs: list of (topic, type, log_time_ns, decoded message)."""
    by_topic = {}
    for topic, typ, t, msg in msgs:
        by_topic.setdefault(topic, []).append((typ, t, msg))
    for topic, typ in [(COLOR, "sensor_msgs/msg/Image"), (DEPTH, "sensor_msgs/msg/Image"),
                       (INFO, "sensor_msgs/msg/CameraInfo")]:
        got = by_topic.get(topic, [])
        if len(got) != len(frames):
            fail(f"{reader}: {len(got)} messages on {topic}, {len(frames)} frames")
        for (gt, lt, msg), (ts, rgb, depth) in zip(got, frames):
            if gt != typ:
                fail(f"{reader}: {topic} is {gt}")
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if stamp != ns(ts) or lt != ns(ts):
                fail(f"{reader}: {topic} stamp {stamp} / log time {lt}, frame time {ts}")
            if topic == COLOR:
                if msg.encoding != "rgb8" or (msg.height, msg.width) != rgb.shape[:2]:
                    fail(f"{reader}: colour {msg.encoding} {msg.height}x{msg.width}")
                px = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
                if not np.array_equal(px[:, : 3 * msg.width].reshape(rgb.shape), rgb):
                    fail(f"{reader}: colour pixels differ at {ts}")
            elif topic == DEPTH:
                if msg.encoding != "16UC1" or msg.is_bigendian != 0:
                    fail(f"{reader}: depth {msg.encoding}")
                d = np.frombuffer(bytes(msg.data), "<u2").reshape(msg.height, msg.step // 2)
                if not np.array_equal(d[:, : msg.width], depth):
                    fail(f"{reader}: depth differs at {ts}")
            else:
                k = list(msg.k)
                want = [intr["fx"], 0, intr["cx"], 0, intr["fy"], intr["cy"], 0, 0, 1]
                if not np.allclose(k, want, rtol=0, atol=0) or (msg.width, msg.height) != (
                        intr["width"], intr["height"]):
                    fail(f"{reader}: camera info {k} {msg.width}x{msg.height}, want {want}")
    return {t: len(v) for t, v in by_topic.items()}


def with_rosbags(path):
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([path]) as r:
        for c, t, raw in r.messages():
            out.append((c.topic, c.msgtype, t, r.deserialize(raw, c.msgtype)))
    return out


def with_mcap(path):
    from mcap_ros2.reader import read_ros2_messages
    out = []
    for m in read_ros2_messages(str(path)):
        out.append((m.channel.topic, m.schema.name, m.log_time_ns, m.ros_msg))
    return out


def main():
    path, root = Path(sys.argv[1]), Path(sys.argv[2])
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        header = make_reader(f).get_header()
    if header.profile != "ros2":
        fail(f"profile {header.profile!r}")
    intr, frames = session(root)
    counts = {
        "rosbags": check("rosbags", with_rosbags(path), intr, frames),
        "mcap_ros2": check("mcap-ros2-support", with_mcap(path), intr, frames),
    }
    print(json.dumps({"profile": header.profile, "library": header.library, "frames": len(frames),
                      "counts": counts}))


if __name__ == "__main__":
    main()

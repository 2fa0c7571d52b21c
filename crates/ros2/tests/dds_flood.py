#!/usr/bin/env python3
"""A hostile participant on the DDS domain, as anyone on a robot's network can be (Eclipse
Cyclone DDS from PyPI, ROS 2's naming): it floods the topics `socialteach run --ros2` reads at a
steady RATE messages a second until it is stopped or SECONDS pass, cycling through

- images claiming 65535 x 65535 and u32::MAX x u32::MAX pixels with 300 bytes (colour, depth);
- garbage under the Image type's name: a type of another layout registered as
  `sensor_msgs::msg::dds_::Image_`, whose bytes (random, 0 to 200 of them) decode as a header
  with nonsense lengths or are cut short;
- wrong types on our topics: `std_msgs/String` on the colour topic, an Image on PREFIX/heard;
- garbage under the String type's name on PREFIX/heard and PREFIX/command: a string claiming
  4 GiB with no bytes, and bytes that are not UTF-8;
- camera info cut short (a type of another layout under CameraInfo's name).

Every kind goes from a participant of its own (one type per topic name in each). Writes the
counts it sent, by kind, to OUT.json when it ends (SIGTERM or SECONDS).

    dds_flood.py OUT.json [--rate 400] [--seconds 60] [--prefix /socialteach]
"""
import argparse
import json
import random
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# The camera's topics and ROS 2's message layouts, as the honest peer has them.
from dds_peer import COLOR, DEPTH, INFO, Header, Image, String, Time  # noqa: E402


@dataclass
class GarbageImage(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    junk: sequence[uint8]


@dataclass
class GarbageInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    junk: sequence[uint8]


@dataclass
class LongString(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    # A CDR string is its length (with the NUL) and its bytes: a length of 2^32 - 16 and no
    # bytes after it.
    claimed: uint32


@dataclass
class BytesString(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    # Read as a string: the sequence's length is the string's, its bytes are not UTF-8.
    junk: sequence[uint8]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--prefix", default="/socialteach")
    a = ap.parse_args()
    pre = "rt" + a.prefix.rstrip("/")
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    # Best effort on the camera's topics (their readers are; nothing waits for the loop to
    # acknowledge); reliable on PREFIX/heard and PREFIX/command, whose readers are reliable
    # and match only a reliable writer.
    best_effort = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), xcdr1)
    reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                   xcdr1)

    def writer(topic, ty):
        dp = DomainParticipant(0)
        qos = reliable if topic.startswith(pre) else best_effort
        return DataWriter(dp, Topic(dp, topic, ty), qos=qos)

    rng = random.Random(7)
    hdr = Header(stamp=Time(sec=0, nanosec=0), frame_id="camera_color_optical_frame")
    kinds = [
        ("colour claiming 65535x65535", writer(COLOR, Image),
         lambda: Image(header=hdr, height=65535, width=65535, encoding="bgr8", is_bigendian=0,
                       step=3 * 65535, data=bytes(300))),
        ("depth claiming u32::MAX^2", writer(DEPTH, Image),
         lambda: Image(header=hdr, height=4294967295, width=4294967295, encoding="16UC1",
                       is_bigendian=0, step=4294967295, data=bytes(300))),
        ("garbage as Image on colour", writer(COLOR, GarbageImage),
         lambda: GarbageImage(junk=bytes(rng.randrange(256) for _ in range(rng.randrange(201))))),
        ("garbage as CameraInfo", writer(INFO, GarbageInfo),
         lambda: GarbageInfo(junk=bytes(rng.randrange(256) for _ in range(rng.randrange(60))))),
        ("String on the colour topic", writer(COLOR, String),
         lambda: String(data="not an image")),
        ("Image on heard", writer(pre + "/heard", Image),
         lambda: Image(header=hdr, height=1, width=1, encoding="rgb8", is_bigendian=0, step=3,
                       data=bytes(3))),
        ("4 GiB string on heard", writer(pre + "/heard", LongString),
         lambda: LongString(claimed=0xFFFFFFF0)),
        ("non-UTF-8 on command", writer(pre + "/command", BytesString),
         lambda: BytesString(junk=b"train \xff\xfe\x00")),
    ]
    sent = {k: 0 for k, _, _ in kinds}
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    time.sleep(1.0)  # discovery
    t0 = time.time()
    n = 0
    while not stop["now"] and time.time() - t0 < a.seconds:
        name, w, make = kinds[n % len(kinds)]
        w.write(make())
        sent[name] += 1
        n += 1
        time.sleep(max(0.0, t0 + n / a.rate - time.time()))
    took = time.time() - t0
    Path(a.out).write_text(json.dumps({"sent": sent, "total": n, "seconds": took,
                                       "rate": n / took if took > 0 else 0.0}))


if __name__ == "__main__":
    main()

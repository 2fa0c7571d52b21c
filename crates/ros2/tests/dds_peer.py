#!/usr/bin/env python3
"""A ROS 2 peer on Eclipse Cyclone DDS (PyPI `cyclonedds`, the DDS of ROS 2's
rmw_cyclonedds_cpp), with ROS 2's naming (`rt/` topics, `pkg::msg::dds_::Type_` types) and the
message layouts written here from the distros' `.msg` files: an independent check of
`socialteach run --ros2`.

It plays a session as realsense2_camera would (colour bgr8, aligned depth alternately 16UC1
millimetres and 32FC1 metres, camera info, on the wrapper's 4.x topics), one frame at a time:
each frame waits for the loop's state message of that frame (lockstep, no frame dropped). It
says SPEECH (if given) on PREFIX/heard before frame SPEECH_AT, sends `status` on
PREFIX/command and reads the reply, reads every Detection2DArray on PREFIX/detections, and at
the end joins the state topic late, as a new subscriber (transient local: it must get the
last state). Writes what it got as JSON.

    dds_peer.py SESSION OUT.json [--prefix /socialteach] [--speech TEXT --speech-at N]
                [--audio WAV [--audio-topic /audio]]

With --audio it is also a microphone as audio_common's audio_capture_node is (format:=wave):
AudioInfo on AUDIO_TOPIC_info, then the WAV's samples as AudioData on AUDIO_TOPIC, 50 ms a
message in real time, beside the frames.
"""
import argparse
import json
import threading
import time
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image as PILImage
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32
    y_offset: uint32
    height: uint32
    width: uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: uint32
    width: uint32
    distortion_model: str
    d: sequence[float64]
    k: array[float64, 9]
    r: array[float64, 9]
    p: array[float64, 12]
    binning_x: uint32
    binning_y: uint32
    roi: RegionOfInterest


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class ObjectHypothesis(IdlStruct, typename="vision_msgs::msg::dds_::ObjectHypothesis_"):
    class_id: str
    score: float64


@dataclass
class ObjectHypothesisWithPose(IdlStruct,
                               typename="vision_msgs::msg::dds_::ObjectHypothesisWithPose_"):
    hypothesis: ObjectHypothesis
    pose: PoseWithCovariance


@dataclass
class Point2D(IdlStruct, typename="vision_msgs::msg::dds_::Point2D_"):
    x: float64
    y: float64


@dataclass
class Pose2D(IdlStruct, typename="vision_msgs::msg::dds_::Pose2D_"):
    position: Point2D
    theta: float64


@dataclass
class BoundingBox2D(IdlStruct, typename="vision_msgs::msg::dds_::BoundingBox2D_"):
    center: Pose2D
    size_x: float64
    size_y: float64


@dataclass
class Detection2D(IdlStruct, typename="vision_msgs::msg::dds_::Detection2D_"):
    header: Header
    results: sequence[ObjectHypothesisWithPose]
    bbox: BoundingBox2D
    id: str


@dataclass
class Detection2DArray(IdlStruct, typename="vision_msgs::msg::dds_::Detection2DArray_"):
    header: Header
    detections: sequence[Detection2D]


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header
    format: str
    data: sequence[uint8]


# Ours (crates/ros2/msg/socialteach_msgs).
@dataclass
class Person(IdlStruct, typename="socialteach_msgs::msg::dds_::Person_"):
    body_x: sequence[float32]
    body_y: sequence[float32]
    body_confidence: sequence[float32]
    face_x: sequence[float32]
    face_y: sequence[float32]
    face_confidence: sequence[float32]


@dataclass
class People(IdlStruct, typename="socialteach_msgs::msg::dds_::People_"):
    header: Header
    people: sequence[Person]
    teacher: int32
    teacher_found: str
    teacher_score: float64
    eye_contact_probability: float64
    eye_contact: bool
    eye_contact_s: float64
    hand: str
    hand_confidence: float64
    state: str


# audio_common_msgs, from ros-drivers/audio_common's ros2 branch (msg/AudioData.msg,
# msg/AudioInfo.msg), as audio_capture_node publishes them on `audio` and `audio_info`.
@dataclass
class AudioData(IdlStruct, typename="audio_common_msgs::msg::dds_::AudioData_"):
    data: sequence[uint8]


@dataclass
class AudioInfo(IdlStruct, typename="audio_common_msgs::msg::dds_::AudioInfo_"):
    channels: uint8
    sample_rate: uint32
    sample_format: str
    bitrate: uint32
    coding_format: str


COLOR = "rt/camera/camera/color/image_raw"
DEPTH = "rt/camera/camera/aligned_depth_to_color/image_raw"
INFO = "rt/camera/camera/color/camera_info"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("session")
    ap.add_argument("out")
    ap.add_argument("--prefix", default="/socialteach")
    ap.add_argument("--speech")
    ap.add_argument("--speech-at", type=int, default=0)
    ap.add_argument("--wait", type=float, default=60.0, help="seconds for each bounded wait")
    ap.add_argument("--audio", help="a 16-bit WAV played as a microphone on AUDIO_TOPIC in real "
                                    "time, 50 ms a message, from the first frame on")
    ap.add_argument("--audio-topic", default="/audio")
    ap.add_argument("--hostile", type=int, default=0,
                    help="a second participant on the domain sends this many bad images of each "
                         "kind after every honest frame, at its stamp")
    a = ap.parse_args()
    pre = "rt" + a.prefix.rstrip("/")
    dp = DomainParticipant(0)
    # rclcpp's default QoS; the camera's topics as realsense2_camera publishes them (reliable
    # writers, which best-effort SensorDataQoS readers match). CDR v1, as ROS 2 sends.
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    default = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
                  Policy.Durability.Volatile, xcdr1)
    latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                  Policy.Durability.TransientLocal, xcdr1)

    def writer(name, ty):
        return DataWriter(dp, Topic(dp, name, ty), qos=default)

    def reader(name, ty, qos=default):
        return DataReader(dp, Topic(dp, name, ty), qos=qos)

    color_w, depth_w, info_w = writer(COLOR, Image), writer(DEPTH, Image), writer(INFO, CameraInfo)
    heard_w, command_w = writer(pre + "/heard", String), writer(pre + "/command", String)
    state_r = reader(pre + "/state", String, latched)
    det_r = reader(pre + "/detections", Detection2DArray)
    reply_r = reader(pre + "/reply", String)
    people_r = reader(pre + "/people", People)
    # SensorDataQoS, as image_transport subscribers of a camera take it.
    view_r = DataReader(dp, Topic(dp, pre + "/view/compressed", CompressedImage),
                        qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5),
                                xcdr1))
    people = []
    views = []
    # The attacker: another participant on the same topics (what anyone on the domain can do).
    if a.hostile:
        evil = DomainParticipant(0)
        evil_color = DataWriter(evil, Topic(evil, COLOR, Image), qos=default)
        evil_depth = DataWriter(evil, Topic(evil, DEPTH, Image), qos=default)
    sent_bad = 0

    def attack(hdr):
        nonlocal sent_bad
        for _ in range(a.hostile):
            # 65535 x 65535 (13 GB as bgr8) and u32::MAX squared with 300 bytes; an unknown
            # encoding; a depth image cut short.
            evil_color.write(Image(header=hdr, height=65535, width=65535, encoding="bgr8",
                                   is_bigendian=0, step=3 * 65535, data=bytes(300)))
            evil_color.write(Image(header=hdr, height=4294967295, width=4294967295,
                                   encoding="rgb8", is_bigendian=0, step=4294967295,
                                   data=bytes(300)))
            evil_color.write(Image(header=hdr, height=2, width=2, encoding="yuv-evil",
                                   is_bigendian=0, step=4, data=bytes(8)))
            evil_depth.write(Image(header=hdr, height=480, width=640, encoding="16UC1",
                                   is_bigendian=0, step=1280, data=bytes(100)))
            sent_bad += 4

    def take_people_and_views():
        for m in people_r.take(N=100):
            people.append({"sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec,
                           "people": len(m.people),
                           "body_points": [len(p.body_x) for p in m.people],
                           "face_points": [len(p.face_x) for p in m.people],
                           "teacher": m.teacher, "state": m.state})
        for m in view_r.take(N=10):
            views.append({"sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec,
                          "format": m.format, "data": bytes(m.data)})

    def bounded(what, f, limit=a.wait):
        t = time.time()
        while time.time() - t < limit:
            v = f()
            if v:
                return v
            time.sleep(0.01)
        raise SystemExit(f"dds_peer: no {what} in {limit} s")

    detections = []

    def take_detections():
        for m in det_r.take(N=100):
            detections.append({
                "t": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                "sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec,
                "frame_id": m.header.frame_id,
                "detections": [{
                    "label": d.results[0].hypothesis.class_id,
                    "score": d.results[0].hypothesis.score,
                    "bbox": [d.bbox.center.position.x - d.bbox.size_x / 2,
                             d.bbox.center.position.y - d.bbox.size_y / 2,
                             d.bbox.center.position.x + d.bbox.size_x / 2,
                             d.bbox.center.position.y + d.bbox.size_y / 2],
                    "theta": d.bbox.center.theta,
                    "orientation_w": d.results[0].pose.pose.orientation.w,
                    "header_sec": d.header.stamp.sec,
                } for d in m.detections],
            })

    # Discovery: ask for the status until a reply comes (both directions matched).
    t0 = time.time()

    def reply():
        command_w.write(String(data="status"))
        time.sleep(0.3)
        return [m.data for m in reply_r.take(N=10)]

    replies = bounded("reply to status (discovery)", reply)
    discovered_s = time.time() - t0
    audio_sent = {"messages": 0, "end_of_voice": None}
    if a.audio:
        audio_w = writer("rt" + a.audio_topic, AudioData)
        info_w2 = writer("rt" + a.audio_topic + "_info", AudioInfo)
        w = wave.open(a.audio, "rb")
        assert w.getsampwidth() == 2, "16-bit WAV expected"
        rate, channels = w.getframerate(), w.getnchannels()
        pcm = w.readframes(w.getnframes())

        def play():
            # As audio_capture_node: the info first (and every 5 s), then the samples.
            info = AudioInfo(channels=channels, sample_rate=rate, sample_format="S16LE",
                             bitrate=rate * channels * 16, coding_format="wave")
            info_w2.write(info)
            step = rate // 20 * 2 * channels
            t_start, last_info = time.time(), time.time()
            for k, off in enumerate(range(0, len(pcm), step)):
                # Real time: message k leaves when its last sample has been "captured".
                due = t_start + (off + step) / (2 * channels * rate)
                time.sleep(max(0.0, due - time.time()))
                if time.time() - last_info >= 5:
                    info_w2.write(info)
                    last_info = time.time()
                audio_w.write(AudioData(data=pcm[off:off + step]))
                audio_sent["messages"] = k + 1

        # Give the loop's subscription time to match, as discovery did for the commands.
        time.sleep(0.5)
        player = threading.Thread(target=play, daemon=True)
        player.start()
    time.sleep(1.0)

    root = Path(a.session)
    m = json.loads((root / "manifest.json").read_text())
    k = m["intrinsics"]
    states = []
    frames = m["frames"]
    for i, f in enumerate(frames):
        if a.speech and i == a.speech_at:
            heard_w.write(String(data=a.speech))
            time.sleep(0.2)
        t = round(f["timestamp_s"] * 1e9)
        hdr = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9),
                     frame_id="camera_color_optical_frame")
        rgb = np.asarray(PILImage.open(root / f["rgb"]).convert("RGB"))
        h, w = rgb.shape[:2]
        info_w.write(CameraInfo(
            header=hdr, height=h, width=w, distortion_model="plumb_bob", d=[0.0] * 5,
            k=[k["fx"], 0.0, k["cx"], 0.0, k["fy"], k["cy"], 0.0, 0.0, 1.0],
            r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p=[k["fx"], 0.0, k["cx"], 0.0, 0.0, k["fy"], k["cy"], 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x=0, binning_y=0,
            roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)))
        mm = np.asarray(PILImage.open(root / f["depth"])).astype(np.uint16)
        if i % 2 == 0:
            raw, enc, step = mm.astype("<u2").tobytes(), "16UC1", 2 * w
        else:
            d = mm.astype(np.float32) / np.float32(1000.0)
            d[mm == 0] = np.nan
            raw, enc, step = d.astype("<f4").tobytes(), "32FC1", 4 * w
        depth_w.write(Image(header=hdr, height=h, width=w, encoding=enc, is_bigendian=0,
                            step=step, data=raw))
        color_w.write(Image(header=hdr, height=h, width=w, encoding="bgr8", is_bigendian=0,
                            step=3 * w, data=np.ascontiguousarray(rgb[:, :, ::-1]).tobytes()))
        if a.hostile:
            attack(hdr)

        def state():
            take_detections()
            take_people_and_views()
            got = [json.loads(s.data) for s in state_r.take(N=10)]
            states.extend(got)
            return any(abs(s["time"] - f["timestamp_s"]) < 1e-6 for s in got)

        bounded(f"state for frame {i}", state)
    time.sleep(1.0)
    take_detections()
    take_people_and_views()
    command_w.write(String(data="status"))
    final_reply = bounded("reply to the last status", lambda: [x.data for x in reply_r.take(N=10)],
                          limit=10)
    # A late subscriber to the state: transient local gives it the last state.
    late_r = reader(pre + "/state", String, latched)
    late = bounded("state for a late subscriber", lambda: [json.loads(x.data) for x in late_r.take(N=10)],
                   limit=10)
    view = None
    if views:
        v = views[-1]
        jpg = Path(a.out).with_suffix(".jpg")
        jpg.write_bytes(v["data"])
        view = {"sec": v["sec"], "nanosec": v["nanosec"], "format": v["format"],
                "file": str(jpg), "count": len(views)}
    if a.audio:
        player.join(timeout=a.wait)
    out = {"audio_messages": audio_sent["messages"], "sent_bad": sent_bad, "discovered_s": discovered_s, "people": people, "view": view, "first_reply": replies[0], "final_reply": final_reply[0],
           "states": states, "late_state": late, "detections": detections}
    Path(a.out).write_text(json.dumps(out))
    print(json.dumps({"frames": len(frames), "states": len(states),
                      "detections": len(detections), "discovered_s": round(discovered_s, 2)}))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Writes a session as a rosbag2 recording (folder with metadata.yaml, MCAP storage) with
rosbags, an independent writer, on realsense2_camera's topics: the test data of `socialteach
import --mcap`.

    write_bag.py SESSION_DIR OUT_DIR [--depth 16UC1|32FC1] [--color rgb8|bgr8|yuv422]
                 [--no-camera-info] [--distro ros2_humble|ros2_jazzy]
"""
import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image as PILImage
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

COLOR = "/camera/camera/color/image_raw"
DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"
INFO = "/camera/camera/color/camera_info"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("session")
    ap.add_argument("out")
    ap.add_argument("--depth", default="32FC1")
    ap.add_argument("--color", default="bgr8")
    ap.add_argument("--no-camera-info", action="store_true")
    ap.add_argument("--distro", default="ros2_jazzy")
    a = ap.parse_args()
    ts = get_typestore(Stores(a.distro))
    Image = ts.types["sensor_msgs/msg/Image"]
    CameraInfo = ts.types["sensor_msgs/msg/CameraInfo"]
    RegionOfInterest = ts.types["sensor_msgs/msg/RegionOfInterest"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    root = Path(a.session)
    m = json.loads((root / "manifest.json").read_text())
    k = m["intrinsics"]
    with Writer(Path(a.out), version=8, storage_plugin=StoragePlugin.MCAP) as w:
        cc = w.add_connection(COLOR, Image.__msgtype__, typestore=ts)
        dc = w.add_connection(DEPTH, Image.__msgtype__, typestore=ts)
        ic = None if a.no_camera_info else w.add_connection(INFO, CameraInfo.__msgtype__,
                                                              typestore=ts)
        for f in m["frames"]:
            t = round(f["timestamp_s"] * 1e9)
            hdr = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9),
                         frame_id="camera_color_optical_frame")
            rgb = np.asarray(PILImage.open(root / f["rgb"]).convert("RGB"))
            h, wd = rgb.shape[:2]
            if a.color == "bgr8":
                data, step = np.ascontiguousarray(rgb[:, :, ::-1]), 3 * wd
            elif a.color == "rgb8":
                data, step = rgb, 3 * wd
            else:  # an encoding the importer does not take
                data, step = np.zeros((h, 2 * wd), np.uint8), 2 * wd
            img = Image(header=hdr, height=h, width=wd, encoding=a.color, is_bigendian=0,
                        step=step, data=np.frombuffer(data.tobytes(), np.uint8))
            w.write(cc, t, ts.serialize_cdr(img, Image.__msgtype__))
            mm = np.asarray(PILImage.open(root / f["depth"])).astype(np.uint16)
            if a.depth == "32FC1":
                d = (mm.astype(np.float32) / np.float32(1000.0))
                d[mm == 0] = np.nan  # the camera's "no depth" in metres
                raw, step = d.astype("<f4").tobytes(), 4 * wd
            else:
                raw, step = mm.astype("<u2").tobytes(), 2 * wd
            dimg = Image(header=hdr, height=h, width=wd, encoding=a.depth, is_bigendian=0,
                         step=step, data=np.frombuffer(raw, np.uint8))
            w.write(dc, t, ts.serialize_cdr(dimg, Image.__msgtype__))
            if ic is not None:
                info = CameraInfo(
                    header=hdr, height=h, width=wd, distortion_model="plumb_bob",
                    d=np.zeros(5), k=np.array([k["fx"], 0, k["cx"], 0, k["fy"], k["cy"], 0, 0, 1.0]),
                    r=np.eye(3).flatten(),
                    p=np.array([k["fx"], 0, k["cx"], 0, 0, k["fy"], k["cy"], 0, 0, 0, 1.0, 0]),
                    binning_x=0, binning_y=0,
                    roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0,
                                         do_rectify=False))
                w.write(ic, t, ts.serialize_cdr(info, CameraInfo.__msgtype__))
    print(json.dumps({"frames": len(m["frames"]), "out": a.out}))


if __name__ == "__main__":
    main()

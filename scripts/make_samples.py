#!/usr/bin/env python3
"""Writes the shipped samples: OpenPose JSON frames, yarpOpenPose bottles, a tiny session.

The files follow the upstream formats (OpenPose doc/02_output.md, yarpOpenPose target:o) and are
written here independently of the Rust writers, so the Rust readers are checked against a
second implementation. Needs numpy and Pillow. Run from the repository root:
    python3 scripts/make_samples.py
"""
import json
import math
import os

import numpy as np
from PIL import Image

BODY_25 = ["Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
           "MidHip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye",
           "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"]

rng = np.random.default_rng(7)


def person(cx, top, scale, face=True, hands=True, raise_left=False, visible_legs=True):
    """A frontal person; image x grows right, the person's right is on the image left."""
    s = scale
    body = {
        "Nose": (cx, top + 40 * s), "Neck": (cx, top + 95 * s),
        "RShoulder": (cx - 48 * s, top + 98 * s), "RElbow": (cx - 60 * s, top + 170 * s),
        "RWrist": (cx - 55 * s, top + 235 * s),
        "LShoulder": (cx + 48 * s, top + 98 * s),
        "LElbow": (cx + 62 * s, top + 165 * s),
        "LWrist": (cx + 40 * s, top + 150 * s) if raise_left else (cx + 56 * s, top + 235 * s),
        "MidHip": (cx, top + 245 * s), "RHip": (cx - 28 * s, top + 245 * s),
        "LHip": (cx + 28 * s, top + 245 * s),
        "RKnee": (cx - 30 * s, top + 345 * s), "LKnee": (cx + 30 * s, top + 345 * s),
        "RAnkle": (cx - 31 * s, top + 440 * s), "LAnkle": (cx + 31 * s, top + 440 * s),
        "REye": (cx - 12 * s, top + 30 * s), "LEye": (cx + 12 * s, top + 30 * s),
        "REar": (cx - 30 * s, top + 38 * s), "LEar": (cx + 30 * s, top + 38 * s),
        "LBigToe": (cx + 40 * s, top + 462 * s), "LSmallToe": (cx + 48 * s, top + 458 * s),
        "LHeel": (cx + 28 * s, top + 448 * s), "RBigToe": (cx - 40 * s, top + 462 * s),
        "RSmallToe": (cx - 48 * s, top + 458 * s), "RHeel": (cx - 28 * s, top + 448 * s),
    }
    pose = []
    for name in BODY_25:
        x, y = body[name]
        legs = name in ("RKnee", "LKnee", "RAnkle", "LAnkle") or "Toe" in name or "Heel" in name
        if (legs and not visible_legs) or y >= 480 or x < 0 or x >= 640:
            pose += [0, 0, 0]
        else:
            pose += [round(x + rng.normal(0, 0.6), 3), round(y + rng.normal(0, 0.6), 3),
                     round(float(rng.uniform(0.55, 0.93)), 6)]
    out = {"person_id": [-1], "pose_keypoints_2d": pose, "face_keypoints_2d": [],
           "hand_left_keypoints_2d": [], "hand_right_keypoints_2d": [],
           "pose_keypoints_3d": [], "face_keypoints_3d": [], "hand_left_keypoints_3d": [],
           "hand_right_keypoints_3d": []}
    if face:
        fx, fy, r = cx, top + 40 * s, 26 * s
        pts = []
        for i in range(17):  # jaw
            a = math.pi * (i / 16)
            pts.append((fx - r * math.cos(a), fy + 0.2 * r + r * 0.9 * math.sin(a)))
        for i in range(10):  # brows
            pts.append((fx - 0.8 * r + i * 0.178 * r, fy - 0.55 * r))
        for i in range(9):  # nose bridge + base
            pts.append((fx + (i - 4) * 0.08 * r if i > 3 else fx, fy - 0.3 * r + min(i, 4) * 0.12 * r))
        for ex in (-0.45, 0.45):  # eye contours, 6 each
            for i in range(6):
                a = 2 * math.pi * i / 6
                pts.append((fx + ex * r + 0.18 * r * math.cos(a), fy - 0.35 * r + 0.08 * r * math.sin(a)))
        for i in range(20):  # mouth
            a = 2 * math.pi * i / 20
            pts.append((fx + 0.35 * r * math.cos(a), fy + 0.45 * r + 0.12 * r * math.sin(a)))
        pts.append((fx - 0.45 * r, fy - 0.35 * r))  # right pupil
        pts.append((fx + 0.45 * r, fy - 0.35 * r))  # left pupil
        assert len(pts) == 70
        face_kp = []
        for x, y in pts:
            face_kp += [round(x, 4), round(y, 4), round(float(rng.uniform(0.4, 0.9)), 6)]
        out["face_keypoints_2d"] = face_kp
    if hands:
        for key, wrist in (("hand_left_keypoints_2d", "LWrist"), ("hand_right_keypoints_2d", "RWrist")):
            wx, wy = body[wrist]
            kp = [round(wx, 3), round(wy, 3), 0.61]
            for finger in range(5):
                for joint in range(4):
                    kp += [round(wx + (finger - 2) * 4 * s, 3), round(wy + (joint + 1) * 6 * s, 3),
                           round(float(rng.uniform(0.1, 0.7)), 6)]
            out[key] = kp
    return out


def write_json(path, people):
    with open(path, "w") as f:
        json.dump({"version": 1.3, "people": people}, f, separators=(",", ":"))


def bottle_number(v):
    return repr(float(v))


def to_bottle(people):
    persons = []
    for p in people:
        parts = []
        pose = p["pose_keypoints_2d"]
        for i, name in enumerate(BODY_25):
            parts.append("(%s %s %s %s)" % (name, *(bottle_number(v) for v in pose[3 * i:3 * i + 3])))
        face = p["face_keypoints_2d"]
        if face:
            triplets = " ".join("(%s %s %s)" % tuple(bottle_number(v) for v in face[3 * i:3 * i + 3])
                                for i in range(70))
            parts.append("(Face %s)" % triplets)
        persons.append("(%s)" % " ".join(parts))
    return "(%s)" % " ".join(persons)


def main():
    os.makedirs("samples/openpose", exist_ok=True)
    frames = [
        [person(320, 30, 1.0, raise_left=True)],
        [person(330, 60, 0.8, raise_left=True),
         person(130, 90, 0.6, face=False, hands=False),
         person(560, 40, 1.1, face=True, hands=False, visible_legs=False)],
        [],
    ]
    for i, people in enumerate(frames):
        write_json("samples/openpose/teacher_%012d_keypoints.json" % i, people)
    os.makedirs("samples/yarp", exist_ok=True)
    with open("samples/yarp/target.txt", "w") as f:
        for people in frames[:2]:
            f.write(to_bottle(people) + "\n")

    # A three-frame session: wall at 3 m, teacher at 1.6 m, held box at 1.3 m.
    root = "samples/session-mini"
    for sub in ("rgb", "depth", "skeletons"):
        os.makedirs(os.path.join(root, sub), exist_ok=True)
    fx = fy = 617.0
    cx, cy = 320.0, 240.0
    entries, images, annotations = [], [], []
    for i in range(3):
        rgb = np.zeros((480, 640, 3), np.uint8)
        rgb[:] = (180, 176, 170)
        depth = np.full((480, 640), 3000, np.uint16)
        depth[:20, :] = 0  # invalid band, as a RealSense shows at the top edge
        px = 320 + 6 * i
        rgb[40:480, px - 70:px + 70] = (40, 60, 120)
        depth[40:480, px - 70:px + 70] = 1600
        bx0, by0, bx1, by1 = px + 20, 150 + 2 * i, px + 80, 230 + 2 * i
        rgb[by0:by1, bx0:bx1] = (200, 30, 30)
        depth[by0:by1, bx0:bx1] = 1300
        Image.fromarray(rgb).save(os.path.join(root, "rgb/%06d.png" % i))
        Image.fromarray(depth).save(os.path.join(root, "depth/%06d.png" % i))
        write_json(os.path.join(root, "skeletons/%06d_keypoints.json" % i),
                   [person(px, 30, 1.0, hands=False, raise_left=True)])
        entries.append({"id": i, "timestamp_s": round(i / 7.0, 6), "rgb": "rgb/%06d.png" % i,
                        "depth": "depth/%06d.png" % i,
                        "skeletons": "skeletons/%06d_keypoints.json" % i})
        images.append({"id": i, "file_name": "rgb/%06d.png" % i, "width": 640, "height": 480})
        annotations.append({"id": i + 1, "image_id": i, "category_id": 1,
                            "bbox": [bx0, by0, bx1 - bx0, by1 - by0],
                            "area": (bx1 - bx0) * (by1 - by0), "iscrowd": 0})
    with open(os.path.join(root, "ground_truth.json"), "w") as f:
        json.dump({"images": images, "annotations": annotations,
                   "categories": [{"id": 1, "name": "sugar_box"}]}, f, indent=1)
    manifest = {"format": "socialteach-session", "version": 1,
                "name": "three frames of a teacher holding a box", "source": "make_samples.py",
                "intrinsics": {"width": 640, "height": 480, "fx": fx, "fy": fy, "cx": cx, "cy": cy},
                "depth_encoding": "png16_mm", "frames": entries, "ground_truth": "ground_truth.json"}
    with open(os.path.join(root, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=2)


if __name__ == "__main__":
    main()

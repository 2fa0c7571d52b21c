#!/usr/bin/env python3
"""numpy reference of socialteach_social::gaze_ray, and the fixture its test compares with.

Reads OpenPose keypoint files (`socialteach perceive --images ... --out DIR`), computes each
face's gaze-ray angle and head angle with numpy (least-squares affine fit, nearest rotation by
an eigen-decomposition square root: a different route from the Rust code's closed form), and
writes crates/social/tests/data/gaze_ray_oracle.json with the faces and the angles.

    socialteach perceive --images crates/perception/tests/data --out /tmp/kp
    oracles/gaze/gaze_ray.py /tmp/kp
"""
import glob
import json
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
RIGID = list(range(27, 36)) + [36, 39, 42, 45, 48, 54]
RADIUS, DEPTH, MIN_C = 1.2, 0.5, 0.1


def canonical():
    src = (ROOT / "crates/social/src/canonical_face.rs").read_text()
    rows = re.findall(r"\[(-?[\d.e-]+), (-?[\d.e-]+), (-?[\d.e-]+)\], // \d+", src)
    assert len(rows) == 68
    return np.array(rows, dtype=float) * np.array([1.0, -1.0, -1.0])


P68 = canonical()


def ok(k):
    return not (k[0] == 0 and k[1] == 0) and k[2] > MIN_C


def ray(face):
    # As the Rust side reads them: f32 keypoints, then f64 arithmetic.
    k = np.array(face, dtype=np.float32).astype(float).reshape(-1, 3)
    idx = [i for i in RIGID if ok(k[i])]
    if len(idx) < 8:
        return None
    p, q = k[idx, :2], P68[idx]
    pc, qc = p - p.mean(0), q - q.mean(0)
    m = (pc.T @ qc) @ np.linalg.inv(qc.T @ qc)
    w, u = np.linalg.eigh(m @ m.T)
    s = u @ np.diag(np.sqrt(w)) @ u.T
    r2 = np.linalg.inv(s) @ m
    scale = np.trace(s) / 2
    ws = []
    for a, b, pupil in [(36, 39, 68), (42, 45, 69)]:
        if not (ok(k[a]) and ok(k[b]) and ok(k[pupil])):
            continue
        centre = (k[a, :2] + k[b, :2]) / 2 + scale * r2 @ np.array([0, 0, DEPTH])
        ws.append((k[pupil, :2] - centre) / (scale * RADIUS))
    if not ws:
        return None
    g = np.mean(ws, 0)
    angle = np.degrees(np.arcsin(min(np.linalg.norm(g), 1.0)))
    r3 = np.cross(r2[0], r2[1])
    head = np.degrees(np.arccos(min(abs(r3[2]), 1.0)))
    return angle, head


def main():
    faces, angles, heads = [], [], []
    for f in sorted(glob.glob(sys.argv[1] + "/*_keypoints.json")):
        for person in json.load(open(f))["people"]:
            face = person.get("face_keypoints_2d") or []
            if len(face) != 210:
                continue
            r = ray(face)
            if r is None:
                continue
            faces.append(face)
            angles.append(r[0])
            heads.append(r[1])
    out = ROOT / "crates/social/tests/data/gaze_ray_oracle.json"
    out.write_text(json.dumps({"faces": faces, "angle_deg": angles, "head_deg": heads}) + "\n")
    print(f"{len(faces)} faces -> {out}")


if __name__ == "__main__":
    main()

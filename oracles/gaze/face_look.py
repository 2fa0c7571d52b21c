#!/usr/bin/env python3
"""numpy reference of socialteach_social::face_look, and the fixture its test compares with.

Makes 40 faces as FaceMesh V2 would give them: MediaPipe's canonical face (its rigid points,
crates/social/src/canonical_face.rs) turned by a random rotation (yaw and pitch up to 60
degrees, roll up to 30), scaled to 3-12 pixels a centimetre, shifted, with 0.3 px of noise on
every coordinate, and random eye blend-shape scores. For each, the head's rotation by Horn's
quaternion method (the largest eigenvector of a 4 x 4 matrix: a different route from the Rust
code's SVD), then the gaze: the eyes' yaw ((in_r - out_r + out_l - in_l) / 2 times the yaw
gain) and pitch ((down - up) averaged, times the pitch gain, less the rest pitch offset) turned by the head, its angle to
the optical axis, yaw and pitch. Writes crates/social/tests/data/face_look_oracle.json (each face's rigid points by mesh
index, its eye scores, the rotation and the gaze).

    oracles/gaze/face_look.py
"""
import json
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
RIGID = list(range(27, 36)) + [36, 39, 42, 45, 48, 54]
PARAMS = {"eye_yaw_deg": 35.0, "eye_pitch_deg": 30.0, "pitch_offset_deg": -11.0}


def canonical():
    src = (ROOT / "crates/social/src/canonical_face.rs").read_text()
    rows = re.findall(r"\[(-?[\d.e-]+), (-?[\d.e-]+), (-?[\d.e-]+)\],\s*// \d+", src)
    assert len(rows) == 68
    return np.array(rows, dtype=float) * np.array([1.0, -1.0, -1.0])


def mesh_of_68():
    src = (ROOT / "crates/social/src/face_look.rs").read_text()
    table = src[src.index("pub const MESH_OF_68"):]
    table = table[table.index("= [") + 3:table.index("];")]
    idx = [int(v) for v in re.findall(r"\b\d+\b", re.sub(r"//[^\n]*", "", table))]
    assert len(idx) == 68
    return idx


def rot(yaw, pitch, roll):
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry


def horn(p, q):
    """The rotation R minimising |(p - pm) - s R (q - qm)|: Horn's unit-quaternion solution."""
    p, q = p - p.mean(0), q - q.mean(0)
    m = q.T @ p  # S_ab = sum q_a p_b
    sxx, sxy, sxz = m[0]
    syx, syy, syz = m[1]
    szx, szy, szz = m[2]
    n = np.array([
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ])
    w, v = np.linalg.eigh(n)
    a, b, c, d = v[:, np.argmax(w)]
    return np.array([
        [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
        [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
        [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
    ])


def yaw_pitch(d):
    return float(np.degrees(np.arctan2(d[0], -d[2]))), float(np.degrees(np.arctan2(-d[1], np.hypot(d[0], d[2]))))


def gaze(r, eyes):
    (ri, ro, ru, rd), (li, lo, lu, ld) = eyes
    yaw = np.radians((ri - ro + lo - li) / 2 * PARAMS["eye_yaw_deg"])
    # The rest pitch offset: how far up (positive) a face that looks ahead reads without it;
    # taken away from the gaze (pitch here is positive down).
    pitch = np.radians((rd - ru + ld - lu) / 2 * PARAMS["eye_pitch_deg"] + PARAMS["pitch_offset_deg"])
    d = r @ np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), -np.cos(yaw) * np.cos(pitch)])
    off = np.radians(PARAMS["pitch_offset_deg"])
    h = r @ np.array([0.0, np.sin(off), -np.cos(off)])
    d, h = d / np.linalg.norm(d), h / np.linalg.norm(h)
    angle = lambda v: float(np.degrees(np.arccos(np.clip(-v[2], -1, 1))))
    return {"angle_deg": angle(d), "yaw_pitch": yaw_pitch(d), "head_angle_deg": angle(h),
            "head_yaw_pitch": yaw_pitch(h), "direction": d.tolist()}


def main():
    rng = np.random.default_rng(7)
    model, idx = canonical(), mesh_of_68()
    cases = []
    for _ in range(40):
        truth = rot(*np.radians([rng.uniform(-60, 60), rng.uniform(-60, 60), rng.uniform(-30, 30)]))
        scale = rng.uniform(3, 12)
        shift = np.array([rng.uniform(50, 600), rng.uniform(50, 400), rng.uniform(-20, 20)])
        q = model[RIGID]
        p = scale * q @ truth.T + shift + rng.normal(0, 0.3, size=q.shape)
        mesh = np.zeros((478, 3))
        for k, i in enumerate(RIGID):
            mesh[idx[i]] = p[k]
        mesh = mesh.astype(np.float32)
        r = horn(mesh[[idx[i] for i in RIGID]].astype(float), q)
        # The Rust code rounds the rotation to f32 before the gaze: so does the reference.
        r32 = r.astype(np.float32).astype(float)
        eyes = rng.uniform(0, 1, size=(2, 4)).astype(np.float32)
        points = {str(idx[i]): mesh[idx[i]].tolist() for i in RIGID}
        cases.append({"points": points, "eyes": eyes.tolist(), "rotation": r.tolist(),
                      **gaze(r32, eyes.astype(float))})
    out = ROOT / "crates/social/tests/data/face_look_oracle.json"
    out.write_text(json.dumps({"params": PARAMS, "cases": cases}, separators=(",", ":")) + "\n")
    print(f"{out}: {len(cases)} faces")


if __name__ == "__main__":
    main()

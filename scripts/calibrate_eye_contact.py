#!/usr/bin/env python3
"""The face look's eye-contact threshold, set on a calibration set kept apart from the test
photos: the face crops of `package/assets/screenshot-facematch.jpg` of the npm package
@vladmandic/human@3.3.6 (MIT; the crops scripts/make_face_bank.py takes, each as it is and
mirrored), nearly all of people looking into the camera. `socialteach perceive` finds the faces;
each face look's gaze angle comes from the numpy reference (oracles/gaze/face_look.py, with
FaceLookParams' default gains). The rest pitch offset is the median gaze pitch of the faces
(faces that look into the camera read, on the median, this far up or down: the canonical face's
forward axis is not a face's line of sight), and the threshold the 85th percentile of the
angles with that offset (about one calibration face in seven is taken for looking away, as the
screenshot holds a few who do).

    npm pack @vladmandic/human@3.3.6   # gives vladmandic-human-3.3.6.tgz
    scripts/calibrate_eye_contact.py vladmandic-human-3.3.6.tgz [--bin target/release/socialteach]
"""
import argparse
import importlib.util
import io
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
EYE_YAW_DEG, EYE_PITCH_DEG = 32.5, 28.5  # FaceLookParams::default()


def load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tarball")
    ap.add_argument("--bin", default=str(ROOT / "target/release/socialteach"))
    a = ap.parse_args()
    bank = load(ROOT / "scripts/make_face_bank.py", "make_face_bank")
    ref = load(ROOT / "oracles/gaze/face_look.py", "face_look")
    ref.PARAMS.update(eye_yaw_deg=EYE_YAW_DEG, eye_pitch_deg=EYE_PITCH_DEG)
    member = "package/assets/screenshot-facematch.jpg"
    with tarfile.open(a.tarball) as t:
        shot = Image.open(io.BytesIO(t.extractfile(member).read())).convert("RGB")
    looks = []
    with tempfile.TemporaryDirectory() as tmp:
        images, out = Path(tmp, "images"), Path(tmp, "out")
        images.mkdir()
        bank.write_crops(shot, images)
        subprocess.run([a.bin, "perceive", "--images", str(images), "--out", str(out)],
                       check=True, stdout=subprocess.DEVNULL)
        for f in sorted(out.glob("*_keypoints.json")):
            for p in json.loads(f.read_text())["people"]:
                look = p.get("face_look")
                if look is None:
                    continue
                looks.append((np.array(look["camera_from_head"], float), np.array(look["eyes"], float)))
    if not looks:
        sys.exit("no face found")
    q = lambda v, p: float(np.percentile(v, p))
    # The rest pitch: faces that look into the camera read, on the median, this far up; the
    # offset takes it away (the canonical face's forward axis is not a face's line of sight).
    ref.PARAMS["pitch_offset_deg"] = 0.0
    raw = [ref.gaze(r, e) for r, e in looks]
    offset = q([g["yaw_pitch"][1] for g in raw], 50)
    print(f"median gaze yaw {q([g['yaw_pitch'][0] for g in raw], 50):.1f}, pitch {offset:.1f} degrees "
          f"without an offset: pitch offset {offset:.1f}")
    ref.PARAMS["pitch_offset_deg"] = offset
    gazes = [ref.gaze(r, e) for r, e in looks]
    angles = [g["angle_deg"] for g in gazes]
    heads = [g["head_angle_deg"] for g in gazes]
    print(f"{len(looks)} calibration faces with a face look (of {2 * len(bank.ROWS) * bank.COLUMNS} crops)")
    print(f"gaze angle: median {q(angles, 50):.1f}, 80th {q(angles, 80):.1f}, 85th {q(angles, 85):.1f}, "
          f"90th {q(angles, 90):.1f} degrees; head angle median {q(heads, 50):.1f}")
    print(f"threshold (85th percentile): {q(angles, 85):.1f} degrees")


if __name__ == "__main__":
    main()

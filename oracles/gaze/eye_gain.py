#!/usr/bin/env python3
"""The eye's turn per blend-shape score: how `eyeLookIn/Out` and `eyeLookDown` of MediaPipe's
blend-shape model (models/perception/face_blendshapes.onnx) grow as the irises of a real face's
mesh move, each shift read as a turn of an eyeball of radius 1.2 cm (the human eye's) whose
size in pixels is set by the eye's corner-to-corner width (2.6 cm on the canonical face).

The face is scikit-image's astronaut (crates/perception/tests/data/astronaut.png), cropped and
run through models/perception/face_landmarks_detector.onnx as the perception does; the sweep
moves the ten iris points (468-477) towards the image's right, then down. The gains of
FaceLookParams (eye_yaw_deg, eye_pitch_deg) are the turn per unit of score this prints.

    pip install onnxruntime numpy pillow
    oracles/gaze/eye_gain.py
"""
from pathlib import Path

import numpy as np
import onnxruntime as ort
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models/perception"
# mediapipe/tasks/cc/vision/face_landmarker/face_blendshapes_graph.cc, kLandmarksSubsetIdxs
SUBSET = [0, 1, 4, 5, 6, 7, 8, 10, 13, 14, 17, 21, 33, 37, 39, 40, 46, 52, 53, 54, 55, 58, 61, 63, 65,
          66, 67, 70, 78, 80, 81, 82, 84, 87, 88, 91, 93, 95, 103, 105, 107, 109, 127, 132, 133, 136,
          144, 145, 146, 148, 149, 150, 152, 153, 154, 155, 157, 158, 159, 160, 161, 162, 163, 168,
          172, 173, 176, 178, 181, 185, 191, 195, 197, 234, 246, 249, 251, 263, 267, 269, 270, 276,
          282, 283, 284, 285, 288, 291, 293, 295, 296, 297, 300, 308, 310, 311, 312, 314, 317, 318,
          321, 323, 324, 332, 334, 336, 338, 356, 361, 362, 365, 373, 374, 375, 377, 378, 379, 380,
          381, 382, 384, 385, 386, 387, 388, 389, 390, 397, 398, 400, 402, 405, 409, 415, 454, 466,
          468, 469, 470, 471, 472, 473, 474, 475, 476, 477]
IN_R, OUT_L, DOWN_L, DOWN_R = 14, 15, 11, 12


def main():
    img = Image.open(ROOT / "crates/perception/tests/data/astronaut.png").convert("RGB")
    (cx, cy), side = (223, 120), 200
    crop = img.crop((cx - side // 2, cy - side // 2, cx + side // 2, cy + side // 2))
    x = (np.asarray(crop.resize((256, 256), Image.BILINEAR), np.float32) / 255)[None]
    mesh = ort.InferenceSession(str(MODELS / "face_landmarks_detector.onnx"))
    pts = mesh.run(None, {mesh.get_inputs()[0].name: x})[0].reshape(478, 3)
    blend = ort.InferenceSession(str(MODELS / "face_blendshapes.onnx"))

    def scores(p):
        inp = (p[SUBSET, :2] * np.float32(side / 256))[None].astype(np.float32)
        return blend.run(None, {blend.get_inputs()[0].name: inp})[0].ravel()

    radius = 1.2 / 2.6 * np.linalg.norm(pts[33, :2] - pts[133, :2])
    rest = scores(pts)
    for axis, name, idx in ((0, "sideways (eyeLookInRight, eyeLookOutLeft)", (IN_R, OUT_L)),
                            (1, "down (eyeLookDownLeft, eyeLookDownRight)", (DOWN_L, DOWN_R))):
        print(name)
        gains = []
        for shift in (1.0, 2.0, 3.0, 4.0, 5.0):
            p = pts.copy()
            p[468:, axis] += shift
            s = scores(p)
            turn = np.degrees(np.arcsin(min(1.0, shift / radius)))
            rise = float(np.mean([s[i] - rest[i] for i in idx]))
            gains.append(turn / rise)
            print(f"  iris {shift:.0f} px ({turn:4.1f} deg): score {np.mean([s[i] for i in idx]):.3f} "
                  f"(+{rise:.3f} from rest), {turn / rise:.1f} deg per unit")
        print(f"  median {np.median(gains):.1f} deg per unit of score")


if __name__ == "__main__":
    main()

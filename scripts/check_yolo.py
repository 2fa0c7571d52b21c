#!/usr/bin/env python3
"""Independent checker of a YOLO detection dataset (the layout Ultralytics reads):
data.yaml with path/train/val/nc/names, images/<split>/*, labels/<split>/<stem>.txt with one
`class cx cy w h` line per box, normalised to [0, 1]. Prints a JSON summary; exits 1 with the
first problem found. Needs PyYAML and Pillow.

    python3 scripts/check_yolo.py DATASET_DIR
"""
import json
import os
import sys

import yaml
from PIL import Image


def fail(msg):
    print(f"check_yolo: {msg}", file=sys.stderr)
    sys.exit(1)


def main(root):
    with open(os.path.join(root, "data.yaml")) as f:
        data = yaml.safe_load(f)
    for key in ("train", "val", "names"):
        if key not in data:
            fail(f"data.yaml has no {key!r}")
    names = data["names"]
    if isinstance(names, dict):
        if sorted(names) != list(range(len(names))):
            fail("names keys must be 0..n-1")
        names = [names[i] for i in range(len(names))]
    if "nc" in data and data["nc"] != len(names):
        fail(f"nc {data['nc']} != {len(names)} names")
    base = data.get("path", root)
    if not os.path.isabs(base):
        base = os.path.join(root, base)
    summary = {"names": names, "splits": {}}
    for split in sorted({data["train"], data["val"]}):
        img_dir = os.path.join(base, split)
        lab_dir = img_dir.replace("images", "labels", 1)
        if not os.path.isdir(img_dir):
            fail(f"{img_dir} is missing")
        images = sorted(f for f in os.listdir(img_dir) if f.lower().endswith((".png", ".jpg", ".jpeg")))
        if not images:
            fail(f"{img_dir} holds no images")
        boxes = 0
        per_class = [0] * len(names)
        for im in images:
            with Image.open(os.path.join(img_dir, im)) as pic:
                pic.verify()
            stem = os.path.splitext(im)[0]
            lab = os.path.join(lab_dir, stem + ".txt")
            if not os.path.exists(lab):
                continue  # an image without a label file is background
            with open(lab) as f:
                for n, line in enumerate(f, 1):
                    parts = line.split()
                    if not parts:
                        continue
                    if len(parts) != 5:
                        fail(f"{lab}:{n}: {len(parts)} fields, expected 5")
                    c = int(parts[0])
                    if not 0 <= c < len(names):
                        fail(f"{lab}:{n}: class {c} outside 0..{len(names) - 1}")
                    cx, cy, w, h = map(float, parts[1:])
                    if not all(0.0 <= v <= 1.0 for v in (cx, cy, w, h)) or w <= 0 or h <= 0:
                        fail(f"{lab}:{n}: box {cx} {cy} {w} {h} is not normalised")
                    if cx - w / 2 < -1e-6 or cx + w / 2 > 1 + 1e-6 or cy - h / 2 < -1e-6 or cy + h / 2 > 1 + 1e-6:
                        fail(f"{lab}:{n}: box leaves the image")
                    boxes += 1
                    per_class[c] += 1
        for lab in os.listdir(lab_dir):
            if os.path.splitext(lab)[0] not in {os.path.splitext(i)[0] for i in images}:
                fail(f"{lab_dir}/{lab} has no image")
        summary["splits"][split] = {"images": len(images), "boxes": boxes, "per_class": per_class}
    print(json.dumps(summary))


if __name__ == "__main__":
    main(sys.argv[1])

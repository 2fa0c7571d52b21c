#!/usr/bin/env python3
"""COCO bbox evaluation, 5 000 images x 20 detections: pycocotools vs `socialteach eval`, in one
run on one machine (both whole evaluations: load, match, accumulate, summarise).

    pip install numpy pycocotools==2.0.10
    cargo build --release -p socialteach
    python3 bench/eval_vs_pycocotools.py [--repeat N]
"""
import argparse
import contextlib
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oracles", "eval"))
from make_golden import make_case  # noqa: E402

BIN = os.path.join(ROOT, "target", "release", "socialteach")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    gt, dets = make_case(np.random.default_rng(5), n_images=5000, n_cats=20, dets_per_image=20)
    with tempfile.TemporaryDirectory() as tmp:
        g, d = os.path.join(tmp, "gt.json"), os.path.join(tmp, "dt.json")
        json.dump(gt, open(g, "w"))
        json.dump(dets, open(d, "w"))
        t_py, t_ours = [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                cg = COCO(g)
                ev = COCOeval(cg, cg.loadRes(d), "bbox")
                ev.evaluate()
                ev.accumulate()
                ev.summarize()
            t_py.append(time.perf_counter() - t)
            t = time.perf_counter()
            out = subprocess.run([BIN, "eval", "--gt", g, "--dt", d], check=True, capture_output=True, text=True)
            t_ours.append(time.perf_counter() - t)
        ours = json.loads(out.stdout)["stats"]
        worst = max(abs(a - b) for a, b in zip(ours, ev.stats))
        a, b = statistics.median(t_py), statistics.median(t_ours)
        print(f"5000 images x 20 detections ({len(dets)} detections, {len(gt['annotations'])} GT boxes)")
        print(f"pycocotools {a:.2f} s, socialteach eval {b:.2f} s, ratio {a / b:.1f}x; max |stat difference| {worst:.1e}")


if __name__ == "__main__":
    main()

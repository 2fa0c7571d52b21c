#!/usr/bin/env python3
"""The detector with classical features and depth proposals against CNN RoI features (and CNN
proposals), side by side on the same simulated sessions: train on the exact boxes of a
constrained sequence per object, detect on each object's test sequence, mAP@0.5 by
`socialteach eval` (each test session holds one object: detections of the other classes are
dropped before the evaluation, as false positives of another class would be scored against an
empty ground truth).

    cargo build --release -p socialteach
    python3 bench/cnn_vs_classical.py [--bin target/release/socialteach] [--frames 60] [--out DIR]

Prints one row per configuration: mAP@0.5 per object and their mean, training and detection
seconds, and writes them to OUT/results.json.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

OBJECTS = ["025_mug", "011_banana", "003_cracker_box", "006_mustard_bottle"]
CONFIGS = [("classical", "depth"), ("cnn", "depth"), ("cnn", "cnn"), ("classical", "cnn")]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr}")
    return p.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/socialteach")
    ap.add_argument("--frames", type=int, default=60, help="training frames per object")
    ap.add_argument("--test-frames", type=int, default=40)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="cnn-vs-classical-")
    os.makedirs(out, exist_ok=True)
    objs = ",".join(OBJECTS)
    if not os.path.isdir(os.path.join(out, "train")):
        run([args.bin, "sim", "--scenario", "constrained", "--objects", objs, "--frames", str(args.frames),
             "--seed", "1", "--out", os.path.join(out, "train")])
        run([args.bin, "sim", "--scenario", "test", "--objects", objs, "--frames", str(args.test_frames),
             "--seed", "2", "--out", os.path.join(out, "test")])
    rows = []
    for features, proposals in CONFIGS:
        model = os.path.join(out, f"model-{features}-{proposals}.json")
        cmd = [args.bin, "train", "--features", features, "--proposals", proposals, "--out", model]
        for o in OBJECTS:
            s = os.path.join(out, "train", o)
            cmd += ["--annotations", os.path.join(s, "ground_truth.json"), "--images", s]
        t = time.time()
        report = json.loads(run(cmd))
        train_s = time.time() - t
        aps, detect_s = {}, 0.0
        for o in OBJECTS:
            s = os.path.join(out, "test", o)
            dt = os.path.join(out, f"dt-{features}-{proposals}-{o}.json")
            t = time.time()
            run([args.bin, "detect", "--model", model, "--images", s, "--proposals", proposals, "--out", dt])
            detect_s += time.time() - t
            gt = json.load(open(os.path.join(s, "ground_truth.json")))
            cat = gt["categories"][0]["id"]
            own = [d for d in json.load(open(dt)) if d["category_id"] == cat]
            with open(dt, "w") as f:
                json.dump(own, f)
            ev = json.loads(run([args.bin, "eval", "--gt", os.path.join(s, "ground_truth.json"), "--dt", dt]))
            aps[o] = 100.0 * ev["map50"]
        mean = sum(aps.values()) / len(aps)
        rows.append({"features": features, "proposals": proposals, "ap50": aps, "map50": mean,
                     "features_s": report["features_s"], "train_s": report["train_s"], "wall_train_s": train_s,
                     "detect_s": detect_s})
        print(f"{features:>9} features, {proposals:>5} proposals: "
              + " ".join(f"{o} {a:5.1f}" for o, a in aps.items())
              + f" | mean {mean:5.1f} | train {train_s:5.1f} s (features {report['features_s']:.1f} s,"
              f" FALKON {report['train_s']:.1f} s) | detect {detect_s:5.1f} s", flush=True)
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(rows, f, indent=1)
    print(f"wrote {os.path.join(out, 'results.json')}")


if __name__ == "__main__":
    main()

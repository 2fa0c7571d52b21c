#!/usr/bin/env python3
"""Annotation quality (the paper's Table I protocol) on simulated sessions: for each scenario,
simulate the nine objects, annotate --sample frames per object with each available method, and
report mAP@0.5 (mean over objects of AP@0.5 against the exact simulated boxes).

    cargo build --release -p socialteach
    python3 bench/annotation_quality.py [--frames 60] [--sample 30] [--seed 1]
"""
import argparse
import json
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "socialteach")
METHODS = ["hand", "distance"]


def run(*args):
    return subprocess.run([BIN, *args], check=True, capture_output=True, text=True).stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--sample", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in ("constrained", "from-afar", "with-distractors"):
            out = os.path.join(tmp, scenario)
            summaries = json.loads(run("sim", "--scenario", scenario, "--frames", str(args.frames),
                                       "--seed", str(args.seed), "--out", out))
            for method in METHODS:
                aps, missing = [], 0
                for s in summaries:
                    d = os.path.join(out, s["object"])
                    dt, gt = os.path.join(d, f"{method}.json"), os.path.join(d, f"gt-{method}.json")
                    rep = json.loads(run("annotate", "--session", d, "--method", method, "--out", dt,
                                         "--sample", str(args.sample), "--gt-out", gt))
                    missing += rep["no_blob"]
                    ev = json.loads(run("eval", "--gt", gt, "--dt", dt))
                    aps.append(max(ev["map50"], 0.0))
                rows[(scenario, method)] = (100 * sum(aps) / len(aps), missing, len(summaries) * args.sample)
    print(f"mAP@0.5 of the automatic annotations, {args.sample} frames per object, 9 objects, seed {args.seed}")
    print("method    " + "".join(f"{s:>20s}" for s in ("constrained", "from-afar", "with-distractors")))
    for method in METHODS:
        cells = "".join(f"{rows[(s, method)][0]:13.1f} ({rows[(s, method)][1]:3d} none)"
                        for s in ("constrained", "from-afar", "with-distractors"))
        print(f"{method:10s}{cells}")


if __name__ == "__main__":
    main()

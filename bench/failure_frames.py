#!/usr/bin/env python3
"""Pictures of the distance-based baseline's failures beside the hand-seeded extractor on the
same frames: where the baseline takes a distractor (with-distractors) and where, from afar, the
closest blob is the object merged with the teacher's forearm. Green: the simulator's box; red:
the annotation and its mask.

    cargo build --release -p socialteach
    python3 bench/failure_frames.py [--out docs/figures] [--seed 1]

For each scenario it simulates one object (025_mug), runs `socialteach annotate --draw` with
both methods on 30 sampled frames, and puts side by side the first frame where the baseline
misses (IoU < 0.5) and the hand-seeded extractor does not. `annotate --method hand` takes the
teacher and the holding hand from the simulator's truth (perfect social cues), so the right
half shows the extractor, not the whole of our system. Needs Pillow.
"""
import argparse
import json
import os
import subprocess
import tempfile

from PIL import Image, ImageDraw

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "socialteach")
CASES = [("with-distractors", "baseline-takes-a-distractor.png"),
         ("from-afar", "baseline-merges-the-forearm-from-afar.png")]


def run(*args):
    return json.loads(subprocess.run([BIN, *args], check=True, capture_output=True, text=True).stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "figures"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--object", default="025_mug")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for scenario, name in CASES:
            sim = os.path.join(tmp, scenario)
            run("sim", "--scenario", scenario, "--objects", args.object, "--frames", "60",
                "--seed", str(args.seed), "--out", sim)
            session = os.path.join(sim, args.object)
            fails = {}
            for method in ("distance", "hand"):
                draw = os.path.join(tmp, f"{scenario}-{method}")
                rep = run("annotate", "--session", session, "--method", method, "--sample", "30",
                          "--out", os.path.join(tmp, f"{method}.json"), "--draw", draw)
                fails[method] = {f["frame_id"] for f in rep["failures"]}
                fails[method + "_dir"] = draw
                fails[method + "_n"] = (len(rep["failures"]), rep["frames"])
            picks = sorted(fails["distance"] - fails["hand"])
            if not picks:
                print(f"{scenario}: no frame where only the baseline misses")
                continue
            frame = picks[0]
            left = Image.open(os.path.join(fails["distance_dir"], f"fail-frame-{frame:06d}.png"))
            right = Image.open(os.path.join(fails["hand_dir"], f"frame-{frame:06d}.png"))
            w, h = left.size
            sheet = Image.new("RGB", (2 * w + 10, h + 28), "white")
            sheet.paste(left, (0, 28))
            sheet.paste(right, (w + 10, 28))
            d = ImageDraw.Draw(sheet)
            d.text((8, 8), f"{scenario}, frame {frame}: distance-based (closest blob)", fill="black")
            d.text((w + 18, 8), "hand-seeded, with the truth's teacher and hand", fill="black")
            path = os.path.join(args.out, name)
            sheet.save(path)
            print(f"{scenario}: baseline misses {fails['distance_n'][0]}/{fails['distance_n'][1]} frames, "
                  f"hand-seeded with the truth's cues {fails['hand_n'][0]}/{fails['hand_n'][1]}; frame {frame} -> {os.path.relpath(path, ROOT)}")


if __name__ == "__main__":
    main()

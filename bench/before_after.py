#!/usr/bin/env python3
"""Two builds of `socialteach` side by side on the same inputs: each benchmark runs with the
"before" and the "after" binary in turn (ABAB..., so that load on the machine falls on both
alike), and the medians and their ratio are printed. Use it to check that a change is no
slower:

    git worktree add /tmp/before OLD_COMMIT && (cd /tmp/before && cargo build --release -p socialteach)
    cargo build --release -p socialteach
    python3 bench/before_after.py /tmp/before/target/release/socialteach target/release/socialteach

The inputs are made once with the "after" binary (simulated sessions are byte-identical across
builds that do not change the simulator). Every command's output goes to a fresh folder.
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHOTOS = os.path.join(ROOT, "crates", "perception", "tests", "data")


def run(cmd, quiet=True):
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL if quiet else None,
                       stderr=subprocess.PIPE, text=True, env={**os.environ, "RUST_LOG": "error"})
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="benchmark names to run")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="before-after-")
    try:
        sim = os.path.join(tmp, "sim")
        # The teacher alone for enrolment (400 frames: 300 faces and more), a scene with
        # distractors to run the cues and the extractors on.
        for scenario, seed, frames in [("with-distractors", 99, 150), ("constrained", 98, 400)]:
            run([args.after, "sim", "--scenario", scenario, "--objects", "025_mug",
                 "--frames", str(frames), "--seed", str(seed), "--out", os.path.join(sim, scenario)])
        wd = os.path.join(sim, "with-distractors", "025_mug")
        enrol = os.path.join(sim, "constrained", "025_mug")
        photos = os.path.join(tmp, "photos")
        os.makedirs(photos)
        for f in ["astronaut.png", "obama.jpg", "group.jpg", "two-people.png"]:
            shutil.copy(os.path.join(PHOTOS, f), photos)
        benches = {
            "demo --quick": lambda b, out: [b, "demo", "--quick", "--out", out],
            "social (150 frames, enrolment included)":
                lambda b, out: [b, "social", "--session", wd, "--enrol", enrol],
            "annotate --method distance (150 frames)":
                lambda b, out: [b, "annotate", "--session", wd, "--method", "distance",
                                "--out", os.path.join(out + ".json")],
            "annotate --method hand (150 frames)":
                lambda b, out: [b, "annotate", "--session", wd, "--method", "hand",
                                "--out", os.path.join(out + ".json")],
            # The whole image only, in both builds (automatic tiles became the default later).
            "perceive (4 photos)": lambda b, out: [b, "perceive", "--images", photos, "--out", out,
                                                   "--tiles", "1"],
        }
        print(f"before: {args.before}\nafter:  {args.after}\n{args.repeat} runs each, alternating\n")
        print(f"| benchmark | before median (s) | after median (s) | after / before |")
        print(f"|---|---|---|---|")
        for name, make in benches.items():
            if args.only and not any(o in name for o in args.only):
                continue
            times = {"before": [], "after": []}
            for i in range(args.repeat):
                for which in ("before", "after"):
                    out = os.path.join(tmp, f"out-{which}-{i}-{len(times[which])}")
                    t = time.perf_counter()
                    run(make(getattr(args, which), out))
                    times[which].append(time.perf_counter() - t)
                    if os.path.isdir(out):
                        shutil.rmtree(out)
            b, a = statistics.median(times["before"]), statistics.median(times["after"])
            print(f"| {name} | {b:.2f} | {a:.2f} | {a / b:.3f} |", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

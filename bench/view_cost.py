#!/usr/bin/env python3
"""What watching the demo in a browser costs it: `socialteach demo --view` with Debian's
Chromium (headless, the page open the whole run, as a person would have it) against the same
demo without the view, alternated in one run.

Usage:
    cargo build --release -p socialteach
    python3 bench/view_cost.py [--rounds 2] [-- EXTRA DEMO ARGS, default --quick]

Prints each run's wall time and the ratio of the means (with / without). The browser runs on the
same cores as the demo, as it would for a newcomer watching on their own machine.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target/release/socialteach"


def run(extra, out, view):
    args = [str(BIN), "demo", *extra, "--out", str(out)] + (["--view"] if view else [])
    t = time.time()
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    watcher = None
    if view:
        for line in p.stderr:
            if "view at " in line:
                url = line.split("view at ")[1].split()[0]
                watcher = subprocess.Popen(
                    ["/usr/bin/chromium", "--headless=new", "--no-sandbox", "--disable-gpu",
                     "--window-size=1280,1000", "--remote-debugging-port=0",
                     f"--user-data-dir={out}-chromium", url],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                break
    p.stderr.read()
    if p.wait() != 0:
        sys.exit(f"demo failed: {args}")
    wall = time.time() - t
    if watcher:
        watcher.terminate()
        watcher.wait()
    return wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("extra", nargs="*", default=["--quick"])
    a = ap.parse_args()
    if not BIN.exists():
        sys.exit("build it first: cargo build --release -p socialteach")
    times = {False: [], True: []}
    with tempfile.TemporaryDirectory() as d:
        for r in range(a.rounds):
            for view in (False, True):
                w = run(a.extra, Path(d) / f"r{r}-{int(view)}", view)
                times[view].append(w)
                print(f"round {r + 1}: {'with the view and Chromium' if view else 'without the view'}: {w:.1f} s", flush=True)
    mean = {k: sum(v) / len(v) for k, v in times.items()}
    print(f"mean without {mean[False]:.1f} s, with {mean[True]:.1f} s: with / without {mean[True] / mean[False]:.3f}")


if __name__ == "__main__":
    main()

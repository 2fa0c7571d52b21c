#!/usr/bin/env python3
"""Where a release build's time goes, crate by crate, from `cargo build --timings` reports.

Usage:
    cargo build --release --locked --timings -p socialteach   # on a clean target
    python3 bench/build_timings.py [--top N] NAME=target/cargo-timings/cargo-timing.html ...

Prints, for the crates that took longest in the first report, the seconds each took in every
report given (side by side), then the sum over all units and the wall time of each build.
Cargo counts a unit's seconds from its start to its end (its own threads included), so the
sum is more than the wall time on several cores.
"""
import argparse
import json
import re
import sys


def load(path):
    html = open(path, encoding="utf-8").read()
    m = re.search(r"const UNIT_DATA = (\[.*?\]);\n", html, re.S)
    if not m:
        sys.exit(f"{path}: no UNIT_DATA (not a cargo timings report)")
    units = {}
    end = 0.0
    for u in json.loads(m.group(1)):
        key = u["name"] + (" (build script)" if "build-script" in u.get("target", "") else "")
        units[key] = units.get(key, 0.0) + u["duration"]
        end = max(end, u["start"] + u["duration"])
    return units, end


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reports", nargs="+", help="NAME=PATH of a cargo-timing.html")
    ap.add_argument("--top", type=int, default=25)
    a = ap.parse_args()
    runs = []
    for r in a.reports:
        name, _, path = r.partition("=")
        if not path:
            sys.exit(f"{r}: give NAME=PATH")
        runs.append((name, *load(path)))
    first = runs[0][1]
    keys = sorted(set().union(*(u for _, u, _ in runs)), key=lambda k: -max(first.get(k, 0.0), 0.0))
    print("| crate | " + " | ".join(n for n, _, _ in runs) + " |")
    print("|---|" + "---:|" * len(runs))
    for k in keys[: a.top]:
        print(f"| {k} | " + " | ".join(f"{u.get(k, 0.0):.1f}" for _, u, _ in runs) + " |")
    print("| all units, s | " + " | ".join(f"{sum(u.values()):.0f}" for _, u, _ in runs) + " |")
    print("| wall, s | " + " | ".join(f"{end:.0f}" for _, _, end in runs) + " |")


if __name__ == "__main__":
    main()

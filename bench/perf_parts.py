#!/usr/bin/env python3
"""Where a command's CPU time goes, by part, from a `perf record` sampling profile.

Usage:
    perf record -F 250 -o perf.data -- socialteach demo --out OUT
    python3 bench/perf_parts.py perf.data [--wall SECONDS]

Each sampled function is put in a part of the demo by its name (the simulator's renderer,
PNG encoding and decoding, proposals, features, FALKON's linear algebra, the loop, ...); the
table gives each part's share of the samples and, with --wall, its CPU seconds (samples /
rate). Functions inlined into another are counted with it: the parts are a breakdown, not a
call graph. The rules are the list below; what no rule names is "other".
"""
import argparse
import collections
import re
import subprocess
import sys

# (part, regular expression over the symbol), first match wins.
RULES = [
    ("render frames", r"socialteach_sim::|hit_cylinder|hit_sphere|hit_box|render_over|background_from|^floor$|^roundf$|fmod|__ieee754_exp|^exp(@|$)|^sin$|^cos$|__powf|DepthImage::from_metres|socialteach_types::mask::"),
    ("PNG encode (write frames)", r"fdeflate::compress|png::filter::filter|png::encoder|simd_adler32|crc32fast|to_millimetres|copy_folio_from_iter|iowrite|ext4|jbd2|write_begin|filemap"),
    ("PNG decode (read frames back)", r"fdeflate::decompress|png::filter::unfilter|png::decoder|from_millimetres|zune|inflate"),
    ("proposals", r"socialteach_detect::proposals|partition_at_index|BBox::iou|BBox::new|nms_top_k"),
    ("features", r"socialteach_detect::features"),
    ("FALKON + RLS", r"gemm|faer|pulp|socialteach_learn::|Normaliser|OnlineDetector::bootstrap"),
    ("loop (cues, machine, annotation)", r"socialteach_annotate::|socialteach_social::|socialteach_pipeline::"),
    ("COCO evaluation, JSON", r"socialteach_eval::|serde_json|serde::"),
    ("memory (copy, set, alloc)", r"memmove|memset|memcpy|malloc|_int_free|clear_page|page_fault|alloc::|realloc|cfree|free$"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data")
    ap.add_argument("--wall", type=float, help="the run's wall time, seconds (adds CPU seconds)")
    ap.add_argument("--freq", type=float, default=250.0, help="the sampling rate given to perf record (-F)")
    a = ap.parse_args()
    out = subprocess.run(
        ["perf", "report", "-i", a.data, "--no-children", "--sort", "symbol", "--stdio", "-F", "overhead,sample,sym"],
        capture_output=True, text=True, check=True,
    ).stdout
    parts = collections.Counter()
    total = 0
    for line in out.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\d+)\s+\[.\]\s+(.*\S)\s*$", line)
        if not m:
            continue
        n, sym = int(m.group(2)), m.group(3).split("  ")[0].strip()
        total += n
        part = next((p for p, rx in RULES if re.search(rx, sym)), "other")
        parts[part] += n
    if total == 0:
        sys.exit("no samples in " + a.data)
    print(f"| part | share | CPU s |\n|---|---:|---:|")
    for p, n in parts.most_common():
        print(f"| {p} | {100 * n / total:.1f} % | {n / a.freq:.1f} |")
    print(f"| all | 100 % | {total / a.freq:.1f} |")
    if a.wall:
        print(f"\nwall {a.wall:.1f} s, {total / a.freq / a.wall:.2f} cores busy on average")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Fails when two top-level modules of a crate import each other, directly or through others
(ARCHITECTURE.md: no module cycles). A module's imports are the `crate::NAME` paths in its
files, test modules and comments left out; a folder module counts as one."""
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "crates")


def top_module(src, path):
    parts = os.path.relpath(path, src)[:-3].split(os.sep)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return parts[0] if parts else None


def edges_of(src):
    edges = {}
    for dirpath, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            top = top_module(src, path)
            if top is None:
                continue
            text = open(path, encoding="utf-8").read()
            cut = text.find("#[cfg(test)]\nmod tests")
            if cut >= 0:
                text = text[:cut]
            text = re.sub(r"//[^\n]*", "", text)
            for name in re.findall(r"crate::([a-z_][a-z_0-9]*)", text):
                is_module = os.path.exists(os.path.join(src, name + ".rs")) or os.path.isdir(
                    os.path.join(src, name))
                if is_module and name != top:
                    edges.setdefault(top, set()).add(name)
    return edges


def reaches(edges, a, b):
    seen, todo = set(), [a]
    while todo:
        n = todo.pop()
        for m in edges.get(n, ()):
            if m == b:
                return True
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return False


def main():
    cycles = []
    for crate in sorted(os.listdir(ROOT)):
        src = os.path.join(ROOT, crate, "src")
        if not os.path.isdir(src):
            continue
        edges = edges_of(src)
        pairs = sorted({tuple(sorted((a, b))) for a in edges for b in edges[a]
                        if reaches(edges, b, a)})
        cycles += [f"{crate}: {a} <-> {b}" for a, b in pairs]
    if cycles:
        print("module cycles:\n  " + "\n  ".join(cycles), file=sys.stderr)
        sys.exit(1)
    print("no module cycles")


if __name__ == "__main__":
    main()

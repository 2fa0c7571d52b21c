#!/usr/bin/env python3
"""Side-by-side timings of the learning core against its oracles, in one run on one machine.

    pip install numpy scipy scikit-learn==1.9.1
    cargo build --release -p socialteach && cargo build --release -p socialteach-learn --example falkon_fit
    python3 bench/learn_vs_reference.py [--repeat N]

1. Grid search, 5-fold 40x40 (C in [3,10], gamma in [1,10]) on 770x38 gaze-like data:
   scikit-learn GridSearchCV(SVC()) vs `socialteach classifier fit --grid`, at 1 and 2 threads
   (n_jobs=1/2), same folds; prints both choices.
2. FALKON fit, make_circles n=10 000 (M=1000, sigma=1, lambda=1e-7) and digits (M=500,
   sigma=10, lambda=1e-7, 10 outputs): the numpy reference of oracles/learn/common.py (K_nM kept
   in memory) vs socialteach-learn, 2 threads both, same centres; prints test errors.
Medians of --repeat runs; ratios are reference time / ours.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "2")
os.environ.setdefault("OMP_NUM_THREADS", "2")

import numpy as np  # noqa: E402
from sklearn.datasets import load_digits, make_circles  # noqa: E402
from sklearn.model_selection import GridSearchCV, StratifiedKFold, train_test_split  # noqa: E402
from sklearn.svm import SVC  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oracles", "learn"))
from common import falkon, gaussian, gaze_like  # noqa: E402

BIN = os.path.join(ROOT, "target", "release", "socialteach")
EXAMPLE = os.path.join(ROOT, "target", "release", "examples", "falkon_fit")


def median_time(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def grid(repeat, tmp):
    _, x, y, _ = gaze_like(770, np.random.default_rng(11))
    csv = os.path.join(tmp, "gaze.csv")
    np.savetxt(csv, np.hstack([x, y[:, None]]), delimiter=",", fmt="%.17g")
    cs, gammas = np.linspace(3, 10, 40), np.linspace(1, 10, 40)
    rows = []
    for jobs in (1, 2):
        def sk():
            gs = GridSearchCV(SVC(), {"C": cs, "gamma": gammas}, cv=StratifiedKFold(5), n_jobs=jobs)
            gs.fit(x, y)
            return gs.best_params_
        t_sk, best_sk = median_time(sk, repeat)

        def ours():
            out = subprocess.run([BIN, "classifier", "fit", "--method", "svm", "--data", csv,
                                  "--out", os.path.join(tmp, "m.json"), "--grid",
                                  "C=3:10:40,gamma=1:10:40", "--threads", str(jobs),
                                  "--no-probability"], check=True, capture_output=True, text=True)
            return json.loads(out.stdout)
        t_ours, rep = median_time(ours, repeat)
        best = rep["grid"]["best"]
        rows.append((jobs, t_sk, t_ours, (float(best_sk["C"]), float(best_sk["gamma"])),
                     (best["c"], best["gamma"]), rep["grid"]["seconds"]))
    print("\n5-fold 40x40 RBF-SVM grid search, 770x38 gaze-like data")
    print("threads  sklearn_s  socialteach_s  ratio  same_choice  (C, gamma)")
    for jobs, t_sk, t_ours, b_sk, b_ours, _ in rows:
        print(f"{jobs:7d}  {t_sk:9.2f}  {t_ours:13.2f}  {t_sk / t_ours:5.1f}x  {str(b_sk == b_ours):11s}  {b_ours}")


def falkon_bench(repeat, tmp):
    problems = []
    xc, yc = make_circles(n_samples=10000, noise=0.1, random_state=9)
    yc = 2.0 * yc - 1
    xtr, xte, ytr, yte = train_test_split(xc, yc, test_size=0.2, random_state=9)
    c = np.sort(np.random.default_rng(10).choice(len(xtr), 1000, replace=False))
    problems.append(("make_circles n=10000 M=1000", xtr, ytr, xte, yte, c, 1.0, 1e-7))
    xd, yd = load_digits(return_X_y=True)
    xtr, xte, ytr, yte = train_test_split(xd, yd, test_size=0.2, random_state=10, shuffle=True)
    m, s = xtr.mean(), xtr.std()
    xtr, xte = (xtr - m) / s, (xte - m) / s
    c = np.sort(np.random.default_rng(8).choice(len(xtr), 500, replace=False))
    problems.append(("digits M=500", xtr, ytr, xte, yte, c, 10.0, 1e-7))
    print("\nFALKON fit, 2 threads both, maxiter 20, same centres")
    print("problem (our precision; numpy f64)  numpy_s  socialteach_s  ratio  err_numpy  err_ours")
    for name, xtr, ytr, xte, yte, c, sigma, lam in problems:
        binary = set(np.unique(ytr)) <= {-1.0, 1.0}
        ytr_fit = ytr if binary else np.eye(10)[ytr]

        def ref():
            return falkon(xtr, ytr_fit, xtr[c], sigma=sigma, lam=lam, maxiter=20, tol=1e-7)
        t_ref, alpha = median_time(ref, repeat)
        pred_ref = gaussian(xte, xtr[c], sigma) @ alpha
        path = os.path.join(tmp, "problem.json")
        for precision in ("f64", "f32"):
            with open(path, "w") as f:
                json.dump({"x_train": xtr.tolist(), "y_train": np.asarray(ytr, float).tolist(),
                           "x_test": xte.tolist(), "centres": c.tolist(), "sigma": sigma,
                           "lambda": lam, "maxiter": 20, "threads": 2, "precision": precision}, f)
            t_ours = []
            for _ in range(repeat):
                out = json.loads(subprocess.run([EXAMPLE, path], check=True, capture_output=True,
                                                text=True).stdout)
                t_ours.append(out["seconds"])
            pred = np.array(out["pred"])
            if binary:
                e_ref = np.mean(np.sign(pred_ref[:, 0]) != yte)
                e_ours = np.mean(np.sign(pred[:, 0]) != yte)
            else:
                e_ref = np.mean(pred_ref.argmax(1) != yte)
                e_ours = np.mean(pred.argmax(1) != yte)
            t_o = statistics.median(t_ours)
            label = f"{name} ({precision})"
            print(f"{label:34s}  {t_ref:7.3f}  {t_o:13.3f}  {t_ref / t_o:5.1f}x  {100 * e_ref:8.2f}%  {100 * e_ours:7.2f}%")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--grid-repeat", type=int, default=1, help="the grid search is slow in sklearn")
    ap.add_argument("--skip-grid", action="store_true")
    ap.add_argument("--skip-falkon", action="store_true")
    args = ap.parse_args()
    for path in (BIN, EXAMPLE):
        if not os.path.exists(path):
            sys.exit(f"{path} is missing: cargo build --release -p socialteach && cargo build --release -p socialteach-learn --example falkon_fit")
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_falkon:
            falkon_bench(args.repeat, tmp)
        if not args.skip_grid:
            grid(args.grid_repeat, tmp)


if __name__ == "__main__":
    main()

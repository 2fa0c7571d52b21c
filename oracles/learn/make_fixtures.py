#!/usr/bin/env python3
"""Oracle fixtures for crates/learn: scikit-learn SVC / GridSearchCV / StratifiedKFold /
sigmoid calibration, and numpy references for FALKON and whitened RLS.

    pip install numpy scipy scikit-learn==1.9.1
    python3 oracles/learn/make_fixtures.py      # from the repository root

Writes crates/learn/tests/fixtures/*.json. Seeds are fixed; rerunning gives the same files.
"""
import json
import os
import sys

import numpy as np
import sklearn
from sklearn.calibration import _sigmoid_calibration
from sklearn.datasets import load_digits, make_blobs, make_circles, make_moons
from sklearn.model_selection import GridSearchCV, StratifiedKFold, train_test_split
from sklearn.svm import SVC

sys.path.insert(0, os.path.dirname(__file__))
from common import falkon, gaze_like, rls_whitened  # noqa: E402

OUT = "crates/learn/tests/fixtures"


def dump(name, obj):
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, name), "w") as f:
        json.dump(obj, f, separators=(",", ":"))
    print("wrote", name, os.path.getsize(os.path.join(OUT, name)), "bytes")


def tolist(a):
    return np.asarray(a).tolist()


def svm_cases():
    rng = np.random.default_rng(0)
    cases = []
    x, y = make_blobs(n_samples=260, centers=2, n_features=2, cluster_std=2.2, random_state=1)
    cases.append(("blobs", x, y, 1.0, 0.5, None))
    x, y = make_moons(n_samples=300, noise=0.25, random_state=2)
    cases.append(("moons", x, y, 10.0, 2.0, None))
    _, g38, gl, _ = gaze_like(400, np.random.default_rng(3))
    cases.append(("gaze38", g38, gl, 5.0, 3.0, None))
    xr = rng.normal(size=(250, 5))
    yr = (rng.random(250) < 0.5).astype(int)
    cases.append(("random_labels", xr, yr, 0.7, 0.2, None))
    xi, yi = make_blobs(n_samples=[220, 40], centers=[[0, 0], [1.5, 1.0]], cluster_std=1.0,
                        random_state=4)
    cases.append(("imbalanced_balanced_weights", xi, yi, 2.0, 1.0, "balanced"))
    cases.append(("imbalanced_manual_weights", xi, yi, 2.0, 1.0, {0: 1.0, 1: 4.0}))
    out = []
    for name, x, y, c, gamma, cw in cases:
        n_test = len(y) // 4
        xtr, ytr, xte = x[n_test:], y[n_test:], x[:n_test]
        clf = SVC(C=c, gamma=gamma, kernel="rbf", tol=1e-7, class_weight=cw).fit(xtr, ytr)
        out.append({
            "name": name, "c": c, "gamma": gamma,
            "class_weight": cw if cw is None or cw == "balanced" else {"positive": cw[1], "negative": cw[0]},
            "x_train": tolist(xtr), "y_train": tolist(ytr), "x_test": tolist(xte),
            "decision_test": tolist(clf.decision_function(xte)),
            "decision_train": tolist(clf.decision_function(xtr)),
            "n_support": int(clf.n_support_.sum()),
            "intercept": float(clf.intercept_[0]),
        })
    dump("svm_cases.json", {"sklearn": sklearn.__version__, "tol": 1e-7, "cases": out})


def grid():
    _, x, y, groups = gaze_like(770, np.random.default_rng(11))
    cs = np.linspace(3, 10, 40)
    gammas = np.linspace(1, 10, 40)
    cv = StratifiedKFold(n_splits=5)
    test_fold = np.empty(len(y), int)
    for f, (_, te) in enumerate(cv.split(x, y)):
        test_fold[te] = f
    gs = GridSearchCV(SVC(kernel="rbf"), {"C": cs, "gamma": gammas}, cv=cv).fit(x, y)
    res = gs.cv_results_
    dump("grid_gaze.json", {
        "sklearn": sklearn.__version__, "x": tolist(x), "y": tolist(y), "groups": tolist(groups),
        "cs": tolist(cs), "gammas": tolist(gammas), "test_fold": tolist(test_fold),
        "best_c": float(gs.best_params_["C"]), "best_gamma": float(gs.best_params_["gamma"]),
        "best_index": int(gs.best_index_),
        "mean_test_score": tolist(res["mean_test_score"]),
        "param_c": tolist(res["param_C"].astype(float)),
        "param_gamma": tolist(res["param_gamma"].astype(float)),
    })


def platt():
    rng = np.random.default_rng(5)
    cases = []
    for n, shift, noise in ((200, 1.0, 1.0), (60, 2.0, 0.5), (500, 0.3, 1.5)):
        y = (rng.random(n) < 0.4).astype(int)
        dec = (2 * y - 1) * shift + rng.normal(0, noise, n)
        a, b = _sigmoid_calibration(dec, y)
        cases.append({"decision": tolist(dec), "y": tolist(y), "a": float(a), "b": float(b)})
    dump("platt.json", {"sklearn": sklearn.__version__, "cases": cases})


def falkon_fixtures():
    rng = np.random.default_rng(7)
    # Small regression set with given centres: prediction agreement.
    x = rng.normal(size=(300, 4))
    y = np.sin(x[:, 0]) + 0.5 * x[:, 1] * x[:, 2] + 0.1 * rng.normal(size=300)
    centres = np.sort(rng.choice(300, 40, replace=False))
    alpha = falkon(x, y, x[centres], sigma=1.5, lam=1e-5, maxiter=20, tol=1e-7)
    xt = rng.normal(size=(50, 4))
    from common import gaussian
    pred_small = gaussian(xt, x[centres], 1.5) @ alpha

    # Digits (FALKON's hyperparameter-tuning example protocol): 80/20 split with
    # random_state=10, z-score with the global train mean/std, one-hot targets.
    xd, yd = load_digits(return_X_y=True)
    xtr, xte, ytr, yte = train_test_split(xd, yd, test_size=0.2, random_state=10, shuffle=True)
    mean, std = xtr.mean(), xtr.std()
    xtr, xte = (xtr - mean) / std, (xte - mean) / std
    ytr1 = np.eye(10)[ytr]
    c_d = np.sort(np.random.default_rng(8).choice(len(xtr), 500, replace=False))
    a_d = falkon(xtr, ytr1, xtr[c_d], sigma=10.0, lam=1e-7, maxiter=20, tol=1e-7)
    pred_d = gaussian(xte, xtr[c_d], 10.0) @ a_d
    err_d = float(np.mean(pred_d.argmax(1) != yte))

    # make_circles n=10 000, noise 0.1: 80/20 split, labels +-1.
    xc, yc = make_circles(n_samples=10000, noise=0.1, random_state=9)
    yc = 2.0 * yc - 1
    xctr, xcte, yctr, ycte = train_test_split(xc, yc, test_size=0.2, random_state=9)
    c_c = np.sort(np.random.default_rng(10).choice(len(xctr), 1000, replace=False))
    a_c = falkon(xctr, yctr, xctr[c_c], sigma=1.0, lam=1e-7, maxiter=20, tol=1e-7)
    pred_c = (gaussian(xcte, xctr[c_c], 1.0) @ a_c)[:, 0]
    err_c = float(np.mean(np.sign(pred_c) != ycte))
    print("reference FALKON: digits error %.4f, circles error %.4f" % (err_d, err_c))
    dump("falkon.json", {
        "small": {"x": tolist(x), "y": tolist(y), "centres": tolist(centres), "x_test": tolist(xt),
                  "sigma": 1.5, "lambda": 1e-5, "pred": tolist(pred_small[:, 0])},
        "digits": {"x_train": tolist(xtr), "y_train": tolist(ytr), "x_test": tolist(xte),
                   "y_test": tolist(yte), "centres": tolist(c_d), "sigma": 10.0, "lambda": 1e-7,
                   "pred": tolist(pred_d), "error": err_d},
        "circles": {"x_train": tolist(xctr), "y_train": tolist(yctr), "x_test": tolist(xcte),
                    "y_test": tolist(ycte), "centres": tolist(c_c), "sigma": 1.0, "lambda": 1e-7,
                    "pred": tolist(pred_c), "error": err_c},
    })


def rls_fixture():
    rng = np.random.default_rng(12)
    x = rng.normal(size=(150, 12))
    w = rng.normal(size=(12, 4))
    y = x @ w * np.array([1.0, 0.5, 3.0, 0.1]) + rng.normal(0, 0.3, (150, 4)) + np.array([2, -1, 0, 5])
    xt = rng.normal(size=(20, 12))
    out = {}
    for lam in (0.1, 1000.0):
        out[str(lam)] = tolist(rls_whitened(x, y, lam)(xt))
    dump("rls.json", {"x": tolist(x), "y": tolist(y), "x_test": tolist(xt), "pred": out})


if __name__ == "__main__":
    svm_cases()
    platt()
    rls_fixture()
    falkon_fixtures()
    grid()

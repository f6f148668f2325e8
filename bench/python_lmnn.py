#!/usr/bin/env python3
"""csd.LMNN against pylmnn and metric-learn on the same CSD descriptors and splits.

    pip install ./python pylmnn metric-learn six
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python3 bench/python_lmnn.py PIPELINE [--cache DIR] [--repeat 3]

Opens PIPELINE's build with csd.open (building what the cache lacks), takes X, y and the
pipeline's stratified splits (the train/test rows of its stored LMNN models), and fits on
each split's training rows, with the pipeline's learn.k / outdim / max_iter / mu:
- csd.LMNN;
- pylmnn 1.6.4 (the author's reference, L-BFGS, PCA init, tol 1e-5);
- metric-learn 0.7 LMNN with its defaults (n_neighbors 3, gradient descent, learn_rate
  1e-7, up to 1000 iterations, init "auto") and with matched settings (n_neighbors k,
  n_components outdim, max_iter, init "pca");
- no learning (Euclidean).
Prints per method the median fit wall / CPU time of the first split's fit over --repeat runs,
the mean ± std 1-NN test accuracy over the splits, and the ratios to csd.LMNN. Also checks
that csd.LMNN reproduces the stored model of split 0 bit for bit.
"""
import argparse
import sys
import time
import types
import warnings

import numpy as np
from sklearn.neighbors import KNeighborsClassifier

import csd

warnings.filterwarnings("ignore")


def load_pylmnn():
    # pylmnn's __init__ imports GPyOpt (for its own search, unused here).
    for name in ("GPyOpt", "GPyOpt.methods"):
        sys.modules.setdefault(name, types.ModuleType(name))
    sys.modules["GPyOpt.methods"].BayesianOptimization = None
    import pylmnn.lmnn
    from pylmnn import LargeMarginNearestNeighbor

    # pylmnn 1.6.4 hands scipy a 2-D x0, which scipy >= 1.11 rejects: flatten it.
    minimize = pylmnn.lmnn.minimize
    pylmnn.lmnn.minimize = lambda **kw: minimize(**{**kw, "x0": np.ravel(kw["x0"])})
    return LargeMarginNearestNeighbor


def load_metric_learn():
    import metric_learn
    import metric_learn._util as util

    # metric-learn 0.7 passes force_all_finite, which scikit-learn >= 1.8 calls
    # ensure_all_finite: rename it (no other change).
    def renamed(f):
        def call(*args, **kw):
            if "force_all_finite" in kw:
                kw["ensure_all_finite"] = kw.pop("force_all_finite")
            return f(*args, **kw)
        return call

    util.check_X_y = renamed(util.check_X_y)
    util.check_array = renamed(util.check_array)
    return metric_learn


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("pipeline")
    ap.add_argument("--cache")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip", default="", help="comma-separated methods to leave out")
    a = ap.parse_args()

    ds = csd.open(a.pipeline, cache=a.cache)
    import tomllib

    learn = {"k": 2, "outdim": 44, "max_iter": 100, "mu": 0.5}
    learn.update(tomllib.load(open(a.pipeline, "rb")).get("learn", {}))
    k, m, it, mu = learn["k"], min(learn["outdim"], ds.X.shape[1]), learn["max_iter"], learn["mu"]
    splits = [ds.lmnn(s) for s in range(ds.summary["learned"]["splits"])]
    X, y = ds.X, ds.y
    print(f"{a.pipeline}: {X.shape[0]} shapes x {X.shape[1]} dims, {len(ds.classes)} classes, "
          f"{len(splits)} splits, k={k} outdim={m} max_iter={it} mu={mu}")

    tr0 = splits[0]["train"]
    same = csd.LMNN(k, m, it, mu).fit(X[tr0], y[tr0]).components_
    print("csd.LMNN equals the build's stored model (split 0):",
          bool(np.array_equal(same, splits[0]["components"])))

    PyLMNN = load_pylmnn()
    metric_learn = load_metric_learn()

    methods = {
        "csd.LMNN": lambda: csd.LMNN(n_neighbors=k, n_components=m, max_iter=it, mu=mu),
        "pylmnn": lambda: PyLMNN(n_neighbors=k, n_components=m, max_iter=it, init="pca",
                                 tol=1e-5, random_state=0),
        "metric-learn (defaults)": lambda: metric_learn.LMNN(random_state=0),
        "metric-learn (matched)": lambda: metric_learn.LMNN(
            n_neighbors=k, n_components=m, max_iter=it, init="pca", random_state=0),
        "euclidean": None,
    }
    skip = set(filter(None, a.skip.split(",")))
    rows = []
    for name, make in methods.items():
        if name in skip:
            continue
        walls, cpus, accs = [], [], []
        for si, sp in enumerate(splits):
            tr, te = sp["train"], sp["test"]
            reps = a.repeat if si == 0 else 1
            for _ in range(reps if make else 0):
                t, c = time.perf_counter(), time.process_time()
                est = make().fit(X[tr], y[tr])
                if si == 0:
                    walls.append(time.perf_counter() - t)
                    cpus.append(time.process_time() - c)
            f = (lambda Z: Z) if make is None else est.transform
            knn = KNeighborsClassifier(n_neighbors=1).fit(f(X[tr]), y[tr])
            accs.append(float((knn.predict(f(X[te])) == y[te]).mean()))
        rows.append((name, np.median(walls) if walls else np.nan,
                     np.median(cpus) if cpus else np.nan, np.mean(accs), np.std(accs)))
        print(f"  {name:<24} fit {rows[-1][1]:8.3f} s wall {rows[-1][2]:8.3f} s cpu   "
              f"1-NN accuracy {rows[-1][3]:.4f} ± {rows[-1][4]:.4f}", flush=True)
    base = next(r for r in rows if r[0] == "csd.LMNN")
    print("\n| method | fit wall (s) | fit CPU (s) | wall / csd | CPU / csd | 1-NN accuracy |")
    print("|---|---|---|---|---|---|")
    for name, w, c, acc, sd in rows:
        fmt = lambda v, f: "" if np.isnan(v) else f(v)  # noqa: E731
        print(f"| {name} | {fmt(w, '{:.3f}'.format)} | {fmt(c, '{:.3f}'.format)} | "
              f"{fmt(w / base[1], '{:.1f}×'.format)} | {fmt(c / base[2], '{:.1f}×'.format)} | "
              f"{acc:.3f} ± {sd:.3f} |")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Side-by-side LMNN benchmark: the author's pylmnn (L-BFGS) on the inputs that
`cargo bench --bench lmnn_bench -- PIPELINE CACHE OUT` exported to OUT (csd.csv, labels.cla,
fit_rows.txt, csd_bench.json with the splits and csd's own timings).

    pip install pylmnn scikit-learn      # pylmnn 1.6.4
    python3 bench/lmnn_pylmnn.py OUT

Reports: one fit (same rows, k = 2, outdim 44, 100 iterations, PCA init) wall and CPU time,
and per-split 1-NN test accuracy with the same setting, next to csd's figures and the ratio.
"""
import json
import warnings
import sys
import time
import types

import numpy as np

warnings.filterwarnings("ignore", category=DeprecationWarning)

# pylmnn's package __init__ imports GPyOpt (for its own Bayesian search, not used here).
for name in ("GPyOpt", "GPyOpt.methods"):
    sys.modules.setdefault(name, types.ModuleType(name))
sys.modules["GPyOpt.methods"].BayesianOptimization = None
import pylmnn.lmnn  # noqa: E402
from pylmnn import LargeMarginNearestNeighbor  # noqa: E402
from sklearn.neighbors import KNeighborsClassifier  # noqa: E402

# pylmnn 1.6.4 hands scipy a 2-D x0, which scipy >= 1.11 rejects: flatten it (no other change).
_minimize = pylmnn.lmnn.minimize
pylmnn.lmnn.minimize = lambda **kw: _minimize(**{**kw, "x0": np.ravel(kw["x0"])})


def read_cla(path, n):
    lines = [l.split() for l in open(path) if l.strip()]
    labels = np.full(n, -1)
    i, cls = 2, 0
    while i < len(lines):
        count = int(lines[i][2])
        for j in range(count):
            labels[int(lines[i + 1 + j][0])] = cls
        i += 1 + count
        cls += 1
    return labels


def main():
    out = sys.argv[1]
    x = np.loadtxt(f"{out}/csd.csv", delimiter=",")
    y = read_cla(f"{out}/labels.cla", x.shape[0])
    ours = json.load(open(f"{out}/csd_bench.json"))
    rows = np.array([int(l) for l in open(f"{out}/fit_rows.txt")])
    fit = ours["fit"]

    def lmnn():
        return LargeMarginNearestNeighbor(
            n_neighbors=fit["k"], n_components=fit["outdim"], max_iter=fit["max_iter"],
            init="pca", tol=1e-5, random_state=0)

    walls, cpus, iters = [], [], None
    for _ in range(3):
        t, c = time.perf_counter(), time.process_time()
        m = lmnn().fit(x[rows], y[rows])
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        iters = m.n_iter_
    wall, cpu = float(np.median(walls)), float(np.median(cpus))

    accs = []
    for s in ours["splits"]:
        tr, te = np.array(s["train"]), np.array(s["test"])
        m = lmnn().fit(x[tr], y[tr])
        knn = KNeighborsClassifier(n_neighbors=1).fit(m.transform(x[tr]), y[tr])
        accs.append(float((knn.predict(m.transform(x[te])) == y[te]).mean()))

    ours_acc = ours["split_accuracy_fixed"]
    report = {
        "fit": {"rows": int(len(rows)), "cols": int(x.shape[1]), "pylmnn_iterations": int(iters),
                "pylmnn_wall_seconds": wall, "pylmnn_cpu_seconds": cpu,
                "csd_wall_seconds": fit["median_seconds"],
                "csd_cpu_seconds": fit.get("median_cpu_seconds"),
                "csd_iterations": fit["iterations"],
                "wall_ratio_pylmnn_over_csd": wall / fit["median_seconds"],
                "cpu_ratio_pylmnn_over_csd": cpu / fit["median_cpu_seconds"]
                if fit.get("median_cpu_seconds") else None},
        "accuracy": {"pylmnn_per_split": accs, "pylmnn_mean": float(np.mean(accs)),
                     "csd_per_split": ours_acc, "csd_mean": float(np.mean(ours_acc))},
    }
    json.dump(report, open(f"{out}/pylmnn_bench.json", "w"), indent=2)
    f = report["fit"]
    print(f"one fit {f['rows']}x{f['cols']} -> {fit['outdim']}, max_iter {fit['max_iter']}: "
          f"pylmnn {wall*1e3:.0f} ms wall / {cpu*1e3:.0f} ms cpu ({iters} it), "
          f"csd {fit['median_seconds']*1e3:.1f} ms wall / "
          f"{(fit.get('median_cpu_seconds') or float('nan'))*1e3:.1f} ms cpu "
          f"({fit['iterations']} it): ratio {f['wall_ratio_pylmnn_over_csd']:.1f}x wall, "
          f"{(f['cpu_ratio_pylmnn_over_csd'] or float('nan')):.1f}x cpu")
    print(f"1-NN test accuracy over {len(accs)} splits: pylmnn {np.mean(accs):.4f} {accs}, "
          f"csd {np.mean(ours_acc):.4f} {ours_acc}")


if __name__ == "__main__":
    main()

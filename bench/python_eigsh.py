#!/usr/bin/env python3
"""csd.eigenpairs against scipy's ARPACK eigsh on the same operator.

    pip install ./python
    RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
        python3 bench/python_eigsh.py MESH_OR_FOLDER... [--limit 10] [--k 100] [--kind robust]

Each mesh goes through the pipeline's mesh stage (csd.prepare_mesh) and csd.laplacian; then
the k smallest pairs of L φ = λ M φ come from csd.eigenpairs(L=L, M=M) (one shift, and the
default slices = 0) and from eigsh(L, k, M=M, sigma=-1e-5, which="LM"). Prints per mesh the
wall time of each, the ratio eigsh / csd and the largest |λ_csd − λ_eigsh| / max(λ_k, 1),
then the medians. One thread each (the environment variables above) compares one core with
one core.
"""
import argparse
import glob
import os
import time

import numpy as np
from scipy.sparse.linalg import eigsh

import csd


def meshes(paths, limit):
    out = []
    for p in paths:
        if os.path.isdir(p):
            out += sorted(f for e in ("obj", "off", "ply", "stl") for f in glob.glob(f"{p}/*.{e}"))
        else:
            out.append(p)
    return out[:limit]


def timed(f):
    t = time.perf_counter()
    r = f()
    return r, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--limit", type=int, default=10)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--kind", default="robust")
    a = ap.parse_args()
    rows = []
    for path in meshes(a.paths, a.limit):
        V, F = csd.read_mesh(path)
        V, F, _ = csd.prepare_mesh(V, F)
        L, M = csd.laplacian(V, F, kind=a.kind)
        (ev1, _), t1 = timed(lambda: csd.eigenpairs(L=L, M=M, k=a.k, slices=1))
        (ev0, _), t0 = timed(lambda: csd.eigenpairs(L=L, M=M, k=a.k))
        (ref, _), ta = timed(lambda: eigsh(L, k=a.k, M=M, sigma=-1e-5, which="LM"))
        ref = np.sort(ref)
        err = max(np.abs(ev1 - ref).max(), np.abs(ev0 - ref).max()) / max(ref[-1], 1.0)
        rows.append((t1, t0, ta, err))
        print(f"{os.path.basename(path)}: n={len(V)} csd {t1:.3f} s (one shift) {t0:.3f} s "
              f"(default) eigsh {ta:.3f} s ratio {ta / t1:.2f}x / {ta / t0:.2f}x "
              f"max rel diff {err:.1e}", flush=True)
    t1, t0, ta, err = (np.median([r[i] for r in rows]) for i in range(4))
    worst = max(r[3] for r in rows)
    print(f"\nmedian over {len(rows)} meshes, k = {a.k}: csd one shift {t1:.3f} s, csd default "
          f"{t0:.3f} s, eigsh {ta:.3f} s; eigsh / csd = {ta / t1:.2f}x (one shift), "
          f"{ta / t0:.2f}x (default); largest relative eigenvalue difference {worst:.1e}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Reference data for csd's point-cloud Laplacian (spectral::robust::point_cloud_laplacian).

Samples small seeded clouds (no two distances tie), runs the PyPI package
`robust-laplacian` (robust_laplacian.point_cloud_laplacian, Sharp & Crane 2020 section 5.7)
on each, and writes tests/data/robust/cloud_reference.json: per case its name, the
neighbourhood size, mollify factor, points, the upper triangle (i <= j) of the nonzero
entries of L and the diagonal of M. Floats are written with Python's repr, so the file holds
the exact doubles.

    python3 -m venv /work/venv-robust
    /work/venv-robust/bin/pip install robust-laplacian numpy scipy
    /work/venv-robust/bin/python bench/robust_cloud_reference.py [OUT]
"""
import json
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import robust_laplacian


def sphere(n, seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def torus(n, seed):
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 2 * np.pi, size=(2, n))
    R, r = 1.0, 0.35
    return np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], 1)


def patch(n, seed):
    # An open, curved sheet with a boundary: z = 0.3 sin(2x) cos(y) over a square.
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-1, 1, size=(2, n))
    return np.stack([x, y, 0.3 * np.sin(2 * x) * np.cos(y)], 1)


def blob(n, seed):
    # A bumpy, anisotropically scaled sphere far from the origin (large coordinates).
    p = sphere(n, seed)
    r = 1.0 + 0.15 * np.sin(3 * p[:, :1]) * np.cos(2 * p[:, 1:2])
    return (p * r) * np.array([2.0, 1.0, 0.6]) + np.array([100.0, -50.0, 20.0])


CASES = [
    ("sphere_300_k30", lambda: sphere(300, 1), 30, 1e-5),
    ("sphere_200_k10", lambda: sphere(200, 2), 10, 1e-5),
    ("torus_400_k30", lambda: torus(400, 3), 30, 1e-5),
    ("patch_250_k20", lambda: patch(250, 4), 20, 1e-5),
    ("blob_300_k30", lambda: blob(300, 5), 30, 1e-5),
    ("torus_300_k12_nomollify", lambda: torus(300, 6), 12, 0.0),
]


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "tests/data/robust/cloud_reference.json"
    cases = []
    for name, make, k, mollify in CASES:
        p = np.ascontiguousarray(make(), dtype=float)
        L, M = robust_laplacian.point_cloud_laplacian(p, mollify_factor=mollify, n_neighbors=k)
        L = L.tocoo()
        upper = sorted((int(i), int(j), float(v)) for i, j, v in zip(L.row, L.col, L.data) if i <= j)
        cases.append({
            "name": name,
            "neighbours": k,
            "mollify_factor": mollify,
            "points": p.tolist(),
            "L_upper": upper,
            "M": [float(x) for x in M.diagonal()],
        })
    doc = {
        "generator": "bench/robust_cloud_reference.py",
        "package": "robust-laplacian " + version("robust-laplacian"),
        "cases": cases,
    }
    out.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"wrote {out} ({len(cases)} cases)")


if __name__ == "__main__":
    main()

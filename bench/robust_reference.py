#!/usr/bin/env python3
"""Reference data for csd's robust Laplacian (src/spectral/robust.rs).

Builds small test meshes, runs the PyPI package `robust-laplacian`
(robust_laplacian.mesh_laplacian, geometry-central's buildTuftedLaplacian) on each, and
writes tests/data/robust/reference.json: per case its name, mollify factor, vertices,
faces, the upper triangle (i <= j) of the nonzero entries of L and the diagonal of M.
Floats are written with Python's repr (shortest round-trip form, at most 17 significant
digits), so the file holds the exact doubles.

    python3 -m venv /work/venv-robust
    /work/venv-robust/bin/pip install robust-laplacian numpy scipy
    /work/venv-robust/bin/python bench/robust_reference.py [OUT]

All meshes are seeded; rerunning gives the same file for the same package version.
"""
import json
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import robust_laplacian


def icosphere(levels):
    t = (1.0 + 5.0 ** 0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    v = [list(np.array(p, float) / np.linalg.norm(p)) for p in v]
    for _ in range(levels):
        mid = {}

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = np.array(v[a]) + np.array(v[b])
                v.append(list(p / np.linalg.norm(p)))
                mid[k] = len(v) - 1
            return mid[k]

        nf = []
        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(v, float), np.array(f, np.int64)


def grid(nx, ny):
    v = [[i / nx, j / ny, 0.0] for j in range(ny + 1) for i in range(nx + 1)]
    idx = lambda i, j: j * (nx + 1) + i
    f = []
    for j in range(ny):
        for i in range(nx):
            f += [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)],
                  [idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]]
    return np.array(v, float), np.array(f, np.int64)


def case_grid_bump():
    rng = np.random.default_rng(1)
    v, f = grid(8, 8)
    v[:, :2] += rng.uniform(-0.03, 0.03, size=(len(v), 2))
    v[:, 2] = 0.3 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    return v, f


def case_slivers():
    # Two rows of a strip far apart in x-offset and close in y: long needles and very obtuse
    # triangles (non-Delaunay), plus a point 1e-9 off an edge (mollification kicks in).
    rng = np.random.default_rng(2)
    rows = []
    for j in range(5):
        xs = np.arange(12) * 1.0 + (0.47 if j % 2 else 0.0) + rng.uniform(-0.02, 0.02, 12)
        ys = np.full(12, 0.05 * j) + rng.uniform(-0.004, 0.004, 12)
        rows.append(np.stack([xs, ys, 0.02 * np.sin(xs)], 1))
    v = np.concatenate(rows)
    # Near-degenerate: vertex 5 of row 1 placed 1e-9 above the segment of row 0, 5..6.
    a, b = v[5], v[6]
    v[12 + 5] = 0.5 * (a + b) + np.array([0.0, 1e-9, 0.0])
    f = []
    for j in range(4):
        for i in range(11):
            p, q, r, s = 12 * j + i, 12 * j + i + 1, 12 * (j + 1) + i, 12 * (j + 1) + i + 1
            f += [[p, q, r], [q, s, r]]
    return v, np.array(f, np.int64)


def case_needle_fan():
    # A fan of thin triangles around a hub: very small angles at the hub, obtuse elsewhere.
    rng = np.random.default_rng(3)
    n = 40
    ang = np.sort(rng.uniform(0, 0.4, n))
    ang[0] = 0.0
    rad = 1.0 + 0.3 * rng.uniform(size=n)
    v = [[0.0, 0.0, 0.0]] + [[r * np.cos(a), r * np.sin(a), 0.1 * a] for a, r in zip(ang, rad)]
    f = [[0, i, i + 1] for i in range(1, n)]
    return np.array(v, float), np.array(f, np.int64)


def case_fin():
    # A plane (6x6 grid) with two fins standing on grid lines (edges with three faces), the
    # fins' rows sheared by half a step and low, so their triangles are obtuse opposite the
    # attachment edges (the Delaunay flips there depend on the radial gluing order).
    v, f = grid(5, 5)
    v = list(map(list, v))
    f = list(map(list, f))

    def fin(line, heights, tilt):
        a = line
        for h in heights:
            b = []
            for i in range(len(a) - 1):
                step = np.array(v[a[i + 1]]) - np.array(v[a[i]])
                p = np.array(v[a[i]]) + 0.5 * step + np.array([tilt[0] * h, tilt[1] * h, h])
                v.append(list(p))
                b.append(len(v) - 1)
            for i in range(len(a) - 1):
                f.append([a[i], a[i + 1], b[i]])
            for i in range(len(a) - 2):
                f.append([a[i + 1], b[i + 1], b[i]])
            a = b

    # Grid vertex (i, j) has index 6 j + i; the diagonals run (i, j) -> (i+1, j+1), so the
    # rows j = 2 and the columns i = 3 consist of grid edges.
    fin([6 * 2 + i for i in range(0, 6)], [0.03, 0.05], (0.0, 0.0))
    fin([6 * j + 3 for j in range(0, 5)], [0.04], (0.4, 0.1))
    return np.array(v, float), np.array(f, np.int64)


def case_book():
    # Five pages of different widths, angles and tesselations sharing the spine (0,0,0)-(0,0,1).
    v = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]
    f = []
    for k, (deg, w) in enumerate([(0, 1.0), (50, 0.7), (130, 1.3), (200, 0.9), (290, 0.6)]):
        a = np.radians(deg)
        d = np.array([np.cos(a), np.sin(a), 0.0])
        base = len(v)
        v += [list(w * d + [0, 0, z + 0.1 * k]) for z in (0.0, 1.0, 2.0)]
        v += [list(2 * w * d + [0, 0, z]) for z in (0.0, 1.0, 2.0)]
        o = [base, base + 1, base + 2]
        far = [base + 3, base + 4, base + 5]
        for z in range(2):
            f += [[z, o[z], o[z + 1]] if k % 2 == 0 else [o[z], z, o[z + 1]],
                  [z, o[z + 1], z + 1],
                  [o[z], far[z], far[z + 1]], [o[z], far[z + 1], o[z + 1]]]
    return np.array(v, float), np.array(f, np.int64)


def case_flipped():
    rng = np.random.default_rng(4)
    v, f = icosphere(2)
    v = v * (1.0 + 0.08 * np.sin(5 * v[:, :1]) * np.cos(3 * v[:, 1:2]))
    flip = rng.uniform(size=len(f)) < 0.35
    f[flip] = f[flip][:, ::-1]
    return v, f


def case_noisy():
    rng = np.random.default_rng(5)
    v, f = icosphere(2)
    v = v + rng.normal(scale=0.06, size=v.shape)
    return v, f


def case_soup():
    # Random triangles on 30 random points: many edges with 2-4 faces in random radial
    # orders, non-manifold vertices, inconsistent orientation.
    rng = np.random.default_rng(6)
    p = rng.uniform(-1, 1, size=(30, 3))
    f = set()
    while len(f) < 70:
        t = tuple(rng.choice(30, 3, replace=False))
        if tuple(sorted(t)) not in {tuple(sorted(x)) for x in f}:
            f.add(t)
    f = np.array(sorted(f), np.int64)
    used = np.unique(f)
    remap = -np.ones(30, np.int64)
    remap[used] = np.arange(len(used))
    return p[used], remap[f]


def case_bowtie():
    # Two cones meeting at one vertex (non-manifold vertex), open boundaries.
    v = [[0.0, 0.0, 0.0]]
    f = []
    for side, z in ((0, 1.0), (1, -1.0)):
        base = len(v)
        k = 7 if side == 0 else 5
        for i in range(k):
            a = 2 * np.pi * i / k + 0.3 * side
            v.append([np.cos(a), np.sin(a) * (1.0 + 0.4 * side), z])
        for i in range(k):
            f.append([0, base + i, base + (i + 1) % k])
    return np.array(v, float), np.array(f, np.int64)


CASES = [
    ("icosphere", lambda: icosphere(2), 1e-5),
    ("icosphere_no_mollify", lambda: icosphere(1), 0.0),
    ("grid_bump", case_grid_bump, 1e-5),
    ("slivers", case_slivers, 1e-5),
    ("slivers_mollify_1e-2", case_slivers, 1e-2),
    ("needle_fan", case_needle_fan, 1e-5),
    ("fin", case_fin, 1e-5),
    ("book", case_book, 1e-5),
    ("flipped_orientation", case_flipped, 1e-5),
    ("noisy", case_noisy, 1e-5),
    ("soup", case_soup, 1e-5),
    ("bowtie", case_bowtie, 1e-5),
]


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "tests/data/robust/reference.json"
    cases = []
    for name, build, eps in CASES:
        v, f = build()
        v = np.ascontiguousarray(v, dtype=np.float64)
        f = np.ascontiguousarray(f, dtype=np.int64)
        L, M = robust_laplacian.mesh_laplacian(v, f, mollify_factor=eps)
        L = L.tocoo()
        L.sum_duplicates()
        ent = sorted((int(i), int(j), float(x)) for i, j, x in zip(L.row, L.col, L.data) if i <= j)
        cases.append({
            "name": name,
            "mollify_factor": eps,
            "vertices": [[float(x) for x in p] for p in v],
            "faces": [[int(x) for x in t] for t in f],
            "L_upper": [list(e) for e in ent],
            "M": [float(x) for x in M.diagonal()],
        })
        print(f"{name}: {len(v)} vertices, {len(f)} faces, {len(ent)} upper entries")
    doc = {
        "generator": "bench/robust_reference.py",
        "package": f"robust-laplacian {version('robust-laplacian')}",
        "cases": cases,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(doc, separators=(",", ":"))
    # One case per line keeps diffs readable.
    text = text.replace(',{"name"', ',\n{"name"')
    out.write_text(text + "\n")
    print(f"wrote {out} ({len(text)} bytes)")


if __name__ == "__main__":
    main()

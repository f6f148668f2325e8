#!/usr/bin/env python3
"""Random samples of each mesh, and the mesh their own connectivity on the surface gives.

For a folder of OBJ meshes, writes per mesh an area-uniform sample of N points (N drawn
from --points, seeded per file) twice: as an .xyz cloud (CLOUD_DIR) and as an OBJ mesh on
exactly those points (MESH_DIR) whose triangles are the restricted Delaunay triangulation
of the samples on the source surface (Edelsbrunner & Shah 1994): the source is midpoint-
subdivided --levels times, every fine vertex labelled by its nearest sample, and every fine
triangle whose corners carry three labels gives the triangle of those samples. Both get
the .cla copied.

What it measures: how well the best triangulation of a random sample can do. Built with
`csd build`, the mesh folder is what any point-cloud operator on those samples could hope
for (the surface's own connectivity, the mesh operator); the cloud folder is what csd does
on them. The gap between the source meshes and the mesh folder is the sampling's own, no
operator's (bench/README.md, "Stop 38").

    python3 bench/rdt_oracle.py ../shared/data/humans CLOUD_DIR MESH_DIR [--points 4000-9000]
        [--seed 0] [--levels 4] [--part I/N]

needs numpy and scipy.
"""
import argparse
import os
import shutil

import numpy as np
from scipy.spatial import cKDTree


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return np.array(v), np.array(f, dtype=np.int64)


def subdivide(v, f):
    """One midpoint subdivision (each triangle into four)."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mid = len(v) + inv.reshape(3, -1).T  # per face: midpoints of edges 01, 12, 20
    nv = np.concatenate([v, 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])])
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
    nf = np.concatenate(
        [
            np.stack([a, ab, ca], 1),
            np.stack([ab, b, bc], 1),
            np.stack([ca, bc, c], 1),
            np.stack([ab, bc, ca], 1),
        ]
    )
    return nv, nf


def sample(v, f, n, rng):
    p, q, r = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(q - p, r - p), axis=1)
    t = rng.choice(len(f), size=n, p=area / area.sum())
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    return p[t] + u[:, None] * (q[t] - p[t]) + w[:, None] * (r[t] - p[t])


def restricted_delaunay(v, f, pts, levels):
    for _ in range(levels):
        v, f = subdivide(v, f)
    _, label = cKDTree(pts).query(v)
    lf = label[f]
    three = (lf[:, 0] != lf[:, 1]) & (lf[:, 1] != lf[:, 2]) & (lf[:, 2] != lf[:, 0])
    tris = lf[three]
    key = np.sort(tris, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    return tris[np.sort(first)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("cloud_dir")
    ap.add_argument("mesh_dir")
    ap.add_argument("--points", default="4000-9000")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--levels", type=int, default=4)
    ap.add_argument("--part", default="0/1", help="I/N: only every N-th file from the I-th")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.points.split("-"))
    os.makedirs(a.cloud_dir, exist_ok=True)
    os.makedirs(a.mesh_dir, exist_ok=True)
    names = sorted(x for x in os.listdir(a.src) if x.endswith(".obj"))
    part, parts = (int(x) for x in a.part.split("/"))
    for idx, name in enumerate(names):
        if idx % parts != part:
            continue
        rng = np.random.default_rng([a.seed, idx])
        v, f = read_obj(os.path.join(a.src, name))
        n = int(rng.integers(lo, hi + 1))
        pts = sample(v, f, n, rng)
        tris = restricted_delaunay(v, f, pts, a.levels)
        stem = name[:-4]
        np.savetxt(os.path.join(a.cloud_dir, stem + ".xyz"), pts, fmt="%.9g")
        with open(os.path.join(a.mesh_dir, stem + ".obj"), "w") as fh:
            fh.write("".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in pts))
            fh.write("".join(f"f {p + 1} {q + 1} {r + 1}\n" for p, q, r in tris))
    for x in os.listdir(a.src):
        if x.endswith(".cla"):
            shutil.copy(os.path.join(a.src, x), a.cloud_dir)
            shutil.copy(os.path.join(a.src, x), a.mesh_dir)


if __name__ == "__main__":
    main()

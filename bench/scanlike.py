#!/usr/bin/env python3
"""Rough scan-like closed surfaces for the eigensolver benchmarks (issue #24).

A subdivided icosahedron, warped so that the sampling is uneven (vertices pulled towards
one side by a smooth density), shaped into a bumpy head-sized blob and given radial
noise of a tenth of the edge length. Compact shapes like this (a head, a bunny) are
what makes fill-reducing orderings work hard: their separators grow like sqrt(n),
unlike the thin limbs of a body.

    python bench/scanlike.py LEVEL OUT.obj [--seed S]
    python bench/scanlike.py 0 OUT.obj --points N     # any size (needs scipy)

Vertices: 10 * 4**LEVEL + 2 (5: 10k, 6: 41k, 7: 164k, 8: 655k); with --points, N: the
sphere is then the convex hull of N Fibonacci-spiral points instead of an icosphere.
"""
import argparse

import numpy as np


def icosphere(level):
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = np.array(v, dtype=float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array(f, dtype=np.int64)
    for _ in range(level):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        mid = v[uniq[:, 0]] + v[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        base = len(v)
        v = np.concatenate([v, mid])
        nf = len(f)
        a, b, c = (inv[i * nf:(i + 1) * nf] + base for i in range(3))
        f = np.concatenate([
            np.stack([f[:, 0], a, c], 1), np.stack([a, f[:, 1], b], 1),
            np.stack([c, b, f[:, 2]], 1), np.stack([a, b, c], 1)])
    return v, f


def fibonacci_sphere(n):
    """The convex hull of n points on a Fibonacci spiral: a sphere of n vertices, any n."""
    from scipy.spatial import ConvexHull

    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5 ** 0.5) * i
    r = np.sqrt(1.0 - z * z)
    v = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
    f = ConvexHull(v).simplices.astype(np.int64)
    # Outward winding: the hull's facets come in either orientation.
    n_out = np.einsum("ij,ij->i", np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), v[f[:, 0]])
    f[n_out < 0] = f[n_out < 0][:, [0, 2, 1]]
    return v, f


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("level", type=int)
    p.add_argument("out")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--points", type=int, default=0, help="vertices (ignores LEVEL)")
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    v, f = fibonacci_sphere(a.points) if a.points > 0 else icosphere(a.level)
    # Uneven sampling: pull points towards +x (density ~3:1 across the surface).
    v = v + 0.45 * np.array([1.0, 0.3, 0.0]) * (1 - v[:, :1] ** 2)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    # Head-like shape: an ellipsoid with a few smooth bumps.
    r = 1.0
    for _ in range(12):
        c = rng.normal(size=3)
        c /= np.linalg.norm(c)
        r = r + rng.uniform(-0.15, 0.25) * np.exp(-8.0 * np.sum((v - c) ** 2, 1))
    edge = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    r = r + 0.1 * edge * rng.standard_normal(len(v))
    x = v * r[:, None] * np.array([0.09, 0.11, 0.12])
    with open(a.out, "w") as out:
        out.write("".join(f"v {p[0]:.7f} {p[1]:.7f} {p[2]:.7f}\n" for p in x))
        out.write("".join(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n" for t in f))
    print(f"{a.out}: {len(x)} vertices, {len(f)} faces")


if __name__ == "__main__":
    main()

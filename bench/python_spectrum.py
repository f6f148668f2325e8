#!/usr/bin/env python3
"""The Python stack's `csd spectrum`: one file's k smallest eigenvalues of the robust
Laplacian, robust-laplacian + scipy eigsh (shift-invert, sigma = -1e-5), as a user would run
it, for whole-process comparisons with `csd spectrum FILE --k K` (/usr/bin/time -v).

    /work/venv-robust/bin/python bench/python_spectrum.py MESH.obj|CLOUD.xyz [--k 100]

An .obj is read as a mesh (v and triangle f lines; mesh_laplacian), an .xyz as a point cloud
(first three columns; point_cloud_laplacian with n_neighbors = 30). Prints the times of the
operator and of eigsh, and λ1 at unit area.
"""
import argparse
import time

import numpy as np
import robust_laplacian
from scipy.sparse.linalg import eigsh


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append(line.split()[1:4])
            elif line.startswith("f "):
                f.append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    return np.array(v, float), np.array(f, np.int64)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("path")
    ap.add_argument("--k", type=int, default=100)
    a = ap.parse_args()
    t = time.perf_counter()
    if a.path.endswith(".obj"):
        v, f = read_obj(a.path)
        L, M = robust_laplacian.mesh_laplacian(v, f)
    else:
        v = np.loadtxt(a.path, usecols=(0, 1, 2))
        L, M = robust_laplacian.point_cloud_laplacian(v, n_neighbors=30)
    t_op = time.perf_counter() - t
    t = time.perf_counter()
    vals = eigsh(L, a.k, M=M, sigma=-1e-5, which="LM", return_eigenvectors=False)
    t_eig = time.perf_counter() - t
    vals = np.sort(vals)
    area = M.diagonal().sum()
    print(f"{len(v)} vertices: operator {t_op:.2f} s, eigsh {t_eig:.2f} s, "
          f"lambda_1 at unit area {vals[1] * area:.6g}")


if __name__ == "__main__":
    main()

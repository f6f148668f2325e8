#!/usr/bin/env python3
"""Reference timing for `csd bench`: scipy's ARPACK shift-invert eigsh on the same meshes.

For each OBJ mesh: the cotangent stiffness A (A_ij = -(cot a_ij + cot b_ij)/2, rows summing
to zero) and lumped mass B (a third of the incident triangle areas), as csd assembles them
(PAPER.md §1), then eigsh(A, k, M=B, sigma=-1e-5) timed in wall and CPU seconds. With
--csd-json (the output of `csd bench --json` on the same files) the eigenvalues are compared
with csd's, relative to max(|λ|, λ_1), and csd's eigen-stage time is shown beside.

Usage: python3 bench/eigsh.py MESH_OR_FOLDER... [--k 100] [--scale 1] [--limit N]
                              [--csd-json bench.json] [--rtol 1e-6]
A benchmark reference only; not part of csd.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh


def read_obj(path):
    vs, fs = [], []
    with open(path) as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                vs.append([float(x) for x in t[1:4]])
            elif t[0] == "f":
                idx = [int(x.split("/")[0]) - 1 for x in t[1:]]
                for w in range(1, len(idx) - 1):
                    fs.append([idx[0], idx[w], idx[w + 1]])
    return np.array(vs, dtype=np.float64), np.array(fs, dtype=np.int64)


def laplacian(v, f):
    n = len(v)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    dbl = 2.0 * area  # |(p-o) x (q-o)| for any corner o of the triangle

    def cot(o, p, q):
        return np.einsum("ij,ij->i", p - o, q - o) / dbl

    # Corner at 0 is opposite edge (1,2), etc.
    rows, cols, vals = [], [], []
    for (o, i, j) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        w = -0.5 * cot(v[f[:, o]], v[f[:, i]], v[f[:, j]])
        rows += [f[:, i], f[:, j]]
        cols += [f[:, j], f[:, i]]
        vals += [w, w]
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    off = sp.csc_matrix((vals, (rows, cols)), shape=(n, n))
    diag = -np.asarray(off.sum(axis=1)).ravel()
    stiff = (off + sp.diags(diag)).tocsc()
    mass = np.zeros(n)
    for k in range(3):
        np.add.at(mass, f[:, k], area / 3.0)
    return stiff, sp.diags(mass).tocsc()


def meshes(paths):
    out = []
    for p in paths:
        if os.path.isdir(p):
            out += sorted(os.path.join(p, x) for x in os.listdir(p) if x.endswith(".obj"))
        else:
            out.append(p)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--sigma", type=float, default=-1e-5)
    ap.add_argument("--limit", type=int)
    ap.add_argument("--csd-json", help="output of `csd bench --json` on the same meshes")
    ap.add_argument("--rtol", type=float, default=1e-6)
    args = ap.parse_args()

    csd = {}
    if args.csd_json:
        with open(args.csd_json) as f:
            for s in json.load(f)["shapes"]:
                csd[os.path.splitext(os.path.basename(s["path"]))[0]] = s
    files = meshes(args.paths)[: args.limit]
    print(f"{'mesh':<12} {'n':>7} {'eigsh wall':>10} {'eigsh cpu':>10} {'csd eigen':>10} "
          f"{'csd cpu':>8} {'ratio':>7} {'cpu ratio':>9} {'max rel diff':>12}")
    walls, cpus, ratios, cpu_ratios, worst = [], [], [], [], 0.0
    for path in files:
        v, f = read_obj(path)
        v *= args.scale
        A, B = laplacian(v, f)
        t0, c0 = time.perf_counter(), time.process_time()
        vals = eigsh(A, k=args.k, M=B, sigma=args.sigma, which="LM",
                     return_eigenvectors=True)[0]
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        vals = np.sort(vals)
        walls.append(wall)
        cpus.append(cpu)
        stem = os.path.splitext(os.path.basename(path))[0]
        line = f"{stem:<12} {len(v):>7} {wall:>10.3f} {cpu:>10.3f}"
        if stem in csd:
            mine = np.array(csd[stem]["eigenvalues"])
            if len(mine) != len(vals):
                sys.exit(f"{path}: csd has {len(mine)} eigenvalues, eigsh {len(vals)}")
            floor = abs(vals[1]) if len(vals) > 1 else 1.0
            rel = np.abs(mine - vals) / np.maximum(np.abs(vals), floor)
            worst = max(worst, rel.max())
            ratio = wall / csd[stem]["eigen"]
            ratios.append(ratio)
            ccpu = csd[stem].get("eigen_cpu") or float("nan")
            cpu_ratios.append(cpu / ccpu)
            flag = "" if rel.max() <= args.rtol else "  ABOVE RTOL"
            line += (f" {csd[stem]['eigen']:>10.3f} {ccpu:>8.3f} {ratio:>7.1f} {cpu / ccpu:>9.1f}"
                     f" {rel.max():>12.2e}{flag}")
        print(line, flush=True)
    print(f"median eigsh wall {np.median(walls):.3f} s, cpu {np.median(cpus):.3f} s over "
          f"{len(walls)} meshes")
    if ratios:
        print(f"median ratio eigsh / csd eigen: wall {np.median(ratios):.1f}, cpu "
              f"{np.median(cpu_ratios):.1f}; worst relative "
              f"eigenvalue difference {worst:.2e} (rtol {args.rtol:g})")
        if worst > args.rtol:
            sys.exit(1)


if __name__ == "__main__":
    main()

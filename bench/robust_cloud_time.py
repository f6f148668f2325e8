#!/usr/bin/env python3
"""Times robust-laplacian's point_cloud_laplacian (Sharp & Crane 2020, section 5.7) on
clouds, as `bench/cloud_stage.rs` times csd's point-cloud stage and operator: the median over
the files of the CPU time of one call (reading the file not counted), 30 neighbours.

    /work/venv-robust/bin/python bench/robust_cloud_time.py /tmp/c10k/000*.xyz

The package is single-threaded C++; the thread variables below keep numpy's BLAS on one
core too, so the figure is one core's.
"""
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import statistics
import sys
import time

import numpy as np
import robust_laplacian


def main(files):
    cpu, wall, n = [], [], 0
    for f in files:
        points = np.loadtxt(f, usecols=(0, 1, 2))
        n = len(points)
        w, c = time.perf_counter(), time.process_time()
        L, M = robust_laplacian.point_cloud_laplacian(points, n_neighbors=30)
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    print(f"{len(files)} files of ~{n} points; median seconds:")
    print(f"  point_cloud_laplacian  CPU {statistics.median(cpu):.4f}  wall {statistics.median(wall):.4f}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: robust_cloud_time.py FILES...")
    main(sys.argv[1:])

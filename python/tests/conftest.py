"""Shared fixtures: small meshes made here, the csd CLI (CSD_BIN, or the repository's
release build) and a tiny procedural dataset built once per session by the CLI."""
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import csd

REPO = Path(__file__).resolve().parents[2]


def torus(nu=40, nv=20, R=1.0, r=0.4):
    """A closed, slightly irregular torus: nu·nv vertices, 2·nu·nv triangles."""
    u = 2 * np.pi * np.arange(nu) / nu
    v = 2 * np.pi * np.arange(nv) / nv
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rr = r * (1 + 0.15 * np.cos(3 * uu))  # breaks the rotational symmetry
    V = np.stack(
        [(R + rr * np.cos(vv)) * np.cos(uu), (R + rr * np.cos(vv)) * np.sin(uu), rr * np.sin(vv)],
        axis=-1,
    ).reshape(-1, 3)
    idx = lambda i, j: (i % nu) * nv + (j % nv)  # noqa: E731
    F = []
    for i in range(nu):
        for j in range(nv):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            F += [[a, b, c], [a, c, d]]
    return V, np.asarray(F, dtype=np.int64)


def sphere_cloud(n=3000, seed=0):
    """n points drawn uniformly on the unit sphere (area 4π, λ₁ = λ₂ = λ₃ = 2)."""
    P = np.random.default_rng(seed).normal(size=(n, 3))
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def sample_surface(V, F, n, seed):
    """n points drawn area-uniformly on the triangles (V, F)."""
    rng = np.random.default_rng(seed)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    t = rng.choice(len(F), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    out = u + v > 1
    u[out], v[out] = 1 - u[out], 1 - v[out]
    return a[t] + u[:, None] * (b[t] - a[t]) + v[:, None] * (c[t] - a[t])


def write_xyz(path, P):
    np.savetxt(path, P, fmt="%.17g")  # round-trips every float64
    return path


def write_ply_points(path, P):
    """An ascii PLY with only `element vertex`: a point cloud."""
    with open(path, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(P)}\n")
        f.write("property double x\nproperty double y\nproperty double z\nend_header\n")
        for p in P:
            f.write("%.17g %.17g %.17g\n" % tuple(p))
    return path


def write_obj(path, V, F):
    with open(path, "w") as f:
        for p in V:
            f.write("v %.17g %.17g %.17g\n" % tuple(p))
        for t in F:
            f.write("f %d %d %d\n" % tuple(t + 1))
    return path


def cotan_reference(V, F):
    """The cotangent stiffness and lumped mass, written out in numpy (PAPER.md §1)."""
    n = len(V)
    A = np.zeros((n, n))
    mass = np.zeros(n)
    for t in F:
        for c in range(3):
            i, j, o = t[(c + 1) % 3], t[(c + 2) % 3], t[c]
            e1, e2 = V[i] - V[o], V[j] - V[o]
            cot = e1 @ e2 / np.linalg.norm(np.cross(e1, e2))
            A[i, j] -= cot / 2
            A[j, i] -= cot / 2
        area = np.linalg.norm(np.cross(V[t[1]] - V[t[0]], V[t[2]] - V[t[0]])) / 2
        mass[t] += area / 3
    A[np.diag_indices(n)] = -A.sum(axis=1)
    return A, mass


@pytest.fixture(scope="session")
def csd_bin():
    b = os.environ.get("CSD_BIN") or shutil.which("csd")
    if not b:
        cand = REPO / "target" / "release" / "csd"
        b = str(cand) if cand.is_file() else None
    if not b:
        pytest.skip("the csd CLI is not built (set CSD_BIN or run cargo build --release)")
    return b


def run_cli(csd_bin, *args, check=True):
    p = subprocess.run([csd_bin, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"csd {' '.join(map(str, args))} failed: {p.stderr}")
    return p


TINY = """name = "tiny"
[dataset]
meshes = "data"
labels = "data/demo.cla"
[dataset.generate]
classes = 3
per_class = 5
resolution = 32
seed = 5
[eigen]
k = 24
[learn]
k = 2
outdim = 12
max_iter = 30
[eval]
train_ratio = 0.5
splits = 2
knn = 1
"""


@pytest.fixture(scope="session")
def tiny(tmp_path_factory, csd_bin):
    """A tiny generated dataset built by the CLI: (pipeline path, cache path, CLI summary)."""
    d = tmp_path_factory.mktemp("tiny")
    pipeline = d / "tiny.toml"
    pipeline.write_text(TINY)
    cache = d / "cache"
    p = run_cli(csd_bin, "build", pipeline, "--cache", cache, "--out", d / "out", "--json", "--quiet")
    return pipeline, cache, json.loads(p.stdout)


@pytest.fixture(scope="session")
def tiny_clouds(tmp_path_factory, csd_bin, tiny):
    """The tiny dataset as point clouds (1,500 points per body, .xyz and vertex-only .ply in
    turn) built by the CLI: (pipeline path, cache path, CLI summary)."""
    data = tiny[0].parent / "data"
    d = tmp_path_factory.mktemp("tiny_clouds")
    (d / "clouds").mkdir()
    shutil.copy(data / "demo.cla", d / "clouds" / "demo.cla")
    for i, f in enumerate(sorted(data.glob("*.obj"))):
        V, F = csd.read_mesh(f)
        P = sample_surface(V, F, 1500, seed=i)
        if i % 2:
            write_ply_points(d / "clouds" / f"{f.stem}.ply", P)
        else:
            write_xyz(d / "clouds" / f"{f.stem}.xyz", P)
    text = TINY.replace('meshes = "data"', 'meshes = "clouds"')
    text = text.replace('labels = "data/demo.cla"', 'labels = "clouds/demo.cla"')
    text = text.split("[dataset.generate]")[0] + "[eigen]" + text.split("[eigen]")[1]
    pipeline = d / "tiny_clouds.toml"
    pipeline.write_text(text)
    cache = d / "cache"
    p = run_cli(csd_bin, "build", pipeline, "--cache", cache, "--out", d / "out", "--json", "--quiet")
    return pipeline, cache, json.loads(p.stdout)

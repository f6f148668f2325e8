"""Point clouds: reading them, their operator, the point-cloud stage, and a cloud dataset built
by the CLI, whose stored clouds, eigenpairs and descriptors Python reproduces exactly."""
import inspect
import json

import numpy as np
import pytest
import scipy.sparse as sp

import csd
from conftest import run_cli, sphere_cloud, write_ply_points, write_xyz


def test_read_mesh_of_cloud_files(tmp_path):
    P = sphere_cloud(200)
    for path in (write_xyz(tmp_path / "s.xyz", P), write_ply_points(tmp_path / "s.ply", P)):
        V, F = csd.read_mesh(path)
        assert V.dtype == np.float64 and F.dtype == np.int64
        assert F.shape == (0, 3), path
        np.testing.assert_array_equal(V, P)
    obj = tmp_path / "s.obj"  # an OBJ with vertices only is a cloud too
    obj.write_text("".join("v %.17g %.17g %.17g\n" % tuple(p) for p in P))
    V, F = csd.read_mesh(obj)
    assert F.shape == (0, 3)
    np.testing.assert_array_equal(V, P)


def test_cloud_laplacian_of_a_unit_sphere():
    P = sphere_cloud(3000)
    L, M = csd.laplacian(P)
    n = len(P)
    assert L.shape == M.shape == (n, n)
    assert abs(L - L.T).max() == 0
    np.testing.assert_allclose(np.asarray(L.sum(axis=1)).ravel(), 0, atol=1e-10)
    off = L - sp.diags(L.diagonal())
    assert off.max() <= 0 and off.nnz > 5 * n  # non-negative weights, about 6 neighbours each
    assert abs(M - sp.diags(M.diagonal())).max() == 0 and M.diagonal().min() > 0
    area = M.diagonal().sum()
    assert abs(area / (4 * np.pi) - 1) < 0.03, area
    evals, _ = csd.eigenpairs(L=L, M=M, k=5)
    assert abs(evals[0]) < 1e-8
    # The sphere's first non-zero eigenvalue, 2, three times over (the star operator; the
    # reference's is some 5% low).
    np.testing.assert_allclose(evals[1:4], 2.0, rtol=0.02)
    ref = csd.eigenpairs(P, k=5, operator="reference")[0]
    assert (ref[1:4] < 2.0 * 0.98).all(), ref
    assert evals[4] > 4.5  # the next one is 6
    # The same operator however the missing faces are written, and from eigenpairs.
    for other in (csd.laplacian(P, None), csd.laplacian(P, np.empty((0, 3), dtype=np.int64))):
        assert abs(other[0] - L).max() == 0 and abs(other[1] - M).max() == 0
    direct = csd.eigenpairs(P, k=5)
    np.testing.assert_array_equal(direct[0], evals)
    np.testing.assert_array_equal(csd.eigenpairs(P, None, k=5)[0], evals)


def test_neighbors_sets_the_cloud_operator_and_not_a_meshs():
    P = sphere_cloud(1500, seed=1)
    L30, _ = csd.laplacian(P)
    L12, M12 = csd.laplacian(P, neighbors=12)
    assert abs(L30 - csd.laplacian(P, neighbors=30)[0]).max() == 0
    assert abs(L12 - L30).max() > 1e-3
    e12 = csd.eigenpairs(P, k=5, neighbors=12)[0]
    np.testing.assert_array_equal(e12, csd.eigenpairs(L=L12, M=M12, k=5)[0])
    # kind chooses between the reference operator and the cotangent one of the same union;
    # the star operator has no kinds.
    assert abs(csd.laplacian(P, kind="cotan")[0] - L30).max() == 0
    ref, _ = csd.laplacian(P, operator="reference")
    cot, _ = csd.laplacian(P, kind="cotan", operator="reference")
    assert abs(ref - L30).max() > 1e-3 and abs(cot - ref).max() > 0
    np.testing.assert_allclose(np.asarray(cot.sum(axis=1)).ravel(), 0, atol=1e-10)
    # "cells": the stars' stiffness, another mass that still adds up to the sphere's area.
    cells, mass = csd.laplacian(P, operator="cells")
    assert abs(cells - L30).max() == 0
    assert abs(mass - csd.laplacian(P)[1]).max() > 1e-6
    assert abs(mass.diagonal().sum() / (4 * np.pi) - 1) < 0.03
    with pytest.raises(ValueError, match="operator must be"):
        csd.laplacian(P, operator="robust")


def test_the_cloud_defaults_are_the_pipelines():
    d = {
        "neighbors": csd._csd.DEFAULT_NEIGHBORS,
        "denoise": csd._csd.DEFAULT_DENOISE,
        "max_points": csd._csd.DEFAULT_MAX_POINTS,
    }
    for f in (csd.prepare_points, csd.laplacian, csd.eigenpairs):
        params = inspect.signature(f).parameters
        for name, value in d.items():
            if name in params:
                assert params[name].default == value, (f.__name__, name)
    assert inspect.signature(csd.prepare_points).parameters["components"].default == "largest"


def test_denoise_auto_keeps_the_projection_of_a_noisy_cloud_only():
    rng = np.random.default_rng(9)
    P = sphere_cloud(3000, seed=4)
    noisy = P + rng.normal(scale=0.01, size=P.shape)
    Q_auto, notes = csd.prepare_points(noisy)
    assert "noise found" in " ".join(notes) and "no noise found" not in " ".join(notes), notes
    np.testing.assert_array_equal(Q_auto, csd.prepare_points(noisy, denoise=1)[0])
    assert abs(np.linalg.norm(Q_auto, axis=1) - 1).std() < 0.5 * abs(np.linalg.norm(noisy, axis=1) - 1).std()
    with pytest.raises(ValueError, match='denoise expected "auto" or a number of passes, got "some"'):
        csd.prepare_points(noisy, denoise="some")


def test_prepare_points_drops_a_far_outlier_and_merges_a_duplicate():
    P = sphere_cloud(2000, seed=2)
    X = np.vstack([P[:500], [[40.0, -30.0, 25.0]], P[500:], P[7:8]])
    Q, notes = csd.prepare_points(X, denoise=0)
    np.testing.assert_array_equal(Q, P)  # without denoising the other points stay as they are
    text = " ".join(notes)
    assert "merged 1 duplicate" in text and "1 outlier cluster" in text, notes
    # All points kept: only the duplicate goes.
    Q_all, _ = csd.prepare_points(X, denoise=0, components="all")
    assert len(Q_all) == len(P) + 1 and [40.0, -30.0, 25.0] in Q_all.tolist()
    # Denoising moves points onto the fitted surface (here the sphere itself), never drops one.
    Q1, _ = csd.prepare_points(X)
    assert Q1.shape == P.shape
    assert abs(np.linalg.norm(Q1, axis=1) - 1).max() < 1e-3
    # prepare_mesh on a cloud (F without rows, as read_mesh gives) is the default cloud stage.
    V, F, mesh_notes = csd.prepare_mesh(X, np.empty((0, 3), dtype=np.int64))
    assert F.shape == (0, 3)
    np.testing.assert_array_equal(V, Q1)
    assert [n.split(": ", 1)[1] for n in mesh_notes] == [
        n.split(": ", 1)[1] for n in csd.prepare_points(X)[1]
    ]


def test_prepare_points_then_eigenpairs_equal_csd_spectrum(tmp_path, csd_bin):
    P = sphere_cloud(1200, seed=3) * [1.0, 0.8, 0.6]  # an ellipsoid: distinct eigenvalues
    path = write_xyz(tmp_path / "e.xyz", P)
    cli = json.loads(
        run_cli(csd_bin, "spectrum", path, "--k", 12, "--slices", 3, "--json").stdout
    )
    assert cli["faces"] == 0
    Q, _ = csd.prepare_points(csd.read_mesh(path)[0])
    assert cli["vertices"] == len(Q)
    evals, _ = csd.eigenpairs(Q, k=12, slices=3)  # the same path as the CLI's --slices 3
    np.testing.assert_array_equal(evals, np.array(cli["eigenvalues"]))


def test_open_a_cloud_build_and_reproduce_it(tiny_clouds):
    pipeline, cache, cli = tiny_clouds
    assert cli["shapes"] == 15 and cli["clouds"] == 15
    ds = csd.open(pipeline, cache=cache)
    assert all(s["computed"] == 0 for s in ds.summary["stages"].values()), ds.summary["stages"]
    assert ds.summary["baseline"] == cli["baseline"]
    for i in (0, 5, 8):  # .xyz and .ply files
        P, F = csd.read_mesh(ds.files[i])
        assert F.shape == (0, 3)
        # The build's cloud stage, bit for bit.
        Q, _ = csd.prepare_points(P)
        V, F = ds.mesh(i)
        assert F.shape == (0, 3)
        np.testing.assert_array_equal(Q, V)
        np.testing.assert_array_equal(csd.prepare_mesh(P, F)[0], V)
        # The build's operator: its stored pairs (unit area) solve laplacian(Q).
        L, M = csd.laplacian(Q)
        evals, _ = ds.eigenpairs(i, scaled=False)
        ref, _ = csd.eigenpairs(L=L, M=M / M.diagonal().sum(), k=24)
        np.testing.assert_allclose(evals, ref, rtol=1e-12, atol=1e-12)
        # And the descriptors recomputed with its mass are the stored row.
        evals, evecs = ds.eigenpairs(i)
        assert evecs.shape == (len(Q), 24)
        w = csd.pool(csd.wks(evals, evecs), M, normalise_points=True)
        s = csd.pool(csd.sihks(evals, evecs), M)
        np.testing.assert_array_equal(csd.combine(w, s), ds.X[i])


class _MeshObject:
    """What trimesh.Trimesh offers csd: ``.vertices`` and ``.faces`` (duck typing)."""

    def __init__(self, vertices, faces=None):
        self.vertices = vertices
        if faces is not None:
            self.faces = faces


def _tetra():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]) * [1.0, 1.3, 0.7]
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


def test_mesh_objects_are_taken_as_their_arrays():
    V, F = _tetra()
    mesh = _MeshObject(V, F)
    L, M = csd.laplacian(V, F)
    Lo, Mo = csd.laplacian(mesh)
    assert abs(Lo - L).max() == 0 and abs(Mo - M).max() == 0
    np.testing.assert_array_equal(csd.eigenpairs(mesh, k=3)[0], csd.eigenpairs(V, F, k=3)[0])
    Vp, Fp, _ = csd.prepare_mesh(mesh)
    Vq, Fq, _ = csd.prepare_mesh(V, F)
    np.testing.assert_array_equal(Vp, Vq)
    np.testing.assert_array_equal(Fp, Fq)
    # Vertices only, or faces of shape (0, 3): a point cloud.
    P = sphere_cloud(800, seed=4)
    Lc, _ = csd.laplacian(P)
    for cloud in (_MeshObject(P), _MeshObject(P, np.empty((0, 3), dtype=np.int64))):
        assert abs(csd.laplacian(cloud)[0] - Lc).max() == 0
    with pytest.raises(ValueError, match="without F"):
        csd.laplacian(mesh, F)
    with pytest.raises(TypeError, match="pass k by keyword"):
        csd.eigenpairs(mesh, 3)


def test_a_trimesh_mesh_works_where_arrays_do():
    trimesh = pytest.importorskip("trimesh")
    V, F = _tetra()
    mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
    L, M = csd.laplacian(V, F)
    Lo, Mo = csd.laplacian(mesh)
    assert abs(Lo - L).max() == 0 and abs(Mo - M).max() == 0
    P = sphere_cloud(800, seed=5)
    assert abs(csd.laplacian(trimesh.PointCloud(P))[0] - csd.laplacian(P)[0]).max() == 0

"""Geometry: mesh reading, Laplacians, eigenpairs against scipy's eigsh and the CLI."""
import json
import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

import csd
from conftest import cotan_reference, run_cli, torus, write_obj


def test_read_mesh_round_trip(tmp_path):
    V, F = torus(12, 8)
    V2, F2 = csd.read_mesh(write_obj(tmp_path / "t.obj", V, F))
    assert V2.dtype == np.float64 and F2.dtype == np.int64
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)


def test_prepare_mesh_welds_a_soup():
    V, F = torus(12, 8)
    soup_V = V[F.reshape(-1)]  # three copies per triangle, as an STL
    soup_F = np.arange(len(soup_V)).reshape(-1, 3)
    V2, F2, notes = csd.prepare_mesh(soup_V, soup_F)
    assert len(V2) == len(V) and len(F2) == len(F)
    assert any("welded" in n for n in notes)


def test_cotan_laplacian_matches_the_formula():
    V, F = torus(10, 6)
    L, M = csd.laplacian(V, F, kind="cotan")
    assert sp.isspmatrix_csc(L) or isinstance(L, sp.csc_array)
    A, mass = cotan_reference(V, F)
    np.testing.assert_allclose(L.toarray(), A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(M.diagonal(), mass, rtol=1e-13)
    assert abs(M - sp.diags(M.diagonal())).max() == 0


def test_robust_laplacian_is_a_laplacian():
    V, F = torus(30, 14)
    L, M = csd.laplacian(V, F)  # kind="robust", the pipeline default
    _, mass = cotan_reference(V, F)
    assert abs(L - L.T).max() == 0
    np.testing.assert_allclose(np.asarray(L.sum(axis=1)).ravel(), 0, atol=1e-12)
    off = L - sp.diags(L.diagonal())
    assert off.max() <= 0  # non-negative edge weights, whatever the mesh
    np.testing.assert_allclose(M.diagonal().sum(), mass.sum(), rtol=1e-12)


@pytest.mark.parametrize("kind", ["cotan", "robust"])
def test_eigenpairs_match_eigsh(kind):
    V, F = torus()
    k = 40
    L, M = csd.laplacian(V, F, kind=kind)
    evals, evecs = csd.eigenpairs(V, F, k=k, kind=kind)
    assert evals.shape == (k,) and evecs.shape == (len(V), k)
    assert evecs.flags.f_contiguous
    ref = np.sort(eigsh(L.tocsc(), k=k, M=M.tocsc(), sigma=-1e-5, which="LM", tol=1e-14)[0])
    assert np.all(np.diff(evals) >= 0)
    np.testing.assert_allclose(evals, ref, rtol=0, atol=1e-8)
    # M-orthonormal eigenvectors with small residuals.
    np.testing.assert_allclose(evecs.T @ (M @ evecs), np.eye(k), atol=1e-9)
    res = np.linalg.norm(L @ evecs - (M @ evecs) * evals, axis=0)
    assert res.max() < 1e-6


def test_eigenpairs_from_the_operator_equal_those_from_the_mesh():
    V, F = torus()
    L, M = csd.laplacian(V, F)
    a = csd.eigenpairs(V, F, k=20)
    b = csd.eigenpairs(L=L, M=M, k=20)
    c = csd.eigenpairs(L, M, 20)
    d = csd.eigenpairs(L=L.tocsr(), M=M.diagonal(), k=20)
    for other in (b, c, d):
        np.testing.assert_array_equal(a[0], other[0])
        np.testing.assert_array_equal(a[1], other[1])


def test_eigenvalues_equal_the_cli(tmp_path, csd_bin):
    V, F = torus()
    path = write_obj(tmp_path / "torus.obj", V, F)
    p = run_cli(
        csd_bin, "spectrum", path, "--k", 30, "--laplacian", "cotan", "--components", "all",
        "--fill-holes", 0, "--slices", 3, "--json",
    )
    cli = np.array(json.loads(p.stdout)["eigenvalues"])
    Vr, Fr = csd.read_mesh(path)
    evals, _ = csd.eigenpairs(Vr, Fr, k=30, kind="cotan", slices=3)
    np.testing.assert_array_equal(evals, cli)


def test_heavy_calls_release_the_gil():
    """Python keeps running while the eigensolver works in another thread."""
    V, F = torus(160, 60)
    stamps, span = [], {}

    def work():
        span["start"] = time.perf_counter()
        csd.eigenpairs(V, F, k=120, slices=1)
        span["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    t.start()
    while t.is_alive():
        stamps.append(time.perf_counter())
        time.sleep(0.001)
    t.join()
    start, end = span["start"], span["end"]
    assert end - start > 0.1, "the solve was too short to tell"
    inside = [s for s in stamps if start + 0.03 < s < end - 0.03]
    assert len(inside) > 5, f"the main thread did not run during the {end - start:.2f} s solve"

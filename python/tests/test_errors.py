"""Bad input raises the right exception, with the library's one-line message."""
import numpy as np
import pytest

import csd
from conftest import run_cli, sphere_cloud, torus, write_obj


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.obj: cannot read mesh file"):
        csd.read_mesh(tmp_path / "missing.obj")


def test_unreadable_path_is_an_oserror(tmp_path):
    d = tmp_path / "dir.obj"
    d.mkdir()
    with pytest.raises(OSError):
        csd.read_mesh(d)


def test_malformed_mesh_names_the_line(tmp_path, csd_bin):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n")
    with pytest.raises(ValueError, match=r"bad.obj: line 4: ") as e:
        csd.read_mesh(p)
    assert "\n" not in str(e.value)
    cli = run_cli(csd_bin, "spectrum", p, check=False)
    assert cli.returncode != 0 and str(e.value).split(": ", 1)[1] in cli.stderr


def test_unknown_extension(tmp_path):
    p = tmp_path / "mesh.abc"
    p.write_text("")
    with pytest.raises(ValueError, match="unsupported mesh file extension"):
        csd.read_mesh(p)


def test_empty_point_cloud_file(tmp_path):
    # .xyz is a point-cloud format now: an empty one is an error naming the file.
    p = tmp_path / "cloud.xyz"
    p.write_text("")
    with pytest.raises(ValueError, match="cloud.xyz: file is empty"):
        csd.read_mesh(p)


def test_bad_mesh_arrays():
    V, F = torus(8, 6)
    with pytest.raises(ValueError, match=r"V must have shape \(n, 3\)"):
        csd.laplacian(V[:, :2], F)
    with pytest.raises(ValueError, match="integer vertex indices"):
        csd.laplacian(V, F.astype(float))
    bad = F.copy()
    bad[5, 1] = len(V) + 3
    with pytest.raises(ValueError, match="triangle 5 refers to vertex"):
        csd.laplacian(V, bad, kind="cotan")
    bad[5, 1] = -1
    with pytest.raises(ValueError, match="triangle 5 has the vertex index -1"):
        csd.laplacian(V, bad)
    W = V.copy()
    W[2, 0] = np.nan
    with pytest.raises(ValueError, match="vertex 2 has a non-finite coordinate"):
        csd.laplacian(W, F)
    with pytest.raises(ValueError, match='kind must be "robust" or "cotan"'):
        csd.laplacian(V, F, kind="fem")
    with pytest.raises(ValueError, match='components must be "largest" or "all"'):
        csd.prepare_mesh(V, F, components="some")


def test_bad_eigen_parameters():
    V, F = torus(8, 6)
    with pytest.raises(ValueError, match="48 vertices|only 48 rows"):
        csd.eigenpairs(V, F, k=48)
    with pytest.raises(ValueError, match="tol must lie in"):
        csd.eigenpairs(V, F, k=5, tol=0.5)
    with pytest.raises(ValueError, match="k must be at least 1"):
        csd.eigenpairs(V, F, k=0)
    with pytest.raises(TypeError):
        csd.eigenpairs(V, F, k=2.5)
    L, M = csd.laplacian(V, F)
    V2, F2 = torus(20, 12)  # large enough for the sparse solver
    with pytest.raises(ValueError, match="not positive definite"):
        csd.eigenpairs(V2, F2, k=5, shift=1e3, slices=1)
    with pytest.raises(ValueError, match="symmetric"):
        csd.eigenpairs(L=L + _upper(L), M=M, k=5)
    with pytest.raises(ValueError, match="diagonal"):
        csd.eigenpairs(L=L, M=L, k=5)
    with pytest.raises(ValueError, match="either"):
        csd.eigenpairs(V, F, L=L, M=M, k=5)


def _upper(L):
    import scipy.sparse as sp

    return sp.triu(L, k=1).tocsc() * 0.5


def test_bad_descriptor_input():
    V, F = torus(10, 8)
    evals, evecs = csd.eigenpairs(V, F, k=10)
    with pytest.raises(ValueError, match="wks.variance must be > 0"):
        csd.wks(evals, evecs, variance=-1.0)
    with pytest.raises(ValueError, match="evals has 9 entries but evecs has 10 columns"):
        csd.wks(evals[:9], evecs)
    with pytest.raises(ValueError, match="sihks.freqs must be between 1"):
        csd.sihks(evals, evecs, freqs=500)
    with pytest.raises(ValueError, match=r"t must be \[start, end, step\]"):
        csd.hks(evals, evecs, t=[1.0, 2.0])
    D = csd.hks(evals, evecs)
    with pytest.raises(ValueError, match="mass has 3 entries, expected one per vertex"):
        csd.pool(D, np.ones(3))
    with pytest.raises(ValueError, match="mass entry 0 must be finite and >= 0"):
        csd.pool(D, -np.ones(len(V)))


def test_bad_build_arguments(tmp_path):
    with pytest.raises(TypeError):
        csd.build(tmp_path / "x.toml", set={"a": object()})
    with pytest.raises(ValueError):
        csd.build(tmp_path / "x.toml", jobs=0)


def test_a_panic_is_a_runtime_error_not_an_abort():
    with pytest.raises(RuntimeError, match="internal error in csd .*a deliberate panic"):
        csd._csd._panic_for_tests()
    assert csd.combine([3.0], [4.0]).tolist() == [0.6, 0.8]  # the interpreter goes on


def test_bad_point_clouds():
    P = sphere_cloud(500)
    with pytest.raises(ValueError, match=r"V must have shape \(n, 3\), got \(500, 2\)"):
        csd.laplacian(P[:, :2])
    with pytest.raises(ValueError, match=r"P must have shape \(n, 3\)"):
        csd.prepare_points(P[:, :2])
    W = P.copy()
    W[5, 1] = np.nan
    for call in (
        lambda: csd.laplacian(W),
        lambda: csd.eigenpairs(W, k=5),
        lambda: csd.prepare_points(W),
    ):
        with pytest.raises(ValueError, match="point 5 has a non-finite coordinate") as e:
            call()
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="at least 31 are needed"):
        csd.prepare_points(P[:20])
    with pytest.raises(ValueError, match="at least 31 are needed|more than 30"):
        csd.laplacian(P[:20])
    line = np.outer(np.arange(100.0), [1.0, 2.0, 0.5])
    with pytest.raises(ValueError, match="the points span no surface"):
        csd.laplacian(line)
    with pytest.raises(ValueError, match=r"neighbors must be in 3\.\.=128, got 200"):
        csd.prepare_points(P, neighbors=200)
    with pytest.raises(ValueError, match=r"neighbors must be in 3\.\.=128, got 2"):
        csd.laplacian(P, neighbors=2)
    with pytest.raises(ValueError, match=r'denoise must be "auto" or 0\.\.=10'):
        csd.prepare_points(P, denoise=11)
    with pytest.raises(ValueError, match='components must be "largest" or "all"'):
        csd.prepare_points(P, components="some")
    with pytest.raises(ValueError, match="more than cloud.max_points = 100"):
        csd.prepare_points(P, max_points=100)
    with pytest.raises(TypeError, match="pass k by keyword"):
        csd.eigenpairs(P, 10)
    with pytest.raises(TypeError, match="neighbors must be an integer"):
        csd.laplacian(P, neighbors=12.5)

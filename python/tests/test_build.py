"""Builds and cache access: Python gives the CLI's numbers, and recomputing a shape's
descriptors or a split's LMNN in Python gives exactly what the build stored."""
import json

import numpy as np
import pytest

import csd
from conftest import run_cli

METRICS = ["nn", "ft", "st", "em", "dcg", "map"]


def stages(summary):
    return {k: (v["computed"], v["reused"]) for k, v in summary["stages"].items()}


def test_build_gives_the_cli_summary(tiny, tmp_path):
    pipeline, _, cli = tiny
    s = csd.build(pipeline, cache=tmp_path / "cache", out=tmp_path / "out")
    assert s["pipeline"] == "tiny" and s["shapes"] == 15 and s["classes"] == 3
    assert s["baseline"] == cli["baseline"]
    for m in ["accuracy"] + METRICS:
        assert s["learned"][m] == cli["learned"][m]
    assert stages(s)["eigen"] == (15, 0)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["baseline"] == s["baseline"]
    # A second build computes nothing; an override recomputes from wks on only.
    again = csd.build(pipeline, cache=tmp_path / "cache")
    assert all(c == 0 for c, _ in stages(again).values()), stages(again)
    changed = csd.build(pipeline, cache=tmp_path / "cache", set={"descriptors.wks.variance": 4.5})
    st = stages(changed)
    assert st["mesh"][0] == st["laplacian"][0] == st["eigen"][0] == st["sihks"][0] == 0
    assert st["wks"] == (15, 0)
    assert changed["overrides"] == ["descriptors.wks.variance=4.5"]


def test_open_reads_the_cache_and_computes_nothing(tiny):
    pipeline, cache, cli = tiny
    ds = csd.open(pipeline, cache=cache)
    assert all(c == 0 for c, _ in stages(ds.summary).values()), stages(ds.summary)
    assert ds.summary["baseline"] == cli["baseline"]
    assert len(ds) == 15 and ds.X.shape == (15, 150)
    assert sorted(set(ds.y.tolist())) == [0, 1, 2] and len(ds.classes) == 3
    assert len(ds.model_ids) == 15 and all(f.endswith(".obj") for f in ds.files)
    np.testing.assert_allclose(np.linalg.norm(ds.X, axis=1), 1.0, rtol=1e-12)


def test_descriptors_recomputed_in_python_equal_the_stored_ones(tiny):
    pipeline, cache, _ = tiny
    ds = csd.open(pipeline, cache=cache)
    for i in (0, 7):
        evals, evecs = ds.eigenpairs(i)
        assert evals.shape == (24,) and evecs.shape[1] == 24
        V, F = ds.mesh(i)
        assert evecs.shape[0] == len(V)
        _, M = csd.laplacian(V, F)  # the pipeline's default robust operator
        w = csd.pool(csd.wks(evals, evecs, dim=100, variance=6.0), M, normalise_points=True)
        s = csd.pool(csd.sihks(evals, evecs, alpha=2.0, t=[1.0, 20.0, 0.2], freqs=50), M)
        np.testing.assert_array_equal(csd.combine(w, s), ds.X[i])
        # Defaults are the pipeline's.
        np.testing.assert_array_equal(csd.wks(evals, evecs), csd.wks(evals, evecs, 100, 6.0))


def test_stored_eigenpairs_solve_the_shapes_operator(tiny):
    pipeline, cache, _ = tiny
    ds = csd.open(pipeline, cache=cache)
    evals, evecs = ds.eigenpairs(3, scaled=False)  # unit area, as stored
    V, F = ds.mesh(3)
    L, M = csd.laplacian(V, F)
    M = M / M.diagonal().sum()
    ref, _ = csd.eigenpairs(L=L, M=M, k=24)
    np.testing.assert_allclose(evals, ref, rtol=1e-12, atol=1e-12)
    # Scaled pairs: λ / (s² · area) in file units at the dataset scale.
    scaled, _ = ds.eigenpairs(3)
    area = csd.laplacian(V, F)[1].diagonal().sum()
    np.testing.assert_allclose(scaled, evals / (ds.scale**2 * area), rtol=1e-14)


def test_lmnn_in_python_equals_the_stored_model(tiny):
    pipeline, cache, _ = tiny
    ds = csd.open(pipeline, cache=cache)
    for split in (0, 1):
        stored = ds.lmnn(split)
        train = stored["train"]
        est = csd.LMNN(n_neighbors=2, n_components=12, max_iter=30, mu=0.5)
        est.fit(ds.X[train], ds.y[train])
        np.testing.assert_array_equal(est.components_, stored["components"])
    with pytest.raises(IndexError):
        ds.lmnn(2)
    with pytest.raises(IndexError):
        ds.eigenpairs(15)


def test_bad_pipeline_raises_the_cli_message(tmp_path, csd_bin):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[dataset]\nmeshes = "m"\nlabels = "m/x.cla"\n[eigen]\nk = 2\nfoo = 1\n')
    cli = run_cli(csd_bin, "build", bad, "--cache", tmp_path / "c", check=False)
    assert cli.returncode != 0
    line = cli.stderr.strip().splitlines()[-1]
    assert line.startswith("error: ")
    with pytest.raises(ValueError) as e:
        csd.build(bad, cache=tmp_path / "c")
    assert str(e.value) == line[len("error: "):]
    with pytest.raises(ValueError) as e:
        csd.build(bad, cache=tmp_path / "c", set={"descriptors.wks.variance": -1})
    with pytest.raises(FileNotFoundError):
        csd.build(tmp_path / "missing.toml", cache=tmp_path / "c")
    with pytest.raises(FileNotFoundError):
        csd.open(tmp_path / "missing.toml", cache=tmp_path / "c")


def test_missing_mesh_folder_is_a_one_line_error(tmp_path, csd_bin):
    p = tmp_path / "p.toml"
    p.write_text('name = "p"\n[dataset]\nmeshes = "nowhere"\nlabels = "nowhere/x.cla"\n')
    cli = run_cli(csd_bin, "build", p, "--cache", tmp_path / "c", check=False)
    with pytest.raises((ValueError, OSError)) as e:
        csd.build(p, cache=tmp_path / "c")
    assert "\n" not in str(e.value)
    assert str(e.value) == cli.stderr.strip().splitlines()[-1][len("error: "):]

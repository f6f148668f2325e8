"""csd: non-rigid 3D shape retrieval with CSD + LMNN (Chiotellis et al., ECCV 2016).

Python face of the csd Rust library: the same code as the ``csd`` command, so Python and
the CLI give identical numbers.

Geometry and descriptors
    read_mesh, prepare_mesh, prepare_points, laplacian, eigenpairs, wks, sihks, hks, pool,
    combine; a point cloud is V with an empty F (shape (0, 3)) or no F at all
Metric learning
    LMNN: a scikit-learn transformer (fit / transform, Pipeline, GridSearchCV)
Builds
    build(pipeline) -> the JSON summary as a dict; open(pipeline) -> Dataset, the built
    pipeline's descriptor matrix, labels, model ids and per-shape eigenpairs from its cache

Heavy work runs with the GIL released. Errors are Python exceptions carrying the CLI's
one-line messages: OSError / FileNotFoundError for files, ValueError for bad input or
parameters, RuntimeError for a solver that did not converge.
"""
from __future__ import annotations

import builtins
import json
import os
from typing import Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import scipy.sparse as sp

from . import _csd
from ._checks import count as _count

__all__ = [
    "read_mesh",
    "prepare_mesh",
    "prepare_points",
    "laplacian",
    "eigenpairs",
    "wks",
    "sihks",
    "hks",
    "pool",
    "combine",
    "LMNN",
    "build",
    "open",
    "Dataset",
]

__version__ = "0.1.0"


def __getattr__(name):
    # LMNN on first use: scikit-learn takes most of `import csd` (about 1.5 s of 2 s here),
    # which the `csd` command and the geometry functions do not need.
    if name == "LMNN":
        from ._lmnn import LMNN

        globals()["LMNN"] = LMNN
        return LMNN
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

PathLike = Union[str, "os.PathLike[str]"]


def _mesh_arrays(V, F) -> Tuple[np.ndarray, np.ndarray]:
    """(V, F) checked and converted; ``F = None`` is a point cloud (F of shape (0, 3)).

    ``V`` may also be a mesh object with ``.vertices`` and ``.faces`` (a ``trimesh.Trimesh``,
    duck-typed: trimesh is not a dependency) or with ``.vertices`` only (a
    ``trimesh.PointCloud``), ``F`` then None."""
    if isinstance(F, (int, float, np.integer, np.floating)) and not isinstance(F, bool):
        raise TypeError(
            f"F must be an (m, 3) array of triangles or None (a point cloud), got {F!r}; "
            "pass k by keyword for a cloud or a mesh object: eigenpairs(P, k=...)"
        )
    if not isinstance(V, np.ndarray) and hasattr(V, "vertices"):
        if F is not None:
            raise ValueError("give a mesh object alone, without F")
        faces = getattr(V, "faces", None)
        V, F = V.vertices, (None if faces is None or len(faces) == 0 else faces)
    V = np.ascontiguousarray(V, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"V must have shape (n, 3), got {V.shape}")
    if F is None:
        return V, np.empty((0, 3), dtype=np.int64)
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"F must have shape (m, 3) (triangles), got {F.shape}")
    if F.size and not np.issubdtype(F.dtype, np.integer):
        raise ValueError(f"F must hold integer vertex indices, got dtype {F.dtype}")
    return V, np.ascontiguousarray(F, dtype=np.int64)


def read_mesh(path: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """Reads a mesh (OBJ, OFF, PLY, STL) or point-cloud file (.xyz / .pts / .txt, PCD, and
    PLY / OBJ / OFF with vertices only) as it is (no repairs).

    Returns ``(V, F)``: vertices ``(n, 3)`` float64 and 0-based triangles ``(m, 3)`` int64
    (polygons are fan-triangulated; an STL is a raw soup, see :func:`prepare_mesh`). A point
    cloud has ``F.shape == (0, 3)``. Raises FileNotFoundError / OSError when the file cannot
    be read and ValueError when it is malformed (the message names the line).
    """
    return _csd.read_mesh(os.fspath(path))


def prepare_mesh(
    V,
    F=None,
    components: str = "largest",
    fill_holes: int = 300,
    target_faces: Optional[int] = None,
) -> Tuple[np.ndarray, np.ndarray, list]:
    """The pipeline's mesh stage: weld, standard repairs, components, hole filling and
    optional decimation, with the ``[mesh]`` keys and defaults of a pipeline.

    Returns ``(V, F, notes)``, notes saying what each repair did. As in a build, a point
    cloud (``F`` of shape ``(0, 3)``, what :func:`read_mesh` gives for a cloud file) goes
    through the point-cloud stage instead, with the ``[cloud]`` defaults (the ``[mesh]``
    arguments do not apply); :func:`prepare_points` takes its keys. ``V`` may be a mesh
    object instead, as for :func:`laplacian`.
    """
    V, F = _mesh_arrays(V, F)
    fill_holes = _count("fill_holes", fill_holes, 0)
    if target_faces is not None:
        target_faces = _count("target_faces", target_faces, 1)
    return _csd.prepare_mesh(V, F, components, fill_holes, target_faces)


def prepare_points(
    P,
    neighbors: int = 30,
    denoise: Union[int, str] = "auto",
    components: str = "largest",
    *,
    max_points: int = 2_000_000,
) -> Tuple[np.ndarray, list]:
    """The pipeline's point-cloud stage on the points ``P`` ``(n, 3)``, with the
    ``[cloud]`` keys and defaults of a pipeline: duplicates merged, outlier clusters dropped
    (``components="largest"``; ``"all"`` keeps every point), the quadric projection onto
    the surface fitted to each point's ``neighbors`` nearest points (``denoise="auto"``: one
    pass where the cloud is noisy; a number: that many passes, 0 none); a cloud of more
    than ``max_points`` points is refused.

    Returns ``(P, notes)``: the cleaned points, exactly what a build stores for a cloud file
    with these settings (its Laplacian is ``laplacian(P, neighbors=neighbors)``), and notes
    saying what was changed. ValueError for bad points (NaN, too few, all on a line) or
    arguments.
    """
    P = _points(P)
    return _csd.prepare_points(
        P,
        _count("neighbors", neighbors, 0),
        denoise if isinstance(denoise, str) else str(_count("denoise", denoise, 0)),
        components,
        _count("max_points", max_points, 0),
    )


def _points(P) -> np.ndarray:
    P = np.ascontiguousarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"P must have shape (n, 3) (one point per row), got {P.shape}")
    return P


def laplacian(
    V,
    F=None,
    kind: str = "robust",
    mollify: float = 1e-5,
    *,
    neighbors: int = 30,
    operator: str = "stars",
):
    """The Laplace–Beltrami operator of a triangle mesh or a point cloud as ``(L, M)``,
    scipy.sparse CSC.

    ``L`` is the stiffness (symmetric positive semi-definite, rows summing to zero), ``M``
    the lumped (diagonal) mass, so the eigenproblem is ``L φ = λ M φ``. ``kind="robust"``
    (the pipeline default) is Sharp & Crane's robust Laplacian with mollification
    ``mollify`` relative to the mean edge length; ``"cotan"`` is the cotangent operator on
    the mesh as given.

    Without ``F`` (``laplacian(P)``, ``F=None`` or ``F`` of shape ``(0, 3)``) ``V`` is a
    point cloud and the operator is the one a build uses for a cloud (``cloud.operator``):
    ``operator="stars"`` (the default) takes each point's Delaunay star among its
    ``neighbors`` nearest points in its tangent plane and the cotangent weights of its
    spokes, averaged over a spoke's two ends (``kind`` and ``mollify`` are not used);
    ``operator="cells"`` keeps those weights and gives each point the area of its
    restricted Voronoi cell on its tangent plane as mass (spectra closer to the surface's);
    ``operator="reference"`` is Sharp & Crane's point-cloud Laplacian as robust-laplacian
    1.1 builds it (``kind="cotan"``: the cotangent Laplacian of the same union of stars).
    ``neighbors`` and ``operator`` are not used for a mesh.

    ``V`` may also be a mesh object with ``.vertices`` and ``.faces``, such as a
    ``trimesh.Trimesh`` (duck-typed; trimesh is not a dependency), or one with ``.vertices``
    only, such as a ``trimesh.PointCloud``; ``F`` is then left out.
    """
    V, F = _mesh_arrays(V, F)
    neighbors = _count("neighbors", neighbors, 0)
    indptr, indices, data, mass = _csd.laplacian(
        V, F, kind, float(mollify), neighbors, str(operator)
    )
    n = mass.shape[0]
    L = sp.csc_matrix((data, indices, indptr), shape=(n, n))
    M = sp.diags(mass, format="csc")
    return L, M


def _mass_vector(M) -> np.ndarray:
    if sp.issparse(M):
        M = sp.coo_matrix(M)
        if M.shape[0] != M.shape[1]:
            raise ValueError(f"M must be square, got shape {M.shape}")
        if np.any((M.row != M.col) & (M.data != 0)):
            raise ValueError("M must be diagonal (a lumped mass matrix)")
        return np.ascontiguousarray(M.diagonal(), dtype=np.float64)
    m = np.asarray(M, dtype=np.float64)
    if m.ndim == 2:
        if np.count_nonzero(m - np.diag(np.diag(m))):
            raise ValueError("M must be diagonal (a lumped mass matrix)")
        m = np.diag(m)
    if m.ndim != 1:
        raise ValueError(f"M must be a diagonal matrix or a vector, got shape {m.shape}")
    return np.ascontiguousarray(m)


def eigenpairs(
    V=None,
    F=None,
    k: int = 100,
    shift: float = -1e-5,
    tol: float = 1e-8,
    *,
    L=None,
    M=None,
    kind: str = "robust",
    mollify: float = 1e-5,
    slices: int = 0,
    neighbors: int = 30,
    operator: str = "stars",
) -> Tuple[np.ndarray, np.ndarray]:
    """The ``k`` smallest eigenpairs of ``L φ = λ M φ``.

    Give a mesh ``eigenpairs(V, F, k)`` or a mesh object ``eigenpairs(mesh, k=k)`` (a
    ``trimesh.Trimesh``; its Laplacian of ``kind``, see :func:`laplacian`),
    a point cloud ``eigenpairs(P, k=k)`` (``F`` None or of shape ``(0, 3)``; its operator
    with ``neighbors`` and ``operator``, as :func:`laplacian`) or an operator ``eigenpairs(L=L, M=M, k=k)`` (also positionally, ``eigenpairs(L, M,
    k)``, when the first argument is a scipy.sparse matrix): ``L`` symmetric, ``M``
    diagonal and positive. ``shift`` is the shift-invert σ (below the smallest eigenvalue),
    ``tol`` the residual tolerance ``‖Lφ − λMφ‖ ≤ tol (|λ| + ‖L‖₁) ‖φ‖_M`` and ``slices``
    the spectrum slices (0: chosen from the factor's size), as the pipeline's ``[eigen]``
    keys. Returns ``(evals (k,), evecs (n, k))``, ascending, ``evecs`` M-orthonormal and
    Fortran-ordered.

    The pipeline's eigen stage solves on the mesh rescaled to unit area and applies
    ``dataset.scale`` afterwards; this function solves on the geometry as given.
    """
    k = _count("k", k, 1)
    slices = _count("slices", slices, 0)
    shift, tol = float(shift), float(tol)
    if sp.issparse(V) and L is None:
        L, M, V, F = V, F, None, None
    if L is not None:
        if V is not None or F is not None:
            raise ValueError("give either (V, F) or (L, M), not both")
        if M is None:
            raise ValueError("L needs its mass matrix M")
        mass = _mass_vector(M)
        A = sp.csc_matrix(L, dtype=np.float64)
        if A.shape != (mass.shape[0], mass.shape[0]):
            raise ValueError(f"L has shape {A.shape} but M has {mass.shape[0]} entries")
        if not A.has_canonical_format:
            A = A.copy()  # csc_matrix shares a CSC L's arrays: never reorder the caller's
            A.sum_duplicates()  # also sorts the indices
        asym = abs(A - A.T).max() if A.nnz else 0.0
        if asym > 1e-12 * max(abs(A).max() if A.nnz else 0.0, 1e-300):
            raise ValueError("L must be symmetric (both triangles stored)")
        return _csd.eigenpairs_operator(
            A.indptr.astype(np.int64),
            A.indices.astype(np.int64),
            np.ascontiguousarray(A.data),
            mass,
            k,
            shift,
            tol,
            slices,
        )
    if V is None:
        raise ValueError("give a mesh (V, F), a point cloud (V) or an operator (L=..., M=...)")
    V, F = _mesh_arrays(V, F)
    neighbors = _count("neighbors", neighbors, 0)
    return _csd.eigenpairs_mesh(
        V, F, kind, float(mollify), neighbors, str(operator), k, shift, tol, slices
    )


def _eigen_arrays(evals, evecs):
    evals = np.ascontiguousarray(evals, dtype=np.float64).reshape(-1)
    evecs = np.asarray(evecs, dtype=np.float64)
    if evecs.ndim != 2:
        raise ValueError(f"evecs must have shape (n, k), got {evecs.shape}")
    return evals, np.asfortranarray(evecs)


def _grid(name: str, t) -> list:
    t = [float(x) for x in t]
    if len(t) != 3:
        raise ValueError(f"{name} must be [start, end, step], got {t}")
    return t


def wks(evals, evecs, dim: int = 100, variance: float = 6.0) -> np.ndarray:
    """Wave Kernel Signature per vertex, ``(n, dim)``, as the pipeline's
    ``[descriptors.wks]`` (``dim`` energies, Gaussian width factor ``variance``)."""
    evals, evecs = _eigen_arrays(evals, evecs)
    return _csd.wks(evals, evecs, _count("dim", dim, 0), float(variance))


def sihks(
    evals, evecs, alpha: float = 2.0, t: Sequence[float] = (1.0, 20.0, 0.2), freqs: int = 50
) -> np.ndarray:
    """Scale-invariant HKS per vertex, ``(n, freqs)``, as ``[descriptors.sihks]``: log
    base ``alpha``, log_alpha time grid ``t = [start, end, step]``, |FFT| bins 2..freqs+1."""
    evals, evecs = _eigen_arrays(evals, evecs)
    return _csd.sihks(evals, evecs, float(alpha), _grid("t", t), _count("freqs", freqs, 0))


def hks(evals, evecs, t: Sequence[float] = (5.0, 16.0, 0.2)) -> np.ndarray:
    """Heat Kernel Signature per vertex at times 2^τ over the grid ``t``, as
    ``[descriptors.hks]``."""
    evals, evecs = _eigen_arrays(evals, evecs)
    return _csd.hks(evals, evecs, _grid("t", t))


def pool(desc, M, normalise_points: bool = False) -> np.ndarray:
    """Area-weighted pooling of point descriptors ``(n, dim)`` into one L2-normalised
    vector, weights from the lumped mass ``M`` (matrix or vector). The pipeline normalises
    each vertex's WKS first (``normalise_points=True``), not siHKS or HKS."""
    desc = np.ascontiguousarray(desc, dtype=np.float64)
    if desc.ndim != 2:
        raise ValueError(f"descriptors must have shape (n, dim), got {desc.shape}")
    return _csd.pool(desc, _mass_vector(M), bool(normalise_points))


def combine(*parts) -> np.ndarray:
    """The combined descriptor: pooled vectors concatenated and L2-normalised (CSD =
    ``combine(pooled_wks, pooled_sihks)``)."""
    return _csd.combine([np.asarray(p, dtype=np.float64).reshape(-1).tolist() for p in parts])


def _toml(v) -> str:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    raise TypeError(f"cannot pass {v!r} as a pipeline value")


def _sets(set) -> list:
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_toml(v)}" for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def _build_args(pipeline, cache, set, jobs, keep_going, progress) -> tuple:
    """The arguments of _csd.build and _csd.Dataset, checked and converted."""
    return (
        os.fspath(pipeline),
        None if cache is None else os.fspath(cache),
        _sets(set),
        None if jobs is None else _count("jobs", jobs, 1),
        bool(keep_going),
        bool(progress),
    )


def build(
    pipeline: PathLike,
    cache: Optional[PathLike] = None,
    set: Union[Mapping[str, object], Iterable[str], None] = None,
    *,
    jobs: Optional[int] = None,
    keep_going: bool = False,
    progress: bool = False,
    out: Optional[PathLike] = None,
) -> dict:
    """Builds a pipeline as ``csd build`` does and returns its summary (DESIGN.md's JSON
    contract) as a dict.

    ``cache`` defaults to ``$CSD_CACHE``, else ``./cache``. ``set`` overrides pipeline keys
    (``{"descriptors.wks.variance": 4.5}`` or ``["descriptors.wks.variance=4.5"]``), with
    the same validation as the file. Progress bars are off unless ``progress=True``. With
    ``out`` the summary is also written to ``out/summary.json``.
    """
    text = _csd.build(*_build_args(pipeline, cache, set, jobs, keep_going, progress))
    summary = json.loads(text)
    if out is not None:
        os.makedirs(out, exist_ok=True)
        path = os.path.join(os.fspath(out), "summary.json")
        tmp = path + ".tmp"
        with builtins.open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    return summary


class Dataset:
    """A built pipeline opened from its cache (see :func:`open`).

    Attributes: ``summary`` (the build summary of the build that ran on open), ``X`` (the
    descriptor matrix, shapes × dimension, rows in model-id order), ``y`` (class index of
    each row), ``classes`` (class names, ``classes[y[i]]``), ``model_ids``, ``files`` (mesh
    paths) and ``scale`` (the dataset scale the descriptors used).
    """

    def __init__(self, inner):
        self._inner = inner
        self.summary = json.loads(inner.summary_json())
        self.y = np.asarray(inner.labels(), dtype=np.int64)
        self.classes = list(inner.class_names())
        self.model_ids = np.asarray(inner.model_ids(), dtype=np.uint64)
        self.files = [os.fspath(f) for f in inner.files()]
        self.scale = inner.scale()
        self._X = None

    @property
    def X(self) -> np.ndarray:
        if self._X is None:
            self._X = self._inner.descriptor_matrix()
        return self._X

    def __len__(self) -> int:
        return len(self.y)

    def eigenpairs(self, i: int, scaled: bool = True) -> Tuple[np.ndarray, np.ndarray]:
        """Shape ``i``'s stored eigenpairs ``(evals, evecs)`` (evecs ``(n, k)``): at the
        dataset scale, exactly what the descriptors read (``scaled=True``), or as stored,
        for the shape rescaled to unit area (``scaled=False``)."""
        evals, evecs, _area = self._inner.eigenpairs(_count("i", i, 0), bool(scaled))
        return evals, evecs

    def mesh(self, i: int) -> Tuple[np.ndarray, np.ndarray]:
        """Shape ``i``'s mesh after the pipeline's mesh stage (file units), as stored; for a
        point cloud the cleaned points and ``F`` of shape ``(0, 3)``."""
        return self._inner.mesh(_count("i", i, 0))

    def lmnn(self, split: int = 0) -> dict:
        """The LMNN model of ``split``: ``{"components": L, "train": rows, "test": rows}``
        (``L`` maps a descriptor row x to ``L @ x``, as ``LMNN.components_``)."""
        L, train, test = self._inner.lmnn(_count("split", split, 0))
        return {
            "components": L,
            "train": np.asarray(train, dtype=np.int64),
            "test": np.asarray(test, dtype=np.int64),
        }

    def __repr__(self) -> str:
        return (
            f"<csd.Dataset {self.summary.get('pipeline')!r}: {len(self)} shapes, "
            f"{len(self.classes)} classes>"
        )


def open(
    pipeline: PathLike,
    cache: Optional[PathLike] = None,
    set: Union[Mapping[str, object], Iterable[str], None] = None,
    *,
    jobs: Optional[int] = None,
    keep_going: bool = False,
    progress: bool = False,
) -> Dataset:
    """Opens a pipeline's build from its cache: builds it as :func:`build` does, which on a
    built cache computes nothing (``summary["stages"]`` then shows every artifact reused),
    and returns a :class:`Dataset` whose accessors load the stored artifacts."""
    return Dataset(_csd.Dataset(*_build_args(pipeline, cache, set, jobs, keep_going, progress)))

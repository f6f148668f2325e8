//! `csd._csd`: the Python face of the csd library crate (PyO3 + numpy).
//!
//! Every function here converts numpy arrays to the library's types, calls the library with
//! the GIL released (`Python::detach`) and inside a panic guard, and converts the result
//! back: owned buffers move into numpy arrays without a copy (eigenvectors column-major as
//! Fortran-ordered arrays, point descriptors row-major as C-ordered ones). Errors become
//! Python exceptions carrying the library's one-line messages (the CLI prints the same ones):
//! `OSError` (and `FileNotFoundError`) for files, `ValueError` for bad input or parameters,
//! `RuntimeError` for a solver that did not converge or an internal error.
//!
//! The pure-Python layer (`python/csd/__init__.py`) validates shapes and dtypes, builds the
//! scipy.sparse matrices and holds the scikit-learn estimator.
use std::ffi::OsString;
use std::io::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use csd::descriptors::{
    self, DescriptorError, HksParams, PointDescriptors, SihksParams, WksParams,
};
use csd::engine::build::{BuildError, BuildOptions, Engine};
use csd::engine::config::{
    CloudCfg, CloudOperator, LaplacianCfg, LaplacianKind, LearnMethod, LoadedPipeline, MeshCfg,
};
use csd::engine::dataset::ResolvedDataset;
use csd::engine::log::{Observer, Silent};
use csd::engine::queries as q;
use csd::learn::{LearnError, LmnnParams};
use csd::linalg::Matrix;
use csd::mesh::clean::Components;
use csd::mesh::{Mesh, MeshError};
use csd::spectral::{self, EigenParams, Laplacian, SpectralError};
use numpy::ndarray::{Array2, ShapeBuilder};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{
    PyFileNotFoundError, PyIndexError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;

/// The binary's allocator (src/main.rs has why: peak RSS of large builds), for the same
/// memory use from Python; only Rust's allocations use it.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Runs `f` with the GIL released, turning a panic into a `RuntimeError` (never an abort
/// of the interpreter: the crate is built with `panic = "unwind"`).
fn heavy<T: Send>(py: Python<'_>, f: impl FnOnce() -> PyResult<T> + Send) -> PyResult<T> {
    py.detach(|| match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(PyRuntimeError::new_err(format!(
                "internal error in csd (please report it): {msg}"
            )))
        }
    })
}

fn value_error(e: impl ToString) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn mesh_error(path: &Path, e: MeshError) -> PyErr {
    let msg = format!("{}: {e}", path.display());
    match e {
        MeshError::Io(_) if !path.exists() => PyFileNotFoundError::new_err(msg),
        MeshError::Io(_) => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

fn spectral_error(e: SpectralError) -> PyErr {
    match e {
        SpectralError::NoConvergence { .. }
        | SpectralError::DenseNoConvergence
        | SpectralError::InertiaMismatch { .. }
        | SpectralError::Factorization(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn learn_error(e: LearnError) -> PyErr {
    match e {
        LearnError::EigenFailed | LearnError::Optimizer(_) => {
            PyRuntimeError::new_err(e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn build_error(pipeline: &Path, e: BuildError) -> PyErr {
    let msg = e.to_string();
    match e {
        BuildError::Config(_) if !pipeline.is_file() => PyFileNotFoundError::new_err(msg),
        BuildError::Store(_) => PyOSError::new_err(msg),
        BuildError::Threads(..) => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// A (n, 3) float64 and a (m, 3) int64 array (C-contiguous, checked by the Python layer) as
/// a library mesh; a negative or too large index is a `ValueError`.
fn to_mesh(v: &PyReadonlyArray2<'_, f64>, f: &PyReadonlyArray2<'_, i64>) -> PyResult<Mesh> {
    let (vs, fs) = (v.as_slice()?, f.as_slice()?);
    if v.shape()[1] != 3 || f.shape()[1] != 3 {
        return Err(value_error("V must be (n, 3) and F must be (m, 3)"));
    }
    let vertices = vs.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let mut faces = Vec::with_capacity(fs.len() / 3);
    for (i, t) in fs.chunks_exact(3).enumerate() {
        let mut face = [0u32; 3];
        for (slot, &x) in face.iter_mut().zip(t) {
            *slot = u32::try_from(x).map_err(|_| {
                value_error(format!(
                    "triangle {i} has the vertex index {x}, outside 0..{} (0-based)",
                    u32::MAX
                ))
            })?;
        }
        faces.push(face);
    }
    Ok(Mesh { vertices, faces })
}

type MeshArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);
/// A prepared mesh and its notes.
type Prepared<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Vec<String>,
);
/// L, iterations, initial loss, final loss, active triplets.
type Fitted<'py> = (Bound<'py, PyArray2<f64>>, usize, f64, f64, usize);
/// Stored eigenvalues, eigenvectors and the area in file units.
type StoredPairs<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, f64);
/// A split's L with its train and test rows.
type SplitModel<'py> = (Bound<'py, PyArray2<f64>>, Vec<usize>, Vec<usize>);

fn mesh_arrays(py: Python<'_>, m: Mesh) -> PyResult<MeshArrays<'_>> {
    let n = m.vertices.len();
    let v: Vec<f64> = m.vertices.into_iter().flatten().collect();
    let f: Vec<i64> = m.faces.into_iter().flatten().map(i64::from).collect();
    let nf = f.len() / 3;
    Ok((c_array(py, n, 3, v)?, c_array(py, nf, 3, f)?))
}

/// `read_mesh(path) -> (V, F)`: the file as it is (no repairs).
#[pyfunction]
fn read_mesh(py: Python<'_>, path: PathBuf) -> PyResult<MeshArrays<'_>> {
    let m = heavy(py, || {
        csd::mesh::read_mesh(&path).map_err(|e| mesh_error(&path, e))
    })?;
    mesh_arrays(py, m)
}

fn components_of(components: &str) -> PyResult<Components> {
    match components {
        "largest" => Ok(Components::Largest),
        "all" => Ok(Components::All),
        c => Err(value_error(format!(
            "components must be \"largest\" or \"all\", got {c:?}"
        ))),
    }
}

/// The pipeline's first stage on (V, F), as a build runs it on a file (`prepare_shape`):
/// the mesh stage (weld, repairs, components, holes, decimation), or for F without rows the
/// point-cloud stage with the `[cloud]` defaults; returns the result and one note per change.
#[pyfunction]
#[pyo3(signature = (v, f, components, fill_holes, target_faces))]
fn prepare_mesh<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    components: &str,
    fill_holes: usize,
    target_faces: Option<usize>,
) -> PyResult<Prepared<'py>> {
    let components = components_of(components)?;
    let mesh = to_mesh(&v, &f)?;
    let cfg = MeshCfg {
        components,
        fill_holes,
        target_faces,
    };
    let (m, notes) = heavy(py, || {
        let mut notes = Vec::new();
        let m = q::prepare_shape(mesh, &cfg, &CloudCfg::default(), "mesh", &mut notes)
            .map_err(value_error)?;
        Ok((m, notes))
    })?;
    let (v, f) = mesh_arrays(py, m)?;
    Ok((v, f, notes))
}

/// The `[cloud]` section of these arguments, checked as a pipeline's is (the message names
/// the argument, `neighbors`, not the key, `cloud.neighbors`).
fn cloud_cfg(
    neighbors: usize,
    denoise: &str,
    components: &str,
    max_points: usize,
) -> PyResult<CloudCfg> {
    // Keys these functions do not take (the section may grow) keep the pipeline's defaults.
    #[allow(clippy::needless_update)]
    let cfg = CloudCfg {
        neighbors,
        components: components_of(components)?,
        denoise: denoise
            .parse()
            .map_err(|e: String| value_error(format!("denoise {e}")))?,
        max_points,
        ..CloudCfg::default()
    };
    match cfg.problem() {
        Some((key, what)) => Err(value_error(format!(
            "{} {}",
            key.trim_start_matches("cloud."),
            what.replace("cloud.", "")
        ))),
        None => Ok(cfg),
    }
}

/// `prepare_points(P, neighbors, denoise, components, max_points) -> (P, notes)`: the
/// pipeline's point-cloud stage (`prepare_cloud`: the size check, duplicates merged,
/// outlier clusters dropped, denoising), what a build stores for a cloud file.
#[pyfunction]
#[pyo3(signature = (p, neighbors, denoise, components, max_points))]
fn prepare_points<'py>(
    py: Python<'py>,
    p: PyReadonlyArray2<'py, f64>,
    neighbors: usize,
    denoise: &str,
    components: &str,
    max_points: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<String>)> {
    let cfg = cloud_cfg(neighbors, denoise, components, max_points)?;
    let raw = to_points(&p)?;
    let (m, notes) = heavy(py, || {
        let mut notes = Vec::new();
        let m = q::prepare_cloud(raw, &cfg, "points", &mut notes).map_err(value_error)?;
        Ok((m, notes))
    })?;
    let (v, _) = mesh_arrays(py, m)?;
    Ok((v, notes))
}

/// A (n, 3) float64 array (C-contiguous, checked by the Python layer) as a cloud: a mesh
/// without faces.
fn to_points(p: &PyReadonlyArray2<'_, f64>) -> PyResult<Mesh> {
    if p.shape()[1] != 3 {
        return Err(value_error("P must have shape (n, 3)"));
    }
    let vertices = p
        .as_slice()?
        .chunks_exact(3)
        .map(|x| [x[0], x[1], x[2]])
        .collect();
    Ok(Mesh {
        vertices,
        faces: Vec::new(),
    })
}

fn laplacian_cfg(kind: &str, mollify: f64) -> PyResult<LaplacianCfg> {
    let kind = match kind {
        "robust" => LaplacianKind::Robust,
        "cotan" => LaplacianKind::Cotan,
        k => {
            return Err(value_error(format!(
                "kind must be \"robust\" or \"cotan\", got {k:?}"
            )))
        }
    };
    Ok(LaplacianCfg { kind, mollify })
}

type CscParts<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// The `[cloud]` defaults with `neighbors` and `operator`: what the Laplacian stage reads of
/// the section.
fn cloud_operator(neighbors: usize, operator: &str) -> PyResult<CloudCfg> {
    let d = CloudCfg::default();
    let mut cfg = cloud_cfg(neighbors, &d.denoise.to_string(), "largest", d.max_points)?;
    cfg.operator = match operator {
        "stars" => CloudOperator::Stars,
        "reference" => CloudOperator::Reference,
        "cells" => CloudOperator::Cells,
        o => {
            return Err(value_error(format!(
                "operator must be \"stars\", \"cells\" or \"reference\", got {o:?}"
            )))
        }
    };
    Ok(cfg)
}

/// `laplacian(V, F, kind, mollify, neighbors, operator) -> (indptr, indices, data, mass)`: the
/// stiffness A in CSC form and the lumped mass diagonal (the Python layer makes
/// scipy.sparse matrices of them). F without rows: the point-cloud operator of the points V
/// (`neighbors` each), as the build's Laplacian stage.
#[pyfunction]
fn laplacian<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    kind: &str,
    mollify: f64,
    neighbors: usize,
    operator: &str,
) -> PyResult<CscParts<'py>> {
    let cfg = laplacian_cfg(kind, mollify)?;
    let cloud = cloud_operator(neighbors, operator)?;
    let mesh = to_mesh(&v, &f)?;
    let lap = heavy(py, || {
        q::laplacian_of(&mesh, &cfg, &cloud).map_err(spectral_error)
    })?;
    let (indptr, indices, data) = lap.stiffness.into_raw_storage();
    Ok((
        PyArray1::from_vec(py, indptr.into_iter().map(|x| x as i64).collect()),
        PyArray1::from_vec(py, indices.into_iter().map(|x| x as i64).collect()),
        PyArray1::from_vec(py, data),
        PyArray1::from_vec(py, lap.mass),
    ))
}

fn eigen_params(k: usize, shift: f64, tol: f64, slices: usize) -> EigenParams {
    EigenParams {
        k,
        shift,
        tol,
        slices,
        ..EigenParams::default()
    }
}

type Pairs<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// Eigenvalues (k,) and eigenvectors (n, k) Fortran-ordered, moved without a copy.
fn pairs_arrays(
    py: Python<'_>,
    values: Vec<f64>,
    n: usize,
    vectors: Vec<f64>,
) -> PyResult<Pairs<'_>> {
    let k = values.len();
    Ok((
        PyArray1::from_vec(py, values),
        Array2::from_shape_vec((n, k).f(), vectors)
            .map_err(value_error)?
            .into_pyarray(py),
    ))
}

/// The k smallest eigenpairs of A φ = λ B φ for the Laplacian of (V, F) (of the cloud V,
/// `neighbors` each, when F has no rows).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn eigenpairs_mesh<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    kind: &str,
    mollify: f64,
    neighbors: usize,
    operator: &str,
    k: usize,
    shift: f64,
    tol: f64,
    slices: usize,
) -> PyResult<Pairs<'py>> {
    let cfg = laplacian_cfg(kind, mollify)?;
    let cloud = cloud_operator(neighbors, operator)?;
    let mesh = to_mesh(&v, &f)?;
    let params = eigen_params(k, shift, tol, slices);
    let e = heavy(py, || {
        let lap = q::laplacian_of(&mesh, &cfg, &cloud).map_err(spectral_error)?;
        spectral::smallest_eigenpairs(&lap, &params).map_err(spectral_error)
    })?;
    pairs_arrays(py, e.values, e.n, e.vectors)
}

/// The k smallest eigenpairs of A φ = λ diag(mass) φ for A given in CSC form (symmetric,
/// both triangles stored, sorted row indices: the Python layer sees to it).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn eigenpairs_operator<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    data: PyReadonlyArray1<'py, f64>,
    mass: PyReadonlyArray1<'py, f64>,
    k: usize,
    shift: f64,
    tol: f64,
    slices: usize,
) -> PyResult<Pairs<'py>> {
    let n = mass.len();
    let indptr = to_usize(indptr.as_slice()?, "L has a negative index pointer")?;
    let indices = to_usize(indices.as_slice()?, "L has a negative row index")?;
    let data = data.as_slice()?.to_vec();
    let mass = mass.as_slice()?.to_vec();
    let stiffness =
        sprs::CsMat::try_new_csc((n, n), indptr, indices, data).map_err(|(_, _, _, e)| {
            value_error(format!(
                "L is not a valid {n}×{n} sparse matrix matching M: {e}"
            ))
        })?;
    let lap = Laplacian { stiffness, mass };
    let params = eigen_params(k, shift, tol, slices);
    let e = heavy(py, || {
        spectral::smallest_eigenpairs(&lap, &params).map_err(spectral_error)
    })?;
    pairs_arrays(py, e.values, e.n, e.vectors)
}

/// Borrowed eigenpairs: values (k,) and the column-major n×k vectors (the Python layer
/// passes a Fortran-ordered float64 array).
struct EigenIn<'a> {
    values: &'a [f64],
    vectors: &'a [f64],
    n: usize,
}

fn eigen_in<'a>(
    values: &'a PyReadonlyArray1<'_, f64>,
    vectors: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<EigenIn<'a>> {
    let shape = vectors.shape();
    let (n, k) = (shape[0], shape[1]);
    if !vectors.is_fortran_contiguous() && n > 1 && k > 1 {
        return Err(value_error("evecs must be Fortran-ordered (column-major)"));
    }
    let values = values.as_slice()?;
    if values.len() != k {
        return Err(value_error(format!(
            "evals has {} entries but evecs has {k} columns",
            values.len()
        )));
    }
    Ok(EigenIn {
        values,
        vectors: vectors.as_slice()?,
        n,
    })
}

fn point_array(py: Python<'_>, d: PointDescriptors) -> PyResult<Bound<'_, PyArray2<f64>>> {
    c_array(py, d.n, d.dim, d.data)
}

/// A row-major (C-order) array that takes ownership of `data` (no copy).
fn c_array<T: numpy::Element>(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    data: Vec<T>,
) -> PyResult<Bound<'_, PyArray2<T>>> {
    Ok(Array2::from_shape_vec((rows, cols), data)
        .map_err(value_error)?
        .into_pyarray(py))
}

fn matrix_array(py: Python<'_>, m: Matrix) -> PyResult<Bound<'_, PyArray2<f64>>> {
    c_array(py, m.rows, m.cols, m.data)
}

/// Indices from numpy's int64; a negative one is a ValueError with `message`.
fn to_usize(a: &[i64], message: &str) -> PyResult<Vec<usize>> {
    a.iter()
        .map(|&x| usize::try_from(x).map_err(|_| value_error(message)))
        .collect()
}

/// A point descriptor `f(values, vectors, n)` of borrowed eigenpairs, GIL released.
fn point<'py>(
    py: Python<'py>,
    evals: &PyReadonlyArray1<'py, f64>,
    evecs: &PyReadonlyArray2<'py, f64>,
    f: impl FnOnce(&[f64], &[f64], usize) -> Result<PointDescriptors, DescriptorError> + Send,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let e = eigen_in(evals, evecs)?;
    let d = heavy(py, || f(e.values, e.vectors, e.n).map_err(value_error))?;
    point_array(py, d)
}

/// WKS point descriptors (n, dim).
#[pyfunction]
fn wks<'py>(
    py: Python<'py>,
    evals: PyReadonlyArray1<'py, f64>,
    evecs: PyReadonlyArray2<'py, f64>,
    dim: usize,
    variance: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = WksParams { dim, variance };
    point(py, &evals, &evecs, |v, x, n| descriptors::wks(v, x, n, &p))
}

/// siHKS point descriptors (n, freqs).
#[pyfunction]
fn sihks<'py>(
    py: Python<'py>,
    evals: PyReadonlyArray1<'py, f64>,
    evecs: PyReadonlyArray2<'py, f64>,
    alpha: f64,
    t: [f64; 3],
    freqs: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = SihksParams { alpha, t, freqs };
    point(py, &evals, &evecs, |v, x, n| {
        descriptors::sihks(v, x, n, &p)
    })
}

/// HKS point descriptors (n, times).
#[pyfunction]
fn hks<'py>(
    py: Python<'py>,
    evals: PyReadonlyArray1<'py, f64>,
    evecs: PyReadonlyArray2<'py, f64>,
    t: [f64; 3],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = HksParams { t };
    point(py, &evals, &evecs, |v, x, n| descriptors::hks(v, x, n, &p))
}

/// Area-weighted pooling of C-ordered point descriptors (n, dim) with the lumped mass (n,).
#[pyfunction]
fn pool<'py>(
    py: Python<'py>,
    desc: PyReadonlyArray2<'py, f64>,
    mass: PyReadonlyArray1<'py, f64>,
    normalise_points: bool,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let shape = desc.shape();
    let d = PointDescriptors {
        n: shape[0],
        dim: shape[1],
        data: desc.as_slice()?.to_vec(),
    };
    let mass = mass.as_slice()?;
    let y = heavy(py, || {
        descriptors::pool(&d, mass, normalise_points).map_err(value_error)
    })?;
    Ok(PyArray1::from_vec(py, y))
}

/// The combined descriptor: the parts concatenated, L2-normalised.
#[pyfunction]
fn combine<'py>(py: Python<'py>, parts: Vec<Vec<f64>>) -> Bound<'py, PyArray1<f64>> {
    let slices: Vec<&[f64]> = parts.iter().map(|p| p.as_slice()).collect();
    PyArray1::from_vec(py, descriptors::combine(&slices))
}

/// LMNN on the C-ordered rows of `x` with class indices `y`; returns (L, iterations,
/// initial loss, final loss, active triplets).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn lmnn_fit<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    y: PyReadonlyArray1<'py, i64>,
    k: usize,
    outdim: usize,
    max_iter: usize,
    mu: f64,
    grad_tol: f64,
) -> PyResult<Fitted<'py>> {
    let shape = x.shape();
    let xm = Matrix {
        rows: shape[0],
        cols: shape[1],
        data: x.as_slice()?.to_vec(),
    };
    let labels = to_usize(y.as_slice()?, "class indices must be >= 0")?;
    let params = LmnnParams {
        k,
        outdim,
        max_iter,
        mu,
        grad_tol,
    };
    let model = heavy(py, || params.fit(&xm, &labels).map_err(learn_error))?;
    let l = matrix_array(py, model.l)?;
    Ok((
        l,
        model.iterations,
        model.initial_loss,
        model.final_loss,
        model.active_triplets,
    ))
}

fn observer(progress: bool) -> Arc<dyn Observer> {
    if progress {
        Arc::new(csd::cli::progress::Bars::new(false))
    } else {
        Arc::new(Silent)
    }
}

fn load_pipeline(pipeline: &Path, sets: &[String]) -> PyResult<LoadedPipeline> {
    csd::engine::load(pipeline, sets).map_err(|e| build_error(pipeline, BuildError::Config(e)))
}

fn cache_dir(cache: Option<PathBuf>) -> PathBuf {
    csd::cli::cache_dir(&cache)
}

/// What `build` and `open` run: loads the pipeline (with its overrides) and builds it on
/// an engine over `cache` as `csd build` does; returns the engine and the summary JSON.
fn run_build(
    pipeline: &Path,
    cache: Option<PathBuf>,
    sets: &[String],
    jobs: Option<usize>,
    keep_going: bool,
    progress: bool,
) -> PyResult<(LoadedPipeline, Engine, String)> {
    let lp = load_pipeline(pipeline, sets)?;
    let mut eng = Engine::new(&cache_dir(cache), jobs, observer(progress))
        .map_err(|e| build_error(pipeline, e))?;
    let opts = BuildOptions { jobs, keep_going };
    let summary = eng
        .build(&lp, &opts)
        .map_err(|e| build_error(pipeline, e))?;
    let json = serde_json::to_string_pretty(&summary).map_err(value_error)?;
    Ok((lp, eng, json))
}

/// `build(pipeline, cache, sets, jobs, keep_going, progress) -> summary JSON`: what
/// `csd build` does.
#[pyfunction]
#[pyo3(signature = (pipeline, cache, sets, jobs, keep_going, progress))]
fn build(
    py: Python<'_>,
    pipeline: PathBuf,
    cache: Option<PathBuf>,
    sets: Vec<String>,
    jobs: Option<usize>,
    keep_going: bool,
    progress: bool,
) -> PyResult<String> {
    heavy(py, || {
        run_build(&pipeline, cache, &sets, jobs, keep_going, progress).map(|(_, _, json)| json)
    })
}

/// A built pipeline opened from its cache: the build ran on open (computing only what the
/// cache lacks) and every accessor loads the stored artifacts.
#[pyclass(module = "csd._csd")]
struct Dataset {
    eng: Mutex<Engine>,
    lp: LoadedPipeline,
    summary: String,
    /// The last build's dataset (shapes kept, model-id order) and its salsa inputs.
    ds: ResolvedDataset,
    dsi: q::DatasetInput,
    settings: q::Settings,
}

fn stage_error(e: q::StageError) -> PyErr {
    value_error(e)
}

impl Dataset {
    fn engine(&self) -> PyResult<MutexGuard<'_, Engine>> {
        self.eng
            .lock()
            .map_err(|_| PyRuntimeError::new_err("an earlier call on this dataset panicked"))
    }

    /// Shape `i`'s salsa input (registered by the build) and a database handle.
    fn shape(&self, i: usize) -> PyResult<(q::ShapeInput, q::Database)> {
        if self.lp.pipeline.dataset.descriptors.is_some() {
            return Err(value_error(
                "this pipeline imports precomputed descriptors: it has no meshes or eigenpairs",
            ));
        }
        let n = self.ds.files.len();
        let path =
            self.ds.files.get(i).ok_or_else(|| {
                PyIndexError::new_err(format!("shape {i} is out of range 0..{n}"))
            })?;
        let mut eng = self.engine()?;
        let shape = eng
            .shape_input(path)
            .map_err(|e| build_error(&self.lp.file, e))?;
        Ok((shape, eng.db().clone()))
    }

    fn db(&self) -> PyResult<q::Database> {
        Ok(self.engine()?.db().clone())
    }
}

#[pymethods]
impl Dataset {
    #[new]
    #[pyo3(signature = (pipeline, cache, sets, jobs, keep_going, progress))]
    fn new(
        py: Python<'_>,
        pipeline: PathBuf,
        cache: Option<PathBuf>,
        sets: Vec<String>,
        jobs: Option<usize>,
        keep_going: bool,
        progress: bool,
    ) -> PyResult<Dataset> {
        heavy(py, || {
            let (lp, eng, summary) =
                run_build(&pipeline, cache, &sets, jobs, keep_going, progress)?;
            let none = || PyRuntimeError::new_err("the build made no dataset");
            let ds = eng.last_dataset().ok_or_else(none)?.clone();
            let dsi = eng.dataset_input().ok_or_else(none)?;
            let settings = eng.settings().ok_or_else(none)?;
            Ok(Dataset {
                eng: Mutex::new(eng),
                lp,
                summary,
                ds,
                dsi,
                settings,
            })
        })
    }

    /// The build summary (JSON) of the build that ran on open.
    fn summary_json(&self) -> String {
        self.summary.clone()
    }

    /// The descriptor matrix X (shapes × dimension), rows in model-id order.
    fn descriptor_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let db = self.db()?;
        let dsi = self.dsi;
        let m = heavy(py, move || {
            q::descriptor_matrix(&db, dsi).map_err(stage_error)
        })?;
        matrix_array(py, (*m.x).clone())
    }

    /// Class index of every shape (into `class_names`).
    fn labels(&self) -> Vec<usize> {
        self.ds.labels.clone()
    }

    fn class_names(&self) -> Vec<String> {
        self.ds.class_names.clone()
    }

    fn model_ids(&self) -> Vec<u64> {
        self.ds.model_ids.clone()
    }

    fn files(&self) -> Vec<PathBuf> {
        self.ds.files.clone()
    }

    /// The dataset scale the descriptors used.
    fn scale(&self) -> PyResult<f64> {
        Ok(self.settings.scale(&self.db()?))
    }

    /// Shape `i`'s stored eigenpairs: at the dataset scale (what the descriptors read,
    /// `scaled = True`) or as stored (unit area); plus the area in file units.
    fn eigenpairs<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        scaled: bool,
    ) -> PyResult<StoredPairs<'py>> {
        // Reading and hashing the mesh file is I/O: without the GIL.
        let (shape, db) = heavy(py, || self.shape(i))?;
        let settings = self.settings;
        let (values, vectors, n, area) = heavy(py, move || {
            let e = q::load_eigen(&db, settings, shape).map_err(stage_error)?;
            let (values, vectors) = if scaled {
                e.at_scale(settings.scale(&db))
            } else {
                (
                    e.values.clone(),
                    e.vectors.iter().map(|&v| f64::from(v)).collect(),
                )
            };
            Ok((values, vectors, e.n, e.area))
        })?;
        let (v, f) = pairs_arrays(py, values, n, vectors)?;
        Ok((v, f, area))
    }

    /// Shape `i`'s mesh after the mesh stage (file units), as stored.
    fn mesh<'py>(&self, py: Python<'py>, i: usize) -> PyResult<MeshArrays<'py>> {
        // Reading and hashing the mesh file is I/O: without the GIL.
        let (shape, db) = heavy(py, || self.shape(i))?;
        let settings = self.settings;
        let m = heavy(py, move || {
            Ok(q::load_mesh(&db, settings, shape)
                .map_err(stage_error)?
                .mesh
                .clone())
        })?;
        mesh_arrays(py, m)
    }

    /// The LMNN model of split `s`: (L, train indices, test indices).
    fn lmnn<'py>(&self, py: Python<'py>, s: u32) -> PyResult<SplitModel<'py>> {
        if self.lp.pipeline.learn.method != LearnMethod::Lmnn {
            return Err(value_error(
                "this pipeline learns no metric (learn.method = \"none\")",
            ));
        }
        let splits = self.lp.pipeline.eval.splits as u32;
        if s >= splits {
            return Err(PyIndexError::new_err(format!(
                "split {s} is out of range 0..{splits}"
            )));
        }
        let db = self.db()?;
        let dsi = self.dsi;
        let a = heavy(py, move || q::load_lmnn(&db, dsi, s).map_err(stage_error))?;
        let l = matrix_array(py, a.model.l.clone())?;
        Ok((l, a.split.train.clone(), a.split.test.clone()))
    }
}

/// The `csd` command of the package (`csd._cli`, the wheel's console script): `argv` (the
/// program name first) parsed and run exactly as the binary does; returns its exit status.
/// `program` is the script that `csd slurm`'s job scripts call.
#[pyfunction]
fn cli(py: Python<'_>, argv: Vec<OsString>, program: PathBuf) -> i32 {
    py.detach(|| {
        // A panic: the hook has printed it, and 101 is the binary's status for one.
        let code =
            catch_unwind(AssertUnwindSafe(|| csd::cli::run_args(argv, program))).unwrap_or(101);
        // The binary's exit flushes Rust's line-buffered stdout; Python's does not.
        let _ = std::io::stdout().flush();
        code
    })
}

/// Panics inside the guard: the tests check it arrives as a `RuntimeError`.
#[pyfunction]
fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    heavy(py, || -> PyResult<()> { panic!("a deliberate panic") })
}

#[pymodule]
fn _csd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(prepare_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(prepare_points, m)?)?;
    m.add_function(wrap_pyfunction!(laplacian, m)?)?;
    m.add_function(wrap_pyfunction!(eigenpairs_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(eigenpairs_operator, m)?)?;
    m.add_function(wrap_pyfunction!(wks, m)?)?;
    m.add_function(wrap_pyfunction!(sihks, m)?)?;
    m.add_function(wrap_pyfunction!(hks, m)?)?;
    m.add_function(wrap_pyfunction!(pool, m)?)?;
    m.add_function(wrap_pyfunction!(combine, m)?)?;
    m.add_function(wrap_pyfunction!(lmnn_fit, m)?)?;
    m.add_function(wrap_pyfunction!(build, m)?)?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_class::<Dataset>()?;
    m.add("DEFAULT_MOLLIFY", csd::spectral::DEFAULT_MOLLIFY_FACTOR)?;
    let cloud = CloudCfg::default();
    m.add("DEFAULT_NEIGHBORS", cloud.neighbors)?;
    m.add("DEFAULT_DENOISE", cloud.denoise.to_string())?;
    m.add("DEFAULT_MAX_POINTS", cloud.max_points)?;
    Ok(())
}

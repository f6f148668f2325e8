//! The dataflow: the stages, their keys and the salsa queries of the dataset stages.
//!
//! Every artifact is named by a content [`Key`] derived from the stage name, its algorithm
//! version, its canonical parameters and its input keys, so it is known before any work.
//! Per-shape keys are plain functions of the inputs ([`shape_keys`]); [`ensure_shape`] makes
//! sure one shape's artifacts exist in the [`Store`], computing only the absent ones, and
//! keeps nothing of the shape in memory afterwards. Dataset stages are tracked functions
//! returning keys (the descriptor matrix, [`view_matrix`], is the one memoised value): salsa
//! gives in-process dependency tracking and early cutoff (a parameter change re-runs only the
//! queries that read it; an unchanged key stops propagation); the store gives persistence.
//!
//! `load_*` functions fetch a stage's value (verified by its content hash) and recompute it
//! when the stored file is missing or corrupt.
use super::config::{
    Descriptor, EigenCfg, EvalCfg, HksCfg, LaplacianCfg, LaplacianKind, LearnCfg, LearnMethod,
    MeshCfg, PointStore, SihksCfg, Tunable, WksCfg,
};
use super::key::Key;
use super::log::{BuildLog, Observer};
use super::store::{Store, StoreError};
use crate::descriptors::{self, PointDescriptors};
use crate::eval::tuning::{self, TrialParams, TrialScore};
use crate::eval::{self, RetrievalMetrics, Split};
use crate::learn::search::{best_trial, BayesOpt, IntBox};
use crate::learn::{self, LmnnModel, LmnnParams};
use crate::linalg::{Matrix, Rows};
use crate::mesh::{self, Mesh, MeshFormat};
use crate::spectral::{self, EigenStats, Eigenpairs, Laplacian};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Algorithm versions: bump one when its stage's output changes for the same inputs.
pub mod version {
    pub const MESH: u32 = 2;
    pub const LAPLACIAN: u32 = 1;
    pub const EIGEN: u32 = 5;
    pub const WKS: u32 = 3;
    pub const SIHKS: u32 = 3;
    pub const HKS: u32 = 3;
    pub const POOLED: u32 = 1;
    pub const LMNN: u32 = 2;
    pub const METRICS: u32 = 1;
    pub const IMPORT: u32 = 1;
    pub const SEARCH: u32 = 2;
    pub const TRIAL: u32 = 2;
    pub const SCALE: u32 = 1;
    pub const THUMBNAIL: u32 = 1;
}

/// A failure of one stage, for one shape or for the dataset; never stored in the cache.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{origin}: {message}")]
pub struct StageError {
    /// The file (mesh, labels) or `dataset` the error is about.
    pub origin: String,
    pub stage: &'static str,
    pub message: String,
}

impl StageError {
    fn new(origin: impl Into<String>, stage: &'static str, message: impl ToString) -> Self {
        StageError {
            origin: origin.into(),
            stage,
            message: message.to_string(),
        }
    }
}

/// Everything a query may use besides its inputs: the store and the build log.
pub struct Context {
    pub store: Store,
    pub log: BuildLog,
    pub observer: Arc<dyn Observer>,
    /// Derive keys only, compute nothing (what `csd cache gc` uses to find live artifacts).
    pub dry_run: bool,
}

#[salsa::db]
pub trait Db: salsa::Database {
    fn ctx(&self) -> &Context;
}

/// The salsa database. Clones share storage and context (one per rayon worker).
#[salsa::db]
#[derive(Clone)]
pub struct Database {
    storage: salsa::Storage<Self>,
    ctx: Arc<Context>,
}

impl Database {
    pub fn new(store: Store, observer: Arc<dyn Observer>, dry_run: bool) -> Self {
        let ctx = Arc::new(Context {
            store,
            log: BuildLog::default(),
            observer,
            dry_run,
        });
        Database {
            storage: salsa::Storage::default(),
            ctx,
        }
    }
}

#[salsa::db]
impl salsa::Database for Database {}

#[salsa::db]
impl Db for Database {
    fn ctx(&self) -> &Context {
        &self.ctx
    }
}

/// One mesh file of the dataset, keyed by the hash of its bytes.
#[salsa::input(debug)]
pub struct ShapeInput {
    #[returns(ref)]
    pub path: PathBuf,
    #[returns(copy)]
    pub content: Key,
}

/// Per-shape stage parameters. Each field is tracked separately: changing the WKS variance
/// invalidates only the queries that read `wks`.
#[salsa::input(debug)]
pub struct Settings {
    /// `dataset.scale`, resolved (see [`auto_scale`]); read only from the point descriptors
    /// on: meshes, Laplacians and eigenpairs are scale-free.
    #[returns(copy)]
    pub scale: f64,
    #[returns(ref)]
    pub mesh: MeshCfg,
    #[returns(ref)]
    pub laplacian: LaplacianCfg,
    #[returns(ref)]
    pub eigen: EigenCfg,
    #[returns(ref)]
    pub wks: WksCfg,
    #[returns(ref)]
    pub sihks: SihksCfg,
    #[returns(ref)]
    pub hks: HksCfg,
    #[returns(ref)]
    pub descriptors: Vec<Descriptor>,
    /// `cache.point_descriptors`: in no key (it changes what is stored, not any value).
    #[returns(copy)]
    pub points: PointStore,
}

/// The dataset-level inputs: the shapes in model-id order and their class indices.
#[salsa::input(debug)]
pub struct DatasetInput {
    #[returns(copy)]
    pub settings: Settings,
    #[returns(ref)]
    pub shapes: Vec<ShapeInput>,
    #[returns(ref)]
    pub labels: Vec<usize>,
    #[returns(ref)]
    pub learn: LearnCfg,
    #[returns(ref)]
    pub eval: EvalCfg,
    /// The pipeline's descriptor combination (`pooling.combine`).
    #[returns(ref)]
    pub combine: Vec<Descriptor>,
    /// Precomputed pooled descriptors (`dataset.descriptors`); empty for mesh pipelines.
    #[returns(ref)]
    pub imported: Vec<ImportInput>,
}

/// Index of an evaluation split.
#[salsa::interned(debug)]
pub struct SplitId<'db> {
    #[returns(copy)]
    pub index: u32,
}

// ---------------------------------------------------------------------------------------
// Artifact types (what the store holds).

/// The cleaned mesh (in file units) and what the repairs did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshArtifact {
    pub mesh: Mesh,
    pub notes: Vec<String>,
}

/// Eigenpairs as stored: values in f64, vectors in f32 (see ARCHITECTURE.md, "precision").
///
/// Scale-free: the pairs are those of the shape rescaled to unit total area (mass divided by
/// `area`, the total mass in file units). A mesh scaled by s has mass s²·area·B₁, so its pairs
/// are λ = λ₁/(s²·area) and mass-normalised φ = φ₁/(s·√area) ([`StoredEigen::at_scale`]):
/// changing `dataset.scale` recomputes no eigenpair.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StoredEigen {
    pub values: Vec<f64>,
    pub n: usize,
    pub vectors: Vec<f32>,
    /// Total mass (surface area) of the mesh in file units.
    pub area: f64,
    pub stats: EigenStats,
}

impl StoredEigen {
    fn from_pairs(e: &Eigenpairs, area: f64) -> Self {
        StoredEigen {
            values: e.values.clone(),
            n: e.n,
            vectors: e.vectors.iter().map(|&v| v as f32).collect(),
            area,
            // The factorisation's wall time is not a function of the key: stored as 0 so
            // that every writer of a key writes the same bytes.
            stats: EigenStats {
                factor_seconds: 0.0,
                ..e.stats.clone()
            },
        }
    }
    /// The eigenpairs of the mesh scaled by `s` about the origin: values λ₁/(s²·area) and
    /// vectors (column-major n×k, widened to f64) φ₁/(s·√area), as descriptors use them.
    pub fn at_scale(&self, s: f64) -> (Vec<f64>, Vec<f64>) {
        let to_area = s * s * self.area;
        let values = self.values.iter().map(|&l| l / to_area).collect();
        let c = 1.0 / to_area.sqrt();
        let vectors = self.vectors.iter().map(|&v| v as f64 * c).collect();
        (values, vectors)
    }

    /// The first eigenvalue above the null space in file units (`None` if all are ≈ 0):
    /// the one figure [`auto_scale`] reads. "≈ 0" is below 1e-8 of the largest computed value.
    pub fn first_nonzero(&self) -> Option<f64> {
        let top = self.values.last().copied().unwrap_or(0.0);
        self.values
            .iter()
            .find(|&&l| l > 1e-8 * top)
            .map(|&l| l / self.area)
    }
}

/// A learned model together with the split it was trained on.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LmnnArtifact {
    pub split: Split,
    pub model: LmnnModel,
}

/// Results of one evaluation (the baseline on all shapes, or one split).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetricsArtifact {
    pub metrics: RetrievalMetrics,
    /// kNN accuracy of test shapes against training shapes (splits only).
    pub accuracy: Option<f64>,
    /// The same kNN without learning, in the input space (splits only).
    pub euclidean_accuracy: Option<f64>,
    /// Mean interpolated precision at 11 recall levels.
    pub pr_curve: Vec<(f64, f64)>,
    /// Predicted class per test shape (splits only), in test order.
    pub predictions: Vec<usize>,
    pub test: Vec<usize>,
}

// ---------------------------------------------------------------------------------------
// Store access.

/// Loads a verified artifact or computes, stores and records it.
fn produce<T, F>(
    db: &dyn Db,
    stage: &'static str,
    key: Key,
    compute: F,
) -> Result<Arc<T>, StageError>
where
    T: Serialize + DeserializeOwned + Send + Sync + 'static,
    F: FnOnce() -> Result<T, StageError>,
{
    let ctx = db.ctx();
    match ctx.store.get::<T>(stage, &key) {
        Ok(Some(v)) => return Ok(v),
        Ok(None) => {}
        Err(e @ StoreError::Corrupt { .. }) => {
            ctx.log.note(format!("{e}; recomputing it"));
            ctx.observer.note(&format!("{e}; recomputing it"));
            ctx.store.remove(stage, &key);
        }
        Err(e) => return Err(StageError::new("cache", stage, e)),
    }
    let t0 = Instant::now();
    let value = compute()?;
    ctx.store
        .put(stage, &key, &value)
        .map_err(|e| StageError::new("cache", stage, e))?;
    ctx.log.computed(stage, key, t0.elapsed());
    let value = Arc::new(value);
    ctx.store.remember(stage, &key, value.clone());
    Ok(value)
}

/// Makes sure an artifact exists (computing it if absent); loads verify it later.
fn ensure<T, F>(db: &dyn Db, stage: &'static str, key: Key, compute: F) -> Result<Key, StageError>
where
    T: Serialize + DeserializeOwned + Send + Sync + 'static,
    F: FnOnce() -> Result<T, StageError>,
{
    if !db.ctx().dry_run && !db.ctx().store.contains(stage, &key) {
        produce(db, stage, key, compute)?;
    }
    db.ctx().observer.stage_progress(stage);
    Ok(key)
}

fn origin(db: &dyn Db, shape: ShapeInput) -> String {
    shape.path(db).display().to_string()
}

// ---------------------------------------------------------------------------------------
// Per-shape stages.
//
// The per-shape chain is plain functions, not salsa queries: its keys are derived straight
// from the inputs (a few blake3 hashes, no I/O), so nothing per shape stays in memory once a
// shape is done (salsa's memo, dependency edges and interned arguments of each per-shape
// query cost ~2 KB per shape, 40 MB at 20,000 shapes). A dataset query that needs per-shape
// keys derives them the same way, so salsa records its reads of the settings and of each
// shape's content, and it re-runs exactly when one of those changes.

/// Key of the cleaned mesh: the file's content and the `[mesh]` section (the scale is not
/// in it: it is applied from the point descriptors on).
pub fn mesh_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    Key::derive(
        "mesh",
        version::MESH,
        settings.mesh(db),
        &[shape.content(db)],
    )
}

pub fn load_mesh(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<MeshArtifact>, StageError> {
    let key = mesh_key(db, settings, shape);
    produce(db, "mesh", key, || compute_mesh(db, settings, shape))
}

fn compute_mesh(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<MeshArtifact, StageError> {
    let path = shape.path(db);
    let at = origin(db, shape);
    let bytes = std::fs::read(path)
        .map_err(|e| StageError::new(&at, "mesh", format!("cannot read: {e}")))?;
    if Key::of_bytes(&bytes) != shape.content(db) {
        return Err(StageError::new(
            &at,
            "mesh",
            "the file changed during the build; run it again",
        ));
    }
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        StageError::new(
            &at,
            "mesh",
            "unknown mesh format (expected .obj, .off, .ply or .stl)",
        )
    })?;
    let raw = mesh::parse_mesh(&bytes, format).map_err(|e| StageError::new(&at, "mesh", e))?;
    let mut notes = Vec::new();
    let m = prepare_mesh(raw, settings.mesh(db), &at, &mut notes)?;
    for n in &notes {
        db.ctx().log.note(n.clone());
        db.ctx().observer.note(n);
    }
    Ok(MeshArtifact { mesh: m, notes })
}

/// The mesh stage's work on a parsed mesh (also what `csd spectrum` runs), each change one
/// note: weld coincident vertices (within `mesh::weld::WELD_TOL_REL` of the bounding-box
/// diagonal), the standard repairs, the largest component (`mesh.components`), hole filling
/// (`mesh.fill_holes`), decimation (`mesh.target_faces`). Isolated vertices and zero-area
/// remnants never reach the Laplacian.
pub fn prepare_mesh(
    raw: Mesh,
    cfg: &MeshCfg,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    let params = mesh::clean::CleanParams {
        components: cfg.components,
        ..Default::default()
    };
    let (mut m, report) =
        mesh::clean::clean(raw, &params).map_err(|e| StageError::new(at, "mesh", e))?;
    if !report.is_empty() {
        notes.push(format!("{at}: repaired: {report}"));
    }
    if cfg.fill_holes > 0 {
        let (filled, holes) = mesh::holes::fill_holes(&m, cfg.fill_holes);
        if !holes.is_closed() {
            notes.push(format!("{at}: {holes}"));
        }
        m = filled;
    }
    if let Some(target) = cfg.target_faces {
        m = decimate_mesh(m, target, at, notes)?;
    }
    let components = mesh::repair::connected_components(&m);
    if components > 1 {
        notes.push(format!(
            "{at}: note: {components} connected components (each adds a zero eigenvalue)"
        ));
    }
    let nm = mesh::repair::non_manifold_edges(&m);
    if nm > 0 {
        notes.push(format!("{at}: note: {nm} non-manifold edges"));
    }
    Ok(m)
}

/// `mesh.target_faces`: quadric edge collapse, then the largest component, then the
/// standard repairs again (a collapse can leave a degenerate or duplicate face).
fn decimate_mesh(
    m: Mesh,
    target: usize,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    let (d, r) = mesh::decimate::decimate(&m, target);
    if r.faces_after != r.faces_before {
        notes.push(format!(
            "{at}: decimated {} → {} faces (target {target})",
            r.faces_before, r.faces_after
        ));
    }
    let (d, dropped) = mesh::decimate::largest_component(&d);
    if dropped > 0 {
        notes.push(format!(
            "{at}: kept the largest component, dropped {dropped} other(s)"
        ));
    }
    let (d, report) = mesh::repair::repair(d).map_err(|e| StageError::new(at, "mesh", e))?;
    if !report.is_empty() {
        notes.push(format!("{at}: repaired after decimation: {report}"));
    }
    Ok(d)
}

/// A shape's picture ([`crate::render`]): PNG bytes of the cleaned mesh in its canonical view.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ThumbnailArtifact {
    pub png: Vec<u8>,
}

/// Key of a shape's thumbnail: the cleaned mesh's key and the view (size and angles). Not
/// part of [`shape_keys`]: a plain build never computes one; reports and `csd query
/// --report` ask for them.
pub fn thumbnail_key(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    view: &crate::render::ViewParams,
) -> Key {
    Key::derive(
        "thumbnail",
        version::THUMBNAIL,
        view,
        &[mesh_key(db, settings, shape)],
    )
}

/// The shape's thumbnail, drawn from its (cached) cleaned mesh when not stored yet.
pub fn load_thumbnail(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    view: &crate::render::ViewParams,
) -> Result<Arc<ThumbnailArtifact>, StageError> {
    let key = thumbnail_key(db, settings, shape, view);
    produce(db, "thumbnail", key, || {
        let m = load_mesh(db, settings, shape)?;
        let png = crate::render::render_png(&m.mesh, view)
            .map_err(|e| StageError::new(origin(db, shape), "thumbnail", e))?;
        Ok(ThumbnailArtifact { png })
    })
}

fn laplacian_key_of(db: &dyn Db, settings: Settings, mesh: Key) -> Key {
    let c = settings.laplacian(db);
    match c.kind {
        // The cotangent operator's key is what it was before `laplacian.kind` existed.
        LaplacianKind::Cotan => Key::derive(
            "laplacian",
            version::LAPLACIAN,
            &"cotangent+lumped",
            &[mesh],
        ),
        LaplacianKind::Robust => Key::derive(
            "laplacian",
            version::LAPLACIAN,
            &("robust", c.mollify),
            &[mesh],
        ),
    }
}

pub fn laplacian_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    laplacian_key_of(db, settings, mesh_key(db, settings, shape))
}

pub fn load_laplacian(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<Laplacian>, StageError> {
    let key = laplacian_key(db, settings, shape);
    produce(db, "laplacian", key, || {
        compute_laplacian(db, settings, shape)
    })
}

fn compute_laplacian(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Laplacian, StageError> {
    let m = load_mesh(db, settings, shape)?;
    laplacian_of(&m.mesh, settings.laplacian(db))
        .map_err(|e| StageError::new(origin(db, shape), "laplacian", e))
}

/// The operator `laplacian.kind` names.
pub fn laplacian_of(m: &Mesh, c: &LaplacianCfg) -> Result<Laplacian, spectral::SpectralError> {
    match c.kind {
        LaplacianKind::Cotan => spectral::cotangent_laplacian(m),
        LaplacianKind::Robust => spectral::robust_laplacian(m, c.mollify),
    }
}

fn eigen_key_of(db: &dyn Db, settings: Settings, laplacian: Key) -> Key {
    Key::derive("eigen", version::EIGEN, settings.eigen(db), &[laplacian])
}

pub fn eigen_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    eigen_key_of(db, settings, laplacian_key(db, settings, shape))
}

pub fn load_eigen(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<StoredEigen>, StageError> {
    let key = eigen_key(db, settings, shape);
    produce(db, "eigen", key, || compute_eigen(db, settings, shape))
}

fn compute_eigen(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<StoredEigen, StageError> {
    let lap = load_laplacian(db, settings, shape)?;
    let cfg = settings.eigen(db);
    let n = lap.mass.len();
    if cfg.k >= n {
        let msg = format!(
            "eigen.k = {} needs more than {} vertices; the mesh has {n}",
            cfg.k, cfg.k
        );
        return Err(StageError::new(origin(db, shape), "eigen", msg));
    }
    let (pairs, area) = unit_area_eigenpairs(&lap, &cfg.params())
        .map_err(|e| StageError::new(origin(db, shape), "eigen", e))?;
    Ok(StoredEigen::from_pairs(&pairs, area))
}

/// The smallest eigenpairs of the shape rescaled to unit area (mass B / area, area = Σ B):
/// the stored, scale-free form (see [`StoredEigen`]). Returns them with the area.
pub fn unit_area_eigenpairs(
    lap: &Laplacian,
    params: &spectral::EigenParams,
) -> Result<(Eigenpairs, f64), spectral::SpectralError> {
    let area: f64 = lap.mass.iter().sum();
    let unit = Laplacian {
        stiffness: lap.stiffness.clone(),
        mass: lap.mass.iter().map(|&m| m / area).collect(),
    };
    Ok((spectral::smallest_eigenpairs(&unit, params)?, area))
}

/// The stage name of a point descriptor.
pub fn point_stage(d: Descriptor) -> &'static str {
    d.name()
}

fn point_key_of(db: &dyn Db, settings: Settings, d: Descriptor, eigen: Key) -> Key {
    let s = settings.scale(db);
    match d {
        Descriptor::Wks => Key::derive("wks", version::WKS, &(settings.wks(db), s), &[eigen]),
        Descriptor::Sihks => {
            Key::derive("sihks", version::SIHKS, &(settings.sihks(db), s), &[eigen])
        }
        Descriptor::Hks => Key::derive("hks", version::HKS, &(settings.hks(db), s), &[eigen]),
    }
}

pub fn point_key(db: &dyn Db, settings: Settings, shape: ShapeInput, d: Descriptor) -> Key {
    point_key_of(db, settings, d, eigen_key(db, settings, shape))
}

/// Which point descriptor (interned so it can be a query argument).
#[salsa::interned(debug)]
pub struct DescriptorId<'db> {
    #[returns(copy)]
    pub descriptor: Descriptor,
}

/// A shape's point descriptors in f64: from the in-process memo, a stored f64 artifact
/// (the same bits as computing them: the input is the stored eigen artifact), or computed.
/// A computed value is recorded under the point key whatever `cache.point_descriptors`
/// says, stored as computed with "f64", rounded to f32 under [`point_f32_key`] with "f32",
/// not at all with "none"; it is memoised for the pooling that follows either way. Pooling
/// never reads the f32 copy, so no value downstream depends on the setting.
pub fn load_point(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Arc<PointDescriptors>, StageError> {
    let key = point_key(db, settings, shape, d);
    let stage = point_stage(d);
    let mode = settings.points(db);
    if mode == PointStore::F64 {
        return produce(db, stage, key, || compute_point(db, settings, shape, d));
    }
    let ctx = db.ctx();
    if let Ok(Some(v)) = ctx.store.get::<PointDescriptors>(stage, &key) {
        return Ok(v);
    }
    let t0 = Instant::now();
    let value = compute_point(db, settings, shape, d)?;
    if mode == PointStore::F32 {
        store_point_f32(db, stage, key, &value)?;
    }
    ctx.log.computed(stage, key, t0.elapsed());
    let value = Arc::new(value);
    ctx.store.remember(stage, &key, value.clone());
    Ok(value)
}

/// Point descriptors rounded to f32: what `cache.point_descriptors = "f32"` persists.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointDescriptorsF32 {
    pub n: usize,
    pub dim: usize,
    pub data: Vec<f32>,
}

/// Where the f32 copy of the point descriptors with (f64) key `point` is stored (same
/// stage folder, its own key, so an f64 artifact of the same descriptors never clashes).
pub fn point_f32_key(point: Key) -> Key {
    Key::derive("point-f32", 1, &(), &[point])
}

fn store_point_f32(
    db: &dyn Db,
    stage: &'static str,
    point: Key,
    v: &PointDescriptors,
) -> Result<(), StageError> {
    let f32s = PointDescriptorsF32 {
        n: v.n,
        dim: v.dim,
        data: v.data.iter().map(|&x| x as f32).collect(),
    };
    db.ctx()
        .store
        .put(stage, &point_f32_key(point), &f32s)
        .map(|_| ())
        .map_err(|e| StageError::new("cache", stage, e))
}

fn compute_point(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<PointDescriptors, StageError> {
    let e = load_eigen(db, settings, shape)?;
    let (values, vectors) = e.at_scale(settings.scale(db));
    let at = origin(db, shape);
    match d {
        Descriptor::Wks => {
            let c = settings.wks(db);
            let p = descriptors::WksParams {
                dim: c.dim,
                variance: c.variance,
            };
            descriptors::wks(&values, &vectors, e.n, &p)
        }
        Descriptor::Sihks => {
            let c = settings.sihks(db);
            let p = descriptors::SihksParams {
                alpha: c.alpha,
                t: c.t,
                freqs: c.freqs,
            };
            descriptors::sihks(&values, &vectors, e.n, &p)
        }
        Descriptor::Hks => {
            let c = settings.hks(db);
            let p = descriptors::HksParams { t: c.t };
            descriptors::hks(&values, &vectors, e.n, &p)
        }
    }
    .map_err(|e| StageError::new(&at, point_stage(d), e))
    .and_then(|x: PointDescriptors| {
        if x.data.iter().all(|v| v.is_finite()) {
            Ok(x)
        } else {
            Err(StageError::new(
                at,
                point_stage(d),
                "descriptor has non-finite values",
            ))
        }
    })
}

fn pooled_key_of(d: Descriptor, point: Key, laplacian: Key) -> Key {
    let normalise_points = d == Descriptor::Wks;
    Key::derive(
        "pooled",
        version::POOLED,
        &(d, normalise_points),
        &[point, laplacian],
    )
}

pub fn pooled_key(db: &dyn Db, settings: Settings, shape: ShapeInput, d: Descriptor) -> Key {
    let lap = laplacian_key(db, settings, shape);
    let point = point_key_of(db, settings, d, eigen_key_of(db, settings, lap));
    pooled_key_of(d, point, lap)
}

pub fn load_pooled(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Arc<Vec<f64>>, StageError> {
    let key = pooled_key(db, settings, shape, d);
    produce(db, "pooled", key, || compute_pooled(db, settings, shape, d))
}

fn compute_pooled(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Vec<f64>, StageError> {
    let point = load_point(db, settings, shape, d)?;
    let lap = load_laplacian(db, settings, shape)?;
    // PAPER.md §3: WKS point vectors are L2-normalised before pooling, siHKS (and HKS) not.
    descriptors::pool(&point, &lap.mass, d == Descriptor::Wks)
        .map_err(|e| StageError::new(origin(db, shape), "pooled", e))
}

/// The keys of one shape's whole chain (what the build counts as needed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeKeys {
    pub mesh: Key,
    pub laplacian: Key,
    pub eigen: Key,
    pub point: Vec<(Descriptor, Key)>,
    pub pooled: Vec<(Descriptor, Key)>,
}

impl ShapeKeys {
    /// Every (stage, key) of the chain in a fixed order: mesh, laplacian, eigen, then per
    /// descriptor its point stage and its pooled artifact. [`Computed`] bits follow it.
    pub fn artifacts(&self) -> impl Iterator<Item = (&'static str, Key)> + '_ {
        let pairs = self
            .point
            .iter()
            .zip(&self.pooled)
            .flat_map(|(&(d, p), &(_, q))| [(point_stage(d), p), ("pooled", q)]);
        [
            ("mesh", self.mesh),
            ("laplacian", self.laplacian),
            ("eigen", self.eigen),
        ]
        .into_iter()
        .chain(pairs)
    }
}

/// The keys of one shape's chain, derived without I/O.
pub fn shape_keys(db: &dyn Db, settings: Settings, shape: ShapeInput) -> ShapeKeys {
    let mesh = mesh_key(db, settings, shape);
    let laplacian = laplacian_key_of(db, settings, mesh);
    let eigen = eigen_key_of(db, settings, laplacian);
    let mut point = Vec::new();
    let mut pooled = Vec::new();
    for &d in settings.descriptors(db) {
        let p = point_key_of(db, settings, d, eigen);
        point.push((d, p));
        pooled.push((d, pooled_key_of(d, p, laplacian)));
    }
    ShapeKeys {
        mesh,
        laplacian,
        eigen,
        point,
        pooled,
    }
}

/// Which artifacts of a shape's chain this build computed, one bit per entry of
/// [`ShapeKeys::artifacts`] (at most 3 + 2·3 of them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Computed(pub u16);

impl Computed {
    pub fn has(self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
}

/// Makes sure every artifact of one shape's chain is stored, computing the missing ones in
/// dataflow order (an artifact's compute loads its inputs, recomputing a corrupt one).
/// Returns what was computed for this shape; the build log keeps no per-shape keys.
/// Which part of a shape's chain [`ensure_shape`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainPart {
    All,
    /// The scale-free stages (mesh, laplacian, eigen): what a build with
    /// `dataset.scale = "auto"` needs of every shape before the factor is known.
    Spectral,
    /// Point descriptors and pooling (their inputs are loaded, recomputed if missing).
    Descriptors,
}

pub fn ensure_shape(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    part: ChainPart,
) -> Result<Computed, StageError> {
    let keys = shape_keys(db, settings, shape);
    let chain = || -> Result<(), StageError> {
        if part != ChainPart::Descriptors {
            ensure(db, "mesh", keys.mesh, || compute_mesh(db, settings, shape))?;
            ensure(db, "laplacian", keys.laplacian, || {
                compute_laplacian(db, settings, shape)
            })?;
            ensure(db, "eigen", keys.eigen, || {
                compute_eigen(db, settings, shape)
            })?;
        }
        if part == ChainPart::Spectral {
            return Ok(());
        }
        for (&(d, point), &(_, pooled)) in keys.point.iter().zip(&keys.pooled) {
            match settings.points(db) {
                PointStore::F64 => {
                    ensure(db, point_stage(d), point, || {
                        compute_point(db, settings, shape, d)
                    })?;
                }
                // Made only when the pooled artifact is (by `load_point`, inside its
                // compute); an existing pooled artifact needs no point descriptors.
                PointStore::None => db.ctx().observer.stage_progress(point_stage(d)),
                PointStore::F32 => {
                    let f32_key = point_f32_key(point);
                    if !db.ctx().dry_run && !db.ctx().store.contains(point_stage(d), &f32_key) {
                        load_point(db, settings, shape, d)?;
                        if !db.ctx().store.contains(point_stage(d), &f32_key) {
                            // Loaded from an f64 artifact: round that.
                            let v = load_point(db, settings, shape, d)?;
                            store_point_f32(db, point_stage(d), point, &v)?;
                        }
                    }
                    db.ctx().observer.stage_progress(point_stage(d));
                }
            }
            ensure(db, "pooled", pooled, || {
                compute_pooled(db, settings, shape, d)
            })?;
        }
        Ok(())
    };
    let result = chain();
    // Taken also on failure, so that the log does not grow with failing shapes.
    let computed = Computed(db.ctx().log.take_computed(keys.artifacts()));
    result.map(|()| computed)
}

/// The first non-zero eigenvalue of a shape in file units (`None` if all its values are ≈ 0
/// or it fails). Loads the eigen artifact, recomputing a corrupt one, so that the factor
/// [`auto_scale`] derives never depends on the state of the cache; a dry run (gc) computes
/// nothing and reads what is stored.
pub fn stored_first_nonzero(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Option<f64> {
    if db.ctx().dry_run {
        let key = eigen_key(db, settings, shape);
        return match db.ctx().store.get::<StoredEigen>("eigen", &key) {
            Ok(Some(e)) => e.first_nonzero(),
            _ => None,
        };
    }
    load_eigen(db, settings, shape).ok()?.first_nonzero()
}

/// The factor `dataset.scale = "auto"` derived, stored as a dataset-level artifact keyed by
/// every shape's eigen key and the siHKS window, so a warm build reads one small file instead
/// of every eigenbasis.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScaleArtifact {
    /// `None` when no shape has a non-zero eigenvalue.
    pub factor: Option<f64>,
    /// Shapes whose first non-zero eigenvalue entered the median.
    pub shapes: usize,
}

pub fn auto_scale_key(db: &dyn Db, settings: Settings, shapes: &[ShapeInput]) -> Key {
    let eigen: Vec<Key> = shapes.iter().map(|&s| eigen_key(db, settings, s)).collect();
    let c = settings.sihks(db);
    Key::derive("scale", version::SCALE, &(c.alpha, c.t[0], c.t[1]), &eigen)
}

/// `dataset.scale = "auto"`: s = √(median λ₁ · α^((τ₀+τ₁)/2)) over the shapes' first non-zero
/// eigenvalues λ₁ in file units, where α^τ₀ … α^τ₁ are the siHKS times (`descriptors.sihks`).
/// Scaling by s gives λ₁/s², so the median shape's slowest mode e^{−λ₁t} decays at the
/// geometric centre of the window: siHKS then sees the whole decay of the spectrum (at
/// PAPER.md's window 2¹…2²⁰ the centre is 2^10.5 ≈ 1448; a 1.7 m human, λ₁ ≈ 2.4 m⁻², gets
/// s ≈ 59, against the hand-picked 50–100 of `pipelines/humans.toml` and the issue's
/// measurements). One factor for the dataset keeps relative sizes, which the descriptors
/// compare. `None` when no shape has a non-zero eigenvalue.
pub fn auto_scale(first_nonzero: &[f64], sihks: &SihksCfg) -> Option<f64> {
    let mut l: Vec<f64> = first_nonzero
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    if l.is_empty() {
        return None;
    }
    l.sort_by(f64::total_cmp);
    let m = l.len();
    let median = if m % 2 == 1 {
        l[m / 2]
    } else {
        0.5 * (l[m / 2 - 1] + l[m / 2])
    };
    let centre = sihks.alpha.powf(0.5 * (sihks.t[0] + sihks.t[1]));
    Some((median * centre).sqrt())
}

// ---------------------------------------------------------------------------------------
// Dataset stages.
//
// Every dataset stage is evaluated for a [`View`]: a descriptor combination and whether LMNN
// is learned. The pipeline's own result is the main view (`pooling.combine`, `learn.method`);
// `learn.ablation` adds the views of Table 3 (WKS, siHKS, CSD, each without and with LMNN),
// which share the per-shape artifacts and the per-descriptor pooled matrices.

/// A precomputed pooled-descriptor file (`dataset.descriptors`), keyed by its bytes.
#[salsa::input(debug)]
pub struct ImportInput {
    #[returns(copy)]
    pub descriptor: Descriptor,
    #[returns(ref)]
    pub path: PathBuf,
    #[returns(copy)]
    pub content: Key,
    /// The `.cla` the rows must match (named in errors).
    #[returns(ref)]
    pub labels_file: PathBuf,
}

/// What a dataset stage evaluates: which pooled descriptors are combined, and whether LMNN
/// is learned (`false`: kNN and retrieval in the descriptor space).
#[salsa::interned(debug)]
pub struct View<'db> {
    #[returns(ref)]
    pub combine: Vec<Descriptor>,
    #[returns(copy)]
    pub lmnn: bool,
}

/// The pipeline's own view: `pooling.combine` with `learn.method`.
pub fn main_view(db: &dyn Db, ds: DatasetInput) -> View<'_> {
    View::new(
        db,
        ds.combine(db).clone(),
        ds.learn(db).method == LearnMethod::Lmnn,
    )
}

/// A candidate point of the hyperparameter search, `[k, outdim, max_iter, knn]`.
#[salsa::interned(debug)]
pub struct TrialPoint<'db> {
    #[returns(ref)]
    pub point: Vec<usize>,
}

/// The descriptor matrix (rows = shapes in model-id order), with its content key.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorMatrix {
    pub key: Key,
    pub x: Arc<Matrix>,
}

/// One evaluated point of the search.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TrialRecord {
    pub k: usize,
    pub outdim: usize,
    pub max_iter: usize,
    pub knn: usize,
    pub score: TrialScore,
    pub key: Key,
}

/// The hyperparameter search of one split: its validation split, every trial in order, and
/// the chosen one (highest score, earliest on ties).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SearchArtifact {
    pub validation: Split,
    pub trials: Vec<TrialRecord>,
    pub chosen: usize,
}

impl SearchArtifact {
    pub fn best(&self) -> &TrialRecord {
        &self.trials[self.chosen]
    }
}

/// Search settings (PAPER.md §4–5 and the issue): 25 % of each training split validates,
/// 12 trials of Bayesian optimisation over k, knn ∈ 1..=15, outdim ∈ 2..=d, max_iter ∈ 10..=200.
pub mod search_space {
    pub const VALIDATION_RATIO: f64 = 0.25;
    pub const TRIALS: usize = 12;
    pub const K_MAX: usize = 15;
    pub const KNN_MAX: usize = 15;
    pub const OUTDIM_MIN: usize = 2;
    pub const MAX_ITER: (usize, usize) = (10, 200);
}

fn labels_key(db: &dyn Db, ds: DatasetInput) -> Key {
    Key::derive("labels", 1, ds.labels(db), &[])
}

fn imported(db: &dyn Db, ds: DatasetInput, d: Descriptor) -> Option<ImportInput> {
    ds.imported(db)
        .iter()
        .copied()
        .find(|i| i.descriptor(db) == d)
}

/// Key of the n × dim matrix of one pooled descriptor: an imported CSV (stored as a "pooled"
/// artifact) or the pooled keys of every shape.
#[salsa::tracked(returns(clone))]
pub fn pooled_matrix_key(
    db: &dyn Db,
    ds: DatasetInput,
    which: DescriptorId<'_>,
) -> Result<Key, StageError> {
    let d = which.descriptor(db);
    if let Some(imp) = imported(db, ds, d) {
        let n = ds.labels(db).len();
        let key = Key::derive(
            "pooled",
            version::IMPORT,
            &("csv", d, n),
            &[imp.content(db)],
        );
        return ensure(db, "pooled", key, || compute_import(db, imp, n));
    }
    let settings = ds.settings(db);
    let keys: Vec<Key> = ds
        .shapes(db)
        .iter()
        .map(|&shape| pooled_key(db, settings, shape, d))
        .collect();
    Ok(Key::derive("matrix", 1, &d, &keys))
}

fn compute_import(db: &dyn Db, imp: ImportInput, n: usize) -> Result<Matrix, StageError> {
    let path = imp.path(db);
    let at = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| StageError::new(&at, "pooled", format!("cannot read: {e}")))?;
    if Key::of_bytes(&bytes) != imp.content(db) {
        return Err(StageError::new(
            &at,
            "pooled",
            "the file changed during the build; run it again",
        ));
    }
    let labels = imp.labels_file(db).display().to_string();
    super::import::parse_bytes(&bytes, &at, n, &labels).map_err(|e| {
        StageError::new(
            &at,
            "pooled",
            e.strip_prefix(&format!("{at}: ")).unwrap_or(&e),
        )
    })
}

/// The pooled matrix of one descriptor (rows in model-id order), as imported or from the
/// pooled artifact of every shape.
pub fn load_pooled_matrix(
    db: &dyn Db,
    ds: DatasetInput,
    d: Descriptor,
) -> Result<Arc<Matrix>, StageError> {
    if let Some(imp) = imported(db, ds, d) {
        return load_imported(db, ds, d, imp);
    }
    let settings = ds.settings(db);
    let uneven = || StageError::new("dataset", "pooled", "pooled descriptors differ in length");
    let mut m = Matrix {
        rows: 0,
        cols: 0,
        data: Vec::new(),
    };
    for &shape in ds.shapes(db) {
        let row = load_pooled(db, settings, shape, d)?;
        if m.rows == 0 {
            m.cols = row.len();
            m.data.reserve_exact(ds.shapes(db).len() * m.cols);
        } else if row.len() != m.cols {
            return Err(uneven());
        }
        m.data.extend_from_slice(&row);
        m.rows += 1;
    }
    Ok(Arc::new(m))
}

/// The pooled matrix of an imported descriptor (rows in model-id order).
fn load_imported(
    db: &dyn Db,
    ds: DatasetInput,
    d: Descriptor,
    imp: ImportInput,
) -> Result<Arc<Matrix>, StageError> {
    let key = pooled_matrix_key(db, ds, DescriptorId::new(db, d))?;
    let n = ds.labels(db).len();
    produce(db, "pooled", key, || compute_import(db, imp, n))
}

/// Key of a view's descriptor matrix: its combination and the pooled matrices' keys.
#[salsa::tracked(returns(clone))]
pub fn view_matrix_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Key, StageError> {
    let combine = view.combine(db).clone();
    let mut keys = Vec::new();
    for &d in &combine {
        keys.push(pooled_matrix_key(db, ds, DescriptorId::new(db, d))?);
    }
    Ok(Key::derive("matrix", 2, &combine, &keys))
}

/// A view's descriptor matrix: per shape, the pooled descriptors of the combination
/// concatenated and L2-normalised (PAPER.md §3).
#[salsa::tracked(returns(clone))]
pub fn view_matrix<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<DescriptorMatrix, StageError> {
    let key = view_matrix_key(db, ds, view)?;
    let combine = view.combine(db);
    // Imported descriptors come as whole matrices; the others are read shape by shape, so
    // the combined matrix is the only n-row copy this makes.
    let imports: Vec<Option<Arc<Matrix>>> = combine
        .iter()
        .map(|&d| {
            imported(db, ds, d)
                .map(|imp| load_imported(db, ds, d, imp))
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let (settings, shapes) = (ds.settings(db), ds.shapes(db));
    let n = ds.labels(db).len();
    if n == 0 {
        return Err(StageError::new(
            "dataset",
            "pooled",
            "no shapes in the dataset",
        ));
    }
    let uneven = || StageError::new("dataset", "pooled", "pooled descriptors differ in length");
    let mut widths: Vec<usize> = Vec::new();
    let mut data = Vec::new();
    for i in 0..n {
        let mut loaded = Vec::with_capacity(combine.len());
        for (&d, imp) in combine.iter().zip(&imports) {
            if imp.is_none() {
                let shape = *shapes.get(i).ok_or_else(uneven)?;
                loaded.push(load_pooled(db, settings, shape, d)?);
            }
        }
        let mut from_shape = loaded.iter();
        let slices: Vec<&[f64]> = imports
            .iter()
            .map(|imp| match imp {
                Some(m) => m.row(i),
                None => from_shape.next().map_or(&[][..], |v| v.as_slice()),
            })
            .collect();
        if i == 0 {
            widths = slices.iter().map(|s| s.len()).collect();
            data.reserve_exact(n * widths.iter().sum::<usize>());
        } else if slices.iter().map(|s| s.len()).ne(widths.iter().copied()) {
            return Err(uneven());
        }
        data.extend_from_slice(&descriptors::combine(&slices));
    }
    let x = Matrix {
        rows: n,
        cols: widths.iter().sum(),
        data,
    };
    Ok(DescriptorMatrix {
        key,
        x: Arc::new(x),
    })
}

/// Key of the main view's descriptor matrix.
pub fn matrix_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    view_matrix_key(db, ds, main_view(db, ds))
}

/// The main view's descriptor matrix.
pub fn descriptor_matrix(db: &dyn Db, ds: DatasetInput) -> Result<DescriptorMatrix, StageError> {
    view_matrix(db, ds, main_view(db, ds))
}

/// The combined descriptor of one shape (PAPER.md §3: concatenation, L2-normalised) for the
/// combination `combine`.
pub fn shape_descriptor(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    combine: &[Descriptor],
) -> Result<Vec<f64>, StageError> {
    let mut parts = Vec::new();
    for &d in combine {
        parts.push(load_pooled(db, settings, shape, d)?);
    }
    let slices: Vec<&[f64]> = parts.iter().map(|p| p.as_slice()).collect();
    Ok(descriptors::combine(&slices))
}

/// Retrieval metrics among all shapes of a view, no learning.
#[salsa::tracked(returns(clone))]
pub fn view_baseline_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Key, StageError> {
    let m = view_matrix_key(db, ds, view)?;
    let key = Key::derive(
        "metrics",
        version::METRICS,
        &"baseline",
        &[m, labels_key(db, ds)],
    );
    ensure(db, "metrics", key, || compute_baseline(db, ds, view))
}

pub fn load_view_baseline<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Arc<MetricsArtifact>, StageError> {
    let key = view_baseline_key(db, ds, view)?;
    produce(db, "metrics", key, || compute_baseline(db, ds, view))
}

pub fn baseline_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    view_baseline_key(db, ds, main_view(db, ds))
}

pub fn load_baseline(db: &dyn Db, ds: DatasetInput) -> Result<Arc<MetricsArtifact>, StageError> {
    load_view_baseline(db, ds, main_view(db, ds))
}

fn compute_baseline(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
) -> Result<MetricsArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let labels = ds.labels(db);
    let err = |e: eval::EvalError| StageError::new("dataset", "metrics", e);
    // Streamed per query: no n×n matrix, so memory stays O(n) at 10⁴+ shapes.
    let (metrics, pr_curve) = eval::retrieval_evaluation(&m.x, labels, 11).map_err(err)?;
    Ok(MetricsArtifact {
        metrics,
        accuracy: None,
        euclidean_accuracy: None,
        pr_curve,
        predictions: Vec::new(),
        test: Vec::new(),
    })
}

/// Seed of split `s`: the pipeline seed plus the split index.
fn split_seed(ds_eval: &EvalCfg, s: u32) -> u64 {
    ds_eval.seed.wrapping_add(s as u64)
}

fn compute_split(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<Split, StageError> {
    let e = ds.eval(db);
    let min_train = ds.learn(db).min_train();
    eval::stratified_split(ds.labels(db), e.train_ratio, min_train, split_seed(e, s))
        .map_err(|x| StageError::new("dataset", "lmnn", x))
}

/// Whether a view's parameters are (partly) chosen by the search.
fn searches(db: &dyn Db, ds: DatasetInput, view: View<'_>) -> bool {
    let l = ds.learn(db);
    ds.eval(db).knn.is_auto()
        || (view.lmnn(db) && (l.k.is_auto() || l.outdim.is_auto() || l.max_iter.is_auto()))
}

/// The parameters the search and the final fit depend on (tunables as configured). The fit
/// does not read a fixed test-time knn (`with_knn = false`): changing it recomputes only the
/// metrics; a searched knn reaches the fit through the search key.
fn learn_params(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    with_knn: bool,
) -> serde_json::Value {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let mut v = serde_json::json!({
        "lmnn": view.lmnn(db),
        "k": l.k, "outdim": l.outdim, "max_iter": l.max_iter, "mu": l.mu,
        "train_ratio": e.train_ratio, "seed": split_seed(e, s),
    });
    if with_knn {
        v["knn"] = serde_json::json!(e.knn);
    }
    v
}

/// Key of split `s`'s search for `view`, `None` when every parameter is fixed.
#[salsa::tracked(returns(clone))]
pub fn search_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Option<Key>, StageError> {
    if !searches(db, ds, view) {
        return Ok(None);
    }
    let s = split.index(db);
    let m = view_matrix_key(db, ds, view)?;
    let params = (
        learn_params(db, ds, view, s, true),
        search_space::VALIDATION_RATIO,
        search_space::TRIALS,
        (search_space::K_MAX, search_space::KNN_MAX),
        (search_space::OUTDIM_MIN, search_space::MAX_ITER),
    );
    let key = Key::derive("search", version::SEARCH, &params, &[m, labels_key(db, ds)]);
    ensure(db, "search", key, || compute_search(db, ds, view, s)).map(Some)
}

pub fn load_search<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Option<Arc<SearchArtifact>>, StageError> {
    let Some(key) = search_key(db, ds, view, SplitId::new(db, s))? else {
        return Ok(None);
    };
    produce(db, "search", key, || compute_search(db, ds, view, s)).map(Some)
}

fn validation(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<(Split, Split), StageError> {
    let split = compute_split(db, ds, s)?;
    let seed = split_seed(ds.eval(db), s);
    let val = eval::validation_split(
        &split.train,
        ds.labels(db),
        search_space::VALIDATION_RATIO,
        seed,
    )
    .map_err(|e| StageError::new("dataset", "search", e))?;
    Ok((split, val))
}

/// The search box `[k, outdim, max_iter, knn]` of a view on a validation split: fixed
/// parameters are one-point ranges; k ≤ (smallest class of the fitting part) − 1 and knn ≤
/// that class's size, so every trial is valid; outdim never exceeds the dimension d.
fn search_box(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    val: &Split,
    d: usize,
) -> Result<IntBox, StageError> {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let labels = ds.labels(db);
    let mut counts = std::collections::BTreeMap::<usize, usize>::new();
    for &i in &val.train {
        *counts.entry(labels[i]).or_default() += 1;
    }
    let min_class = counts.values().copied().min().unwrap_or(0);
    let range = |t: Tunable, lo: usize, hi: usize| match t.fixed() {
        Some(v) => (v, v),
        None => (lo, hi.max(lo)),
    };
    let (k, outdim, max_iter) = if view.lmnn(db) {
        if l.k.is_auto() && min_class < 2 {
            return Err(StageError::new(
                "dataset",
                "search",
                "learn.k = \"auto\" needs 2 shapes per class in the fitting part of the validation split",
            ));
        }
        let o = range(l.outdim, search_space::OUTDIM_MIN.min(d), d);
        (
            range(l.k, 1, search_space::K_MAX.min(min_class.saturating_sub(1))),
            (o.0.min(d), o.1.min(d)),
            range(
                l.max_iter,
                search_space::MAX_ITER.0,
                search_space::MAX_ITER.1,
            ),
        )
    } else {
        ((0, 0), (0, 0), (0, 0))
    };
    let knn = range(e.knn, 1, search_space::KNN_MAX.min(min_class.max(1)));
    Ok(IntBox {
        lo: vec![k.0, outdim.0, max_iter.0, knn.0],
        hi: vec![k.1, outdim.1, max_iter.1, knn.1],
    })
}

fn compute_search(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<SearchArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let (_, val) = validation(db, ds, s)?;
    let space = search_box(db, ds, view, &val, m.x.cols)?;
    let bo = BayesOpt {
        trials: search_space::TRIALS,
        seed: split_seed(ds.eval(db), s),
        ..BayesOpt::default()
    };
    let mut trials = Vec::new();
    let history = bo.run(&space, |p| {
        let id = TrialPoint::new(db, p.to_vec());
        let key = trial_key(db, ds, view, SplitId::new(db, s), id)?;
        let score = produce(db, "trial", key, || compute_trial(db, ds, view, s, p))?;
        trials.push(TrialRecord {
            k: p[0],
            outdim: p[1],
            max_iter: p[2],
            knn: p[3],
            score: (*score).clone(),
            key,
        });
        Ok::<f64, StageError>(score.score)
    })?;
    let chosen = best_trial(&history)
        .ok_or_else(|| StageError::new("dataset", "search", "the search box is empty"))?;
    Ok(SearchArtifact {
        validation: val,
        trials,
        chosen,
    })
}

/// One trial of the search: fit on the validation split's fitting part, score on its
/// validation part.
#[salsa::tracked(returns(clone))]
pub fn trial_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
    point: TrialPoint<'db>,
) -> Result<Key, StageError> {
    let s = split.index(db);
    let m = view_matrix_key(db, ds, view)?;
    let (l, e) = (ds.learn(db), ds.eval(db));
    let params = (
        view.lmnn(db),
        point.point(db),
        l.mu,
        e.train_ratio,
        split_seed(e, s),
        search_space::VALIDATION_RATIO,
    );
    let key = Key::derive("trial", version::TRIAL, &params, &[m, labels_key(db, ds)]);
    let p = point.point(db).clone();
    ensure(db, "trial", key, || compute_trial(db, ds, view, s, &p))
}

fn compute_trial(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    p: &[usize],
) -> Result<TrialScore, StageError> {
    let m = view_matrix(db, ds, view)?;
    let (_, val) = validation(db, ds, s)?;
    let params = TrialParams {
        lmnn: view.lmnn(db).then(|| LmnnParams {
            k: p[0],
            outdim: p[1],
            max_iter: p[2],
            mu: ds.learn(db).mu,
            ..LmnnParams::default()
        }),
        knn: p[3],
    };
    tuning::run_trial(&m.x, ds.labels(db), &val, &params).map_err(|e| {
        StageError::new(
            "dataset",
            "trial",
            format!(
                "trial k={} outdim={} max_iter={} knn={}: {e}",
                p[0], p[1], p[2], p[3]
            ),
        )
    })
}

/// The LMNN parameters and test kNN k of a view on split `s`: the configured values, or
/// the search's choice for those that are "auto". outdim is clipped to the view's dimension
/// (the ablation's siHKS has 50 dimensions where CSD has 150).
fn chosen(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    d: usize,
) -> Result<(LmnnParams, usize), StageError> {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let best = load_search(db, ds, view, s)?.map(|a| a.best().clone());
    let pick = |t: Tunable, from: Option<usize>| t.fixed().or(from).unwrap_or(1);
    let params = LmnnParams {
        k: pick(l.k, best.as_ref().map(|b| b.k)),
        outdim: pick(l.outdim, best.as_ref().map(|b| b.outdim)).min(d),
        max_iter: pick(l.max_iter, best.as_ref().map(|b| b.max_iter)),
        mu: l.mu,
        ..LmnnParams::default()
    };
    Ok((params, pick(e.knn, best.as_ref().map(|b| b.knn))))
}

#[salsa::tracked(returns(clone))]
pub fn view_lmnn_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let s = split.index(db);
    let mut inputs = vec![view_matrix_key(db, ds, view)?, labels_key(db, ds)];
    inputs.extend(search_key(db, ds, view, split)?);
    let key = Key::derive(
        "lmnn",
        version::LMNN,
        &learn_params(db, ds, view, s, false),
        &inputs,
    );
    ensure(db, "lmnn", key, || compute_lmnn(db, ds, view, s))
}

pub fn load_view_lmnn<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Arc<LmnnArtifact>, StageError> {
    let key = view_lmnn_key(db, ds, view, SplitId::new(db, s))?;
    produce(db, "lmnn", key, || compute_lmnn(db, ds, view, s))
}

/// The main view's LMNN model key (the view learns even when `learn.method = "none"`, for
/// callers that ask for a model).
pub fn lmnn_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let view = View::new(db, ds.combine(db).clone(), true);
    view_lmnn_key(db, ds, view, split)
}

pub fn load_lmnn(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<Arc<LmnnArtifact>, StageError> {
    let view = View::new(db, ds.combine(db).clone(), true);
    load_view_lmnn(db, ds, view, s)
}

/// What `csd query` ranks against, as one artifact (one read, not n pooled loads): every
/// shape's descriptor in the query space (L applied once to all rows with learning, the
/// descriptor matrix without). Keyed by the matrix and the first split's model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DatabaseArtifact {
    pub z: Matrix,
}

pub fn database_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    let mut inputs = vec![matrix_key(db, ds)?];
    if ds.learn(db).method == LearnMethod::Lmnn {
        inputs.push(lmnn_key(db, ds, SplitId::new(db, 0))?);
    }
    Ok(Key::derive("database", 1, &(), &inputs))
}

/// The query database, stored by the first query after a build (or loaded).
pub fn load_database(db: &dyn Db, ds: DatasetInput) -> Result<Arc<DatabaseArtifact>, StageError> {
    let key = database_key(db, ds)?;
    produce(db, "database", key, || {
        let m = descriptor_matrix(db, ds)?;
        let z = match ds.learn(db).method {
            LearnMethod::Lmnn => load_lmnn(db, ds, 0)?.model.transform(&m.x),
            LearnMethod::None => (*m.x).clone(),
        };
        Ok(DatabaseArtifact { z })
    })
}

fn compute_lmnn(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<LmnnArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let split = compute_split(db, ds, s)?;
    let labels = ds.labels(db);
    let x_train = m.x.select_rows(&split.train);
    let y_train: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let (params, _) = chosen(db, ds, view, s, m.x.cols)?;
    let model = params
        .fit(&x_train, &y_train)
        .map_err(|e| StageError::new("dataset", "lmnn", e))?;
    Ok(LmnnArtifact { split, model })
}

#[salsa::tracked(returns(clone))]
pub fn view_split_metrics_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let m = view_matrix_key(db, ds, view)?;
    let e = ds.eval(db);
    let s = split.index(db);
    let learned = if view.lmnn(db) {
        view_lmnn_key(db, ds, view, split)?
    } else {
        Key::derive("identity", 1, &(e.train_ratio, split_seed(e, s)), &[])
    };
    let mut inputs = vec![learned, m, labels_key(db, ds)];
    inputs.extend(search_key(db, ds, view, split)?);
    let key = Key::derive("metrics", version::METRICS, &("split", e.knn), &inputs);
    ensure(db, "metrics", key, || {
        compute_split_metrics(db, ds, view, s)
    })
}

pub fn load_view_split_metrics<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Arc<MetricsArtifact>, StageError> {
    let key = view_split_metrics_key(db, ds, view, SplitId::new(db, s))?;
    produce(db, "metrics", key, || {
        compute_split_metrics(db, ds, view, s)
    })
}

pub fn split_metrics_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    view_split_metrics_key(db, ds, main_view(db, ds), split)
}

pub fn load_split_metrics(
    db: &dyn Db,
    ds: DatasetInput,
    s: u32,
) -> Result<Arc<MetricsArtifact>, StageError> {
    load_view_split_metrics(db, ds, main_view(db, ds), s)
}

fn compute_split_metrics(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<MetricsArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let labels = ds.labels(db);
    let (_, knn) = chosen(db, ds, view, s, m.x.cols)?;
    let (split, embedded) = if view.lmnn(db) {
        let a = load_view_lmnn(db, ds, view, s)?;
        (a.split.clone(), Some(a.model.transform(&m.x)))
    } else {
        (compute_split(db, ds, s)?, None)
    };
    let y_train: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let y_test: Vec<usize> = split.test.iter().map(|&i| labels[i]).collect();
    let err = |e: learn::LearnError| StageError::new("dataset", "metrics", e);
    // The split's parts are read in place: no n-row copies besides the embedding.
    let parts = |x| -> Result<(Rows, Rows), StageError> {
        let bad = || StageError::new("dataset", "metrics", "split index out of range");
        Ok((
            Rows::select(x, &split.train).ok_or_else(bad)?,
            Rows::select(x, &split.test).ok_or_else(bad)?,
        ))
    };
    let (x_train, x_test) = parts(&m.x)?;
    let euclid = learn::knn_classify_rows(x_train, &y_train, x_test, knn).map_err(err)?;
    let (z_train, z_test) = match &embedded {
        Some(z) => parts(z)?,
        None => (x_train, x_test),
    };
    let predictions = match &embedded {
        Some(_) => learn::knn_classify_rows(z_train, &y_train, z_test, knn).map_err(err)?,
        // Without learning the embedding is the input space: the same kNN.
        None => euclid.clone(),
    };
    let accuracy = learn::accuracy(&predictions, &y_test);
    let everr = |e: eval::EvalError| StageError::new("dataset", "metrics", e);
    // Streamed per query (no n×n matrix): O(n) memory for large test sets.
    let (metrics, pr_curve) =
        eval::retrieval_evaluation_rows(z_test, &y_test, 11).map_err(everr)?;
    Ok(MetricsArtifact {
        metrics,
        accuracy: Some(accuracy),
        euclidean_accuracy: Some(learn::accuracy(&euclid, &y_test)),
        pr_curve,
        predictions,
        test: split.test.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stretched icosphere: a spectrum without the sphere's multiplicities.
    fn ellipsoid() -> Mesh {
        let mut m = crate::procedural::primitives::icosphere(3);
        for v in &mut m.vertices {
            *v = [v[0] * 1.5, v[1], v[2] * 0.6];
        }
        m
    }

    #[test]
    fn stored_pairs_are_scale_free_and_exact_under_scaling() {
        let m = ellipsoid();
        let params = spectral::EigenParams::new(12);
        let lap = spectral::cotangent_laplacian(&m).unwrap();
        let (unit, area) = unit_area_eigenpairs(&lap, &params).unwrap();
        let stored = StoredEigen::from_pairs(&unit, area);
        for s in [0.01, 1.0, 53.7] {
            let mut scaled = m.clone();
            mesh::repair::scale(&mut scaled, s);
            let direct = spectral::smallest_eigenpairs(
                &spectral::cotangent_laplacian(&scaled).unwrap(),
                &params,
            )
            .unwrap();
            let (values, vectors) = stored.at_scale(s);
            for (a, b) in values.iter().zip(&direct.values).skip(1) {
                assert!((a - b).abs() <= 1e-8 * b, "scale {s}: {a} vs {b}");
            }
            // Mass-normalised vectors: φ_s = φ₁/(s√area), up to sign (f32 storage: 1e-6).
            let n = m.vertices.len();
            for j in [1, 5] {
                let (x, y) = (
                    &vectors[j * n..(j + 1) * n],
                    &direct.vectors[j * n..(j + 1) * n],
                );
                let sign = if x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                    -1.0
                } else {
                    1.0
                };
                let top = y.iter().fold(0.0f64, |t, v| t.max(v.abs()));
                for (a, b) in x.iter().zip(y) {
                    assert!((sign * a - b).abs() <= 1e-5 * top, "scale {s}, pair {j}");
                }
            }
        }
        // The first non-zero eigenvalue in file units is the direct one at scale 1.
        let direct = spectral::smallest_eigenpairs(&lap, &params).unwrap();
        let l1 = stored.first_nonzero().unwrap();
        assert!((l1 - direct.values[1]).abs() <= 1e-8 * l1);
    }

    #[test]
    fn auto_scale_centres_the_median_first_eigenvalue_in_the_window() {
        let sihks = SihksCfg::default(); // α = 2, τ from 1 to 20: centre 2^10.5
        let centre = 2f64.powf(10.5);
        let s = auto_scale(&[4.0, 1.0, 2.0], &sihks).unwrap();
        assert!((s - (2.0 * centre).sqrt()).abs() < 1e-12 * s);
        // Even count: the mean of the middle two; zeros and NaN are ignored.
        let s = auto_scale(&[1.0, 3.0, 0.0, f64::NAN, 100.0, 2.0], &sihks).unwrap();
        assert!((s - (2.5 * centre).sqrt()).abs() < 1e-12 * s);
        assert_eq!(auto_scale(&[0.0], &sihks), None);
        // After scaling by s, the median λ₁ times the window centre is 1.
        let l = [2.4, 2.1, 2.9];
        let s = auto_scale(&l, &sihks).unwrap();
        assert!((2.4 / (s * s) * centre - 1.0).abs() < 1e-12);
    }
}

//! The salsa database, its inputs and interned ids, stage errors, and store access
//! ([`produce`], [`ensure`]) shared by every stage.
use super::config::{
    CloudCfg, Descriptor, EigenCfg, EvalCfg, HksCfg, LaplacianCfg, LearnCfg, MeshCfg, PointStore,
    SihksCfg, WksCfg,
};
use super::key::Key;
use super::log::{BuildLog, Observer};
use super::store::{Store, StoreError};
use serde::{de::DeserializeOwned, Serialize};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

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
    pub(super) fn new(
        origin: impl Into<String>,
        stage: &'static str,
        message: impl ToString,
    ) -> Self {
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
    /// The file declares no faces (`mesh::probe::declares_faces`): a point cloud, whose
    /// first stage is the point-cloud stage.
    #[returns(copy)]
    pub cloud: bool,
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
    pub cloud: CloudCfg,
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

/// Loads a verified artifact or computes, stores and records it.
pub(super) fn produce<T, F>(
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
pub(super) fn ensure<T, F>(
    db: &dyn Db,
    stage: &'static str,
    key: Key,
    compute: F,
) -> Result<Key, StageError>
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

pub(super) fn origin(db: &dyn Db, shape: ShapeInput) -> String {
    shape.path(db).display().to_string()
}

/// Which point descriptor (interned so it can be a query argument).
#[salsa::interned(debug)]
pub struct DescriptorId<'db> {
    #[returns(copy)]
    pub descriptor: Descriptor,
}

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

/// A candidate point of the hyperparameter search, `[k, outdim, max_iter, knn]`.
#[salsa::interned(debug)]
pub struct TrialPoint<'db> {
    #[returns(ref)]
    pub point: Vec<usize>,
}

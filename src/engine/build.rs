//! The build driver: sets the salsa inputs from a pipeline, runs the per-shape chains in
//! parallel, then the dataset stages, and assembles the [`Summary`].
use super::config::{Descriptor, LearnMethod, LoadedPipeline, Pipeline, PointStore, ScaleCfg};
use super::dataset::{self, ResolvedDataset};
use super::key::Key;
use super::log::Observer;
use super::queries::{
    self as q, ChainPart, Computed, Database, DatabaseArtifact, DatasetInput, Db, ImportInput,
    LmnnArtifact, SearchArtifact, Settings, ShapeInput, ShapeKeys, SplitId, StageError, View,
};
use super::query_index::{self, DatasetStamps, FileStamp, QueryBasis, QueryIndex};
use super::store::Store;
use super::summary::{
    AblationRow, DatasetPaths, EmCeiling, Learned, MeanStd, Skipped, SplitChoice, StageCount,
    Stages, Summary,
};
use rayon::prelude::*;
use salsa::Setter;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Why a build stopped.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("{0}")]
    Config(#[from] super::config::ConfigError),
    #[error("{0}")]
    Store(#[from] super::store::StoreError),
    #[error("{0}")]
    Dataset(String),
    #[error("{first}{more}")]
    Shapes { first: StageError, more: String },
    #[error("{0}")]
    Stage(StageError),
    #[error("cannot start {0} worker threads: {1}")]
    Threads(usize, String),
}

#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// Worker threads (default: all cores).
    pub jobs: Option<usize>,
    /// Skip shapes that fail instead of stopping.
    pub keep_going: bool,
}

/// Shard `index` of `count` (0-based): the shapes whose [`shard_of`] is `index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard {s}: expected I/N with 0 <= I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// Stable shard assignment: the first 8 bytes of the mesh file's content hash, little
/// endian, modulo the shard count. It depends on the file's bytes only (not its path, the
/// dataset order or the machine), so every worker agrees without coordination.
pub fn shard_of(content: &Key, count: u64) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&content.0[..8]);
    u64::from_le_bytes(b) % count
}

/// What a `--shard` build did (no dataset stages).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ShardSummary {
    pub pipeline: String,
    pub shard: String,
    pub shapes: usize,
    pub dataset_shapes: usize,
    pub stages: Stages,
    pub seconds: f64,
    pub shapes_per_second: f64,
    pub skipped: Vec<Skipped>,
    pub notes: Vec<String>,
}

/// One ranked database shape of a query.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct QueryHit {
    /// Index of the shape in the dataset (model-id order); not part of the JSON output.
    #[serde(skip)]
    pub index: usize,
    pub shape: String,
    pub class: String,
    pub distance: f64,
}

/// `csd query` output (DESIGN.md).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct QueryResult {
    pub query: String,
    pub predicted: String,
    pub results: Vec<QueryHit>,
}

/// A query's stored database and first-split model.
type StoredBasis = (Arc<DatabaseArtifact>, Option<Arc<LmnnArtifact>>);

/// A long-lived engine: one salsa database and store, reused across builds of a sweep.
pub struct Engine {
    db: Database,
    /// The last build's dataset, restricted to the shapes that were kept.
    last: Option<ResolvedDataset>,
    /// Every mesh file seen, by path (hashed: 100,000 paths are looked up per query).
    shapes: HashMap<PathBuf, ShapeInput>,
    imports: BTreeMap<(Descriptor, PathBuf), ImportInput>,
    settings: Option<Settings>,
    dataset: Option<DatasetInput>,
    pool: rayon::ThreadPool,
    observer: Arc<dyn Observer>,
    /// Procedural datasets already written by this engine (a sweep writes each once).
    generated: Vec<(PathBuf, super::config::GenerateCfg)>,
    /// The stamps of the files the last `prepare` read, taken before reading them.
    stamps: DatasetStamps,
}

impl Engine {
    pub fn new(
        cache: &Path,
        jobs: Option<usize>,
        observer: Arc<dyn Observer>,
    ) -> Result<Engine, BuildError> {
        Self::with_mode(cache, jobs, observer, false)
    }

    /// An engine that derives keys but computes nothing (for `csd cache gc`).
    pub fn dry(cache: &Path) -> Result<Engine, BuildError> {
        Self::with_mode(cache, None, Arc::new(super::log::Silent), true)
    }

    fn with_mode(
        cache: &Path,
        jobs: Option<usize>,
        observer: Arc<dyn Observer>,
        dry: bool,
    ) -> Result<Engine, BuildError> {
        let store = Store::open(cache)?;
        let threads = jobs.unwrap_or(0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| BuildError::Threads(threads, e.to_string()))?;
        Ok(Engine {
            db: Database::new(store, observer.clone(), dry),
            last: None,
            shapes: HashMap::new(),
            imports: BTreeMap::new(),
            settings: None,
            dataset: None,
            pool,
            observer,
            generated: Vec::new(),
            stamps: DatasetStamps::default(),
        })
    }

    pub fn db(&self) -> &Database {
        &self.db
    }

    /// Writes the procedural dataset if the pipeline asks for it (idempotent).
    pub fn generate_if_asked(&mut self, p: &Pipeline) -> Result<(), BuildError> {
        let Some(g) = &p.dataset.generate else {
            return Ok(());
        };
        let dir = p
            .dataset
            .meshes
            .clone()
            .ok_or_else(|| BuildError::Dataset("dataset.meshes is missing".into()))?;
        if self.generated.iter().any(|(d, c)| *d == dir && c == g) {
            return Ok(());
        }
        let cla = dir.join("demo.cla");
        if p.dataset.labels.as_deref() != Some(cla.as_path()) {
            return Err(BuildError::Dataset(format!(
                "dataset.labels must be {} for a generated dataset (it is where the .cla is written)",
                cla.display()
            )));
        }
        let spec = crate::procedural::demo::DemoSpec {
            classes: g.classes,
            per_class: g.per_class,
            resolution: g.resolution,
            seed: g.seed,
            twin_spread: g.twin_spread,
            kind: g.kind,
            ..crate::procedural::demo::DemoSpec::default()
        };
        self.pool
            .install(|| crate::procedural::demo::write_demo(&dir, &spec))
            .map_err(|e| {
                BuildError::Dataset(format!(
                    "{}: cannot write the demo dataset: {e}",
                    dir.display()
                ))
            })?;
        self.generated.push((dir, g.clone()));
        Ok(())
    }

    /// Checks the split protocol against the class sizes and logs its notes.
    fn protocol_notes(
        &self,
        p: &Pipeline,
        ds: &ResolvedDataset,
        origin: &str,
    ) -> Result<(), BuildError> {
        for n in dataset::check_protocol(p, ds, origin).map_err(BuildError::Dataset)? {
            self.db.ctx().log.note(n.clone());
            self.observer.note(&n);
        }
        Ok(())
    }

    /// Resolves the dataset and hashes its files; sets the salsa inputs.
    fn prepare(
        &mut self,
        p: &Pipeline,
        origin: &str,
    ) -> Result<(ResolvedDataset, Settings, Vec<ShapeInput>), BuildError> {
        if p.dataset.descriptors.is_some() {
            let ds = dataset::resolve_labels_only(p).map_err(BuildError::Dataset)?;
            self.protocol_notes(p, &ds, origin)?;
            let settings = self.sync_settings(p);
            return Ok((ds, settings, Vec::new()));
        }
        self.generate_if_asked(p)?;
        let ds = dataset::resolve(p).map_err(BuildError::Dataset)?;
        self.protocol_notes(p, &ds, origin)?;
        // Each file's stamp is taken before its bytes are read (`query_index`).
        let taken_ns = query_index::now_ns();
        let cannot = |f: &Path, e: std::io::Error| format!("{}: cannot read: {e}", f.display());
        let hashes: Vec<Result<(FileStamp, Key, bool), String>> = self.pool.install(|| {
            ds.files
                .par_iter()
                .map(|f| {
                    let stamp = FileStamp::of(f).map_err(|e| cannot(f, e))?;
                    let bytes = std::fs::read(f).map_err(|e| cannot(f, e))?;
                    Ok((stamp, Key::of_bytes(&bytes), is_cloud(f, &bytes)))
                })
                .collect()
        });
        let mut stamps = Vec::with_capacity(ds.files.len() + 2);
        for extra in [Path::new(&ds.labels_file), ds.meshes_dir.as_path()] {
            if let Ok(s) = FileStamp::of(extra) {
                stamps.push((extra.to_path_buf(), s));
            }
        }
        let mut shapes = Vec::with_capacity(ds.files.len());
        for (f, h) in ds.files.iter().zip(hashes) {
            let (stamp, h, cloud) = h.map_err(BuildError::Dataset)?;
            stamps.push((f.clone(), stamp));
            shapes.push(self.shape_for(f, h, cloud));
        }
        self.stamps = DatasetStamps {
            files: stamps,
            taken_ns,
        };
        let settings = self.sync_settings(p);
        Ok((ds, settings, shapes))
    }

    /// Reads and checks the precomputed descriptor files (`dataset.descriptors`): each must
    /// have one row per labelled model, and a fixed `learn.outdim` must not exceed the
    /// combined dimension. Returns their salsa inputs (keyed by content), in name order.
    fn prepare_imports(
        &mut self,
        p: &Pipeline,
        ds: &ResolvedDataset,
        origin: &str,
    ) -> Result<Vec<ImportInput>, BuildError> {
        let Some(files) = &p.dataset.descriptors else {
            return Ok(Vec::new());
        };
        let labels_file = p.dataset.labels.clone().unwrap_or_default();
        let mut out = Vec::new();
        let mut dims = BTreeMap::new();
        for (&d, path) in files {
            let bytes = std::fs::read(path).map_err(|e| {
                BuildError::Dataset(format!("{}: cannot read: {e}", path.display()))
            })?;
            let m = super::import::parse_bytes(
                &bytes,
                &path.display().to_string(),
                ds.labels.len(),
                &labels_file.display().to_string(),
            )
            .map_err(BuildError::Dataset)?;
            dims.insert(d, m.cols);
            let h = Key::of_bytes(&bytes);
            let input = match self.imports.get(&(d, path.clone())) {
                Some(&i) => {
                    if i.content(&self.db) != h {
                        i.set_content(&mut self.db).to(h);
                    }
                    if *i.labels_file(&self.db) != labels_file {
                        i.set_labels_file(&mut self.db).to(labels_file.clone());
                    }
                    i
                }
                None => {
                    let i = ImportInput::new(&self.db, d, path.clone(), h, labels_file.clone());
                    self.imports.insert((d, path.clone()), i);
                    i
                }
            };
            out.push(input);
        }
        let combined: usize = p.pooling.combine.iter().filter_map(|d| dims.get(d)).sum();
        if p.learn.method == LearnMethod::Lmnn {
            if let Some(outdim) = p.learn.outdim.fixed() {
                if outdim > combined {
                    return Err(BuildError::Dataset(format!(
                        "{origin}: learn.outdim = {outdim} exceeds the dimension {combined} of the imported descriptors"
                    )));
                }
            }
        }
        Ok(out)
    }

    fn sync_settings(&mut self, p: &Pipeline) -> Settings {
        let d = &p.descriptors;
        // Per-shape descriptors: the combination, plus WKS and siHKS for the ablation.
        let mut wanted = p.pooling.combine.clone();
        if p.learn.ablation {
            for x in [Descriptor::Wks, Descriptor::Sihks] {
                if !wanted.contains(&x) {
                    wanted.push(x);
                }
            }
        }
        let Some(s) = self.settings else {
            let s = Settings::new(
                &self.db,
                fixed_scale(p).unwrap_or(1.0),
                p.mesh.clone(),
                p.cloud.clone(),
                p.laplacian.clone(),
                p.eigen.clone(),
                d.wks.clone(),
                d.sihks.clone(),
                d.hks.clone(),
                wanted,
                p.cache.point_descriptors,
            );
            self.settings = Some(s);
            return s;
        };
        let db = &mut self.db;
        // "auto" is resolved once the eigenpairs exist (`run_chains`).
        if let Some(f) = fixed_scale(p) {
            if s.scale(db) != f {
                s.set_scale(db).to(f);
            }
        }
        if *s.mesh(db) != p.mesh {
            s.set_mesh(db).to(p.mesh.clone());
        }
        if *s.cloud(db) != p.cloud {
            s.set_cloud(db).to(p.cloud.clone());
        }
        if *s.laplacian(db) != p.laplacian {
            s.set_laplacian(db).to(p.laplacian.clone());
        }
        if *s.eigen(db) != p.eigen {
            s.set_eigen(db).to(p.eigen.clone());
        }
        if *s.wks(db) != d.wks {
            s.set_wks(db).to(d.wks.clone());
        }
        if *s.sihks(db) != d.sihks {
            s.set_sihks(db).to(d.sihks.clone());
        }
        if *s.hks(db) != d.hks {
            s.set_hks(db).to(d.hks.clone());
        }
        if *s.descriptors(db) != wanted {
            s.set_descriptors(db).to(wanted);
        }
        if s.points(db) != p.cache.point_descriptors {
            s.set_points(db).to(p.cache.point_descriptors);
        }
        s
    }

    fn sync_dataset(
        &mut self,
        p: &Pipeline,
        settings: Settings,
        shapes: Vec<ShapeInput>,
        labels: Vec<usize>,
        imported: Vec<ImportInput>,
    ) -> DatasetInput {
        let Some(d) = self.dataset else {
            let d = DatasetInput::new(
                &self.db,
                settings,
                shapes,
                labels,
                p.learn.clone(),
                p.eval.clone(),
                p.pooling.combine.clone(),
                imported,
            );
            self.dataset = Some(d);
            return d;
        };
        let db = &mut self.db;
        if d.settings(db) != settings {
            d.set_settings(db).to(settings);
        }
        if *d.shapes(db) != shapes {
            d.set_shapes(db).to(shapes);
        }
        if *d.labels(db) != labels {
            d.set_labels(db).to(labels);
        }
        if *d.learn(db) != p.learn {
            d.set_learn(db).to(p.learn.clone());
        }
        if *d.eval(db) != p.eval {
            d.set_eval(db).to(p.eval.clone());
        }
        if *d.combine(db) != p.pooling.combine {
            d.set_combine(db).to(p.pooling.combine.clone());
        }
        if *d.imported(db) != imported {
            d.set_imported(db).to(imported);
        }
        d
    }

    /// Runs the per-shape chains; returns what each shape computed or its error, in shape
    /// order. With `dataset.scale = "auto"` the scale-free stages run first for every shape,
    /// then the factor is derived from their eigenvalues ([`q::auto_scale`], logged), then
    /// the descriptors; `spectral_only` stops after the first part (a shard cannot know the
    /// dataset's factor).
    pub fn run_chains(
        &mut self,
        p: &Pipeline,
        settings: Settings,
        shapes: &[ShapeInput],
        spectral_only: bool,
        keep_going: bool,
    ) -> Vec<Result<Computed, StageError>> {
        if fixed_scale(p).is_some() {
            return self.run_shapes(settings, shapes, ChainPart::All);
        }
        let first = self.run_shapes(settings, shapes, ChainPart::Spectral);
        if !keep_going && first.iter().any(|r| r.is_err()) {
            return first;
        }
        if spectral_only {
            let note = "dataset.scale = auto: a shard computes the scale-free stages (mesh, \
                        laplacian, eigen); the final build derives the factor and the descriptors";
            self.db.ctx().log.note(note.to_string());
            return first;
        }
        let ok: Vec<ShapeInput> = shapes
            .iter()
            .zip(&first)
            .filter(|(_, r)| r.is_ok())
            .map(|(&s, _)| s)
            .collect();
        let chosen = self.auto_scale(settings, &ok);
        if let Some(f) = chosen.factor {
            if settings.scale(&self.db) != f {
                settings.set_scale(&mut self.db).to(f);
            }
            let sihks = &p.descriptors.sihks;
            let note = format!(
                "dataset.scale = auto: {f:.6} (√(median first non-zero eigenvalue × siHKS window \
                 centre {:.4}), over {} shapes)",
                sihks.alpha.powf(0.5 * (sihks.t[0] + sihks.t[1])),
                chosen.shapes
            );
            // In the summary and the table, not on stderr: it is no repair or warning.
            self.db.ctx().log.note(note);
        }
        // One result per successful shape of `first`, in order.
        let mut second = self
            .run_shapes(settings, &ok, ChainPart::Descriptors)
            .into_iter();
        first
            .into_iter()
            .map(|r| {
                let a = r?;
                let b = second.next().unwrap_or(Ok(Computed(0)))?;
                Ok(Computed(a.0 | b.0))
            })
            .collect()
    }

    /// The "auto" factor of `shapes` (whose eigenpairs exist): the stored scale artifact, or
    /// computed from their eigenvalues in parallel and stored (a dry run stores nothing).
    fn auto_scale(&self, settings: Settings, shapes: &[ShapeInput]) -> q::ScaleArtifact {
        let key = q::auto_scale_key(&self.db, settings, shapes);
        let store = &self.db.ctx().store;
        if let Ok(Some(a)) = store.get::<q::ScaleArtifact>("scale", &key) {
            return (*a).clone();
        }
        let db = self.db.clone();
        let lambdas: Vec<f64> = self.pool.install(|| {
            shapes
                .par_iter()
                .map_with(db, |db, &s| q::stored_first_nonzero(db, settings, s))
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect()
        });
        let a = q::ScaleArtifact {
            factor: q::auto_scale(&lambdas, settings.sihks(&self.db)),
            shapes: lambdas.len(),
        };
        // Only a complete set is stored: a failed eigen load must not fix the factor.
        if !self.db.ctx().dry_run && lambdas.len() == shapes.len() {
            let _ = store.put("scale", &key, &a);
        }
        a
    }

    /// One part of the per-shape chains of `shapes`, in parallel, in shape order.
    fn run_shapes(
        &self,
        settings: Settings,
        shapes: &[ShapeInput],
        part: ChainPart,
    ) -> Vec<Result<Computed, StageError>> {
        // One progress line for the whole chain: its stages advance together, shape by
        // shape, so per-stage bars would only move in lockstep.
        let chain = match part {
            ChainPart::All => "shapes",
            ChainPart::Spectral => "spectra",
            ChainPart::Descriptors => "descriptors",
        };
        self.observer.stage_started(chain, shapes.len() as u64);
        let db = self.db.clone();
        let observer = &self.observer;
        let out = self.pool.install(|| {
            shapes
                .par_iter()
                .map_with(db, |db, &shape| {
                    let r = q::ensure_shape(db, settings, shape, part);
                    observer.stage_progress(chain);
                    r
                })
                .collect()
        });
        self.observer.stage_finished(chain);
        out
    }

    /// One full build of a pipeline.
    pub fn build(
        &mut self,
        lp: &LoadedPipeline,
        opts: &BuildOptions,
    ) -> Result<Summary, BuildError> {
        let t0 = Instant::now();
        let p = &lp.pipeline;
        let origin = lp.file.display().to_string();
        self.db.ctx().log.reset();
        let (ds, settings, shapes) = self.prepare(p, &origin)?;

        let t_shapes = Instant::now();
        let results = self.run_chains(p, settings, &shapes, false, opts.keep_going);
        let shape_seconds = t_shapes.elapsed().as_secs_f64();

        // Dataset-level keys the build needs (per-shape ones are counted from `chain`).
        let mut needed: BTreeMap<&'static str, BTreeSet<Key>> = BTreeMap::new();
        let mut skipped = Vec::new();
        let mut good_shapes = Vec::new();
        let mut chain = Vec::new();
        let mut good = Vec::new();
        let mut good_labels = Vec::new();
        let mut failures = Vec::new();
        for (i, r) in results.into_iter().enumerate() {
            match r {
                Ok(c) => {
                    chain.push(c);
                    good.push(i);
                    good_shapes.push(shapes[i]);
                    good_labels.push(ds.labels[i]);
                }
                Err(e) => failures.push(e),
            }
        }
        if !failures.is_empty() {
            if !opts.keep_going || failures.iter().any(is_cache_failure) {
                return Err(shapes_error(failures));
            }
            for e in &failures {
                self.observer.note(&format!("skipped {e}"));
                skipped.push(Skipped {
                    shape: e.origin.clone(),
                    stage: e.stage.to_string(),
                    error: e.message.clone(),
                });
            }
            let kept = ResolvedDataset {
                labels: good_labels.clone(),
                files: good_shapes
                    .iter()
                    .map(|s| s.path(&self.db).clone())
                    .collect(),
                ..ds.clone()
            };
            dataset::check_protocol(p, &kept, &origin).map_err(|e| {
                BuildError::Dataset(format!(
                    "after skipping {} failing shapes: {e}",
                    failures.len()
                ))
            })?;
        }

        let imported = self.prepare_imports(p, &ds, &origin)?;
        let (unlabelled, meshes_dir, labels_file) =
            (ds.unlabelled, ds.meshes_dir.clone(), ds.labels_file.clone());
        // Moved, not copied, when every shape is kept (imports: every labelled model).
        let kept = if !imported.is_empty() || good.len() == ds.files.len() {
            ds
        } else {
            ResolvedDataset {
                files: good.iter().map(|&i| ds.files[i].clone()).collect(),
                model_ids: good.iter().map(|&i| ds.model_ids[i]).collect(),
                labels: good.iter().map(|&i| ds.labels[i]).collect(),
                meshes_dir: ds.meshes_dir,
                labels_file: ds.labels_file,
                class_names: ds.class_names,
                unlabelled: ds.unlabelled,
            }
        };
        let good_labels = if imported.is_empty() {
            good_labels
        } else {
            kept.labels.clone()
        };
        let class_split = dataset::class_splits(p, &kept.class_names, &good_labels);
        self.last = Some(kept);
        let dsi = self.sync_dataset(
            p,
            settings,
            good_shapes.clone(),
            good_labels.clone(),
            imported,
        );
        let stage = BuildError::Stage;
        let splits = p.eval.splits as u32;
        let views = dataset_views(p);
        let db = self.db.clone();
        for &imp in dsi.imported(&db) {
            let id = q::DescriptorId::new(&db, imp.descriptor(&db));
            needed
                .entry("pooled")
                .or_default()
                .insert(q::pooled_matrix_key(&db, dsi, id).map_err(stage)?);
        }
        let any_lmnn = views.iter().any(|v| v.1);
        if any_lmnn {
            self.observer.stage_started(
                "lmnn",
                splits as u64 * views.iter().filter(|v| v.1).count() as u64,
            );
        }
        self.observer
            .stage_started("metrics", (splits as u64 + 1) * views.len() as u64);
        // Baselines (all shapes, no learning) of every combination, on the build's workers
        // (`--jobs`; their allocator heaps are warm from the per-shape chains).
        let mut baselines = Vec::new();
        let (base_db, base_views) = (db.clone(), views.clone());
        let evaluated: Result<Vec<_>, StageError> = self.pool.install(move || {
            base_views
                .iter()
                .map(|(combine, lmnn)| {
                    let view = View::new(&base_db, combine.clone(), *lmnn);
                    Ok((
                        q::load_view_baseline(&base_db, dsi, view)?,
                        q::view_baseline_key(&base_db, dsi, view)?,
                    ))
                })
                .collect()
        });
        for (metrics, key) in evaluated.map_err(stage)? {
            baselines.push(metrics);
            needed.entry("metrics").or_default().insert(key);
        }
        let baseline = baselines[0].clone();
        let tasks: Vec<(usize, u32)> = (0..views.len())
            .flat_map(|v| (0..splits).map(move |s| (v, s)))
            .collect();
        let worker_db = db.clone();
        let task_views = views.clone();
        let per_task: Vec<Result<SplitOutcome, StageError>> = self.pool.install(move || {
            tasks
                .into_par_iter()
                .map_with(worker_db, move |db, (v, s)| {
                    let (combine, lmnn) = &task_views[v];
                    split_outcome(db, dsi, combine, *lmnn, s)
                })
                .collect()
        });
        let mut outcomes: Vec<Vec<SplitOutcome>> = vec![Vec::new(); views.len()];
        for (i, r) in per_task.into_iter().enumerate() {
            let o = r.map_err(stage)?;
            o.add_keys(&mut needed);
            outcomes[i / splits as usize].push(o);
        }
        for s in ["lmnn", "metrics"] {
            self.observer.stage_finished(s);
        }

        let stages = self.count_stages(settings, &good_shapes, &chain, &needed);
        let method = match p.learn.method {
            LearnMethod::Lmnn => "lmnn",
            LearnMethod::None => "none",
        };
        let mut learned = Learned::from_splits(method, &runs_of(&outcomes[0]));
        learned.search = choices(&outcomes[0]);
        let ablation = p.learn.ablation.then(|| {
            views
                .iter()
                .zip(&outcomes)
                .zip(&baselines)
                .skip(1)
                .map(|(((combine, lmnn), o), b)| {
                    let l = Learned::from_splits("", &runs_of(o));
                    AblationRow {
                        descriptor: view_name(combine),
                        learning: if *lmnn { "lmnn" } else { "none" }.to_string(),
                        accuracy: l.accuracy,
                        nn: l.nn,
                        ft: l.ft,
                        st: l.st,
                        em: l.em,
                        dcg: l.dcg,
                        map: l.map,
                        all_shapes_nn: b.metrics.nn,
                        search: choices(o),
                    }
                })
                .collect()
        });
        let mut notes = self.db.ctx().log.notes();
        if unlabelled > 0 {
            notes.push(format!(
                "{}: {} mesh files are not in the labels and were ignored",
                meshes_dir.display(),
                unlabelled
            ));
        }
        let classes = good_labels.iter().collect::<BTreeSet<_>>().len();
        let clouds = good_shapes.iter().filter(|s| s.cloud(&self.db)).count();
        if clouds > 0 {
            notes.push(format!(
                "dataset: {} meshes and {clouds} point clouds",
                good_shapes.len() - clouds
            ));
        }
        Ok(Summary {
            pipeline: p.name.clone(),
            shapes: good_labels.len(),
            clouds,
            classes,
            dataset: DatasetPaths {
                meshes: if p.dataset.descriptors.is_some() {
                    String::new()
                } else {
                    absolute(&meshes_dir)
                },
                labels: p
                    .dataset
                    .labels
                    .as_deref()
                    .map(absolute)
                    .unwrap_or(labels_file),
                descriptors: p
                    .dataset
                    .descriptors
                    .iter()
                    .flatten()
                    .map(|(d, f)| (d.name().to_string(), absolute(f)))
                    .collect(),
            },
            stages,
            baseline: baseline.metrics.clone(),
            learned,
            seconds: t0.elapsed().as_secs_f64(),
            shapes_per_second: if shape_seconds > 0.0 {
                shapes.len() as f64 / shape_seconds
            } else {
                0.0
            },
            overrides: lp
                .overrides
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect(),
            skipped,
            notes,
            scale: settings.scale(&self.db),
            class_split,
            em_ceiling: em_ceiling(&good_labels, &outcomes[0]),
            ablation,
        })
    }

    /// `--shard I/N`: the per-shape chains of this shard's shapes only; no dataset stages.
    pub fn build_shard(
        &mut self,
        lp: &LoadedPipeline,
        opts: &BuildOptions,
        shard: Shard,
    ) -> Result<ShardSummary, BuildError> {
        let t0 = Instant::now();
        let p = &lp.pipeline;
        let origin = lp.file.display().to_string();
        self.db.ctx().log.reset();
        let (_, settings, shapes) = self.prepare(p, &origin)?;
        let mine: Vec<ShapeInput> = shapes
            .iter()
            .copied()
            .filter(|s| shard_of(&s.content(&self.db), shard.count) == shard.index)
            .collect();
        let t_shapes = Instant::now();
        let results = self.run_chains(p, settings, &mine, true, opts.keep_going);
        let shape_seconds = t_shapes.elapsed().as_secs_f64();
        let mut skipped = Vec::new();
        let mut failures = Vec::new();
        let (mut done, mut chain) = (Vec::new(), Vec::new());
        for (&shape, r) in mine.iter().zip(results) {
            match r {
                Ok(c) => {
                    done.push(shape);
                    chain.push(c);
                }
                Err(e) => failures.push(e),
            }
        }
        if !failures.is_empty() && (!opts.keep_going || failures.iter().any(is_cache_failure)) {
            return Err(shapes_error(failures));
        }
        for e in &failures {
            skipped.push(Skipped {
                shape: e.origin.clone(),
                stage: e.stage.to_string(),
                error: e.message.clone(),
            });
        }
        Ok(ShardSummary {
            pipeline: p.name.clone(),
            shard: format!("{}/{}", shard.index, shard.count),
            shapes: mine.len(),
            dataset_shapes: shapes.len(),
            stages: self.count_stages(settings, &done, &chain, &BTreeMap::new()),
            seconds: t0.elapsed().as_secs_f64(),
            shapes_per_second: if shape_seconds > 0.0 {
                mine.len() as f64 / shape_seconds
            } else {
                0.0
            },
            skipped,
            notes: self.db.ctx().log.notes(),
        })
    }

    /// Computed and reused artifacts per stage: the per-shape chains of `shapes` (what each
    /// computed, from `chain`) and the dataset-level keys in `needed`.
    fn count_stages(
        &self,
        settings: Settings,
        shapes: &[ShapeInput],
        chain: &[Computed],
        needed: &BTreeMap<&'static str, BTreeSet<Key>>,
    ) -> Stages {
        let db = &self.db;
        let log = db.ctx().log.stages();
        let mut stages = Stages::default();
        let mut add = |name: &str, needed: usize, computed: usize| {
            let e = stages.0.entry(name.to_string()).or_insert(StageCount {
                seconds: log.get(name).map_or(0.0, |l| l.seconds),
                ..StageCount::default()
            });
            e.computed += computed;
            e.reused += needed - computed;
        };
        if let Some(&first) = shapes.first() {
            let names: Vec<&'static str> = q::shape_keys(db, settings, first)
                .artifacts()
                .map(|a| a.0)
                .collect();
            // A per-shape artifact computed after its chain (a dataset stage found it corrupt)
            // is still in the log: find whose it is.
            let late = names
                .iter()
                .any(|n| log.get(n).is_some_and(|l| !l.computed.is_empty()));
            let mut by_content: Vec<(Key, u16)> = shapes
                .iter()
                .zip(chain)
                .map(|(&shape, c)| {
                    let mut bits = c.0;
                    if late {
                        let keys = q::shape_keys(db, settings, shape);
                        for (i, (stage, key)) in keys.artifacts().enumerate() {
                            if log.get(stage).is_some_and(|l| l.computed.contains(&key)) {
                                bits |= 1 << i;
                            }
                        }
                    }
                    (shape.content(db), bits)
                })
                .collect();
            // Shapes with the same content share every key of the chain: count each once.
            by_content.sort_unstable();
            let mut distinct: Vec<(Key, u16)> = Vec::with_capacity(by_content.len());
            for (content, bits) in by_content {
                match distinct.last_mut() {
                    Some(last) if last.0 == content => last.1 |= bits,
                    _ => distinct.push((content, bits)),
                }
            }
            for (i, name) in names.iter().enumerate() {
                let computed = distinct.iter().filter(|d| Computed(d.1).has(i)).count();
                add(name, distinct.len(), computed);
            }
        }
        for (name, keys) in needed {
            let computed = log
                .get(name)
                .map_or(0, |l| keys.intersection(&l.computed).count());
            add(name, keys.len(), computed);
        }
        stages
    }

    /// `csd query`: builds the pipeline (a warm build computes nothing), sends the mesh
    /// through the same cached per-shape chain, maps it with the first split's LMNN model
    /// (the identity without learning) and ranks every dataset shape by distance. When no
    /// dataset file changed since the last query's build (its [`QueryIndex`]), the build is
    /// skipped: the dataset's content keys and the keys of the database and model come
    /// from the index, and those artifacts are loaded verified.
    pub fn query(
        &mut self,
        lp: &LoadedPipeline,
        opts: &BuildOptions,
        mesh: &Path,
        top: usize,
    ) -> Result<QueryResult, BuildError> {
        if lp.pipeline.dataset.descriptors.is_some() {
            return Err(BuildError::Dataset(format!(
                "{}: csd query needs a pipeline that starts from meshes; this one imports precomputed descriptors (dataset.descriptors)",
                lp.file.display()
            )));
        }
        if let Some(basis) = self.open_index(&lp.pipeline) {
            if let Some(stored) = self.load_basis(&basis) {
                return self.answer(lp, &basis, stored, mesh, top);
            }
        }
        self.build(lp, opts)?;
        let basis = self.query_basis(&lp.pipeline)?;
        let stored = self.load_basis(&basis).ok_or_else(|| {
            BuildError::Dataset("the query database could not be stored; check the cache".into())
        })?;
        self.write_index(&lp.pipeline, &basis);
        self.answer(lp, &basis, stored, mesh, top)
    }

    /// The keys a query reads after a build, its database and model computed if absent.
    fn query_basis(&self, p: &Pipeline) -> Result<QueryBasis, BuildError> {
        let stage = BuildError::Stage;
        let Some(dsi) = self.dataset else {
            return Err(BuildError::Dataset("no dataset was built".into()));
        };
        let db = &self.db;
        q::load_database(db, dsi).map_err(stage)?;
        let lmnn = match p.learn.method {
            LearnMethod::Lmnn => {
                q::load_lmnn(db, dsi, 0).map_err(stage)?;
                Some(q::lmnn_key(db, dsi, SplitId::new(db, 0)).map_err(stage)?)
            }
            LearnMethod::None => None,
        };
        // A searched knn: the choice of the first split, whose model maps the query.
        let knn = match p.eval.knn.fixed() {
            Some(k) => k,
            None => q::load_search(db, dsi, q::main_view(db, dsi), 0)
                .map_err(stage)?
                .map(|a| a.best().knn)
                .unwrap_or(1),
        };
        Ok(QueryBasis {
            database: q::database_key(db, dsi).map_err(stage)?,
            lmnn,
            knn,
        })
    }

    /// The stored database and model of `basis`; `None` if either is missing or corrupt.
    fn load_basis(&self, basis: &QueryBasis) -> Option<StoredBasis> {
        let store = &self.db.ctx().store;
        let database = store
            .get::<DatabaseArtifact>("database", &basis.database)
            .ok()??;
        let lmnn = match &basis.lmnn {
            Some(k) => Some(store.get::<LmnnArtifact>("lmnn", k).ok()??),
            None => None,
        };
        Some((database, lmnn))
    }

    /// Sets the dataset inputs from the pipeline's query index if every file it was read
    /// from is unchanged, and returns what the query reads; `None` (nothing set) otherwise.
    fn open_index(&mut self, p: &Pipeline) -> Option<QueryBasis> {
        let key = query_index::index_key(p);
        let store = &self.db.ctx().store;
        let ix = match store.get::<QueryIndex>("index", &key) {
            Ok(Some(ix)) => ix,
            Ok(None) => return None,
            Err(_) => {
                store.remove("index", &key);
                return None;
            }
        };
        if ix.contents.len() != ix.dataset.files.len()
            || ix.clouds.len() != ix.dataset.files.len()
            || !self.pool.install(|| ix.stamps.still_hold())
        {
            return None;
        }
        let settings = self.sync_settings(p);
        if fixed_scale(p).is_none() && settings.scale(&self.db) != ix.scale {
            settings.set_scale(&mut self.db).to(ix.scale);
        }
        let shapes: Vec<ShapeInput> = ix
            .dataset
            .files
            .iter()
            .zip(&ix.contents)
            .zip(&ix.clouds)
            .map(|((f, &h), &cloud)| self.shape_for(f, h, cloud))
            .collect();
        self.sync_dataset(p, settings, shapes, ix.dataset.labels.clone(), Vec::new());
        self.observer.note(&format!(
            "query index: none of the {} dataset files changed since the last query's build; \
             not read again",
            ix.stamps.files.len()
        ));
        self.last = Some(ix.dataset.clone());
        Some(ix.basis.clone())
    }

    /// Records the last build's dataset as the pipeline's query index (best effort: a
    /// failure only means the next query builds again).
    fn write_index(&self, p: &Pipeline, basis: &QueryBasis) {
        let (Some(settings), Some(dsi), Some(ds)) = (self.settings, self.dataset, &self.last)
        else {
            return;
        };
        let db = &self.db;
        let ix = QueryIndex {
            dataset: ds.clone(),
            contents: dsi.shapes(db).iter().map(|s| s.content(db)).collect(),
            clouds: dsi.shapes(db).iter().map(|s| s.cloud(db)).collect(),
            stamps: self.stamps.clone(),
            scale: settings.scale(db),
            basis: basis.clone(),
        };
        if let Err(e) = db.ctx().store.put("index", &query_index::index_key(p), &ix) {
            self.observer.note(&format!(
                "query index not written ({e}); the next query builds again"
            ));
        }
    }

    /// A query against the dataset inputs already set (by a build or the index).
    fn answer(
        &mut self,
        lp: &LoadedPipeline,
        basis: &QueryBasis,
        (base, lmnn): StoredBasis,
        mesh: &Path,
        top: usize,
    ) -> Result<QueryResult, BuildError> {
        let stage = BuildError::Stage;
        let shape = self.shape_input(mesh)?;
        let (Some(settings), Some(ds)) = (self.settings, self.last.clone()) else {
            return Err(BuildError::Dataset("no dataset was built".into()));
        };
        // On a pool thread, so the shape's fixed two-way splits can use a second core.
        let db = self.db.clone();
        self.pool
            .install(move || q::ensure_shape(&db, settings, shape, ChainPart::All))
            .map_err(stage)?;
        let db = &self.db;
        let x = q::shape_descriptor(db, settings, shape, &lp.pipeline.pooling.combine)
            .map_err(stage)?;
        let xq = crate::linalg::Matrix {
            rows: 1,
            cols: x.len(),
            data: x,
        };
        let z = &base.z;
        let zq = match &lmnn {
            Some(a) => a.model.transform(&xq),
            None => xq,
        };
        if z.rows != ds.labels.len() || z.cols != zq.cols {
            return Err(BuildError::Dataset(
                "the stored query database does not match the dataset; run csd cache gc".into(),
            ));
        }
        // The `top` nearest by partial selection, then sorted (distance, then index).
        let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        let mut hits: Vec<(f64, usize)> = (0..z.rows)
            .map(|i| (crate::linalg::direct_distance(z.row(i), zq.row(0)), i))
            .collect();
        if top > 0 && top < hits.len() {
            hits.select_nth_unstable_by(top - 1, order);
            hits.truncate(top);
        }
        hits.sort_by(order);
        let knn = basis.knn;
        let predicted = crate::learn::knn_classify(z, &ds.labels, &zq, knn).map_err(|e| {
            BuildError::Stage(StageError {
                origin: mesh.display().to_string(),
                stage: "metrics",
                message: e.to_string(),
            })
        })?;
        let name = |i: usize| {
            ds.files[i]
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        };
        Ok(QueryResult {
            query: mesh.display().to_string(),
            predicted: predicted
                .first()
                .map(|&c| ds.class_names[c].clone())
                .unwrap_or_default(),
            results: hits
                .iter()
                .take(top)
                .map(|&(d, i)| QueryHit {
                    index: i,
                    shape: name(i),
                    class: ds.class_names[ds.labels[i]].clone(),
                    distance: d,
                })
                .collect(),
        })
    }

    /// Every artifact (stage, key) the pipeline reaches, derived without computing anything
    /// (needs an engine made with [`Engine::dry`]).
    pub fn reachable(
        &mut self,
        lp: &LoadedPipeline,
    ) -> Result<BTreeSet<(String, Key)>, BuildError> {
        let p = &lp.pipeline;
        let origin = lp.file.display().to_string();
        let (ds, settings, shapes) = self.prepare(p, &origin)?;
        let mut needed: BTreeMap<&'static str, BTreeSet<Key>> = BTreeMap::new();
        let mut good = Vec::new();
        let mut labels = Vec::new();
        for (i, r) in self
            .run_chains(p, settings, &shapes, false, true)
            .into_iter()
            .enumerate()
        {
            if r.is_ok() {
                let keys = q::shape_keys(&self.db, settings, shapes[i]);
                add_shape_keys(&mut needed, &keys, p.cache.point_descriptors);
                // The report's thumbnail, if one was drawn, stays with its shape.
                let view = crate::render::ViewParams::THUMBNAIL;
                needed
                    .entry("thumbnail")
                    .or_default()
                    .insert(q::thumbnail_key(&self.db, settings, shapes[i], &view));
                good.push(shapes[i]);
                labels.push(ds.labels[i]);
            }
        }
        if fixed_scale(p).is_none() && p.dataset.descriptors.is_none() {
            let key = q::auto_scale_key(&self.db, settings, &good);
            needed.entry("scale").or_default().insert(key);
        }
        let (labels, imported) = if p.dataset.descriptors.is_some() {
            (ds.labels.clone(), self.prepare_imports(p, &ds, &origin)?)
        } else {
            (labels, Vec::new())
        };
        let dsi = self.sync_dataset(p, settings, good, labels, imported);
        let db = &self.db;
        let stage = BuildError::Stage;
        for &imp in dsi.imported(db) {
            let id = q::DescriptorId::new(db, imp.descriptor(db));
            needed
                .entry("pooled")
                .or_default()
                .insert(q::pooled_matrix_key(db, dsi, id).map_err(stage)?);
        }
        for (combine, lmnn) in dataset_views(p) {
            let view = View::new(db, combine, lmnn);
            needed
                .entry("metrics")
                .or_default()
                .insert(q::view_baseline_key(db, dsi, view).map_err(stage)?);
            for s in 0..p.eval.splits as u32 {
                let id = SplitId::new(db, s);
                needed
                    .entry("metrics")
                    .or_default()
                    .insert(q::view_split_metrics_key(db, dsi, view, id).map_err(stage)?);
                if lmnn {
                    needed
                        .entry("lmnn")
                        .or_default()
                        .insert(q::view_lmnn_key(db, dsi, view, id).map_err(stage)?);
                }
                if let Some(k) = q::search_key(db, dsi, view, id).map_err(stage)? {
                    needed.entry("search").or_default().insert(k);
                    // Trial keys depend on earlier trials' scores: known only from a stored
                    // search, whose trials are then live too.
                    if let Ok(Some(a)) = db.ctx().store.get::<SearchArtifact>("search", &k) {
                        for t in &a.trials {
                            needed.entry("trial").or_default().insert(t.key);
                        }
                    }
                }
            }
        }
        if p.dataset.descriptors.is_none() {
            // What `csd query` stores: its database and the pipeline's query index.
            needed
                .entry("database")
                .or_default()
                .insert(q::database_key(db, dsi).map_err(stage)?);
            needed
                .entry("index")
                .or_default()
                .insert(query_index::index_key(p));
        }
        Ok(needed
            .into_iter()
            .flat_map(|(s, ks)| ks.into_iter().map(move |k| (s.to_string(), k)))
            .collect())
    }

    /// The last build's dataset (shapes kept, in model-id order).
    pub fn last_dataset(&self) -> Option<&ResolvedDataset> {
        self.last.as_ref()
    }

    /// The descriptor matrix of the last build's dataset (for queries and reports).
    pub fn descriptor_matrix(&self) -> Option<Result<q::DescriptorMatrix, StageError>> {
        self.dataset.map(|d| q::descriptor_matrix(&self.db, d))
    }

    pub fn dataset_input(&self) -> Option<DatasetInput> {
        self.dataset
    }

    pub fn settings(&self) -> Option<Settings> {
        self.settings
    }

    /// Registers a single extra mesh file (a query shape) and returns its input.
    pub fn shape_input(&mut self, path: &Path) -> Result<ShapeInput, BuildError> {
        let bytes = std::fs::read(path)
            .map_err(|e| BuildError::Dataset(format!("{}: cannot read: {e}", path.display())))?;
        Ok(self.shape_for(path, Key::of_bytes(&bytes), is_cloud(path, &bytes)))
    }

    /// The salsa input of mesh file `path` with content key `h` (updated if it changed).
    fn shape_for(&mut self, path: &Path, h: Key, cloud: bool) -> ShapeInput {
        match self.shapes.get(path) {
            Some(&s) => {
                if s.content(&self.db) != h {
                    s.set_content(&mut self.db).to(h);
                }
                if s.cloud(&self.db) != cloud {
                    s.set_cloud(&mut self.db).to(cloud);
                }
                s
            }
            None => {
                let s = ShapeInput::new(&self.db, path.to_path_buf(), h, cloud);
                self.shapes.insert(path.to_path_buf(), s);
                s
            }
        }
    }

    /// Thumbnails (PNG bytes) of the last build's shapes `which` (indices in model-id
    /// order), drawn in parallel where not cached, and what that took as a stage count.
    pub fn thumbnails(
        &self,
        which: &[usize],
        view: &crate::render::ViewParams,
    ) -> Result<(Vec<Arc<q::ThumbnailArtifact>>, StageCount), BuildError> {
        let (Some(settings), Some(dsi)) = (self.settings, self.dataset) else {
            return Err(BuildError::Dataset("no dataset was built".into()));
        };
        let shapes = dsi.shapes(&self.db);
        let picked: Vec<ShapeInput> = which
            .iter()
            .map(|&i| {
                shapes.get(i).copied().ok_or_else(|| {
                    BuildError::Dataset(format!("shape {i} is not in the last build"))
                })
            })
            .collect::<Result<_, _>>()?;
        let reused = picked
            .iter()
            .filter(|&&s| {
                let key = q::thumbnail_key(&self.db, settings, s, view);
                self.db.ctx().store.contains("thumbnail", &key)
            })
            .count();
        let seconds_before = self.thumbnail_seconds();
        self.observer
            .stage_started("thumbnail", picked.len() as u64);
        let db = self.db.clone();
        let view = *view;
        let drawn: Result<Vec<_>, StageError> = self.pool.install(move || {
            picked
                .par_iter()
                .map_with(db, |db, &s| {
                    let t = q::load_thumbnail(db, settings, s, &view);
                    db.ctx().observer.stage_progress("thumbnail");
                    t
                })
                .collect()
        });
        self.observer.stage_finished("thumbnail");
        let drawn = drawn.map_err(BuildError::Stage)?;
        let count = StageCount {
            computed: drawn.len() - reused,
            reused,
            seconds: self.thumbnail_seconds() - seconds_before,
        };
        Ok((drawn, count))
    }

    /// The thumbnail of one mesh file (a query shape), through the same cached mesh stage.
    pub fn file_thumbnail(
        &mut self,
        path: &Path,
        view: &crate::render::ViewParams,
    ) -> Result<Vec<u8>, BuildError> {
        let Some(settings) = self.settings else {
            return Err(BuildError::Dataset("no dataset was built".into()));
        };
        let shape = self.shape_input(path)?;
        let t = q::load_thumbnail(&self.db, settings, shape, view).map_err(BuildError::Stage)?;
        Ok(t.png.clone())
    }

    fn thumbnail_seconds(&self) -> f64 {
        self.db
            .ctx()
            .log
            .stages()
            .get("thumbnail")
            .map_or(0.0, |l| l.seconds)
    }

    pub fn descriptors_of(&self, p: &Pipeline) -> Vec<Descriptor> {
        p.pooling.combine.clone()
    }
}

/// The dataset views a build evaluates: the pipeline's own first, then (with
/// `learn.ablation`) WKS, siHKS and CSD, each without and with LMNN, as in Table 3.
fn dataset_views(p: &Pipeline) -> Vec<(Vec<Descriptor>, bool)> {
    let mut v = vec![(
        p.pooling.combine.clone(),
        p.learn.method == LearnMethod::Lmnn,
    )];
    if p.learn.ablation {
        for combine in [
            vec![Descriptor::Wks],
            vec![Descriptor::Sihks],
            vec![Descriptor::Wks, Descriptor::Sihks],
        ] {
            for lmnn in [false, true] {
                v.push((combine.clone(), lmnn));
            }
        }
    }
    v
}

/// Table 3's name of a combination: "csd" for WKS + siHKS, else the names joined by "+".
fn view_name(combine: &[Descriptor]) -> String {
    if combine == [Descriptor::Wks, Descriptor::Sihks] {
        "csd".to_string()
    } else {
        combine
            .iter()
            .map(|d| d.name())
            .collect::<Vec<_>>()
            .join("+")
    }
}

/// What one (view, split) evaluation produced, with the keys it needed.
#[derive(Clone)]
struct SplitOutcome {
    split: u32,
    lmnn: bool,
    metrics: Arc<q::MetricsArtifact>,
    metrics_key: Key,
    lmnn_key: Option<Key>,
    search_key: Option<Key>,
    search: Option<Arc<SearchArtifact>>,
}

impl SplitOutcome {
    fn add_keys(&self, needed: &mut BTreeMap<&'static str, BTreeSet<Key>>) {
        needed
            .entry("metrics")
            .or_default()
            .insert(self.metrics_key);
        if let Some(k) = self.lmnn_key {
            needed.entry("lmnn").or_default().insert(k);
        }
        if let Some(k) = self.search_key {
            needed.entry("search").or_default().insert(k);
        }
        if let Some(a) = &self.search {
            for t in &a.trials {
                needed.entry("trial").or_default().insert(t.key);
            }
        }
    }
}

fn split_outcome(
    db: &dyn Db,
    dsi: DatasetInput,
    combine: &[Descriptor],
    lmnn: bool,
    s: u32,
) -> Result<SplitOutcome, StageError> {
    let view = View::new(db, combine.to_vec(), lmnn);
    let id = SplitId::new(db, s);
    let metrics = q::load_view_split_metrics(db, dsi, view, s)?;
    Ok(SplitOutcome {
        split: s,
        lmnn,
        metrics,
        metrics_key: q::view_split_metrics_key(db, dsi, view, id)?,
        lmnn_key: if lmnn {
            Some(q::view_lmnn_key(db, dsi, view, id)?)
        } else {
            None
        },
        search_key: q::search_key(db, dsi, view, id)?,
        search: q::load_search(db, dsi, view, s)?,
    })
}

/// The E-measure's ceiling on all shapes and on each split's test part (mean ± std).
fn em_ceiling(labels: &[usize], o: &[SplitOutcome]) -> EmCeiling {
    let of = |l: &[usize]| crate::eval::e_measure_ceiling(l).unwrap_or(0.0);
    let splits: Vec<f64> = o
        .iter()
        .map(|x| {
            of(&x
                .metrics
                .test
                .iter()
                .map(|&i| labels[i])
                .collect::<Vec<_>>())
        })
        .collect();
    EmCeiling {
        baseline: of(labels),
        learned: MeanStd::of(&splits),
    }
}

fn runs_of(o: &[SplitOutcome]) -> Vec<(f64, f64, crate::eval::RetrievalMetrics)> {
    o.iter()
        .map(|x| {
            (
                x.metrics.accuracy.unwrap_or(0.0),
                x.metrics.euclidean_accuracy.unwrap_or(0.0),
                x.metrics.metrics.clone(),
            )
        })
        .collect()
}

fn choices(o: &[SplitOutcome]) -> Vec<SplitChoice> {
    o.iter()
        .filter_map(|x| {
            let a = x.search.as_ref()?;
            let b = a.best();
            Some(SplitChoice {
                split: x.split as usize,
                k: x.lmnn.then_some(b.k),
                outdim: x.lmnn.then_some(b.outdim),
                max_iter: x.lmnn.then_some(b.max_iter),
                knn: b.knn,
                validation_accuracy: b.score.accuracy,
                validation_map: b.score.map,
                trials: a.trials.len(),
            })
        })
        .collect()
}

/// The stored artifacts of a shape's chain: point descriptors only in the form
/// `cache.point_descriptors` persists (so gc reclaims the others).
fn add_shape_keys(
    needed: &mut BTreeMap<&'static str, BTreeSet<Key>>,
    k: &ShapeKeys,
    points: PointStore,
) {
    needed.entry("mesh").or_default().insert(k.mesh);
    needed.entry("laplacian").or_default().insert(k.laplacian);
    needed.entry("eigen").or_default().insert(k.eigen);
    for (d, key) in &k.point {
        let stored = match points {
            PointStore::None => continue,
            PointStore::F32 => q::point_f32_key(*key),
            PointStore::F64 => *key,
        };
        needed.entry(q::point_stage(*d)).or_default().insert(stored);
    }
    for (_, key) in &k.pooled {
        needed.entry("pooled").or_default().insert(*key);
    }
}

fn absolute(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// A failure of the cache itself (full disk, unwritable folder), not of a shape: `--keep-going`
/// must not skip shapes for it.
fn is_cache_failure(e: &StageError) -> bool {
    e.origin == "cache"
}

/// The error for failed shapes: a cache failure first (it is the cause), else the first shape.
fn shapes_error(mut failures: Vec<StageError>) -> BuildError {
    let cache = failures.iter().position(is_cache_failure);
    let first = failures.swap_remove(cache.unwrap_or(0));
    let more = match (failures.len(), cache) {
        (0, _) => String::new(),
        (n, Some(_)) => format!(" (and {n} more failing shapes)"),
        (n, None) => format!(" (and {n} more failing shapes; --keep-going skips them)"),
    };
    BuildError::Shapes { first, more }
}

/// `dataset.scale` when it is a number; `None` for "auto".
fn fixed_scale(p: &Pipeline) -> Option<f64> {
    match p.dataset.scale {
        ScaleCfg::Factor(f) => Some(f),
        ScaleCfg::Auto => None,
    }
}

/// Whether the dataset file `path` (bytes read) is a point cloud: its format declares no
/// faces (`mesh::probe`). An unknown extension counts as a mesh; the mesh stage reports it.
fn is_cloud(path: &Path, bytes: &[u8]) -> bool {
    crate::mesh::MeshFormat::from_path(path)
        .is_some_and(|f| !crate::mesh::probe::declares_faces(bytes, f))
}

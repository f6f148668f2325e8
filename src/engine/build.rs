//! The build driver: the [`Engine`], the per-shape chains in parallel, then the dataset
//! stages of every view, and the [`Summary`]; `--shard` builds. The salsa inputs a build
//! sets are in `inputs`; queries, gc's reachability and thumbnails have files of their own.
use super::config::{Descriptor, LearnMethod, LoadedPipeline, Pipeline, ScaleCfg};
use super::dataset::{self, ResolvedDataset};
use super::key::Key;
use super::log::Observer;
use super::queries::{
    self as q, ChainPart, Computed, Database, DatasetInput, Db, ImportInput, SearchArtifact,
    Settings, ShapeInput, SplitId, StageError, View,
};
use super::query_index::DatasetStamps;
use super::store::Store;
use super::summary::{
    AblationRow, ClassSplit, DatasetPaths, EmCeiling, Learned, MeanStd, Skipped, SplitChoice,
    StageCount, Stages, Summary,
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

/// A long-lived engine: one salsa database and store, reused across builds of a sweep.
pub struct Engine {
    pub(super) db: Database,
    /// The last build's dataset, restricted to the shapes that were kept.
    pub(super) last: Option<ResolvedDataset>,
    /// Every mesh file seen, by path (hashed: 100,000 paths are looked up per query).
    pub(super) shapes: HashMap<PathBuf, ShapeInput>,
    pub(super) imports: BTreeMap<(Descriptor, PathBuf), ImportInput>,
    pub(super) settings: Option<Settings>,
    pub(super) dataset: Option<DatasetInput>,
    pub(super) pool: rayon::ThreadPool,
    pub(super) observer: Arc<dyn Observer>,
    /// Procedural datasets already written by this engine (a sweep writes each once).
    pub(super) generated: Vec<(PathBuf, super::config::GenerateCfg)>,
    /// The stamps of the files the last `prepare` read, taken before reading them.
    pub(super) stamps: DatasetStamps,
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

    /// One full build of a pipeline: the per-shape chains, the shapes kept, the dataset
    /// stages of every view, the summary.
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

        let mut kept = self.keep_shapes(p, &origin, opts.keep_going, &ds, &shapes, results)?;
        let imported = self.prepare_imports(p, &ds, &origin)?;
        let found = Found {
            unlabelled: ds.unlabelled,
            meshes_dir: ds.meshes_dir.clone(),
            labels_file: ds.labels_file.clone(),
        };
        let (dsi, class_split) = self.set_dataset(p, settings, ds, &mut kept, imported);
        let ev = self.evaluate(p, dsi)?;
        let stages = self.count_stages(settings, &kept.shapes, &kept.chain, &ev.needed);
        Ok(Summary {
            pipeline: p.name.clone(),
            shapes: kept.labels.len(),
            clouds: self.clouds(&kept.shapes),
            classes: kept.labels.iter().collect::<BTreeSet<_>>().len(),
            dataset: dataset_paths(p, &found),
            stages,
            baseline: ev.baselines[0].metrics.clone(),
            learned: learned(p, &ev.outcomes[0]),
            notes: self.notes(&found, &kept.shapes),
            seconds: t0.elapsed().as_secs_f64(),
            shapes_per_second: per_second(shapes.len(), shape_seconds),
            overrides: lp
                .overrides
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect(),
            skipped: kept.skipped,
            scale: settings.scale(&self.db),
            class_split,
            em_ceiling: em_ceiling(&kept.labels, &ev.outcomes[0]),
            ablation: p.learn.ablation.then(|| ablation(&ev)),
        })
    }

    /// The shapes whose chains succeeded. A failure stops the build, unless `keep_going`
    /// skips the failing shapes (noted) and the protocol still holds without them; a cache
    /// failure always stops it.
    fn keep_shapes(
        &self,
        p: &Pipeline,
        origin: &str,
        keep_going: bool,
        ds: &ResolvedDataset,
        shapes: &[ShapeInput],
        results: Vec<Result<Computed, StageError>>,
    ) -> Result<Kept, BuildError> {
        let mut kept = Kept::default();
        let mut failures = Vec::new();
        for (i, r) in results.into_iter().enumerate() {
            match r {
                Ok(c) => {
                    kept.chain.push(c);
                    kept.index.push(i);
                    kept.shapes.push(shapes[i]);
                    kept.labels.push(ds.labels[i]);
                }
                Err(e) => failures.push(e),
            }
        }
        if failures.is_empty() {
            return Ok(kept);
        }
        if !keep_going || failures.iter().any(is_cache_failure) {
            return Err(shapes_error(failures));
        }
        for e in &failures {
            self.observer.note(&format!("skipped {e}"));
            kept.skipped.push(Skipped {
                shape: e.origin.clone(),
                stage: e.stage.to_string(),
                error: e.message.clone(),
            });
        }
        let rest = ResolvedDataset {
            labels: kept.labels.clone(),
            files: kept
                .shapes
                .iter()
                .map(|s| s.path(&self.db).clone())
                .collect(),
            ..ds.clone()
        };
        dataset::check_protocol(p, &rest, origin).map_err(|e| {
            BuildError::Dataset(format!(
                "after skipping {} failing shapes: {e}",
                failures.len()
            ))
        })?;
        Ok(kept)
    }

    /// Sets the dataset input to the kept shapes (importing descriptors: every labelled
    /// model, whose labels replace `kept.labels`) and records their dataset as the last
    /// build's; returns the input and the per-class split table.
    fn set_dataset(
        &mut self,
        p: &Pipeline,
        settings: Settings,
        ds: ResolvedDataset,
        kept: &mut Kept,
        imported: Vec<ImportInput>,
    ) -> (DatasetInput, Vec<ClassSplit>) {
        // Moved, not copied, when every shape is kept (imports: every labelled model).
        let last = if !imported.is_empty() || kept.index.len() == ds.files.len() {
            ds
        } else {
            let good = &kept.index;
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
        if !imported.is_empty() {
            kept.labels = last.labels.clone();
        }
        let class_split = dataset::class_splits(p, &last.class_names, &kept.labels);
        self.last = Some(last);
        let dsi = self.sync_dataset(
            p,
            settings,
            kept.shapes.clone(),
            kept.labels.clone(),
            imported,
        );
        (dsi, class_split)
    }

    /// The dataset stages of every view: its baseline on all shapes, then its splits (LMNN
    /// and metrics on each test part), on the build's workers.
    fn evaluate(&self, p: &Pipeline, dsi: DatasetInput) -> Result<Evaluated, BuildError> {
        let stage = BuildError::Stage;
        let splits = p.eval.splits as u32;
        let views = dataset_views(p);
        let db = self.db.clone();
        let mut needed: BTreeMap<&'static str, BTreeSet<Key>> = BTreeMap::new();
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
        let baselines = self.baselines(dsi, &views, &mut needed)?;
        let outcomes = self.split_outcomes(dsi, &views, splits, &mut needed)?;
        for s in ["lmnn", "metrics"] {
            self.observer.stage_finished(s);
        }
        Ok(Evaluated {
            views,
            baselines,
            outcomes,
            needed,
        })
    }

    /// Baselines (all shapes, no learning) of every view, on the build's workers (`--jobs`;
    /// their allocator heaps are warm from the per-shape chains).
    fn baselines(
        &self,
        dsi: DatasetInput,
        views: &[(Vec<Descriptor>, bool)],
        needed: &mut BTreeMap<&'static str, BTreeSet<Key>>,
    ) -> Result<Vec<Arc<q::MetricsArtifact>>, BuildError> {
        let mut baselines = Vec::new();
        let (base_db, base_views) = (self.db.clone(), views.to_vec());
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
        for (metrics, key) in evaluated.map_err(BuildError::Stage)? {
            baselines.push(metrics);
            needed.entry("metrics").or_default().insert(key);
        }
        Ok(baselines)
    }

    /// Every (view, split) evaluation in parallel; per view, its splits in order.
    fn split_outcomes(
        &self,
        dsi: DatasetInput,
        views: &[(Vec<Descriptor>, bool)],
        splits: u32,
        needed: &mut BTreeMap<&'static str, BTreeSet<Key>>,
    ) -> Result<Vec<Vec<SplitOutcome>>, BuildError> {
        let tasks: Vec<(usize, u32)> = (0..views.len())
            .flat_map(|v| (0..splits).map(move |s| (v, s)))
            .collect();
        let worker_db = self.db.clone();
        let task_views = views.to_vec();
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
            let o = r.map_err(BuildError::Stage)?;
            o.add_keys(needed);
            outcomes[i / splits as usize].push(o);
        }
        Ok(outcomes)
    }

    /// How many of `shapes` are point clouds.
    fn clouds(&self, shapes: &[ShapeInput]) -> usize {
        shapes.iter().filter(|s| s.cloud(&self.db)).count()
    }

    /// The build's notes: the log's, then the files not in the labels and the mix of
    /// meshes and clouds.
    fn notes(&self, found: &Found, shapes: &[ShapeInput]) -> Vec<String> {
        let mut notes = self.db.ctx().log.notes();
        if found.unlabelled > 0 {
            notes.push(format!(
                "{}: {} mesh files are not in the labels and were ignored",
                found.meshes_dir.display(),
                found.unlabelled
            ));
        }
        let clouds = self.clouds(shapes);
        if clouds > 0 {
            notes.push(format!(
                "dataset: {} meshes and {clouds} point clouds",
                shapes.len() - clouds
            ));
        }
        notes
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
            shapes_per_second: per_second(mine.len(), shape_seconds),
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
}

/// The dataset views a build evaluates: the pipeline's own first, then (with
/// `learn.ablation`) WKS, siHKS and CSD, each without and with LMNN, as in Table 3.
pub(super) fn dataset_views(p: &Pipeline) -> Vec<(Vec<Descriptor>, bool)> {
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

/// The shapes a build kept, in dataset order.
#[derive(Default)]
struct Kept {
    /// Their indices in the dataset.
    index: Vec<usize>,
    shapes: Vec<ShapeInput>,
    labels: Vec<usize>,
    /// What each one's chain computed.
    chain: Vec<Computed>,
    /// The failing shapes `--keep-going` skipped.
    skipped: Vec<Skipped>,
}

/// What the resolved dataset said beyond its kept shapes, for the summary.
struct Found {
    unlabelled: usize,
    meshes_dir: PathBuf,
    labels_file: String,
}

/// The dataset stages' results, per view (the pipeline's own first): its baseline and its
/// splits' outcomes; and the dataset-level keys they needed (per-shape ones are counted
/// from the chains).
struct Evaluated {
    views: Vec<(Vec<Descriptor>, bool)>,
    baselines: Vec<Arc<q::MetricsArtifact>>,
    outcomes: Vec<Vec<SplitOutcome>>,
    needed: BTreeMap<&'static str, BTreeSet<Key>>,
}

/// The summary's `learned` block: the pipeline's own view over its splits.
fn learned(p: &Pipeline, own: &[SplitOutcome]) -> Learned {
    let method = match p.learn.method {
        LearnMethod::Lmnn => "lmnn",
        LearnMethod::None => "none",
    };
    let mut learned = Learned::from_splits(method, &runs_of(own));
    learned.search = choices(own);
    learned
}

/// The ablation table: every view but the pipeline's own.
fn ablation(ev: &Evaluated) -> Vec<AblationRow> {
    ev.views
        .iter()
        .zip(&ev.outcomes)
        .zip(&ev.baselines)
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
}

/// The summary's dataset paths, absolute (no mesh folder when descriptors are imported).
fn dataset_paths(p: &Pipeline, found: &Found) -> DatasetPaths {
    DatasetPaths {
        meshes: if p.dataset.descriptors.is_some() {
            String::new()
        } else {
            absolute(&found.meshes_dir)
        },
        labels: p
            .dataset
            .labels
            .as_deref()
            .map(absolute)
            .unwrap_or_else(|| found.labels_file.clone()),
        descriptors: p
            .dataset
            .descriptors
            .iter()
            .flatten()
            .map(|(d, f)| (d.name().to_string(), absolute(f)))
            .collect(),
    }
}

/// `n` shapes in `seconds` (0 when no time passed).
fn per_second(n: usize, seconds: f64) -> f64 {
    if seconds > 0.0 {
        n as f64 / seconds
    } else {
        0.0
    }
}

fn absolute(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// `dataset.scale` when it is a number; `None` for "auto".
pub(super) fn fixed_scale(p: &Pipeline) -> Option<f64> {
    match p.dataset.scale {
        ScaleCfg::Factor(f) => Some(f),
        ScaleCfg::Auto => None,
    }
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

//! The salsa inputs a pipeline sets on the [`Engine`]: the dataset resolved and its files
//! hashed (each stamped first, for the query index), the settings, the dataset input, the
//! imported descriptor files; and what the last build set, for reports and the Python
//! package.
use super::build::{fixed_scale, BuildError, Engine};
use super::config::{Descriptor, LearnMethod, Pipeline};
use super::dataset::{self, ResolvedDataset};
use super::key::Key;
use super::queries::{self as q, DatasetInput, Db, ImportInput, Settings, ShapeInput, StageError};
use super::query_index::{self, DatasetStamps, FileStamp};
use rayon::prelude::*;
use salsa::Setter;
use std::collections::BTreeMap;
use std::path::Path;

/// For each `field: setter = value` of salsa input `input`, sets the field where its value
/// differs (setting an equal value would still invalidate every query that reads it).
macro_rules! set_changed {
    ($db:expr, $input:expr, $($field:ident: $set:ident = $value:expr),+ $(,)?) => {
        $({
            let value = $value;
            if *$input.$field($db) != value {
                $input.$set($db).to(value);
            }
        })+
    };
}

impl Engine {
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
    pub(super) fn prepare(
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
    pub(super) fn prepare_imports(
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

    pub(super) fn sync_settings(&mut self, p: &Pipeline) -> Settings {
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
        set_changed!(
            db,
            s,
            mesh: set_mesh = p.mesh.clone(),
            cloud: set_cloud = p.cloud.clone(),
            laplacian: set_laplacian = p.laplacian.clone(),
            eigen: set_eigen = p.eigen.clone(),
            wks: set_wks = d.wks.clone(),
            sihks: set_sihks = d.sihks.clone(),
            hks: set_hks = d.hks.clone(),
            descriptors: set_descriptors = wanted,
        );
        if s.points(db) != p.cache.point_descriptors {
            s.set_points(db).to(p.cache.point_descriptors);
        }
        s
    }

    pub(super) fn sync_dataset(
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
        set_changed!(
            db,
            d,
            shapes: set_shapes = shapes,
            labels: set_labels = labels,
            learn: set_learn = p.learn.clone(),
            eval: set_eval = p.eval.clone(),
            combine: set_combine = p.pooling.combine.clone(),
            imported: set_imported = imported,
        );
        d
    }

    /// Registers a single extra mesh file (a query shape) and returns its input.
    pub fn shape_input(&mut self, path: &Path) -> Result<ShapeInput, BuildError> {
        let bytes = std::fs::read(path)
            .map_err(|e| BuildError::Dataset(format!("{}: cannot read: {e}", path.display())))?;
        Ok(self.shape_for(path, Key::of_bytes(&bytes), is_cloud(path, &bytes)))
    }

    /// The salsa input of mesh file `path` with content key `h` (updated if it changed).
    pub(super) fn shape_for(&mut self, path: &Path, h: Key, cloud: bool) -> ShapeInput {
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

    pub fn descriptors_of(&self, p: &Pipeline) -> Vec<Descriptor> {
        p.pooling.combine.clone()
    }
}

/// Whether the dataset file `path` (bytes read) is a point cloud: its format declares no
/// faces (`mesh::probe`). An unknown extension counts as a mesh; the mesh stage reports it.
fn is_cloud(path: &Path, bytes: &[u8]) -> bool {
    crate::mesh::MeshFormat::from_path(path)
        .is_some_and(|f| !crate::mesh::probe::declares_faces(bytes, f))
}

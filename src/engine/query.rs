//! `csd query`: one mesh file against a built dataset, and the query index that lets a
//! query skip the build while no dataset file changed (`query_index`).
use super::build::{fixed_scale, BuildError, BuildOptions, Engine};
use super::config::{LearnMethod, LoadedPipeline, Pipeline};
use super::queries::{
    self as q, ChainPart, DatabaseArtifact, Db, LmnnArtifact, ShapeInput, SplitId, StageError,
};
use super::query_index::{self, QueryBasis, QueryIndex};
use salsa::Setter;
use std::path::Path;
use std::sync::Arc;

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

impl Engine {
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
}

//! What `csd cache gc` keeps: every artifact a pipeline reaches, derived without computing
//! anything.
use super::build::{dataset_views, fixed_scale, BuildError, Engine};
use super::config::{LoadedPipeline, PointStore};
use super::key::Key;
use super::queries::{self as q, Db, SearchArtifact, ShapeKeys, SplitId, View};
use super::query_index;
use std::collections::{BTreeMap, BTreeSet};

impl Engine {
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

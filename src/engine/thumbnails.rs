//! The report's thumbnails: the last build's shapes drawn in parallel where not cached, and
//! one mesh file's (a query shape) through the same cached mesh stage.
use super::build::{BuildError, Engine};
use super::queries::{self as q, Db, ShapeInput, StageError};
use super::summary::StageCount;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;

impl Engine {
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
}

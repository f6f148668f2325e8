//! The range checks of every pipeline key ([`Pipeline::validate`]), run by `config::parse`
//! on the file and after each `--set`.
use super::config::{
    err, grid_len, ConfigError, Descriptor, LearnMethod, Pipeline, ScaleCfg, Tunable,
};

impl Pipeline {
    /// Range checks of every key; `origin` names the file (or `--set`) in errors.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, what: String| Err(err(origin, format!("{key} {what}")));
        if let Some(n) = self.mesh.target_faces {
            if n < 4 {
                return bad(
                    "mesh.target_faces",
                    format!("must be at least 4 (a closed surface), got {n}"),
                );
            }
        }
        let ds = &self.dataset;
        if let Some(files) = &ds.descriptors {
            // Precomputed pooled descriptors: labels from a .cla, no meshes.
            if files.is_empty() {
                return bad(
                    "dataset.descriptors",
                    "must name at least one CSV file, e.g. { wks = \"wks.csv\" }".into(),
                );
            }
            if ds.labels.is_none() {
                return bad(
                    "dataset.labels",
                    "is missing: precomputed descriptors take their labels from a .cla file".into(),
                );
            }
            if ds.label_regex.is_some() || ds.generate.is_some() || ds.meshes.is_some() {
                return bad(
                    "dataset.descriptors",
                    "conflicts with dataset.meshes, label_regex and generate: give one start"
                        .into(),
                );
            }
            let wanted: Vec<Descriptor> = if self.learn.ablation {
                vec![Descriptor::Wks, Descriptor::Sihks]
            } else {
                self.pooling.combine.clone()
            };
            if let Some(d) = wanted.iter().find(|d| !files.contains_key(d)) {
                return bad(
                    "dataset.descriptors",
                    format!("has no {d} file, which pooling.combine or learn.ablation needs"),
                );
            }
        } else if ds.meshes.is_none() {
            return bad(
                "dataset.meshes",
                "is missing: name the folder of mesh files".into(),
            );
        }
        match (&ds.labels, &ds.label_regex) {
            (None, None) => {
                return bad(
                    "dataset.labels",
                    "is missing: give a .cla file or label_regex".into(),
                )
            }
            (Some(_), Some(_)) => {
                return bad(
                    "dataset.label_regex",
                    "conflicts with dataset.labels: give one".into(),
                )
            }
            (None, Some(re)) => {
                if let Err(e) = regex::Regex::new(re) {
                    let first = e
                        .to_string()
                        .lines()
                        .last()
                        .unwrap_or("")
                        .trim()
                        .to_string();
                    return bad(
                        "dataset.label_regex",
                        format!("is not a valid regex: {first}"),
                    );
                }
            }
            _ => {}
        }
        if ds.generate.is_some() && ds.labels.is_none() {
            return bad(
                "dataset.generate",
                "needs dataset.labels (where the .cla is written)".into(),
            );
        }
        if let Some(g) = &ds.generate {
            if g.classes < 2 {
                return bad(
                    "dataset.generate.classes",
                    format!("must be >= 2, got {}", g.classes),
                );
            }
            if g.per_class < 2 {
                return bad(
                    "dataset.generate.per_class",
                    format!("must be >= 2, got {}", g.per_class),
                );
            }
            if !(16..=512).contains(&g.resolution) {
                return bad(
                    "dataset.generate.resolution",
                    format!("must be in 16..=512, got {}", g.resolution),
                );
            }
        }
        if let ScaleCfg::Factor(f) = ds.scale {
            if !(f.is_finite() && f > 0.0) {
                return bad(
                    "dataset.scale",
                    format!("must be a finite number > 0 or \"auto\", got {f}"),
                );
            }
        }
        let limit = crate::mesh::holes::MAX_EDGES_LIMIT;
        if self.mesh.fill_holes > limit {
            return bad(
                "mesh.fill_holes",
                format!(
                    "must be at most {limit} boundary edges (0: no filling), got {}",
                    self.mesh.fill_holes
                ),
            );
        }
        if let Some((key, what)) = self.cloud.problem() {
            return bad(key, what);
        }
        let m = self.laplacian.mollify;
        if !(m.is_finite() && (0.0..0.1).contains(&m)) {
            return bad("laplacian.mollify", format!("must be in [0, 0.1), got {m}"));
        }
        let e = &self.eigen;
        if e.k < 3 {
            return bad(
                "eigen.k",
                format!(
                    "must be >= 3 (WKS starts at the second eigenvalue), got {}",
                    e.k
                ),
            );
        }
        if !e.shift.is_finite() || e.shift > 0.0 {
            return bad(
                "eigen.shift",
                format!(
                    "must be a finite number <= 0 (below the spectrum), got {}",
                    e.shift
                ),
            );
        }
        if !(e.tol > 0.0 && e.tol < 1e-2) {
            return bad("eigen.tol", format!("must be in (0, 0.01), got {}", e.tol));
        }
        let max_slices = crate::spectral::slicing::MAX_SLICES;
        if e.slices > max_slices {
            return bad(
                "eigen.slices",
                format!(
                    "must be in 0..={max_slices} (0: automatic), got {}",
                    e.slices
                ),
            );
        }
        let w = &self.descriptors.wks;
        if w.dim < 2 {
            return bad(
                "descriptors.wks.dim",
                format!("must be >= 2, got {}", w.dim),
            );
        }
        if !(w.variance.is_finite() && w.variance > 0.0) {
            return bad(
                "descriptors.wks.variance",
                format!("must be > 0, got {}", w.variance),
            );
        }
        let s = &self.descriptors.sihks;
        if !(s.alpha.is_finite() && s.alpha > 1.0) {
            return bad(
                "descriptors.sihks.alpha",
                format!("must be > 1, got {}", s.alpha),
            );
        }
        check_grid("descriptors.sihks.t", s.t, origin)?;
        let samples = grid_len(s.t);
        if s.freqs < 1 || s.freqs + 1 > samples {
            return bad(
                "descriptors.sihks.freqs",
                format!(
                    "must be in 1..={} for a grid of {samples} samples, got {}",
                    samples - 1,
                    s.freqs
                ),
            );
        }
        check_grid("descriptors.hks.t", self.descriptors.hks.t, origin)?;
        let c = &self.pooling.combine;
        if c.is_empty() {
            return bad(
                "pooling.combine",
                "must name at least one descriptor".into(),
            );
        }
        for (i, d) in c.iter().enumerate() {
            if c[..i].contains(d) {
                return bad("pooling.combine", format!("names {d} twice"));
            }
        }
        let l = &self.learn;
        if l.method == LearnMethod::Lmnn {
            if l.k == Tunable::Fixed(0) {
                return bad("learn.k", "must be >= 1 or \"auto\"".into());
            }
            // With imported descriptors the dimension is known only once the CSVs are read
            // (checked then, see `engine::import`).
            let d = self.combined_dim();
            if let Some(outdim) = l.outdim.fixed() {
                if outdim < 1 || (self.dataset.descriptors.is_none() && outdim > d) {
                    return bad(
                        "learn.outdim",
                        format!(
                            "must be in 1..={d} (the descriptor dimension) or \"auto\", got {outdim}"
                        ),
                    );
                }
            }
            if l.max_iter == Tunable::Fixed(0) {
                return bad("learn.max_iter", "must be >= 1 or \"auto\"".into());
            }
            if !(0.0..=1.0).contains(&l.mu) {
                return bad("learn.mu", format!("must be in [0, 1], got {}", l.mu));
            }
        }
        if l.ablation && l.method != LearnMethod::Lmnn {
            return bad(
                "learn.ablation",
                "needs learn.method = \"lmnn\" (it compares rows without and with LMNN)".into(),
            );
        }
        let v = &self.eval;
        if !(v.train_ratio > 0.0 && v.train_ratio < 1.0) {
            return bad(
                "eval.train_ratio",
                format!("must be in (0, 1), got {}", v.train_ratio),
            );
        }
        if v.splits < 1 {
            return bad("eval.splits", "must be >= 1".into());
        }
        if v.knn == Tunable::Fixed(0) {
            return bad("eval.knn", "must be >= 1 or \"auto\"".into());
        }
        Ok(())
    }
}

fn check_grid(key: &str, t: [f64; 3], origin: &str) -> Result<(), ConfigError> {
    let [a, b, s] = t;
    if !(a.is_finite() && b.is_finite() && s.is_finite() && s > 0.0 && b > a) {
        return Err(err(
            origin,
            format!("{key} must be [start, end, step] with end > start and step > 0, got {t:?}"),
        ));
    }
    if (b - a) / s > 1e5 {
        return Err(err(origin, format!("{key} has more than 100000 samples")));
    }
    Ok(())
}

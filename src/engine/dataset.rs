//! Resolving a pipeline's dataset: which mesh files, in which order, with which classes.
use super::config::Pipeline;
use crate::eval::splits::train_count;
use crate::mesh::labels::{self, ClassLabels};
use crate::mesh::MeshFormat;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The shapes of a dataset in model-id order with their class indices.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResolvedDataset {
    pub meshes_dir: PathBuf,
    pub labels_file: String,
    pub files: Vec<PathBuf>,
    /// Model id (PSB) or position in the sorted stems (regex labels), per file.
    pub model_ids: Vec<u64>,
    pub labels: Vec<usize>,
    pub class_names: Vec<String>,
    /// Mesh files in the folder that the labels do not mention (ignored, reported).
    pub unlabelled: usize,
}

impl ResolvedDataset {
    pub fn class_counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.class_names.len()];
        for &l in &self.labels {
            c[l] += 1;
        }
        c
    }
}

/// Lists the mesh files of a folder, sorted by file name.
pub fn list_meshes(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let rd = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: cannot list the mesh folder: {e}", dir.display()))?;
    let mut out: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && MeshFormat::from_path(p).is_some())
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(format!(
            "{}: no .obj, .off, .ply or .stl files in the mesh folder",
            dir.display()
        ));
    }
    Ok(out)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// The labels of a pipeline that starts from precomputed descriptors: the models of the
/// `.cla` in model-id order (row i of every CSV is the i-th), no mesh files.
pub fn resolve_labels_only(p: &Pipeline) -> Result<ResolvedDataset, String> {
    let cla_path = p
        .dataset
        .labels
        .clone()
        .ok_or("dataset.labels is missing")?;
    let text = std::fs::read_to_string(&cla_path)
        .map_err(|e| format!("{}: cannot read: {e}", cla_path.display()))?;
    let cla = labels::parse_cla(&text).map_err(|e| format!("{}: {e}", cla_path.display()))?;
    let out = ResolvedDataset {
        meshes_dir: PathBuf::new(),
        labels_file: cla_path.display().to_string(),
        files: Vec::new(),
        model_ids: cla.models.iter().map(|m| m.0).collect(),
        labels: cla.models.iter().map(|m| m.1).collect(),
        class_names: cla.class_names.clone(),
        unlabelled: 0,
    };
    check_classes(&out, cla_path.display().to_string())?;
    Ok(out)
}

/// Matches the pipeline's mesh folder against its labels (a .cla file or a regex).
pub fn resolve(p: &Pipeline) -> Result<ResolvedDataset, String> {
    let dir = p
        .dataset
        .meshes
        .clone()
        .ok_or("dataset.meshes is missing")?;
    let files = list_meshes(&dir)?;
    if let Some(cla_path) = &p.dataset.labels {
        let text = std::fs::read_to_string(cla_path)
            .map_err(|e| format!("{}: cannot read: {e}", cla_path.display()))?;
        let cla = labels::parse_cla(&text).map_err(|e| format!("{}: {e}", cla_path.display()))?;
        let mut by_id: BTreeMap<u64, PathBuf> = BTreeMap::new();
        for f in &files {
            if let Ok(id) = stem(f).parse::<u64>() {
                if let Some(prev) = by_id.insert(id, f.clone()) {
                    return Err(format!(
                        "{}: model id {id} has two mesh files: {} and {}",
                        dir.display(),
                        prev.display(),
                        f.display()
                    ));
                }
            }
        }
        let mut out = ResolvedDataset {
            meshes_dir: dir.clone(),
            labels_file: cla_path.display().to_string(),
            files: Vec::new(),
            model_ids: Vec::new(),
            labels: Vec::new(),
            class_names: cla.class_names.clone(),
            unlabelled: 0,
        };
        for &(id, class) in &cla.models {
            let f = by_id.remove(&id).ok_or_else(|| {
                format!("{}: model {id} has no mesh file in {} (expected a file named {id}.obj/.off/.ply/.stl, leading zeros allowed)", cla_path.display(), dir.display())
            })?;
            out.files.push(f);
            out.model_ids.push(id);
            out.labels.push(class);
        }
        out.unlabelled = files.len() - out.files.len();
        check_classes(&out, cla_path.display().to_string())?;
        Ok(out)
    } else {
        let re = p
            .dataset
            .label_regex
            .clone()
            .ok_or("dataset.labels is missing")?;
        let stems: Vec<String> = files.iter().map(|f| stem(f)).collect();
        let cla: ClassLabels = labels::labels_from_regex(&stems, &re)
            .map_err(|e| format!("dataset.label_regex: {e}"))?;
        let mut out = ResolvedDataset {
            meshes_dir: dir.clone(),
            labels_file: format!("label_regex {re}"),
            files: Vec::new(),
            model_ids: Vec::new(),
            labels: Vec::new(),
            class_names: cla.class_names.clone(),
            unlabelled: 0,
        };
        for &(id, class) in &cla.models {
            let f = files
                .get(id as usize)
                .ok_or_else(|| format!("dataset.label_regex: model {id} out of range"))?;
            out.files.push(f.clone());
            out.model_ids.push(id);
            out.labels.push(class);
        }
        check_classes(&out, "dataset.label_regex".into())?;
        Ok(out)
    }
}

fn check_classes(d: &ResolvedDataset, origin: String) -> Result<(), String> {
    if d.class_names.len() < 2 {
        return Err(format!(
            "{origin}: needs at least 2 classes, found {}",
            d.class_names.len()
        ));
    }
    for (c, &n) in d.class_counts().iter().enumerate() {
        if n < 2 {
            return Err(format!(
                "{origin}: class {} has {n} shape(s); every class needs at least 2",
                d.class_names[c]
            ));
        }
    }
    Ok(())
}

/// Per class: (shapes, training shapes of every split), by [`eval::splits::train_count`].
pub fn split_counts(p: &Pipeline, d: &ResolvedDataset) -> Vec<(usize, usize)> {
    let min_train = p.learn.min_train();
    d.class_counts()
        .into_iter()
        .map(|n| (n, train_count(n, p.eval.train_ratio, min_train)))
        .collect()
}

/// The summary's per-class split table for the shapes that were built (`labels`).
pub fn class_splits(
    p: &Pipeline,
    class_names: &[String],
    labels: &[usize],
) -> Vec<super::summary::ClassSplit> {
    let mut counts = vec![0usize; class_names.len()];
    for &l in labels {
        counts[l] += 1;
    }
    let min_train = p.learn.min_train();
    counts
        .into_iter()
        .zip(class_names)
        .map(|(n, name)| {
            let train = train_count(n, p.eval.train_ratio, min_train);
            super::summary::ClassSplit {
                class: name.clone(),
                shapes: n,
                train,
                test: n - train,
            }
        })
        .collect()
}

/// Checks the evaluation parameters against the class sizes, naming the key at fault.
/// Returns the build-log notes: the classes that go wholly to training (too small to keep a
/// test shape once learning has its k + 1).
pub fn check_protocol(
    p: &Pipeline,
    d: &ResolvedDataset,
    origin: &str,
) -> Result<Vec<String>, String> {
    let counts = split_counts(p, d);
    let mut notes = Vec::new();
    if counts.iter().all(|&(n, t)| t == n) {
        return Err(format!(
            "{origin}: no class is large enough to keep a test shape (eval.train_ratio = {}, \
             learning needs {} training shapes per class); add shapes or lower learn.k",
            p.eval.train_ratio,
            p.learn.min_train()
        ));
    }
    if counts.iter().all(|&(n, t)| n - t < 2) {
        // Whose fault: the ratio alone, or the k + 1 training shapes learning needs.
        let by_ratio = counts
            .iter()
            .all(|&(n, _)| n - train_count(n, p.eval.train_ratio, 1) < 2);
        let cause = match (p.learn.method, p.learn.k.fixed()) {
            (super::config::LearnMethod::Lmnn, Some(k)) if !by_ratio => format!(
                "learn.k = {k} needs {} training shapes per class, which leaves",
                k + 1
            ),
            _ => format!("eval.train_ratio = {} leaves", p.eval.train_ratio),
        };
        return Err(format!(
            "{origin}: {cause} no test shape for retrieval in any class (it needs 2 test \
             shapes of a class); lower learn.k or eval.train_ratio"
        ));
    }
    let (mut min_train, mut min_class) = (usize::MAX, 0);
    for (c, &(n, train)) in counts.iter().enumerate() {
        if train == n {
            notes.push(format!(
                "{origin}: class {} has {n} shapes, too few to keep a test shape: all {n} are \
                 training shapes in every split",
                d.class_names[c]
            ));
        }
        if train < min_train {
            min_train = train;
            min_class = c;
        }
    }
    if let Some(knn) = p.eval.knn.fixed() {
        if knn > min_train {
            return Err(format!(
                "{origin}: eval.knn = {knn} is larger than the smallest training class ({}: {min_train} training shapes)",
                d.class_names[min_class]
            ));
        }
    }
    if let Some(k) = p.learn.k.fixed() {
        if p.learn.method == super::config::LearnMethod::Lmnn && k + 1 > min_train {
            return Err(format!(
                "{origin}: learn.k = {k} needs {} shapes per class, but class {} has {min_train}; \
                 lower learn.k",
                k + 1,
                d.class_names[min_class]
            ));
        }
    }
    Ok(notes)
}

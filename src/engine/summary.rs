//! The build summary (DESIGN.md "Build summary"): what `--json` prints and OUT/summary.json
//! holds. Field names are a contract with other tools; extend, do not rename.
use crate::eval::RetrievalMetrics;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use std::collections::BTreeMap;

/// Stages in dataflow order (the order of the `stages` object).
pub const STAGE_ORDER: [&str; 12] = [
    "mesh",
    "laplacian",
    "eigen",
    "wks",
    "sihks",
    "hks",
    "pooled",
    "trial",
    "search",
    "lmnn",
    "metrics",
    "thumbnail",
];

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageCount {
    pub computed: usize,
    pub reused: usize,
    /// Compute seconds summed over the artifacts computed (over all worker threads).
    pub seconds: f64,
}

/// Per-stage counts, serialised as an object in dataflow order.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(transparent)]
pub struct Stages(pub BTreeMap<String, StageCount>);

impl Stages {
    pub fn ordered(&self) -> Vec<(&str, &StageCount)> {
        let mut v: Vec<(&str, &StageCount)> = self.0.iter().map(|(k, c)| (k.as_str(), c)).collect();
        v.sort_by_key(|(k, _)| {
            STAGE_ORDER
                .iter()
                .position(|s| s == k)
                .unwrap_or(usize::MAX)
        });
        v
    }

    pub fn add(&mut self, other: &Stages) {
        for (k, c) in &other.0 {
            let e = self.0.entry(k.clone()).or_default();
            e.computed += c.computed;
            e.reused += c.reused;
            e.seconds += c.seconds;
        }
    }
}

impl Serialize for Stages {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let ordered = self.ordered();
        let mut m = s.serialize_map(Some(ordered.len()))?;
        for (k, c) in ordered {
            m.serialize_entry(k, c)?;
        }
        m.end()
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    /// Mean and population standard deviation (over the splits).
    pub fn of(xs: &[f64]) -> MeanStd {
        if xs.is_empty() {
            return MeanStd::default();
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        MeanStd {
            mean,
            std: var.sqrt(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetPaths {
    /// The mesh folder; empty when the pipeline starts from precomputed descriptors.
    pub meshes: String,
    pub labels: String,
    /// `dataset.descriptors`: descriptor name → absolute CSV path (imported pipelines only).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub descriptors: BTreeMap<String, String>,
}

/// The hyperparameters the search chose for one split (only those that were "auto" are
/// chosen; the others are reported as configured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitChoice {
    pub split: usize,
    /// LMNN parameters (absent without learning).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outdim: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iter: Option<usize>,
    pub knn: usize,
    /// Validation kNN accuracy and mAP of the chosen trial.
    pub validation_accuracy: f64,
    /// `null` where undefined (no validation class with two shapes).
    pub validation_map: Option<f64>,
    pub trials: usize,
}

/// One row of the ablation table (PAPER.md Table 3): a descriptor without or with LMNN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AblationRow {
    /// "wks", "sihks" or "csd".
    pub descriptor: String,
    /// "none" or "lmnn".
    pub learning: String,
    /// kNN accuracy of the test parts against the training parts, over the splits.
    pub accuracy: MeanStd,
    /// Retrieval metrics among the test shapes (in the learned space for "lmnn").
    pub nn: MeanStd,
    pub ft: MeanStd,
    pub st: MeanStd,
    pub em: MeanStd,
    pub dcg: MeanStd,
    pub map: MeanStd,
    /// NN among all shapes without learning (the paper's no-learning figure of Table 3).
    pub all_shapes_nn: f64,
    /// Search choices per split (when some parameter is "auto").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub search: Vec<SplitChoice>,
}

/// Results on the test parts of the splits, mean ± std.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learned {
    pub method: String,
    pub splits: usize,
    pub accuracy: MeanStd,
    pub nn: MeanStd,
    pub ft: MeanStd,
    pub st: MeanStd,
    pub em: MeanStd,
    pub dcg: MeanStd,
    pub map: MeanStd,
    /// kNN accuracy of the same splits in the input space (no learning).
    pub euclidean_accuracy: MeanStd,
    /// Per-split accuracies, in split order.
    pub per_split_accuracy: Vec<f64>,
    /// Hyperparameters chosen by the search per split (when some are "auto").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub search: Vec<SplitChoice>,
}

impl Learned {
    pub fn from_splits(method: &str, runs: &[(f64, f64, RetrievalMetrics)]) -> Learned {
        let col = |f: &dyn Fn(&(f64, f64, RetrievalMetrics)) -> f64| {
            MeanStd::of(&runs.iter().map(f).collect::<Vec<_>>())
        };
        Learned {
            method: method.to_string(),
            splits: runs.len(),
            accuracy: col(&|r| r.0),
            nn: col(&|r| r.2.nn),
            ft: col(&|r| r.2.ft),
            st: col(&|r| r.2.st),
            em: col(&|r| r.2.em),
            dcg: col(&|r| r.2.dcg),
            map: col(&|r| r.2.map),
            euclidean_accuracy: col(&|r| r.1),
            per_split_accuracy: runs.iter().map(|r| r.0).collect(),
            search: Vec::new(),
        }
    }
}

/// The most E-measure any ranking can reach on each evaluated set
/// ([`crate::eval::e_measure_ceiling`]): E (top 32) is bounded by the class sizes, so a test
/// part of small classes has a lower ceiling than all shapes. Read E against it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EmCeiling {
    /// All shapes (the baseline's set).
    pub baseline: f64,
    /// The splits' test parts, mean ± std over the splits (the learned E's sets).
    pub learned: MeanStd,
}

/// How every split divides one class (the counts do not depend on the seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassSplit {
    pub class: String,
    pub shapes: usize,
    pub train: usize,
    /// 0 when the class is too small to keep a test shape (it is then training only).
    pub test: usize,
}

/// A shape left out by `--keep-going`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub shape: String,
    pub stage: String,
    pub error: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub pipeline: String,
    pub shapes: usize,
    /// How many of the shapes are point clouds (files without faces); the rest are meshes.
    #[serde(default)]
    pub clouds: usize,
    pub classes: usize,
    pub dataset: DatasetPaths,
    pub stages: Stages,
    pub baseline: RetrievalMetrics,
    pub learned: Learned,
    /// Wall-clock seconds of the whole build.
    pub seconds: f64,
    /// Per-shape throughput of the per-shape chain, shapes per wall second.
    pub shapes_per_second: f64,
    /// `--set` overrides applied, as given.
    pub overrides: Vec<String>,
    pub skipped: Vec<Skipped>,
    /// Build-log lines: repairs, recomputed corrupt artifacts.
    pub notes: Vec<String>,
    /// The factor applied to every mesh (`dataset.scale`, resolved when "auto").
    #[serde(default)]
    pub scale: f64,
    /// Per class, in class order: shapes and the train/test counts of every split.
    #[serde(default)]
    pub class_split: Vec<ClassSplit>,
    /// The E-measure's ceiling on the baseline's and the splits' sets (`baseline.em`,
    /// `learned.em` and the ablation's `em` are read against it).
    #[serde(default)]
    pub em_ceiling: EmCeiling,
    /// `learn.ablation = true`: WKS, siHKS and CSD, each without and with LMNN (Table 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ablation: Option<Vec<AblationRow>>,
}

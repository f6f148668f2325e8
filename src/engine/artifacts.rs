//! Artifact types: what the store holds for each stage (bincode via serde).
use super::key::Key;
use crate::eval::tuning::TrialScore;
use crate::eval::{RetrievalMetrics, Split};
use crate::learn::LmnnModel;
use crate::linalg::Matrix;
use crate::mesh::Mesh;
use crate::spectral::{EigenStats, Eigenpairs};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The cleaned mesh (in file units) and what the repairs did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshArtifact {
    pub mesh: Mesh,
    pub notes: Vec<String>,
}

/// Eigenpairs as stored: values in f64, vectors in f32 (see ARCHITECTURE.md, "precision").
///
/// Scale-free: the pairs are those of the shape rescaled to unit total area (mass divided by
/// `area`, the total mass in file units). A mesh scaled by s has mass s²·area·B₁, so its pairs
/// are λ = λ₁/(s²·area) and mass-normalised φ = φ₁/(s·√area) ([`StoredEigen::at_scale`]):
/// changing `dataset.scale` recomputes no eigenpair.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StoredEigen {
    pub values: Vec<f64>,
    pub n: usize,
    pub vectors: Vec<f32>,
    /// Total mass (surface area) of the mesh in file units.
    pub area: f64,
    pub stats: EigenStats,
}

impl StoredEigen {
    pub(super) fn from_pairs(e: &Eigenpairs, area: f64) -> Self {
        StoredEigen {
            values: e.values.clone(),
            n: e.n,
            vectors: e.vectors.iter().map(|&v| v as f32).collect(),
            area,
            // The factorisation's wall time is not a function of the key: stored as 0 so
            // that every writer of a key writes the same bytes.
            stats: EigenStats {
                factor_seconds: 0.0,
                ..e.stats.clone()
            },
        }
    }
    /// The eigenpairs of the mesh scaled by `s` about the origin: values λ₁/(s²·area) and
    /// vectors (column-major n×k, widened to f64) φ₁/(s·√area), as descriptors use them.
    pub fn at_scale(&self, s: f64) -> (Vec<f64>, Vec<f64>) {
        let to_area = s * s * self.area;
        let values = self.values.iter().map(|&l| l / to_area).collect();
        let c = 1.0 / to_area.sqrt();
        let vectors = self.vectors.iter().map(|&v| v as f64 * c).collect();
        (values, vectors)
    }

    /// The first eigenvalue above the null space in file units (`None` if all are ≈ 0):
    /// the one figure [`auto_scale`] reads. "≈ 0" is below 1e-8 of the largest computed value.
    pub fn first_nonzero(&self) -> Option<f64> {
        let top = self.values.last().copied().unwrap_or(0.0);
        self.values
            .iter()
            .find(|&&l| l > 1e-8 * top)
            .map(|&l| l / self.area)
    }
}

/// A learned model together with the split it was trained on.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LmnnArtifact {
    pub split: Split,
    pub model: LmnnModel,
}

/// Results of one evaluation (the baseline on all shapes, or one split).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetricsArtifact {
    pub metrics: RetrievalMetrics,
    /// kNN accuracy of test shapes against training shapes (splits only).
    pub accuracy: Option<f64>,
    /// The same kNN without learning, in the input space (splits only).
    pub euclidean_accuracy: Option<f64>,
    /// Mean interpolated precision at 11 recall levels.
    pub pr_curve: Vec<(f64, f64)>,
    /// Predicted class per test shape (splits only), in test order.
    pub predictions: Vec<usize>,
    pub test: Vec<usize>,
}

/// A shape's picture ([`crate::render`]): PNG bytes of the cleaned mesh in its canonical view.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ThumbnailArtifact {
    pub png: Vec<u8>,
}

/// Point descriptors rounded to f32: what `cache.point_descriptors = "f32"` persists.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointDescriptorsF32 {
    pub n: usize,
    pub dim: usize,
    pub data: Vec<f32>,
}

/// The factor `dataset.scale = "auto"` derived, stored as a dataset-level artifact keyed by
/// every shape's eigen key and the siHKS window, so a warm build reads one small file instead
/// of every eigenbasis.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScaleArtifact {
    /// `None` when no shape has a non-zero eigenvalue.
    pub factor: Option<f64>,
    /// Shapes whose first non-zero eigenvalue entered the median.
    pub shapes: usize,
}

/// The descriptor matrix (rows = shapes in model-id order), with its content key.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorMatrix {
    pub key: Key,
    pub x: Arc<Matrix>,
}

/// One evaluated point of the search.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TrialRecord {
    pub k: usize,
    pub outdim: usize,
    pub max_iter: usize,
    pub knn: usize,
    pub score: TrialScore,
    pub key: Key,
}

/// The hyperparameter search of one split: its validation split, every trial in order, and
/// the chosen one (highest score, earliest on ties).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SearchArtifact {
    pub validation: Split,
    pub trials: Vec<TrialRecord>,
    pub chosen: usize,
}

impl SearchArtifact {
    pub fn best(&self) -> &TrialRecord {
        &self.trials[self.chosen]
    }
}

/// What `csd query` ranks against, as one artifact (one read, not n pooled loads): every
/// shape's descriptor in the query space (L applied once to all rows with learning, the
/// descriptor matrix without). Keyed by the matrix and the first split's model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DatabaseArtifact {
    pub z: Matrix,
}

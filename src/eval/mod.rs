//! Evaluation: seeded stratified train/test and validation splits (PAPER.md §5) and the
//! SHREC'14 retrieval metrics (PAPER.md §6). Pure numerics, no I/O; indices are 0-based.
use thiserror::Error;

pub mod metrics;
pub mod splits;
pub mod tuning;

pub use metrics::{
    e_measure_ceiling, f_measure, pairwise_distances, precision_recall_curve, retrieval_evaluation,
    retrieval_evaluation_rows, retrieval_metrics, retrieval_metrics_from_distances,
    RetrievalMetrics,
};
pub use splits::{stratified_split, validation_split, Split};

/// Errors of the evaluation layer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EvalError {
    /// A ratio outside the open interval (0, 1).
    #[error("{name} must be in (0, 1), got {value}")]
    InvalidRatio { name: &'static str, value: f64 },
    /// An integer argument outside its domain.
    #[error("{name} must be {requirement}, got {value}")]
    InvalidArgument {
        name: &'static str,
        requirement: &'static str,
        value: usize,
    },
    /// No shapes at all.
    #[error("no labels given: the evaluated set is empty")]
    NoLabels,
    /// Every class went wholly to training.
    #[error("no class is large enough to keep a test shape after {min_train} training shapes")]
    NoTestShapes { min_train: usize },
    /// Every class has a single training shape, so the validation part would be empty.
    #[error("validation part would be empty: every class has a single training shape")]
    EmptyValidation,
    /// A shape index not below the number of labels.
    #[error("index {index} is out of range for {len} labels")]
    IndexOutOfRange { index: usize, len: usize },
    /// The same shape index twice in an index list.
    #[error("index {index} appears more than once")]
    DuplicateIndex { index: usize },
    /// A matrix whose `data` does not hold rows × cols values.
    #[error("matrix data holds {got} values, expected {rows} × {cols}")]
    MatrixData {
        rows: usize,
        cols: usize,
        got: usize,
    },
    /// Distance matrix or point set that does not match the labels.
    #[error("{what} is {rows}×{cols}, expected {expected} (one per label, {labels} labels)")]
    ShapeMismatch {
        what: &'static str,
        rows: usize,
        cols: usize,
        expected: &'static str,
        labels: usize,
    },
    /// A NaN or infinite distance or coordinate.
    #[error("{what} at ({row}, {col}) is not finite ({value})")]
    NonFinite {
        what: &'static str,
        row: usize,
        col: usize,
        value: f64,
    },
    /// Retrieval needs a query and at least one other shape.
    #[error("retrieval needs at least 2 shapes, got {got}")]
    TooFewShapes { got: usize },
    /// Every query's class has a single member, so no metric but NN is defined.
    #[error("no query has another shape of its class in the evaluated set")]
    NoRelevantQueries,
}

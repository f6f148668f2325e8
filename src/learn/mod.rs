//! Metric learning and classification (PAPER.md §4, §5): LMNN (Weinberger & Saul) with PCA
//! initialisation and an L-BFGS optimiser, and k-nearest-neighbour classification.
//!
//! Inputs are descriptor matrices ([`Matrix`], one row per shape, 0-based row indices) and
//! class labels as `usize` (any values; a class is a distinct label value). Style: a validated
//! parameter set ([`LmnnParams`]) whose `fit` returns a model ([`LmnnModel`]); invalid
//! parameters are rejected once, before any work, with a typed [`LearnError`]. Everything is
//! deterministic and single-threaded (faer with `Par::Seq`); the engine parallelises across
//! fits. This layer does no I/O.
use thiserror::Error;

use crate::linalg::Matrix;

pub mod knn;
mod lbfgs;
pub mod lmnn;
mod objective;
pub mod pca;
pub mod search;

pub use knn::{accuracy, knn_classify, knn_classify_rows};
pub use lmnn::{LmnnModel, LmnnParams};
pub use pca::pca_init;

/// Why a learning or classification call was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LearnError {
    #[error("{what} claims {rows}×{cols} but holds {len} values")]
    MalformedMatrix {
        what: &'static str,
        rows: usize,
        cols: usize,
        len: usize,
    },
    #[error("{what} has {rows} rows but {labels} labels are given")]
    LabelCount {
        what: &'static str,
        rows: usize,
        labels: usize,
    },
    #[error("{what} has no rows")]
    Empty { what: &'static str },
    #[error("{what} has no columns")]
    NoColumns { what: &'static str },
    #[error("{what} row {row}, column {col} is not finite")]
    NonFinite {
        what: &'static str,
        row: usize,
        col: usize,
    },
    #[error("{what} has {got} columns, expected {expected}")]
    ColumnMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("k must be at least 1")]
    ZeroK,
    #[error("knn k = {k} exceeds the {n} training rows")]
    KnnKTooLarge { k: usize, n: usize },
    #[error("outdim = {outdim} must be between 1 and the input dimension {d}")]
    BadOutdim { outdim: usize, d: usize },
    #[error("mu = {mu} must lie in [0, 1]")]
    BadMu { mu: f64 },
    #[error("grad_tol = {grad_tol} must be finite and non-negative")]
    BadGradTol { grad_tol: f64 },
    #[error("lmnn needs at least 2 classes, found {found}")]
    TooFewClasses { found: usize },
    #[error(
        "class {class} has {count} training samples, lmnn with k = {k} needs at least {needed}"
    )]
    ClassTooSmall {
        class: usize,
        count: usize,
        k: usize,
        needed: usize,
    },
    #[error("eigendecomposition of the covariance did not converge")]
    EigenFailed,
    #[error("l-bfgs failed: {0}")]
    Optimizer(String),
}

/// Checks that `m` is a well-formed matrix (data length = rows·cols, at least one row and one
/// column, all values finite); `what` names it in the error.
pub(crate) fn check_matrix(m: &Matrix, what: &'static str) -> Result<(), LearnError> {
    if m.rows == 0 && m.data.is_empty() {
        return Err(LearnError::Empty { what });
    }
    check_matrix_rows(m, what)
}

/// [`check_matrix`] that also accepts a matrix with no rows (and no data).
pub(crate) fn check_matrix_rows(m: &Matrix, what: &'static str) -> Result<(), LearnError> {
    if m.rows.checked_mul(m.cols) != Some(m.data.len()) {
        return Err(LearnError::MalformedMatrix {
            what,
            rows: m.rows,
            cols: m.cols,
            len: m.data.len(),
        });
    }
    if m.cols == 0 && m.rows > 0 {
        return Err(LearnError::NoColumns { what });
    }
    if let Some(pos) = m.data.iter().position(|v| !v.is_finite()) {
        return Err(LearnError::NonFinite {
            what,
            row: pos / m.cols,
            col: pos % m.cols,
        });
    }
    Ok(())
}

/// Squared Euclidean distance ‖a − b‖², summed in a fixed order (four interleaved partial sums)
/// so that it is exactly symmetric in its arguments and reproducible. Slices of equal length.
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for t in 0..4 {
            let d = x[t] - y[t];
            acc[t] += d * d;
        }
    }
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        let d = x - y;
        tail += d * d;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

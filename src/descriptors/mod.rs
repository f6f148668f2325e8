//! Spectral point descriptors (HKS, WKS, siHKS; PAPER.md §2) and area-weighted pooling into
//! one vector per shape (PAPER.md §3).
//!
//! Inputs are the K smallest eigenpairs of A φ = λ B φ as plain slices: `values` (ascending,
//! length K) and `vectors`, column-major n×K, so φ_k = `vectors[k*n..(k+1)*n]`. All indices in
//! code are 0-based; where PAPER.md (following the MATLAB reference) is 1-based, the item doc
//! says so. This layer does no I/O and depends on no other numeric layer.
use crate::linalg::matmul_row_halves;
use faer::{Accum, MatMut, MatRef};
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub mod grid;
pub mod hks;
pub mod pooling;
pub mod sihks;
pub mod wks;

pub use grid::{grid_len, log_grid};
pub use hks::{hks, HksParams};
pub use pooling::{combine, pool};
pub use sihks::{sihks, SihksParams};
pub use wks::{wks, WksParams};

/// One descriptor vector per vertex: row-major n×dim (row x = descriptor of vertex x).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointDescriptors {
    pub n: usize,
    pub dim: usize,
    pub data: Vec<f64>,
}

impl PointDescriptors {
    /// Descriptor of vertex `x` (0-based), or `None` when `x` is out of range.
    pub fn row(&self, x: usize) -> Option<&[f64]> {
        let start = x.checked_mul(self.dim)?;
        self.data.get(start..start.checked_add(self.dim)?)
    }
}

/// Errors of the descriptor layer: bad parameters or inconsistent inputs.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DescriptorError {
    /// A parameter outside its domain; `name` is the pipeline key's last part, e.g. `wks.variance`.
    #[error("{name} must be {requirement}, got {value}")]
    InvalidParameter {
        name: &'static str,
        requirement: &'static str,
        value: String,
    },
    /// `vectors` does not hold n×K entries for K = `values.len()`.
    #[error("eigenvectors have {got} entries, expected n × k = {n} × {k} = {expected}")]
    EigenShape {
        n: usize,
        k: usize,
        got: usize,
        expected: usize,
    },
    /// Fewer eigenpairs (or vertices) than the descriptor needs.
    #[error("{what} needs at least {needed} {unit}, got {got}")]
    TooFew {
        what: &'static str,
        needed: usize,
        unit: &'static str,
        got: usize,
    },
    /// A NaN or infinite input entry.
    #[error("{what} entry {index} is not finite ({value})")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// WKS energies collapse to one point (ℓ_2 = max ℓ / 1.02), so σ = 0.
    #[error(
        "wks energy range is empty: log-eigenvalue start {start} equals end {end}, so sigma is 0"
    )]
    EmptyEnergyRange { start: f64, end: f64 },
    /// A computed descriptor entry overflowed (e.g. HKS with a strongly negative eigenvalue).
    #[error("{what} overflowed at vertex {vertex} (eigenvalues too negative for the time grid?)")]
    Overflow { what: &'static str, vertex: usize },
    /// Point descriptors whose `data` length is not n×dim.
    #[error("point descriptors hold {got} values, expected n × dim = {n} × {dim}")]
    DescriptorShape { n: usize, dim: usize, got: usize },
    /// Mass vector of the wrong length.
    #[error("mass has {got} entries, expected one per vertex ({n})")]
    MassLength { n: usize, got: usize },
    /// A negative or non-finite mass entry.
    #[error("mass entry {index} must be finite and >= 0, got {value}")]
    InvalidMass { index: usize, value: f64 },
    /// All masses are zero.
    #[error("total mass must be > 0, got {total}")]
    ZeroTotalMass { total: f64 },
    /// The pooled vector is zero (or not finite), so it cannot be L2-normalised.
    #[error("pooled descriptor has norm {norm}, cannot L2-normalise it")]
    ZeroPooled { norm: f64 },
}

/// Checks the eigenpair layout and finiteness and returns K.
fn check_eigen(
    values: &[f64],
    vectors: &[f64],
    n: usize,
    what: &'static str,
    min_k: usize,
) -> Result<usize, DescriptorError> {
    let k = values.len();
    if k < min_k {
        return Err(DescriptorError::TooFew {
            what,
            needed: min_k,
            unit: "eigenpairs",
            got: k,
        });
    }
    if n == 0 {
        return Err(DescriptorError::TooFew {
            what,
            needed: 1,
            unit: "vertices",
            got: 0,
        });
    }
    let expected = n.saturating_mul(k);
    if vectors.len() != expected {
        return Err(DescriptorError::EigenShape {
            n,
            k,
            got: vectors.len(),
            expected,
        });
    }
    check_finite(values, "eigenvalue")?;
    check_finite(vectors, "eigenvector")?;
    Ok(k)
}

fn check_finite(xs: &[f64], what: &'static str) -> Result<(), DescriptorError> {
    match xs.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(DescriptorError::NonFinite {
            what,
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

/// φ_k(x)² transposed to row-major n×K, so the per-vertex loops read one contiguous row.
/// `vectors` must be column-major n×K (checked by `check_eigen`).
fn squared_rows(vectors: &[f64], n: usize, k: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * k];
    for (j, col) in vectors.chunks_exact(n).enumerate().take(k) {
        for (x, &v) in col.iter().enumerate() {
            out[x * k + j] = v * v;
        }
    }
    out
}

/// out = P · T (n×S, row-major) for P = `phi2` (n×K row-major, the squared eigenvector rows)
/// and T = `table` (K×S row-major): every vertex's descriptor as one matrix product, in two
/// row halves ([`matmul_row_halves`]).
fn weighted_rows(phi2: &[f64], n: usize, k: usize, table: &[f64], s: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * s];
    matmul_row_halves(
        MatMut::from_row_major_slice_mut(&mut out, n, s),
        Accum::Replace,
        MatRef::from_row_major_slice(&phi2[..n * k], n, k),
        MatRef::from_row_major_slice(&table[..k * s], k, s),
        1.0,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squared_rows_transposes_and_squares() {
        // n = 2, K = 3, column-major: φ_0 = (1, 2), φ_1 = (-3, 4), φ_2 = (5, -6).
        let v = [1.0, 2.0, -3.0, 4.0, 5.0, -6.0];
        assert_eq!(
            squared_rows(&v, 2, 3),
            vec![1.0, 9.0, 25.0, 4.0, 16.0, 36.0]
        );
    }

    #[test]
    fn check_eigen_rejects_bad_layout_and_values() {
        assert!(matches!(
            check_eigen(&[0.0, 1.0], &[1.0; 5], 3, "hks", 1),
            Err(DescriptorError::EigenShape {
                expected: 6,
                got: 5,
                ..
            })
        ));
        assert!(matches!(
            check_eigen(&[0.0, f64::NAN], &[1.0; 6], 3, "hks", 1),
            Err(DescriptorError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            check_eigen(&[0.0], &[1.0; 3], 3, "wks", 2),
            Err(DescriptorError::TooFew {
                needed: 2,
                got: 1,
                ..
            })
        ));
        assert_eq!(check_eigen(&[0.0, 1.0], &[1.0; 6], 3, "hks", 1), Ok(2));
        let e = check_eigen(&[0.0, 1.0], &[1.0; 5], 3, "hks", 1).unwrap_err();
        assert_eq!(
            e.to_string(),
            "eigenvectors have 5 entries, expected n × k = 3 × 2 = 6"
        );
    }

    #[test]
    fn weighted_rows_is_a_matrix_product() {
        // P = [[2, 0, 3], [1, 1, 1], [0, 0, 0]] (3 vertices × K = 3), T 3×2.
        let p = [2.0, 0.0, 3.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let table = [1.0, 2.0, 10.0, 20.0, 100.0, 200.0];
        assert_eq!(
            weighted_rows(&p, 3, 3, &table, 2),
            vec![302.0, 604.0, 111.0, 222.0, 0.0, 0.0]
        );
    }

    #[test]
    fn row_access_is_checked() {
        let d = PointDescriptors {
            n: 2,
            dim: 2,
            data: vec![1.0, 2.0, 3.0, 4.0],
        };
        assert_eq!(d.row(1), Some(&[3.0, 4.0][..]));
        assert_eq!(d.row(2), None);
    }
}

//! Dense path for small problems (n < 200 or k close to n): the generalised symmetric
//! problem A φ = λ B φ with B diagonal positive becomes the standard symmetric problem
//! M u = λ u, M = B^{-1/2} A B^{-1/2}, φ = B^{-1/2} u (PAPER.md §1). faer's dense
//! self-adjoint EVD with `Par::Seq`.
use super::problem::{check_laplacian, scaled_residual, EigenStats, Eigenpairs, SymCsc};
use super::{Laplacian, SpectralError};
use faer::diag::DiagMut;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::{MatMut, MatRef, Par};

/// Eigen-decomposition of the symmetric dim×dim column-major matrix `a` (only its lower
/// triangle is read): (eigenvalues ascending, column-major orthonormal eigenvectors).
pub(crate) fn symmetric_evd(a: &[f64], dim: usize) -> Result<(Vec<f64>, Vec<f64>), SpectralError> {
    let mut s = vec![0.0f64; dim];
    let mut u = vec![0.0f64; dim * dim];
    if dim == 0 {
        return Ok((s, u));
    }
    let par = Par::Seq;
    let mut mem = MemBuffer::try_new(self_adjoint_evd_scratch::<f64>(
        dim,
        ComputeEigenvectors::Yes,
        par,
        Default::default(),
    ))
    .map_err(|_| SpectralError::Factorization("out of memory for the dense eigensolver".into()))?;
    self_adjoint_evd(
        MatRef::from_column_major_slice(a, dim, dim),
        DiagMut::from_slice_mut(&mut s),
        Some(MatMut::from_column_major_slice_mut(&mut u, dim, dim)),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|_| SpectralError::DenseNoConvergence)?;
    // Sort ascending explicitly (stable, ties by index) rather than rely on the solver.
    let mut idx: Vec<usize> = (0..dim).collect();
    idx.sort_by(|&i, &j| s[i].total_cmp(&s[j]).then(i.cmp(&j)));
    let values = idx.iter().map(|&i| s[i]).collect();
    let mut vectors = Vec::with_capacity(dim * dim);
    for &i in &idx {
        vectors.extend_from_slice(&u[i * dim..(i + 1) * dim]);
    }
    Ok((values, vectors))
}

/// The `k` smallest eigenpairs of A φ = λ B φ by a dense EVD of M = B^{-1/2} A B^{-1/2}
/// (O(n³) time, n² memory: meant for n up to a few thousand). Eigenvalues ascending (0-based:
/// values[0] = λ₀ ≈ 0), φ_j = B^{-1/2} u_j B-orthonormal, stats with zero iterations and the
/// scaled residuals of [`super::problem::EigenStats::max_residual`]. Requires 1 ≤ k < n.
pub fn dense_eigenpairs(lap: &Laplacian, k: usize) -> Result<Eigenpairs, SpectralError> {
    let n = check_laplacian(lap)?;
    if k == 0 {
        return Err(SpectralError::InvalidParams(
            "k must be at least 1".to_string(),
        ));
    }
    if k >= n {
        return Err(SpectralError::TooManyEigenpairs { k, n });
    }
    let a = SymCsc::new(lap);
    let inv_sqrt: Vec<f64> = lap.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let mut m = vec![0.0f64; n * n];
    for j in 0..n {
        for p in a.colptr[j]..a.colptr[j + 1] {
            let i = a.rowidx[p];
            m[i + j * n] = a.vals[p] * inv_sqrt[i] * inv_sqrt[j];
        }
    }
    let (values, u) = symmetric_evd(&m, n)?;
    let norm_a = a.norm1();
    let mut vectors = Vec::with_capacity(n * k);
    let mut aphi = vec![0.0f64; n];
    let mut max_residual = 0.0f64;
    for j in 0..k {
        let start = vectors.len();
        vectors.extend(
            u[j * n..(j + 1) * n]
                .iter()
                .zip(&inv_sqrt)
                .map(|(x, w)| x * w),
        );
        let phi = &vectors[start..];
        a.mul(phi, &mut aphi);
        max_residual = max_residual.max(scaled_residual(&aphi, &lap.mass, phi, values[j], norm_a));
    }
    Ok(Eigenpairs {
        values: values[..k].to_vec(),
        n,
        vectors,
        stats: EigenStats {
            iterations: 0,
            operator_applications: 0,
            max_residual,
            factor_seconds: 0.0,
            slices: 0,
            phases: Default::default(),
        },
    })
}

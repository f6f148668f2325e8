//! PCA initialisation of the LMNN transformation (PAPER.md §4, implementation notes).
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

use super::{check_matrix, LearnError};
use crate::linalg::Matrix;

/// The top `outdim` principal directions of the rows of `x` (n × d), as the rows of an
/// `outdim × d` matrix with orthonormal rows.
///
/// Computed from the eigendecomposition of the FULL d×d covariance
/// Σ = X̄ᵀX̄ / max(n−1, 1) (X̄ = `x` with its column means removed), eigenvalues in decreasing
/// order (exact ties by eigenvector index), so that when `outdim` exceeds the rank of the data
/// the zero-variance directions are still included and the result is always full rank (PAPER.md
/// §4: "initialise from the PCA of the full covariance keeping zero-variance directions").
/// Sign convention: each row's largest-magnitude component (the first one on exact ties) is
/// positive. Deterministic (faer, `Par::Seq`).
///
/// Errors: a malformed or non-finite `x`, `outdim` outside `1..=d`, or a failed EVD.
pub fn pca_init(x: &Matrix, outdim: usize) -> Result<Matrix, LearnError> {
    check_matrix(x, "training matrix")?;
    let (n, d) = (x.rows, x.cols);
    if outdim == 0 || outdim > d {
        return Err(LearnError::BadOutdim { outdim, d });
    }
    let centred = centre_rows(x);
    let xc = MatRef::from_row_major_slice(&centred, n, d);
    let mut cov = Mat::<f64>::zeros(d, d);
    let denom = (n.max(2) - 1) as f64;
    matmul(
        cov.as_mut(),
        Accum::Replace,
        xc.transpose(),
        xc,
        1.0 / denom,
        Par::Seq,
    );

    let mut s = Mat::<f64>::zeros(d, 1);
    let mut u = Mat::<f64>::zeros(d, d);
    let params = Default::default();
    let mut buf = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
        d,
        ComputeEigenvectors::Yes,
        Par::Seq,
        params,
    ));
    evd::self_adjoint_evd(
        cov.as_ref(),
        s.as_mut().col_mut(0).as_diagonal_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    )
    .map_err(|_| LearnError::EigenFailed)?;

    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| s[(b, 0)].total_cmp(&s[(a, 0)]).then(a.cmp(&b)));

    let mut l = Matrix::zeros(outdim, d);
    for (r, &c) in order.iter().take(outdim).enumerate() {
        let row = l.row_mut(r);
        for (j, v) in row.iter_mut().enumerate() {
            *v = u[(j, c)];
        }
        fix_sign(row);
    }
    Ok(l)
}

/// `x` (row-major) with each column's mean subtracted, as a flat row-major buffer.
pub(crate) fn centre_rows(x: &Matrix) -> Vec<f64> {
    let (n, d) = (x.rows, x.cols);
    let mut mean = vec![0.0; d];
    for i in 0..n {
        for (m, v) in mean.iter_mut().zip(x.row(i)) {
            *m += v;
        }
    }
    for m in &mut mean {
        *m /= n as f64;
    }
    let mut out = x.data.clone();
    for row in out.chunks_exact_mut(d) {
        for (v, m) in row.iter_mut().zip(&mean) {
            *v -= m;
        }
    }
    out
}

/// Flips `v` so that its largest-magnitude component (the first on exact ties) is positive.
fn fix_sign(v: &mut [f64]) {
    let mut best = 0usize;
    for (j, x) in v.iter().enumerate() {
        if x.abs() > v[best].abs() {
            best = j;
        }
    }
    if v.get(best).is_some_and(|&x| x < 0.0) {
        for x in v.iter_mut() {
            *x = -*x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gram_rows(l: &Matrix) -> Vec<f64> {
        let mut g = vec![0.0; l.rows * l.rows];
        for a in 0..l.rows {
            for b in 0..l.rows {
                g[a * l.rows + b] = l.row(a).iter().zip(l.row(b)).map(|(p, q)| p * q).sum();
            }
        }
        g
    }

    fn assert_orthonormal(l: &Matrix) {
        let g = gram_rows(l);
        for a in 0..l.rows {
            for b in 0..l.rows {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!(
                    (g[a * l.rows + b] - want).abs() < 1e-10,
                    "gram[{a}][{b}] = {}",
                    g[a * l.rows + b]
                );
            }
        }
    }

    #[test]
    fn axis_aligned_variances_give_sorted_axes() {
        // Column variances 9 > 4 > 1 (columns 1, 2, 0): directions are ±e1, ±e2, ±e0, signs
        // fixed positive by the convention.
        let rows: Vec<Vec<f64>> = (0..8)
            .map(|i| {
                let s = if i % 2 == 0 { 1.0 } else { -1.0 };
                let t = if (i / 2) % 2 == 0 { 1.0 } else { -1.0 };
                let u = if (i / 4) % 2 == 0 { 1.0 } else { -1.0 };
                vec![1.0 * u + 5.0, 3.0 * s - 2.0, 2.0 * t]
            })
            .collect();
        let x = Matrix::from_rows(&rows).expect("rectangular");
        let l = pca_init(&x, 3).expect("valid");
        let want = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
        for (r, w) in want.iter().enumerate() {
            for (j, &wj) in w.iter().enumerate() {
                assert!(
                    (l.get(r, j) - wj).abs() < 1e-12,
                    "L[{r}][{j}] = {}",
                    l.get(r, j)
                );
            }
        }
    }

    #[test]
    fn outdim_above_rank_keeps_zero_variance_directions() {
        // 3 points in R^5 span a 2-d affine subspace: rank of the centred data is 2, yet
        // outdim = 5 must give a full-rank orthonormal 5×5 L.
        let x = Matrix::from_rows(&[
            vec![1.0, 0.0, 0.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0, 0.0, 0.0],
            vec![0.0, 0.0, 1.0, 0.0, 0.0],
        ])
        .expect("rectangular");
        let l = pca_init(&x, 5).expect("valid");
        assert_eq!((l.rows, l.cols), (5, 5));
        assert_orthonormal(&l);
        // The first two rows span the data plane: orthogonal to the plane's normal (1,1,1,0,0)
        // and to e3, e4.
        for r in 0..2 {
            let row = l.row(r);
            assert!((row[0] + row[1] + row[2]).abs() < 1e-10);
            assert!(row[3].abs() < 1e-10 && row[4].abs() < 1e-10);
        }
        // Sign convention holds for every row.
        for r in 0..5 {
            let row = l.row(r);
            let big = row
                .iter()
                .fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m });
            assert!(big > 0.0);
        }
    }

    #[test]
    fn rejects_bad_outdim() {
        let x = Matrix::from_rows(&[vec![1.0, 2.0], vec![3.0, 5.0]]).expect("rectangular");
        assert_eq!(
            pca_init(&x, 3),
            Err(LearnError::BadOutdim { outdim: 3, d: 2 })
        );
        assert_eq!(
            pca_init(&x, 0),
            Err(LearnError::BadOutdim { outdim: 0, d: 2 })
        );
    }
}

//! PCA projection of a shape space to the plane, for the shape-space figures (the paper's Fig. 5).
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::svd::{self, ComputeSvdVectors};
use faer::{Mat, Par};

use crate::linalg::Matrix;

/// Projects the rows of `x` (n × d, one shape per row) onto their top two principal directions.
///
/// Let X̄ be `x` with the column means removed (means over the finite rows). With the thin SVD
/// X̄ = U Σ Vᵀ (faer, `Par::Seq`, singular values in decreasing order), row i maps to
/// `[x̄ᵢ · v₁, x̄ᵢ · v₂]`, v₁ and v₂ the first two columns of V (0-based in code: columns 0 and
/// 1). This is PCA without scaling, so when the centred rows span at most a plane, pairwise
/// distances are preserved exactly. Sign convention (deterministic output): each direction's
/// largest-magnitude component (the first one on exact ties) is positive.
///
/// Degenerate input: with fewer than two directions available (d < 2, or one finite row) the
/// missing coordinates are 0. A row with a non-finite entry takes no part in the fit
/// and maps to `[NaN, NaN]`; so does every row of a matrix whose `data` length is not
/// `rows × cols`, or if the SVD fails to converge. Callers skip non-finite points.
pub fn project_2d(x: &Matrix) -> Vec<[f64; 2]> {
    let (n, d) = (x.rows, x.cols);
    let nan = [f64::NAN, f64::NAN];
    if n.checked_mul(d) != Some(x.data.len()) {
        return vec![nan; n];
    }
    let finite: Vec<usize> = (0..n)
        .filter(|&i| x.row(i).iter().all(|v| v.is_finite()))
        .collect();
    let mut out = vec![nan; n];
    if finite.is_empty() {
        return out;
    }
    let m = finite.len();
    let mut mean = vec![0.0; d];
    for &i in &finite {
        for (acc, v) in mean.iter_mut().zip(x.row(i)) {
            *acc += v;
        }
    }
    for v in &mut mean {
        *v /= m as f64;
    }
    let centred = Mat::<f64>::from_fn(m, d, |r, c| x.get(finite[r], c) - mean[c]);
    let dirs = match principal_directions(&centred) {
        Some(dirs) => dirs,
        None => return out,
    };
    for (r, &i) in finite.iter().enumerate() {
        let mut p = [0.0; 2];
        for (k, dir) in dirs.iter().enumerate() {
            p[k] = (0..d).map(|c| centred[(r, c)] * dir[c]).sum();
        }
        out[i] = p;
    }
    out
}

/// Up to two leading right singular vectors of the centred `a` (m × d), sign-fixed; `None`
/// if the SVD does not converge.
fn principal_directions(a: &Mat<f64>) -> Option<Vec<Vec<f64>>> {
    let (m, d) = (a.nrows(), a.ncols());
    let size = m.min(d);
    if size == 0 {
        return Some(Vec::new());
    }
    let mut s = Mat::<f64>::zeros(size, 1);
    let mut v = Mat::<f64>::zeros(d, size);
    let params = Default::default();
    let mut buf = MemBuffer::new(svd::svd_scratch::<f64>(
        m,
        d,
        ComputeSvdVectors::No,
        ComputeSvdVectors::Thin,
        Par::Seq,
        params,
    ));
    svd::svd(
        a.as_ref(),
        s.as_mut().col_mut(0).as_diagonal_mut(),
        None,
        Some(v.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    )
    .ok()?;
    let dirs = (0..size.min(2))
        .map(|k| {
            let mut dir: Vec<f64> = (0..d).map(|c| v[(c, k)]).collect();
            fix_sign(&mut dir);
            dir
        })
        .collect();
    Some(dirs)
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

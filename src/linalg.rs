//! A plain row-major dense matrix: the interchange type between the numeric layers
//! (descriptor matrices, LMNN's L, embeddings). Numeric code converts to faer internally.
//! Also the one parallel matrix product the numeric layers share ([`matmul_row_halves`]).
use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

/// out ← (or += with `Accum::Add`) alpha·a·b with the rows of `out` and `a` cut at
/// rows/2 into two sequential faer products that rayon may run on two threads. Each row's
/// arithmetic is the same either way, so the result does not depend on the thread count.
pub fn matmul_row_halves(
    out: MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    let half = out.nrows() / 2;
    let (o_top, o_bot) = out.split_at_row_mut(half);
    let (a_top, a_bot) = a.split_at_row(half);
    rayon::join(
        move || faer::linalg::matmul::matmul(o_top, accum, a_top, b, alpha, Par::Seq),
        move || faer::linalg::matmul::matmul(o_bot, accum, a_bot, b, alpha, Par::Seq),
    );
}

/// Row-major `rows × cols` matrix of f64.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl Matrix {
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Matrix {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Builds from rows; all rows must have the same length (checked).
    pub fn from_rows(rows: &[Vec<f64>]) -> Option<Self> {
        let cols = rows.first().map_or(0, |r| r.len());
        if rows.iter().any(|r| r.len() != cols) {
            return None;
        }
        let data = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Some(Matrix {
            rows: rows.len(),
            cols,
            data,
        })
    }

    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    /// The sub-matrix made of the given rows, in that order.
    pub fn select_rows(&self, idx: &[usize]) -> Matrix {
        let mut data = Vec::with_capacity(idx.len() * self.cols);
        for &i in idx {
            data.extend_from_slice(self.row(i));
        }
        Matrix {
            rows: idx.len(),
            cols: self.cols,
            data,
        }
    }
}

/// Rows of a matrix, all of them or a selection in a given order, read in place: what
/// [`Matrix::select_rows`] would copy (kNN and retrieval on a split's parts, no copies).
#[derive(Clone, Copy, Debug)]
pub struct Rows<'a> {
    matrix: &'a Matrix,
    select: Option<&'a [usize]>,
}

impl<'a> Rows<'a> {
    pub fn all(matrix: &'a Matrix) -> Self {
        Rows {
            matrix,
            select: None,
        }
    }

    /// Rows `idx` of `matrix`, in that order; `None` if an index is out of range.
    pub fn select(matrix: &'a Matrix, idx: &'a [usize]) -> Option<Self> {
        idx.iter().all(|&i| i < matrix.rows).then_some(Rows {
            matrix,
            select: Some(idx),
        })
    }

    /// The matrix the rows are read from.
    pub fn matrix(&self) -> &'a Matrix {
        self.matrix
    }

    pub fn len(&self) -> usize {
        self.select.map_or(self.matrix.rows, |s| s.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn cols(&self) -> usize {
        self.matrix.cols
    }

    /// The i-th row of the selection.
    pub fn row(&self, i: usize) -> &'a [f64] {
        let m: &'a Matrix = self.matrix;
        m.row(self.select.map_or(i, |s| s[i]))
    }
}

/// The direct Euclidean distance sqrt(Σ_c (a_c − b_c)²), summed in column order: the
/// definition every ranking of the numeric layers uses (identical rows are exactly 0 apart
/// and d(a, b) = d(b, a) bit for bit). [`Gram`] only filters with a proven error bound; what
/// decides an order is always this value.
#[inline]
pub fn direct_distance(a: &[f64], b: &[f64]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    s.sqrt()
}

/// Rows prepared for squared distances as matrix products, ‖x‖² + ‖y‖² − 2·x·y, computed in
/// tiles with faer's blocked product. The rows are translated by one centre (the mean of
/// the rows the caller passes to [`Gram::centre_of`]), which leaves distances unchanged in
/// exact arithmetic and makes the norms, hence the rounding, small.
///
/// **Error bound.** For centred rows x, y with norms nx, ny the tile value g and the direct
/// squared distance s of the original rows (`direct_distance`²) satisfy
/// |g − s| ≤ (4d + 26)·u·(nx + ny) (u = 2⁻⁵³; dot products in any summation order, the norms,
/// the centring and the direct sum each contribute a γ_d-sized term). [`Gram::slack`] returns
/// twice that and more, (8d + 128)·u·(nx + ny), so callers decide an order from g only when it
/// is certain, and use the direct distance otherwise. Rows whose norms could overflow the
/// formula (> 1e300) make [`Gram::usable`] false: callers then use direct distances only.
pub struct Gram {
    cols: usize,
    /// Centred rows, row-major.
    data: Vec<f64>,
    /// Squared norms of the centred rows.
    norms: Vec<f64>,
    /// (8d + 128)·u.
    slack_factor: f64,
}

/// Query rows of one tile product.
pub const GRAM_BLOCK: usize = 128;
/// Columns (database rows) of one tile product.
pub const GRAM_TILE: usize = 512;

impl Gram {
    /// The mean of `rows` (summed in row order), the centre to pass to [`Gram::new`].
    pub fn centre_of(rows: Rows<'_>) -> Vec<f64> {
        let mut c = vec![0.0; rows.cols()];
        for i in 0..rows.len() {
            for (s, v) in c.iter_mut().zip(rows.row(i)) {
                *s += v;
            }
        }
        let n = rows.len().max(1) as f64;
        c.iter_mut().for_each(|s| *s /= n);
        c
    }

    /// The rows translated by `centre` (its length must be the column count).
    pub fn new(rows: Rows<'_>, centre: &[f64]) -> Gram {
        let cols = rows.cols();
        let mut data = Vec::with_capacity(rows.len() * cols);
        let mut norms = Vec::with_capacity(rows.len());
        for i in 0..rows.len() {
            let start = data.len();
            data.extend(rows.row(i).iter().zip(centre).map(|(x, c)| x - c));
            norms.push(data[start..].iter().map(|v| v * v).sum());
        }
        Gram {
            cols,
            data,
            norms,
            slack_factor: (8.0 * cols as f64 + 128.0) * (f64::EPSILON / 2.0),
        }
    }

    pub fn len(&self) -> usize {
        self.norms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.norms.is_empty()
    }

    /// Whether the formula is safe from overflow for these rows (see the type's doc).
    pub fn usable(&self) -> bool {
        self.norms.iter().all(|&v| v < 1e300)
    }

    /// Squared norm of centred row i.
    #[inline]
    pub fn norm(&self, i: usize) -> f64 {
        self.norms[i]
    }

    /// A bound, with a factor of two to spare, on |g − s| for rows with squared norms `na`,
    /// `nb` (see the type's doc).
    #[inline]
    pub fn slack(&self, na: f64, nb: f64) -> f64 {
        self.slack_factor * (na + nb)
    }

    /// out[r·cols.len() + t] ← g(rows[r], other[cols.start + t]): the squared distances of a
    /// block of this matrix's rows against a tile of `other`'s rows by the Gram formula, one
    /// sequential faer product (`out` must hold rows.len() × cols.len() values). `other` must
    /// be centred on the same centre.
    pub fn tile(
        &self,
        rows: std::ops::Range<usize>,
        other: &Gram,
        cols: std::ops::Range<usize>,
        out: &mut [f64],
    ) {
        let (m, t, d) = (rows.len(), cols.len(), self.cols);
        let out = &mut out[..m * t];
        let a = MatRef::from_row_major_slice(&self.data[rows.start * d..rows.end * d], m, d);
        let b = MatRef::from_row_major_slice(&other.data[cols.start * d..cols.end * d], t, d);
        let o = MatMut::from_row_major_slice_mut(out, m, t);
        faer::linalg::matmul::matmul(o, Accum::Replace, a, b.transpose(), -2.0, Par::Seq);
        for (r, row) in out.chunks_exact_mut(t).enumerate() {
            let na = self.norms[rows.start + r];
            for (g, &nb) in row.iter_mut().zip(&other.norms[cols.clone()]) {
                *g += na + nb;
            }
        }
    }
}

/// Eigenpairs of a symmetric 3×3 matrix by cyclic Jacobi rotations (deterministic, to
/// round-off): values descending, `vectors[k]` the unit eigenvector of `values[k]`.
pub fn symmetric_eigen3(a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut a = a;
    // v's columns are the eigenvectors.
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..64 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // Rotation angle that zeroes a[p][q]: tan 2θ = 2a_pq / (a_qq − a_pp).
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J: columns p, q, then rows p, q.
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = [0, 1, 2].map(|k| c * rp[k] - s * rq[k]);
            a[q] = [0, 1, 2].map(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]).then(i.cmp(&j)));
    let values = order.map(|i| a[i][i]);
    let vectors = order.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_what_select_rows_copies() {
        let m = Matrix {
            rows: 3,
            cols: 2,
            data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        let idx = [2, 0, 2];
        let view = Rows::select(&m, &idx).unwrap();
        let copy = m.select_rows(&idx);
        assert_eq!(view.len(), copy.rows);
        for i in 0..copy.rows {
            assert_eq!(view.row(i), copy.row(i));
        }
        assert_eq!(Rows::all(&m).len(), 3);
        assert_eq!(Rows::all(&m).row(1), &[3.0, 4.0]);
        assert!(Rows::select(&m, &[0, 3]).is_none());
    }

    #[test]
    fn gram_tiles_stay_within_their_slack_of_the_direct_distance() {
        // Rows far from the origin (where the plain formula cancels badly), some duplicated.
        let mut x = 11u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let (n, d) = (70, 9);
        let mut data: Vec<f64> = (0..n * d).map(|_| 1e3 + next()).collect();
        data.copy_within(0..d, 5 * d);
        let m = Matrix {
            rows: n,
            cols: d,
            data,
        };
        let all = Rows::all(&m);
        let g = Gram::new(all, &Gram::centre_of(all));
        assert!(g.usable());
        let mut out = vec![0.0; GRAM_BLOCK * GRAM_TILE];
        g.tile(3..40, &g, 0..n, &mut out);
        for r in 0..37 {
            for j in 0..n {
                let s = direct_distance(m.row(3 + r), m.row(j)).powi(2);
                let v = out[r * n + j];
                assert!(
                    (v - s).abs() <= g.slack(g.norm(3 + r), g.norm(j)) / 2.0,
                    "{r} {j}: {v} vs {s}"
                );
            }
        }
        assert_eq!(direct_distance(m.row(0), m.row(5)), 0.0);
        let huge = Matrix {
            rows: 2,
            cols: 1,
            data: vec![0.0, 1e200],
        };
        let h = Rows::all(&huge);
        assert!(!Gram::new(h, &Gram::centre_of(h)).usable());
    }
}

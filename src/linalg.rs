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
}

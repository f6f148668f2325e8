//! Large Margin Nearest Neighbour metric learning (Weinberger & Saul; PAPER.md §4).
//!
//! L (m × d) is initialised with PCA ([`pca_init`]), target neighbours are fixed in the input
//! space, and ε(L) (see the `objective` module) is minimised with L-BFGS (the `lbfgs` module:
//! memory 10, strong-Wolfe line search with c1 = 1e-4, c2 = 0.9, as scipy's L-BFGS-B that
//! pylmnn uses) on the row-major entries of L.
//! Differences from the author's pylmnn, on purpose: the loss is PAPER.md's (plain hinge,
//! weights μ / 1−μ, not pylmnn's squared hinge normalised to push weight 1), every impostor
//! in the margin is used (no sampling), and a class with fewer than k+1 samples is an error
//! rather than a silent decrease of k.
use std::collections::BTreeMap;

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use super::lbfgs::{minimize, LbfgsConfig, Stop};
use super::objective::Objective;
use super::pca::{centre_rows, pca_init};
use super::{check_matrix, check_matrix_rows, sq_dist, LearnError};
use crate::linalg::Matrix;

/// L-BFGS memory (number of correction pairs), scipy's L-BFGS-B default used by pylmnn.
const LBFGS_MEMORY: usize = 10;

/// LMNN hyperparameters (PAPER.md §4). Validate with [`LmnnParams::validate`]; [`fit`] does.
///
/// [`fit`]: LmnnParams::fit
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmnnParams {
    /// Target neighbours per sample (k ≥ 1; every class needs ≥ k+1 samples).
    pub k: usize,
    /// Output dimension m of L (1 ≤ m ≤ d).
    pub outdim: usize,
    /// Maximum number of L-BFGS iterations r. 0 is allowed and means "PCA initialisation
    /// only": the model is the PCA start, with its loss.
    pub max_iter: usize,
    /// Pull weight μ ∈ [0, 1] (push weight 1−μ); the paper uses 0.5.
    pub mu: f64,
    /// Stop once the Frobenius norm of ∂ε/∂L is ≤ grad_tol (≥ 0; e.g. 1e-7).
    pub grad_tol: f64,
}

impl Default for LmnnParams {
    /// The author's SHREC'14 setting (PAPER.md §4): k = 2, m = 44, r = 100, μ = 0.5.
    fn default() -> Self {
        LmnnParams {
            k: 2,
            outdim: 44,
            max_iter: 100,
            mu: 0.5,
            grad_tol: 1e-7,
        }
    }
}

/// A learned LMNN transformation and a summary of its optimisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmnnModel {
    /// L, outdim × d (row-major): D_L(x, y) = ‖L(x − y)‖.
    pub l: Matrix,
    /// L-BFGS iterations performed.
    pub iterations: usize,
    /// ε at the PCA initialisation.
    pub initial_loss: f64,
    /// ε at the returned L.
    pub final_loss: f64,
    /// Triplets (i, j, l) with a positive hinge at the returned L.
    pub active_triplets: usize,
}

impl LmnnParams {
    /// Checks the parameters against the training data: `x` well formed and finite with
    /// `labels.len()` rows, k ≥ 1, 1 ≤ outdim ≤ d, μ ∈ [0, 1], grad_tol finite and ≥ 0, at
    /// least two classes, and every class (distinct label value) with at least k+1 samples
    /// (the first offending class in increasing label order is reported with its count).
    pub fn validate(&self, x: &Matrix, labels: &[usize]) -> Result<(), LearnError> {
        check_matrix(x, "training matrix")?;
        if labels.len() != x.rows {
            return Err(LearnError::LabelCount {
                what: "training matrix",
                rows: x.rows,
                labels: labels.len(),
            });
        }
        if self.k == 0 {
            return Err(LearnError::ZeroK);
        }
        if self.outdim == 0 || self.outdim > x.cols {
            return Err(LearnError::BadOutdim {
                outdim: self.outdim,
                d: x.cols,
            });
        }
        if !(0.0..=1.0).contains(&self.mu) {
            return Err(LearnError::BadMu { mu: self.mu });
        }
        if !(self.grad_tol.is_finite() && self.grad_tol >= 0.0) {
            return Err(LearnError::BadGradTol {
                grad_tol: self.grad_tol,
            });
        }
        let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
        for &y in labels {
            *counts.entry(y).or_insert(0) += 1;
        }
        if counts.len() < 2 {
            return Err(LearnError::TooFewClasses {
                found: counts.len(),
            });
        }
        let needed = self.k.saturating_add(1);
        if let Some((&class, &count)) = counts.iter().find(|(_, &c)| c < needed) {
            return Err(LearnError::ClassTooSmall {
                class,
                count,
                k: self.k,
                needed,
            });
        }
        Ok(())
    }

    /// Learns L by LMNN (PAPER.md §4) on the rows of `x` (n × d) with class `labels` (n).
    ///
    /// 1. L₀ = [`pca_init`]`(x, outdim)` (top principal directions of the full covariance).
    /// 2. Target neighbours: for each i, the k nearest same-class rows in the input space
    ///    (Euclidean; ties by smaller row index), fixed from then on.
    /// 3. Minimises ε(L) = μ Σ_{i,j⇝i} ‖L(x_i−x_j)‖² + (1−μ) Σ_{i,j⇝i,l} (1−y_il)
    ///    [1 + ‖L(x_i−x_j)‖² − ‖L(x_i−x_l)‖²]_+ by L-BFGS from L₀, impostors recomputed at
    ///    every evaluation; stops after `max_iter` iterations, when ‖∂ε/∂L‖_F ≤ `grad_tol`, or
    ///    when the line search can make no further progress.
    ///
    /// Deterministic: two calls on the same input give bit-identical models.
    pub fn fit(&self, x: &Matrix, labels: &[usize]) -> Result<LmnnModel, LearnError> {
        self.validate(x, labels)?;
        let (d, m) = (x.cols, self.outdim);
        let l0 = pca_init(x, m)?;
        let targets = target_neighbours(x, labels, self.k);
        let mut obj = Objective::new(
            centre_rows(x),
            d,
            m,
            labels.to_vec(),
            targets,
            self.k,
            self.mu,
        );
        let e0 = obj.eval(&l0.data, None);
        if self.max_iter == 0 {
            return Ok(LmnnModel {
                l: l0,
                iterations: 0,
                initial_loss: e0.loss,
                final_loss: e0.loss,
                active_triplets: e0.active,
            });
        }

        let cfg = LbfgsConfig {
            memory: LBFGS_MEMORY,
            max_iter: self.max_iter,
            grad_tol: self.grad_tol,
            ..LbfgsConfig::default()
        };
        // A gradient norm already ≤ grad_tol at L₀ returns L₀ after 0 iterations.
        let res = minimize(|l, g| obj.eval(l, Some(g)).loss, &l0.data, &cfg);
        if res.stop == Stop::NonFinite {
            return Err(LearnError::Optimizer(
                "the loss or its gradient became non-finite".into(),
            ));
        }
        let fin = obj.eval(&res.x, None);
        Ok(LmnnModel {
            l: Matrix {
                rows: m,
                cols: d,
                data: res.x,
            },
            iterations: res.iterations,
            initial_loss: e0.loss,
            final_loss: fin.loss,
            active_triplets: fin.active,
        })
    }
}

impl LmnnModel {
    /// The embedding of the rows of `x`: row x ↦ L x, i.e. X Lᵀ (rows × outdim).
    ///
    /// `x` must have d = `self.l.cols` columns (the engine pairs descriptors and models of the
    /// same pipeline). A mismatched or malformed `x` or model gives an all-NaN rows × outdim
    /// matrix instead of a panic; use [`LmnnModel::try_transform`] to get the error instead.
    pub fn transform(&self, x: &Matrix) -> Matrix {
        self.try_transform(x).unwrap_or_else(|_| Matrix {
            rows: x.rows,
            cols: self.l.rows,
            data: vec![f64::NAN; x.rows.saturating_mul(self.l.rows)],
        })
    }

    /// [`LmnnModel::transform`], rejecting a malformed model or `x`, or `x.cols` ≠ d.
    pub fn try_transform(&self, x: &Matrix) -> Result<Matrix, LearnError> {
        check_matrix(&self.l, "transformation")?;
        check_matrix_rows(x, "matrix to transform")?;
        let (m, d) = (self.l.rows, self.l.cols);
        if x.cols != d {
            return Err(LearnError::ColumnMismatch {
                what: "matrix to transform",
                expected: d,
                got: x.cols,
            });
        }
        let mut out = Matrix::zeros(x.rows, m);
        let xm = MatRef::from_row_major_slice(&x.data, x.rows, d);
        let lm = MatRef::from_row_major_slice(&self.l.data, m, d);
        let om = MatMut::from_row_major_slice_mut(&mut out.data, x.rows, m);
        matmul(om, Accum::Replace, xm, lm.transpose(), 1.0, Par::Seq);
        Ok(out)
    }
}

/// Target neighbours (PAPER.md §4): for each row i of `x`, the `k` nearest rows with the
/// same label (excluding i), nearest first, by squared Euclidean distance in the input space
/// with ties broken by the smaller row index. Returned n × k row-major. The caller has
/// checked that every class has more than `k` members.
pub(crate) fn target_neighbours(x: &Matrix, labels: &[usize], k: usize) -> Vec<usize> {
    let n = labels.len();
    let mut out = Vec::with_capacity(n * k);
    let mut cand: Vec<(f64, usize)> = Vec::new();
    for i in 0..n {
        cand.clear();
        for j in 0..n {
            if j != i && labels[j] == labels[i] {
                cand.push((sq_dist(x.row(i), x.row(j)), j));
            }
        }
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out.extend(cand.iter().take(k).map(|c| c.1));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::knn::{accuracy, knn_classify};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Frobenius / Euclidean norm of a flat vector.
    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|a| a * a).sum::<f64>().sqrt()
    }

    /// 3 classes × `per` points in 3-D: column 0 carries the class (c + jitter ±0.15), columns
    /// 1 and 2 are uniform noise in ±10 that swamps it for Euclidean kNN.
    fn noisy_problem(seed: u64, per: usize) -> (Matrix, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for c in 0..3 {
            for _ in 0..per {
                rows.push(vec![
                    c as f64 + rng.random_range(-0.15..0.15),
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                ]);
                labels.push(c);
            }
        }
        (Matrix::from_rows(&rows).expect("rectangular"), labels)
    }

    /// L2-normalised rows close to a common direction, like pooled descriptors: class offsets
    /// of size 0.01 and noise of 0.004 on a unit base vector in 20-D (4 classes × 8).
    fn normalised_problem(seed: u64) -> (Matrix, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let d = 20;
        let offsets: Vec<Vec<f64>> = (0..4)
            .map(|_| (0..d).map(|_| rng.random_range(-0.01..0.01)).collect())
            .collect();
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for (c, off) in offsets.iter().enumerate() {
            for _ in 0..8 {
                let mut v: Vec<f64> = (0..d)
                    .map(|j| 1.0 / (d as f64).sqrt() + off[j] + rng.random_range(-0.004..0.004))
                    .collect();
                let nrm = norm(&v);
                v.iter_mut().for_each(|a| *a /= nrm);
                rows.push(v);
                labels.push(c);
            }
        }
        (Matrix::from_rows(&rows).expect("rectangular"), labels)
    }

    fn params(k: usize, outdim: usize, max_iter: usize) -> LmnnParams {
        LmnnParams {
            k,
            outdim,
            max_iter,
            mu: 0.5,
            grad_tol: 1e-7,
        }
    }

    #[test]
    fn lmnn_fixes_knn_on_noise_dominated_data() {
        let (train, ytrain) = noisy_problem(1, 10);
        let (test, ytest) = noisy_problem(2, 10);
        let base = accuracy(
            &knn_classify(&train, &ytrain, &test, 1).expect("valid"),
            &ytest,
        );
        assert!(base < 0.7, "Euclidean baseline unexpectedly good: {base}");
        let model = params(3, 3, 100).fit(&train, &ytrain).expect("valid");
        let learned = accuracy(
            &knn_classify(
                &model.transform(&train),
                &ytrain,
                &model.transform(&test),
                1,
            )
            .expect("valid"),
            &ytest,
        );
        assert!(learned >= 0.95, "LMNN accuracy {learned} (baseline {base})");
        assert!(model.final_loss < model.initial_loss);
    }

    #[test]
    fn fit_lowers_loss_and_grows_l_on_normalised_rows() {
        let (x, y) = normalised_problem(3);
        let p = params(2, 10, 100);
        let l0 = pca_init(&x, 10).expect("valid");
        let model = p.fit(&x, &y).expect("valid");
        assert!(model.iterations > 0);
        assert!(
            model.final_loss < 0.1 * model.initial_loss,
            "loss {} → {}",
            model.initial_loss,
            model.final_loss
        );
        let (n0, n1) = (norm(&l0.data), norm(&model.l.data));
        assert!(n1 > 10.0 * n0, "‖L‖ {n0} → {n1}");
        // The summary fields describe the returned L.
        let mut obj = Objective::new(
            centre_rows(&x),
            x.cols,
            10,
            y.clone(),
            target_neighbours(&x, &y, 2),
            2,
            0.5,
        );
        let e = obj.eval(&model.l.data, None);
        assert_eq!(e.loss.to_bits(), model.final_loss.to_bits());
        assert_eq!(e.active, model.active_triplets);
        assert_eq!(
            obj.eval(&l0.data, None).loss.to_bits(),
            model.initial_loss.to_bits()
        );
    }

    #[test]
    fn fits_are_bit_identical() {
        let (x, y) = normalised_problem(5);
        let a = params(2, 6, 40).fit(&x, &y).expect("valid");
        let b = params(2, 6, 40).fit(&x, &y).expect("valid");
        let bits = |m: &LmnnModel| m.l.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(a.final_loss.to_bits(), b.final_loss.to_bits());
        assert_eq!(
            (a.iterations, a.active_triplets),
            (b.iterations, b.active_triplets)
        );
    }

    #[test]
    fn zero_iterations_and_large_tolerance_return_the_pca_start() {
        let (x, y) = normalised_problem(7);
        let l0 = pca_init(&x, 5).expect("valid");
        let m0 = params(2, 5, 0).fit(&x, &y).expect("valid");
        assert_eq!(m0.l, l0);
        assert_eq!(m0.iterations, 0);
        assert_eq!(m0.final_loss.to_bits(), m0.initial_loss.to_bits());
        let loose = LmnnParams {
            grad_tol: 1e30,
            ..params(2, 5, 50)
        };
        let m1 = loose.fit(&x, &y).expect("valid");
        assert_eq!(m1.l, l0);
        assert_eq!(m1.iterations, 0);
    }

    #[test]
    fn outdim_above_rank_gives_orthonormal_full_rank_start() {
        // 6 points in 10-D: centred rank ≤ 5 < outdim 8.
        let (x, y) = noisy_problem(9, 2);
        let mut rows: Vec<Vec<f64>> = (0..x.rows).map(|i| x.row(i).to_vec()).collect();
        for (i, r) in rows.iter_mut().enumerate() {
            r.extend((0..7).map(|j| ((i * 7 + j) % 5) as f64));
        }
        let x = Matrix::from_rows(&rows).expect("rectangular");
        let model = params(1, 8, 0).fit(&x, &y).expect("valid");
        let l = &model.l;
        for a in 0..8 {
            for b in 0..8 {
                let dot: f64 = l.row(a).iter().zip(l.row(b)).map(|(p, q)| p * q).sum();
                assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn validation_errors_name_the_problem() {
        let (x, y) = noisy_problem(4, 3);
        assert_eq!(params(1, 3, 10).validate(&x, &y), Ok(()));
        // k = 3 needs 4 samples per class; every class has 3, the first (label 0) is named.
        assert_eq!(
            params(3, 3, 10).validate(&x, &y),
            Err(LearnError::ClassTooSmall {
                class: 0,
                count: 3,
                k: 3,
                needed: 4
            })
        );
        let mut y2 = y.clone();
        y2[8] = 7; // class 2 shrinks to 2 samples, class 7 has 1.
        assert_eq!(
            params(2, 3, 10).validate(&x, &y2),
            Err(LearnError::ClassTooSmall {
                class: 2,
                count: 2,
                k: 2,
                needed: 3
            })
        );
        assert_eq!(
            params(1, 4, 10).validate(&x, &y),
            Err(LearnError::BadOutdim { outdim: 4, d: 3 })
        );
        assert_eq!(
            params(1, 0, 10).validate(&x, &y),
            Err(LearnError::BadOutdim { outdim: 0, d: 3 })
        );
        assert_eq!(params(0, 3, 10).validate(&x, &y), Err(LearnError::ZeroK));
        let bad_mu = LmnnParams {
            mu: 1.5,
            ..params(1, 3, 10)
        };
        assert_eq!(bad_mu.validate(&x, &y), Err(LearnError::BadMu { mu: 1.5 }));
        let bad_tol = LmnnParams {
            grad_tol: -1.0,
            ..params(1, 3, 10)
        };
        assert_eq!(
            bad_tol.validate(&x, &y),
            Err(LearnError::BadGradTol { grad_tol: -1.0 })
        );
        assert_eq!(
            params(1, 3, 10).validate(&x, &y[..5]),
            Err(LearnError::LabelCount {
                what: "training matrix",
                rows: 9,
                labels: 5
            })
        );
        assert_eq!(
            params(1, 3, 10).validate(&x, &[0; 9]),
            Err(LearnError::TooFewClasses { found: 1 })
        );
        let mut xn = x.clone();
        xn.data[4] = f64::INFINITY;
        assert!(matches!(
            params(1, 3, 10).fit(&xn, &y),
            Err(LearnError::NonFinite { row: 1, col: 1, .. })
        ));
    }

    #[test]
    fn transform_applies_l_to_rows_and_round_trips() {
        let model = LmnnModel {
            l: Matrix::from_rows(&[vec![1.0, 0.0, 2.0], vec![0.0, -3.0, 1.0]])
                .expect("rectangular"),
            iterations: 3,
            initial_loss: 2.5,
            final_loss: 0.25,
            active_triplets: 4,
        };
        let x =
            Matrix::from_rows(&[vec![1.0, 2.0, 3.0], vec![-1.0, 0.0, 0.5]]).expect("rectangular");
        let z = model.transform(&x);
        assert_eq!((z.rows, z.cols), (2, 2));
        assert_eq!(z.data, vec![7.0, -3.0, 0.0, 0.5]);
        let wrong = Matrix::zeros(1, 2);
        assert_eq!(
            model.try_transform(&wrong),
            Err(LearnError::ColumnMismatch {
                what: "matrix to transform",
                expected: 3,
                got: 2
            })
        );
        assert!(model.transform(&wrong).data.iter().all(|v| v.is_nan()));
        let json = serde_json::to_string(&model).expect("serialisable");
        let back: LmnnModel = serde_json::from_str(&json).expect("round trip");
        assert_eq!(back, model);
    }

    #[test]
    fn target_neighbours_are_nearest_same_class_with_index_ties() {
        // Class 0 at x = 0, 1, 2, 1 (rows 0, 1, 2, 4); class 1 at 0.5 (row 3), 9 (row 5).
        let x = Matrix::from_rows(&[
            vec![0.0],
            vec![1.0],
            vec![2.0],
            vec![0.5],
            vec![1.0],
            vec![9.0],
        ])
        .expect("rectangular");
        let y = [0, 0, 0, 1, 0, 1];
        let t = target_neighbours(&x, &y, 1);
        // Row 0: rows 1 and 4 both at distance 1 → row 1. Row 2: rows 1, 4 at 1 → row 1.
        // Row 1: row 4 at 0. Row 4: row 1 at 0.
        assert_eq!(t, vec![1, 4, 1, 5, 1, 3]);
        let t2 = target_neighbours(&x, &y, 2);
        assert_eq!(&t2[..2], &[1, 4]);
        assert_eq!(&t2[2..4], &[4, 0]);
    }
}

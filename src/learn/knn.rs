//! k-nearest-neighbour classification (PAPER.md §5) and accuracy.
use super::{check_matrix, check_matrix_rows, sq_dist, LearnError};
use crate::linalg::{Gram, Matrix, Rows, GRAM_BLOCK, GRAM_TILE};

/// Predicts a label for each row of `test` by majority vote among its `k` nearest rows of
/// `train` (PAPER.md §5), Euclidean distance in the given space (pass embedded rows for the
/// learned metric). Indices are 0-based.
///
/// Neighbours: training rows sorted by (distance, row index), so equal distances go to the
/// smaller training index. Vote ties between classes with the same count are broken by the
/// smallest sum of the Euclidean distances of their neighbours among the k, then by the
/// smaller class label.
///
/// Errors: malformed or non-finite matrices, `train_labels.len()` ≠ `train.rows`, column
/// counts that differ, k = 0 or k > `train.rows`. A `test` with no rows gives an empty result.
pub fn knn_classify(
    train: &Matrix,
    train_labels: &[usize],
    test: &Matrix,
    k: usize,
) -> Result<Vec<usize>, LearnError> {
    check_matrix(train, "training matrix")?;
    check_matrix_rows(test, "test matrix")?;
    if train_labels.len() != train.rows {
        return Err(LearnError::LabelCount {
            what: "training matrix",
            rows: train.rows,
            labels: train_labels.len(),
        });
    }
    if k == 0 {
        return Err(LearnError::ZeroK);
    }
    if k > train.rows {
        return Err(LearnError::KnnKTooLarge { k, n: train.rows });
    }
    if test.rows == 0 {
        return Ok(Vec::new());
    }
    if test.cols != train.cols {
        return Err(LearnError::ColumnMismatch {
            what: "test matrix",
            expected: train.cols,
            got: test.cols,
        });
    }

    Ok(classify(Rows::all(train), train_labels, Rows::all(test), k))
}

/// [`knn_classify`] on rows of matrices read in place (e.g. a split's training and test
/// rows of one descriptor matrix): the same result as on `select_rows` copies, without them.
/// The checks are those of [`knn_classify`], with finiteness checked on the whole matrices.
pub fn knn_classify_rows(
    train: Rows<'_>,
    train_labels: &[usize],
    test: Rows<'_>,
    k: usize,
) -> Result<Vec<usize>, LearnError> {
    check_matrix_rows(train.matrix(), "training matrix")?;
    check_matrix_rows(test.matrix(), "test matrix")?;
    if train.is_empty() {
        return Err(LearnError::Empty {
            what: "training matrix",
        });
    }
    if train_labels.len() != train.len() {
        return Err(LearnError::LabelCount {
            what: "training matrix",
            rows: train.len(),
            labels: train_labels.len(),
        });
    }
    if k == 0 {
        return Err(LearnError::ZeroK);
    }
    if k > train.len() {
        return Err(LearnError::KnnKTooLarge { k, n: train.len() });
    }
    if test.is_empty() {
        return Ok(Vec::new());
    }
    if test.cols() != train.cols() {
        return Err(LearnError::ColumnMismatch {
            what: "test matrix",
            expected: train.cols(),
            got: test.cols(),
        });
    }
    Ok(classify(train, train_labels, test, k))
}

/// The votes of every test row (arguments checked). Squared distances come from tile
/// products (‖x‖² + ‖y‖² − 2·XYᵀ, [`Gram`]); they only choose candidates: every training
/// row that could be among the k nearest by `sq_dist` given the products' error bound gets
/// its direct distance, and the neighbours are selected among those exactly as
/// [`direct_votes`] selects them among all rows (tested equal).
fn classify(train: Rows<'_>, train_labels: &[usize], test: Rows<'_>, k: usize) -> Vec<usize> {
    // Each test row is independent: parallel over blocks of rows, collected in order, so
    // the result does not depend on the thread count.
    use rayon::prelude::*;
    // A product pays for its centred copy of the training rows only over many test rows
    // (one query against a large database is one pass of direct distances).
    if test.len() < GRAM_BLOCK / 4 {
        return direct_votes(train, train_labels, test, k);
    }
    let centre = Gram::centre_of(train);
    let (gtrain, gtest) = (Gram::new(train, &centre), Gram::new(test, &centre));
    if !gtrain.usable() || !gtest.usable() {
        return direct_votes(train, train_labels, test, k);
    }
    let blocks: Vec<std::ops::Range<usize>> = (0..test.len())
        .step_by(GRAM_BLOCK)
        .map(|b| b..test.len().min(b + GRAM_BLOCK))
        .collect();
    let n = train.len();
    blocks
        .into_par_iter()
        .map_init(
            || {
                (
                    vec![0.0; GRAM_BLOCK * n],
                    vec![0.0; GRAM_BLOCK * GRAM_TILE],
                    Vec::with_capacity(n),
                    Vec::with_capacity(k),
                )
            },
            |(g, tile, dist, votes), block| {
                let m = block.len();
                // The block's squared distances to every training row, tile by tile.
                for c0 in (0..n).step_by(GRAM_TILE) {
                    let cols = c0..n.min(c0 + GRAM_TILE);
                    let t = cols.len();
                    gtest.tile(block.clone(), &gtrain, cols, tile);
                    for r in 0..m {
                        g[r * n + c0..r * n + c0 + t].copy_from_slice(&tile[r * t..(r + 1) * t]);
                    }
                }
                block
                    .clone()
                    .enumerate()
                    .map(|(r, q)| {
                        let row = &g[r * n..(r + 1) * n];
                        let nq = gtest.norm(q);
                        let slack = |i: usize| 2.0 * gtrain.slack(nq, gtrain.norm(i));
                        // The k smallest products bound the k-th direct distance from above.
                        dist.clear();
                        dist.extend(row.iter().enumerate().map(|(i, &v)| (v, i)));
                        if k < n {
                            dist.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                        }
                        let bound = dist[..k]
                            .iter()
                            .map(|&(v, i)| v + slack(i))
                            .fold(f64::NEG_INFINITY, f64::max);
                        // Rows beyond it are farther than k rows: never neighbours.
                        let a = test.row(q);
                        dist.clear();
                        dist.extend(
                            row.iter()
                                .enumerate()
                                .filter(|&(i, &v)| v - slack(i) <= bound)
                                .map(|(i, _)| (sq_dist(a, train.row(i)), i)),
                        );
                        tally(train_labels, k, dist, votes)
                    })
                    .collect::<Vec<usize>>()
            },
        )
        .flatten()
        .collect()
}

/// [`classify`] with the direct distance to every training row: its oracle, and its path
/// for rows too large for the product formula.
fn direct_votes(train: Rows<'_>, train_labels: &[usize], test: Rows<'_>, k: usize) -> Vec<usize> {
    use rayon::prelude::*;
    (0..test.len())
        .into_par_iter()
        .map_init(
            || (Vec::with_capacity(train.len()), Vec::with_capacity(k)),
            |(dist, votes), t| {
                let q = test.row(t);
                dist.clear();
                dist.extend((0..train.len()).map(|i| (sq_dist(q, train.row(i)), i)));
                tally(train_labels, k, dist, votes)
            },
        )
        .collect()
}

/// The majority vote of [`knn_classify`] among the k nearest of `dist` (squared distance,
/// training row) by (distance, row) — it must hold them all; `dist` and `votes` are scratch.
fn tally(
    train_labels: &[usize],
    k: usize,
    dist: &mut Vec<(f64, usize)>,
    votes: &mut Vec<(usize, usize, f64)>,
) -> usize {
    let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if k < dist.len() {
        dist.select_nth_unstable_by(k - 1, order);
        dist.truncate(k);
    }
    dist.sort_by(order);
    // (label, votes, summed distance), in order of first appearance among the neighbours.
    votes.clear();
    for &(d2, i) in dist.iter() {
        let y = train_labels[i];
        match votes.iter_mut().find(|v| v.0 == y) {
            Some(v) => {
                v.1 += 1;
                v.2 += d2.sqrt();
            }
            None => votes.push((y, 1, d2.sqrt())),
        }
    }
    let mut best = votes[0];
    for &v in &votes[1..] {
        let better =
            v.1 > best.1 || (v.1 == best.1 && (v.2 < best.2 || (v.2 == best.2 && v.0 < best.0)));
        if better {
            best = v;
        }
    }
    best.0
}

/// Fraction of positions where `pred` and `truth` agree. Positions present in only one of
/// the two slices count as errors; two empty slices give 0.0.
pub fn accuracy(pred: &[usize], truth: &[usize]) -> f64 {
    let total = pred.len().max(truth.len());
    if total == 0 {
        return 0.0;
    }
    let hits = pred.iter().zip(truth).filter(|(p, t)| p == t).count();
    hits as f64 / total as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(rows: &[&[f64]]) -> Matrix {
        Matrix::from_rows(&rows.iter().map(|r| r.to_vec()).collect::<Vec<_>>())
            .expect("rectangular")
    }

    #[test]
    fn hand_made_example_with_vote_and_distance_ties() {
        // Training points on a line: x = 0 (class 5), 1 (class 5), 3 (class 2), 4 (class 2),
        // 10 (class 7).
        let train = m(&[&[0.0], &[1.0], &[3.0], &[4.0], &[10.0]]);
        let labels = [5, 5, 2, 2, 7];
        let test = m(&[
            // k = 1: nearest is 0 → 5.
            &[-1.0],
            // Neighbours 3 (d 0.5), 4 (0.5, tie by index: 3 first) → 2.
            &[3.5],
            // k = 2 at 2.0: neighbours 1 (d 1, class 5) and 3 (d 1, class 2): one vote each,
            // equal summed distance → smaller label 2.
            &[2.0],
            // k = 2 at 1.9: neighbours 1 (0.9, class 5), 3 (1.1, class 2): vote tie, class 5
            // has the smaller summed distance.
            &[1.9],
        ]);
        assert_eq!(
            knn_classify(&train, &labels, &test, 1).expect("valid"),
            vec![5, 2, 5, 5]
        );
        assert_eq!(
            knn_classify(&train, &labels, &test, 2).expect("valid"),
            vec![5, 2, 2, 5]
        );
        // k = 3 at 7.0: neighbours 4 (3, class 2), 10 (3, class 7), 3 (4, class 2): class 2
        // wins 2 votes to 1 although class 7 is as close as the nearest.
        let far = m(&[&[7.0]]);
        assert_eq!(
            knn_classify(&train, &labels, &far, 3).expect("valid"),
            vec![2]
        );
        // k = 5: 2 votes for 5, 2 for 2, 1 for 7; at x = 2: sums 2+1 = 3 (class 5) vs 1+2 = 3
        // (class 2) → tie → label 2; at x = 1.5: 1.5+0.5 = 2 (5) vs 1.5+2.5 = 4 (2) → 5.
        let q = m(&[&[2.0], &[1.5]]);
        assert_eq!(
            knn_classify(&train, &labels, &q, 5).expect("valid"),
            vec![2, 5]
        );
    }

    #[test]
    fn euclidean_distance_uses_all_columns() {
        let train = m(&[&[0.0, 0.0], &[3.0, 4.0]]);
        let test = m(&[&[2.0, 2.9], &[2.0, 1.0]]);
        // (2, 2.9): to (3,4) √(1 + 1.21) ≈ 1.49 < √(4 + 8.41) → class 1.
        assert_eq!(
            knn_classify(&train, &[0, 1], &test, 1).expect("valid"),
            vec![1, 0]
        );
    }

    #[test]
    fn rejects_bad_input() {
        let train = m(&[&[0.0], &[1.0]]);
        let test = m(&[&[0.5]]);
        assert_eq!(
            knn_classify(&train, &[0, 1], &test, 0),
            Err(LearnError::ZeroK)
        );
        assert_eq!(
            knn_classify(&train, &[0, 1], &test, 3),
            Err(LearnError::KnnKTooLarge { k: 3, n: 2 })
        );
        assert!(matches!(
            knn_classify(&train, &[0], &test, 1),
            Err(LearnError::LabelCount { .. })
        ));
        let wide = m(&[&[0.5, 1.0]]);
        assert_eq!(
            knn_classify(&train, &[0, 1], &wide, 1),
            Err(LearnError::ColumnMismatch {
                what: "test matrix",
                expected: 1,
                got: 2
            })
        );
        let nan = m(&[&[f64::NAN]]);
        assert!(matches!(
            knn_classify(&train, &[0, 1], &nan, 1),
            Err(LearnError::NonFinite { row: 0, col: 0, .. })
        ));
        let empty = Matrix::zeros(0, 1);
        assert_eq!(knn_classify(&train, &[0, 1], &empty, 1), Ok(vec![]));
    }

    #[test]
    fn rows_in_place_classify_as_copied_rows() {
        // Coarse integer coordinates: many equal distances, so index tie-breaks matter.
        let x = Matrix {
            rows: 40,
            cols: 3,
            data: (0..120).map(|i| ((i * 7919) % 5) as f64).collect(),
        };
        let labels: Vec<usize> = (0..40).map(|i| (i * 31) % 4).collect();
        let train: Vec<usize> = (0..40).filter(|i| i % 3 != 1).rev().collect();
        let test: Vec<usize> = (0..40).filter(|i| i % 3 == 1).collect();
        let y: Vec<usize> = train.iter().map(|&i| labels[i]).collect();
        for k in [1, 3, 7] {
            let copied = knn_classify(&x.select_rows(&train), &y, &x.select_rows(&test), k);
            let rows = |idx| Rows::select(&x, idx).unwrap();
            let in_place = knn_classify_rows(rows(&train), &y, rows(&test), k);
            assert_eq!(in_place, copied, "k = {k}");
        }
        let none = Rows::select(&x, &[]).unwrap();
        assert_eq!(
            knn_classify_rows(none, &[], Rows::all(&x), 1),
            Err(LearnError::Empty {
                what: "training matrix"
            })
        );
    }

    #[test]
    fn accuracy_counts_matches() {
        assert_eq!(accuracy(&[1, 2, 3, 4], &[1, 2, 0, 4]), 0.75);
        assert_eq!(accuracy(&[1, 2], &[1, 2, 3, 4]), 0.5);
        assert_eq!(accuracy(&[], &[]), 0.0);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// The tile-product candidates give the votes of the direct scan, ties included.
        #[test]
        fn product_candidates_vote_as_the_direct_scan(
            n in 2usize..70, d in 1usize..5, k in 1usize..8, seed in proptest::prelude::any::<u64>()
        ) {
            let mut x = seed | 1;
            let mut next = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            let mut data: Vec<f64> = (0..n * d).map(|_| (next() % 3) as f64 + 100.0).collect();
            for i in 1..n {
                if next() % 3 == 0 {
                    data.copy_within((i - 1) * d..i * d, i * d);
                    data[i * d] = f64::from_bits(data[i * d].to_bits() + 1);
                }
            }
            let x = Matrix { rows: n, cols: d, data };
            let labels: Vec<usize> = (0..n).map(|_| (next() % 4) as usize).collect();
            let train: Vec<usize> = (0..n).filter(|i| i % 3 != 1).collect();
            let test: Vec<usize> = (0..n).filter(|i| i % 3 == 1).collect();
            let y: Vec<usize> = train.iter().map(|&i| labels[i]).collect();
            let k = k.min(train.len());
            let (tr, te) = (Rows::select(&x, &train).unwrap(), Rows::select(&x, &test).unwrap());
            proptest::prop_assert_eq!(classify(tr, &y, te, k), direct_votes(tr, &y, te, k));
        }
    }
}

//! Property tests for the evaluation layer: retrieval metrics (PAPER.md §6) and the seeded
//! stratified splits (PAPER.md §5). The store's properties are unit tests in `engine::store`.
use csd::eval::metrics::{pairwise_distances, retrieval_metrics, retrieval_metrics_from_distances};
use csd::eval::splits::stratified_split;
use csd::eval::EvalError;
use csd::linalg::Matrix;
use proptest::prelude::*;

/// Points on a line with labels drawn from up to 4 classes; n in 3..16.
fn points_and_labels() -> impl Strategy<Value = (Matrix, Vec<usize>)> {
    (3usize..16).prop_flat_map(|n| {
        (
            proptest::collection::vec(-100.0f64..100.0, n * 3),
            proptest::collection::vec(0usize..4, n),
        )
            .prop_map(move |(data, labels)| {
                (
                    Matrix {
                        rows: n,
                        cols: 3,
                        data,
                    },
                    labels,
                )
            })
    })
}

fn all_fields(m: &csd::eval::metrics::RetrievalMetrics) -> [f64; 6] {
    [m.nn, m.ft, m.st, m.em, m.dcg, m.map]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Renaming the classes by any bijection changes no metric (only equality of labels matters).
    #[test]
    fn metrics_invariant_to_relabeling(
        (p, labels) in points_and_labels(),
        perm in Just(vec![0usize, 1, 2, 3]).prop_shuffle(),
        offset in 0usize..1000,
    ) {
        let renamed: Vec<usize> = labels.iter().map(|&c| perm[c] * 7 + offset).collect();
        match (retrieval_metrics(&p, &labels), retrieval_metrics(&p, &renamed)) {
            (Ok(a), Ok(b)) => prop_assert_eq!(all_fields(&a), all_fields(&b)),
            (Err(EvalError::NoRelevantQueries), Err(EvalError::NoRelevantQueries)) => {}
            (a, b) => prop_assert!(false, "{:?} vs {:?}", a, b),
        }
    }

    /// Every metric lies in [0, 1].
    #[test]
    fn metrics_are_bounded((p, labels) in points_and_labels()) {
        if let Ok(m) = retrieval_metrics(&p, &labels) {
            for v in all_fields(&m) {
                prop_assert!((0.0..=1.0).contains(&v), "{:?}", m);
            }
        }
    }

    /// Classes placed in far-apart tight clusters rank every relevant shape first: NN, FT,
    /// ST, DCG and mAP are exactly 1.
    #[test]
    fn perfect_ranking_scores_one(
        sizes in proptest::collection::vec(2usize..6, 2..5),
        jitter in proptest::collection::vec(0.0f64..0.5, 30 * 3),
    ) {
        let mut data = Vec::new();
        let mut labels = Vec::new();
        let mut j = jitter.iter().cycle();
        for (c, &size) in sizes.iter().enumerate() {
            for _ in 0..size {
                data.extend([1000.0 * c as f64 + j.next().unwrap(), *j.next().unwrap(), *j.next().unwrap()]);
                labels.push(c);
            }
        }
        let p = Matrix { rows: labels.len(), cols: 3, data };
        let m = retrieval_metrics(&p, &labels).unwrap();
        for (name, v) in [("nn", m.nn), ("ft", m.ft), ("st", m.st), ("dcg", m.dcg), ("map", m.map)] {
            prop_assert!((v - 1.0).abs() < 1e-12, "{} = {} for {:?}", name, v, sizes);
        }
        // The E-measure of a perfect ranking: recall 1 at 32 results, precision R/min(32, n-1).
        prop_assert!(m.em > 0.0 && m.em <= 1.0);
    }

    /// A ranking with every irrelevant shape ahead of the relevant ones scores lower mAP than
    /// the perfect one, and the distance matrix is symmetric with a zero diagonal.
    #[test]
    fn reversed_ranking_is_worse(sizes in proptest::collection::vec(2usize..5, 2..4)) {
        let labels: Vec<usize> = sizes.iter().enumerate().flat_map(|(c, &s)| std::iter::repeat_n(c, s)).collect();
        let n = labels.len();
        let mut good = Matrix::zeros(n, n);
        let mut bad = Matrix::zeros(n, n);
        for i in 0..n {
            for k in 0..n {
                if i != k {
                    let same = labels[i] == labels[k];
                    good.data[i * n + k] = if same { 1.0 } else { 2.0 };
                    bad.data[i * n + k] = if same { 2.0 } else { 1.0 };
                }
            }
        }
        let g = retrieval_metrics_from_distances(&good, &labels).unwrap();
        let b = retrieval_metrics_from_distances(&bad, &labels).unwrap();
        prop_assert!((g.map - 1.0).abs() < 1e-12);
        prop_assert!(b.map < g.map && b.nn == 0.0, "{:?}", b);
        let pts = Matrix { rows: n, cols: 1, data: (0..n).map(|i| i as f64).collect() };
        let d = pairwise_distances(&pts).unwrap();
        for i in 0..n {
            prop_assert_eq!(d.get(i, i), 0.0);
            for k in 0..n {
                prop_assert_eq!(d.get(i, k), d.get(k, i));
            }
        }
    }

    /// Splits are deterministic per seed, disjoint, cover every shape, and take
    /// max(⌈ratio·count⌉, min_train) of each class for training, leaving one for test where
    /// the class is larger than min_train (else the class goes wholly to training).
    #[test]
    fn stratified_splits(
        labels in proptest::collection::vec(0usize..5, 1..60),
        ratio in 0.05f64..0.95,
        min_train in 1usize..5,
        seed in any::<u64>(),
    ) {
        let first = stratified_split(&labels, ratio, min_train, seed);
        let again = stratified_split(&labels, ratio, min_train, seed);
        prop_assert_eq!(&first, &again, "deterministic per seed");
        let Ok(s) = first else {
            // Only a dataset where no class keeps a test shape is refused.
            let refused = matches!(first, Err(EvalError::NoTestShapes { .. }));
            prop_assert!(refused, "{:?}", first);
            for c in 0..5 {
                let count = labels.iter().filter(|&&l| l == c).count();
                prop_assert!(count <= min_train.max(1));
            }
            return Ok(());
        };
        let mut all: Vec<usize> = s.train.iter().chain(&s.test).copied().collect();
        all.sort_unstable();
        prop_assert_eq!(all, (0..labels.len()).collect::<Vec<_>>(), "disjoint cover");
        prop_assert!(s.train.windows(2).all(|w| w[0] < w[1]));
        prop_assert!(s.test.windows(2).all(|w| w[0] < w[1]));
        for c in 0..5 {
            let count = labels.iter().filter(|&&l| l == c).count();
            if count == 0 {
                continue;
            }
            let train = s.train.iter().filter(|&&i| labels[i] == c).count();
            if count <= min_train {
                prop_assert_eq!(train, count, "class {} wholly training", c);
                continue;
            }
            let exact = ratio * count as f64;
            prop_assert!(train >= min_train && train < count, "class {} {}/{}", c, train, count);
            prop_assert!(train == count - 1 || train == min_train
                || ((train as f64) >= exact - 1e-6 && (train as f64) < exact + 1.0),
                "class {}: {} of {} for ratio {}", c, train, count, ratio);
        }
    }

    /// Different seeds give different splits for some seed pair (the seed is used), while the
    /// class counts stay the same.
    #[test]
    fn seeds_change_members_not_counts(seed in any::<u64>()) {
        let labels: Vec<usize> = (0..40).map(|i| i % 4).collect();
        let splits: Vec<_> = (0..4).map(|k| stratified_split(&labels, 0.4, 1, seed.wrapping_add(k)).unwrap()).collect();
        prop_assert!(splits.windows(2).any(|w| w[0] != w[1]));
        for s in &splits {
            prop_assert_eq!(s.train.len(), 16);
        }
    }
}

#[test]
fn invalid_ratios_are_refused() {
    for r in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            stratified_split(&[0, 0, 1, 1], r, 1, 1),
            Err(EvalError::InvalidRatio { .. })
        ));
    }
}

//! Seeded stratified splits (PAPER.md §5: 40 % of each class, rounded up, for training, and
//! at least what learning needs).
use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::EvalError;

/// A partition of shape indices (0-based, each list sorted ascending).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    pub train: Vec<usize>,
    pub test: Vec<usize>,
}

fn check_ratio(name: &'static str, ratio: f64) -> Result<(), EvalError> {
    if ratio > 0.0 && ratio < 1.0 {
        Ok(())
    } else {
        Err(EvalError::InvalidRatio { name, value: ratio })
    }
}

/// ceil(ratio · count), at least 1. The 1e−9 slack keeps products such as 0.7 · 10 =
/// 7.000000000000001 from rounding up to 8.
fn ceil_part(ratio: f64, count: usize) -> usize {
    ((ratio * count as f64 - 1e-9).ceil() as usize).max(1)
}

/// Groups `indices` by class: classes in ascending class index, members in the given order.
fn by_class(indices: impl Iterator<Item = usize>, labels: &[usize]) -> BTreeMap<usize, Vec<usize>> {
    let mut classes: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for i in indices {
        if let Some(&c) = labels.get(i) {
            classes.entry(c).or_default().push(i);
        }
    }
    classes
}

/// Training shapes of a class of `count` shapes: max(⌈ratio · count⌉, `min_train`), capped at
/// `count − 1` so that the class keeps a test shape; a class of at most `min_train` shapes
/// cannot keep one and goes wholly to training. `min_train` is what learning needs (LMNN with
/// k target neighbours: k + 1; the reference protocol, pylmnn's examples, takes the same
/// max); 1 without learning.
pub fn train_count(count: usize, ratio: f64, min_train: usize) -> usize {
    let min_train = min_train.max(1);
    if count <= min_train {
        count
    } else {
        ceil_part(ratio, count).max(min_train).min(count - 1)
    }
}

/// Stratified train/test split (PAPER.md §5): for each class, [`train_count`] of its
/// members go to training, the rest to testing. One ChaCha8Rng seeded with `seed` shuffles
/// each class's members (taken in ascending index order), classes visited in ascending class
/// index; the first `train_count` shuffled members are the training part. The result depends
/// only on (labels, train_ratio, min_train, seed).
/// Errors: ratio not in (0, 1), no labels, no test shape at all (every class too small).
pub fn stratified_split(
    labels: &[usize],
    train_ratio: f64,
    min_train: usize,
    seed: u64,
) -> Result<Split, EvalError> {
    check_ratio("train_ratio", train_ratio)?;
    if labels.is_empty() {
        return Err(EvalError::NoLabels);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut split = Split {
        train: Vec::new(),
        test: Vec::new(),
    };
    for (_, mut members) in by_class(0..labels.len(), labels) {
        let train = train_count(members.len(), train_ratio, min_train);
        members.shuffle(&mut rng);
        split.train.extend_from_slice(&members[..train]);
        split.test.extend_from_slice(&members[train..]);
    }
    if split.test.is_empty() {
        return Err(EvalError::NoTestShapes { min_train });
    }
    split.train.sort_unstable();
    split.test.sort_unstable();
    Ok(split)
}

/// Validation split of a training part (PAPER.md §4–5: 25 % of the training part): for each
/// class with m shapes in `train`, min(ceil(ratio · m), m − 1) go to `test` (the validation
/// part) and the rest stay in `train`, so every class keeps at least one training shape (a
/// class with m = 1 contributes no validation shape). Same shuffling scheme as
/// [`stratified_split`] (members in ascending index order, classes ascending, one ChaCha8Rng
/// from `seed`; the first m − v shuffled members stay in training). Indices are global.
/// Errors: ratio not in (0, 1), an index out of range or repeated, an empty validation part.
pub fn validation_split(
    train: &[usize],
    labels: &[usize],
    ratio: f64,
    seed: u64,
) -> Result<Split, EvalError> {
    check_ratio("validation ratio", ratio)?;
    let mut sorted = train.to_vec();
    sorted.sort_unstable();
    for w in sorted.windows(2) {
        if w[0] == w[1] {
            return Err(EvalError::DuplicateIndex { index: w[0] });
        }
    }
    if let Some(&index) = sorted.iter().find(|&&i| i >= labels.len()) {
        return Err(EvalError::IndexOutOfRange {
            index,
            len: labels.len(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut split = Split {
        train: Vec::new(),
        test: Vec::new(),
    };
    for (_, mut members) in by_class(sorted.into_iter(), labels) {
        let m = members.len();
        let validation = ceil_part(ratio, m).min(m - 1);
        members.shuffle(&mut rng);
        split.train.extend_from_slice(&members[..m - validation]);
        split.test.extend_from_slice(&members[m - validation..]);
    }
    if split.test.is_empty() {
        return Err(EvalError::EmptyValidation);
    }
    split.train.sort_unstable();
    split.test.sort_unstable();
    Ok(split)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 3 classes of 10, 5 and 7 shapes, interleaved.
    fn labels() -> Vec<usize> {
        let mut l = Vec::new();
        for i in 0..22 {
            l.push(if i < 15 { i % 3 % 2 } else { 2 });
        }
        // counts: class 0 → i%3 ∈ {0, 2} among 0..15 = 10, class 1 → 5, class 2 → 7.
        l
    }

    fn count(idx: &[usize], labels: &[usize], c: usize) -> usize {
        idx.iter().filter(|&&i| labels[i] == c).count()
    }

    #[test]
    fn stratified_split_properties() {
        let l = labels();
        assert_eq!((count(&(0..22).collect::<Vec<_>>(), &l, 0)), 10);
        let s = stratified_split(&l, 0.4, 1, 7).unwrap();
        // ceil(0.4 · 10) = 4, ceil(0.4 · 5) = 2, ceil(0.4 · 7) = ceil(2.8) = 3.
        assert_eq!(count(&s.train, &l, 0), 4);
        assert_eq!(count(&s.train, &l, 1), 2);
        assert_eq!(count(&s.train, &l, 2), 3);
        assert_eq!(s.train.len() + s.test.len(), 22);
        let mut all: Vec<usize> = s.train.iter().chain(&s.test).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..22).collect::<Vec<_>>());
        assert!(s.train.windows(2).all(|w| w[0] < w[1]));
        assert!(s.test.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(stratified_split(&l, 0.4, 1, 7).unwrap(), s);
        assert_ne!(stratified_split(&l, 0.4, 1, 8).unwrap(), s);
        // 0.7 · 10 is 7.000000000000001 in floating point: still 7.
        assert_eq!(
            count(&stratified_split(&l, 0.7, 1, 1).unwrap().train, &l, 0),
            7
        );
    }

    #[test]
    fn stratified_split_errors() {
        let l = labels();
        for r in [0.0, 1.0, -0.5, f64::NAN] {
            assert!(matches!(
                stratified_split(&l, r, 1, 0),
                Err(EvalError::InvalidRatio { .. })
            ));
        }
        let e = stratified_split(&[0, 0, 1, 1, 1], 0.4, 3, 0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no class is large enough to keep a test shape after 3 training shapes"
        );
        assert_eq!(stratified_split(&[], 0.4, 1, 0), Err(EvalError::NoLabels));
    }

    #[test]
    fn small_classes_take_what_learning_needs() {
        // The reference protocol: max(⌈0.4·n⌉, k + 1), a test shape kept where possible.
        assert_eq!(train_count(20, 0.4, 3), 8);
        assert_eq!(train_count(5, 0.4, 3), 3); // ⌈2⌉ = 2 < k + 1
        assert_eq!(train_count(4, 0.4, 3), 3);
        assert_eq!(train_count(3, 0.4, 3), 3); // too small: wholly training
        assert_eq!(train_count(2, 0.4, 3), 2);
        assert_eq!(train_count(2, 0.9, 1), 1); // capped at n − 1
        assert_eq!(train_count(1, 0.4, 1), 1);
        // Classes of 12, 5, 3 and 2 shapes with k = 2.
        let l: Vec<usize> = (0..22).map(|i| [0, 0, 1, 0, 2, 0, 1, 3][i % 8]).collect();
        let counts: Vec<usize> = (0..4)
            .map(|c| l.iter().filter(|&&x| x == c).count())
            .collect();
        let s = stratified_split(&l, 0.4, 3, 5).unwrap();
        for (c, &n) in counts.iter().enumerate() {
            assert_eq!(
                count(&s.train, &l, c),
                train_count(n, 0.4, 3),
                "class {c} of {n}"
            );
        }
        assert!(counts.iter().any(|&n| n <= 3), "{counts:?}");
    }

    #[test]
    fn validation_split_properties() {
        let l = labels();
        let s = stratified_split(&l, 0.6, 1, 3).unwrap();
        let v = validation_split(&s.train, &l, 0.25, 3).unwrap();
        // Training counts 6, 3, 5 → validation ceil(1.5) = 2, ceil(0.75) = 1, ceil(1.25) = 2.
        assert_eq!(count(&v.test, &l, 0), 2);
        assert_eq!(count(&v.test, &l, 1), 1);
        assert_eq!(count(&v.test, &l, 2), 2);
        let mut all: Vec<usize> = v.train.iter().chain(&v.test).copied().collect();
        all.sort_unstable();
        assert_eq!(all, s.train);
        assert_eq!(validation_split(&s.train, &l, 0.25, 3).unwrap(), v);
        // A class with a single training shape keeps it.
        let v = validation_split(&[0, 1, 3, 4], &[0, 1, 9, 0, 0], 0.25, 0).unwrap();
        assert_eq!(v.test.len(), 1);
        assert!(v.train.contains(&1));
        assert_eq!(
            validation_split(&[0, 1], &[0, 1], 0.25, 0),
            Err(EvalError::EmptyValidation)
        );
        assert_eq!(
            validation_split(&[0, 7], &[0, 0], 0.25, 0),
            Err(EvalError::IndexOutOfRange { index: 7, len: 2 })
        );
        assert_eq!(
            validation_split(&[1, 1], &[0, 0], 0.25, 0),
            Err(EvalError::DuplicateIndex { index: 1 })
        );
    }
}

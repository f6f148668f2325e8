//! One hyperparameter trial on a validation split (PAPER.md §4: the parameters are chosen on a
//! validation part = 25 % of the training part): fit on the rest of the training part, score
//! on the validation part.
use serde::{Deserialize, Serialize};

use super::{metrics, Split};
use crate::learn::{self, LmnnParams};
use crate::linalg::Matrix;

/// Weight of the validation mAP in the trial score; it only separates trials with the same
/// validation accuracy (accuracy on a few dozen shapes is coarse and often tied).
pub const MAP_WEIGHT: f64 = 0.1;

/// The parameters of one trial. `lmnn = None` evaluates kNN in the input space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialParams {
    pub lmnn: Option<LmnnParams>,
    pub knn: usize,
}

/// What a trial measured on the validation part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialScore {
    /// kNN accuracy of the validation shapes against the fitting shapes.
    pub accuracy: f64,
    /// mAP among the validation shapes (in the learned space); `None` when no validation
    /// class has two shapes (mAP is undefined; it then adds nothing to the score).
    pub map: Option<f64>,
    /// accuracy + MAP_WEIGHT · map: what the search maximises.
    pub score: f64,
}

/// Runs one trial: `split.train` (global row indices of `x`) fits, `split.test` validates.
/// Errors (as text): invalid LMNN parameters for these classes, kNN k above the fitting rows.
pub fn run_trial(
    x: &Matrix,
    labels: &[usize],
    split: &Split,
    p: &TrialParams,
) -> Result<TrialScore, String> {
    let xt = x.select_rows(&split.train);
    let yt: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let xv = x.select_rows(&split.test);
    let yv: Vec<usize> = split.test.iter().map(|&i| labels[i]).collect();
    let (zt, zv) = match &p.lmnn {
        Some(lp) => {
            let model = lp.fit(&xt, &yt).map_err(|e| e.to_string())?;
            (model.transform(&xt), model.transform(&xv))
        }
        None => (xt, xv),
    };
    let pred = learn::knn_classify(&zt, &yt, &zv, p.knn).map_err(|e| e.to_string())?;
    let accuracy = learn::accuracy(&pred, &yv);
    // mAP needs a class with two validation shapes; without one it contributes nothing.
    let map = metrics::retrieval_metrics(&zv, &yv).ok().map(|m| m.map);
    Ok(TrialScore {
        accuracy,
        map,
        score: accuracy + MAP_WEIGHT * map.unwrap_or(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_scores_the_validation_part_only() {
        // Two classes on a line; the validation shapes sit next to their own class.
        let x = Matrix::from_rows(&[
            vec![0.0, 5.0],
            vec![0.1, -5.0],
            vec![0.2, 1.0],
            vec![1.0, 4.0],
            vec![1.1, -4.0],
            vec![1.2, 0.0],
            vec![0.05, 0.0],
            vec![1.05, 0.5],
        ])
        .unwrap();
        let labels = [0, 0, 0, 1, 1, 1, 0, 1];
        let split = Split {
            train: vec![0, 1, 2, 3, 4, 5],
            test: vec![6, 7],
        };
        // Euclidean 1-NN: row 6 (0.05, 0) is nearest to row 2 (0.2, 1) → 0 ✓; row 7
        // (1.05, 0.5) nearest row 5 (1.2, 0) → 1 ✓.
        let p = TrialParams { lmnn: None, knn: 1 };
        let s = run_trial(&x, &labels, &split, &p).unwrap();
        assert_eq!(s.accuracy, 1.0);
        // One validation shape per class: mAP is undefined and counts 0.
        assert_eq!(s.map, None);
        assert_eq!(s.score, 1.0);
        // knn = 7 exceeds the 6 fitting rows.
        let bad = TrialParams { lmnn: None, knn: 7 };
        assert!(run_trial(&x, &labels, &split, &bad)
            .unwrap_err()
            .contains("exceeds"));
        // LMNN learns that column 0 carries the class: 1-NN in the learned space stays right.
        let lp = LmnnParams {
            k: 1,
            outdim: 2,
            max_iter: 50,
            ..LmnnParams::default()
        };
        let s = run_trial(
            &x,
            &labels,
            &split,
            &TrialParams {
                lmnn: Some(lp),
                knn: 1,
            },
        )
        .unwrap();
        assert_eq!(s.accuracy, 1.0);
    }
}

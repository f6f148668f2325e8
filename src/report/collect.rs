//! Gathers a build report's data from the engine after a build: every value is loaded from
//! the build's cached artifacts (descriptor matrix, baseline and per-split metrics, the
//! first split's LMNN model), so a report of a warm build computes nothing new. Thumbnails
//! are drawn by the engine's thumbnail stage and passed in.
use super::gallery::{Gallery, Misclassified, Neighbour, QueryRow};
use super::{AblationRow, ReportData};
use crate::engine::build::{BuildError, Engine};
use crate::engine::config::{LearnMethod, LoadedPipeline};
use crate::engine::queries as q;
use crate::engine::Summary;
use crate::linalg::Matrix;

/// The report data of the build `summary` that `eng` has just run for `lp`, with a gallery
/// when `thumbnails` (PNG bytes per shape, model-id order) are given.
pub fn build_report_data(
    eng: &Engine,
    lp: &LoadedPipeline,
    summary: &Summary,
    thumbnails: Option<Vec<Vec<u8>>>,
) -> Result<ReportData, BuildError> {
    let none = || BuildError::Dataset("no dataset was built".into());
    let (ds, dsi) = (
        eng.last_dataset().ok_or_else(none)?,
        eng.dataset_input().ok_or_else(none)?,
    );
    let db = eng.db();
    let stage = BuildError::Stage;
    let m = q::descriptor_matrix(db, dsi).map_err(stage)?;
    let baseline = q::load_baseline(db, dsi).map_err(stage)?;
    let k = ds.class_names.len();
    let mut confusion = vec![vec![0usize; k]; k];
    let mut curves = Vec::new();
    let splits = (0..lp.pipeline.eval.splits as u32)
        .map(|s| q::load_split_metrics(db, dsi, s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(stage)?;
    let first = splits.first().ok_or_else(none)?;
    for a in &splits {
        for (&t, &p) in a.test.iter().zip(&a.predictions) {
            if let (Some(&c), true) = (ds.labels.get(t), p < k) {
                if c < k {
                    confusion[c][p] += 1;
                }
            }
        }
        curves.push(a.pr_curve.clone());
    }
    let embedded = match lp.pipeline.learn.method {
        LearnMethod::Lmnn => Some(
            q::load_lmnn(db, dsi, 0)
                .map_err(stage)?
                .model
                .transform(&m.x),
        ),
        LearnMethod::None => None,
    };
    let gallery = thumbnails.map(|t| {
        let space = embedded.as_ref().unwrap_or(&*m.x);
        gallery_data(space, &ds.labels, &first.test, &first.predictions, k, t)
    });
    Ok(ReportData {
        title: format!("csd report: {}", summary.pipeline),
        summary: summary.clone(),
        class_names: ds.class_names.clone(),
        labels: ds.labels.clone(),
        shape_names: ds
            .files
            .iter()
            .map(|f| {
                f.file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default()
            })
            .collect(),
        baseline_pr: baseline.pr_curve.clone(),
        learned_pr: mean_curve(&curves),
        descriptors: (*m.x).clone(),
        embedded,
        confusion,
        ablation: summary
            .ablation
            .iter()
            .flatten()
            .map(|r| AblationRow {
                name: match r.learning.as_str() {
                    "none" => r.descriptor.to_uppercase(),
                    l => format!("{} + {}", r.descriptor.to_uppercase(), l.to_uppercase()),
                },
                baseline_nn: r.all_shapes_nn,
                learned_accuracy: r.accuracy,
            })
            .collect(),
        gallery,
    })
}

/// Training shapes shown beside a misclassified test shape, and results per gallery query.
pub const MISCLASSIFIED_NEIGHBOURS: usize = 3;
pub const QUERY_RESULTS: usize = 5;
/// Gallery queries: the first test shape of up to this many classes, spread over the classes.
pub const QUERIES: usize = 4;

/// The `k` rows of `among` nearest to row `from` of `space` (Euclidean; `from` itself left
/// out), nearest first, equal distances by the smaller index (the metrics' convention).
pub fn nearest(space: &Matrix, from: usize, among: &[usize], k: usize) -> Vec<Neighbour> {
    let a = space.row(from);
    let mut d: Vec<Neighbour> = among
        .iter()
        .filter(|&&j| j != from)
        .map(|&j| Neighbour {
            shape: j,
            distance: a
                .iter()
                .zip(space.row(j))
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt(),
        })
        .collect();
    d.sort_by(|x, y| {
        x.distance
            .total_cmp(&y.distance)
            .then(x.shape.cmp(&y.shape))
    });
    d.truncate(k);
    d
}

/// The gallery of one split in `space` (rows = shapes): the first shape of each of `classes`
/// classes; each misclassified test shape (`predictions[i]` is test shape `test[i]`'s class)
/// with its nearest training shapes (the split's other shapes); and [`QUERIES`] test shapes
/// with their nearest other test shapes, as the learned retrieval metrics rank them.
pub fn gallery_data(
    space: &Matrix,
    labels: &[usize],
    test: &[usize],
    predictions: &[usize],
    classes: usize,
    thumbnails: Vec<Vec<u8>>,
) -> Gallery {
    let n = labels.len().min(space.rows);
    let examples = (0..classes)
        .filter_map(|c| (0..n).find(|&i| labels[i] == c))
        .collect();
    // Test shapes with their predictions, those out of range left out as pairs.
    let tested: Vec<(usize, usize)> = test
        .iter()
        .zip(predictions)
        .filter(|(&t, _)| t < n)
        .map(|(&t, &p)| (t, p))
        .collect();
    let test: Vec<usize> = tested.iter().map(|&(t, _)| t).collect();
    let mut is_test = vec![false; n];
    test.iter().for_each(|&t| is_test[t] = true);
    let train: Vec<usize> = (0..n).filter(|&i| !is_test[i]).collect();
    let misclassified = tested
        .iter()
        .filter(|(t, p)| labels[*t] != *p)
        .map(|&(t, p)| Misclassified {
            shape: t,
            predicted: p,
            nearest: nearest(space, t, &train, MISCLASSIFIED_NEIGHBOURS),
        })
        .collect();
    let step = classes.div_ceil(QUERIES).max(1);
    let queries = (0..classes)
        .step_by(step)
        .filter_map(|c| test.iter().copied().find(|&t| labels[t] == c))
        .map(|t| QueryRow {
            shape: t,
            results: nearest(space, t, &test, QUERY_RESULTS),
        })
        .collect();
    Gallery {
        thumbnails,
        split: 0,
        examples,
        misclassified,
        queries,
    }
}

/// Pointwise mean of curves sampled at the same recall levels (the splits' 11-point
/// interpolated curves); a curve of another length is left out of the mean.
pub fn mean_curve(curves: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    let Some(first) = curves.first() else {
        return Vec::new();
    };
    let same: Vec<&Vec<(f64, f64)>> = curves.iter().filter(|c| c.len() == first.len()).collect();
    let n = same.len() as f64;
    (0..first.len())
        .map(|j| {
            let r = same.iter().map(|c| c[j].0).sum::<f64>() / n;
            let p = same.iter().map(|c| c[j].1).sum::<f64>() / n;
            (r, p)
        })
        .collect()
}

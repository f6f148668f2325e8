//! Gathers a build report's data from the engine after a build: every value is loaded from
//! the build's cached artifacts (descriptor matrix, baseline and per-split metrics, the
//! first split's LMNN model), so a report of a warm build computes nothing new.
use super::{AblationRow, ReportData};
use crate::engine::build::{BuildError, Engine};
use crate::engine::config::{LearnMethod, LoadedPipeline};
use crate::engine::queries as q;
use crate::engine::Summary;

/// The report data of the build `summary` that `eng` has just run for `lp`.
pub fn build_report_data(
    eng: &Engine,
    lp: &LoadedPipeline,
    summary: &Summary,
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
    for s in 0..lp.pipeline.eval.splits as u32 {
        let a = q::load_split_metrics(db, dsi, s).map_err(stage)?;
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
    })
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

//! The dataset stages as salsa tracked functions: descriptor matrices, baseline metrics,
//! splits, hyperparameter search, LMNN, the query database, split metrics.
use super::artifacts::*;
use super::config::{Descriptor, EvalCfg, LearnMethod, Tunable};
use super::db::*;
use super::key::Key;
use super::shape_stages::*;
use super::version;
use crate::descriptors;
use crate::eval::tuning::{self, TrialParams, TrialScore};
use crate::eval::{self, Split};
use crate::learn::search::{best_trial, BayesOpt, IntBox};
use crate::learn::{self, LmnnParams};
use crate::linalg::{Matrix, Rows};
use std::sync::Arc;

// Every dataset stage is evaluated for a [`View`]: a descriptor combination and whether LMNN
// is learned. The pipeline's own result is the main view (`pooling.combine`, `learn.method`);
// `learn.ablation` adds the views of Table 3 (WKS, siHKS, CSD, each without and with LMNN),
// which share the per-shape artifacts and the per-descriptor pooled matrices.

/// The pipeline's own view: `pooling.combine` with `learn.method`.
pub fn main_view(db: &dyn Db, ds: DatasetInput) -> View<'_> {
    View::new(
        db,
        ds.combine(db).clone(),
        ds.learn(db).method == LearnMethod::Lmnn,
    )
}

/// Search settings (PAPER.md §4–5 and the issue): 25 % of each training split validates,
/// 12 trials of Bayesian optimisation over k, knn ∈ 1..=15, outdim ∈ 2..=d, max_iter ∈ 10..=200.
pub mod search_space {
    pub const VALIDATION_RATIO: f64 = 0.25;
    pub const TRIALS: usize = 12;
    pub const K_MAX: usize = 15;
    pub const KNN_MAX: usize = 15;
    pub const OUTDIM_MIN: usize = 2;
    pub const MAX_ITER: (usize, usize) = (10, 200);
}

fn labels_key(db: &dyn Db, ds: DatasetInput) -> Key {
    Key::derive("labels", 1, ds.labels(db), &[])
}

fn imported(db: &dyn Db, ds: DatasetInput, d: Descriptor) -> Option<ImportInput> {
    ds.imported(db)
        .iter()
        .copied()
        .find(|i| i.descriptor(db) == d)
}

/// Key of the n × dim matrix of one pooled descriptor: an imported CSV (stored as a "pooled"
/// artifact) or the pooled keys of every shape.
#[salsa::tracked(returns(clone))]
pub fn pooled_matrix_key(
    db: &dyn Db,
    ds: DatasetInput,
    which: DescriptorId<'_>,
) -> Result<Key, StageError> {
    let d = which.descriptor(db);
    if let Some(imp) = imported(db, ds, d) {
        let n = ds.labels(db).len();
        let key = Key::derive(
            "pooled",
            version::IMPORT,
            &("csv", d, n),
            &[imp.content(db)],
        );
        return ensure(db, "pooled", key, || compute_import(db, imp, n));
    }
    let settings = ds.settings(db);
    let keys: Vec<Key> = ds
        .shapes(db)
        .iter()
        .map(|&shape| pooled_key(db, settings, shape, d))
        .collect();
    Ok(Key::derive("matrix", 1, &d, &keys))
}

fn compute_import(db: &dyn Db, imp: ImportInput, n: usize) -> Result<Matrix, StageError> {
    let path = imp.path(db);
    let at = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| StageError::new(&at, "pooled", format!("cannot read: {e}")))?;
    if Key::of_bytes(&bytes) != imp.content(db) {
        return Err(StageError::new(
            &at,
            "pooled",
            "the file changed during the build; run it again",
        ));
    }
    let labels = imp.labels_file(db).display().to_string();
    super::import::parse_bytes(&bytes, &at, n, &labels).map_err(|e| {
        StageError::new(
            &at,
            "pooled",
            e.strip_prefix(&format!("{at}: ")).unwrap_or(&e),
        )
    })
}

/// The pooled matrix of one descriptor (rows in model-id order), as imported or from the
/// pooled artifact of every shape.
pub fn load_pooled_matrix(
    db: &dyn Db,
    ds: DatasetInput,
    d: Descriptor,
) -> Result<Arc<Matrix>, StageError> {
    if let Some(imp) = imported(db, ds, d) {
        return load_imported(db, ds, d, imp);
    }
    let settings = ds.settings(db);
    let uneven = || StageError::new("dataset", "pooled", "pooled descriptors differ in length");
    let mut m = Matrix {
        rows: 0,
        cols: 0,
        data: Vec::new(),
    };
    for &shape in ds.shapes(db) {
        let row = load_pooled(db, settings, shape, d)?;
        if m.rows == 0 {
            m.cols = row.len();
            m.data.reserve_exact(ds.shapes(db).len() * m.cols);
        } else if row.len() != m.cols {
            return Err(uneven());
        }
        m.data.extend_from_slice(&row);
        m.rows += 1;
    }
    Ok(Arc::new(m))
}

/// The pooled matrix of an imported descriptor (rows in model-id order).
fn load_imported(
    db: &dyn Db,
    ds: DatasetInput,
    d: Descriptor,
    imp: ImportInput,
) -> Result<Arc<Matrix>, StageError> {
    let key = pooled_matrix_key(db, ds, DescriptorId::new(db, d))?;
    let n = ds.labels(db).len();
    produce(db, "pooled", key, || compute_import(db, imp, n))
}

/// Key of a view's descriptor matrix: its combination and the pooled matrices' keys.
#[salsa::tracked(returns(clone))]
pub fn view_matrix_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Key, StageError> {
    let combine = view.combine(db).clone();
    let mut keys = Vec::new();
    for &d in &combine {
        keys.push(pooled_matrix_key(db, ds, DescriptorId::new(db, d))?);
    }
    Ok(Key::derive("matrix", 2, &combine, &keys))
}

/// A view's descriptor matrix: per shape, the pooled descriptors of the combination
/// concatenated and L2-normalised (PAPER.md §3).
#[salsa::tracked(returns(clone))]
pub fn view_matrix<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<DescriptorMatrix, StageError> {
    let key = view_matrix_key(db, ds, view)?;
    let combine = view.combine(db);
    // Imported descriptors come as whole matrices; the others are read shape by shape, so
    // the combined matrix is the only n-row copy this makes.
    let imports: Vec<Option<Arc<Matrix>>> = combine
        .iter()
        .map(|&d| {
            imported(db, ds, d)
                .map(|imp| load_imported(db, ds, d, imp))
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let (settings, shapes) = (ds.settings(db), ds.shapes(db));
    let n = ds.labels(db).len();
    if n == 0 {
        return Err(StageError::new(
            "dataset",
            "pooled",
            "no shapes in the dataset",
        ));
    }
    let uneven = || StageError::new("dataset", "pooled", "pooled descriptors differ in length");
    let mut widths: Vec<usize> = Vec::new();
    let mut data = Vec::new();
    for i in 0..n {
        let mut loaded = Vec::with_capacity(combine.len());
        for (&d, imp) in combine.iter().zip(&imports) {
            if imp.is_none() {
                let shape = *shapes.get(i).ok_or_else(uneven)?;
                loaded.push(load_pooled(db, settings, shape, d)?);
            }
        }
        let mut from_shape = loaded.iter();
        let slices: Vec<&[f64]> = imports
            .iter()
            .map(|imp| match imp {
                Some(m) => m.row(i),
                None => from_shape.next().map_or(&[][..], |v| v.as_slice()),
            })
            .collect();
        if i == 0 {
            widths = slices.iter().map(|s| s.len()).collect();
            data.reserve_exact(n * widths.iter().sum::<usize>());
        } else if slices.iter().map(|s| s.len()).ne(widths.iter().copied()) {
            return Err(uneven());
        }
        data.extend_from_slice(&descriptors::combine(&slices));
    }
    let x = Matrix {
        rows: n,
        cols: widths.iter().sum(),
        data,
    };
    Ok(DescriptorMatrix {
        key,
        x: Arc::new(x),
    })
}

/// Key of the main view's descriptor matrix.
pub fn matrix_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    view_matrix_key(db, ds, main_view(db, ds))
}

/// The main view's descriptor matrix.
pub fn descriptor_matrix(db: &dyn Db, ds: DatasetInput) -> Result<DescriptorMatrix, StageError> {
    view_matrix(db, ds, main_view(db, ds))
}

/// The combined descriptor of one shape (PAPER.md §3: concatenation, L2-normalised) for the
/// combination `combine`.
pub fn shape_descriptor(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    combine: &[Descriptor],
) -> Result<Vec<f64>, StageError> {
    let mut parts = Vec::new();
    for &d in combine {
        parts.push(load_pooled(db, settings, shape, d)?);
    }
    let slices: Vec<&[f64]> = parts.iter().map(|p| p.as_slice()).collect();
    Ok(descriptors::combine(&slices))
}

/// Retrieval metrics among all shapes of a view, no learning.
#[salsa::tracked(returns(clone))]
pub fn view_baseline_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Key, StageError> {
    let m = view_matrix_key(db, ds, view)?;
    let key = Key::derive(
        "metrics",
        version::METRICS,
        &"baseline",
        &[m, labels_key(db, ds)],
    );
    ensure(db, "metrics", key, || compute_baseline(db, ds, view))
}

pub fn load_view_baseline<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
) -> Result<Arc<MetricsArtifact>, StageError> {
    let key = view_baseline_key(db, ds, view)?;
    produce(db, "metrics", key, || compute_baseline(db, ds, view))
}

pub fn baseline_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    view_baseline_key(db, ds, main_view(db, ds))
}

pub fn load_baseline(db: &dyn Db, ds: DatasetInput) -> Result<Arc<MetricsArtifact>, StageError> {
    load_view_baseline(db, ds, main_view(db, ds))
}

fn compute_baseline(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
) -> Result<MetricsArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let labels = ds.labels(db);
    let err = |e: eval::EvalError| StageError::new("dataset", "metrics", e);
    // Streamed per query: no n×n matrix, so memory stays O(n) at 10⁴+ shapes.
    let (metrics, pr_curve) = eval::retrieval_evaluation(&m.x, labels, 11).map_err(err)?;
    Ok(MetricsArtifact {
        metrics,
        accuracy: None,
        euclidean_accuracy: None,
        pr_curve,
        predictions: Vec::new(),
        test: Vec::new(),
    })
}

/// Seed of split `s`: the pipeline seed plus the split index.
fn split_seed(ds_eval: &EvalCfg, s: u32) -> u64 {
    ds_eval.seed.wrapping_add(s as u64)
}

fn compute_split(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<Split, StageError> {
    let e = ds.eval(db);
    let min_train = ds.learn(db).min_train();
    eval::stratified_split(ds.labels(db), e.train_ratio, min_train, split_seed(e, s))
        .map_err(|x| StageError::new("dataset", "lmnn", x))
}

/// Whether a view's parameters are (partly) chosen by the search.
fn searches(db: &dyn Db, ds: DatasetInput, view: View<'_>) -> bool {
    let l = ds.learn(db);
    ds.eval(db).knn.is_auto()
        || (view.lmnn(db) && (l.k.is_auto() || l.outdim.is_auto() || l.max_iter.is_auto()))
}

/// The parameters the search and the final fit depend on (tunables as configured). The fit
/// does not read a fixed test-time knn (`with_knn = false`): changing it recomputes only the
/// metrics; a searched knn reaches the fit through the search key.
fn learn_params(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    with_knn: bool,
) -> serde_json::Value {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let mut v = serde_json::json!({
        "lmnn": view.lmnn(db),
        "k": l.k, "outdim": l.outdim, "max_iter": l.max_iter, "mu": l.mu,
        "train_ratio": e.train_ratio, "seed": split_seed(e, s),
    });
    if with_knn {
        v["knn"] = serde_json::json!(e.knn);
    }
    v
}

/// Key of split `s`'s search for `view`, `None` when every parameter is fixed.
#[salsa::tracked(returns(clone))]
pub fn search_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Option<Key>, StageError> {
    if !searches(db, ds, view) {
        return Ok(None);
    }
    let s = split.index(db);
    let m = view_matrix_key(db, ds, view)?;
    let params = (
        learn_params(db, ds, view, s, true),
        search_space::VALIDATION_RATIO,
        search_space::TRIALS,
        (search_space::K_MAX, search_space::KNN_MAX),
        (search_space::OUTDIM_MIN, search_space::MAX_ITER),
    );
    let key = Key::derive("search", version::SEARCH, &params, &[m, labels_key(db, ds)]);
    ensure(db, "search", key, || compute_search(db, ds, view, s)).map(Some)
}

pub fn load_search<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Option<Arc<SearchArtifact>>, StageError> {
    let Some(key) = search_key(db, ds, view, SplitId::new(db, s))? else {
        return Ok(None);
    };
    produce(db, "search", key, || compute_search(db, ds, view, s)).map(Some)
}

fn validation(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<(Split, Split), StageError> {
    let split = compute_split(db, ds, s)?;
    let seed = split_seed(ds.eval(db), s);
    let val = eval::validation_split(
        &split.train,
        ds.labels(db),
        search_space::VALIDATION_RATIO,
        seed,
    )
    .map_err(|e| StageError::new("dataset", "search", e))?;
    Ok((split, val))
}

/// The search box `[k, outdim, max_iter, knn]` of a view on a validation split: fixed
/// parameters are one-point ranges; k ≤ (smallest class of the fitting part) − 1 and knn ≤
/// that class's size, so every trial is valid; outdim never exceeds the dimension d.
fn search_box(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    val: &Split,
    d: usize,
) -> Result<IntBox, StageError> {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let labels = ds.labels(db);
    let mut counts = std::collections::BTreeMap::<usize, usize>::new();
    for &i in &val.train {
        *counts.entry(labels[i]).or_default() += 1;
    }
    let min_class = counts.values().copied().min().unwrap_or(0);
    let range = |t: Tunable, lo: usize, hi: usize| match t.fixed() {
        Some(v) => (v, v),
        None => (lo, hi.max(lo)),
    };
    let (k, outdim, max_iter) = if view.lmnn(db) {
        if l.k.is_auto() && min_class < 2 {
            return Err(StageError::new(
                "dataset",
                "search",
                "learn.k = \"auto\" needs 2 shapes per class in the fitting part of the validation split",
            ));
        }
        let o = range(l.outdim, search_space::OUTDIM_MIN.min(d), d);
        (
            range(l.k, 1, search_space::K_MAX.min(min_class.saturating_sub(1))),
            (o.0.min(d), o.1.min(d)),
            range(
                l.max_iter,
                search_space::MAX_ITER.0,
                search_space::MAX_ITER.1,
            ),
        )
    } else {
        ((0, 0), (0, 0), (0, 0))
    };
    let knn = range(e.knn, 1, search_space::KNN_MAX.min(min_class.max(1)));
    Ok(IntBox {
        lo: vec![k.0, outdim.0, max_iter.0, knn.0],
        hi: vec![k.1, outdim.1, max_iter.1, knn.1],
    })
}

fn compute_search(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<SearchArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let (_, val) = validation(db, ds, s)?;
    let space = search_box(db, ds, view, &val, m.x.cols)?;
    let bo = BayesOpt {
        trials: search_space::TRIALS,
        seed: split_seed(ds.eval(db), s),
        ..BayesOpt::default()
    };
    let mut trials = Vec::new();
    let history = bo.run(&space, |p| {
        let id = TrialPoint::new(db, p.to_vec());
        let key = trial_key(db, ds, view, SplitId::new(db, s), id)?;
        let score = produce(db, "trial", key, || compute_trial(db, ds, view, s, p))?;
        trials.push(TrialRecord {
            k: p[0],
            outdim: p[1],
            max_iter: p[2],
            knn: p[3],
            score: (*score).clone(),
            key,
        });
        Ok::<f64, StageError>(score.score)
    })?;
    let chosen = best_trial(&history)
        .ok_or_else(|| StageError::new("dataset", "search", "the search box is empty"))?;
    Ok(SearchArtifact {
        validation: val,
        trials,
        chosen,
    })
}

/// One trial of the search: fit on the validation split's fitting part, score on its
/// validation part.
#[salsa::tracked(returns(clone))]
pub fn trial_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
    point: TrialPoint<'db>,
) -> Result<Key, StageError> {
    let s = split.index(db);
    let m = view_matrix_key(db, ds, view)?;
    let (l, e) = (ds.learn(db), ds.eval(db));
    let params = (
        view.lmnn(db),
        point.point(db),
        l.mu,
        e.train_ratio,
        split_seed(e, s),
        search_space::VALIDATION_RATIO,
    );
    let key = Key::derive("trial", version::TRIAL, &params, &[m, labels_key(db, ds)]);
    let p = point.point(db).clone();
    ensure(db, "trial", key, || compute_trial(db, ds, view, s, &p))
}

fn compute_trial(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    p: &[usize],
) -> Result<TrialScore, StageError> {
    let m = view_matrix(db, ds, view)?;
    let (_, val) = validation(db, ds, s)?;
    let params = TrialParams {
        lmnn: view.lmnn(db).then(|| LmnnParams {
            k: p[0],
            outdim: p[1],
            max_iter: p[2],
            mu: ds.learn(db).mu,
            ..LmnnParams::default()
        }),
        knn: p[3],
    };
    tuning::run_trial(&m.x, ds.labels(db), &val, &params).map_err(|e| {
        StageError::new(
            "dataset",
            "trial",
            format!(
                "trial k={} outdim={} max_iter={} knn={}: {e}",
                p[0], p[1], p[2], p[3]
            ),
        )
    })
}

/// The LMNN parameters and test kNN k of a view on split `s`: the configured values, or
/// the search's choice for those that are "auto". outdim is clipped to the view's dimension
/// (the ablation's siHKS has 50 dimensions where CSD has 150).
fn chosen(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
    d: usize,
) -> Result<(LmnnParams, usize), StageError> {
    let (l, e) = (ds.learn(db), ds.eval(db));
    let best = load_search(db, ds, view, s)?.map(|a| a.best().clone());
    let pick = |t: Tunable, from: Option<usize>| t.fixed().or(from).unwrap_or(1);
    let params = LmnnParams {
        k: pick(l.k, best.as_ref().map(|b| b.k)),
        outdim: pick(l.outdim, best.as_ref().map(|b| b.outdim)).min(d),
        max_iter: pick(l.max_iter, best.as_ref().map(|b| b.max_iter)),
        mu: l.mu,
        ..LmnnParams::default()
    };
    Ok((params, pick(e.knn, best.as_ref().map(|b| b.knn))))
}

#[salsa::tracked(returns(clone))]
pub fn view_lmnn_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let s = split.index(db);
    let mut inputs = vec![view_matrix_key(db, ds, view)?, labels_key(db, ds)];
    inputs.extend(search_key(db, ds, view, split)?);
    let key = Key::derive(
        "lmnn",
        version::LMNN,
        &learn_params(db, ds, view, s, false),
        &inputs,
    );
    ensure(db, "lmnn", key, || compute_lmnn(db, ds, view, s))
}

pub fn load_view_lmnn<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Arc<LmnnArtifact>, StageError> {
    let key = view_lmnn_key(db, ds, view, SplitId::new(db, s))?;
    produce(db, "lmnn", key, || compute_lmnn(db, ds, view, s))
}

/// The main view's LMNN model key (the view learns even when `learn.method = "none"`, for
/// callers that ask for a model).
pub fn lmnn_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let view = View::new(db, ds.combine(db).clone(), true);
    view_lmnn_key(db, ds, view, split)
}

pub fn load_lmnn(db: &dyn Db, ds: DatasetInput, s: u32) -> Result<Arc<LmnnArtifact>, StageError> {
    let view = View::new(db, ds.combine(db).clone(), true);
    load_view_lmnn(db, ds, view, s)
}

pub fn database_key(db: &dyn Db, ds: DatasetInput) -> Result<Key, StageError> {
    let mut inputs = vec![matrix_key(db, ds)?];
    if ds.learn(db).method == LearnMethod::Lmnn {
        inputs.push(lmnn_key(db, ds, SplitId::new(db, 0))?);
    }
    Ok(Key::derive("database", version::DATABASE, &(), &inputs))
}

/// The query database, stored by the first query after a build (or loaded).
pub fn load_database(db: &dyn Db, ds: DatasetInput) -> Result<Arc<DatabaseArtifact>, StageError> {
    let key = database_key(db, ds)?;
    produce(db, "database", key, || {
        let m = descriptor_matrix(db, ds)?;
        let z = match ds.learn(db).method {
            LearnMethod::Lmnn => load_lmnn(db, ds, 0)?.model.transform(&m.x),
            LearnMethod::None => (*m.x).clone(),
        };
        Ok(DatabaseArtifact { z })
    })
}

fn compute_lmnn(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<LmnnArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let split = compute_split(db, ds, s)?;
    let labels = ds.labels(db);
    let x_train = m.x.select_rows(&split.train);
    let y_train: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let (params, _) = chosen(db, ds, view, s, m.x.cols)?;
    let model = params
        .fit(&x_train, &y_train)
        .map_err(|e| StageError::new("dataset", "lmnn", e))?;
    Ok(LmnnArtifact { split, model })
}

#[salsa::tracked(returns(clone))]
pub fn view_split_metrics_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    let m = view_matrix_key(db, ds, view)?;
    let e = ds.eval(db);
    let s = split.index(db);
    let learned = if view.lmnn(db) {
        view_lmnn_key(db, ds, view, split)?
    } else {
        Key::derive("identity", 1, &(e.train_ratio, split_seed(e, s)), &[])
    };
    let mut inputs = vec![learned, m, labels_key(db, ds)];
    inputs.extend(search_key(db, ds, view, split)?);
    let key = Key::derive("metrics", version::METRICS, &("split", e.knn), &inputs);
    ensure(db, "metrics", key, || {
        compute_split_metrics(db, ds, view, s)
    })
}

pub fn load_view_split_metrics<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    view: View<'db>,
    s: u32,
) -> Result<Arc<MetricsArtifact>, StageError> {
    let key = view_split_metrics_key(db, ds, view, SplitId::new(db, s))?;
    produce(db, "metrics", key, || {
        compute_split_metrics(db, ds, view, s)
    })
}

pub fn split_metrics_key<'db>(
    db: &'db dyn Db,
    ds: DatasetInput,
    split: SplitId<'db>,
) -> Result<Key, StageError> {
    view_split_metrics_key(db, ds, main_view(db, ds), split)
}

pub fn load_split_metrics(
    db: &dyn Db,
    ds: DatasetInput,
    s: u32,
) -> Result<Arc<MetricsArtifact>, StageError> {
    load_view_split_metrics(db, ds, main_view(db, ds), s)
}

fn compute_split_metrics(
    db: &dyn Db,
    ds: DatasetInput,
    view: View<'_>,
    s: u32,
) -> Result<MetricsArtifact, StageError> {
    let m = view_matrix(db, ds, view)?;
    let labels = ds.labels(db);
    let (_, knn) = chosen(db, ds, view, s, m.x.cols)?;
    let (split, embedded) = if view.lmnn(db) {
        let a = load_view_lmnn(db, ds, view, s)?;
        (a.split.clone(), Some(a.model.transform(&m.x)))
    } else {
        (compute_split(db, ds, s)?, None)
    };
    let y_train: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let y_test: Vec<usize> = split.test.iter().map(|&i| labels[i]).collect();
    let err = |e: learn::LearnError| StageError::new("dataset", "metrics", e);
    // The split's parts are read in place: no n-row copies besides the embedding.
    let parts = |x| -> Result<(Rows, Rows), StageError> {
        let bad = || StageError::new("dataset", "metrics", "split index out of range");
        Ok((
            Rows::select(x, &split.train).ok_or_else(bad)?,
            Rows::select(x, &split.test).ok_or_else(bad)?,
        ))
    };
    let (x_train, x_test) = parts(&m.x)?;
    let euclid = learn::knn_classify_rows(x_train, &y_train, x_test, knn).map_err(err)?;
    let (z_train, z_test) = match &embedded {
        Some(z) => parts(z)?,
        None => (x_train, x_test),
    };
    let predictions = match &embedded {
        Some(_) => learn::knn_classify_rows(z_train, &y_train, z_test, knn).map_err(err)?,
        // Without learning the embedding is the input space: the same kNN.
        None => euclid.clone(),
    };
    let accuracy = learn::accuracy(&predictions, &y_test);
    let everr = |e: eval::EvalError| StageError::new("dataset", "metrics", e);
    // Streamed per query (no n×n matrix): O(n) memory for large test sets.
    let (metrics, pr_curve) =
        eval::retrieval_evaluation_rows(z_test, &y_test, 11).map_err(everr)?;
    Ok(MetricsArtifact {
        metrics,
        accuracy: Some(accuracy),
        euclidean_accuracy: Some(learn::accuracy(&euclid, &y_test)),
        pr_curve,
        predictions,
        test: split.test.clone(),
    })
}

//! Self-contained HTML reports of a build and of a sweep (DESIGN.md "summary, report"): the
//! paper's result tables (Tables 1–3), precision–recall curves (Figs. 6–7), the shape space
//! before and after LMNN (Fig. 5) and a per-class confusion table.
//!
//! With thumbnails (`gallery`), a fifth section shows the shapes as pictures and hovering a
//! point of the shape-space plots shows its shape ([`gallery`]; CSS only).
//!
//! Output is one HTML5 document with inline SVG, inline PNG data URIs and an inline style
//! sheet: no scripts, no network, no fonts. Every string taken from the data is HTML-escaped. Rendering is pure and
//! deterministic (same data ⇒ same bytes). Inconsistent input (lengths that disagree, labels
//! out of range, non-finite values) never panics: what cannot be drawn is left out and listed
//! under "Data notes" in the document.
mod collect;
pub mod gallery;
mod html;
mod plots;
mod projection;

use std::fmt::Write as _;

use crate::engine::summary::{MeanStd, Summary};
use crate::linalg::Matrix;
use html::{escape, header, mean_std, num, row, secs, series_color, series_marker, swatch, Marker};
use plots::{Bars, Curve, ScatterPoint};

pub use collect::{build_report_data, gallery_data, mean_curve, nearest};
pub use gallery::{
    render_query_report, Gallery, Misclassified, Neighbour, QueryPage, QueryPageHit, QueryRow,
};
pub use plots::PlotError;
pub use projection::project_2d;

/// Everything the build report shows. Index conventions are 0-based; shapes are in model-id
/// order throughout (row i of `descriptors` and `embedded` is shape i).
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    pub title: String,
    pub summary: Summary,
    pub class_names: Vec<String>,
    /// Class index per shape (all shapes, model-id order).
    pub labels: Vec<usize>,
    /// File stem per shape.
    pub shape_names: Vec<String>,
    /// (recall, precision), no learning, all shapes.
    pub baseline_pr: Vec<(f64, f64)>,
    /// (recall, precision), mean over splits, test shapes, learned space.
    pub learned_pr: Vec<(f64, f64)>,
    /// Rows = shapes: the input descriptor matrix.
    pub descriptors: Matrix,
    /// Rows = shapes mapped by the first split's LMNN L (None without learning).
    pub embedded: Option<Matrix>,
    /// `[true class][predicted class]`, summed over the splits' test shapes.
    pub confusion: Vec<Vec<usize>>,
    /// Optional Table-3-like rows; may be empty.
    pub ablation: Vec<AblationRow>,
    /// The shapes as pictures (section 5 and the scatter plots' hover); `None` without
    /// thumbnails (e.g. a pipeline of imported descriptors).
    pub gallery: Option<Gallery>,
}

/// One row of the ablation table (the paper's Table 3): a descriptor variant (with or
/// without LMNN), the NN of all shapes without learning, and the variant's kNN accuracy.
#[derive(Debug, Clone, PartialEq)]
pub struct AblationRow {
    pub name: String,
    pub baseline_nn: f64,
    pub learned_accuracy: MeanStd,
}

/// A sweep: the swept keys and, per combination, the value of each key (same order as
/// `keys`) with that build's summary.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepData {
    pub keys: Vec<String>,
    pub runs: Vec<(Vec<String>, Summary)>,
}

/// Renders the build report: (1) metrics baseline vs learned (Tables 1–2), per-stage counts
/// and the ablation table (Table 3) when given; with a gallery, the shapes as pictures
/// ([`gallery::gallery_section`]); precision–recall curves (Figs. 6–7); the shape space
/// before and after LMNN, each projected with [`project_2d`] (Fig. 5); the confusion table
/// (rows true class, columns predicted) with per-class accuracy.
/// Returns one complete HTML5 document.
pub fn render_build_report(data: &ReportData) -> String {
    let mut notes: Vec<String> = Vec::new();
    let mut body = String::new();
    let s = &data.summary;
    if let Some(g) = &data.gallery {
        if g.thumbnails.len() != data.labels.len() {
            notes.push(format!(
                "{} thumbnails for {} shapes",
                g.thumbnails.len(),
                data.labels.len()
            ));
        }
        body.push_str(&gallery::sprite(&g.thumbnails));
    }
    let _ = writeln!(body, "<h1>{}</h1>", escape(&data.title));
    body.push_str(&summary_meta(s));

    // Sections are numbered in order; the gallery (with thumbnails) comes second, where
    // a first screen of the report shows it.
    let mut section = 0;
    let mut h2 = |title: &str| {
        section += 1;
        format!("<h2>{section}. {title}</h2>\n")
    };
    body.push_str(&h2("Retrieval and classification metrics"));
    body.push_str(&metrics_table(s));
    body.push_str(&stages_table(s));
    if !data.ablation.is_empty() {
        body.push_str(&ablation_table(&data.ablation));
    }

    if let Some(g) = &data.gallery {
        body.push_str(&h2("Shapes"));
        let names = gallery::Names {
            shapes: &data.shape_names,
            classes: &data.class_names,
            labels: &data.labels,
        };
        body.push_str(&gallery::gallery_section(g, &names));
    }

    body.push_str(&h2("Precision–recall"));
    body.push_str("<div class=\"figs\"><figure>\n");
    match plots::pr_plot(&data.baseline_pr, &data.learned_pr) {
        Ok(svg) => body.push_str(&svg),
        Err(e) => notes.push(e.to_string()),
    }
    let _ = writeln!(
        body,
        "<figcaption>Baseline: {} points, no learning, all shapes. Learned: {} points, test shapes \
         in the learned space, mean over the splits.</figcaption>\n</figure></div>",
        data.baseline_pr.len(),
        data.learned_pr.len()
    );
    if data.baseline_pr.is_empty() && data.learned_pr.is_empty() {
        notes.push("no precision–recall points were given".to_string());
    }

    body.push_str(&h2("Shape space before and after LMNN"));
    body.push_str(&shape_space(data, &mut notes));

    body.push_str(&h2("Confusion (test shapes, summed over the splits)"));
    body.push_str(&confusion_table(&data.confusion, &data.class_names));

    body.push_str(&lists(s, &notes));
    html::document(&data.title, &body)
}

/// Renders the sweep report: the runs table (one row per combination, main metrics as
/// mean ± std, the best mean of each column in bold) and, per swept key, either one plot per
/// main metric against the key's value (numeric keys; error bars ± std over the splits,
/// dashed baselines) or a grouped bar chart and table (non-numeric keys). Returns one
/// complete HTML5 document.
pub fn render_sweep_report(title: &str, sweep: &SweepData) -> String {
    let mut notes: Vec<String> = Vec::new();
    let mut body = String::new();
    let _ = writeln!(body, "<h1>{}</h1>", escape(title));
    let keys: Vec<String> = sweep.keys.iter().map(|k| escape(k)).collect();
    let _ = writeln!(
        body,
        "<p class=\"meta\">{} runs over {} swept key(s): {}. Metrics are the learned space's, on the \
         test shapes, mean ± std over the splits.</p>",
        sweep.runs.len(),
        keys.len(),
        keys.join(", ")
    );
    for (i, (values, _)) in sweep.runs.iter().enumerate() {
        if values.len() != sweep.keys.len() {
            notes.push(format!(
                "run {} has {} values for {} keys",
                i + 1,
                values.len(),
                sweep.keys.len()
            ));
        }
    }
    body.push_str("<h2>Runs</h2>\n");
    body.push_str(&runs_table(sweep));
    for (ki, key) in sweep.keys.iter().enumerate() {
        let _ = writeln!(body, "<h2>{}</h2>", escape(key));
        match numeric_values(sweep, ki) {
            Some(xs) => body.push_str(&numeric_key_section(sweep, ki, &xs, &mut notes)),
            None => body.push_str(&categorical_key_section(sweep, ki, &mut notes)),
        }
    }
    if !notes.is_empty() {
        body.push_str(&notes_list(&notes));
    }
    html::document(title, &body)
}

/// The main metrics of a sweep, in column order: name, learned value, baseline value.
type MetricFn = fn(&Summary) -> (MeanStd, f64);
const MAIN_METRICS: [(&str, MetricFn); 6] = [
    ("accuracy", |s| {
        (s.learned.accuracy, s.learned.euclidean_accuracy.mean)
    }),
    ("nn", |s| (s.learned.nn, s.baseline.nn)),
    ("ft", |s| (s.learned.ft, s.baseline.ft)),
    ("st", |s| (s.learned.st, s.baseline.st)),
    ("dcg", |s| (s.learned.dcg, s.baseline.dcg)),
    ("map", |s| (s.learned.map, s.baseline.map)),
];

fn summary_meta(s: &Summary) -> String {
    // Shapes per second only mean something when shapes were computed.
    let computed: usize = s.stages.0.values().map(|c| c.computed).sum();
    let rate = if computed > 0 {
        format!("{} shapes/s", secs(s.shapes_per_second))
    } else {
        "everything reused from the cache".to_string()
    };
    let mut out = format!(
        "<p class=\"meta\">pipeline <b>{}</b> · {} shapes · {} classes · meshes {} · labels {}<br>\
         learning: {} over {} split(s) · build {} s wall, {}</p>\n",
        escape(&s.pipeline),
        s.shapes,
        s.classes,
        escape(&s.dataset.meshes),
        escape(&s.dataset.labels),
        escape(&s.learned.method),
        s.learned.splits,
        secs(s.seconds),
        rate
    );
    if !s.overrides.is_empty() {
        let o: Vec<String> = s
            .overrides
            .iter()
            .map(|o| format!("<code>{}</code>", escape(o)))
            .collect();
        let _ = writeln!(out, "<p class=\"meta\">overrides: {}</p>", o.join(" "));
    }
    out
}

fn metrics_table(s: &Summary) -> String {
    let l = &s.learned;
    let b = &s.baseline;
    let mut out = String::from("<table class=\"metrics\">\n");
    out.push_str(&header(&[
        "metric".into(),
        "baseline (no learning, all shapes)".into(),
        format!(
            "learned ({}, test shapes, mean ± std over {} splits)",
            escape(&l.method),
            l.splits
        ),
    ]));
    out.push_str(&row(
        "kNN accuracy (input space on the same splits → learned)",
        &[mean_std(&l.euclidean_accuracy), mean_std(&l.accuracy)],
    ));
    let retrieval = [
        ("NN", b.nn, &l.nn),
        ("FT", b.ft, &l.ft),
        ("ST", b.st, &l.st),
        ("E-measure", b.em, &l.em),
        (
            "E-measure ceiling (a perfect ranking on the same set)",
            s.em_ceiling.baseline,
            &s.em_ceiling.learned,
        ),
        ("DCG", b.dcg, &l.dcg),
        ("mAP", b.map, &l.map),
    ];
    for (name, base, learned) in retrieval {
        out.push_str(&row(name, &[num(base), mean_std(learned)]));
    }
    out.push_str("</table>\n");
    if !l.per_split_accuracy.is_empty() {
        let v: Vec<String> = l.per_split_accuracy.iter().map(|a| num(*a)).collect();
        let _ = writeln!(
            out,
            "<p class=\"meta\">per-split accuracy (split order): {}</p>",
            v.join(", ")
        );
    }
    out
}

fn stages_table(s: &Summary) -> String {
    let mut out = String::from("<h3>Stages</h3>\n<table class=\"stages\">\n");
    out.push_str(&header(&[
        "stage".into(),
        "computed".into(),
        "reused".into(),
        "seconds".into(),
    ]));
    let (mut c, mut r, mut t) = (0usize, 0usize, 0.0f64);
    for (name, count) in s.stages.ordered() {
        out.push_str(&row(
            &escape(name),
            &[
                count.computed.to_string(),
                count.reused.to_string(),
                secs(count.seconds),
            ],
        ));
        c += count.computed;
        r += count.reused;
        t += count.seconds;
    }
    out.push_str(&row("total", &[c.to_string(), r.to_string(), secs(t)]));
    out.push_str("</table>\n<p class=\"meta\">seconds: compute time summed over the artifacts computed (all worker threads).</p>\n");
    out
}

fn ablation_table(rows: &[AblationRow]) -> String {
    let mut out = String::from("<h3>Ablation</h3>\n<table class=\"ablation\">\n");
    out.push_str(&header(&[
        "descriptor".into(),
        "NN, all shapes, no learning".into(),
        "kNN accuracy, test parts (mean ± std)".into(),
    ]));
    for r in rows {
        out.push_str(&row(
            &escape(&r.name),
            &[num(r.baseline_nn), mean_std(&r.learned_accuracy)],
        ));
    }
    out.push_str("</table>\n");
    out
}

/// Number of classes used for colours and tables: the names given, widened to cover every
/// label and confusion index seen.
fn class_count(data: &ReportData) -> usize {
    let from_conf = data
        .confusion
        .iter()
        .map(Vec::len)
        .chain([data.confusion.len()])
        .max()
        .unwrap_or(0);
    data.class_names.len().max(from_conf)
}

fn class_name(names: &[String], c: usize) -> String {
    names
        .get(c)
        .cloned()
        .unwrap_or_else(|| format!("class {}", c + 1))
}

fn shape_space(data: &ReportData, notes: &mut Vec<String>) -> String {
    let k = class_count(data);
    let n = data.labels.len();
    let out_of_range = data.labels.iter().filter(|&&c| c >= k).count();
    if out_of_range > 0 {
        notes.push(format!(
            "{out_of_range} shape label(s) are not below the class count {k}: drawn grey"
        ));
    }
    if data.shape_names.len() != n {
        notes.push(format!(
            "{} shape names for {n} labels",
            data.shape_names.len()
        ));
    }
    let tips: Vec<String> = (0..n)
        .map(|i| {
            let shape = data.shape_names.get(i).map_or("?", String::as_str);
            let class = data
                .labels
                .get(i)
                .map(|&c| class_name(&data.class_names, c))
                .unwrap_or_default();
            format!("{shape} ({class})")
        })
        .collect();
    let mut spaces = vec![("input descriptors (before LMNN)", &data.descriptors)];
    if let Some(e) = &data.embedded {
        spaces.push(("learned space (after LMNN, first split's L)", e));
    }
    let mut out = String::from("<div class=\"figs\">\n");
    for (title, m) in spaces {
        if m.rows != n {
            notes.push(format!(
                "{title}: {} rows for {n} shapes; the first {} are drawn",
                m.rows,
                m.rows.min(n)
            ));
        }
        let xy = project_2d(m);
        let dropped = xy
            .iter()
            .take(n)
            .filter(|p| !(p[0].is_finite() && p[1].is_finite()))
            .count();
        if dropped > 0 {
            notes.push(format!("{title}: {dropped} shape(s) could not be projected (non-finite values) and are not drawn"));
        }
        let pictured = |i: usize| {
            data.gallery
                .as_ref()
                .is_some_and(|g| g.thumbnails.get(i).is_some_and(|t| !t.is_empty()))
        };
        let points: Vec<ScatterPoint<'_>> = xy
            .iter()
            .zip(&data.labels)
            .zip(&tips)
            .enumerate()
            .map(|(i, ((p, &c), tip))| ScatterPoint {
                xy: *p,
                class: Some(c),
                tip,
                thumb: pictured(i).then_some(i),
            })
            .collect();
        let _ = writeln!(out, "<figure>");
        match plots::scatter_plot(title, &points, k) {
            Ok(svg) => out.push_str(&svg),
            Err(e) => notes.push(e.to_string()),
        }
        let _ = writeln!(
            out,
            "<figcaption>{} shapes, {}-dimensional, projected on their top two principal directions \
             (equal axis scales). Hover a point for its shape{}.</figcaption>\n</figure>",
            points.len(),
            m.cols,
            if data.gallery.is_some() { " and its picture" } else { "" }
        );
    }
    out.push_str("</div>\n");
    if data.embedded.is_none() {
        out.push_str("<p class=\"note\">No learned space: the build ran without learning.</p>\n");
    }
    out.push_str(&class_legend(data, k));
    out
}

fn class_legend(data: &ReportData, k: usize) -> String {
    let mut counts = vec![0usize; k];
    for &c in &data.labels {
        if let Some(x) = counts.get_mut(c) {
            *x += 1;
        }
    }
    let mut out = String::from("<div class=\"legend\">\n");
    for (c, count) in counts.iter().enumerate() {
        let name = escape(&class_name(&data.class_names, c));
        let _ = writeln!(
            out,
            "<span title=\"{name}\">{}{name} ({count})</span>",
            swatch(series_marker(c), series_color(c, k))
        );
    }
    if data.labels.iter().any(|&c| c >= k) {
        let _ = writeln!(
            out,
            "<span>{}unknown class</span>",
            swatch(Marker::Circle, html::GREY)
        );
    }
    out.push_str("</div>\n");
    out
}

/// Background of a confusion cell holding fraction `f` of its row (green on the diagonal,
/// red elsewhere; white for 0).
fn cell_bg(f: f64, diag: bool) -> String {
    let hue = if diag { 130.0 } else { 0.0 };
    html::hsl(hue, 0.6, 1.0 - 0.45 * f.clamp(0.0, 1.0)).hex()
}

fn confusion_table(conf: &[Vec<usize>], names: &[String]) -> String {
    let k = conf
        .iter()
        .map(Vec::len)
        .chain([conf.len(), names.len()])
        .max()
        .unwrap_or(0);
    if conf.is_empty() {
        return "<p class=\"note\">No confusion counts were given.</p>\n".to_string();
    }
    let get = |t: usize, p: usize| conf.get(t).and_then(|r| r.get(p)).copied().unwrap_or(0);
    let short = k > 10;
    let mut out =
        String::from("<table class=\"conf\">\n<tr><th class=\"l\">true \\ predicted</th>");
    for p in 0..k {
        let name = escape(&class_name(names, p));
        if short {
            let _ = write!(out, "<th title=\"{name}\">{}</th>", p + 1);
        } else {
            let _ = write!(out, "<th>{name}</th>");
        }
    }
    out.push_str("<th>shapes</th><th>accuracy</th></tr>\n");
    let (mut trace, mut total) = (0usize, 0usize);
    for t in 0..k {
        let row_total: usize = (0..k).map(|p| get(t, p)).sum();
        let name = escape(&class_name(names, t));
        if short {
            let _ = write!(out, "<tr><th class=\"l\">{} · {name}</th>", t + 1);
        } else {
            let _ = write!(out, "<tr><th class=\"l\">{name}</th>");
        }
        for p in 0..k {
            let v = get(t, p);
            let f = if row_total > 0 {
                v as f64 / row_total as f64
            } else {
                0.0
            };
            let class = if p == t { " class=\"diag\"" } else { "" };
            let text = if v == 0 && p != t {
                String::new()
            } else {
                v.to_string()
            };
            let _ = write!(
                out,
                "<td{class} style=\"background:{}\">{text}</td>",
                cell_bg(f, p == t)
            );
        }
        let acc = if row_total > 0 {
            num(get(t, t) as f64 / row_total as f64)
        } else {
            "–".to_string()
        };
        let _ = writeln!(out, "<td>{row_total}</td><td>{acc}</td></tr>");
        trace += get(t, t);
        total += row_total;
    }
    out.push_str("</table>\n");
    let overall = if total > 0 {
        num(trace as f64 / total as f64)
    } else {
        "–".to_string()
    };
    let _ = writeln!(
        out,
        "<p class=\"meta\">Rows: true class; columns: predicted class; the diagonal (outlined) is correct. \
         Overall accuracy {overall} ({trace} of {total}).</p>"
    );
    out
}

fn notes_list(notes: &[String]) -> String {
    let mut out = String::from("<h2>Data notes</h2>\n<ul class=\"note\">\n");
    for n in notes {
        let _ = writeln!(out, "<li>{}</li>", escape(n));
    }
    out.push_str("</ul>\n");
    out
}

fn lists(s: &Summary, notes: &[String]) -> String {
    let mut out = String::new();
    if !s.skipped.is_empty() {
        out.push_str("<h2>Skipped shapes</h2>\n<table class=\"skipped\">\n");
        out.push_str(&header(&["shape".into(), "stage".into(), "error".into()]));
        for k in &s.skipped {
            let _ = writeln!(
                out,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
                escape(&k.shape),
                escape(&k.stage),
                escape(&k.error)
            );
        }
        out.push_str("</table>\n");
    }
    if !s.notes.is_empty() {
        out.push_str("<h2>Build log</h2>\n<ul>\n");
        for n in &s.notes {
            let _ = writeln!(out, "<li>{}</li>", escape(n));
        }
        out.push_str("</ul>\n");
    }
    if !notes.is_empty() {
        out.push_str(&notes_list(notes));
    }
    out
}

fn run_value(values: &[String], ki: usize) -> &str {
    values.get(ki).map_or("", String::as_str)
}

fn runs_table(sweep: &SweepData) -> String {
    let mut head = vec!["run".to_string()];
    head.extend(sweep.keys.iter().map(|k| escape(k)));
    head.extend(MAIN_METRICS.iter().map(|(m, _)| m.to_string()));
    head.extend([
        "computed".to_string(),
        "reused".to_string(),
        "seconds".to_string(),
    ]);
    // Best mean per metric column (exact ties all bold).
    let best: Vec<f64> = MAIN_METRICS
        .iter()
        .map(|(_, f)| {
            sweep
                .runs
                .iter()
                .map(|(_, s)| f(s).0.mean)
                .filter(|x| x.is_finite())
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let mut out = String::from("<table class=\"runs\">\n");
    out.push_str(&header(&head));
    for (i, (values, s)) in sweep.runs.iter().enumerate() {
        let _ = write!(out, "<tr><th class=\"l\">{}</th>", i + 1);
        for ki in 0..sweep.keys.len() {
            let _ = write!(out, "<td>{}</td>", escape(run_value(values, ki)));
        }
        for ((_, f), b) in MAIN_METRICS.iter().zip(&best) {
            let m = f(s).0;
            let text = mean_std(&m);
            if m.mean == *b {
                let _ = write!(out, "<td><b>{text}</b></td>");
            } else {
                let _ = write!(out, "<td>{text}</td>");
            }
        }
        let computed: usize = s.stages.0.values().map(|c| c.computed).sum();
        let reused: usize = s.stages.0.values().map(|c| c.reused).sum();
        let _ = writeln!(
            out,
            "<td>{computed}</td><td>{reused}</td><td>{}</td></tr>",
            secs(s.seconds)
        );
    }
    out.push_str("</table>\n<p class=\"meta\">Bold: the best mean of each column. computed / reused: artifacts over all stages.</p>\n");
    out
}

/// The values of key `ki` as numbers, if every run's value parses as a finite f64.
fn numeric_values(sweep: &SweepData, ki: usize) -> Option<Vec<f64>> {
    if sweep.runs.is_empty() {
        return None;
    }
    sweep
        .runs
        .iter()
        .map(|(v, _)| {
            run_value(v, ki)
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
        })
        .collect()
}

/// Runs grouped by the values of every key but `ki`, in order of first appearance.
fn group_by_others(sweep: &SweepData, ki: usize) -> Vec<(Vec<String>, Vec<usize>)> {
    let mut groups: Vec<(Vec<String>, Vec<usize>)> = Vec::new();
    for (i, (values, _)) in sweep.runs.iter().enumerate() {
        let other: Vec<String> = (0..sweep.keys.len())
            .filter(|&j| j != ki)
            .map(|j| run_value(values, j).to_string())
            .collect();
        match groups.iter_mut().find(|(o, _)| *o == other) {
            Some((_, idx)) => idx.push(i),
            None => groups.push((other, vec![i])),
        }
    }
    groups
}

fn group_label(sweep: &SweepData, ki: usize, other: &[String]) -> String {
    let names: Vec<&String> = sweep
        .keys
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != ki)
        .map(|(_, k)| k)
        .collect();
    if names.is_empty() {
        return "learned".to_string();
    }
    names
        .iter()
        .zip(other)
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn numeric_key_section(
    sweep: &SweepData,
    ki: usize,
    xs: &[f64],
    notes: &mut Vec<String>,
) -> String {
    let key = &sweep.keys[ki];
    // Distinct values in increasing order, each labelled by the first spelling seen.
    let mut distinct: Vec<(f64, String)> = Vec::new();
    for (x, (values, _)) in xs.iter().zip(&sweep.runs) {
        if !distinct.iter().any(|d| d.0 == *x) {
            distinct.push((*x, run_value(values, ki).trim().to_string()));
        }
    }
    distinct.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lo, hi) = (
        distinct.first().map_or(1.0, |d| d.0),
        distinct.last().map_or(1.0, |d| d.0),
    );
    let log = distinct.len() >= 3 && lo > 0.0 && hi / lo >= 100.0;
    let pos = |x: f64| if log { x.log10() } else { x };
    let ticks: Vec<(f64, String)> = distinct.iter().map(|(x, s)| (pos(*x), s.clone())).collect();
    let x_desc = if log {
        format!("{key} (log scale)")
    } else {
        key.clone()
    };
    let groups = group_by_others(sweep, ki);
    let mut out = String::from("<div class=\"figs\">\n");
    for (metric, f) in MAIN_METRICS {
        let curves: Vec<Curve> = groups
            .iter()
            .enumerate()
            .map(|(g, (_, idx))| Curve {
                color: series_color(g, groups.len()),
                points: idx
                    .iter()
                    .map(|&i| {
                        (
                            pos(xs[i]),
                            f(&sweep.runs[i].1).0.mean,
                            f(&sweep.runs[i].1).0.std,
                        )
                    })
                    .collect(),
                baseline: idx
                    .iter()
                    .map(|&i| (pos(xs[i]), f(&sweep.runs[i].1).1))
                    .collect(),
            })
            .collect();
        let title = format!("{metric} vs {key}");
        out.push_str("<figure>\n");
        match plots::metric_plot(&title, &x_desc, metric, &ticks, &curves) {
            Ok(svg) => out.push_str(&svg),
            Err(e) => notes.push(e.to_string()),
        }
        out.push_str("</figure>\n");
    }
    out.push_str("</div>\n<div class=\"legend wide\">\n");
    for (g, (other, _)) in groups.iter().enumerate() {
        let _ = writeln!(
            out,
            "<span>{}{}</span>",
            swatch(Marker::Circle, series_color(g, groups.len())),
            escape(&group_label(sweep, ki, other))
        );
    }
    out.push_str(
        "</div>\n<p class=\"meta\">Solid line and dots: learned mean, error bars ± std over the splits. \
         Dashed line with crosses: baseline (accuracy: kNN in the input space on the same splits; \
         retrieval metrics: no learning, all shapes).</p>\n",
    );
    out
}

fn categorical_key_section(sweep: &SweepData, ki: usize, notes: &mut Vec<String>) -> String {
    let key = &sweep.keys[ki];
    let mut values: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, (v, _)) in sweep.runs.iter().enumerate() {
        let value = run_value(v, ki).to_string();
        match values.iter_mut().find(|(x, _)| *x == value) {
            Some((_, idx)) => idx.push(i),
            None => values.push((value, vec![i])),
        }
    }
    // Per value and metric: mean over its runs of the learned mean, and of the split std.
    let agg = |idx: &[usize], f: MetricFn| -> (f64, f64) {
        let n = idx.len().max(1) as f64;
        let m = idx.iter().map(|&i| f(&sweep.runs[i].1).0.mean).sum::<f64>() / n;
        let s = idx.iter().map(|&i| f(&sweep.runs[i].1).0.std).sum::<f64>() / n;
        (m, s)
    };
    let nv = values.len();
    let series: Vec<Bars> = values
        .iter()
        .enumerate()
        .map(|(v, (_, idx))| Bars {
            color: series_color(v, nv),
            values: MAIN_METRICS.iter().map(|(_, f)| agg(idx, *f)).collect(),
        })
        .collect();
    let groups: Vec<String> = MAIN_METRICS.iter().map(|(m, _)| m.to_string()).collect();
    let title = format!("main metrics by {key}");
    let mut out = String::from("<div class=\"figs\"><figure>\n");
    match plots::bar_plot(&title, "learned metric", &groups, &series) {
        Ok(svg) => out.push_str(&svg),
        Err(e) => notes.push(e.to_string()),
    }
    out.push_str("</figure></div>\n<div class=\"legend wide\">\n");
    for (v, (value, _)) in values.iter().enumerate() {
        let _ = writeln!(
            out,
            "<span>{}{}</span>",
            swatch(Marker::Square, series_color(v, nv)),
            escape(value)
        );
    }
    out.push_str("</div>\n<table class=\"grouped\">\n");
    let mut head = vec![escape(key), "runs".to_string()];
    head.extend(groups.iter().cloned());
    out.push_str(&header(&head));
    for (value, idx) in &values {
        let mut cells = vec![idx.len().to_string()];
        cells.extend(MAIN_METRICS.iter().map(|(_, f)| {
            let (m, s) = agg(idx, *f);
            mean_std(&MeanStd { mean: m, std: s })
        }));
        out.push_str(&row(&escape(value), &cells));
    }
    out.push_str(
        "</table>\n<p class=\"meta\">Bars and cells: learned mean ± std over the splits; where a value \
         has several runs (other keys vary), the mean of their means ± the mean of their stds.</p>\n",
    );
    out
}

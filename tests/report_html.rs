//! Build and sweep HTML reports from hand-made data: the four figure kinds are present, data
//! strings are escaped, output is deterministic, bad input does not panic, and the sweep report
//! has one plot per main metric for a numeric key.
use std::collections::BTreeMap;

use csd::engine::summary::{DatasetPaths, Learned, MeanStd, Skipped, StageCount, Stages, Summary};
use csd::eval::RetrievalMetrics;
use csd::linalg::Matrix;
use csd::report::{render_build_report, render_sweep_report, AblationRow, ReportData, SweepData};

fn ms(mean: f64, std: f64) -> MeanStd {
    MeanStd { mean, std }
}

fn summary(acc: f64, shapes: usize, classes: usize) -> Summary {
    let mut stages = BTreeMap::new();
    for (i, name) in [
        "mesh",
        "laplacian",
        "eigen",
        "wks",
        "sihks",
        "pooled",
        "lmnn",
        "metrics",
    ]
    .iter()
    .enumerate()
    {
        stages.insert(
            name.to_string(),
            StageCount {
                computed: i,
                reused: shapes - i,
                seconds: 0.25 * i as f64,
            },
        );
    }
    Summary {
        pipeline: "demo".to_string(),
        shapes,
        clouds: 0,
        classes,
        dataset: DatasetPaths {
            meshes: "data/meshes".to_string(),
            labels: "data/labels.cla".to_string(),
            descriptors: Default::default(),
        },
        stages: Stages(stages),
        baseline: RetrievalMetrics {
            nn: 0.5075,
            ft: 0.3692,
            st: 0.5669,
            em: 0.3135,
            dcg: 0.6407,
            map: 0.4123,
        },
        learned: Learned {
            method: "lmnn".to_string(),
            splits: 5,
            accuracy: ms(acc, 0.0123),
            nn: ms(0.9792, 0.01),
            ft: ms(0.9278, 0.02),
            st: ms(0.9868, 0.005),
            em: ms(0.2703, 0.003),
            dcg: ms(0.9760, 0.004),
            map: ms(0.9512, 0.006),
            euclidean_accuracy: ms(0.5111, 0.03),
            per_split_accuracy: vec![acc; 5],
            search: Vec::new(),
        },
        seconds: 12.5,
        shapes_per_second: 4.8,
        overrides: vec!["descriptors.wks.variance=5".to_string()],
        skipped: vec![Skipped {
            shape: "bad<1>".to_string(),
            stage: "mesh".to_string(),
            error: "line 3: x & y".to_string(),
        }],
        notes: vec!["repaired 2 degenerate faces in 7".to_string()],
        scale: 1.0,
        class_split: Vec::new(),
        em_ceiling: Default::default(),
        ablation: None,
    }
}

/// Deterministic pseudo-random numbers in [−1, 1) (a 64-bit LCG), for hand-made clusters.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// `classes` × `per_class` shapes: descriptors are class centres plus large noise (d = 10),
/// the embedding tight clusters (d = 4); a mostly diagonal confusion matrix.
fn data(classes: usize, per_class: usize, names: Vec<String>) -> ReportData {
    let mut rng = Lcg(7);
    let n = classes * per_class;
    let labels: Vec<usize> = (0..n).map(|i| i / per_class).collect();
    let centre: Vec<Vec<f64>> = (0..classes)
        .map(|_| (0..10).map(|_| 2.0 * rng.next()).collect())
        .collect();
    let desc: Vec<Vec<f64>> = labels
        .iter()
        .map(|&c| centre[c].iter().map(|v| v + 1.5 * rng.next()).collect())
        .collect();
    let emb: Vec<Vec<f64>> = labels
        .iter()
        .map(|&c| {
            (0..4)
                .map(|j| 6.0 * (c as f64 * (j as f64 + 1.3)).sin() + 0.4 * rng.next())
                .collect()
        })
        .collect();
    let confusion: Vec<Vec<usize>> = (0..classes)
        .map(|t| {
            (0..classes)
                .map(|p| {
                    if p == t {
                        8
                    } else if p == (t + 1) % classes {
                        2
                    } else {
                        0
                    }
                })
                .collect()
        })
        .collect();
    let pr = |a: f64, b: f64| {
        (0..=10)
            .map(|i| i as f64 / 10.0)
            .map(|r| (r, 1.0 - a * r.powf(b)))
            .collect()
    };
    ReportData {
        title: "Report <demo> & co".to_string(),
        summary: summary(0.9792, n, classes),
        class_names: names,
        labels,
        shape_names: (0..n).map(|i| format!("shape_{i:03}")).collect(),
        baseline_pr: pr(0.6, 0.8),
        learned_pr: pr(0.15, 3.0),
        descriptors: Matrix::from_rows(&desc).expect("rectangular"),
        embedded: Some(Matrix::from_rows(&emb).expect("rectangular")),
        confusion,
        ablation: vec![
            AblationRow {
                name: "siHKS".to_string(),
                baseline_nn: 0.62,
                learned_accuracy: ms(0.9258, 0.01),
            },
            AblationRow {
                name: "WKS".to_string(),
                baseline_nn: 0.3375,
                learned_accuracy: ms(0.7692, 0.02),
            },
        ],
        gallery: None,
    }
}

fn six_class_names() -> Vec<String> {
    ["cat", "dog", "horse", "<b>&\"x\"", "wolf", "centaur"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn count(hay: &str, needle: &str) -> usize {
    hay.matches(needle).count()
}

/// Open and close tags of the elements the reports use balance out.
fn assert_balanced(html: &str) {
    for tag in ["table", "figure", "svg", "tr", "div", "ul", "p", "g"] {
        let open = count(html, &format!("<{tag}>")) + count(html, &format!("<{tag} "));
        let close = count(html, &format!("</{tag}>"));
        assert_eq!(open, close, "<{tag}> opened {open} times, closed {close}");
    }
    assert!(html.starts_with("<!DOCTYPE html>\n<html lang=\"en\">"));
    assert!(html.contains("<meta charset=\"utf-8\">"));
    assert!(html.trim_end().ends_with("</html>"));
    for banned in ["<script", "http://", "https://", "@import", "<link"] {
        let hits = html
            .match_indices(banned)
            .filter(|(i, _)| !html[*i..].starts_with("http://www.w3.org/2000/svg"))
            .count();
        assert_eq!(hits, 0, "found {banned}");
    }
}

#[test]
fn build_report_has_the_four_figure_kinds() {
    let d = data(6, 10, six_class_names());
    let html = render_build_report(&d);
    assert_balanced(&html);
    // PR plot + shape space before and after = 3 plots.
    assert_eq!(count(&html, "<svg class=\"plot\""), 3);
    assert!(html.contains("aria-label=\"Precision–recall\""));
    assert!(html.contains("aria-label=\"input descriptors (before LMNN)\""));
    assert!(html.contains("aria-label=\"learned space (after LMNN, first split&#39;s L)\""));
    // Axis labels of every plot.
    for label in [
        "Recall",
        "Precision",
        "principal component 1",
        "principal component 2",
    ] {
        assert!(
            html.contains(&format!("{label}\n</text>")),
            "axis label {label}"
        );
    }
    // One hover title per shape and plot.
    assert_eq!(count(&html, "<title>shape_"), 2 * 60);
    assert!(html.contains("<title>shape_000 (cat)</title>"));
    // Metrics table: baseline and learned values of Tables 1–2.
    for cell in [
        "<th class=\"l\">NN</th><td>0.5075</td><td>0.9792 ± 0.0100</td>",
        "<th class=\"l\">mAP</th><td>0.4123</td>",
    ] {
        assert!(html.contains(cell), "metrics cell {cell}");
    }
    assert!(html.contains("<td>0.5111 ± 0.0300</td><td>0.9792 ± 0.0123</td>"));
    // Stages in dataflow order with a total row; ablation rows.
    let lap = html
        .find("<th class=\"l\">laplacian</th><td>1</td><td>59</td><td>0.250</td>")
        .expect("laplacian row");
    let lmnn = html.find("<th class=\"l\">lmnn</th>").expect("lmnn row");
    assert!(lap < lmnn);
    assert!(html.contains("<th class=\"l\">total</th><td>28</td>"));
    assert!(html.contains("<th class=\"l\">WKS</th><td>0.3375</td><td>0.7692 ± 0.0200</td>"));
    // Confusion: k diagonal cells, per-class accuracy 8/10, overall 48 of 60.
    assert_eq!(count(&html, "class=\"diag\""), 6);
    assert_eq!(count(&html, "<td>10</td><td>0.8000</td></tr>"), 6);
    assert!(html.contains("Overall accuracy 0.8000 (48 of 60)"));
    // Legend: every class with its count.
    for name in ["cat", "dog", "horse", "wolf", "centaur"] {
        assert!(
            html.contains(&format!("{name} (10)</span>")),
            "legend {name}"
        );
    }
    assert_eq!(count(&html, "<svg class=\"swatch\""), 6);
    // Lists from the summary, escaped.
    assert!(html.contains("<td class=\"l\">bad&lt;1&gt;</td>"));
    assert!(html.contains("line 3: x &amp; y"));
    assert!(
        !html.contains("Data notes"),
        "consistent input leaves no data notes"
    );
}

#[test]
fn build_report_escapes_data_strings() {
    let mut d = data(6, 10, six_class_names());
    d.shape_names[3] = "<script>alert(1)</script>".to_string();
    let html = render_build_report(&d);
    assert!(!html.contains("<b>&\"x\""));
    assert!(!html.contains("<script>"));
    assert!(html.contains("&lt;b&gt;&amp;&quot;x&quot; (10)</span>"));
    assert!(html.contains("<th>&lt;b&gt;&amp;&quot;x&quot;</th>"));
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt; (cat)</title>"));
    assert!(html.contains("<title>Report &lt;demo&gt; &amp; co</title>"));
    assert!(html.contains("<h1>Report &lt;demo&gt; &amp; co</h1>"));
    assert_balanced(&html);
}

#[test]
fn build_report_is_deterministic() {
    let d = data(6, 10, six_class_names());
    let a = render_build_report(&d);
    let b = render_build_report(&d.clone());
    assert_eq!(a, b);
    // And it depends on the data.
    let mut e = d.clone();
    e.labels[0] = 1;
    assert_ne!(a, render_build_report(&e));
}

#[test]
fn forty_classes_get_distinct_colours_and_a_compact_confusion_table() {
    let names: Vec<String> = (0..40).map(|i| format!("person {i}")).collect();
    let d = data(40, 10, names);
    let html = render_build_report(&d);
    assert_balanced(&html);
    assert_eq!(count(&html, "class=\"diag\""), 40);
    assert_eq!(count(&html, "<svg class=\"swatch\""), 40);
    // The legend swatch colours are pairwise distinct.
    let mut fills: Vec<&str> = html
        .match_indices("<svg class=\"swatch\"")
        .filter_map(|(i, _)| {
            let s = &html[i..];
            let f = s.find("fill=\"")? + 6;
            Some(&s[f..f + 7])
        })
        .collect();
    fills.sort_unstable();
    fills.dedup();
    assert_eq!(fills.len(), 40);
    // With many classes the columns are numbered (1-based) and the name is a tooltip.
    assert!(html.contains("<th title=\"person 39\">40</th>"));
    assert!(html.contains("<th class=\"l\">40 · person 39</th>"));
}

#[test]
fn build_report_without_learning_and_with_bad_input_does_not_panic() {
    let mut d = data(6, 10, six_class_names());
    d.embedded = None;
    let html = render_build_report(&d);
    assert_eq!(count(&html, "<svg class=\"plot\""), 2);
    assert!(html.contains("No learned space"));

    // Inconsistent lengths, a label out of range, non-finite descriptors, ragged confusion,
    // non-finite PR points.
    let mut bad = data(6, 10, six_class_names());
    bad.labels[2] = 17;
    bad.shape_names.truncate(50);
    bad.descriptors.data[0] = f64::NAN;
    bad.embedded = Some(Matrix::zeros(30, 4));
    bad.confusion[1].truncate(2);
    bad.confusion.push(vec![1; 9]);
    bad.baseline_pr.push((f64::NAN, 0.5));
    bad.learned_pr.clear();
    let html = render_build_report(&bad);
    assert_balanced(&html);
    assert!(html.contains("Data notes"));
    assert!(html.contains("1 shape label(s) are not below the class count 9"));
    assert!(html.contains("50 shape names for 60 labels"));
    assert!(html.contains("1 shape(s) could not be projected"));
    assert!(html.contains("30 rows for 60 shapes"));
    assert!(html.contains("unknown class</span>"));
    assert_eq!(count(&html, "<svg class=\"plot\""), 3);
}

fn sweep_summary(acc: f64, std: f64) -> Summary {
    let mut s = summary(acc, 60, 6);
    s.learned.accuracy = ms(acc, std);
    s.learned.nn = ms(acc - 0.01, std);
    s.learned.map = ms(acc - 0.05, std / 2.0);
    s
}

#[test]
fn sweep_with_a_numeric_key_has_one_plot_per_metric() {
    let runs = [("2", 0.91), ("4.0", 0.95), ("8", 0.93)]
        .iter()
        .map(|(v, a)| (vec![v.to_string()], sweep_summary(*a, 0.01)))
        .collect();
    let sweep = SweepData {
        keys: vec!["descriptors.wks.variance".to_string()],
        runs,
    };
    let html = render_sweep_report("Sweep <wks>", &sweep);
    assert_balanced(&html);
    assert_eq!(count(&html, "<svg class=\"plot\""), 6);
    for m in ["accuracy", "nn", "ft", "st", "dcg", "map"] {
        assert!(
            html.contains(&format!("aria-label=\"{m} vs descriptors.wks.variance\"")),
            "plot {m}"
        );
    }
    // Ticks are the swept values as written.
    assert!(html.contains(">\n4.0\n</text>"));
    // Runs table: three rows, best accuracy in bold.
    assert!(html.contains("<tr><th class=\"l\">3</th><td>8</td>"));
    assert!(html.contains("<td><b>0.9500 ± 0.0100</b></td>"));
    assert_eq!(count(&html, "<b>0.9500 ± 0.0100</b>"), 1);
    assert!(html.contains("<h1>Sweep &lt;wks&gt;</h1>"));
    assert_eq!(html, render_sweep_report("Sweep <wks>", &sweep.clone()));
}

#[test]
fn sweep_with_numeric_and_categorical_keys() {
    let mut runs = Vec::new();
    for (ci, combine) in ["wks|sihks", "wks"].iter().enumerate() {
        for (vi, v) in ["0.001", "0.1", "10"].iter().enumerate() {
            let acc = 0.8 + 0.05 * vi as f64 - 0.1 * ci as f64;
            runs.push((
                vec![v.to_string(), combine.to_string()],
                sweep_summary(acc, 0.02),
            ));
        }
    }
    let sweep = SweepData {
        keys: vec!["learn.mu".to_string(), "descriptors.<combine>".to_string()],
        runs,
    };
    let html = render_sweep_report("grid", &sweep);
    assert_balanced(&html);
    // Six metric plots for the numeric key, one grouped bar chart for the other.
    assert_eq!(count(&html, "<svg class=\"plot\""), 7);
    assert!(html.contains("aria-label=\"main metrics by descriptors.&lt;combine&gt;\""));
    // Values spanning four decades use a log axis.
    assert!(html.contains("learn.mu (log scale)"));
    // One curve per value of the other key, named in the legend.
    assert!(html.contains("descriptors.&lt;combine&gt;=wks|sihks</span>"));
    assert!(html.contains("descriptors.&lt;combine&gt;=wks</span>"));
    // Grouped table: 3 runs per combine value, mean of their accuracy means.
    assert!(html.contains("<th class=\"l\">wks|sihks</th><td>3</td><td>0.8500 ± 0.0200</td>"));
    assert!(html.contains("<th class=\"l\">wks</th><td>3</td><td>0.7500 ± 0.0200</td>"));
    assert!(!html.contains("<combine>"));
}

#[test]
fn sweep_with_inconsistent_runs_does_not_panic() {
    let sweep = SweepData {
        keys: vec!["a".to_string(), "b".to_string()],
        runs: vec![
            (vec!["1".to_string()], sweep_summary(0.5, 0.0)),
            (vec![], sweep_summary(f64::NAN, f64::NAN)),
        ],
    };
    let html = render_sweep_report("x", &sweep);
    assert_balanced(&html);
    assert!(html.contains("run 1 has 1 values for 2 keys"));
    let empty = render_sweep_report(
        "empty",
        &SweepData {
            keys: vec!["k".to_string()],
            runs: vec![],
        },
    );
    assert_balanced(&empty);
}

/// Writes sample reports for a visual check: `cargo test --release --test report_html -- --ignored`.
#[test]
#[ignore]
fn write_sample_reports() {
    let d = data(6, 10, six_class_names());
    std::fs::write("/tmp/csd_report_sample.html", render_build_report(&d)).expect("write sample");
    let d40 = data(40, 10, (0..40).map(|i| format!("person {i}")).collect());
    std::fs::write("/tmp/csd_report_sample40.html", render_build_report(&d40))
        .expect("write sample");
    let mut runs = Vec::new();
    for (ci, combine) in ["wks|sihks", "wks"].iter().enumerate() {
        for (vi, v) in ["2", "4", "6", "8"].iter().enumerate() {
            let acc = 0.8 + 0.04 * vi as f64 - 0.1 * ci as f64;
            runs.push((
                vec![v.to_string(), combine.to_string()],
                sweep_summary(acc, 0.02),
            ));
        }
    }
    let sweep = SweepData {
        keys: vec![
            "descriptors.wks.variance".to_string(),
            "descriptors.combine".to_string(),
        ],
        runs,
    };
    std::fs::write(
        "/tmp/csd_sweep_sample.html",
        render_sweep_report("Sweep sample", &sweep),
    )
    .expect("write sample");
}

//! `csd build --report` and `csd sweep --report` on a small demo: one self-contained HTML file
//! with the four figure kinds, its tables agreeing with summary.json, built from the cache.
mod common;
use common::*;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ms(x: &serde_json::Value) -> String {
    format!("{} ± {}", n4(&x["mean"]), n4(&x["std"]))
}

/// No network, scripts or external files: everything is inline.
fn assert_self_contained(html: &str) {
    for banned in [
        "http://", "https://", "<script", "<link", "src=", "@import", "url(",
    ] {
        assert!(!html.contains(banned), "report contains {banned:?}");
    }
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
}

#[test]
fn build_report_shows_the_four_figures_and_the_summary_values() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let args = [
        "build",
        s(&p),
        "--cache",
        s(&cache),
        "--out",
        s(&out),
        "--report",
        "--json",
        "--quiet",
    ];
    let v = json(&csd(&args));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_self_contained(&html);
    // 1. metrics table, 2. PR curves, 3. shape space before and after, 4. confusion table.
    assert!(html.contains("<table class=\"metrics\">"));
    assert!(html.contains("aria-label=\"Precision–recall\""));
    assert!(html.contains("aria-label=\"input descriptors (before LMNN)\""));
    assert!(html.contains("aria-label=\"learned space (after LMNN, first split&#39;s L)\""));
    assert!(html.contains("<table class=\"conf\">"));
    // The PR figure has both curves with their 11 points each.
    assert!(html.contains("Baseline: 11 points") && html.contains("Learned: 11 points"));
    // One hover point per shape in each shape-space plot.
    assert_eq!(html.matches("<title>0").count(), 2 * 18);
    // Table values are summary.json's.
    let (b, l) = (&v["baseline"], &v["learned"]);
    for (name, key) in [
        ("NN", "nn"),
        ("FT", "ft"),
        ("ST", "st"),
        ("E-measure", "em"),
        ("DCG", "dcg"),
        ("mAP", "map"),
    ] {
        let cell = format!(
            "<th class=\"l\">{name}</th><td>{}</td><td>{}</td>",
            n4(&b[key]),
            ms(&l[key])
        );
        assert!(html.contains(&cell), "missing {cell}");
    }
    let acc = format!(
        "<td>{}</td><td>{}</td></tr>",
        ms(&l["euclidean_accuracy"]),
        ms(&l["accuracy"])
    );
    assert!(html.contains(&acc), "missing {acc}");
    // The confusion table counts every split's test shapes once: 3 splits × 9 test shapes,
    // and its diagonal agrees with the mean accuracy (equal test sizes).
    let at = html.find("Overall accuracy ").unwrap();
    let tail = &html[at..];
    let (a, b) = tail[tail.find('(').unwrap() + 1..tail.find(')').unwrap()]
        .split_once(" of ")
        .unwrap();
    let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
    assert_eq!(b, 27.0);
    assert!((a / b - l["accuracy"]["mean"].as_f64().unwrap()).abs() < 1e-9);
    // The class legend names every class with its size.
    for c in ["class_0 (6)", "class_1 (6)", "class_2 (6)"] {
        assert!(html.contains(c), "legend {c}");
    }
    // A warm build with --report computes nothing: the report is read from the cache.
    let again = json(&csd(&args));
    for st in ["mesh", "eigen", "wks", "pooled", "lmnn", "metrics"] {
        assert_eq!(stage(&again, st).0, 0, "{st} recomputed for the report");
    }
    let html2 = std::fs::read_to_string(out.join("report.html")).unwrap();
    let figs = |h: &str| {
        h[h.find("Precision–recall</h2>").unwrap()..h.find("Confusion (").unwrap()].to_string()
    };
    assert_eq!(
        figs(&html),
        figs(&html2),
        "figures differ between cold and warm"
    );
}

#[test]
fn sweep_report_plots_each_metric_against_the_swept_value() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let out = dir.path().join("out");
    let v = json(&csd(&[
        "sweep",
        s(&p),
        "--grid",
        "descriptors.wks.variance=4,8",
        "--cache",
        s(&dir.path().join("cache")),
        "--out",
        s(&out),
        "--report",
        "--json",
        "--quiet",
    ]));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_self_contained(&html);
    for m in ["accuracy", "nn", "ft", "st", "dcg", "map"] {
        let label = format!("aria-label=\"{m} vs descriptors.wks.variance\"");
        assert!(html.contains(&label), "missing plot {label}");
    }
    // The runs table holds each run's learned accuracy.
    for run in v["runs"].as_array().unwrap() {
        let a = ms(&run["summary"]["learned"]["accuracy"]);
        assert!(html.contains(&a), "runs table lacks {a}");
    }
}

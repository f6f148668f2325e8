//! Pipelines that start from precomputed pooled descriptors (`dataset.descriptors`), with the
//! hyperparameter search ("auto") and the Table 3 ablation: end to end through the binary.
mod common;
use common::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

const CLASSES: usize = 4;
const PER: usize = 8;

/// A .cla with CLASSES × PER models (ids 0.., listed class by class but not in id order) and
/// two CSVs in model-id order: "wks" (12-d) and "sihks" (6-d). The class is a one-hot in
/// the first CLASSES columns; the others carry large noise, so learning has something to do.
fn write_data(dir: &Path) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = CLASSES * PER;
    // Model id i has class (i * 3) % CLASSES: interleaved ids.
    let class_of = |i: usize| (i * 3) % CLASSES;
    let mut cla = format!("PSB 1\n{CLASSES} {n}\n");
    for c in 0..CLASSES {
        cla.push_str(&format!("\nclass{c} 0 {PER}\n"));
        for i in (0..n).filter(|&i| class_of(i) == c) {
            cla.push_str(&format!("{i}\n"));
        }
    }
    std::fs::write(dir.join("x.cla"), cla).unwrap();
    let mut row = |c: usize, dim: usize| -> String {
        (0..dim)
            .map(|j| {
                let v = if j < CLASSES {
                    f64::from(u8::from(j == c)) + rng.random_range(-0.05..0.05)
                } else {
                    rng.random_range(-1.5..1.5)
                };
                format!("{v:.6}")
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut wks = String::new();
    let mut sihks = String::new();
    for i in 0..n {
        wks.push_str(&row(class_of(i), 12));
        wks.push('\n');
        sihks.push_str(&row(class_of(i), 6));
        sihks.push('\n');
    }
    std::fs::write(dir.join("wks.csv"), wks).unwrap();
    std::fs::write(dir.join("sihks.csv"), sihks).unwrap();
}

fn pipeline(dir: &Path, learn: &str) -> PathBuf {
    let p = dir.join("imported.toml");
    std::fs::write(
        &p,
        format!(
            r#"name = "imported"
[dataset]
labels = "x.cla"
descriptors = {{ wks = "wks.csv", sihks = "sihks.csv" }}
[learn]
{learn}
[eval]
train_ratio = 0.5
splits = 3
"#
        ),
    )
    .unwrap();
    p
}

fn build(p: &Path, cache: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "build",
        p.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--json",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    json(&csd(&args))
}

/// The result fields (no timings).
fn results(s: &serde_json::Value) -> String {
    format!("{} {} {}", s["baseline"], s["learned"], s["ablation"])
}

#[test]
fn imported_descriptors_with_search_and_ablation() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let p = pipeline(
        dir.path(),
        "k = \"auto\"\noutdim = \"auto\"\nmax_iter = \"auto\"\nablation = true",
    );
    let cache = dir.path().join("c1");
    let out = dir.path().join("out");
    let s = build(
        &p,
        &cache,
        &[
            "--set",
            "eval.knn=auto",
            "--jobs",
            "2",
            "--report",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(s["shapes"], 32);
    assert_eq!(s["classes"], 4);
    assert!(s["stages"].get("mesh").is_none(), "{}", s["stages"]);
    // The two imported files are the only pooled artifacts.
    assert_eq!(stage(&s, "pooled"), (2, 0));
    // 3 splits × 4 searching views (main = CSD+LMNN is shared with its ablation row; WKS and
    // siHKS with LMNN; the three no-learning rows search knn only → 3 more) = 3 × 6 searches.
    assert_eq!(stage(&s, "search"), (18, 0));
    assert_eq!(stage(&s, "lmnn"), (9, 0));
    let search = s["learned"]["search"].as_array().unwrap();
    assert_eq!(search.len(), 3);
    for c in search {
        assert_eq!(c["trials"], 12);
        // Training part: 4 per class; validation takes 1, so k ≤ 2 and knn ≤ 3.
        let (k, knn) = (c["k"].as_u64().unwrap(), c["knn"].as_u64().unwrap());
        assert!((1..=2).contains(&k) && (1..=3).contains(&knn), "{c}");
        let outdim = c["outdim"].as_u64().unwrap();
        assert!((2..=18).contains(&outdim), "{c}");
        let it = c["max_iter"].as_u64().unwrap();
        assert!((10..=200).contains(&it), "{c}");
    }
    let rows = s["ablation"].as_array().unwrap();
    let names: Vec<String> = rows
        .iter()
        .map(|r| format!("{}/{}", r["descriptor"], r["learning"]).replace('"', ""))
        .collect();
    assert_eq!(
        names,
        [
            "wks/none",
            "wks/lmnn",
            "sihks/none",
            "sihks/lmnn",
            "csd/none",
            "csd/lmnn"
        ]
    );
    // The report draws the same six rows, in order, with their accuracies.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let table = &html[html
        .find("<table class=\"ablation\">")
        .expect("ablation table")..];
    let mut at = 0;
    for (name, r) in [
        "WKS",
        "WKS + LMNN",
        "SIHKS",
        "SIHKS + LMNN",
        "CSD",
        "CSD + LMNN",
    ]
    .iter()
    .zip(rows)
    {
        let cell = format!("<th class=\"l\">{name}</th>");
        let pos = table[at..]
            .find(&cell)
            .unwrap_or_else(|| panic!("{name} row"))
            + at;
        let acc = format!("{:.4}", r["accuracy"]["mean"].as_f64().unwrap());
        assert!(table[pos..].contains(&acc), "{name}: {acc}");
        at = pos + cell.len();
    }
    // The CSD+LMNN row is the pipeline's own result (same artifacts).
    assert_eq!(rows[5]["accuracy"], s["learned"]["accuracy"]);
    assert_eq!(rows[5]["search"], s["learned"]["search"]);
    // No-learning rows carry no LMNN parameters but a searched knn.
    assert!(rows[0]["search"][0].get("k").is_none());
    assert!(rows[0]["search"][0]["knn"].as_u64().unwrap() >= 1);
    // The noise columns swamp Euclidean kNN; LMNN finds the class columns.
    let none = rows[4]["accuracy"]["mean"].as_f64().unwrap();
    let lmnn = rows[5]["accuracy"]["mean"].as_f64().unwrap();
    println!("accuracy: csd {none}, csd+lmnn {lmnn}");
    assert!(lmnn > none && lmnn > 0.9, "lmnn {lmnn} vs none {none}");

    // Warm: every dataset artifact is reused, results identical.
    let w = build(&p, &cache, &["--set", "eval.knn=auto"]);
    for st in ["pooled", "trial", "search", "lmnn", "metrics"] {
        assert_eq!(stage(&w, st).0, 0, "{st} recomputed: {}", w["stages"]);
    }
    assert_eq!(results(&w), results(&s));
    // Another cache, one thread: bit-identical.
    let o = build(
        &p,
        &dir.path().join("c2"),
        &["--set", "eval.knn=auto", "--jobs", "1"],
    );
    assert_eq!(results(&o), results(&s));

    // Editing one CSV recomputes that import and the dataset stages, not the other import.
    let wks = std::fs::read_to_string(dir.path().join("wks.csv")).unwrap();
    let edited = wks.replacen(",", "1,", 1);
    std::fs::write(dir.path().join("wks.csv"), edited).unwrap();
    let e = build(&p, &cache, &["--set", "eval.knn=auto"]);
    assert_eq!(stage(&e, "pooled"), (1, 1));
}

#[test]
fn fixed_parameters_need_no_search() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let p = pipeline(dir.path(), "k = 2\noutdim = 8\nmax_iter = 30");
    let s = build(&p, &dir.path().join("c"), &[]);
    assert!(s["stages"].get("search").is_none(), "{}", s["stages"]);
    assert!(s["learned"].get("search").is_none());
    assert!(s.get("ablation").is_none());
    assert_eq!(stage(&s, "lmnn"), (3, 0));
    // A different test-time knn reuses the models and recomputes the split metrics only.
    let t = build(&p, &dir.path().join("c"), &["--set", "eval.knn=3"]);
    assert_eq!(stage(&t, "lmnn"), (0, 3));
    assert_eq!(stage(&t, "metrics"), (3, 1));
}

fn error_of(p: &Path, dir: &Path) -> String {
    let out = csd(&[
        "build",
        p.to_str().unwrap(),
        "--cache",
        dir.join("c").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn bad_descriptor_files_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let p = pipeline(dir.path(), "k = 1\noutdim = 4\nmax_iter = 10");
    let wks_path = dir.path().join("wks.csv");
    let good = std::fs::read_to_string(&wks_path).unwrap();
    let lines: Vec<&str> = good.lines().collect();

    // Ragged: line 3 loses its last value.
    let mut ragged = lines.clone();
    let short = lines[2].rsplit_once(',').unwrap().0.to_string();
    ragged[2] = &short;
    std::fs::write(&wks_path, ragged.join("\n")).unwrap();
    let e = error_of(&p, dir.path());
    assert!(
        e.contains("wks.csv: line 3 has 11 values, line 1 has 12"),
        "{e}"
    );

    // Not a number at line 5, column 1.
    let mut bad = lines.clone();
    let word = format!("abc{}", &lines[4][lines[4].find(',').unwrap()..]);
    bad[4] = &word;
    std::fs::write(&wks_path, bad.join("\n")).unwrap();
    let e = error_of(&p, dir.path());
    assert!(
        e.contains("wks.csv: line 5, column 1: `abc` is not a number"),
        "{e}"
    );

    // One row short of the 32 labelled models.
    std::fs::write(&wks_path, lines[..31].join("\n")).unwrap();
    let e = error_of(&p, dir.path());
    assert!(
        e.contains("wks.csv: 31 rows, but") && e.contains("x.cla labels 32 models"),
        "{e}"
    );

    // A combination that names a descriptor without a file.
    std::fs::write(&wks_path, &good).unwrap();
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("sihks = \"sihks.csv\"", "hks = \"sihks.csv\"");
    std::fs::write(&p, text).unwrap();
    let e = error_of(&p, dir.path());
    assert!(
        e.contains("imported.toml") && e.contains("dataset.descriptors has no sihks file"),
        "{e}"
    );

    // outdim above the imported dimension (12 + 6 = 18).
    let p = pipeline(dir.path(), "k = 1\noutdim = 19\nmax_iter = 10");
    let e = error_of(&p, dir.path());
    assert!(
        e.contains("learn.outdim = 19 exceeds the dimension 18"),
        "{e}"
    );
}

//! Helpers shared by the integration tests: run the `csd` binary, write small pipelines.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn csd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_csd"))
        .args(args)
        .output()
        .expect("run csd")
}

pub fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "csd failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

/// A small procedural dataset pipeline in `dir` (data under dir/data).
pub fn small_demo(dir: &Path, classes: usize, per_class: usize) -> PathBuf {
    let p = dir.join("small.toml");
    let text = format!(
        r#"name = "small"
[dataset]
meshes = "data"
labels = "data/demo.cla"
[dataset.generate]
classes = {classes}
per_class = {per_class}
resolution = 32
seed = 3
[eigen]
k = 30
[learn]
k = 2
outdim = 20
max_iter = 50
[eval]
train_ratio = 0.5
splits = 3
knn = 1
"#
    );
    std::fs::write(&p, text).unwrap();
    p
}

pub fn stage(summary: &serde_json::Value, name: &str) -> (u64, u64) {
    let s = &summary["stages"][name];
    (
        s["computed"].as_u64().unwrap_or(u64::MAX),
        s["reused"].as_u64().unwrap_or(u64::MAX),
    )
}

/// Shared data beside the repository, if present.
pub fn shared_humans() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/humans");
    p.join("humans.cla").is_file().then_some(p)
}

/// The stages of a build summary, in DESIGN.md order.
pub const STAGES: [&str; 8] = [
    "mesh",
    "laplacian",
    "eigen",
    "wks",
    "sihks",
    "pooled",
    "lmnn",
    "metrics",
];

/// Arguments of `csd build PIPELINE --cache CACHE --out OUT --json --quiet`.
pub fn build_args<'a>(pipeline: &'a Path, cache: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "build",
        pipeline.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
        "--quiet",
    ]
}

/// Sets the modification time of `dir`, its files and itself to `age` ago
/// (the query index trusts no file modified within 2 s of being read).
pub fn age_tree(dir: &Path, age: std::time::Duration) {
    let t = std::time::SystemTime::now() - age;
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        std::fs::File::options()
            .write(true)
            .open(&path)
            .unwrap()
            .set_modified(t)
            .unwrap();
    }
    std::fs::File::open(dir).unwrap().set_modified(t).unwrap();
}

/// A JSON number with 4 decimals, as the reports print metrics.
pub fn n4(x: &serde_json::Value) -> String {
    format!("{:.4}", x.as_f64().unwrap())
}

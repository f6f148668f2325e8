//! Bad pipelines and label files through the binary: every one fails before any work with
//! exit status 1 and one `error:` line naming the file and the key (or the line) at fault.
#[path = "robust_support.rs"]
mod support;
use support::*;

/// A valid dataset of two classes of four blobs each (train_ratio 0.5: 2 training shapes per
/// class), so protocol limits are known: knn <= 2, learn.k <= 1.
fn dataset(dir: &std::path::Path) -> Dataset {
    Dataset::new(dir, 1, &[4, 4])
}

/// Builds with the dataset's pipeline replaced by `text` (written into the dataset folder).
fn build_text(d: &Dataset, text: &str, extra: &[&str]) -> std::process::Output {
    std::fs::write(d.pipeline(), text).unwrap();
    d.build(extra)
}

/// The dataset's default pipeline text.
fn pipeline_text(d: &Dataset) -> String {
    std::fs::read_to_string(d.pipeline()).unwrap()
}

/// Asserts a failed build printed one line with `fragments` and that nothing was cached.
fn fails(d: &Dataset, out: &std::process::Output, fragments: &[&str], what: &str) -> String {
    let line = assert_one_error_line(out, fragments, what);
    assert!(
        stdout(out).trim().is_empty(),
        "{what}: no summary on failure"
    );
    let artifacts = walk_files(&d.cache());
    assert!(
        artifacts.is_empty(),
        "{what}: a rejected pipeline computes nothing, found {artifacts:?}"
    );
    eprintln!("[{what}] {line}");
    line
}

/// Every regular file under `dir` (none when it does not exist).
fn walk_files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn valid_pipeline_builds() {
    // The control: the same dataset and pipeline succeed, so every failure below is the edit's.
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let s = summary(&d.build(&[]));
    assert_eq!(s["shapes"], 8);
}

#[test]
fn unknown_and_misspelt_keys_name_the_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let p = d.pipeline();
    let file = p.to_str().unwrap();
    let base = pipeline_text(&d);
    let lines = |t: &str, key: &str| {
        let n = t.lines().position(|l| l.starts_with(key)).unwrap() + 1;
        format!("line {n}")
    };

    let text = base.replace("[descriptors.wks]\n", "[descriptors.wks]\nvarianse = 3.0\n");
    let at = lines(&text, "varianse");
    let out = build_text(&d, &text, &[]);
    let line = fails(&d, &out, &[file, &at, "varianse"], "misspelt key");
    assert!(line.contains("unknown field"), "{line}");

    let text = base.replace("[eval]\n", "[eval]\nfolds = 3\n");
    let at = lines(&text, "folds");
    let out = build_text(&d, &text, &[]);
    fails(&d, &out, &[file, &at, "folds"], "unknown key");

    let text = format!("{base}[optimizer]\nrate = 1\n");
    let out = build_text(&d, &text, &[]);
    fails(&d, &out, &[file, "optimizer"], "unknown table");

    std::fs::write(d.pipeline(), &base).unwrap();
    let out = d.build(&["--set", "descriptors.wks.varianc=4.5"]);
    fails(
        &d,
        &out,
        &["--set descriptors.wks.varianc=4.5", "varianc"],
        "misspelt --set key",
    );
}

#[test]
fn wrong_types_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let p = d.pipeline();
    let file = p.to_str().unwrap();
    let base = pipeline_text(&d);
    for (from, to, what) in [
        ("k = 12", "k = \"many\"", "string for an integer"),
        ("k = 12", "k = 12.5", "float for an integer"),
        ("k = 12", "k = -12", "negative for an unsigned"),
        (
            "train_ratio = 0.5",
            "train_ratio = \"half\"",
            "string for a float",
        ),
        ("splits = 2", "splits = [2]", "array for an integer"),
    ] {
        let text = base.replacen(from, to, 1);
        let n = text.lines().position(|l| l == to).unwrap() + 1;
        let out = build_text(&d, &text, &[]);
        fails(&d, &out, &[file, &format!("line {n}")], what);
    }
    let text = base.replacen("k = 12", "k = = 12", 1);
    let out = build_text(&d, &text, &[]);
    fails(&d, &out, &[file, "line 6"], "not TOML");
    std::fs::write(d.pipeline(), &base).unwrap();
    let out = d.build(&["--set", "eigen.k=many"]);
    fails(&d, &out, &["--set eigen.k=many"], "wrong --set type");
}

#[test]
fn out_of_range_values_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    for (set, key) in [
        ("descriptors.wks.variance=0", "descriptors.wks.variance"),
        ("descriptors.wks.variance=-1.5", "descriptors.wks.variance"),
        ("descriptors.wks.variance=nan", "descriptors.wks.variance"),
        ("eigen.k=0", "eigen.k"),
        ("eval.train_ratio=0", "eval.train_ratio"),
        ("eval.train_ratio=1", "eval.train_ratio"),
        ("eval.train_ratio=1.5", "eval.train_ratio"),
        ("eval.train_ratio=-0.2", "eval.train_ratio"),
        ("eval.splits=0", "eval.splits"),
        ("eval.knn=0", "eval.knn"),
        ("learn.k=0", "learn.k"),
        ("learn.outdim=0", "learn.outdim"),
        ("dataset.scale=0", "dataset.scale"),
    ] {
        let out = d.build(&["--set", set]);
        let line = fails(&d, &out, &[&format!("--set {set}: {key}")], set);
        assert!(line.contains("must be"), "{line}");
    }
}

#[test]
fn protocol_limits_name_the_key_and_class() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let p = d.pipeline();
    let file = p.to_str().unwrap();
    // Two training shapes per class: knn 3 and learn.k 2 (3 shapes needed) are too large.
    let out = d.build(&["--set", "eval.knn=3"]);
    let line = fails(
        &d,
        &out,
        &[file, "eval.knn = 3", "smallest training class"],
        "knn too large",
    );
    assert!(line.contains("2 training shapes"), "{line}");
    let out = d.build(&["--set", "learn.k=2"]);
    fails(
        &d,
        &out,
        &[file, "learn.k = 2", "training shapes"],
        "lmnn k too large",
    );
    let out = d.build(&["--set", "eval.train_ratio=0.9"]);
    fails(
        &d,
        &out,
        &[file, "eval.train_ratio = 0.9", "no test shape"],
        "no test shapes",
    );
}

#[test]
fn k_not_below_the_vertex_count_names_a_shape() {
    // Subdivision-1 icospheres have 42 vertices: k = 42 cannot have k + 1 eigenpairs.
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let out = d.build(&["--set", "eigen.k=42"]);
    let line = assert_one_error_line(&out, &["eigen.k", "42 vertices"], "k >= vertices");
    let meshes = d.meshes();
    assert!(
        line.contains(meshes.to_str().unwrap()),
        "the failing shape is named: {line}"
    );
    eprintln!("[k >= vertices] {line}");
}

#[test]
fn missing_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let missing = dir.path().join("nope.toml");
    let out = csd(&[
        "build",
        missing.to_str().unwrap(),
        "--cache",
        d.cache().to_str().unwrap(),
    ]);
    fails(
        &d,
        &out,
        &[missing.to_str().unwrap(), "cannot read"],
        "no pipeline",
    );

    std::fs::rename(d.cla(), dir.path().join("moved.cla")).unwrap();
    let out = d.build(&[]);
    let cla = d.cla();
    fails(&d, &out, &[cla.to_str().unwrap(), "cannot read"], "no .cla");
    std::fs::rename(dir.path().join("moved.cla"), d.cla()).unwrap();

    std::fs::rename(d.meshes(), dir.path().join("moved")).unwrap();
    let out = d.build(&[]);
    let meshes = d.meshes();
    fails(&d, &out, &[meshes.to_str().unwrap()], "no mesh folder");
    std::fs::create_dir(d.meshes()).unwrap();
    let out = d.build(&[]);
    fails(
        &d,
        &out,
        &[
            meshes.to_str().unwrap(),
            "no .obj, .off, .ply or .stl files",
        ],
        "empty mesh folder",
    );
}

#[test]
fn bad_cla_files_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path());
    let cla = d.cla();
    let file = cla.to_str().unwrap();
    let good = std::fs::read_to_string(&cla).unwrap();
    // good: "PSB 1\n2 8\n\nclass0 0 4\n0\n1\n2\n3\n\nclass1 0 4\n4\n5\n6\n7\n"
    for (text, fragments, what) in [
        (
            good.replacen("class0 0 4", "class0 0 5", 1),
            vec!["line 4", "class0", "declares 5 models but 4 ids follow"],
            "class count too high",
        ),
        (
            good.replacen("class0 0 4", "class0 0 3", 1),
            vec!["line 4", "class0", "declares 3 models"],
            "class count too low",
        ),
        (
            good.replacen("2 8", "2 9", 1),
            vec!["line 2", "declares 9 models"],
            "header total disagrees",
        ),
        (
            good.replacen("2 8", "3 8", 1),
            vec!["line 14", "declares 3 classes but only 2 follow"],
            "header class count disagrees",
        ),
        (
            good.replacen("PSB 1", "PSB 2", 1),
            vec!["line 1", "PSB 1"],
            "bad magic",
        ),
        (
            good.replacen("\n3\n", "\nthree\n", 1),
            vec!["line 8", "\"three\""],
            "id not a number",
        ),
        (
            good.replacen("\n3\n", "\n2\n", 1),
            vec!["line 8", "model id 2 is listed twice"],
            "duplicate id",
        ),
        (
            good.replacen("class0 0 4", "class0 0 many", 1),
            vec!["line 4"],
            "class count not a number",
        ),
        (
            good.replacen("class0 0 4", "class0 0 1000000000000", 1),
            vec!["line 4", "class0"],
            "absurd class count",
        ),
        (String::new(), vec!["line 1"], "empty .cla"),
    ] {
        std::fs::write(&cla, &text).unwrap();
        let out = d.build(&[]);
        let mut names = vec![file];
        names.extend(fragments);
        fails(&d, &out, &names, what);
    }
    // A model the .cla names but no mesh file has.
    std::fs::write(&cla, good.replacen("\n3\n", "\n99\n", 1)).unwrap();
    let out = d.build(&[]);
    fails(
        &d,
        &out,
        &[file, "model 99 has no mesh file"],
        "model without a mesh",
    );
}

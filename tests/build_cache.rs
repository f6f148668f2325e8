//! End-to-end builds through the CLI: cache reuse, exact invalidation, thread-count
//! independence and corrupt-artifact recovery, all read from the JSON summary.
mod common;
use common::*;

fn build(p: &std::path::Path, cache: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let out = cache.parent().unwrap().join("out");
    let mut args = build_args(p, cache, &out);
    args.extend_from_slice(extra);
    json(&csd(&args))
}

fn results(s: &serde_json::Value) -> String {
    format!("{}{}", s["baseline"], s["learned"])
}

#[test]
fn warm_build_reuses_everything_and_variance_change_recomputes_only_downstream() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 4, 6);
    let cache = dir.path().join("cache");
    let cold = build(&p, &cache, &[]);
    let shapes = cold["shapes"].as_u64().unwrap();
    assert_eq!(shapes, 24);
    for st in ["mesh", "laplacian", "eigen", "wks", "sihks"] {
        assert_eq!(stage(&cold, st), (shapes, 0), "{st}");
    }
    assert_eq!(stage(&cold, "pooled"), (2 * shapes, 0));
    assert_eq!(stage(&cold, "lmnn"), (3, 0));
    assert_eq!(stage(&cold, "metrics"), (4, 0));

    let warm = build(&p, &cache, &[]);
    for st in STAGES {
        assert_eq!(stage(&warm, st).0, 0, "{st} recomputed on a warm build");
    }
    assert_eq!(results(&cold), results(&warm));

    let changed = build(&p, &cache, &["--set", "descriptors.wks.variance=4.5"]);
    for st in ["mesh", "laplacian", "eigen", "sihks"] {
        assert_eq!(stage(&changed, st), (0, shapes), "{st}");
    }
    assert_eq!(stage(&changed, "wks"), (shapes, 0));
    assert_eq!(stage(&changed, "pooled"), (shapes, shapes));
    assert!(stage(&changed, "lmnn").0 > 0);
    assert!(stage(&changed, "metrics").0 > 0);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let (c1, c2) = (dir.path().join("c1"), dir.path().join("c2"));
    let one = build(&p, &c1, &["--jobs", "1"]);
    let two = build(&p, &c2, &["--jobs", "2"]);
    assert_eq!(results(&one), results(&two));
    // Every artifact has the same bytes: a key names one content, whoever writes it.
    let files = |root: &std::path::Path| {
        let mut v = Vec::new();
        let mut stack = vec![root.to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let path = e.unwrap().path();
                if path.is_dir() {
                    stack.push(path);
                } else {
                    v.push(path.strip_prefix(root).unwrap().to_path_buf());
                }
            }
        }
        v.sort();
        v
    };
    let (f1, f2) = (files(&c1), files(&c2));
    assert_eq!(f1, f2);
    assert!(f1.iter().any(|f| f.starts_with("eigen")));
    for f in &f1 {
        assert!(
            std::fs::read(c1.join(f)).unwrap() == std::fs::read(c2.join(f)).unwrap(),
            "{} differs between the two builds",
            f.display()
        );
    }
    // Spectrum slicing is its own eigen key and builds end to end.
    let sliced = build(&p, &c1, &["--set", "eigen.slices=2"]);
    let shapes = sliced["shapes"].as_u64().unwrap();
    assert_eq!(stage(&sliced, "eigen"), (shapes, 0));
    assert_eq!(stage(&sliced, "mesh"), (0, shapes));
}

#[test]
fn corrupt_artifact_is_detected_and_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let cold = build(&p, &cache, &[]);
    // Flip a byte in every eigen artifact.
    let mut n = 0;
    for sub in std::fs::read_dir(cache.join("eigen")).unwrap() {
        for f in std::fs::read_dir(sub.unwrap().path()).unwrap() {
            let f = f.unwrap().path();
            let mut b = std::fs::read(&f).unwrap();
            let i = b.len() / 2;
            b[i] ^= 0x55;
            std::fs::write(&f, b).unwrap();
            n += 1;
        }
    }
    assert_eq!(n, 18);
    let verify = csd(&["cache", "verify", "--cache", cache.to_str().unwrap()]);
    assert!(!verify.status.success());
    // Downstream artifacts exist, so a rebuild only needs eigen if something loads it:
    // drop the pooled artifacts (point descriptors are not persisted by default) to force
    // loads of the corrupt eigenpairs.
    assert!(
        !cache.join("wks").exists(),
        "point descriptors persisted by default"
    );
    std::fs::remove_dir_all(cache.join("pooled")).unwrap();
    let again = build(&p, &cache, &[]);
    assert_eq!(
        stage(&again, "eigen").0,
        18,
        "corrupt eigenpairs recomputed"
    );
    assert_eq!(results(&cold), results(&again));
    let notes = again["notes"].as_array().unwrap();
    assert!(notes
        .iter()
        .any(|n| n.as_str().unwrap().contains("corrupt")));
    let verify = csd(&["cache", "verify", "--cache", cache.to_str().unwrap()]);
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
}

#[test]
fn bad_pipeline_key_is_one_line_naming_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 4);
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("k = 30", "kk = 30");
    std::fs::write(&p, text).unwrap();
    let out = csd(&[
        "build",
        p.to_str().unwrap(),
        "--cache",
        dir.path().join("c").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("small.toml") && err.contains("kk"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn identical_mesh_files_share_their_artifacts_and_count_once() {
    let dir = tempfile::tempdir().unwrap();
    let gen = small_demo(dir.path(), 2, 6);
    let cache = dir.path().join("cache");
    // A shard that holds no shape: writes the generated meshes, computes nothing.
    let shard = ["--shard", "0/1000000000"];
    let out = csd(&[
        &["build", gen.to_str().unwrap(), "--cache"][..],
        &[cache.to_str().unwrap(), "--quiet"],
        &shard,
    ]
    .concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dup = dir.path().join("dup");
    std::fs::create_dir(&dup).unwrap();
    for m in 0..6 {
        let f = format!("{m:04}.obj");
        std::fs::copy(dir.path().join("data").join(&f), dup.join(&f)).unwrap();
    }
    std::fs::copy(dup.join("0000.obj"), dup.join("0006.obj")).unwrap();
    std::fs::write(
        dup.join("dup.cla"),
        "PSB 1\n2 7\n\nclass_a 0 4\n0\n1\n2\n6\n\nclass_b 0 3\n3\n4\n5\n",
    )
    .unwrap();
    let p = dir.path().join("dup.toml");
    std::fs::write(
        &p,
        "name = \"dup\"\n[dataset]\nmeshes = \"dup\"\nlabels = \"dup/dup.cla\"\n[eigen]\nk = 30\n\
         [learn]\nmethod = \"none\"\n[eval]\ntrain_ratio = 0.5\nsplits = 1\nknn = 1\n",
    )
    .unwrap();
    // 7 shapes, 6 distinct files: each per-shape artifact is needed, computed and counted once.
    let cold = build(&p, &dir.path().join("c"), &["--jobs", "2"]);
    assert_eq!(cold["shapes"], 7);
    for st in ["mesh", "laplacian", "eigen", "wks", "sihks"] {
        assert_eq!(stage(&cold, st), (6, 0), "{st}");
    }
    assert_eq!(stage(&cold, "pooled"), (12, 0));
    let warm = build(&p, &dir.path().join("c"), &[]);
    for st in ["mesh", "laplacian", "eigen", "wks", "sihks"] {
        assert_eq!(stage(&warm, st), (0, 6), "{st}");
    }
    assert_eq!(results(&cold), results(&warm));
}

#[test]
fn pooled_artifact_found_corrupt_by_a_dataset_stage_counts_as_computed() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let cold = build(&p, &cache, &[]);
    // The per-shape chain sees the file and goes on; the descriptor matrix of a changed
    // dataset stage (a new test-time knn) loads it, finds it corrupt and recomputes it.
    let sub = std::fs::read_dir(cache.join("pooled"))
        .unwrap()
        .next()
        .unwrap();
    let f = std::fs::read_dir(sub.unwrap().path())
        .unwrap()
        .next()
        .unwrap();
    let f = f.unwrap().path();
    let mut b = std::fs::read(&f).unwrap();
    let last = b.len() - 1;
    b[last] ^= 0x55;
    std::fs::write(&f, b).unwrap();
    let again = build(&p, &cache, &["--set", "eval.knn=3"]);
    assert_eq!(stage(&again, "pooled"), (1, 35));
    for st in ["mesh", "laplacian", "eigen", "lmnn"] {
        assert_eq!(stage(&again, st).0, 0, "{st}");
    }
    // Point descriptors are not persisted by default: the one pooled artifact's are
    // recomputed in memory from the stored eigenpairs (and counted), no others.
    assert_eq!(stage(&again, "wks").0 + stage(&again, "sihks").0, 1);
    assert!(stage(&again, "metrics").0 > 0);
    assert_eq!(cold["baseline"], again["baseline"]);
}

#[test]
fn point_descriptor_persistence_changes_bytes_on_disk_not_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let bytes = |root: &std::path::Path, stage: &str| -> u64 {
        let mut total = 0;
        let Ok(subs) = std::fs::read_dir(root.join(stage)) else {
            return 0;
        };
        for sub in subs {
            for f in std::fs::read_dir(sub.unwrap().path()).unwrap() {
                total += f.unwrap().metadata().unwrap().len();
            }
        }
        total
    };
    let mut runs = Vec::new();
    for mode in ["none", "f32", "f64"] {
        let cache = dir.path().join(mode);
        let set = format!("cache.point_descriptors={mode:?}");
        let cold = build(&p, &cache, &["--set", &set]);
        let shapes = cold["shapes"].as_u64().unwrap();
        for st in ["wks", "sihks"] {
            assert_eq!(stage(&cold, st), (shapes, 0), "{mode} {st}");
        }
        let warm = build(&p, &cache, &["--set", &set]);
        for st in STAGES {
            assert_eq!(
                stage(&warm, st).0,
                0,
                "{mode}: {st} recomputed on a warm build"
            );
        }
        assert_eq!(results(&cold), results(&warm), "{mode}");
        runs.push((results(&cold), bytes(&cache, "wks"), bytes(&cache, "eigen")));
    }
    // Bit-identical metrics (the JSON prints shortest round-trip floats).
    assert_eq!(runs[0].0, runs[1].0);
    assert_eq!(runs[0].0, runs[2].0);
    assert_eq!(runs[0].1, 0, "none persists no wks");
    assert!(
        runs[1].1 > 0 && runs[1].1 < runs[2].1 * 6 / 10,
        "f32 about half of f64"
    );
    assert_eq!(runs[0].2, runs[2].2);
    // A cache written with f64 (what csd did before the setting) serves a default build:
    // nothing recomputed, the same results, and gc then reclaims the point descriptors.
    let old = dir.path().join("f64");
    let reuse = build(&p, &old, &[]);
    for st in STAGES {
        assert_eq!(stage(&reuse, st).0, 0, "{st} recomputed on an f64 cache");
    }
    assert_eq!(results(&reuse), runs[0].0);
    let gc = csd(&[
        "cache",
        "gc",
        "--keep",
        p.to_str().unwrap(),
        "--cache",
        old.to_str().unwrap(),
    ]);
    assert!(
        gc.status.success(),
        "{}",
        String::from_utf8_lossy(&gc.stderr)
    );
    assert_eq!(
        bytes(&old, "wks"),
        0,
        "gc keeps no point descriptors with none"
    );
    assert!(bytes(&old, "eigen") > 0);
}

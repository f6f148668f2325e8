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
    let one = build(&p, &dir.path().join("c1"), &["--jobs", "1"]);
    let two = build(&p, &dir.path().join("c2"), &["--jobs", "2"]);
    assert_eq!(results(&one), results(&two));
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
    // drop the wks artifacts to force loads of the corrupt eigenpairs.
    std::fs::remove_dir_all(cache.join("wks")).unwrap();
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

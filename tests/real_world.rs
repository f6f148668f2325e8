//! Defaults for other people's data: small classes, scale-free eigenpairs with
//! `dataset.scale = "auto"`, and files that honour the umask.
mod common;
use common::*;
use std::path::Path;

/// Rewrites a PSB .cla keeping only the first `keep` members of the class named `class`.
fn shrink_class(cla: &str, class: &str, keep: usize) -> String {
    let mut out = Vec::new();
    let mut lines = cla.lines();
    out.push(lines.next().unwrap().to_string());
    let header: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let rest: Vec<&str> = lines.collect();
    let mut body = Vec::new();
    let mut dropped = 0;
    let mut i = 0;
    while i < rest.len() {
        let l = rest[i];
        let parts: Vec<&str> = l.split_whitespace().collect();
        if parts.len() == 3 && parts[0] == class {
            let n: usize = parts[2].parse().unwrap();
            body.push(format!("{} {} {}", parts[0], parts[1], keep));
            for (j, m) in rest[i + 1..i + 1 + n].iter().enumerate() {
                if j < keep {
                    body.push(m.to_string());
                }
            }
            dropped = n - keep;
            i += 1 + n;
        } else {
            body.push(l.to_string());
            i += 1;
        }
    }
    out.push(format!("{} {}", header[0], header[1] - dropped));
    out.extend(body);
    out.join("\n") + "\n"
}

#[test]
fn a_three_shape_class_builds_with_the_default_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    json(&csd(&build_args(&p, &cache, &out)));
    let cla = std::fs::read_to_string(dir.path().join("data/demo.cla")).unwrap();
    std::fs::write(
        dir.path().join("small.cla"),
        shrink_class(&cla, "class_1", 3),
    )
    .unwrap();
    // The defaults of [learn] and [eval] (train_ratio 0.4, learn.k 2): before, this stopped
    // with "learn.k = 2 needs 3 training shapes per class, but class_1 has 2".
    let q = dir.path().join("defaults.toml");
    std::fs::write(
        &q,
        "name = \"defaults\"\n[dataset]\nmeshes = \"data\"\nlabels = \"small.cla\"\n\
         [eigen]\nk = 30\n[learn]\noutdim = 20\n",
    )
    .unwrap();
    let out = csd(&build_args(&q, &cache, &out));
    let s = json(&out);
    let split = s["class_split"].as_array().unwrap();
    let row = |c: &str| {
        let r = split.iter().find(|r| r["class"] == c).unwrap();
        (
            r["shapes"].as_u64().unwrap(),
            r["train"].as_u64().unwrap(),
            r["test"].as_u64().unwrap(),
        )
    };
    // max(⌈0.4·6⌉, k + 1) = 3 of 6; a class of 3 cannot keep a test shape: all training.
    assert_eq!(row("class_0"), (6, 3, 3));
    assert_eq!(row("class_1"), (3, 3, 0));
    assert_eq!(row("class_2"), (6, 3, 3));
    let notes = s["notes"].to_string();
    assert!(notes.contains("class_1 has 3 shapes"), "{notes}");
    assert!(s["learned"]["accuracy"]["mean"].as_f64().unwrap() > 0.5);
}

#[test]
fn scale_changes_reuse_every_eigenpair_and_auto_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 2, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let mut args = build_args(&p, &cache, &out);
    let first = json(&csd(&args));
    assert_eq!(stage(&first, "eigen"), (12, 0));
    let auto_scale = first["scale"].as_f64().unwrap();
    assert!(auto_scale.is_finite() && auto_scale > 0.0, "{auto_scale}");
    assert!(first["notes"].to_string().contains("dataset.scale = auto"));
    args.extend(["--set", "dataset.scale=3.5"]);
    let second = json(&csd(&args));
    assert_eq!(second["scale"].as_f64(), Some(3.5));
    // Only the scale-dependent stages run again.
    assert_eq!(stage(&second, "mesh"), (0, 12));
    assert_eq!(stage(&second, "laplacian"), (0, 12));
    assert_eq!(stage(&second, "eigen"), (0, 12));
    assert_eq!(stage(&second, "wks"), (12, 0));
    assert_eq!(stage(&second, "sihks"), (12, 0));
    // Back to auto: the same factor, everything reused.
    let third = json(&csd(&build_args(&p, &cache, &out)));
    assert_eq!(third["scale"].as_f64(), Some(auto_scale));
    for s in ["eigen", "wks", "sihks", "pooled"] {
        assert_eq!(stage(&third, s).0, 0, "{s}");
    }
}

#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).unwrap().permissions().mode() & 0o777
}

#[cfg(unix)]
#[test]
fn written_files_honour_the_umask() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 2, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    for (umask, want) in [("022", 0o644), ("027", 0o640)] {
        std::fs::remove_dir_all(&cache).ok();
        std::fs::remove_dir_all(&out).ok();
        let cmd = format!(
            "umask {umask}; exec '{}' build '{}' --cache '{}' --out '{}' --report --quiet",
            env!("CARGO_BIN_EXE_csd"),
            p.display(),
            cache.display(),
            out.display()
        );
        let st = std::process::Command::new("sh")
            .args(["-c", &cmd])
            .status()
            .unwrap();
        assert!(st.success());
        let mut files = vec![out.join("summary.json"), out.join("report.html")];
        let mut stack = vec![cache.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let e = e.unwrap().path();
                if e.is_dir() {
                    stack.push(e);
                } else {
                    files.push(e);
                }
            }
        }
        assert!(files.len() > 20, "{}", files.len());
        for f in files {
            assert_eq!(mode(&f), want, "{} under umask {umask}", f.display());
        }
    }
}

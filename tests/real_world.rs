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

/// A stretched, slightly wobbled icosphere with coordinates exactly representable in f32
/// (so STL stores it without loss).
fn body() -> csd::mesh::Mesh {
    let mut m = csd::procedural::primitives::icosphere(3);
    for (i, v) in m.vertices.iter_mut().enumerate() {
        let w = 1.0 + 0.03 * ((i as f64) * 0.7).sin();
        *v = [
            (v[0] * 1.4 * w) as f32 as f64,
            (v[1] * w) as f32 as f64,
            (v[2] * 0.7 * w) as f32 as f64,
        ];
    }
    m
}

/// Every face with its own three vertex copies, as STL files and many exporters write it.
fn soup(m: &csd::mesh::Mesh) -> csd::mesh::Mesh {
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for f in &m.faces {
        let b = vertices.len() as u32;
        vertices.extend(f.iter().map(|&i| m.vertices[i as usize]));
        faces.push([b, b + 1, b + 2]);
    }
    csd::mesh::Mesh { vertices, faces }
}

fn spectrum_of(path: &Path, extra: &[&str]) -> Vec<f64> {
    let mut args = vec!["spectrum", path.to_str().unwrap(), "--json"];
    if !extra.contains(&"--k") {
        args.extend(["--k", "12"]);
    }
    args.extend(extra);
    let v = json(&csd(&args));
    v["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn assert_same_spectrum(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x - y).abs() <= 1e-10 * (1.0 + x.abs()),
            "{what}: {a:?} vs {b:?}"
        );
    }
}

#[test]
fn soups_and_stl_give_the_welded_spectrum() {
    let dir = tempfile::tempdir().unwrap();
    let m = body();
    let write = |name: &str, f: &dyn Fn(&mut std::fs::File) -> std::io::Result<()>| {
        let p = dir.path().join(name);
        f(&mut std::fs::File::create(&p).unwrap()).unwrap();
        p
    };
    let welded = write("welded.obj", &|f| csd::mesh::write_obj(&m, f));
    let s = soup(&m);
    let unwelded = write("soup.obj", &|f| csd::mesh::write_obj(&s, f));
    let stl_bin = write("soup.stl", &|f| csd::mesh::write_stl_binary(&m, f));
    let stl_txt = write("ascii.stl", &|f| csd::mesh::write_stl_ascii(&m, f));
    for kind in ["robust", "cotan"] {
        let reference = spectrum_of(&welded, &["--laplacian", kind]);
        assert!(
            reference[0].abs() < 1e-8 && reference[1] > 0.1,
            "{reference:?}"
        );
        for p in [&unwelded, &stl_bin, &stl_txt] {
            let got = spectrum_of(p, &["--laplacian", kind]);
            assert_same_spectrum(&reference, &got, &format!("{} ({kind})", p.display()));
        }
    }
}

#[test]
fn floating_debris_is_dropped_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let m = body();
    let clean = dir.path().join("clean.obj");
    csd::mesh::write_obj(&m, &mut std::fs::File::create(&clean).unwrap()).unwrap();
    // 20 tiny triangles around the body (far below 1% of its area).
    let mut d = m.clone();
    for i in 0..20u32 {
        let c = [3.0 + i as f64 * 0.1, (i % 3) as f64, -(i as f64) * 0.05];
        let b = d.vertices.len() as u32;
        d.vertices
            .extend([c, [c[0] + 0.02, c[1], c[2]], [c[0], c[1] + 0.02, c[2]]]);
        d.faces.push([b, b + 1, b + 2]);
    }
    let debris = dir.path().join("debris.obj");
    csd::mesh::write_obj(&d, &mut std::fs::File::create(&debris).unwrap()).unwrap();
    assert_same_spectrum(
        &spectrum_of(&clean, &[]),
        &spectrum_of(&debris, &[]),
        "debris",
    );
    // Kept, each piece adds a zero eigenvalue: 21 zeros, then the body's spectrum.
    let all = spectrum_of(&debris, &["--components", "all", "--k", "30"]);
    assert!(all[..21].iter().all(|l| l.abs() < 1e-6), "{all:?}");
    assert!(all[21] > 0.1, "{all:?}");
    // With no more pairs asked than pieces, it is refused at once, not solved for ever.
    let out = csd(&[
        "spectrum",
        debris.to_str().unwrap(),
        "--k",
        "12",
        "--components",
        "all",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("21 connected components") && err.contains("mesh.components"),
        "{err}"
    );
}

//! Point clouds end to end: folders of .xyz / .ply / .pcd clouds and mixed folders build
//! with the default settings; bad clouds give one line naming the file.
mod common;
use common::*;
use csd::mesh::{self, Mesh};
use csd::procedural::scan::{sample_surface, scan_noise};
use std::path::{Path, PathBuf};

/// The small demo's meshes (built once into `dir/data`).
fn demo_meshes(dir: &Path) -> Vec<PathBuf> {
    let p = small_demo(dir, 3, 6);
    let out = csd(&build_args(&p, &dir.join("cache"), &dir.join("out")));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("data"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .collect();
    files.sort();
    files
}

fn write_cloud(path: &Path, points: Vec<[f64; 3]>) {
    let m = Mesh {
        vertices: points,
        faces: Vec::new(),
    };
    let mut w = std::fs::File::create(path).unwrap();
    match path.extension().unwrap().to_str().unwrap() {
        "xyz" | "txt" => mesh::write_xyz(&m, &mut w),
        "ply" => mesh::write_ply_binary(&m, &mut w),
        "pcd" => mesh::write_pcd_ascii(&m, &mut w),
        e => panic!("{e}"),
    }
    .unwrap();
}

/// A copy of the demo in `name/`: shape i a cloud (formats in turn) when `cloud(i)`, else its mesh.
fn dataset(
    dir: &Path,
    meshes: &[PathBuf],
    name: &str,
    noisy: bool,
    cloud: impl Fn(usize) -> bool,
) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::copy(dir.join("data/demo.cla"), d.join("demo.cla")).unwrap();
    for (i, f) in meshes.iter().enumerate() {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        if cloud(i) {
            let m = mesh::read_mesh(f).unwrap();
            let mut p = sample_surface(&m, 2500, i as u64);
            if noisy {
                p = scan_noise(&p, 0.002, 0.01, i as u64);
            }
            let ext = ["xyz", "ply", "pcd"][i % 3];
            write_cloud(&d.join(format!("{stem}.{ext}")), p);
        } else {
            std::fs::copy(f, d.join(format!("{stem}.obj"))).unwrap();
        }
    }
    let p = dir.join(format!("{name}.toml"));
    let text = std::fs::read_to_string(dir.join("small.toml"))
        .unwrap()
        .replace("meshes = \"data\"", &format!("meshes = \"{name}\""))
        .replace(
            "labels = \"data/demo.cla\"",
            &format!("labels = \"{name}/demo.cla\""),
        )
        .replace(
            "[dataset.generate]\nclasses = 3\nper_class = 6\nresolution = 32\nseed = 3\n",
            "",
        );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn clouds_and_mixed_folders_build_with_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = demo_meshes(dir.path());
    assert_eq!(meshes.len(), 18);
    let cache = dir.path().join("cache");
    for (name, noisy, every, clouds) in [
        ("clouds", false, 1, 18),
        ("noisy", true, 1, 18),
        ("mixed", false, 2, 9),
    ] {
        let p = dataset(dir.path(), &meshes, name, noisy, |i| i % every == 0);
        let out_dir = dir.path().join(format!("out-{name}"));
        let s = json(&csd(&build_args(&p, &cache, &out_dir)));
        assert_eq!(s["shapes"], 18, "{name}");
        assert_eq!(s["clouds"], clouds, "{name}");
        let notes = s["notes"].to_string();
        assert!(
            notes.contains(&format!("{} meshes and {clouds} point clouds", 18 - clouds)),
            "{name}: {notes}"
        );
        if noisy {
            // 1% outliers: every noisy cloud drops some as isolated clusters.
            assert!(notes.contains("outlier cluster"), "{name}: {notes}");
        }
        // Bodies of 3 classes: far above chance (1/3) without learning.
        let nn = s["baseline"]["nn"].as_f64().unwrap();
        assert!(
            nn >= if noisy { 0.5 } else { 0.75 },
            "{name}: baseline nn {nn}"
        );
        // A second build reuses every per-shape artifact.
        let again = json(&csd(&build_args(&p, &cache, &out_dir)));
        assert_eq!(stage(&again, "mesh"), (0, 18), "{name}");
        assert_eq!(again["baseline"], s["baseline"], "{name}");
    }
}

/// `csd spectrum FILE` on a bad cloud: non-zero exit, one line naming the file, no panic.
fn refuses(path: &Path, extra: &[&str], what: &str) {
    let mut args = vec!["spectrum", path.to_str().unwrap(), "--k", "10"];
    args.extend_from_slice(extra);
    let out = csd(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{what}: accepted");
    assert!(!err.contains("panicked"), "{what}: {err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error"))
        .unwrap_or_else(|| panic!("{what}: {err}"));
    assert!(
        line.contains(path.file_name().unwrap().to_str().unwrap()),
        "{what}: {line}"
    );
    assert!(line.contains(what), "{what}: {line}");
}

#[test]
fn bad_clouds_are_refused_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let few: Vec<[f64; 3]> = (0..12).map(|i| [i as f64, (i * i) as f64, 1.0]).collect();
    write_cloud(&d.join("few.xyz"), few);
    write_cloud(&d.join("equal.ply"), vec![[1.0, 2.0, 3.0]; 200]);
    let line: Vec<[f64; 3]> = (0..200).map(|i| [i as f64, 2.0 * i as f64, 0.5]).collect();
    write_cloud(&d.join("line.pcd"), line);
    std::fs::write(d.join("nan.xyz"), "0 0 0\n1 0 nan\n0 1 0\n").unwrap();
    refuses(&d.join("few.xyz"), &[], "at least 31 are needed");
    refuses(&d.join("equal.ply"), &[], "distinct points");
    refuses(&d.join("line.pcd"), &[], "no surface");
    refuses(&d.join("nan.xyz"), &[], "line 2");

    // A plane is a surface (a disc with a boundary): it has a spectrum.
    let plane: Vec<[f64; 3]> = (0..900)
        .map(|i| {
            let t = i as f64;
            [
                (i % 30) as f64 + 0.3 * (t * 1.7).sin(),
                (i / 30) as f64 + 0.3 * (t * 2.3).cos(),
                0.0,
            ]
        })
        .collect();
    write_cloud(&d.join("plane.xyz"), plane);
    let out = csd(&[
        "spectrum",
        d.join("plane.xyz").to_str().unwrap(),
        "--k",
        "6",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["faces"], 0);
    let l = v["eigenvalues"].as_array().unwrap();
    assert!(
        l[0].as_f64().unwrap().abs() < 1e-8 && l[1].as_f64().unwrap() > 1e-4,
        "{l:?}"
    );
}

#[test]
fn a_cloud_over_the_size_limit_is_refused_before_the_stage_and_nothing_is_cached() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = demo_meshes(dir.path());
    let p = dataset(dir.path(), &meshes, "clouds", false, |_| true);
    let cache = dir.path().join("cache2");
    let out_dir = dir.path().join("out2");
    let mut args = build_args(&p, &cache, &out_dir);
    args.extend(["--set", "cloud.max_points=1000"]);
    let out = csd(&args);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("more than cloud.max_points = 1000"), "{err}");
    assert!(
        err.contains(".xyz") || err.contains(".ply") || err.contains(".pcd"),
        "{err}"
    );
    // Within the limit the same cache builds.
    let s = json(&csd(&build_args(&p, &cache, &out_dir)));
    assert_eq!(s["clouds"], 18);
}

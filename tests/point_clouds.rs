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
            // `denoise = "auto"` finds the noise in every one and keeps its projection.
            assert_eq!(notes.matches("noise found").count(), 18, "{notes}");
            assert!(!notes.contains("no noise found"), "{notes}");
        }
        // Every cloud's log says what the noise check measured and decided (the mixed
        // folder's clouds are the first folder's, reused from the cache: no new notes).
        let computed = if name == "mixed" { 0 } else { clouds };
        assert_eq!(
            notes.matches("neighbouring corrections correlate").count(),
            computed
        );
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
        if name == "clouds" {
            // The cells' mass: the cleaned clouds are reused, every Laplacian is new.
            let mut args = build_args(&p, &cache, &out_dir);
            args.extend(["--set", "cloud.operator=\"cells\""]);
            let cells = json(&csd(&args));
            assert_eq!(stage(&cells, "mesh"), (0, 18));
            assert_eq!(stage(&cells, "laplacian"), (18, 0));
            assert_ne!(cells["baseline"], s["baseline"]);
            assert!(cells["baseline"]["nn"].as_f64().unwrap() >= 0.75);
        }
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

/// `csd query PIPELINE FILE --top 5 --json` with `extra` arguments: the answer, and whether
/// the query index answered it (the build skipped; said on stderr without `--quiet`).
fn query(p: &Path, cache: &Path, file: &Path, extra: &[&str]) -> (serde_json::Value, bool) {
    let mut args = vec![
        "query",
        p.to_str().unwrap(),
        file.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--top",
        "5",
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = csd(&args);
    let from_index = String::from_utf8_lossy(&out.stderr).contains("query index: none of");
    (json(&out), from_index)
}

fn class_of(dir: &Path, id: u64) -> String {
    let cla = std::fs::read_to_string(dir.join("data/demo.cla")).unwrap();
    let labels = mesh::labels::parse_cla(&cla).unwrap();
    labels.class_names[labels.class_of(id).unwrap()].clone()
}

/// `csd query` with a cloud: the dataset's own cloud files (one per format) are found at
/// distance 0 and fresh samplings of a body are a new shape of its class, against a cloud
/// database built with a non-default `[cloud]` section and against the meshes' database; a
/// mesh queries the cloud database; a bad query cloud is one line naming it.
#[test]
fn a_cloud_queries_a_cloud_database_and_a_mesh_database() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let meshes = demo_meshes(d);
    let cache = d.join("cache");
    let p = dataset(d, &meshes, "clouds", false, |_| true);
    age_tree(&d.join("clouds"), std::time::Duration::from_secs(3600));
    // The query must go through the pipeline's [cloud] section, as the dataset did.
    let set = ["--set", "cloud.neighbors=20"];
    let out_dir = d.join("out-clouds");
    let mut args = build_args(&p, &cache, &out_dir);
    args.extend_from_slice(&set);
    assert_eq!(json(&csd(&args))["clouds"], 18);
    // The dataset's own files (shape i is .xyz, .ply, .pcd for i mod 3 = 0, 1, 2): each
    // ranks itself first at distance 0 (the same cached artifacts) and gets its class. The
    // first query builds and writes the query index; the later ones are answered from it.
    for (n, (id, own)) in [(4u64, "0004.ply"), (9, "0009.xyz"), (14, "0014.pcd")]
        .into_iter()
        .enumerate()
    {
        let (r, from_index) = query(&p, &cache, &d.join("clouds").join(own), &set);
        assert_eq!(from_index, n > 0, "{own}");
        assert_eq!(r["results"][0]["shape"], format!("{id:04}").as_str(), "{r}");
        assert!(r["results"][0]["distance"].as_f64().unwrap() < 1e-12, "{r}");
        assert_eq!(r["predicted"], class_of(d, id).as_str(), "{r}");
    }
    // Fresh clouds (another sampling and size) of bodies of the class without a near-twin
    // (class_0; bodies of the twin classes 1 and 2 are confused by a resampling about half
    // of the time, as the baseline confuses them): a new shape, whose nearest shape and
    // predicted class are its body's, against the clouds and against the meshes.
    let fresh_dir = d.join("queries");
    std::fs::create_dir_all(&fresh_dir).unwrap();
    for id in [1u64, 3, 12] {
        let class = class_of(d, id);
        assert_eq!(class, "class_0");
        let m = mesh::read_mesh(&meshes[id as usize]).unwrap();
        let fresh = fresh_dir.join(format!("fresh{id}.xyz"));
        write_cloud(&fresh, sample_surface(&m, 3100, 1000 + id));
        let (r, from_index) = query(&p, &cache, &fresh, &set);
        assert!(from_index, "the dataset did not change");
        assert!(r["results"][0]["distance"].as_f64().unwrap() > 1e-6, "{r}");
        assert_eq!(r["results"][0]["class"], class.as_str(), "{r}");
        assert_eq!(r["predicted"], class.as_str(), "{r}");
        let (r, _) = query(&d.join("small.toml"), &cache, &fresh, &[]);
        assert_eq!(r["predicted"], class.as_str(), "against the meshes: {r}");
    }
    // The query page draws the query cloud and its 5 nearest clouds.
    let page = d.join("query.html");
    let fresh = fresh_dir.join("fresh1.xyz");
    let (r, _) = query(
        &p,
        &cache,
        &fresh,
        &[set[0], set[1], "--report", page.to_str().unwrap()],
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(html.matches("<figure class=\"slot").count(), 6, "{html}");
    assert_eq!(html.matches("<figure class=\"slot query\">").count(), 1);
    let first = r["results"][0]["shape"].as_str().unwrap();
    assert!(html.contains(&format!("<td>{first}</td>")), "{first}");
    // A mesh queries the cloud database.
    let (r, _) = query(&p, &cache, &meshes[12], &set);
    assert_eq!(r["predicted"], "class_0", "{r}");
    // A bad query cloud: one line naming the file, with the pipeline's cloud.neighbors (20).
    let few = fresh_dir.join("few.xyz");
    write_cloud(
        &few,
        (0..15).map(|i| [i as f64, (i * i) as f64, 1.0]).collect(),
    );
    let mut args = vec![
        "query",
        p.to_str().unwrap(),
        few.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(&set);
    let out = csd(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && !err.contains("panicked"), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error"))
        .unwrap_or_default();
    assert!(
        line.contains("few.xyz") && line.contains("at least 21 are needed"),
        "{err}"
    );
}

#[test]
fn out_of_range_cloud_settings_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out_dir = dir.path().join("out");
    for (set, want) in [
        (
            "cloud.neighbors=200",
            "cloud.neighbors must be in 3..=128, got 200",
        ),
        (
            "cloud.denoise=11",
            "cloud.denoise must be \"auto\" or 0..=10 passes, got 11",
        ),
        (
            "cloud.max_points=30",
            "cloud.max_points must exceed cloud.neighbors (30), got 30",
        ),
    ] {
        let mut args = build_args(&p, &cache, &out_dir);
        args.extend(["--set", set]);
        let out = csd(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{set}: {err}");
        assert!(
            !dir.path().join("data").exists(),
            "{set}: work before validation"
        );
    }
}

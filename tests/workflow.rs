//! Research workflow through the CLI: sweeps share the cache, queries rank a moved and
//! re-ordered database shape first, shards fill one cache for a final build.
mod common;
use common::*;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn variance_sweep_computes_eigenpairs_once() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let args = [
        "sweep",
        s(&p),
        "--grid",
        "descriptors.wks.variance=4,6,8",
        "--cache",
        s(&cache),
        "--out",
        s(&out),
        "--json",
        "--quiet",
    ];
    let v = json(&csd(&args));
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    assert_eq!(runs[1]["set"]["descriptors.wks.variance"], 6);
    let shapes = runs[0]["summary"]["shapes"].as_u64().unwrap();
    let total = |st: &str| v["stages"][st]["computed"].as_u64().unwrap();
    assert_eq!(
        total("eigen"),
        shapes,
        "each shape's eigenpairs computed once in all"
    );
    assert_eq!(total("sihks"), shapes);
    assert_eq!(total("wks"), 3 * shapes, "wks once per variance");
    // Each run counts its own needs: later runs reuse eigen.
    assert_eq!(stage(&runs[2]["summary"], "eigen"), (0, shapes));
    let again = json(&csd(&args));
    for st in STAGES {
        assert_eq!(
            again["stages"][st]["computed"], 0,
            "{st} recomputed by a repeated sweep"
        );
    }
}

#[test]
fn query_of_a_moved_reordered_database_shape_ranks_it_first() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    json(&csd(&[
        "build",
        s(&p),
        "--cache",
        s(&cache),
        "--out",
        s(&dir.path().join("o")),
        "--json",
        "--quiet",
    ]));
    let original = dir.path().join("data/0004.obj");
    let mesh = csd::mesh::read_mesh(&original).unwrap();
    // Rotate about an oblique axis, translate, and reverse the vertex order.
    let (c, sn) = (0.6f64, 0.8f64);
    let n = mesh.vertices.len();
    let vertices: Vec<[f64; 3]> = (0..n)
        .rev()
        .map(|i| {
            let [x, y, z] = mesh.vertices[i];
            [c * x - sn * y + 3.0, sn * x + c * y - 1.0, z + 0.5]
        })
        .collect();
    let faces = mesh
        .faces
        .iter()
        .rev()
        .map(|f| f.map(|i| (n - 1 - i as usize) as u32))
        .collect();
    let moved = csd::mesh::Mesh { vertices, faces };
    let qpath = dir.path().join("moved.obj");
    let mut f = std::fs::File::create(&qpath).unwrap();
    csd::mesh::write::write_obj(&moved, &mut f).unwrap();
    drop(f);
    let r = json(&csd(&[
        "query",
        s(&p),
        s(&qpath),
        "--cache",
        s(&cache),
        "--top",
        "3",
        "--json",
        "--quiet",
    ]));
    assert_eq!(r["results"][0]["shape"], "0004", "{r}");
    assert!(r["results"][0]["distance"].as_f64().unwrap() < 1e-3, "{r}");
    let cla = std::fs::read_to_string(dir.path().join("data/demo.cla")).unwrap();
    let labels = csd::mesh::labels::parse_cla(&cla).unwrap();
    let class = &labels.class_names[labels.class_of(4).unwrap()];
    assert_eq!(r["predicted"].as_str().unwrap(), class);
}

#[test]
fn query_index_skips_an_unchanged_dataset_and_notices_a_changed_file() {
    let dir = tempfile::tempdir().unwrap();
    let generated = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("o");
    json(&csd(&build_args(&generated, &cache, &out)));
    // A copy as a user's own folder (a generated one is rewritten to what it generates).
    let data = dir.path().join("mine");
    std::fs::create_dir(&data).unwrap();
    for e in std::fs::read_dir(dir.path().join("data")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), data.join(e.file_name())).unwrap();
    }
    let text = std::fs::read_to_string(&generated).unwrap();
    let text = text
        .replace("\"data", "\"mine")
        .replace("[dataset.generate]", "[dataset.unused]");
    let text: String = text
        .split("[dataset.unused]")
        .enumerate()
        .map(|(i, part)| match i {
            0 => part.to_string(),
            _ => part[part.find("[eigen]").unwrap()..].to_string(),
        })
        .collect();
    let p = dir.path().join("mine.toml");
    std::fs::write(&p, text).unwrap();
    json(&csd(&build_args(&p, &cache, &out)));
    age_tree(&data, std::time::Duration::from_secs(3600));
    let query_mesh = dir.path().join("q.obj");
    std::fs::copy(data.join("0004.obj"), &query_mesh).unwrap();
    let query = |cache: &Path| {
        let o = csd(&[
            "query",
            s(&p),
            s(&query_mesh),
            "--cache",
            s(cache),
            "--top",
            "4",
            "--json",
        ]);
        let from_index = String::from_utf8_lossy(&o.stderr).contains("query index: none of");
        (json(&o), from_index)
    };
    let (first, from_index) = query(&cache);
    assert!(!from_index, "no index before the first query");
    assert_eq!(first["results"][0]["shape"], "0004");
    let (second, from_index) = query(&cache);
    assert!(from_index, "an unchanged dataset is not read again");
    assert_eq!(first, second, "the index gives the built answer");

    // Another mesh in 0004's place, aged but with another time: read again, and the
    // answer is that of a fresh cache.
    std::fs::copy(data.join("0013.obj"), data.join("0004.obj")).unwrap();
    age_tree(&data, std::time::Duration::from_secs(7200));
    let (changed, from_index) = query(&cache);
    assert!(!from_index, "a changed file is noticed");
    let (fresh, _) = query(&dir.path().join("fresh"));
    assert_eq!(changed, fresh);
    assert_ne!(changed, first, "{changed}\n{first}");
    // And the rebuilt index is used again, also after a gc that keeps the pipeline.
    let (again, from_index) = query(&cache);
    assert!(from_index);
    assert_eq!(again, changed);
    let gc = csd(&["cache", "gc", "--keep", s(&p), "--cache", s(&cache)]);
    assert!(
        gc.status.success(),
        "{}",
        String::from_utf8_lossy(&gc.stderr)
    );
    let (after_gc, from_index) = query(&cache);
    assert!(from_index, "gc keeps the query index and database");
    assert_eq!(after_gc, changed);
}

#[test]
fn concurrent_shards_fill_the_cache_for_an_identical_final_build() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let single = dir.path().join("single");
    let one = json(&csd(&[
        "build",
        s(&p),
        "--cache",
        s(&single),
        "--out",
        s(&dir.path().join("o1")),
        "--json",
        "--quiet",
    ]));
    let shared = dir.path().join("shared");
    let exe = env!("CARGO_BIN_EXE_csd");
    // Shards 0..3 of 3 plus an overlapping repeat of shard 1, all at once.
    let children: Vec<_> = ["0/3", "1/3", "2/3", "1/3"]
        .iter()
        .map(|sh| {
            std::process::Command::new(exe)
                .args([
                    "build",
                    s(&p),
                    "--cache",
                    s(&shared),
                    "--shard",
                    sh,
                    "--json",
                    "--quiet",
                    "--jobs",
                    "1",
                ])
                .output_async()
        })
        .collect();
    let mut covered = 0;
    for (i, c) in children.into_iter().enumerate() {
        let out = c.wait_with_output().unwrap();
        let v = json(&out);
        if i < 3 {
            covered += v["shapes"].as_u64().unwrap();
        }
    }
    assert_eq!(covered, 18, "the shards partition the dataset");
    let fin = json(&csd(&[
        "build",
        s(&p),
        "--cache",
        s(&shared),
        "--out",
        s(&dir.path().join("o2")),
        "--json",
        "--quiet",
    ]));
    // With dataset.scale = "auto" (the default) shards compute the scale-free stages; the
    // final build derives the factor and computes only the descriptors and dataset stages.
    for st in ["mesh", "laplacian", "eigen"] {
        assert_eq!(stage(&fin, st).0, 0, "{st} recomputed after the shards");
    }
    for st in ["wks", "sihks"] {
        assert_eq!(stage(&fin, st), (18, 0), "{st} after the shards");
    }
    assert_eq!(
        format!("{}{}", one["baseline"], one["learned"]),
        format!("{}{}", fin["baseline"], fin["learned"])
    );
}

trait SpawnOutput {
    fn output_async(&mut self) -> std::process::Child;
}
impl SpawnOutput for std::process::Command {
    fn output_async(&mut self) -> std::process::Child {
        self.stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    }
}

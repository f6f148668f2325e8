//! Helpers shared by the `robust_*` integration tests (included with `#[path]`): run the
//! `csd` binary, write small datasets of perturbed icospheres with a `.cla`, and check the
//! one-line error contract. Compiled on its own as well, where it has no tests.
#![allow(dead_code)]
use csd::mesh::{write_obj, Mesh};
use csd::procedural::primitives::icosphere;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `csd` with `args` and collects its output.
pub fn csd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_csd"))
        .args(args)
        .env_remove("CSD_CACHE")
        .output()
        .expect("run csd")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts the failure contract: exit status non-zero, stderr is exactly one line that
/// starts with `error:` and contains every string of `names`, and nothing panicked.
/// Returns that line.
pub fn assert_one_error_line(out: &Output, names: &[&str], what: &str) -> String {
    let err = stderr(out);
    assert!(
        !out.status.success(),
        "{what}: expected failure, got success; stderr: {err}"
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "{what}: exit status {} (killed?) stderr: {err}",
        out.status
    );
    assert!(
        !err.contains("panicked") && !stdout(out).contains("panicked"),
        "{what}: {err}"
    );
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: stderr is not one line:\n{err}");
    let line = lines[0];
    assert!(line.starts_with("error: "), "{what}: {line}");
    for n in names {
        assert!(
            line.contains(n),
            "{what}: error line does not name {n:?}: {line}"
        );
    }
    line.to_string()
}

/// A unit icosphere stretched by `scale` along the axes and perturbed radially by a small
/// deterministic amount (`wobble` times a smooth function of the vertex index), so the
/// shapes of one class are distinct but close.
pub fn blob(subdivisions: u32, scale: [f64; 3], wobble: f64, seed: u64) -> Mesh {
    let mut m = icosphere(subdivisions);
    for (i, v) in m.vertices.iter_mut().enumerate() {
        let phase = (i as f64 * 0.618_033_988_75 + seed as f64 * 0.371).fract();
        let r = 1.0 + wobble * (2.0 * std::f64::consts::PI * phase).sin();
        for d in 0..3 {
            v[d] *= r * scale[d];
        }
    }
    m
}

/// Serialises a mesh as OBJ text.
pub fn obj_bytes(m: &Mesh) -> Vec<u8> {
    let mut b = Vec::new();
    write_obj(m, &mut b).expect("write to a Vec");
    b
}

/// Class shapes of the test datasets: spheres, and cigars stretched along x.
pub const SHAPES: [[f64; 3]; 3] = [[1.0, 1.0, 1.0], [2.2, 0.8, 0.8], [1.0, 1.6, 0.5]];

/// A dataset on disk: `dir/meshes/ID.obj`, `dir/labels.cla`, `dir/p.toml`.
pub struct Dataset {
    pub dir: PathBuf,
    /// Per class, its model ids.
    pub classes: Vec<Vec<u64>>,
}

impl Dataset {
    /// `per_class[c]` good blobs of subdivision `sub` in class `c` (class shape `SHAPES[c]`).
    /// Model ids are 0, 1, 2, ... in class order.
    pub fn new(dir: &Path, sub: u32, per_class: &[usize]) -> Dataset {
        let meshes = dir.join("meshes");
        std::fs::create_dir_all(&meshes).unwrap();
        let mut classes = Vec::new();
        let mut id = 0u64;
        for (c, &n) in per_class.iter().enumerate() {
            let mut ids = Vec::new();
            for _ in 0..n {
                let m = blob(sub, SHAPES[c % SHAPES.len()], 0.03, id);
                std::fs::write(meshes.join(format!("{id}.obj")), obj_bytes(&m)).unwrap();
                ids.push(id);
                id += 1;
            }
            classes.push(ids);
        }
        let d = Dataset {
            dir: dir.to_path_buf(),
            classes,
        };
        d.write_cla();
        d.write_pipeline("");
        d
    }

    pub fn meshes(&self) -> PathBuf {
        self.dir.join("meshes")
    }

    pub fn cla(&self) -> PathBuf {
        self.dir.join("labels.cla")
    }

    pub fn pipeline(&self) -> PathBuf {
        self.dir.join("p.toml")
    }

    pub fn cache(&self) -> PathBuf {
        self.dir.join("cache")
    }

    /// The next unused model id.
    pub fn next_id(&self) -> u64 {
        self.classes.iter().flatten().max().map_or(0, |m| m + 1)
    }

    /// Adds a file with the given bytes as model `id.ext` in class `class`; returns its path.
    pub fn add_file(&mut self, class: usize, ext: &str, bytes: &[u8]) -> PathBuf {
        let id = self.next_id();
        let path = self.meshes().join(format!("{id}.{ext}"));
        std::fs::write(&path, bytes).unwrap();
        self.classes[class].push(id);
        self.write_cla();
        path
    }

    /// Writes the PSB `.cla` for the current classes.
    pub fn write_cla(&self) {
        let total: usize = self.classes.iter().map(Vec::len).sum();
        let mut s = format!("PSB 1\n{} {total}\n", self.classes.len());
        for (c, ids) in self.classes.iter().enumerate() {
            s.push_str(&format!("\nclass{c} 0 {}\n", ids.len()));
            for id in ids {
                s.push_str(&format!("{id}\n"));
            }
        }
        std::fs::write(self.cla(), s).unwrap();
    }

    /// Writes the pipeline: small, fast parameters plus `extra` TOML appended at the end
    /// (extra tables only; override keys with `--set`).
    pub fn write_pipeline(&self, extra: &str) {
        let text = format!(
            r#"name = "robust"
[dataset]
meshes = "meshes"
labels = "labels.cla"
[eigen]
k = 12
[descriptors.wks]
dim = 20
[descriptors.sihks]
freqs = 10
[learn]
k = 1
outdim = 10
max_iter = 20
[eval]
train_ratio = 0.5
splits = 2
knn = 1
{extra}"#
        );
        std::fs::write(self.pipeline(), text).unwrap();
    }

    /// `csd build` of the pipeline into this dataset's cache with `--json`; extra arguments
    /// after. Not `--quiet`, so build-log lines (repairs) reach stderr.
    pub fn build(&self, extra: &[&str]) -> Output {
        self.build_in(&self.cache(), extra)
    }

    pub fn build_in(&self, cache: &Path, extra: &[&str]) -> Output {
        let out = self.dir.join("out");
        let p = self.pipeline();
        let mut args = vec![
            "build",
            p.to_str().unwrap(),
            "--cache",
            cache.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        csd(&args)
    }
}

/// The JSON summary of a successful build.
pub fn summary(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "csd failed: {}\n{}",
        out.status,
        stderr(out)
    );
    assert!(!stderr(out).contains("panicked"), "{}", stderr(out));
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

/// Artifacts computed by a build, per stage name.
pub fn computed(summary: &serde_json::Value, stage: &str) -> u64 {
    summary["stages"][stage]["computed"].as_u64().unwrap_or(0)
}

/// Sum of the computed counts of the per-shape stages.
pub fn per_shape_computed(summary: &serde_json::Value) -> u64 {
    [
        "mesh",
        "laplacian",
        "eigen",
        "wks",
        "sihks",
        "hks",
        "pooled",
    ]
    .iter()
    .map(|s| computed(summary, s))
    .sum()
}

/// The results of a build (baseline and learned metrics), for equality checks.
pub fn results(summary: &serde_json::Value) -> String {
    format!("{}|{}", summary["baseline"], summary["learned"])
}

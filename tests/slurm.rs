//! A real Slurm run: a one-node cluster (tests/slurm/local-cluster.sh, as ../shared/SLURM.md)
//! started by this test and stopped afterwards, a 4-shard job array plus the dependent final
//! job from `csd slurm --submit`, compared with a one-process build of the same dataset.
//! Skips with a message where Slurm is not installed or the test does not run as root
//! (.ci/run installs Debian's slurm-wlm and munge).
mod common;

use common::{csd, json, small_demo, stage};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn have(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/local-cluster.sh")
}

/// Stops the daemons when the test ends, whether it passed or not.
struct Cluster(PathBuf);

impl Cluster {
    fn start(dir: &Path) -> Result<Cluster, String> {
        let o = Command::new(script())
            .args(["start", &dir.display().to_string()])
            .output()
            .map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(String::from_utf8_lossy(&o.stderr).into_owned());
        }
        Ok(Cluster(dir.to_path_buf()))
    }

    fn conf(&self) -> PathBuf {
        self.0.join("slurm.conf")
    }

    fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["log/ctld.log", "log/d.log"] {
            let text = std::fs::read_to_string(self.0.join(f)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            s.push_str(&format!(
                "--- {f}\n{}\n",
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            ));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(script())
            .args(["stop", &self.0.display().to_string()])
            .output();
    }
}

fn metrics(summary: &serde_json::Value) -> (serde_json::Value, serde_json::Value) {
    (summary["baseline"].clone(), summary["learned"].clone())
}

#[test]
fn slurm_array_of_four_shards_and_final_job_match_a_one_process_build() {
    for cmd in ["slurmctld", "slurmd", "sbatch", "munged"] {
        if !have(cmd) {
            eprintln!("skipping the Slurm test: `{cmd}` is not installed (apt-get install slurm-wlm munge)");
            return;
        }
    }
    if !is_root() {
        eprintln!("skipping the Slurm test: starting slurmctld/slurmd needs root");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let pipeline = small_demo(tmp.path(), 3, 6);
    let p = pipeline.to_str().unwrap();

    let reference_cache = tmp.path().join("ref-cache");
    let reference = json(&csd(&[
        "build",
        p,
        "--cache",
        reference_cache.to_str().unwrap(),
        "--json",
        "--quiet",
    ]));

    let cluster = match Cluster::start(&tmp.path().join("slurm")) {
        Ok(c) => c,
        Err(e) => panic!("could not start the one-node Slurm cluster: {e}"),
    };
    let cache = tmp.path().join("shared-cache");
    let out = tmp.path().join("out");
    let scripts = tmp.path().join("scripts");
    let t0 = Instant::now();
    let submitted = Command::new(env!("CARGO_BIN_EXE_csd"))
        .env("SLURM_CONF", cluster.conf())
        .args([
            "slurm",
            p,
            "--shards",
            "4",
            "--cpus",
            "1",
            "--time",
            "00:10:00",
            "--cache",
            cache.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--script",
            scripts.to_str().unwrap(),
            "--submit",
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&submitted.stdout).into_owned();
    assert!(
        submitted.status.success(),
        "csd slurm --submit failed: {}{}",
        said,
        String::from_utf8_lossy(&submitted.stderr)
    );
    let final_id = said
        .split_whitespace()
        .skip_while(|w| *w != "final")
        .nth(2)
        .unwrap_or_else(|| panic!("no final job id in: {said}"))
        .to_string();

    // Wait until the final job has left the queue.
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        let q = Command::new("squeue")
            .env("SLURM_CONF", cluster.conf())
            .args(["-h", "-o", "%i %T %r"])
            .output()
            .unwrap();
        let queue = String::from_utf8_lossy(&q.stdout).into_owned();
        if !queue.lines().any(|l| l.starts_with(&final_id)) {
            break;
        }
        assert!(
            !queue.contains("DependencyNeverSatisfied"),
            "a shard failed, the final job can never run:\n{queue}\n{}",
            cluster.logs()
        );
        assert!(
            Instant::now() < deadline,
            "Slurm jobs still queued after 10 minutes:\n{queue}\n{}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let wall = t0.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(out.join("final.json")).unwrap_or_else(|e| {
        panic!(
            "no final.json from the final job ({e}); logs in {}:\n{}",
            out.display(),
            cluster.logs()
        )
    });
    let fin: serde_json::Value = serde_json::from_str(&text).expect("final.json is JSON");
    // The shards computed the scale-free per-shape artifacts; the final job derives
    // dataset.scale = "auto" from them and computes the descriptors and dataset stages.
    let shapes = reference["shapes"].as_u64().unwrap();
    for s in ["mesh", "laplacian", "eigen"] {
        assert_eq!(stage(&fin, s), (0, shapes), "stage {s} in the final job");
    }
    for s in ["wks", "sihks"] {
        assert_eq!(stage(&fin, s), (shapes, 0), "stage {s} in the final job");
    }
    assert!(stage(&fin, "lmnn").0 > 0);
    assert_eq!(
        metrics(&fin),
        metrics(&reference),
        "Slurm build differs from one process"
    );
    let logs: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-shard-"))
        .collect();
    assert_eq!(logs.len(), 4, "one log per array task");
    let verify = csd(&["cache", "verify", "--cache", cache.to_str().unwrap()]);
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stderr)
    );
    eprintln!(
        "slurm: 4-shard array + final job on {shapes} shapes in {wall:.1} s wall (one-process build {:.1} s)",
        reference["seconds"].as_f64().unwrap_or(f64::NAN)
    );
}

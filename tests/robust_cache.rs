//! The cache under abuse: `kill -9` mid-build, corrupted and truncated artifacts, two builds
//! on one cache at once, an unwritable cache folder and a full disk. After each, the cache
//! verifies and a build gives exactly the metrics of an undisturbed one.
mod common;
#[path = "robust_support.rs"]
mod support;
use common::build_args;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;
use support::*;

/// The demo pipeline of `common::small_demo` at a resolution that makes a cold build take a
/// few seconds (so a kill lands inside it).
fn demo(dir: &Path, classes: usize, per_class: usize, resolution: usize) -> PathBuf {
    let p = common::small_demo(dir, classes, per_class);
    let text = std::fs::read_to_string(&p).unwrap();
    let text = text.replace("resolution = 32", &format!("resolution = {resolution}"));
    std::fs::write(&p, text).unwrap();
    p
}

fn spawn_build(pipeline: &Path, cache: &Path, out: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_csd"))
        .args(build_args(pipeline, cache, out))
        .env_remove("CSD_CACHE")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn csd")
}

/// `csd cache verify` must pass: every artifact file is complete and hashes right.
fn assert_verifies(cache: &Path, what: &str) -> String {
    let out = csd(&["cache", "verify", "--cache", cache.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{what}: cache verify failed:\n{}{}",
        stdout(&out),
        stderr(&out)
    );
    assert!(
        stdout(&out).contains(" 0 corrupt"),
        "{what}: {}",
        stdout(&out)
    );
    stdout(&out)
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Artifact files (`.bin`) of one stage.
fn artifacts(cache: &Path, stage: &str) -> Vec<PathBuf> {
    files_under(&cache.join(stage))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "bin"))
        .collect()
}

fn temporaries(cache: &Path) -> Vec<PathBuf> {
    files_under(cache)
        .into_iter()
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(".tmp-"))
        })
        .collect()
}

#[test]
fn kill_9_at_any_moment_then_rerun_matches_an_uninterrupted_build() {
    // Reference: an undisturbed build in its own folder.
    let ref_dir = tempfile::tempdir().unwrap();
    let p_ref = demo(ref_dir.path(), 4, 8, 48);
    let reference = summary(&csd(&build_args(
        &p_ref,
        &ref_dir.path().join("cache"),
        &ref_dir.path().join("out"),
    )));

    let dir = tempfile::tempdir().unwrap();
    let p = demo(dir.path(), 4, 8, 48);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    // The first kill lands in the demo generation, the later ones among the shapes; each
    // restart resumes from what the killed process left.
    let mut interrupted = 0;
    for (i, delay_ms) in [300u64, 1500, 1500, 2500].into_iter().enumerate() {
        let mut child = spawn_build(&p, &cache, &out);
        std::thread::sleep(Duration::from_millis(delay_ms));
        let finished_first = child.try_wait().unwrap().is_some();
        let _ = child.kill(); // SIGKILL
        let status = child.wait().unwrap();
        if finished_first {
            eprintln!("kill {i}: the build had already finished ({status})");
        } else {
            interrupted += 1;
            eprintln!("kill {i}: killed after {delay_ms} ms ({status})");
        }
        let v = assert_verifies(&cache, &format!("after kill {i}"));
        eprintln!("kill {i}: {}", v.trim());
    }
    let after = summary(&csd(&build_args(&p, &cache, &out)));
    assert_eq!(
        results(&after),
        results(&reference),
        "the resumed build gives the undisturbed build's metrics"
    );
    assert_verifies(&cache, "after the resumed build");
    if interrupted == 0 {
        eprintln!(
            "note: every build finished before its kill (fast machine); atomicity unexercised"
        );
    } else {
        // Something was left to do after the kills (the last kill interrupted a build).
        eprintln!("{interrupted} of 4 builds were killed mid-run");
    }
    // A warm rerun computes nothing: the killed builds left only complete artifacts.
    let warm = summary(&csd(&build_args(&p, &cache, &out)));
    assert_eq!(per_shape_computed(&warm), 0);
    assert_eq!(results(&warm), results(&reference));
}

#[test]
fn two_concurrent_builds_on_one_cache_are_both_correct() {
    let ref_dir = tempfile::tempdir().unwrap();
    let p_ref = demo(ref_dir.path(), 4, 6, 32);
    let reference = summary(&csd(&build_args(
        &p_ref,
        &ref_dir.path().join("cache"),
        &ref_dir.path().join("out"),
    )));

    // Both processes also generate the demo data into the same folder at once.
    let dir = tempfile::tempdir().unwrap();
    let p = demo(dir.path(), 4, 6, 32);
    let cache = dir.path().join("cache");
    let a = spawn_build(&p, &cache, &dir.path().join("out-a"));
    let b = spawn_build(&p, &cache, &dir.path().join("out-b"));
    for (name, child) in [("a", a), ("b", b)] {
        let out = child.wait_with_output().unwrap();
        let s = summary(&out);
        assert_eq!(results(&s), results(&reference), "build {name}");
    }
    assert_verifies(&cache, "after two concurrent builds");
    assert!(temporaries(&cache).is_empty(), "{:?}", temporaries(&cache));
    let warm = summary(&csd(&build_args(&p, &cache, &dir.path().join("out-c"))));
    assert_eq!(per_shape_computed(&warm), 0);
    assert_eq!(results(&warm), results(&reference));
}

#[test]
fn corrupt_and_truncated_artifacts_are_reported_and_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let d = Dataset::new(dir.path(), 2, &[4, 4]);
    let cold = summary(&d.build(&[]));
    let cache = d.cache();
    assert_verifies(&cache, "cold");

    let eigen = artifacts(&cache, "eigen");
    let lap = artifacts(&cache, "laplacian");
    assert_eq!((eigen.len(), lap.len()), (8, 8));
    // A flipped bit in the middle of a payload, a cut-off file, a file replaced by garbage.
    let mut bytes = std::fs::read(&eigen[3]).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&eigen[3], &bytes).unwrap();
    let bytes = std::fs::read(&eigen[5]).unwrap();
    std::fs::write(&eigen[5], &bytes[..bytes.len() - 7]).unwrap();
    std::fs::write(
        &lap[0],
        "not an artifact, but long enough for a header. ".repeat(4),
    )
    .unwrap();

    let out = csd(&["cache", "verify", "--cache", cache.to_str().unwrap()]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "verify fails on a corrupt cache"
    );
    let report = stdout(&out);
    eprintln!("{report}{}", stderr(&out));
    for (path, why) in [
        (&eigen[3], "content hash mismatch"),
        (&eigen[5], "truncated"),
        (&lap[0], "bad magic"),
    ] {
        assert!(
            report
                .lines()
                .any(|l| l.contains(path.to_str().unwrap()) && l.contains(why)),
            "verify names {} ({why}): {report}",
            path.display()
        );
    }
    assert!(report.contains("3 corrupt"), "{report}");
    assert_one_error_line(&out, &[cache.to_str().unwrap(), "3 corrupt"], "verify");

    // A build that needs none of them (everything downstream is stored) is unaffected.
    assert_eq!(results(&summary(&d.build(&[]))), results(&cold));

    // A build that reads them (a new WKS variance loads every eigenbasis and, for pooling,
    // every laplacian) reports each, recomputes exactly those, and gets a clean cache's numbers.
    let set = ["--set", "descriptors.wks.variance=4.5"];
    let fresh = summary(&d.build_in(&dir.path().join("fresh"), &set));
    let out = d.build(&set);
    let log = stderr(&out);
    let s = summary(&out);
    for path in [&eigen[3], &eigen[5], &lap[0]] {
        assert!(
            log.lines()
                .any(|l| l.contains(path.to_str().unwrap()) && l.contains("recomputing")),
            "the build log names {}: {log}",
            path.display()
        );
    }
    eprintln!("{log}");
    assert_eq!(computed(&s, "eigen"), 2);
    assert_eq!(computed(&s, "laplacian"), 1);
    assert_eq!(computed(&s, "mesh"), 0);
    assert_eq!(computed(&s, "wks"), 8);
    assert_eq!(results(&s), results(&fresh));
    assert_verifies(&cache, "after recomputing");
}

/// Whether this process runs as root (permission bits do not stop root).
fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(2).map(|e| e == "0"))
        })
        .unwrap_or(false)
}

#[test]
fn unwritable_cache_folder_is_a_clear_error_without_partial_artifacts() {
    let dir = tempfile::tempdir().unwrap();
    let d = Dataset::new(dir.path(), 1, &[4, 4]);

    // The cache folder cannot be created: its parent is a regular file.
    let plain = dir.path().join("plain-file");
    std::fs::write(&plain, b"x").unwrap();
    let bad = plain.join("cache");
    let out = d.build_in(&bad, &[]);
    let line = assert_one_error_line(
        &out,
        &[bad.to_str().unwrap(), "--cache"],
        "cache under a file",
    );
    eprintln!("[cache under a file] {line}");

    // The cache opens but one stage's folder cannot be written (a file is in its place):
    // the build stops with the path, and what was written before is complete.
    let cache = dir.path().join("cache2");
    std::fs::create_dir_all(&cache).unwrap();
    std::fs::write(cache.join("eigen"), b"in the way").unwrap();
    let out = d.build_in(&cache, &[]);
    let eigen = cache.join("eigen");
    let line = assert_one_error_line(
        &out,
        &[eigen.to_str().unwrap(), "cannot write"],
        "stage folder",
    );
    eprintln!("[stage folder unwritable] {line}");
    assert!(temporaries(&cache).is_empty(), "{:?}", temporaries(&cache));
    std::fs::remove_file(&eigen).unwrap();
    assert_verifies(&cache, "after the failed build");
    let s = summary(&d.build_in(&cache, &[]));
    assert_eq!(s["shapes"], 8);

    // Read-only permissions: only meaningful when not root.
    if is_root() {
        eprintln!(
            "skipped the read-only-folder case: running as root, which permissions do not stop"
        );
        return;
    }
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.path().join("ro-cache");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let out = d.build_in(&ro, &[]);
    let line = assert_one_error_line(&out, &[ro.to_str().unwrap(), "--cache"], "read-only cache");
    eprintln!("[read-only cache] {line}");
    assert!(files_under(&ro).is_empty());
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// A tiny tmpfs mounted for the test and unmounted on drop (needs root and mount rights).
struct TinyFs(PathBuf);

impl TinyFs {
    fn mount(at: &Path, size: &str) -> Result<TinyFs, String> {
        std::fs::create_dir_all(at).map_err(|e| e.to_string())?;
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if out.status.success() {
            Ok(TinyFs(at.to_path_buf()))
        } else {
            Err(String::from_utf8_lossy(&out.stderr).trim().to_string())
        }
    }
}

impl Drop for TinyFs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn full_disk_is_a_clear_error_without_partial_artifacts() {
    let dir = tempfile::tempdir().unwrap();
    let d = Dataset::new(dir.path(), 2, &[4, 4]);
    let cache = dir.path().join("tiny");
    if !is_root() {
        eprintln!("skipped: mounting a tiny tmpfs needs root");
        return;
    }
    let fs = match TinyFs::mount(&cache, "96k") {
        Ok(fs) => fs,
        Err(e) => {
            eprintln!("skipped: cannot mount a tiny tmpfs here: {e}");
            return;
        }
    };
    let out = d.build_in(&cache, &[]);
    let line = assert_one_error_line(
        &out,
        &[
            cache.to_str().unwrap(),
            "cannot write",
            "No space left on device",
        ],
        "full disk",
    );
    eprintln!("[full disk] {line}");
    assert!(temporaries(&cache).is_empty(), "{:?}", temporaries(&cache));
    assert_verifies(&cache, "after the full disk");
    // A full disk is not a bad shape: --keep-going must not skip shapes for it.
    let out = d.build_in(&cache, &["--keep-going"]);
    assert_one_error_line(
        &out,
        &[cache.to_str().unwrap(), "No space left on device"],
        "full disk with --keep-going",
    );
    assert!(temporaries(&cache).is_empty(), "{:?}", temporaries(&cache));
    assert_verifies(&cache, "after the full disk with --keep-going");
    drop(fs);
    // The same build into a folder with room succeeds.
    let s = summary(&d.build_in(&dir.path().join("roomy"), &[]));
    assert_eq!(s["shapes"], 8);
}

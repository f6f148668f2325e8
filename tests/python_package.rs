//! The Python package (`python/`): installs it with pip into a virtual environment under
//! `target/python-venv` (created once, then reused) and runs its pytest suite, which
//! compares it with this crate's CLI (`CSD_BIN`) and with scipy and scikit-learn.
//!
//! Needs python3 with `venv` and PyPI for numpy, scipy, scikit-learn, pytest and maturin
//! (only the first run downloads them); without them it prints why and skips. The
//! extension is compiled into `target/python` (its own target folder: incremental
//! rebuilds, and no lock shared with the `cargo test` that runs this).
use std::path::{Path, PathBuf};
use std::process::Command;

/// Test dependencies (trimesh only for the duck-typing test: the package does not need it).
const PACKAGES: [&str; 6] = [
    "maturin>=1.5,<2",
    "numpy",
    "scipy",
    "scikit-learn",
    "pytest",
    "trimesh",
];

fn skip(why: &str) {
    println!("skipping the Python package tests: {why}");
}

fn ok(cmd: &mut Command) -> Result<(), String> {
    match cmd.output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "{:?} failed ({}):\n{}{}",
            cmd,
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )),
        Err(e) => Err(format!("{cmd:?}: {e}")),
    }
}

/// The venv's interpreter, creating the venv and installing the test dependencies when
/// needed; `Err` says why the tests cannot run here.
fn venv(root: &Path) -> Result<PathBuf, String> {
    let venv = root.join("target/python-venv");
    let python = venv.join("bin/python");
    if !python.is_file() {
        let base = std::env::var("CSD_PYTHON").unwrap_or_else(|_| "python3".into());
        ok(Command::new(&base).args(["-c", "import sys; assert sys.version_info >= (3, 9)"]))
            .map_err(|e| format!("no python3 >= 3.9 ({e})"))?;
        ok(Command::new(&base).arg("-m").arg("venv").arg(&venv))
            .map_err(|e| format!("python3 -m venv does not work ({e})"))?;
    }
    let have = "import maturin, numpy, scipy, sklearn, pytest, trimesh";
    if ok(Command::new(&python).args(["-c", have])).is_err() {
        ok(Command::new(&python)
            .args(["-m", "pip", "install", "--quiet"])
            .args(PACKAGES))
        .map_err(|e| format!("cannot install {PACKAGES:?} with pip ({e})"))?;
    }
    Ok(python)
}

/// PATH with the venv's bin folder first: maturin's build hook runs `maturin` from PATH.
fn path_with(python: &Path) -> std::ffi::OsString {
    let bin = python.parent().unwrap_or(Path::new(".")).to_path_buf();
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&rest))).unwrap_or(rest)
}

#[test]
fn python_package_passes_its_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = match venv(root) {
        Ok(p) => p,
        Err(why) => return skip(&why),
    };
    // The package's own install (the README's `pip install ./python`), without build
    // isolation so that the venv's maturin builds it and no download is needed.
    let t = std::time::Instant::now();
    let install = ok(Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "--no-build-isolation"])
        .args(["--force-reinstall", "--no-deps"])
        .arg(root.join("python"))
        .env("PATH", path_with(&python))
        .env("CARGO_TARGET_DIR", root.join("target/python")));
    if let Err(e) = install {
        panic!("pip install ./python failed: {e}");
    }
    println!("pip install ./python: {:.1} s", t.elapsed().as_secs_f64());
    let status = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root.join("python/tests"))
        .env("CSD_BIN", env!("CARGO_BIN_EXE_csd"))
        .current_dir(root)
        .status()
        .expect("pytest starts");
    assert!(status.success(), "the Python package's pytest suite failed");
}

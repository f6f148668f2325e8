//! The Python package (`python/`) as a wheel: `maturin build` packs it once from this
//! target folder (python/ is a member of this workspace, so the library and its
//! dependencies compiled for `cargo test` are reused: only pyo3, numpy and the extension
//! compile here), then
//! - `python_package_passes_its_tests`: the wheel installed into `TARGET/python-venv`
//!   (made once, then reused) passes the package's pytest suite, which compares it with
//!   this crate's CLI (`CSD_BIN`) and with scipy and scikit-learn;
//! - `wheel_installs_and_runs_without_rust`: the wheel installed into a new venv, with
//!   neither cargo nor rustc on PATH, gives a `csd` command that prints what the binary
//!   prints and exits as it does, and an `import csd` whose build gives the same summary.
//!
//! Needs python3 with `venv` and PyPI for maturin, numpy, scipy, scikit-learn, pytest and
//! trimesh (downloaded once into `TARGET/python-wheelhouse`, then installed from there);
//! without them it prints why and skips.
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The tools venv's packages (trimesh only for the duck-typing test; the wheel itself
/// needs numpy, scipy and scikit-learn, from its metadata).
const PACKAGES: [&str; 6] = [
    "maturin>=1.5,<2",
    "numpy",
    "scipy",
    "scikit-learn",
    "pytest",
    "trimesh",
];

/// How far the shared setup got: `Skip` is a missing python3 / venv / PyPI (the test
/// passes with a message), `Fail` a broken wheel build.
#[derive(Clone, Debug)]
enum Setup<T> {
    Ready(T),
    Skip(String),
    Fail(String),
}

fn skip(why: &str) {
    println!("skipping the Python package tests: {why}");
}

fn output(cmd: &mut Command) -> Result<Output, String> {
    match cmd.output() {
        Ok(o) if o.status.success() => Ok(o),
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

fn ok(cmd: &mut Command) -> Result<(), String> {
    output(cmd).map(|_| ())
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The target folder this test was built in and its profile folder (`release` or
/// `debug`): this binary is `TARGET/PROFILE/deps/python_package-HASH`.
fn target() -> (PathBuf, String) {
    let exe = std::env::current_exe().expect("the test binary's path");
    let profile_dir = exe.parent().and_then(Path::parent).expect("TARGET/PROFILE");
    let profile = profile_dir
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    (profile_dir.parent().unwrap().to_path_buf(), profile)
}

/// PATH with `bin` first: maturin runs cargo, pip runs maturin's hooks from PATH.
fn path_with(bin: &Path) -> OsString {
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(bin.to_path_buf()).chain(std::env::split_paths(&rest)))
        .unwrap_or(rest)
}

/// A new venv at `dir` (removed first when `fresh`); `Err` when python3 or venv fail.
fn make_venv(dir: &Path, fresh: bool) -> Result<PathBuf, String> {
    let python = dir.join("bin/python");
    if fresh {
        let _ = std::fs::remove_dir_all(dir);
    }
    if !python.is_file() {
        let base = std::env::var("CSD_PYTHON").unwrap_or_else(|_| "python3".into());
        ok(Command::new(&base).args(["-c", "import sys; assert sys.version_info >= (3, 9)"]))
            .map_err(|e| format!("no python3 >= 3.9 ({e})"))?;
        ok(Command::new(&base).arg("-m").arg("venv").arg(dir))
            .map_err(|e| format!("python3 -m venv does not work ({e})"))?;
    }
    Ok(python)
}

/// `TARGET/python-wheelhouse`: the wheels of PACKAGES and of their dependencies,
/// downloaded once (the tests' only use of PyPI); both venvs install from it offline.
fn wheelhouse(python: &Path) -> Result<PathBuf, String> {
    let dir = target().0.join("python-wheelhouse");
    let marker = dir.join("complete");
    // Wheels are per interpreter: the marker names the packages and the venv's Python.
    let version = output(Command::new(python).args(["-c", "import sys; print(sys.version)"]))?;
    let want = format!(
        "{}\n{}",
        PACKAGES.join("\n"),
        String::from_utf8_lossy(&version.stdout)
    );
    if std::fs::read_to_string(&marker).ok().as_deref() != Some(&*want) {
        ok(Command::new(python)
            .args(["-m", "pip", "download", "--quiet", "--dest"])
            .arg(&dir)
            .args(PACKAGES))
        .map_err(|e| format!("cannot download {PACKAGES:?} with pip ({e})"))?;
        std::fs::write(&marker, &want).map_err(|e| format!("{}: {e}", marker.display()))?;
    }
    Ok(dir)
}

/// `python -m pip install` from the wheelhouse only.
fn pip_install(python: &Path, wheelhouse: &Path) -> Command {
    let mut c = Command::new(python);
    c.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--no-index",
        "--find-links",
    ])
    .arg(wheelhouse);
    c
}

/// The tools venv `TARGET/python-venv` with maturin and the test dependencies, and the
/// wheelhouse.
fn tools() -> Setup<(PathBuf, PathBuf)> {
    static TOOLS: OnceLock<Setup<(PathBuf, PathBuf)>> = OnceLock::new();
    TOOLS
        .get_or_init(|| {
            let python = match make_venv(&target().0.join("python-venv"), false) {
                Ok(p) => p,
                Err(why) => return Setup::Skip(why),
            };
            let wheelhouse = match wheelhouse(&python) {
                Ok(w) => w,
                Err(why) => return Setup::Skip(why),
            };
            let have = "import maturin, numpy, scipy, sklearn, pytest, trimesh";
            if ok(Command::new(&python).args(["-c", have])).is_err() {
                if let Err(e) = ok(pip_install(&python, &wheelhouse).args(PACKAGES)) {
                    return Setup::Fail(format!("cannot install {PACKAGES:?}: {e}"));
                }
            }
            Setup::Ready((python, wheelhouse))
        })
        .clone()
}

/// The wheel, built once per run by `maturin build` (the README's command) into
/// `TARGET/python-wheel/`, with this test's profile and target folder.
fn wheel() -> Setup<PathBuf> {
    static WHEEL: OnceLock<Setup<PathBuf>> = OnceLock::new();
    WHEEL
        .get_or_init(|| {
            let python = match tools() {
                Setup::Ready((p, _)) => p,
                Setup::Skip(why) => return Setup::Skip(why),
                Setup::Fail(e) => return Setup::Fail(e),
            };
            let (target, profile) = target();
            let out = target.join("python-wheel");
            let _ = std::fs::remove_dir_all(&out);
            let profile_arg = if profile == "release" {
                "release"
            } else {
                "dev"
            };
            let t = std::time::Instant::now();
            let built = output(
                Command::new(python.with_file_name("maturin"))
                    .args(["build", "--profile", profile_arg, "--interpreter"])
                    .arg(&python)
                    .arg("--out")
                    .arg(&out)
                    .current_dir(root().join("python"))
                    .env("PATH", path_with(python.parent().unwrap()))
                    .env("CARGO_TARGET_DIR", &target),
            );
            let log = match built {
                Ok(o) => String::from_utf8_lossy(&o.stderr).into_owned(),
                Err(e) => return Setup::Fail(format!("maturin build failed: {e}")),
            };
            // What it compiled: pyo3, numpy and the extension on a first run, never csd's
            // dependencies (those of `cargo test`).
            let compiled: Vec<&str> = log
                .lines()
                .filter_map(|l| l.trim().strip_prefix("Compiling "))
                .collect();
            println!(
                "maturin build: {:.1} s, compiled {compiled:?}",
                t.elapsed().as_secs_f64()
            );
            let wheels: Vec<PathBuf> = std::fs::read_dir(&out)
                .map(|d| d.flatten().map(|e| e.path()).collect())
                .unwrap_or_default();
            match wheels.as_slice() {
                [w] => Setup::Ready(w.clone()),
                _ => Setup::Fail(format!(
                    "expected one wheel in {}: {wheels:?}",
                    out.display()
                )),
            }
        })
        .clone()
}

fn ready<T>(s: Setup<T>) -> Option<T> {
    match s {
        Setup::Ready(t) => Some(t),
        Setup::Skip(why) => {
            skip(&why);
            None
        }
        Setup::Fail(e) => panic!("{e}"),
    }
}

#[test]
fn python_package_passes_its_tests() {
    let (Some((python, _)), Some(wheel)) = (ready(tools()), ready(wheel())) else {
        return;
    };
    ok(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--force-reinstall",
            "--no-deps",
        ])
        .arg(&wheel))
    .unwrap_or_else(|e| panic!("pip install of the wheel failed: {e}"));
    let t = std::time::Instant::now();
    let status = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root().join("python/tests"))
        .env("CSD_BIN", env!("CARGO_BIN_EXE_csd"))
        .current_dir(root())
        .status()
        .expect("pytest starts");
    println!("pytest: {:.1} s", t.elapsed().as_secs_f64());
    assert!(status.success(), "the Python package's pytest suite failed");
}

/// The README's demo pipeline (`pipelines/demo.toml`, 60 generated shapes), its data
/// folder moved beside the copy.
fn demo_pipeline() -> String {
    let demo = std::fs::read_to_string(root().join("pipelines/demo.toml")).unwrap();
    assert!(
        demo.contains("\"../data/demo"),
        "pipelines/demo.toml moved its data"
    );
    demo.replace("\"../data/demo", "\"data")
}

/// A JSON summary with the values of its timing keys (`seconds`, `shapes_per_second`:
/// the only fields that legitimately differ between two builds) replaced by 0.
fn without_timings(json: &str) -> String {
    let re = regex::Regex::new(r#"("(?:seconds|shapes_per_second)": )[-0-9.eE+]+"#).unwrap();
    re.replace_all(json, "${1}0").into_owned()
}

/// The environment of a machine without Rust: PATH without any folder holding cargo,
/// rustc or rustup, and no CARGO* / RUSTUP* / RUSTC* variable (cargo sets many for tests).
fn without_rust(cmd: &mut Command) -> &mut Command {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let kept: Vec<PathBuf> = std::env::split_paths(&path)
        .filter(|d| {
            !["cargo", "rustc", "rustup"]
                .iter()
                .any(|t| d.join(t).exists())
        })
        .collect();
    for (k, _) in std::env::vars_os() {
        let k = k.to_string_lossy();
        if ["CARGO", "RUSTUP", "RUSTC", "RUSTDOC"]
            .iter()
            .any(|p| k.starts_with(p))
        {
            cmd.env_remove(&*k);
        }
    }
    cmd.env("PATH", std::env::join_paths(kept).unwrap())
}

/// (stdout, stderr, exit status) of `cmd`.
fn run(cmd: &mut Command) -> (String, String, Option<i32>) {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (text(&o.stdout), text(&o.stderr), o.status.code())
}

#[test]
fn wheel_installs_and_runs_without_rust() {
    let (Some((_, wheelhouse)), Some(wheel)) = (ready(tools()), ready(wheel())) else {
        return;
    };
    let (target, _) = target();
    let venv = target.join("python-wheel-venv");
    let python = match make_venv(&venv, true) {
        Ok(p) => p,
        Err(why) => return skip(&why),
    };
    // Everything from here on runs as on a machine without Rust.
    let no_rust = |program: &Path| {
        let mut c = Command::new(program);
        without_rust(&mut c);
        c
    };
    let which =
        "import shutil; assert not any(map(shutil.which, ['cargo', 'rustc'])), 'Rust on PATH'";
    ok(no_rust(&python).args(["-c", which])).unwrap();
    // The wheel as a user installs it, its dependencies (numpy, scipy, scikit-learn)
    // found through its metadata in the wheelhouse.
    let t = std::time::Instant::now();
    ok(without_rust(&mut pip_install(&python, &wheelhouse)).arg(&wheel))
        .unwrap_or_else(|e| panic!("pip install of the wheel failed: {e}"));
    let have = "import numpy, scipy, sklearn";
    ok(no_rust(&python).args(["-c", have])).expect("the wheel's dependencies installed");
    println!(
        "new venv with the wheel: {:.1} s",
        t.elapsed().as_secs_f64()
    );
    // One abi3 wheel; on Linux x86-64 (glibc) with the manylinux tag of the newest glibc
    // symbols it links, as auditwheel would give it.
    let name = wheel.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with("csd-0.1.0-cp39-abi3-"), "{name}");
    if cfg!(all(
        target_os = "linux",
        target_arch = "x86_64",
        target_env = "gnu"
    )) {
        let tag = regex::Regex::new(r"-manylinux_2_[0-9]+_x86_64(\.manylinux[^.]*)*\.whl$");
        assert!(tag.unwrap().is_match(&name), "{name}");
    }
    let csd_py = venv.join("bin/csd");
    let csd_rs = Path::new(env!("CARGO_BIN_EXE_csd"));
    assert!(csd_py.is_file(), "the wheel installed no csd command");

    let dir = tempfile::tempdir().unwrap();
    let pipeline = dir.path().join("demo.toml");
    std::fs::write(&pipeline, demo_pipeline()).unwrap();
    // One build each, on caches of their own; the Rust binary first generates the data.
    let build = |csd: &Path, name: &str| {
        let d = dir.path();
        run(no_rust(csd)
            .arg("build")
            .arg(&pipeline)
            .args(["--json", "--quiet", "--cache"])
            .arg(d.join(format!("cache-{name}")))
            .arg("--out")
            .arg(d.join(format!("out-{name}"))))
    };
    let rs = build(csd_rs, "rs");
    assert_eq!(rs.2, Some(0), "csd build failed: {}", rs.1);
    let py = build(&csd_py, "py");
    assert_eq!(py.2, Some(0), "the wheel's csd build failed: {}", py.1);
    assert!(rs.0.contains("\"shapes\": 60"), "{}", rs.0);
    assert_eq!(without_timings(&py.0), without_timings(&rs.0));
    assert_eq!(py.1, rs.1, "stderr");

    // The same bytes and exit status for help, version, a usage error and a bad file.
    let missing = dir.path().join("missing.toml");
    let cases: [Vec<OsString>; 5] = [
        vec!["--help".into()],
        vec!["build".into(), "--help".into()],
        vec!["--version".into()],
        vec!["build".into(), "--no-such-flag".into()],
        vec!["build".into(), missing.into()],
    ];
    for args in &cases {
        let rs = run(no_rust(csd_rs).args(args));
        let py = run(no_rust(&csd_py).args(args));
        assert_eq!(py, rs, "csd {args:?}");
    }
    assert_eq!(run(no_rust(csd_rs).args(&cases[3])).2, Some(2));
    assert_eq!(run(no_rust(csd_rs).args(&cases[4])).2, Some(1));

    // `csd slurm` writes job scripts that call the command that wrote them.
    let slurm = |csd: &Path, name: &str| {
        let script = dir.path().join(format!("slurm-{name}"));
        let (_, err, code) = run(no_rust(csd)
            .arg("slurm")
            .arg(&pipeline)
            .args(["--shards", "2", "--cache"])
            .arg(dir.path().join("cache-rs"))
            .arg("--script")
            .arg(&script));
        assert_eq!(code, Some(0), "csd slurm: {err}");
        std::fs::read_to_string(script.join("shards.sh")).unwrap()
    };
    let (jobs_rs, jobs_py) = (slurm(csd_rs, "rs"), slurm(&csd_py, "py"));
    let own = |p: &Path| format!("CSD='{}'", p.canonicalize().unwrap().display());
    assert!(jobs_py.contains(&own(&csd_py)), "{jobs_py}");
    assert_eq!(
        jobs_py.replace(&own(&csd_py), ""),
        jobs_rs.replace(&own(csd_rs), "")
    );

    // One Python call: csd.build gives the binary's summary (all but the timings).
    let script = r#"
import json, sys, csd
drop = lambda s: {k: v for k, v in s.items() if k not in ("seconds", "shapes_per_second")}
stages = lambda s: {k: {**v, "seconds": 0} for k, v in s["stages"].items()}
s = csd.build(sys.argv[1], cache=sys.argv[2])
ref = json.loads(open(sys.argv[3]).read())
assert {**drop(s), "stages": stages(s)} == {**drop(ref), "stages": stages(ref)}, (s, ref)
print("same summary", s["learned"]["accuracy"])
"#;
    let out = output(
        no_rust(&python)
            .args(["-c", script])
            .arg(&pipeline)
            .arg(dir.path().join("cache-python"))
            .arg(dir.path().join("out-rs/summary.json")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("{}", String::from_utf8_lossy(&out.stdout).trim());
}

//! Writes a seeded "messy" copy of a labelled mesh folder (closed manifold meshes named by
//! their PSB model id, plus one `.cla`): every mesh re-triangulated on its own, then one
//! corruption per mesh cycling over clean, unwelded, stl, debris, holes, nonmanifold,
//! flipped. The logic is in `messy_gen.rs`; this is the command line.
//!
//! ```sh
//! cargo run --release --example messy -- SRC_DIR OUT_DIR [--seed S] [--per-class N]
//!     [--only KIND | --every KIND] [--jobs J]
//! ```
//!
//! `--every KIND` gives every mesh that corruption instead of the cycled one (a one-kind
//! stress set, e.g. all 300 humans with holes, to measure one repair on its own).
//!
//! OUT_DIR (created; must be empty) gets `ID.obj` / `ID.stl` (same stems as the sources),
//! the `.cla` (same file name, the generated ids only) and `manifest.txt`. The same seed
//! gives the same bytes, for any `--jobs`.
#[path = "messy_gen.rs"]
mod messy_gen;

use messy_gen::{Job, Kind, KINDS};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

const USAGE: &str =
    "usage: messy SRC_DIR OUT_DIR [--seed S] [--per-class N] [--only KIND | --every KIND] [--jobs J]\n\
                     kinds: clean unwelded stl debris holes nonmanifold flipped";

/// A generated file's manifest line, vertices and faces, or why it failed.
type Outcome = Result<(String, usize, usize), String>;

struct Args {
    src: PathBuf,
    out: PathBuf,
    seed: u64,
    per_class: Option<usize>,
    only: Option<Kind>,
    every: Option<Kind>,
    jobs: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut pos = Vec::new();
    let mut seed = 1;
    let mut per_class = None;
    let mut only = None;
    let mut every = None;
    let mut jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--seed" => {
                seed = value("--seed")?
                    .parse()
                    .map_err(|e| format!("--seed: {e}"))?
            }
            "--per-class" => {
                per_class = Some(
                    value("--per-class")?
                        .parse()
                        .map_err(|e| format!("--per-class: {e}"))?,
                )
            }
            "--only" => {
                let k = value("--only")?;
                only = Some(Kind::from_name(&k).ok_or(format!("--only: unknown kind {k:?}"))?);
            }
            "--every" => {
                let k = value("--every")?;
                every = Some(Kind::from_name(&k).ok_or(format!("--every: unknown kind {k:?}"))?);
            }
            "--jobs" => {
                jobs = value("--jobs")?
                    .parse()
                    .map_err(|e| format!("--jobs: {e}"))?;
                jobs = jobs.max(1);
            }
            "-h" | "--help" => return Err(String::new()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            _ => pos.push(PathBuf::from(a)),
        }
    }
    let [src, out] = <[PathBuf; 2]>::try_from(pos).map_err(|_| "need SRC_DIR and OUT_DIR")?;
    if only.is_some() && every.is_some() {
        return Err("--only and --every exclude each other".into());
    }
    Ok(Args {
        src,
        out,
        seed,
        per_class,
        only,
        every,
        jobs,
    })
}

/// The one `.cla` in `dir` and the mesh files (obj/off/ply) by model id.
fn scan(dir: &Path) -> Result<(PathBuf, BTreeMap<u64, PathBuf>), String> {
    let mut cla = Vec::new();
    let mut meshes = BTreeMap::new();
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for e in entries {
        let p = e.map_err(|e| e.to_string())?.path();
        let ext = p
            .extension()
            .and_then(|x| x.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if ext == "cla" {
            cla.push(p);
        } else if csd::mesh::MeshFormat::from_path(&p).is_some() {
            let id = p
                .file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| s.parse().ok());
            if let Some(id) = id {
                if let Some(other) = meshes.insert(id, p.clone()) {
                    return Err(format!(
                        "model id {id}: both {} and {}",
                        other.display(),
                        p.display()
                    ));
                }
            }
        }
    }
    match &cla[..] {
        [one] => Ok((one.clone(), meshes)),
        _ => Err(format!(
            "{}: expected exactly one .cla file, found {}",
            dir.display(),
            cla.len()
        )),
    }
}

fn run(args: Args) -> Result<(), String> {
    let t0 = Instant::now();
    let (cla_path, meshes) = scan(&args.src)?;
    let cla_text =
        std::fs::read_to_string(&cla_path).map_err(|e| format!("{}: {e}", cla_path.display()))?;
    let listing =
        messy_gen::cla_listing(&cla_text).map_err(|e| format!("{}: {e}", cla_path.display()))?;
    let mut jobs = messy_gen::plan(&listing, args.per_class, args.only);
    if let Some(kind) = args.every {
        jobs.iter_mut().for_each(|j| j.kind = kind);
    }
    for j in &jobs {
        if !meshes.contains_key(&j.id) {
            return Err(format!("model id {} of the .cla has no mesh file", j.id));
        }
    }
    if args.out.exists()
        && std::fs::read_dir(&args.out)
            .map_err(|e| format!("{}: {e}", args.out.display()))?
            .next()
            .is_some()
    {
        return Err(format!("{}: not empty", args.out.display()));
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;

    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; jobs.len()]);
    let work = |job: &Job| -> Outcome {
        let path = &meshes[&job.id];
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_owned();
        let src = csd::mesh::read_mesh(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let g = messy_gen::generate(&src, job, args.seed, &stem)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let file = format!("{stem}.{}", g.ext);
        messy_gen::write_file(&args.out.join(&file), &g.bytes)
            .map_err(|e| format!("{file}: {e}"))?;
        Ok((
            messy_gen::manifest_line(job, &file, &g),
            g.vertices,
            g.faces,
        ))
    };
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(jobs.len()).max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let r = work(job);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());

    // Manifest in model id order; per-kind summary.
    let mut lines: Vec<(u64, String)> = Vec::new();
    let mut per_kind: BTreeMap<usize, (usize, Vec<usize>, Vec<usize>)> = BTreeMap::new();
    for (job, r) in jobs.iter().zip(results) {
        let (line, nv, nf) = r.unwrap_or_else(|| Err("not generated".into()))?;
        lines.push((job.id, line));
        let k = KINDS.iter().position(|&k| k == job.kind).unwrap_or(0);
        let e = per_kind.entry(k).or_default();
        e.0 += 1;
        e.1.push(nv);
        e.2.push(nf);
    }
    lines.sort();
    let mut manifest = format!(
        "# messy copy of {} (seed {}); columns: id file kind vertices faces details\n",
        args.src.display(),
        args.seed
    );
    for (_, l) in &lines {
        manifest.push_str(l);
        manifest.push('\n');
    }
    messy_gen::write_file(&args.out.join("manifest.txt"), manifest.as_bytes())
        .map_err(|e| e.to_string())?;
    let cla_name = cla_path.file_name().unwrap_or_default();
    messy_gen::write_file(
        &args.out.join(cla_name),
        messy_gen::cla_text(&listing, &jobs).as_bytes(),
    )
    .map_err(|e| e.to_string())?;

    for (k, (n, nv, nf)) in per_kind {
        let range = |v: &[usize]| {
            let lo = v.iter().min().copied().unwrap_or(0);
            let hi = v.iter().max().copied().unwrap_or(0);
            let mean = v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
            format!("{lo}-{hi} (mean {mean:.0})")
        };
        println!(
            "{:<12} {n:>4} files, vertices {}, faces {}",
            KINDS[k].name(),
            range(&nv),
            range(&nf)
        );
    }
    println!(
        "{} meshes written to {} in {:.1} s ({} threads)",
        jobs.len(),
        args.out.display(),
        t0.elapsed().as_secs_f64(),
        args.jobs
    );
    Ok(())
}

fn main() -> ExitCode {
    match parse_args() {
        Err(e) => {
            if !e.is_empty() {
                eprintln!("messy: {e}");
            }
            eprintln!("{USAGE}");
            ExitCode::from(2)
        }
        Ok(args) => match run(args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("messy: {e}");
                ExitCode::FAILURE
            }
        },
    }
}

//! The command line: parses arguments, calls the engine, prints. Nothing else.
mod progress;
mod table;

use crate::engine::{self, BuildOptions, Engine};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(name = "csd", version, about = "Non-rigid 3D shape retrieval with CSD + LMNN, as an incremental build")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Build a pipeline: per-shape descriptors, LMNN, metrics (cached, incremental).
    Build(BuildArgs),
    /// Print the smallest eigenvalues of a mesh's cotangent Laplacian (lumped mass).
    Spectrum(SpectrumArgs),
    /// Inspect, verify or clean the artifact cache.
    Cache(CacheArgs),
}

#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    /// Cache folder (default: $CSD_CACHE, else ./cache).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bars and no build-log lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct BuildArgs {
    /// The pipeline file (TOML).
    pub pipeline: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Output folder for summary.json (default: out/NAME).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a pipeline key, e.g. --set descriptors.wks.variance=4.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print the JSON summary on stdout (and nothing else there).
    #[arg(long)]
    pub json: bool,
    /// Skip shapes that fail (reported) instead of stopping at the first.
    #[arg(long)]
    pub keep_going: bool,
}

#[derive(Args, Debug)]
pub struct SpectrumArgs {
    pub mesh: PathBuf,
    /// Number of eigenpairs.
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Global scale applied to the vertices first.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Shift of the shift-invert solver.
    #[arg(long, default_value_t = -1e-5)]
    pub shift: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CacheArgs {
    #[command(subcommand)]
    pub action: CacheAction,
    #[arg(long, global = true)]
    pub cache: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum CacheAction {
    /// Artifacts and bytes per stage.
    Stats,
    /// Check every artifact's content hash.
    Verify,
}

/// Resolves the cache folder: flag, then $CSD_CACHE, then ./cache.
pub fn cache_dir(flag: &Option<PathBuf>) -> PathBuf {
    flag.clone()
        .or_else(|| std::env::var_os("CSD_CACHE").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("cache"))
}

/// Runs the CLI; returns the process exit code. Errors are printed as one line.
pub fn run(cli: Cli) -> i32 {
    let r = match cli.command {
        Command::Build(a) => build(a),
        Command::Spectrum(a) => spectrum(a),
        Command::Cache(a) => cache(a),
    };
    match r {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            1
        }
    }
}

fn one_line(e: &anyhow::Error) -> String {
    e.to_string().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

fn build(a: BuildArgs) -> anyhow::Result<()> {
    let lp = engine::load(&a.pipeline, &a.sets)?;
    let bars = Arc::new(progress::Bars::new(a.common.quiet));
    let mut eng = Engine::new(&cache_dir(&a.common.cache), a.common.jobs, bars.clone())?;
    let opts = BuildOptions { jobs: a.common.jobs, keep_going: a.keep_going };
    let summary = eng.build(&lp, &opts)?;
    drop(eng);
    drop(bars);
    let out = a.out.unwrap_or_else(|| Path::new("out").join(&lp.pipeline.name));
    write_json(&out.join("summary.json"), &summary)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", table::summary_table(&summary));
        if !a.common.quiet {
            eprintln!("summary written to {}", out.join("summary.json").display());
        }
    }
    Ok(())
}

/// Writes JSON atomically (temporary file + rename).
fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", dir.display()))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    serde_json::to_writer_pretty(&mut tmp, value)?;
    tmp.persist(path).map_err(|e| anyhow::anyhow!("{}: cannot write: {}", path.display(), e.error))?;
    Ok(())
}

fn spectrum(a: SpectrumArgs) -> anyhow::Result<()> {
    let at = a.mesh.display().to_string();
    let s = crate::engine::spectrum::spectrum(&a.mesh, a.k, a.scale, a.shift).map_err(|e| anyhow::anyhow!("{at}: {e}"))?;
    for n in &s.notes {
        eprintln!("{n}");
    }
    if a.json {
        let v = serde_json::json!({"vertices": s.vertices, "faces": s.faces, "eigenvalues": s.eigenvalues});
        println!("{v}");
    } else {
        println!("{at}: {} vertices, {} faces; {} smallest eigenvalues:", s.vertices, s.faces, s.eigenvalues.len());
        for (i, l) in s.eigenvalues.iter().enumerate() {
            println!("{i:>5} {l:.10e}");
        }
    }
    Ok(())
}

fn cache(a: CacheArgs) -> anyhow::Result<()> {
    let dir = cache_dir(&a.cache);
    let store = engine::store::Store::open(&dir)?;
    let entries = store.list().map_err(|e| anyhow::anyhow!("{}: cannot list: {e}", dir.display()))?;
    match a.action {
        CacheAction::Stats => {
            let mut per: std::collections::BTreeMap<String, (usize, u64)> = Default::default();
            let mut tmp = (0usize, 0u64);
            for e in &entries {
                if e.temporary {
                    tmp.0 += 1;
                    tmp.1 += e.bytes;
                    continue;
                }
                let x = per.entry(e.stage.clone()).or_default();
                x.0 += 1;
                x.1 += e.bytes;
            }
            println!("{:<10} {:>9} {:>12}", "stage", "artifacts", "bytes");
            for (stage, (n, b)) in &per {
                println!("{stage:<10} {n:>9} {b:>12}");
            }
            if tmp.0 > 0 {
                println!("{:<10} {:>9} {:>12}  (interrupted writes; never read)", "temporary", tmp.0, tmp.1);
            }
        }
        CacheAction::Verify => {
            let mut bad = 0;
            let mut n = 0;
            for e in entries.iter().filter(|e| !e.temporary) {
                n += 1;
                if let Err(why) = store.verify_entry(e) {
                    bad += 1;
                    println!("corrupt: {} ({why})", e.path.display());
                }
            }
            println!("{n} artifacts checked, {bad} corrupt");
            if bad > 0 {
                anyhow::bail!("{}: {bad} corrupt artifacts (a build recomputes them)", dir.display());
            }
        }
    }
    Ok(())
}

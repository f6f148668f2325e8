//! The command line: parses arguments, calls the engine, prints. Nothing else.
mod bench;
pub mod progress;
mod table;

use crate::engine::{self, BuildOptions, Engine};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "csd",
    version,
    about = "Non-rigid 3D shape retrieval with CSD + LMNN, as an incremental build"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Build a pipeline: per-shape descriptors, LMNN, metrics (cached, incremental).
    Build(BuildArgs),
    /// Build every combination of parameter values, sharing one cache.
    Sweep(SweepArgs),
    /// Rank a new mesh or point cloud against a built pipeline's dataset in the learned space.
    Query(QueryArgs),
    /// Write a Slurm job array (one job per shard) plus a dependent final build.
    Slurm(SlurmArgs),
    /// Print the smallest eigenvalues of a mesh's or a point cloud's Laplacian (lumped mass).
    ///
    /// The file goes through the mesh or point-cloud stage with the options below first; the
    /// operator is the robust Laplacian for a mesh by default and the star operator for a
    /// cloud (`--cloud-operator`).
    Spectrum(SpectrumArgs),
    /// Draw a mesh or a point cloud in its canonical view as a PNG (the report's thumbnail
    /// renderer).
    Render(RenderArgs),
    /// Inspect, verify or clean the artifact cache.
    Cache(CacheArgs),
    /// Time the per-shape stages on meshes and point clouds (no cache): medians per size
    /// class, peak memory.
    Bench(bench::BenchArgs),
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
    /// Compute only the per-shape artifacts of shard I of N (0-based), no dataset stages.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<engine::build::Shard>,
    /// Also write OUT/report.html (tables and figures, one self-contained file).
    #[arg(long)]
    pub report: bool,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    pub pipeline: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
    /// KEY=V1,V2,... (repeatable; the cartesian product is built). Lists: a|b.
    #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true)]
    pub grids: Vec<String>,
    /// Fixed overrides applied to every run.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print the sweep's JSON (every run's summary) on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Skip shapes that fail (reported) instead of stopping at the first, in every run.
    #[arg(long)]
    pub keep_going: bool,
    /// Output folder for sweep.json (default: out/NAME-sweep).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write OUT/report.html (runs table, each metric against each swept key).
    #[arg(long)]
    pub report: bool,
}

#[derive(Args, Debug)]
pub struct QueryArgs {
    /// The pipeline file (TOML) whose dataset is searched; it is built first if needed.
    pub pipeline: PathBuf,
    /// The query: a mesh or a point-cloud file.
    pub mesh: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Number of ranked shapes to print.
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Override a pipeline key, e.g. --set cloud.neighbors=20 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print the answer as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also write an HTML page with the query's picture and its top N as pictures.
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The mesh or point-cloud file (.obj, .off, .ply, .stl, .xyz, .pts, .txt, .pcd).
    pub mesh: PathBuf,
    /// Output PNG file.
    #[arg(short, long, value_name = "FILE.png")]
    pub output: PathBuf,
    /// Image side in pixels.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Turn about the shape's vertical axis, degrees.
    #[arg(long, default_value_t = crate::render::ViewParams::THUMBNAIL.yaw, allow_negative_numbers = true)]
    pub yaw: f64,
    /// Tilt towards the viewer, degrees.
    #[arg(long, default_value_t = crate::render::ViewParams::THUMBNAIL.pitch, allow_negative_numbers = true)]
    pub pitch: f64,
    /// Which connected components to keep (`mesh.components`).
    #[arg(long, default_value = "largest", value_parser = ["largest", "all"])]
    pub components: String,
}

#[derive(Args, Debug)]
pub struct SlurmArgs {
    pub pipeline: PathBuf,
    /// Number of shards (array tasks).
    #[arg(long)]
    pub shards: u64,
    /// Slurm partition of every job (#SBATCH --partition; default: the cluster's).
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit per job, Slurm syntax (e.g. 01:00:00).
    #[arg(long, default_value = "01:00:00")]
    pub time: String,
    /// CPUs per task (also the --jobs of each csd).
    #[arg(long, default_value_t = 2)]
    pub cpus: usize,
    /// Cache folder shared by all jobs (default: $CSD_CACHE, else ./cache, made absolute).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Where to write the scripts shards.sh and final.sh (default: out/NAME-slurm).
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Output folder of the final build: logs, final.json (default: out/NAME).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Submit with sbatch (array, then the final job with --dependency=afterok).
    #[arg(long)]
    pub submit: bool,
    /// Override a pipeline key in every job (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}
#[derive(Args, Debug)]
pub struct SpectrumArgs {
    /// The mesh or point-cloud file (.obj, .off, .ply, .stl, .xyz, .pts, .txt, .pcd).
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
    /// Spectrum slices solved in parallel (1 = one shift; 0 = chosen from the mesh and its
    /// factor's size, as the pipeline does). Slices factorise once each, which costs more
    /// than it saves on large meshes; the result does not depend on the thread count and
    /// agrees with 1 slice to ~1e-13.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub slices: u32,
    /// The operator (`laplacian.kind`).
    #[arg(long, default_value = "robust", value_parser = ["robust", "cotan"])]
    pub laplacian: String,
    /// Which connected components to keep (`mesh.components`).
    #[arg(long, default_value = "largest", value_parser = ["largest", "all"])]
    pub components: String,
    /// Close boundary loops of at most this many edges (`mesh.fill_holes`; 0: none).
    #[arg(long, default_value_t = crate::engine::config::DEFAULT_FILL_HOLES)]
    pub fill_holes: usize,
    /// Point clouds: neighbours of each local triangulation (`cloud.neighbors`).
    #[arg(long, default_value_t = crate::cloud::DEFAULT_NEIGHBOURS as u32,
          value_parser = clap::value_parser!(u32).range(3..=128))]
    pub neighbors: u32,
    /// Point clouds: the noise projection (`cloud.denoise`): "auto" (one pass where the
    /// cloud is noisy) or 0..=10 passes.
    #[arg(long, default_value = "auto", value_parser = denoise_of)]
    pub denoise: crate::engine::config::DenoiseCfg,
    /// Point clouds: the operator (`cloud.operator`): each point's Delaunay star, the stars
    /// with tangent-plane Voronoi cells as mass (spectra closest to the surface's), or Sharp &
    /// Crane's as robust-laplacian 1.1 builds it.
    #[arg(long = "cloud-operator", default_value = "stars", value_parser = ["stars", "cells", "reference"])]
    pub cloud_operator: String,
    /// Print the eigenvalues and the mesh's counts as one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CacheArgs {
    #[command(subcommand)]
    pub action: CacheAction,
    /// Cache folder (default: $CSD_CACHE, else ./cache).
    #[arg(long, global = true)]
    pub cache: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum CacheAction {
    /// Artifacts and bytes per stage.
    Stats,
    /// Check every artifact's content hash.
    Verify,
    /// Remove artifacts that none of the given pipelines reaches, and/or older ones.
    Gc(GcArgs),
}

#[derive(Args, Debug)]
pub struct GcArgs {
    /// Keep what these pipelines reach (nothing is computed to find it).
    #[arg(long = "keep", value_name = "PIPELINE")]
    pub keep: Vec<PathBuf>,
    /// Only remove artifacts not modified for this many days.
    #[arg(long, value_name = "DAYS")]
    pub older_than: Option<f64>,
    /// Print what would be removed without removing it.
    #[arg(long)]
    pub dry_run: bool,
}

/// Resolves the cache folder: flag, then $CSD_CACHE, then ./cache.
pub fn cache_dir(flag: &Option<PathBuf>) -> PathBuf {
    flag.clone()
        .or_else(|| std::env::var_os("CSD_CACHE").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("cache"))
}

/// Runs `f` on a worker of a fresh rayon pool (threads as for the global pool, e.g.
/// `RAYON_NUM_THREADS`): the numeric kernels' `rayon::join`s then split work across the
/// pool's threads instead of handing every half to the pool from outside it.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> anyhow::Result<R> {
    Ok(worker_pool()?.install(f))
}

/// A rayon pool with as many threads as the global one.
pub fn worker_pool() -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(rayon::current_num_threads())
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start worker threads: {e}"))
}

/// Runs the CLI; returns the process exit code. Errors are printed as one line.
pub fn run(cli: Cli) -> i32 {
    run_as(cli, None)
}

/// `csd ARGS...` run from another program (the Python package's `csd` command): parses
/// `args` (program name first) as the binary does and runs it; returns the exit status.
/// `program` is what `csd slurm`'s scripts call (the binary calls itself).
pub fn run_args(args: Vec<std::ffi::OsString>, program: PathBuf) -> i32 {
    match Cli::try_parse_from(args) {
        Ok(cli) => run_as(cli, Some(program)),
        Err(e) => {
            // What `Cli::parse` prints (help, version or the usage error) and its status.
            let _ = e.print();
            e.exit_code()
        }
    }
}

fn run_as(cli: Cli, program: Option<PathBuf>) -> i32 {
    let r = match cli.command {
        Command::Build(a) => build(a),
        Command::Sweep(a) => sweep(a),
        Command::Query(a) => query(a),
        Command::Slurm(a) => slurm(a, program),
        Command::Spectrum(a) => spectrum(a),
        Command::Render(a) => render(a),
        Command::Cache(a) => cache(a),
        Command::Bench(a) => bench::run(a),
    };
    match r {
        Ok(()) => 0,
        // A closed pipe (e.g. `| head`) is not an error of ours.
        Err(e) if is_broken_pipe(&e) => 0,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            1
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Writes to stdout, returning an error (not panicking) when the pipe is closed.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*)?
    }};
}

fn one_line(e: &anyhow::Error) -> String {
    e.to_string()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

fn build(a: BuildArgs) -> anyhow::Result<()> {
    let lp = engine::load(&a.pipeline, &a.sets)?;
    let bars = Arc::new(progress::Bars::new(a.common.quiet));
    let mut eng = Engine::new(&cache_dir(&a.common.cache), a.common.jobs, bars.clone())?;
    let opts = BuildOptions {
        jobs: a.common.jobs,
        keep_going: a.keep_going,
    };
    if let Some(shard) = a.shard {
        let s = eng.build_shard(&lp, &opts, shard)?;
        drop(eng);
        drop(bars);
        if a.json {
            out!("{}", serde_json::to_string_pretty(&s)?);
        } else {
            out!(
                "{} shard {}: {} of {} shapes, {:.2} s ({:.1} shapes/s)",
                s.pipeline,
                s.shard,
                s.shapes,
                s.dataset_shapes,
                s.seconds,
                s.shapes_per_second
            );
            for (name, c) in s.stages.ordered() {
                out!(
                    "{:<10} {:>9} computed {:>7} reused",
                    name,
                    c.computed,
                    c.reused
                );
            }
        }
        return Ok(());
    }
    let mut summary = eng.build(&lp, &opts)?;
    let report = if a.report {
        // Pictures need meshes: a pipeline of imported descriptors gets no gallery.
        let thumbnails = if lp.pipeline.dataset.descriptors.is_none() {
            let all: Vec<usize> = (0..summary.shapes).collect();
            let (t, count) = eng.thumbnails(&all, &crate::render::ViewParams::THUMBNAIL)?;
            summary.stages.0.insert("thumbnail".to_string(), count);
            Some(t.iter().map(|a| a.png.clone()).collect())
        } else {
            None
        };
        let data = crate::report::build_report_data(&eng, &lp, &summary, thumbnails)?;
        Some(crate::report::render_build_report(&data))
    } else {
        None
    };
    drop(eng);
    drop(bars);
    let out = a
        .out
        .unwrap_or_else(|| Path::new("out").join(&lp.pipeline.name));
    write_json(&out.join("summary.json"), &summary)?;
    if let Some(html) = report {
        write_report(&out.join("report.html"), &html, a.common.quiet)?;
    }
    if a.json {
        out!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        out!("{}", table::summary_table(&summary));
        if !a.common.quiet {
            eprintln!("summary written to {}", out.join("summary.json").display());
        }
    }
    Ok(())
}

/// Writes the HTML report atomically and says where it is.
fn write_report(path: &Path, html: &str, quiet: bool) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", dir.display()))?;
    crate::atomic_file::write_atomic(path, |f| std::io::Write::write_all(f, html.as_bytes()))
        .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))?;
    if !quiet {
        eprintln!("report written to {}", path.display());
    }
    Ok(())
}

/// Writes JSON atomically (temporary file + rename).
fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", dir.display()))?;
    crate::atomic_file::write_atomic(path, |f| {
        serde_json::to_writer_pretty(f, value).map_err(std::io::Error::other)
    })
    .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))?;
    Ok(())
}

fn spectrum(a: SpectrumArgs) -> anyhow::Result<()> {
    let at = a.mesh.display().to_string();
    use crate::engine::config::MeshCfg;
    let mesh_cfg = MeshCfg {
        components: components_of(&a.components),
        fill_holes: a.fill_holes,
        target_faces: None,
    };
    let laplacian = laplacian_cfg(&a.laplacian);
    let cloud_cfg = crate::engine::config::CloudCfg {
        neighbors: a.neighbors as usize,
        components: components_of(&a.components),
        denoise: a.denoise,
        operator: match a.cloud_operator.as_str() {
            "reference" => crate::engine::config::CloudOperator::Reference,
            "cells" => crate::engine::config::CloudOperator::Cells,
            _ => crate::engine::config::CloudOperator::Stars,
        },
        ..Default::default()
    };
    let s = on_pool(|| {
        crate::engine::spectrum::spectrum(
            &a.mesh,
            a.k,
            a.scale,
            a.shift,
            a.slices as usize,
            &mesh_cfg,
            &cloud_cfg,
            &laplacian,
        )
    })?
    .map_err(|e| anyhow::anyhow!("{at}: {e}"))?;
    for n in &s.notes {
        eprintln!("{n}");
    }
    if a.json {
        let v = serde_json::json!({"vertices": s.vertices, "faces": s.faces, "eigenvalues": s.eigenvalues});
        out!("{v}");
    } else {
        if s.faces == 0 {
            out!(
                "{at}: point cloud of {} points; {} smallest eigenvalues:",
                s.vertices,
                s.eigenvalues.len()
            );
        } else {
            out!(
                "{at}: {} vertices, {} faces; {} smallest eigenvalues:",
                s.vertices,
                s.faces,
                s.eigenvalues.len()
            );
        }
        for (i, l) in s.eigenvalues.iter().enumerate() {
            out!("{i:>5} {l:.10e}");
        }
    }
    Ok(())
}

/// `--components` (clap has checked it is `largest` or `all`).
/// `--denoise`: what `cloud.denoise` takes.
fn denoise_of(s: &str) -> Result<crate::engine::config::DenoiseCfg, String> {
    let d: crate::engine::config::DenoiseCfg = s.parse()?;
    d.problem().map_or(Ok(d), Err)
}

fn components_of(flag: &str) -> crate::engine::config::ComponentsCfg {
    use crate::engine::config::ComponentsCfg;
    if flag == "all" {
        ComponentsCfg::All
    } else {
        ComponentsCfg::Largest
    }
}

fn render(a: RenderArgs) -> anyhow::Result<()> {
    use crate::engine::config::MeshCfg;
    let mesh_cfg = MeshCfg {
        components: components_of(&a.components),
        ..MeshCfg::default()
    };
    let view = crate::render::ViewParams {
        size: a.size,
        yaw: a.yaw,
        pitch: a.pitch,
    };
    let cloud_cfg = crate::engine::config::CloudCfg {
        components: components_of(&a.components),
        ..Default::default()
    };
    let r = crate::engine::spectrum::render_file(&a.mesh, &mesh_cfg, &cloud_cfg, &view)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.mesh.display()))?;
    for n in &r.notes {
        eprintln!("{n}");
    }
    crate::atomic_file::write_atomic(&a.output, |f| std::io::Write::write_all(f, &r.png))
        .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", a.output.display()))?;
    Ok(())
}

fn cache(a: CacheArgs) -> anyhow::Result<()> {
    let dir = cache_dir(&a.cache);
    if let CacheAction::Gc(g) = &a.action {
        return gc(&dir, g);
    }
    let store = engine::store::Store::open(&dir)?;
    let entries = store
        .list()
        .map_err(|e| anyhow::anyhow!("{}: cannot list: {e}", dir.display()))?;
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
            out!("{:<10} {:>9} {:>12}", "stage", "artifacts", "bytes");
            for (stage, (n, b)) in &per {
                out!("{stage:<10} {n:>9} {b:>12}");
            }
            if tmp.0 > 0 {
                out!(
                    "{:<10} {:>9} {:>12}  (interrupted writes; never read)",
                    "temporary",
                    tmp.0,
                    tmp.1
                );
            }
        }
        CacheAction::Verify => {
            let mut bad = 0;
            let mut n = 0;
            for e in entries.iter().filter(|e| !e.temporary) {
                n += 1;
                if let Err(why) = store.verify_entry(e) {
                    bad += 1;
                    out!("corrupt: {} ({why})", e.path.display());
                }
            }
            out!("{n} artifacts checked, {bad} corrupt");
            if bad > 0 {
                anyhow::bail!(
                    "{}: {bad} corrupt artifacts (a build that needs one recomputes it)",
                    dir.display()
                );
            }
        }
        CacheAction::Gc(_) => {}
    }
    Ok(())
}

fn gc(dir: &Path, g: &GcArgs) -> anyhow::Result<()> {
    if g.keep.is_empty() && g.older_than.is_none() {
        anyhow::bail!(
            "cache gc: give --keep PIPELINE (keep what it reaches) and/or --older-than DAYS"
        );
    }
    let mut live = std::collections::BTreeSet::new();
    for p in &g.keep {
        let lp = engine::load(p, &[])?;
        let mut eng = Engine::dry(dir)?;
        live.extend(eng.reachable(&lp)?);
    }
    let store = engine::store::Store::open(dir)?;
    let entries = store
        .list()
        .map_err(|e| anyhow::anyhow!("{}: cannot list: {e}", dir.display()))?;
    let cutoff = g.older_than.map(|d| {
        std::time::SystemTime::now() - std::time::Duration::from_secs_f64(d.max(0.0) * 86400.0)
    });
    let (mut removed, mut bytes, mut kept) = (0usize, 0u64, 0usize);
    for e in &entries {
        let reached = e.key.is_some_and(|k| live.contains(&(e.stage.clone(), k)));
        let unreached = !g.keep.is_empty() && !reached;
        let old = match cutoff {
            Some(c) => std::fs::metadata(&e.path)
                .and_then(|m| m.modified())
                .map(|t| t < c)
                .unwrap_or(false),
            None => true,
        };
        // Temporary files of interrupted writes are garbage once old enough.
        let remove = if e.temporary {
            old
        } else {
            old && (g.keep.is_empty() || unreached)
        };
        if remove {
            removed += 1;
            bytes += e.bytes;
            if !g.dry_run {
                std::fs::remove_file(&e.path)
                    .map_err(|x| anyhow::anyhow!("{}: cannot remove: {x}", e.path.display()))?;
            }
        } else {
            kept += 1;
        }
    }
    let verb = if g.dry_run { "would remove" } else { "removed" };
    out!("{verb} {removed} files ({bytes} bytes), kept {kept}");
    Ok(())
}

fn sweep(a: SweepArgs) -> anyhow::Result<()> {
    let mut axes: Vec<(String, Vec<String>)> = Vec::new();
    for g in &a.grids {
        let (k, vs) =
            engine::config::split_set(g).map_err(|m| anyhow::anyhow!("--grid {g}: {m}"))?;
        let values: Vec<String> = vs
            .split(',')
            .map(|v| v.trim().to_string())
            .filter(|v| !v.is_empty())
            .collect();
        if values.is_empty() {
            anyhow::bail!("--grid {g}: no values (expected KEY=V1,V2,...)");
        }
        axes.push((k, values));
    }
    // Cartesian product, first axis slowest.
    let mut combos: Vec<Vec<String>> = vec![Vec::new()];
    for (_, values) in &axes {
        combos = combos
            .iter()
            .flat_map(|c| {
                values
                    .iter()
                    .map(move |v| [c.clone(), vec![v.clone()]].concat())
            })
            .collect();
    }
    // Validate every combination before computing anything.
    let mut loaded = Vec::new();
    for c in &combos {
        let mut sets = a.sets.clone();
        sets.extend(axes.iter().zip(c).map(|((k, _), v)| format!("{k}={v}")));
        loaded.push(engine::load(&a.pipeline, &sets)?);
    }
    let bars = Arc::new(progress::Bars::new(a.common.quiet));
    let mut eng = Engine::new(&cache_dir(&a.common.cache), a.common.jobs, bars.clone())?;
    let opts = BuildOptions {
        jobs: a.common.jobs,
        keep_going: a.keep_going,
    };
    let mut runs = Vec::new();
    let mut total = engine::summary::Stages::default();
    for (c, lp) in combos.iter().zip(&loaded) {
        let s = eng.build(lp, &opts)?;
        total.add(&s.stages);
        let set: serde_json::Map<String, serde_json::Value> = axes
            .iter()
            .zip(c)
            .map(|((k, _), v)| (k.clone(), toml_to_json(&engine::config::parse_value(v))))
            .collect();
        runs.push((c.clone(), set, s));
    }
    drop(eng);
    drop(bars);
    let name = loaded
        .first()
        .map(|l| l.pipeline.name.clone())
        .unwrap_or_default();
    let doc = serde_json::json!({
        "runs": runs.iter().map(|(_, set, s)| serde_json::json!({"set": set, "summary": s})).collect::<Vec<_>>(),
        "stages": total,
    });
    let out_dir = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{name}-sweep")));
    write_json(&out_dir.join("sweep.json"), &doc)?;
    if a.report {
        let data = crate::report::SweepData {
            keys: axes.iter().map(|(k, _)| k.clone()).collect(),
            runs: runs
                .iter()
                .map(|(c, _, s)| (c.clone(), s.clone()))
                .collect(),
        };
        let title = format!("csd sweep report: {name}");
        let html = crate::report::render_sweep_report(&title, &data);
        write_report(&out_dir.join("report.html"), &html, a.common.quiet)?;
    }
    if a.json {
        out!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let keys: Vec<&str> = axes.iter().map(|(k, _)| k.as_str()).collect();
    out!(
        "{}",
        table::sweep_table(
            &keys,
            &runs
                .iter()
                .map(|(c, _, s)| (c.clone(), s.clone()))
                .collect::<Vec<_>>(),
            &total
        )
    );
    Ok(())
}

fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

fn query(a: QueryArgs) -> anyhow::Result<()> {
    let lp = engine::load(&a.pipeline, &a.sets)?;
    let bars = Arc::new(progress::Bars::new(a.common.quiet));
    let mut eng = Engine::new(&cache_dir(&a.common.cache), a.common.jobs, bars.clone())?;
    let opts = BuildOptions {
        jobs: a.common.jobs,
        keep_going: false,
    };
    let r = eng.query(&lp, &opts, &a.mesh, a.top)?;
    let page = match &a.report {
        Some(path) => {
            let view = crate::render::ViewParams::THUMBNAIL;
            let which: Vec<usize> = r.results.iter().map(|h| h.index).collect();
            let (thumbs, _) = eng.thumbnails(&which, &view)?;
            let page = crate::report::QueryPage {
                title: format!("csd query: {}", a.mesh.display()),
                query: r.query.clone(),
                predicted: r.predicted.clone(),
                query_png: eng.file_thumbnail(&a.mesh, &view)?,
                results: r
                    .results
                    .iter()
                    .zip(&thumbs)
                    .map(|(h, t)| crate::report::QueryPageHit {
                        shape: h.shape.clone(),
                        class: h.class.clone(),
                        distance: h.distance,
                        png: t.png.clone(),
                    })
                    .collect(),
            };
            Some((path.clone(), crate::report::render_query_report(&page)))
        }
        None => None,
    };
    drop(eng);
    drop(bars);
    if let Some((path, html)) = page {
        write_report(&path, &html, a.common.quiet)?;
    }
    if a.json {
        out!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        out!("{}: predicted class {}", r.query, r.predicted);
        out!(
            "{:>4} {:<16} {:<16} {:>12}",
            "rank",
            "shape",
            "class",
            "distance"
        );
        for (i, h) in r.results.iter().enumerate() {
            out!(
                "{:>4} {:<16} {:<16} {:>12.6}",
                i + 1,
                h.shape,
                h.class,
                h.distance
            );
        }
    }
    Ok(())
}

fn slurm(a: SlurmArgs, program: Option<PathBuf>) -> anyhow::Result<()> {
    let lp = engine::load(&a.pipeline, &a.sets)?;
    if a.shards == 0 {
        anyhow::bail!("--shards must be >= 1");
    }
    let abs = |p: &Path| {
        std::fs::canonicalize(p).unwrap_or_else(|_| {
            std::env::current_dir()
                .map(|d| d.join(p))
                .unwrap_or(p.to_path_buf())
        })
    };
    let cache = cache_dir(&a.cache);
    std::fs::create_dir_all(&cache)
        .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", cache.display()))?;
    let exe = match program {
        Some(p) => p,
        None => std::env::current_exe()
            .map_err(|e| anyhow::anyhow!("cannot locate the csd binary: {e}"))?,
    };
    let spec = engine::slurm::SlurmSpec {
        name: lp.pipeline.name.clone(),
        csd: abs(&exe),
        pipeline: abs(&a.pipeline),
        cache: abs(&cache),
        out: abs(&a
            .out
            .clone()
            .unwrap_or_else(|| Path::new("out").join(&lp.pipeline.name))),
        shards: a.shards,
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus: a.cpus,
        sets: a.sets.clone(),
    };
    let dir = a
        .script
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-slurm", lp.pipeline.name)));
    let (array, final_job) = engine::slurm::write_scripts(&spec, &dir)
        .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    out!(
        "wrote {} (array of {} shards) and {} (final build)",
        array.display(),
        a.shards,
        final_job.display()
    );
    if a.submit {
        let ids = engine::slurm::submit(&array, &final_job)
            .map_err(|e| anyhow::anyhow!("sbatch: {e}"))?;
        out!(
            "submitted array job {} and final job {} (afterok)",
            ids.0,
            ids.1
        );
    }
    Ok(())
}

/// The `[laplacian]` section a `--laplacian robust|cotan` option names (defaults otherwise).
pub(crate) fn laplacian_cfg(kind: &str) -> crate::engine::config::LaplacianCfg {
    use crate::engine::config::{LaplacianCfg, LaplacianKind};
    LaplacianCfg {
        kind: if kind == "cotan" {
            LaplacianKind::Cotan
        } else {
            LaplacianKind::Robust
        },
        ..LaplacianCfg::default()
    }
}

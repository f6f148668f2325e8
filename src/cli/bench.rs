//! `csd bench`: parses its arguments, runs [`crate::bench`], prints a table or JSON.
use crate::bench::{self, BenchOptions};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Mesh or point-cloud files, or folders of them (.obj, .off, .ply, .stl, .xyz, .pts,
    /// .txt, .pcd).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Eigenpairs per shape.
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Time at most this many meshes (the first ones by path).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Global scale applied to the vertices first (the pipeline's dataset.scale).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Midpoint subdivisions (1:4 each) applied after reading, for bigger meshes.
    #[arg(long, default_value_t = 0)]
    pub subdivide: u32,
    /// Write each mesh as timed (after subdivision) as OBJ into this folder.
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// Spectrum slices of the eigensolver (the pipeline's eigen.slices: 0 = chosen per mesh
    /// from the factor's size, 1 = one shift).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub slices: u32,
    /// The operator (`laplacian.kind`; the pipeline default is robust).
    #[arg(long, default_value = "robust", value_parser = ["robust", "cotan"])]
    pub laplacian: String,
    /// Per-shape timings, eigenvalues and class medians as one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if !(a.scale.is_finite() && a.scale > 0.0) {
        anyhow::bail!("--scale must be a finite number > 0, got {}", a.scale);
    }
    let mut files = bench::collect_meshes(&a.paths).map_err(anyhow::Error::msg)?;
    if let Some(l) = a.limit {
        files.truncate(l);
    }
    if let Some(d) = &a.write {
        std::fs::create_dir_all(d)
            .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", d.display()))?;
    }
    let opts = BenchOptions {
        k: a.k,
        scale: a.scale,
        subdivide: a.subdivide,
        write_dir: a.write.clone(),
        slices: a.slices as usize,
        laplacian: super::laplacian_cfg(&a.laplacian),
    };
    let mut timings = Vec::with_capacity(files.len());
    let pool = super::worker_pool()?;
    for f in &files {
        let t = pool
            .install(|| bench::bench_shape(f, &opts))
            .map_err(anyhow::Error::msg)?;
        if !a.json {
            eprintln!(
                "{}: {} vertices, eigen {:.3} s wall, {:.3} s cpu ({} iterations in {} cycle{}, \
                 {} ended early, {} slice{}, {} factor of {:.1} values per vertex)",
                f.display(),
                t.vertices,
                t.eigen,
                t.eigen_cpu.unwrap_or(f64::NAN),
                t.iterations,
                t.eigen_phases.cycles,
                if t.eigen_phases.cycles == 1 { "" } else { "s" },
                t.eigen_phases.early_exits,
                t.slices,
                if t.slices == 1 { "" } else { "s" },
                if t.eigen_phases.supernodal {
                    "supernodal"
                } else {
                    "simplicial"
                },
                t.eigen_phases.factor_values as f64 / t.vertices.max(1) as f64
            );
        }
        timings.push(t);
    }
    let classes = bench::summarise(&timings);
    let peak = bench::peak_rss_bytes();
    let mut out = std::io::stdout().lock();
    if a.json {
        let v = serde_json::json!({
            "k": a.k,
            "scale": a.scale,
            "subdivide": a.subdivide,
            "peak_rss_bytes": peak,
            "classes": classes,
            "shapes": timings,
        });
        writeln!(out, "{v}")?;
        return Ok(());
    }
    writeln!(
        out,
        "median seconds per shape, k = {} (eigen includes factorisation)",
        a.k
    )?;
    writeln!(
        out,
        "{:<10} {:>6} {:>8} {:>7} {:>9} {:>7} {:>7} {:>9} {:>7} {:>7} {:>7} {:>6} {:>6}",
        "class",
        "shapes",
        "vertices",
        "read",
        "laplacian",
        "factor",
        "eigen",
        "eigen cpu",
        "wks",
        "sihks",
        "pooled",
        "iters",
        "ops"
    )?;
    for c in &classes {
        writeln!(
            out,
            "{:<10} {:>6} {:>8.0} {:>7.4} {:>9.4} {:>7.4} {:>7.4} {:>9.4} {:>7.4} {:>7.4} {:>7.4} {:>6.0} {:>6.0}",
            c.class,
            c.shapes,
            c.vertices,
            c.read,
            c.laplacian,
            c.factorisation,
            c.eigen,
            c.eigen_cpu,
            c.wks,
            c.sihks,
            c.pooled,
            c.iterations,
            c.operator_applications
        )?;
    }
    writeln!(
        out,
        "eigen breakdown, median seconds per shape (wall time in each part; slices summed)"
    )?;
    writeln!(
        out,
        "{:<10} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}",
        "class", "factor", "solve", "ortho", "evd", "ritz", "residual"
    )?;
    for c in &classes {
        let p = &c.eigen_phases;
        writeln!(
            out,
            "{:<10} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>8.4}",
            c.class,
            c.factorisation,
            p.solve,
            p.orthogonalise,
            p.projected_evd,
            p.ritz_vectors,
            p.residual_check,
        )?;
    }
    match peak {
        Some(b) => writeln!(out, "peak RSS: {:.1} MiB", b as f64 / (1024.0 * 1024.0))?,
        None => writeln!(out, "peak RSS: unavailable (no /proc/self/status)")?,
    }
    Ok(())
}

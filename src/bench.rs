//! `csd bench`: times the per-shape chain (read, laplacian, factorisation, eigen, wks, siHKS,
//! pooled) stage by stage with the functions and default parameters the engine uses, without
//! the cache, and reports medians per mesh size class plus the process's peak memory.
//! Timings are measurements, not results: nothing here feeds a build.
use crate::descriptors::{self, SihksParams, WksParams};
use crate::engine::config::{EigenCfg, LaplacianCfg, SihksCfg, WksCfg};
use crate::engine::queries::laplacian_of;
use crate::mesh::{self, Mesh, MeshFormat};
use crate::spectral;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Eigenpairs per shape.
    pub k: usize,
    /// Global scale applied after reading (the pipeline's `dataset.scale`).
    pub scale: f64,
    /// Midpoint subdivisions (each 1:4) applied after reading: bigger meshes of the same shape.
    pub subdivide: u32,
    /// Where to write the meshes as timed (OBJ), so another solver can run on the same input.
    pub write_dir: Option<PathBuf>,
    /// Spectrum slices of the eigensolver (1: a single shift; the pipeline's eigen.slices).
    pub slices: usize,
    /// The operator (the pipeline's `[laplacian]`).
    pub laplacian: LaplacianCfg,
}

/// Seconds per stage for one shape, and the eigensolver's counters.
#[derive(Clone, Debug, Serialize)]
pub struct ShapeTiming {
    pub path: PathBuf,
    pub vertices: usize,
    pub read: f64,
    pub laplacian: f64,
    /// Sparse Cholesky of A − σB (part of `eigen`).
    pub factorisation: f64,
    /// The whole eigensolve, factorisation included, plus the f32 rounding of the store.
    pub eigen: f64,
    /// CPU seconds of this thread in `eigen` (Linux schedstat; `None` elsewhere): on a
    /// shared machine the fairer figure to compare with another solver's CPU time.
    pub eigen_cpu: Option<f64>,
    pub wks: f64,
    pub sihks: f64,
    /// Both poolings (WKS normalised per point, siHKS not, as the engine does).
    pub pooled: f64,
    pub iterations: usize,
    pub operator_applications: usize,
    /// Spectrum slices the solve used (1: one shift; 0: the dense path).
    pub slices: usize,
    /// Where the eigensolver's iteration spent its time (summed over slices).
    pub eigen_phases: spectral::EigenPhases,
    pub max_residual: f64,
    /// The k eigenvalues (ascending), for comparison with another solver.
    pub eigenvalues: Vec<f64>,
}

/// Medians over the shapes of one size class.
#[derive(Clone, Debug, Serialize)]
pub struct ClassSummary {
    /// Vertex-count range of the class, e.g. "4k-16k".
    pub class: String,
    pub shapes: usize,
    pub vertices: f64,
    pub read: f64,
    pub laplacian: f64,
    pub factorisation: f64,
    pub eigen: f64,
    /// Median CPU seconds of the eigen stage (NaN where unavailable).
    pub eigen_cpu: f64,
    pub wks: f64,
    pub sihks: f64,
    pub pooled: f64,
    pub iterations: f64,
    pub operator_applications: f64,
    /// Part-wise medians of the eigensolver's phases.
    pub eigen_phases: spectral::EigenPhases,
}

/// Mesh files under `paths`: files as given, folders listed (not recursively) for .obj, .off,
/// .ply and .stl, sorted by path.
pub fn collect_meshes(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let rd =
                std::fs::read_dir(p).map_err(|e| format!("{}: cannot list: {e}", p.display()))?;
            let mut found: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && MeshFormat::from_path(f).is_some())
                .collect();
            found.sort();
            out.extend(found);
        } else if p.is_file() {
            if MeshFormat::from_path(p).is_none() {
                return Err(format!(
                    "{}: unknown mesh format (expected .obj, .off, .ply or .stl)",
                    p.display()
                ));
            }
            out.push(p.clone());
        } else {
            return Err(format!("{}: no such file or folder", p.display()));
        }
    }
    if out.is_empty() {
        return Err("no mesh files (.obj, .off, .ply, .stl) found".to_string());
    }
    Ok(out)
}

/// One 1:4 midpoint subdivision: a new vertex on every edge, each triangle split in four.
/// The surface (and so its spectrum, up to discretisation) is unchanged; n grows ~4×.
pub fn midpoint_subdivide(m: &Mesh) -> Mesh {
    let mut vertices = m.vertices.clone();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(m.faces.len() * 2);
    let mut faces = Vec::with_capacity(m.faces.len() * 4);
    let mut edge = |a: u32, b: u32, vertices: &mut Vec<[f64; 3]>| -> u32 {
        let key = (a.min(b), a.max(b));
        *mid.entry(key).or_insert_with(|| {
            let (p, q) = (vertices[a as usize], vertices[b as usize]);
            vertices.push([
                0.5 * (p[0] + q[0]),
                0.5 * (p[1] + q[1]),
                0.5 * (p[2] + q[2]),
            ]);
            (vertices.len() - 1) as u32
        })
    };
    for &[a, b, c] in &m.faces {
        let ab = edge(a, b, &mut vertices);
        let bc = edge(b, c, &mut vertices);
        let ca = edge(c, a, &mut vertices);
        faces.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    Mesh { vertices, faces }
}

/// Times the chain on one mesh file. Errors are one line naming the file.
pub fn bench_shape(path: &Path, opts: &BenchOptions) -> Result<ShapeTiming, String> {
    let at = path.display();
    let t = Instant::now();
    let format = MeshFormat::from_path(path)
        .ok_or_else(|| format!("{at}: unknown mesh format (expected .obj, .off, .ply or .stl)"))?;
    let bytes = std::fs::read(path).map_err(|e| format!("{at}: cannot read: {e}"))?;
    let raw = mesh::parse_mesh(&bytes, format).map_err(|e| format!("{at}: {e}"))?;
    let cloud = crate::engine::config::CloudCfg::default();
    let (mut m, _report) = if raw.faces.is_empty() {
        let c =
            crate::engine::queries::prepare_cloud(raw, &cloud, &at.to_string(), &mut Vec::new())
                .map_err(|e| e.to_string())?;
        (c, Default::default())
    } else {
        mesh::repair::repair(raw).map_err(|e| format!("{at}: {e}"))?
    };
    mesh::repair::scale(&mut m, opts.scale);
    let read = t.elapsed().as_secs_f64();
    for _ in 0..opts.subdivide {
        m = midpoint_subdivide(&m);
    }
    if let Some(dir) = &opts.write_dir {
        let name = path.file_stem().unwrap_or_default().to_string_lossy();
        let out = dir.join(format!("{name}.obj"));
        let mut f = std::fs::File::create(&out)
            .map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
        mesh::write::write_obj(&m, &mut f)
            .map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    }
    let n = m.vertices.len();
    if opts.k == 0 || opts.k >= n {
        return Err(format!(
            "{at}: --k {} must be in 1..{n} (the mesh has {n} vertices)",
            opts.k
        ));
    }

    let t = Instant::now();
    let lap = laplacian_of(&m, &opts.laplacian, &cloud).map_err(|e| format!("{at}: {e}"))?;
    let laplacian = t.elapsed().as_secs_f64();

    let params = EigenCfg {
        k: opts.k,
        slices: opts.slices,
        ..EigenCfg::default()
    }
    .params();
    let t = Instant::now();
    let c0 = process_cpu_seconds();
    let pairs = spectral::smallest_eigenpairs(&lap, &params).map_err(|e| format!("{at}: {e}"))?;
    // The store keeps f32 vectors and descriptors read them widened back (engine::queries).
    let vectors: Vec<f64> = pairs.vectors.iter().map(|&v| v as f32 as f64).collect();
    // As in the engine, the f64 vectors are not kept past their f32 copy (from 16k
    // vertices they hold the eigensolver's basis allocation).
    let mut pairs = pairs;
    pairs.vectors = Vec::new();
    let eigen = t.elapsed().as_secs_f64();
    let eigen_cpu = c0.and_then(|c0| Some(process_cpu_seconds()? - c0));

    let w = WksCfg::default();
    let t = Instant::now();
    let wks = descriptors::wks(
        &pairs.values,
        &vectors,
        n,
        &WksParams {
            dim: w.dim,
            variance: w.variance,
        },
    )
    .map_err(|e| format!("{at}: wks: {e}"))?;
    let wks_s = t.elapsed().as_secs_f64();

    let s = SihksCfg::default();
    let t = Instant::now();
    let sihks = descriptors::sihks(
        &pairs.values,
        &vectors,
        n,
        &SihksParams {
            alpha: s.alpha,
            t: s.t,
            freqs: s.freqs,
        },
    )
    .map_err(|e| format!("{at}: sihks: {e}"))?;
    let sihks_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    descriptors::pool(&wks, &lap.mass, true).map_err(|e| format!("{at}: pooled wks: {e}"))?;
    descriptors::pool(&sihks, &lap.mass, false).map_err(|e| format!("{at}: pooled sihks: {e}"))?;
    let pooled = t.elapsed().as_secs_f64();

    Ok(ShapeTiming {
        path: path.to_path_buf(),
        vertices: n,
        read,
        laplacian,
        factorisation: pairs.stats.factor_seconds,
        eigen,
        eigen_cpu,
        wks: wks_s,
        sihks: sihks_s,
        pooled,
        iterations: pairs.stats.iterations,
        operator_applications: pairs.stats.operator_applications,
        slices: pairs.stats.slices,
        eigen_phases: pairs.stats.phases,
        max_residual: pairs.stats.max_residual,
        eigenvalues: pairs.values,
    })
}

/// Size class of a mesh: vertex counts in [1k·4^i, 1k·4^(i+1)).
pub fn size_class(vertices: usize) -> (usize, String) {
    let label = |v: usize| {
        if v >= 1_000_000 {
            format!("{}M", v / 1_000_000)
        } else if v >= 1000 {
            format!("{}k", v / 1000)
        } else {
            v.to_string()
        }
    };
    let mut lo = 0usize;
    let mut hi = 1000usize;
    let mut i = 0;
    while vertices >= hi {
        lo = hi;
        hi *= 4;
        i += 1;
    }
    (i, format!("{}-{}", label(lo), label(hi)))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len();
    if m == 0 {
        f64::NAN
    } else if m % 2 == 1 {
        v[m / 2]
    } else {
        0.5 * (v[m / 2 - 1] + v[m / 2])
    }
}

/// Medians per size class, classes by increasing size.
pub fn summarise(timings: &[ShapeTiming]) -> Vec<ClassSummary> {
    let mut classes: Vec<(usize, String)> =
        timings.iter().map(|t| size_class(t.vertices)).collect();
    classes.sort();
    classes.dedup();
    classes
        .into_iter()
        .map(|(i, class)| {
            let g: Vec<&ShapeTiming> = timings
                .iter()
                .filter(|t| size_class(t.vertices).0 == i)
                .collect();
            let med = |f: &dyn Fn(&ShapeTiming) -> f64| median(g.iter().map(|t| f(t)).collect());
            ClassSummary {
                class,
                shapes: g.len(),
                vertices: med(&|t| t.vertices as f64),
                read: med(&|t| t.read),
                laplacian: med(&|t| t.laplacian),
                factorisation: med(&|t| t.factorisation),
                eigen: med(&|t| t.eigen),
                eigen_cpu: med(&|t| t.eigen_cpu.unwrap_or(f64::NAN)),
                wks: med(&|t| t.wks),
                sihks: med(&|t| t.sihks),
                pooled: med(&|t| t.pooled),
                iterations: med(&|t| t.iterations as f64),
                operator_applications: med(&|t| t.operator_applications as f64),
                eigen_phases: spectral::EigenPhases {
                    solve: med(&|t| t.eigen_phases.solve),
                    orthogonalise: med(&|t| t.eigen_phases.orthogonalise),
                    projected_evd: med(&|t| t.eigen_phases.projected_evd),
                    ritz_vectors: med(&|t| t.eigen_phases.ritz_vectors),
                    residual_check: med(&|t| t.eigen_phases.residual_check),
                    factor_values: med(&|t| t.eigen_phases.factor_values as f64) as usize,
                    supernodal: g.iter().any(|t| t.eigen_phases.supernodal),
                    cycles: med(&|t| t.eigen_phases.cycles as f64) as usize,
                    early_exits: med(&|t| t.eigen_phases.early_exits as f64) as usize,
                },
            }
        })
        .collect()
}

/// CPU seconds of all this process's threads so far (sum of /proc/self/task/*/schedstat):
/// the eigensolver runs its spectrum slices on several threads.
pub fn process_cpu_seconds() -> Option<f64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let s = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total as f64 * 1e-9)
}

/// Peak resident set size of this process in bytes (VmHWM of /proc/self/status), where the
/// platform has it.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::icosphere;

    #[test]
    fn midpoint_subdivision_counts_and_keeps_the_surface() {
        let m = icosphere(1);
        let s = midpoint_subdivide(&m);
        let edges = m.faces.len() * 3 / 2;
        assert_eq!(s.vertices.len(), m.vertices.len() + edges);
        assert_eq!(s.faces.len(), 4 * m.faces.len());
        let area =
            |m: &Mesh| -> f64 { spectral::cotangent_laplacian(m).unwrap().mass.iter().sum() };
        assert!((area(&s) - area(&m)).abs() < 1e-12 * area(&m));
    }

    #[test]
    fn size_classes_and_medians() {
        assert_eq!(size_class(999), (0, "0-1k".to_string()));
        assert_eq!(size_class(5002), (2, "4k-16k".to_string()));
        assert_eq!(size_class(20002), (3, "16k-64k".to_string()));
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn bench_runs_the_chain_on_a_written_mesh() {
        let dir = std::env::temp_dir().join(format!("csd_bench_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sphere.obj");
        let mut f = std::fs::File::create(&path).unwrap();
        mesh::write::write_obj(&icosphere(3), &mut f).unwrap();
        drop(f);
        let opts = BenchOptions {
            k: 20,
            scale: 1.0,
            subdivide: 0,
            write_dir: None,
            slices: 1,
            laplacian: LaplacianCfg::default(),
        };
        let files = collect_meshes(std::slice::from_ref(&dir)).unwrap();
        assert_eq!(files, vec![path.clone()]);
        let t = bench_shape(&path, &opts).unwrap();
        assert_eq!(t.vertices, 642);
        assert_eq!(t.eigenvalues.len(), 20);
        // Unit sphere: λ1..λ3 ≈ l(l+1) = 2.
        assert!((t.eigenvalues[1] - 2.0).abs() < 0.05, "{:?}", t.eigenvalues);
        assert!(t.iterations > 0 && t.max_residual <= EigenCfg::default().tol);
        let s = summarise(&[t]);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].shapes, 1);
        let bad = bench_shape(&dir.join("missing.obj"), &opts).unwrap_err();
        assert!(
            bad.contains("missing.obj") && bad.contains("cannot read"),
            "{bad}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

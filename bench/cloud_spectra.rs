//! How close a cloud's spectrum is to its source mesh's: for N meshes spread over a folder,
//! sample an area-uniform cloud, run the point-cloud stage variants and compare λ1..λ30
//! (after normalising to unit area; `EIGS=100` for λ1..λ99) with the mesh's (mesh stage +
//! robust Laplacian). Columns: the reference operator on the raw cloud; the star operator
//! on the raw cloud; the cleaning without its denoise pass and with the default
//! `denoise = "auto"`, then the star operator.
//!
//!     cargo run --release --example cloud_spectra -- DIR [N] [POINTS] [--noisy] [--k K]
//!     cargo run --release --example cloud_spectra -- --sphere POINTS
//!
//! `--sphere`: a random unit-sphere cloud instead, λ1..λ30 against l(l + 1), for the reference
//! operator with 30 and 12 neighbours and the star operator with 30. `NOISE` and `OUTLIERS`
//! in the environment override `--noisy`'s 0.002 and 0.01; `FIT` sets the cleaning's
//! neighbourhood apart from `--k`; `VERBOSE` prints the cleaning report and signed errors.
//! `NORMAL_K=Q`: the star operators' normals from Q neighbours instead of
//! `spectral::NORMAL_NEIGHBOURS`. `MASS=cells`: the tangent-plane cells as the mass (`cloud.operator =
//! "cells"`); `MASS_DIAG=1` prints the mass's sum and its ratio to the oracle
//! mass below. `ORACLE_MASS=1`: the raw-cloud star column with each
//! point's mass replaced by the area of the source mesh nearest to it (Monte Carlo, 2·10⁶
//! samples), which no cloud can have: what the stiffness alone is worth.
use csd::cloud::{self, CleanParams, Denoise};
use csd::engine::config::MeshCfg;
use csd::engine::queries::prepare_mesh;
use csd::mesh;
use csd::procedural::scan::{sample_surface, scan_noise};
use csd::spectral::{
    point_cloud_laplacian, robust_laplacian, smallest_eigenpairs, star_laplacian,
    star_laplacian_on, EigenParams, Laplacian, DEFAULT_MOLLIFY_FACTOR,
};
use std::time::Instant;

/// Eigenpairs per spectrum, the constant pair included.
fn kk() -> usize {
    std::env::var("EIGS").map_or(31, |v| v.parse().expect("EIGS: a count"))
}

fn spectrum(lap: &Laplacian) -> Result<Vec<f64>, String> {
    let area: f64 = lap.mass.iter().sum();
    let p = EigenParams {
        k: kk(),
        ..Default::default()
    };
    let e = smallest_eigenpairs(lap, &p).map_err(|e| e.to_string())?;
    Ok(e.values.iter().skip(1).map(|l| l * area).collect())
}

/// The star operator, its normals from `NORMAL_K` neighbours where that is set.
fn stars_of(pts: &[[f64; 3]], nk: usize) -> Result<Laplacian, String> {
    let Ok(q) = std::env::var("NORMAL_K") else {
        return star_laplacian(pts, nk).map_err(|e| e.to_string());
    };
    let q: usize = q.parse().expect("NORMAL_K: a count");
    let nb = cloud::k_nearest(pts, nk).map_err(|e| e.to_string())?;
    let normals = cloud::local::pca_normals_of_nearest(pts, &nb, q.min(nk));
    let stars = cloud::delaunay::delaunay_stars(pts, &nb, &normals);
    star_laplacian_on(pts, &stars, &normals).map_err(|e| e.to_string())
}

/// Each point's share of the mesh's area: the part of 2·10⁶ area-uniform samples of `m`
/// nearest to it (a restricted Voronoi cell).
fn oracle_mass(m: &mesh::Mesh, pts: &[[f64; 3]]) -> Vec<f64> {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(pts);
    let samples = sample_surface(m, 2_000_000, 99);
    let mut count = vec![0usize; pts.len()];
    for q in &samples {
        count[tree.nearest_one::<SquaredEuclidean>(q).item as usize] += 1;
    }
    let area = csd::mesh::repair::surface_area(m);
    let total = samples.len() as f64;
    count
        .iter()
        .map(|&c| area * (c as f64 + 0.5) / total)
        .collect()
}

/// `MASS=cells`: each point's restricted Voronoi cell on its tangent plane as its mass (the
/// operator `cloud.operator = "cells"`), instead of the stars' own mass.
fn with_mass(pts: &[[f64; 3]], nk: usize, mut lap: Laplacian) -> Laplacian {
    if std::env::var("MASS").is_ok_and(|v| v == "cells") {
        let nb = cloud::k_nearest(pts, nk).unwrap();
        let normals = csd::spectral::star_normals(pts, &nb);
        lap.mass = cloud::cells::cell_areas(pts, &nb, &normals);
    }
    lap
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// λ1..λ12 as signed relative differences from `want`.
fn signed(l: &[f64], want: &[f64]) -> String {
    let r: Vec<String> = l
        .iter()
        .zip(want)
        .take(12)
        .map(|(a, b)| format!("{:+.3}", a / b - 1.0))
        .collect();
    r.join(" ")
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    median(a.iter().zip(b).map(|(x, y)| (x - y).abs() / y).collect())
}

fn sphere(n: usize) {
    let pts: Vec<[f64; 3]> = sample_surface(&csd::procedural::primitives::icosphere(5), n, 7)
        .into_iter()
        .map(csd::vec3::unit)
        .collect();
    let want: Vec<f64> = (1..6usize)
        .flat_map(|l| std::iter::repeat_n((l * (l + 1)) as f64, 2 * l + 1))
        .take(kk() - 1)
        .collect();
    let four_pi = 4.0 * std::f64::consts::PI;
    for (name, lap) in [
        (
            "reference, 30 neighbours",
            point_cloud_laplacian(&pts, 30, DEFAULT_MOLLIFY_FACTOR),
        ),
        (
            "reference, 12 neighbours",
            point_cloud_laplacian(&pts, 12, DEFAULT_MOLLIFY_FACTOR),
        ),
        ("stars, 30 neighbours", star_laplacian(&pts, 30)),
    ] {
        let lap = lap.unwrap();
        let area: f64 = lap.mass.iter().sum();
        // `spectrum` is at unit area; the sphere's l(l + 1) is at area 4π.
        let l: Vec<f64> = spectrum(&lap)
            .unwrap()
            .iter()
            .map(|x| x / four_pi)
            .collect();
        println!(
            "{n} points, {name}: area {:.4} × 4π, median relative error of λ1..λ30 {:.4}",
            area / four_pi,
            rel_err(&l, &want)
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--sphere") {
        sphere(args[i + 1].parse().expect("--sphere POINTS"));
        return;
    }
    let noisy = args.iter().any(|a| a == "--noisy");
    let k_at = args.iter().position(|a| a == "--k");
    let nk: usize = k_at.map_or(30, |i| args[i + 1].parse().expect("--k K"));
    let pos: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, a)| !a.starts_with("--") && Some(i.wrapping_sub(1)) != k_at)
        .map(|(_, a)| a)
        .collect();
    let dir = std::path::Path::new(pos[0]);
    let count: usize = pos.get(1).map_or(5, |s| s.parse().unwrap());
    let points: usize = pos.get(2).map_or(5000, |s| s.parse().unwrap());
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .collect();
    files.sort();
    let step = (files.len() / count).max(1);
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    // The default stage's signed errors per shape: their spread across shapes is what
    // tells shapes apart less well (a bias common to all shapes does not).
    let mut signs: Vec<Vec<f64>> = Vec::new();
    for (s, f) in files.iter().step_by(step).take(count).enumerate() {
        let raw = mesh::read_mesh(f).unwrap();
        let m = prepare_mesh(raw, &MeshCfg::default(), "m", &mut Vec::new()).unwrap();
        let want = spectrum(&robust_laplacian(&m, DEFAULT_MOLLIFY_FACTOR).unwrap()).unwrap();
        let mut pts = sample_surface(&m, points, s as u64);
        if noisy {
            let env = |k: &str, d: f64| std::env::var(k).map_or(d, |v| v.parse().unwrap());
            pts = scan_noise(&pts, env("NOISE", 0.002), env("OUTLIERS", 0.01), s as u64);
        }
        let mut errs = Vec::new();
        let t = Instant::now();
        let reference = point_cloud_laplacian(&pts, nk, DEFAULT_MOLLIFY_FACTOR)
            .map_err(|e| e.to_string())
            .and_then(|lap| Ok((spectrum(&lap)?, lap)));
        let t_ref = t.elapsed().as_secs_f64();
        if let Ok((l, lap)) = &reference {
            let ml = robust_laplacian(&m, DEFAULT_MOLLIFY_FACTOR).unwrap();
            eprintln!(
                "  reference signed: {} area ratio {:.4}",
                signed(l, &want),
                lap.mass.iter().sum::<f64>() / ml.mass.iter().sum::<f64>()
            );
        }
        errs.push(reference.map_or(f64::NAN, |(l, _)| rel_err(&l, &want)));
        let t = Instant::now();
        let stars = stars_of(&pts, nk)
            .map(|mut lap| {
                if std::env::var_os("ORACLE_MASS").is_some() {
                    lap.mass = oracle_mass(&m, &pts);
                }
                if std::env::var_os("MASS_DIAG").is_some() {
                    let o = oracle_mass(&m, &pts);
                    let area = csd::mesh::repair::surface_area(&m);
                    let mass = with_mass(&pts, nk, lap.clone()).mass;
                    let mut q: Vec<f64> = mass.iter().zip(&o).map(|(a, b)| a / b).collect();
                    q.sort_by(f64::total_cmp);
                    let pc = [0.01, 0.05, 0.1, 0.5, 0.9, 0.95, 0.99]
                        .map(|f| format!("{:.3}", q[(f * q.len() as f64) as usize]))
                        .join(" ");
                    eprintln!(
                        "  mass sum / area {:.4}; mass / oracle at 1 5 10 50 90 95 99%: {pc}",
                        mass.iter().sum::<f64>() / area,
                    );
                }
                with_mass(&pts, nk, lap)
            })
            .and_then(|l| spectrum(&l));
        let t_stars = t.elapsed().as_secs_f64();
        errs.push(stars.map_or(f64::NAN, |l| rel_err(&l, &want)));
        for denoise in [Denoise::Passes(0), Denoise::Auto] {
            let fit: usize = std::env::var("FIT").map_or(nk, |v| v.parse().unwrap());
            let params = CleanParams {
                neighbours: fit,
                largest_cluster: true,
                denoise,
            };
            let (c, rep) = cloud::clean_cloud(&pts, &params).unwrap();
            let e = stars_of(&c, nk)
                .map(|l| with_mass(&c, nk, l))
                .and_then(|l| spectrum(&l));
            if let (Ok(l), true) = (&e, std::env::var("VERBOSE").is_ok()) {
                let a: f64 = stars_of(&c, nk).unwrap().mass.iter().sum();
                let ma: f64 = robust_laplacian(&m, DEFAULT_MOLLIFY_FACTOR)
                    .unwrap()
                    .mass
                    .iter()
                    .sum();
                eprintln!(
                    "  denoise {denoise:?}: {rep} ({} left) area / mesh's {:.4} signed {}",
                    c.len(),
                    a / ma,
                    signed(l, &want),
                );
            }
            if denoise == Denoise::Auto {
                if let Ok(l) = &e {
                    signs.push(l.iter().zip(&want).map(|(a, b)| a / b - 1.0).collect());
                }
            }
            errs.push(e.map_or(f64::NAN, |l| rel_err(&l, &want)));
        }
        eprintln!(
            "{}: reference {:.4} ({t_ref:.2} s)  stars {:.4} ({t_stars:.2} s)  \
             cleaned, denoise 0: {:.4}  denoise auto (default): {:.4}",
            f.file_name().unwrap().to_string_lossy(),
            errs[0],
            errs[1],
            errs[2],
            errs[3]
        );
        rows.push((f.display().to_string(), errs));
    }
    let cols = rows[0].1.len();
    let meds: Vec<f64> = (0..cols)
        .map(|c| median(rows.iter().map(|r| r.1[c]).collect()))
        .collect();
    println!(
        "median over shapes of the median relative error of λ1..λ{}: {meds:.4?}",
        kk() - 1
    );
    if signs.len() > 1 {
        let spread: Vec<f64> = (0..signs[0].len())
            .map(|i| {
                let v: Vec<f64> = signs.iter().map(|s| s[i]).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
            })
            .collect();
        println!(
            "default stage: median over λ of the spread (std) of the signed error across shapes: {:.4}",
            median(spread)
        );
        let bias: Vec<String> = (0..signs[0].len().min(12))
            .map(|i| {
                format!(
                    "{:+.3}",
                    signs.iter().map(|s| s[i]).sum::<f64>() / signs.len() as f64
                )
            })
            .collect();
        println!(
            "default stage: mean signed error of λ1..λ12: {}",
            bias.join(" ")
        );
    }
}

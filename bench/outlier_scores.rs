//! Experiment: scores separating off-surface outliers from noisy surface points.
use csd::cloud;
use csd::engine::config::MeshCfg;
use csd::engine::queries::prepare_mesh;
use csd::mesh;
use csd::procedural::scan::{sample_surface, scan_noise};
use csd::vec3::{dot, sub};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let f = std::path::Path::new(&args[0]);
    let k: usize = args.get(1).map_or(10, |s| s.parse().unwrap());
    let sigma: f64 = args.get(2).map_or(0.002, |s| s.parse().unwrap());
    let raw = mesh::read_mesh(f).unwrap();
    let m = prepare_mesh(raw, &MeshCfg::default(), "m", &mut Vec::new()).unwrap();
    let clean = sample_surface(&m, 5000, 1);
    let seed: u64 = args.get(3).map_or(1, |s| s.parse().unwrap());
    let pts = scan_noise(&clean, sigma, 0.01, seed);
    let nb = cloud::k_nearest(&pts, k).unwrap();
    let tree_clean = cloud::k_nearest(&clean, 4).unwrap();
    let spacing = {
        let mut d: Vec<f64> = (0..clean.len()).map(|i| tree_clean.dist_of(i)[3]).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    survivors(&clean, &pts);
    let mut rev = vec![0usize; pts.len()];
    for i in 0..pts.len() {
        for &j in nb.of(i) {
            rev[j as usize] += 1;
        }
    }
    let mut rows = Vec::new();
    for i in 0..pts.len() {
        let of = nb.of(i);
        let mut c = [0.0; 3];
        for &j in of {
            for d in 0..3 {
                c[d] += pts[j as usize][d];
            }
        }
        let c = c.map(|x| x / of.len() as f64);
        let mut cov = [[0.0; 3]; 3];
        for &j in of {
            let d = sub(pts[j as usize], c);
            for r in 0..3 {
                for s in 0..3 {
                    cov[r][s] += d[r] * d[s];
                }
            }
        }
        let (vals, vecs) = csd::linalg::symmetric_eigen3(cov);
        let n = vecs[2];
        let rms = (vals[2].max(0.0) / of.len() as f64).sqrt();
        let h = dot(n, sub(pts[i], c)).abs();
        let dmean = nb.dist_of(i).iter().sum::<f64>() / k as f64;
        // true distance to the clean surface (nearest clean sample)
        let truth = clean
            .iter()
            .map(|q| {
                let d = sub(*q, pts[i]);
                dot(d, d)
            })
            .fold(f64::INFINITY, f64::min)
            .sqrt();
        rows.push((
            i >= clean.len(),
            truth / spacing,
            h / (rms + 1e-300),
            h / dmean,
            rev[i] as f64,
        ));
    }
    for (name, sel) in [("surface", false), ("outlier", true)] {
        let mut a: Vec<_> = rows.iter().filter(|r| r.0 == sel).collect();
        a.sort_by(|x, y| x.1.total_cmp(&y.1));
        let q = |v: &mut Vec<f64>, p: f64| {
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * p) as usize]
        };
        let mut s1: Vec<f64> = a.iter().map(|r| r.2).collect();
        let mut s2: Vec<f64> = a.iter().map(|r| r.3).collect();
        let mut rv: Vec<usize> = a.iter().map(|r| r.4 as usize).collect();
        rv.sort();
        let hist: Vec<usize> = (0..6)
            .map(|c| rv.iter().filter(|&&x| x == c).count())
            .collect();
        eprintln!("  reverse-kNN count histogram 0..5: {hist:?}");
        eprintln!(
            "{name}: {} pts; h/rms q50 {:.2} q99 {:.2} q999 {:.2}; h/dmean q50 {:.2} q99 {:.2} q999 {:.2} max {:.2} over 0.75: {}",
            a.len(),
            q(&mut s1, 0.5),
            q(&mut s1, 0.99),
            q(&mut s1, 0.999),
            q(&mut s2, 0.5),
            q(&mut s2, 0.99),
            q(&mut s2, 0.999),
            q(&mut s2, 1.0),
            s2.iter().filter(|&&x| x > 0.75).count()
        );
        if sel {
            for r in a.iter().take(25) {
                eprintln!(
                    "  outlier at {:.2} spacings: h/rms {:.2} h/dmean {:.2} reverse {}",
                    r.1, r.2, r.3, r.4
                );
            }
        }
    }
}

/// After the default cleaning (no denoise): the outliers left, with their operator rows.
pub fn survivors(clean: &[[f64; 3]], pts: &[[f64; 3]]) {
    let params = cloud::CleanParams {
        neighbours: 30,
        largest_cluster: true,
        denoise: cloud::Denoise::Passes(0),
    };
    let (c, rep) = cloud::clean_cloud(pts, &params).unwrap();
    {
        let all = cloud::k_nearest(pts, 30).unwrap();
        let (keep, nclusters) = cloud::clean::largest_cluster(&all);
        let kept: std::collections::HashSet<usize> = keep.iter().copied().collect();
        eprintln!("debug: {nclusters} clusters, largest {}", keep.len());
        for i in clean.len()..pts.len() {
            if kept.contains(&i) {
                let s = |j: usize| all.dist_of(j)[3];
                let links: Vec<String> = all
                    .of(i)
                    .iter()
                    .zip(all.dist_of(i))
                    .take(10)
                    .filter(|(&j, &d)| d <= 3.0 * s(i).min(s(j as usize)))
                    .map(|(&j, &d)| format!("{j}@{d:.3}(s_j {:.3})", s(j as usize)))
                    .collect();
                let back: Vec<String> = (0..pts.len())
                    .filter(|&j| {
                        all.of(j)[..10].contains(&(i as u32)) && {
                            let d = all.dist_of(j)
                                [all.of(j).iter().position(|&x| x == i as u32).unwrap()];
                            d <= 3.0 * s(i).min(s(j))
                        }
                    })
                    .map(|j| format!("{j}"))
                    .collect();
                eprintln!(
                    "  kept outlier {i}: s {:.3} links {links:?} back {back:?}",
                    s(i)
                );
            }
        }
    }
    eprintln!("cleaned: {rep}, {} left", c.len());
    let lap = csd::spectral::star_laplacian(&c, 30).unwrap();
    let mut masses = lap.mass.clone();
    masses.sort_by(f64::total_cmp);
    let med = masses[masses.len() / 2];
    let spacing = {
        let nb = cloud::k_nearest(clean, 4).unwrap();
        let mut d: Vec<f64> = (0..clean.len()).map(|i| nb.dist_of(i)[3]).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let diag: Vec<f64> = (0..c.len())
        .map(|i| *lap.stiffness.get(i, i).unwrap_or(&0.0))
        .collect();
    let mut ratio: Vec<f64> = (0..c.len()).map(|i| diag[i] / lap.mass[i]).collect();
    ratio.sort_by(f64::total_cmp);
    eprintln!(
        "  surface-ish diag/mass q01 {:.3e} q50 {:.3e}",
        ratio[c.len() / 100],
        ratio[c.len() / 2]
    );
    for (i, p) in c.iter().enumerate() {
        let d = clean
            .iter()
            .map(|q| {
                let e = sub(*q, *p);
                dot(e, e)
            })
            .fold(f64::INFINITY, f64::min)
            .sqrt();
        if d > 3.0 * spacing {
            let nb = cloud::k_nearest(&c, 10).unwrap();
            let s4: Vec<String> = nb
                .of(i)
                .iter()
                .zip(nb.dist_of(i))
                .map(|(&j, &dd)| {
                    format!(
                        "{:.1}/{:.1}",
                        dd / spacing,
                        nb.dist_of(j as usize)[3] / spacing
                    )
                })
                .collect();
            eprintln!(
                "    nn (dist/s_j in spacings): {} ; own s {:.1}",
                s4.join(" "),
                nb.dist_of(i)[3] / spacing
            );
        }
        if d > 1e-9 {
            eprintln!(
                "  outlier left at {:.2} spacings: mass {:.2}× median, diag/mass {:.3e}",
                d / spacing,
                lap.mass[i] / med,
                diag[i] / lap.mass[i]
            );
        }
    }
}

//! Time the point-cloud stage and its operator, part by part (median over the files).
//! Run with `RAYON_NUM_THREADS=1` for one core, as `bench/robust_cloud_time.py` runs the
//! reference:
//!
//!     RAYON_NUM_THREADS=1 cargo run --release --example cloud_stage -- FILES...
use csd::cloud::{self, CleanParams};
use csd::mesh;
use csd::spectral::{point_cloud_laplacian, star_laplacian, DEFAULT_MOLLIFY_FACTOR};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let names = [
        "clean (denoise 1)",
        "  kNN (30)",
        "  normals",
        "  Delaunay stars",
        "star operator (all)",
        "stage + operator",
        "reference operator",
    ];
    let mut t: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut n = 0;
    for f in &files {
        let raw = mesh::read_mesh(std::path::Path::new(f)).unwrap();
        n = raw.vertices.len();
        let params = CleanParams {
            neighbours: 30,
            largest_cluster: true,
            denoise: 1,
        };
        let s = Instant::now();
        let (c, _) = cloud::clean_cloud(&raw.vertices, &params).unwrap();
        t[0].push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let nb = cloud::k_nearest(&c, 30).unwrap();
        t[1].push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let normals = cloud::local::pca_normals(&c, &nb);
        t[2].push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let stars = cloud::delaunay::delaunay_stars(&c, &nb, &normals);
        t[3].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&stars);
        let s = Instant::now();
        let lap = star_laplacian(&c, 30).unwrap();
        t[4].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&lap);
        let total = t[0].last().unwrap() + t[4].last().unwrap();
        t[5].push(total);
        let s = Instant::now();
        let r = point_cloud_laplacian(&raw.vertices, 30, DEFAULT_MOLLIFY_FACTOR).unwrap();
        t[6].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&r);
    }
    println!(
        "{} files of ~{n} points, {} thread(s); median seconds:",
        files.len(),
        rayon::current_num_threads()
    );
    for (name, v) in names.iter().zip(t) {
        println!("  {name:<22} {:.4}", median(v));
    }
}

//! Time the point-cloud stage and its operator, part by part (median over the files).
//! Run with `RAYON_NUM_THREADS=1` for one core, as `bench/robust_cloud_time.py` times the
//! reference (robust-laplacian in Python):
//!
//!     RAYON_NUM_THREADS=1 cargo run --release --example cloud_stage -- FILES...
//!
//! Each part is timed by the CPU time of all the process's threads (Linux
//! `/proc/self/task/*/schedstat`), which other processes' load does not inflate; elsewhere
//! by wall time.
use csd::cloud::{self, CleanParams};
use csd::mesh;
use csd::spectral::{point_cloud_laplacian, star_laplacian, DEFAULT_MOLLIFY_FACTOR};
use std::time::Instant;

/// A clock: the CPU time of all threads of this process where Linux reports it.
#[derive(Clone, Copy)]
enum Clock {
    Cpu(u64),
    Wall(Instant),
}

fn cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

impl Clock {
    fn now() -> Clock {
        cpu_ns().map_or(Clock::Wall(Instant::now()), Clock::Cpu)
    }
    fn elapsed(&self) -> std::time::Duration {
        match (self, Clock::now()) {
            (Clock::Cpu(a), Clock::Cpu(b)) => std::time::Duration::from_nanos(b - a),
            (Clock::Wall(a), _) => a.elapsed(),
            _ => unreachable!("one clock kind per process"),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let names = [
        "clean (denoise auto)",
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
            denoise: cloud::Denoise::Auto,
        };
        let s = Clock::now();
        let (c, _) = cloud::clean_cloud(&raw.vertices, &params).unwrap();
        t[0].push(s.elapsed().as_secs_f64());
        // The operator's parts as it runs them: on the points in Z-order.
        let z = cloud::order::SpatialOrder::of(&c).gather(&c);
        let s = Clock::now();
        let nb = cloud::k_nearest(&z, 30).unwrap();
        t[1].push(s.elapsed().as_secs_f64());
        let s = Clock::now();
        let normals = csd::spectral::star_normals(&z, &nb);
        t[2].push(s.elapsed().as_secs_f64());
        let s = Clock::now();
        let stars = cloud::delaunay::delaunay_stars(&z, &nb, &normals);
        t[3].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&stars);
        let s = Clock::now();
        let lap = star_laplacian(&c, 30).unwrap();
        t[4].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&lap);
        let total = t[0].last().unwrap() + t[4].last().unwrap();
        t[5].push(total);
        let s = Clock::now();
        let r = point_cloud_laplacian(&raw.vertices, 30, DEFAULT_MOLLIFY_FACTOR).unwrap();
        t[6].push(s.elapsed().as_secs_f64());
        std::hint::black_box(&r);
    }
    println!(
        "{} files of ~{n} points, {} thread(s); median {} seconds:",
        files.len(),
        rayon::current_num_threads(),
        if cpu_ns().is_some() { "CPU" } else { "wall" }
    );
    for (name, v) in names.iter().zip(t) {
        println!("  {name:<22} {:.4}", median(v));
    }
}

//! Times the dataset stages of a build without learning (what `pipelines/blobs20k.toml`
//! runs after its per-shape chains) on n generated descriptor vectors, with exactly the
//! library functions the engine calls: the baseline retrieval metrics on all shapes, one
//! stratified split, kNN of the test part against the training part and the retrieval
//! metrics among the test part. Prints one JSON line per n: seconds per step and peak RSS.
//!
//! ```sh
//! cargo run --release --example dataset_stages -- 2000 20000 100000 [--dim 80] [--classes 20]
//! ```
//!
//! The vectors: per class a random centre on the unit sphere, each shape the centre plus
//! Gaussian-like noise (σ = 0.3 per coordinate / √d), L2-normalised like a CSD row.
use csd::eval::{retrieval_evaluation, retrieval_evaluation_rows, stratified_split};
use csd::learn::{accuracy, knn_classify_rows};
use csd::linalg::{Matrix, Rows};
use std::time::Instant;

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn generate(n: usize, d: usize, classes: usize, seed: u64) -> (Matrix, Vec<usize>) {
    let mut x = seed | 1;
    let mut uniform = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    // Sum of 4 uniforms: close enough to a Gaussian for a benchmark.
    let mut noise = move || (0..4).map(|_| uniform() - 0.5).sum::<f64>() * 1.7;
    let normalise = |v: &mut [f64]| {
        let s = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        v.iter_mut().for_each(|a| *a /= s);
    };
    let centres: Vec<Vec<f64>> = (0..classes)
        .map(|_| {
            let mut c: Vec<f64> = (0..d).map(|_| noise()).collect();
            normalise(&mut c);
            c
        })
        .collect();
    let sigma = 0.3 / (d as f64).sqrt();
    let mut data = Vec::with_capacity(n * d);
    let labels: Vec<usize> = (0..n).map(|i| i % classes).collect();
    for &l in &labels {
        let mut v: Vec<f64> = centres[l].iter().map(|c| c + sigma * noise()).collect();
        normalise(&mut v);
        data.extend(v);
    }
    (
        Matrix {
            rows: n,
            cols: d,
            data,
        },
        labels,
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sizes = Vec::new();
    let (mut d, mut classes) = (80usize, 20usize);
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--dim" => {
                i += 1;
                d = args.get(i).and_then(|v| v.parse().ok()).unwrap_or(d);
            }
            "--classes" => {
                i += 1;
                classes = args.get(i).and_then(|v| v.parse().ok()).unwrap_or(classes);
            }
            v => match v.parse::<usize>() {
                Ok(n) if n >= 2 * classes => sizes.push(n),
                _ => {
                    eprintln!("usage: dataset_stages N... [--dim D] [--classes C] (N >= 2·C)");
                    std::process::exit(2);
                }
            },
        }
        i += 1;
    }
    for n in sizes {
        let (x, labels) = generate(n, d, classes, 1);
        let t0 = Instant::now();
        let (base, _) = retrieval_evaluation(&x, &labels, 11).expect("baseline");
        let baseline = t0.elapsed().as_secs_f64();
        let split = stratified_split(&labels, 0.4, 1, 0).expect("split");
        let y_train: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
        let y_test: Vec<usize> = split.test.iter().map(|&i| labels[i]).collect();
        let (train, test) = (
            Rows::select(&x, &split.train).expect("in range"),
            Rows::select(&x, &split.test).expect("in range"),
        );
        let t1 = Instant::now();
        let pred = knn_classify_rows(train, &y_train, test, 1).expect("knn");
        let knn = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let (test_metrics, _) = retrieval_evaluation_rows(test, &y_test, 11).expect("test");
        let split_metrics = t2.elapsed().as_secs_f64();
        println!(
            "{{\"n\": {n}, \"d\": {d}, \"classes\": {classes}, \"baseline_s\": {baseline:.3}, \
             \"knn_s\": {knn:.3}, \"split_metrics_s\": {split_metrics:.3}, \"total_s\": {:.3}, \
             \"peak_rss_mb\": {:.1}, \"baseline_map\": {:.6}, \"test_map\": {:.6}, \
             \"accuracy\": {:.6}}}",
            baseline + knn + split_metrics,
            peak_rss_mb(),
            base.map,
            test_metrics.map,
            accuracy(&pred, &y_test)
        );
    }
}

//! The two products of the eigensolver's full Gram–Schmidt pass, timed alone: t = Qᵀw and
//! w ← w − Q·t for a basis Q of n × m and a block w of n × c (column-major), as faer
//! computes them and as csd does (`spectral::tall`, and Qᵀw as wᵀQ).
//!
//!     RAYON_NUM_THREADS=1 cargo run --release --example basis_products [-- N M C]
//!
//! Prints the best of 10 runs per product in seconds and in GB/s of Q read (n·m·8 bytes),
//! and the largest difference from faer's result. Without arguments: n = 40,962 and
//! 163,842, m = 256, c = 8. One thread each (csd splits both products at row n/2 over two).
use faer::{Accum, MatMut, MatRef, Par};
use std::time::Instant;

fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn run(n: usize, m: usize, c: usize) {
    let reps = 10;
    // Deterministic, non-trivial values; the timings do not depend on them.
    let q: Vec<f64> = (0..n * m)
        .map(|i| ((i * 7919) % 1000) as f64 * 1e-3)
        .collect();
    let w: Vec<f64> = (0..n * c)
        .map(|i| ((i * 104_729) % 1000) as f64 * 1e-3)
        .collect();
    let qm = MatRef::from_column_major_slice(&q, n, m);
    let wm = MatRef::from_column_major_slice(&w, n, c);
    let gb = (n * m * 8) as f64 / 1e9;
    let line = |what: &str, s: f64, diff: Option<f64>| {
        let d = diff.map_or(String::new(), |d| format!("  max diff {d:.1e}"));
        println!("  {what:<28} {s:.4} s  {:5.1} GB/s{d}", gb / s);
    };
    println!("n = {n}, m = {m}, c = {c}");

    let mut t = vec![0.0; m * c];
    let s = best(reps, || {
        let out = MatMut::from_column_major_slice_mut(&mut t, m, c);
        faer::linalg::matmul::matmul(out, Accum::Replace, qm.transpose(), wm, 1.0, Par::Seq);
    });
    line("Qᵀw, faer", s, None);
    let mut tt = vec![0.0; c * m];
    let s = best(reps, || {
        let out = MatMut::from_column_major_slice_mut(&mut tt, c, m);
        faer::linalg::matmul::matmul(out, Accum::Replace, wm.transpose(), qm, 1.0, Par::Seq);
    });
    let back: Vec<f64> = (0..m * c).map(|k| tt[k / m + (k % m) * c]).collect();
    line("(wᵀQ)ᵀ, faer (csd)", s, Some(max_diff(&back, &t)));

    // Coefficients of the size a second pass sees, so w stays finite over the repeats.
    let coef: Vec<f64> = t.iter().map(|x| x * 1e-12).collect();
    let mut w_faer = w.clone();
    let s = best(reps, || {
        let out = MatMut::from_column_major_slice_mut(&mut w_faer, n, c);
        let cm = MatRef::from_column_major_slice(&coef, m, c);
        faer::linalg::matmul::matmul(out, Accum::Add, qm, cm, -1.0, Par::Seq);
    });
    line("w − Q·t, faer", s, None);
    let mut w_csd = w.clone();
    let s = best(reps, || {
        csd::spectral::subtract_basis_times(&q, m, &mut w_csd, c, n, &coef)
    });
    line(
        "w − Q·t, spectral::tall (csd)",
        s,
        Some(max_diff(&w_csd, &w_faer)),
    );
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("N M C: three positive integers"))
        .collect();
    match args[..] {
        [n, m, c] if c <= 16 && n > 0 => run(n, m, c),
        [] => {
            for n in [40_962, 163_842] {
                run(n, 256, 8);
            }
        }
        _ => {
            eprintln!("usage: basis_products [N M C] (C at most 16)");
            std::process::exit(2);
        }
    }
}

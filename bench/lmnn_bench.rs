//! Learning-stage benchmarks (issue 4): one LMNN fit (≈160 shapes × 150 dims, outdim 44, 100
//! iterations) and the whole learning stage of a pipeline with and without the 12-trial
//! search over its splits. Also exports the inputs (per-descriptor CSVs, labels, splits) so that
//! `bench/lmnn_pylmnn.py` runs the author's pylmnn on exactly the same data.
//!
//!     cargo bench --bench lmnn_bench -- PIPELINE.toml CACHE OUT [JOBS]
//!
//! PIPELINE's per-shape artifacts should be in CACHE already (a previous `csd build`); the
//! learning stage is timed from the exported CSVs in a fresh cache (so nothing is reused).
use csd::engine::config::{Descriptor, Tunable};
use csd::engine::{self, queries as q, BuildOptions, Engine};
use csd::eval;
use csd::learn::{knn_classify, LmnnParams};
use csd::linalg::Matrix;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

fn write_csv(path: &Path, m: &Matrix) {
    let mut s = String::new();
    for i in 0..m.rows {
        let row: Vec<String> = m.row(i).iter().map(|v| format!("{v:e}")).collect();
        let _ = writeln!(s, "{}", row.join(","));
    }
    std::fs::write(path, s).expect("write csv");
}

/// CPU time of the calling thread in seconds (Linux `/proc/thread-self/schedstat`; the
/// machine may be shared, so wall time alone overstates the cost), or NaN elsewhere.
fn thread_cpu() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.len() < 3 {
        eprintln!("usage: cargo bench --bench lmnn_bench -- PIPELINE.toml CACHE OUT [JOBS]");
        std::process::exit(2);
    }
    let (pipeline, cache, out) = (
        PathBuf::from(&args[0]),
        PathBuf::from(&args[1]),
        PathBuf::from(&args[2]),
    );
    let jobs: usize = args.get(3).and_then(|j| j.parse().ok()).unwrap_or(2);
    std::fs::create_dir_all(&out).expect("out dir");

    // 1. Build (warm) and export the pooled descriptors, labels and splits.
    let lp = engine::load(&pipeline, &[]).unwrap_or_else(|e| panic!("{e}"));
    let mut eng = Engine::new(&cache, Some(jobs), Arc::new(engine::log::Silent)).expect("engine");
    let t = Instant::now();
    eng.build(&lp, &BuildOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "warm build of {}: {:.2} s",
        pipeline.display(),
        t.elapsed().as_secs_f64()
    );
    let ds = eng.last_dataset().expect("dataset").clone();
    let dsi = eng.dataset_input().expect("dataset input");
    let db = eng.db();
    for d in [Descriptor::Wks, Descriptor::Sihks] {
        let m = q::load_pooled_matrix(db, dsi, d).unwrap_or_else(|e| panic!("{e}"));
        write_csv(&out.join(format!("{}.csv", d.name())), &m);
    }
    let csd = q::descriptor_matrix(db, dsi)
        .unwrap_or_else(|e| panic!("{e}"))
        .x;
    write_csv(&out.join("csd.csv"), &csd);
    let labels = ds.labels.clone();
    let p = &lp.pipeline;
    let splits: Vec<eval::Split> = (0..p.eval.splits as u64)
        .map(|s| {
            eval::stratified_split(
                &labels,
                p.eval.train_ratio,
                p.learn.min_train(),
                p.eval.seed + s,
            )
            .expect("split")
        })
        .collect();
    // A .cla for the imported pipeline (model ids 0..n in row order).
    let classes = ds.class_names.len();
    let mut cla = format!("PSB 1\n{classes} {}\n", labels.len());
    for c in 0..classes {
        let members: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == c).collect();
        let _ = write!(cla, "\nc{c} 0 {}\n", members.len());
        for i in members {
            let _ = writeln!(cla, "{i}");
        }
    }
    std::fs::write(out.join("labels.cla"), cla).expect("cla");

    // 2. One LMNN fit on 160 shapes (stratified: the first ⌈160/classes⌉ or ⌊·⌋ of each class).
    let mut fit_rows = Vec::new();
    let per = 160 / classes;
    let extra = 160 - per * classes;
    for c in 0..classes {
        let take = per + usize::from(c < extra);
        fit_rows.extend((0..labels.len()).filter(|&i| labels[i] == c).take(take));
    }
    fit_rows.sort_unstable();
    let x = csd.select_rows(&fit_rows);
    let y: Vec<usize> = fit_rows.iter().map(|&i| labels[i]).collect();
    let params = LmnnParams::default(); // k 2, outdim 44, max_iter 100, mu 0.5
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    let mut model = None;
    for _ in 0..11 {
        let (t, c) = (Instant::now(), thread_cpu());
        let m = params.fit(&x, &y).expect("fit");
        times.push(t.elapsed().as_secs_f64());
        cpu.push(thread_cpu() - c);
        model = Some(m);
    }
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    let model = model.expect("model");
    let fit_median = times[times.len() / 2];
    eprintln!(
        "one fit: {} × {}, outdim {}, {} iterations: median {:.1} ms wall (min {:.1}, max {:.1}), median {:.1} ms cpu; loss {:.4} → {:.4}",
        x.rows,
        x.cols,
        params.outdim,
        model.iterations,
        fit_median * 1e3,
        times[0] * 1e3,
        times[times.len() - 1] * 1e3,
        cpu[cpu.len() / 2] * 1e3,
        model.initial_loss,
        model.final_loss
    );
    std::fs::write(
        out.join("fit_rows.txt"),
        fit_rows
            .iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .expect("rows");

    // 3. Per-split accuracy with the fixed setting (what the python side compares to).
    let mut split_acc = Vec::new();
    for s in &splits {
        let xt = csd.select_rows(&s.train);
        let yt: Vec<usize> = s.train.iter().map(|&i| labels[i]).collect();
        let m = params.fit(&xt, &yt).expect("fit");
        let pred = knn_classify(
            &m.transform(&xt),
            &yt,
            &m.transform(&csd.select_rows(&s.test)),
            1,
        )
        .expect("knn");
        let yv: Vec<usize> = s.test.iter().map(|&i| labels[i]).collect();
        split_acc.push(csd::learn::accuracy(&pred, &yv));
    }

    // 4. The whole learning stage from the exported CSVs, fresh cache: fixed and "auto".
    let stage = |auto: bool| -> (f64, engine::Summary) {
        let dir = tempfile::tempdir().expect("tempdir");
        let text = format!(
            "name = \"bench\"\n[dataset]\nlabels = \"{}\"\ndescriptors = {{ wks = \"{}\", sihks = \"{}\" }}\n[learn]\nk = {k}\noutdim = {k2}\nmax_iter = {k3}\n[eval]\ntrain_ratio = {}\nsplits = {}\nseed = {}\nknn = {k4}\n",
            out.join("labels.cla").display(),
            out.join("wks.csv").display(),
            out.join("sihks.csv").display(),
            p.eval.train_ratio,
            p.eval.splits,
            p.eval.seed,
            k = if auto { "\"auto\"".into() } else { Tunable::Fixed(2).to_string() },
            k2 = if auto { "\"auto\"" } else { "44" },
            k3 = if auto { "\"auto\"" } else { "100" },
            k4 = if auto { "\"auto\"" } else { "1" },
        );
        let pf = dir.path().join("bench.toml");
        std::fs::write(&pf, text).expect("pipeline");
        let lp = engine::load(&pf, &[]).unwrap_or_else(|e| panic!("{e}"));
        let mut e = Engine::new(
            &dir.path().join("cache"),
            Some(jobs),
            Arc::new(engine::log::Silent),
        )
        .expect("engine");
        let t = Instant::now();
        let s = e
            .build(&lp, &BuildOptions::default())
            .unwrap_or_else(|e| panic!("{e}"));
        (t.elapsed().as_secs_f64(), s)
    };
    let (fixed_s, fixed) = stage(false);
    let (auto_s, auto) = stage(true);
    eprintln!(
        "learning stage, {} splits, {jobs} threads: fixed (k 2, outdim 44, 100 it) {:.2} s, accuracy {:.4} ± {:.4}; 12-trial search {:.2} s, accuracy {:.4} ± {:.4}",
        p.eval.splits,
        fixed_s,
        fixed.learned.accuracy.mean,
        fixed.learned.accuracy.std,
        auto_s,
        auto.learned.accuracy.mean,
        auto.learned.accuracy.std
    );
    for c in &auto.learned.search {
        eprintln!(
            "  split {}: k {:?} outdim {:?} max_iter {:?} knn {} (validation accuracy {:.4})",
            c.split, c.k, c.outdim, c.max_iter, c.knn, c.validation_accuracy
        );
    }
    let report = serde_json::json!({
        "fit": {"rows": x.rows, "cols": x.cols, "outdim": params.outdim, "k": params.k,
                 "max_iter": params.max_iter, "iterations": model.iterations,
                 "median_seconds": fit_median, "min_seconds": times[0],
                 "median_cpu_seconds": cpu[cpu.len() / 2]},
        "splits": splits,
        "split_accuracy_fixed": split_acc,
        "stage_fixed": {"seconds": fixed_s, "accuracy": fixed.learned.accuracy},
        "stage_auto": {"seconds": auto_s, "accuracy": auto.learned.accuracy,
                        "search": auto.learned.search},
        "jobs": jobs,
    });
    std::fs::write(
        out.join("csd_bench.json"),
        serde_json::to_string_pretty(&report).expect("json"),
    )
    .expect("write");
    println!("{}", serde_json::to_string(&report).expect("json"));
}

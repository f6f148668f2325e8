//! Human-readable tables for build summaries and spectra.
use crate::engine::summary::{AblationRow, MeanStd, SplitChoice, Summary};
use std::fmt::Write;

fn pm(m: &MeanStd) -> String {
    format!("{:.4} ± {:.4}", m.mean, m.std)
}

/// The build table: per-stage work, then baseline vs learned metrics (like Table 1).
pub fn summary_table(s: &Summary) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{}: {} shapes, {} classes, scale {:.6}, {:.2} s",
        s.pipeline, s.shapes, s.classes, s.scale, s.seconds
    );
    if let Some(n) = s
        .notes
        .iter()
        .find(|n| n.starts_with("dataset.scale = auto"))
    {
        let _ = writeln!(o, "{n}");
    }
    let _ = writeln!(
        o,
        "\n{:<10} {:>9} {:>7} {:>9}",
        "stage", "computed", "reused", "seconds"
    );
    for (name, c) in s.stages.ordered() {
        let _ = writeln!(
            o,
            "{:<10} {:>9} {:>7} {:>9.2}",
            name, c.computed, c.reused, c.seconds
        );
    }
    let l = &s.learned;
    let learned_head = format!(
        "{} (test, {} splits)",
        if l.method == "none" {
            "no learning"
        } else {
            "learned"
        },
        l.splits
    );
    let _ = writeln!(
        o,
        "\n{:<9} {:>16} {:>24}",
        "metric", "baseline (all)", learned_head
    );
    let _ = writeln!(
        o,
        "{:<9} {:>16} {:>24}",
        "accuracy",
        pm(&l.euclidean_accuracy),
        pm(&l.accuracy)
    );
    let b = &s.baseline;
    for (name, base, learned) in [
        ("nn", b.nn, &l.nn),
        ("ft", b.ft, &l.ft),
        ("st", b.st, &l.st),
        ("em", b.em, &l.em),
        ("em max", s.em_ceiling.baseline, &s.em_ceiling.learned),
        ("dcg", b.dcg, &l.dcg),
        ("map", b.map, &l.map),
    ] {
        let _ = writeln!(o, "{:<9} {:>16.4} {:>24}", name, base, pm(learned));
    }
    let _ = writeln!(
        o,
        "(baseline accuracy: kNN in the descriptor space on the same splits; em max: the E of a \
         perfect ranking on the same set, bounded by the class sizes)"
    );
    if !l.search.is_empty() {
        o.push_str(&search_table(&l.search));
    }
    if let Some(rows) = &s.ablation {
        o.push_str(&ablation_table(rows));
    }
    if !s.skipped.is_empty() {
        let _ = writeln!(o, "\nskipped {} shapes:", s.skipped.len());
        for k in &s.skipped {
            let _ = writeln!(o, "  {}: {}", k.shape, k.error);
        }
    }
    o
}

/// The sweep table: one row per combination, main metrics as mean ± std.
pub fn sweep_table(
    keys: &[&str],
    runs: &[(Vec<String>, Summary)],
    total: &crate::engine::summary::Stages,
) -> String {
    let mut o = String::new();
    let widths: Vec<usize> = keys.iter().map(|k| k.len().max(8)).collect();
    for (k, w) in keys.iter().zip(&widths) {
        let _ = write!(o, "{k:<w$} ");
    }
    let _ = writeln!(
        o,
        "{:>17} {:>17} {:>17} {:>17} {:>8}",
        "accuracy", "nn", "ft", "map", "seconds"
    );
    for (values, s) in runs {
        for (v, w) in values.iter().zip(&widths) {
            let _ = write!(o, "{v:<w$} ");
        }
        let l = &s.learned;
        let _ = writeln!(
            o,
            "{:>17} {:>17} {:>17} {:>17} {:>8.2}",
            pm(&l.accuracy),
            pm(&l.nn),
            pm(&l.ft),
            pm(&l.map),
            s.seconds
        );
    }
    let _ = writeln!(
        o,
        "\nwhole sweep: {:<10} {:>9} {:>7}",
        "stage", "computed", "reused"
    );
    for (name, c) in total.ordered() {
        let _ = writeln!(
            o,
            "             {:<10} {:>9} {:>7}",
            name, c.computed, c.reused
        );
    }
    o
}

/// The hyperparameters the search chose, one line per split ("-" where not searched).
pub fn search_table(choices: &[SplitChoice]) -> String {
    let mut o = String::new();
    let opt = |v: Option<usize>| v.map_or("-".to_string(), |v| v.to_string());
    let _ = writeln!(
        o,
        "\nsearch (validation = 25% of each training split)\n{:<6} {:>4} {:>7} {:>9} {:>4} {:>9} {:>8} {:>7}",
        "split", "k", "outdim", "max_iter", "knn", "val acc", "val map", "trials"
    );
    for c in choices {
        let _ = writeln!(
            o,
            "{:<6} {:>4} {:>7} {:>9} {:>4} {:>9.4} {:>8} {:>7}",
            c.split,
            opt(c.k),
            opt(c.outdim),
            opt(c.max_iter),
            c.knn,
            c.validation_accuracy,
            c.validation_map
                .map_or("n/a".to_string(), |m| format!("{m:.4}")),
            c.trials
        );
    }
    o
}

/// The ablation (like the paper's Table 3): kNN accuracy on the test parts, and the
/// retrieval metrics, per descriptor without and with LMNN.
pub fn ablation_table(rows: &[AblationRow]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "\nablation (Table 3; test parts, mean ± std over the splits)\n{:<14} {:>17} {:>17} {:>17} {:>17} {:>10}",
        "descriptor", "accuracy", "nn", "ft", "map", "nn (all)"
    );
    for r in rows {
        let name = if r.learning == "none" {
            r.descriptor.to_uppercase().replace("SIHKS", "siHKS")
        } else {
            format!(
                "{}+LMNN",
                r.descriptor.to_uppercase().replace("SIHKS", "siHKS")
            )
        };
        let nn_all = if r.learning == "none" {
            format!("{:.4}", r.all_shapes_nn)
        } else {
            "-".to_string()
        };
        let _ = writeln!(
            o,
            "{:<14} {:>17} {:>17} {:>17} {:>17} {:>10}",
            name,
            pm(&r.accuracy),
            pm(&r.nn),
            pm(&r.ft),
            pm(&r.map),
            nn_all
        );
    }
    let _ = writeln!(
        o,
        "(nn (all): nearest neighbour among all shapes without learning, the paper's no-learning figure)"
    );
    o
}

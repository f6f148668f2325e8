//! The pipeline on ../shared/data/humans (300 meshes): skipped when the data is absent.
mod common;
use common::*;

#[test]
fn humans_dataset_builds_and_learning_helps() {
    let Some(_) = shared_humans() else {
        println!("skipped: ../shared/data/humans is not present beside the repository");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/humans.toml");
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let s = json(&csd(&build_args(&p, &cache, &out)));
    assert_eq!(s["shapes"], 300);
    assert_eq!(s["classes"], 15);
    let acc = s["learned"]["accuracy"]["mean"].as_f64().unwrap();
    let base_acc = s["learned"]["euclidean_accuracy"]["mean"].as_f64().unwrap();
    println!(
        "humans: baseline nn {:.4}, euclidean kNN accuracy {base_acc:.4}, CSD+LMNN accuracy {acc:.4} ± {:.4}, {:.1} s",
        s["baseline"]["nn"].as_f64().unwrap(),
        s["learned"]["accuracy"]["std"].as_f64().unwrap(),
        s["seconds"].as_f64().unwrap()
    );
    assert!(acc > base_acc, "LMNN must beat Euclidean kNN on humans");
}

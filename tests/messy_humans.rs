//! The messy-data acceptance test on a subset of `../shared/data/humans`: 5 shapes per class,
//! each re-triangulated on its own, then one corruption each (unwelded OBJ, STL, debris,
//! holes, non-manifold fins and a crack, flipped winding with needles, or none), built with
//! the default settings, against the same re-triangulated shapes without corruption.
//! Skips with a message when `../shared` is absent.
mod common;
#[path = "../bench/messy_gen.rs"]
mod messy_gen;
use common::*;
use std::path::Path;

fn write_set(dir: &Path, cla: &str, files: &[(String, Vec<u8>)]) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    std::fs::write(dir.join("humans.cla"), cla).unwrap();
    let p = dir.join("pipeline.toml");
    std::fs::write(
        &p,
        "name = \"messy\"\n[dataset]\nmeshes = \".\"\nlabels = \"humans.cla\"\n",
    )
    .unwrap();
    p
}

#[test]
fn messy_humans_build_with_defaults_and_match_the_clean_set() {
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    let cla = std::fs::read_to_string(src.join("humans.cla")).unwrap();
    let listing = messy_gen::cla_listing(&cla).unwrap();
    let jobs = messy_gen::plan(&listing, Some(5), None);
    let mut messy = Vec::new();
    let mut clean = Vec::new();
    let mut kinds = std::collections::BTreeSet::new();
    for job in &jobs {
        let stem = format!("{:04}", job.id);
        let mesh = csd::mesh::read_mesh(&src.join(format!("{stem}.obj"))).unwrap();
        let g = messy_gen::generate(&mesh, job, 1, &stem).unwrap();
        kinds.insert(job.kind.name());
        messy.push((format!("{stem}.{}", g.ext), g.bytes));
        let mut obj = Vec::new();
        csd::mesh::write_obj(&g.retriangulated, &mut obj).unwrap();
        clean.push((format!("{stem}.obj"), obj));
    }
    assert_eq!(
        kinds.len(),
        7,
        "every corruption is in the subset: {kinds:?}"
    );
    let cla = messy_gen::cla_text(&listing, &jobs);
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let run = |name: &str, files: &[(String, Vec<u8>)]| {
        let p = write_set(&dir.path().join(name), &cla, files);
        json(&csd(&build_args(
            &p,
            &cache,
            &dir.path().join(format!("out-{name}")),
        )))
    };
    let c = run("clean", &clean);
    let m = run("messy", &messy);
    let figures = |s: &serde_json::Value| {
        (
            s["learned"]["accuracy"]["mean"].as_f64().unwrap(),
            s["baseline"]["nn"].as_f64().unwrap(),
        )
    };
    let ((ca, cn), (ma, mn)) = (figures(&c), figures(&m));
    eprintln!(
        "messy humans subset ({} shapes): CSD+LMNN {ma:.3} (clean {ca:.3}), no-learning NN \
         {mn:.3} (clean {cn:.3}), messy build {:.1} s",
        jobs.len(),
        m["seconds"].as_f64().unwrap()
    );
    assert_eq!(
        m["shapes"].as_u64(),
        Some(jobs.len() as u64),
        "every messy shape built"
    );
    assert!(m["skipped"].as_array().unwrap().is_empty());
    // Within noise: 30 test shapes per split, so one shape is 0.033. Before this work the
    // soups never finished and debris alone cost 0.11.
    assert!(ma >= ca - 0.1, "CSD+LMNN messy {ma} vs clean {ca}");
    assert!(mn >= cn - 0.1, "no-learning NN messy {mn} vs clean {cn}");
}

/// Diagnostic (`cargo test --release --test messy_humans -- --ignored --nocapture`): per
/// corruption kind, how far the 30 smallest eigenvalues of the messy file (after the default
/// mesh stage) are from those of its clean re-triangulation, relative. `MESSY_KIND=holes`
/// keeps one kind, `MESSY_FILL=N` sets `mesh.fill_holes`, `MESSY_LAPLACIAN=cotan` the operator.
#[test]
#[ignore]
fn spectral_deviation_per_kind() {
    use csd::engine::config::{LaplacianCfg, MeshCfg};
    use csd::engine::queries::{laplacian_of, prepare_mesh, unit_area_eigenpairs};
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    let cla = std::fs::read_to_string(src.join("humans.cla")).unwrap();
    let listing = messy_gen::cla_listing(&cla).unwrap();
    let only = std::env::var("MESSY_KIND")
        .ok()
        .and_then(|k| messy_gen::Kind::from_name(&k));
    let jobs = messy_gen::plan(&listing, Some(2), only);
    let cfg = MeshCfg {
        fill_holes: std::env::var("MESSY_FILL")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(MeshCfg::default().fill_holes),
        ..MeshCfg::default()
    };
    let params = csd::spectral::EigenParams::new(30);
    let mut lap = LaplacianCfg::default();
    if std::env::var("MESSY_LAPLACIAN").as_deref() == Ok("cotan") {
        lap.kind = csd::engine::config::LaplacianKind::Cotan;
    }
    for job in &jobs {
        let stem = format!("{:04}", job.id);
        let mesh = csd::mesh::read_mesh(&src.join(format!("{stem}.obj"))).unwrap();
        let g = messy_gen::generate(&mesh, job, 1, &stem).unwrap();
        let format = if g.ext == "stl" {
            csd::mesh::MeshFormat::Stl
        } else {
            csd::mesh::MeshFormat::Obj
        };
        let raw = csd::mesh::parse_mesh(&g.bytes, format).unwrap();
        let mut notes = Vec::new();
        let m = prepare_mesh(raw, &cfg, &stem, &mut notes).unwrap();
        let spectrum = |m: &csd::mesh::Mesh| {
            let (e, _) = unit_area_eigenpairs(&laplacian_of(m, &lap).unwrap(), &params).unwrap();
            e.values
        };
        let (a, b) = (spectrum(&m), spectrum(&g.retriangulated));
        let dev = a
            .iter()
            .zip(&b)
            .skip(1)
            .map(|(x, y)| ((x - y) / y).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{stem} {:<12} max rel. deviation {dev:.4}  λ1 {:.3}/{:.3}  {}",
            job.kind.name(),
            a[1],
            b[1],
            notes.join(" | ")
        );
    }
}

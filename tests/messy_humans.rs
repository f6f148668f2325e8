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

/// Builds the first `per_class` shapes of each class, messy and clean (their
/// re-triangulations), with the defaults; returns ((CSD+LMNN accuracy, no-learning NN) of
/// the clean set, the same of the messy set, the messy summary). `skip` leaves out a kind.
fn compare(
    src: &Path,
    per_class: usize,
    skip: Option<messy_gen::Kind>,
) -> ((f64, f64), (f64, f64), serde_json::Value) {
    let cla = std::fs::read_to_string(src.join("humans.cla")).unwrap();
    let listing = messy_gen::cla_listing(&cla).unwrap();
    let mut jobs = messy_gen::plan(&listing, Some(per_class), None);
    jobs.retain(|j| Some(j.kind) != skip);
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
    assert_eq!(kinds.len(), 7 - skip.iter().count(), "{kinds:?}");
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
    assert_eq!(
        m["shapes"].as_u64(),
        Some(jobs.len() as u64),
        "every messy shape built"
    );
    assert!(m["skipped"].as_array().unwrap().is_empty());
    let ((ca, cn), (ma, mn)) = (figures(&c), figures(&m));
    eprintln!(
        "messy humans ({} shapes{}): CSD+LMNN {ma:.3} (clean {ca:.3}), no-learning NN {mn:.3} \
         (clean {cn:.3}), messy build {:.1} s",
        jobs.len(),
        skip.map(|k| format!(", without {}", k.name()))
            .unwrap_or_default(),
        m["seconds"].as_f64().unwrap()
    );
    ((ca, cn), (ma, mn), m)
}

#[test]
fn messy_humans_build_with_defaults_and_match_the_clean_set() {
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    let ((ca, cn), (ma, mn), _) = compare(&src, 5, None);
    // 30 test shapes per split, so one shape is 0.033. Before this work the soups never
    // finished and debris alone cost 0.11; the gap left is the holes' (see below): with
    // stop 20's fairing-only fill 0.947 against 1.000, with the fitted surface 0.980. The
    // no-learning NN compares each shape with only 4 others of its class here, and moves
    // by 0.013 per shape (0.773 against 0.853; on the full set 0.947 against 0.957).
    assert!(ma >= ca - 0.05, "CSD+LMNN messy {ma} vs clean {ca}");
    assert!(mn >= cn - 0.1, "no-learning NN messy {mn} vs clean {cn}");
}

/// The full set against its clean re-triangulation, with and without the holes kind
/// (`cargo test --release --test messy_humans full_set -- --ignored --nocapture`).
#[test]
#[ignore]
fn full_set_against_the_clean_set() {
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    compare(&src, 20, None);
    compare(&src, 20, messy_gen::Kind::from_name("holes"));
}

/// Per messy shape of the first `per_class` of each class (optionally of one kind): the
/// largest relative deviation of its 30 smallest eigenvalues, after the mesh stage `cfg`,
/// from those of its clean re-triangulation; with the kind and the mesh stage's notes.
fn deviations(
    src: &Path,
    per_class: usize,
    only: Option<messy_gen::Kind>,
    cfg: &csd::engine::config::MeshCfg,
    lap: &csd::engine::config::LaplacianCfg,
) -> Vec<(String, &'static str, f64, String)> {
    use csd::engine::queries::{laplacian_of, prepare_mesh, unit_area_eigenpairs};
    let cla = std::fs::read_to_string(src.join("humans.cla")).unwrap();
    let listing = messy_gen::cla_listing(&cla).unwrap();
    let params = csd::spectral::EigenParams::new(30);
    let mut out = Vec::new();
    for job in messy_gen::plan(&listing, Some(per_class), only) {
        let stem = format!("{:04}", job.id);
        let mesh = csd::mesh::read_mesh(&src.join(format!("{stem}.obj"))).unwrap();
        let g = messy_gen::generate(&mesh, &job, 1, &stem).unwrap();
        let format = if g.ext == "stl" {
            csd::mesh::MeshFormat::Stl
        } else {
            csd::mesh::MeshFormat::Obj
        };
        let raw = csd::mesh::parse_mesh(&g.bytes, format).unwrap();
        let mut notes = Vec::new();
        let m = prepare_mesh(raw, cfg, &stem, &mut notes).unwrap();
        let spectrum = |m: &csd::mesh::Mesh| {
            let (e, _) =
                unit_area_eigenpairs(&laplacian_of(m, lap, &Default::default()).unwrap(), &params)
                    .unwrap();
            e.values
        };
        let (a, b) = (spectrum(&m), spectrum(&g.retriangulated));
        let dev = a
            .iter()
            .zip(&b)
            .skip(1)
            .map(|(x, y)| ((x - y) / y).abs())
            .fold(0.0, f64::max);
        out.push((stem, job.kind.name(), dev, notes.join(" | ")));
    }
    out
}

/// What each repair recovers, per corruption kind, on 2 shapes per class: every kind but
/// holes gives its clean shape's spectrum after the default mesh stage, and filling the
/// holes brings those shapes closer to their unbroken spectrum than leaving them open.
#[test]
fn the_mesh_stage_recovers_each_corruption() {
    use csd::engine::config::{LaplacianCfg, MeshCfg};
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    let lap = LaplacianCfg::default();
    let devs = deviations(&src, 2, None, &MeshCfg::default(), &lap);
    let mut kinds = std::collections::BTreeSet::new();
    for (stem, kind, dev, notes) in &devs {
        kinds.insert(*kind);
        let bound = match *kind {
            "holes" => 0.5,
            // Fins stay (3 faces on an edge); the crack's vertices are welded shut.
            "nonmanifold" => 5e-3,
            _ => 1e-3,
        };
        assert!(*dev < bound, "{stem} ({kind}): deviation {dev} ({notes})");
    }
    assert_eq!(kinds.len(), 7, "{kinds:?}");
    let holes = messy_gen::Kind::from_name("holes");
    let open = MeshCfg {
        fill_holes: 0,
        ..MeshCfg::default()
    };
    let mean =
        |v: &[(String, &str, f64, String)]| v.iter().map(|x| x.2).sum::<f64>() / v.len() as f64;
    let filled = deviations(&src, 2, holes, &MeshCfg::default(), &lap);
    let unfilled = deviations(&src, 2, holes, &open, &lap);
    eprintln!(
        "holes: mean spectral deviation {:.3} filled, {:.3} open",
        mean(&filled),
        mean(&unfilled)
    );
    assert!(mean(&filled) < 0.6 * mean(&unfilled));
}

/// Diagnostic (`cargo test --release --test messy_humans -- --ignored --nocapture`): the
/// deviations of [`deviations`] printed per shape. `MESSY_KIND=holes` keeps one kind,
/// `MESSY_FILL=N` sets `mesh.fill_holes`, `MESSY_LAPLACIAN=cotan` the operator, `MESSY_PER=N`
/// the shapes per class (2; 20 is the whole set).
#[test]
#[ignore]
fn spectral_deviation_per_kind() {
    use csd::engine::config::{LaplacianCfg, LaplacianKind, MeshCfg};
    let Some(src) = shared_humans() else {
        eprintln!("skipped: ../shared/data/humans is absent");
        return;
    };
    let only = std::env::var("MESSY_KIND")
        .ok()
        .and_then(|k| messy_gen::Kind::from_name(&k));
    let cfg = MeshCfg {
        fill_holes: std::env::var("MESSY_FILL")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(MeshCfg::default().fill_holes),
        ..MeshCfg::default()
    };
    let mut lap = LaplacianCfg::default();
    if std::env::var("MESSY_LAPLACIAN").as_deref() == Ok("cotan") {
        lap.kind = LaplacianKind::Cotan;
    }
    let per_class = std::env::var("MESSY_PER")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    for (stem, kind, dev, notes) in deviations(&src, per_class, only, &cfg, &lap) {
        eprintln!("{stem} {kind:<12} max rel. deviation {dev:.4}  {notes}");
    }
}

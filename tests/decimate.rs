//! `mesh.target_faces`: a dense closed mesh decimates to about the target, stays one closed
//! manifold, and keeps its low spectrum; in a build, changing the target recomputes the mesh
//! stage and what depends on it, and nothing else.
mod common;
use common::*;
use csd::mesh::decimate::{decimate, largest_component};
use csd::mesh::Mesh;
use csd::procedural::primitives::icosphere;
use csd::spectral::{cotangent_laplacian, smallest_eigenpairs, EigenParams};
use std::collections::BTreeMap;
use std::path::Path;

/// An ellipsoid (semi-axes 1, 0.8, 0.6) from the 5-times subdivided icosphere: 20,480 faces,
/// no symmetry that would make its spectrum degenerate like the sphere's.
fn ellipsoid() -> Mesh {
    let mut m = icosphere(5);
    for v in &mut m.vertices {
        v[1] *= 0.8;
        v[2] *= 0.6;
    }
    m
}

/// Asserts a closed 2-manifold of sphere topology: every edge in exactly two faces, each
/// edge used once in each direction (consistent orientation), one component, χ = 2.
fn assert_closed_sphere(m: &Mesh) {
    let mut directed: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for f in &m.faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            *directed.entry((a, b)).or_default() += 1;
        }
    }
    for (&(a, b), &c) in &directed {
        assert_eq!(c, 1, "directed edge {a}->{b} used {c} times");
        assert_eq!(
            directed.get(&(b, a)),
            Some(&1),
            "edge {a}-{b} is a border or non-manifold edge"
        );
    }
    let edges = directed.len() / 2;
    let chi = m.vertices.len() as i64 - edges as i64 + m.faces.len() as i64;
    assert_eq!(chi, 2, "Euler characteristic");
    assert_eq!(csd::mesh::connected_components(m), 1);
    let used: std::collections::BTreeSet<u32> = m.faces.iter().flatten().copied().collect();
    assert_eq!(used.len(), m.vertices.len(), "unreferenced vertices remain");
}

fn spectrum(m: &Mesh, k: usize) -> Vec<f64> {
    let lap = cotangent_laplacian(m).unwrap();
    let p = EigenParams {
        k,
        ..EigenParams::default()
    };
    smallest_eigenpairs(&lap, &p).unwrap().values
}

#[test]
fn dense_ellipsoid_decimates_to_the_target_and_keeps_its_spectrum() {
    let dense = ellipsoid();
    assert_eq!(dense.faces.len(), 20480);
    let target = 4000;
    let (m, r) = decimate(&dense, target);
    assert_eq!(r.faces_before, 20480);
    assert_eq!(r.faces_after, m.faces.len());
    let f = m.faces.len() as f64;
    assert!(
        (f - target as f64).abs() <= 0.05 * target as f64,
        "{} faces for a target of {target}",
        m.faces.len()
    );
    assert_closed_sphere(&m);
    // Kept vertices keep their exact coordinates (collapses go onto existing vertices).
    for v in &m.vertices {
        assert!(dense.vertices.contains(v));
    }
    let (one, dropped) = largest_component(&m);
    assert_eq!((dropped, &one), (0, &m));
    let a = spectrum(&dense, 12);
    let b = spectrum(&m, 12);
    assert!(a[0].abs() < 1e-6 && b[0].abs() < 1e-6, "{a:?} {b:?}");
    let mut worst = 0f64;
    for i in 1..12 {
        let rel = (a[i] - b[i]).abs() / a[i];
        assert!(
            rel < 0.015,
            "eigenvalue {i}: {} vs {} ({rel:.4})",
            a[i],
            b[i]
        );
        worst = worst.max(rel);
    }
    eprintln!(
        "20480 -> {} faces: largest relative change of eigenvalues 1..11: {worst:.5}",
        m.faces.len()
    );
    // Deterministic.
    assert_eq!(decimate(&dense, target).0, m);
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn build(p: &Path, cache: &Path, out: &Path, sets: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "build",
        s(p),
        "--cache",
        s(cache),
        "--out",
        s(out),
        "--json",
        "--quiet",
    ];
    for x in sets {
        args.extend(["--set", x]);
    }
    json(&csd(&args))
}

#[test]
fn changing_target_faces_recomputes_mesh_and_downstream_only() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 2, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let per_shape = ["mesh", "laplacian", "eigen", "wks", "sihks", "pooled"];
    let plain = build(&p, &cache, &out, &[]);
    let n = plain["shapes"].as_u64().unwrap();
    let a = build(&p, &cache, &out, &["mesh.target_faces=1500"]);
    // Two pooled artifacts (wks, sihks) per shape.
    let count = |st: &str| if st == "pooled" { 2 * n } else { n };
    for st in per_shape {
        assert_eq!(stage(&a, st), (count(st), 0), "{st} with a new target");
    }
    assert!(
        a["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x.as_str().unwrap().contains("decimated")),
        "{}",
        a["notes"]
    );
    let b = build(&p, &cache, &out, &["mesh.target_faces=1000"]);
    for st in per_shape {
        assert_eq!(stage(&b, st), (count(st), 0), "{st} with another target");
    }
    // Unrelated: a WKS change under a target reuses mesh, Laplacian, eigenpairs and siHKS.
    let c = build(
        &p,
        &cache,
        &out,
        &["mesh.target_faces=1000", "descriptors.wks.variance=4"],
    );
    for st in ["mesh", "laplacian", "eigen", "sihks"] {
        assert_eq!(stage(&c, st), (0, n), "{st} after a WKS change");
    }
    assert_eq!(stage(&c, "wks"), (n, 0));
    // Going back computes nothing, and the undecimated keys are the ones from before.
    for (sets, want) in [(&[][..], &plain), (&["mesh.target_faces=1500"][..], &a)] {
        let again = build(&p, &cache, &out, sets);
        for st in per_shape.iter().chain(&["lmnn", "metrics"]) {
            assert_eq!(stage(&again, st).0, 0, "{st} recomputed going back");
        }
        assert_eq!(again["learned"], want["learned"]);
    }
}

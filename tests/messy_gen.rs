//! The messy-dataset generator (`bench/messy_gen.rs`, used by `cargo run --example messy`):
//! every kind does what its manifest says on a procedural ellipsoid, the re-triangulation
//! keeps a closed sphere, the same seed gives the same bytes, and the written `.cla` parses
//! back to the planned models.
#[path = "../bench/messy_gen.rs"]
mod messy_gen;

use csd::mesh::{parse_mesh, Mesh, MeshFormat};
use csd::procedural::primitives::icosphere;
use messy_gen::{generate, topology, Job, Kind, KINDS};

/// An ellipsoid from the 4-times subdivided icosphere (2,562 vertices): the generator
/// refines it (targets are 4k-12k vertices).
fn ellipsoid() -> Mesh {
    let mut m = icosphere(4);
    for v in &mut m.vertices {
        v[1] *= 0.8;
        v[2] *= 0.6;
    }
    m
}

fn job(index: usize) -> Job {
    Job {
        index,
        id: 1000 + index as u64,
        class: 0,
        kind: Kind::for_index(index),
    }
}

fn detail(g: &messy_gen::Generated, key: &str) -> usize {
    g.detail
        .split([' ', ','])
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{key} missing in {:?}", g.detail))
}

#[test]
fn every_kind_does_what_it_says_and_is_deterministic() {
    let src = ellipsoid();
    // Indices 0..14: every kind twice (both STL flavours).
    for index in 0..14 {
        let j = job(index);
        let g = generate(&src, &j, 7, "x").unwrap();
        let again = generate(&src, &j, 7, "x").unwrap();
        assert_eq!(
            g.bytes, again.bytes,
            "index {index}: same seed, other bytes"
        );
        let other = generate(&src, &j, 8, "x").unwrap();
        assert_ne!(g.bytes, other.bytes, "index {index}: the seed is ignored");

        let r = &g.retriangulated;
        let t = topology(r.vertices.len(), &r.faces);
        assert!(t.is_closed_oriented_manifold(), "{index}: {t:?}");
        assert_eq!((t.euler(), t.components), (2, 1));
        assert!((4000..=12000).contains(&r.vertices.len()));

        if j.kind == Kind::Stl {
            let binary = index % 2 == 0;
            assert_eq!(g.bytes.starts_with(b"solid"), !binary);
            if binary {
                assert_eq!(g.bytes.len(), 84 + 50 * g.faces);
            } else {
                let text = String::from_utf8(g.bytes.clone()).unwrap();
                assert_eq!(text.matches("endfacet").count(), g.faces);
            }
            continue;
        }
        let m = parse_mesh(&g.bytes, MeshFormat::Obj).unwrap();
        assert_eq!((m.vertices.len(), m.faces.len()), (g.vertices, g.faces));
        let t = topology(m.vertices.len(), &m.faces);
        match j.kind {
            Kind::Clean => assert_eq!(&m, r),
            Kind::Unwelded => {
                assert_eq!(m.vertices.len(), 3 * m.faces.len());
                assert_eq!(t.boundary_edges, 3 * m.faces.len());
            }
            Kind::Debris => {
                let n = detail(&g, "debris");
                assert!(n >= 16, "{}", g.detail);
                assert_eq!((t.components, t.boundary_edges), (1 + n, 3 * n));
            }
            Kind::Holes => {
                let n = detail(&g, "holes");
                assert!((3..=6).contains(&n), "{}", g.detail);
                assert_eq!((t.components, t.nonmanifold_edges), (1, 0));
                assert_eq!(t.euler(), 2 - n as i64);
                // Hole sizes are shares of the area (1–4% each, a patch kept once it has
                // at least half its drawn share): the manifest's share is the area lost.
                let share: f64 = g
                    .detail
                    .split([' ', ','])
                    .find_map(|kv| kv.strip_prefix("removed_area_share="))
                    .and_then(|v| v.parse().ok())
                    .unwrap();
                let area = |m: &Mesh| csd::mesh::repair::surface_area(m);
                let lost = 1.0 - area(&m) / area(r);
                assert!((lost - share).abs() < 1e-3, "{lost} vs {}", g.detail);
                assert!(
                    (0.005 * n as f64..=0.04 * n as f64).contains(&lost),
                    "{}",
                    g.detail
                );
            }
            Kind::Nonmanifold => {
                let fins = detail(&g, "fins");
                let crack = detail(&g, "crack_edges");
                assert_eq!(t.nonmanifold_edges, fins);
                assert_eq!(t.boundary_edges, 2 * crack + 2 * fins);
                assert_eq!(t.components, 1);
            }
            Kind::Flipped => {
                assert!(t.inconsistent_edges > 0);
                assert_eq!((t.boundary_edges, t.nonmanifold_edges), (0, 0));
                assert_eq!(m.vertices.len(), r.vertices.len() + detail(&g, "needles"));
            }
            Kind::Stl => unreachable!(),
        }
    }
}

#[test]
fn plan_and_cla_keep_every_class_and_kind() {
    let listing: Vec<(String, Vec<u64>)> = (0..15)
        .map(|c| (format!("class_{c}"), (0..20).map(|k| c * 20 + k).collect()))
        .collect();
    let all = messy_gen::plan(&listing, None, None);
    assert_eq!(all.len(), 300);
    let sub = messy_gen::plan(&listing, Some(3), None);
    assert_eq!(sub.len(), 45);
    for k in KINDS {
        assert!(
            sub.iter().any(|j| j.kind == k),
            "{k:?} missing in the subset"
        );
    }
    // A subset's jobs are the full plan's jobs (same index, kind).
    assert!(sub.iter().all(|j| all.contains(j)));
    let text = messy_gen::cla_text(&listing, &sub);
    let labels = csd::mesh::parse_cla(&text).unwrap();
    assert_eq!(labels.models.len(), 45);
    assert_eq!(messy_gen::cla_listing(&text).unwrap().len(), 15);
    let holes = messy_gen::plan(&listing, None, Some(Kind::Holes));
    assert!(holes
        .iter()
        .all(|j| j.kind == Kind::Holes && j.index % 7 == 4));
}

#[test]
fn decimating_retriangulation_stays_a_closed_sphere() {
    // 10,242 vertices: most targets (4k-12k) are below, so meshopt decimates.
    let mut src = icosphere(5);
    for v in &mut src.vertices {
        v[1] *= 0.8;
        v[2] *= 0.6;
    }
    let mut decimated = 0;
    for id in 0..4 {
        let mut rng = messy_gen::mesh_rng(3, id);
        let (m, r) = messy_gen::retriangulate(&src, &mut rng).unwrap();
        let t = topology(m.vertices.len(), &m.faces);
        assert!(t.is_closed_oriented_manifold(), "{t:?}");
        assert_eq!((t.euler(), t.components), (2, 1));
        assert!(r.flips > 0);
        decimated += usize::from(r.decimated);
    }
    assert!(decimated > 0, "no seed decimated");
}

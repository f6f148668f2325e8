//! `point_cloud_laplacian` against robust-laplacian's `point_cloud_laplacian`
//! (tests/data/robust/cloud_reference.json, written by bench/robust_cloud_reference.py).
use super::robust::point_cloud_laplacian;
use serde::Deserialize;

const REFERENCE: &str = include_str!("../../tests/data/robust/cloud_reference.json");

/// Every entry of L and of M within this, relative to the largest entry (or absolute below 1).
const REF_TOL: f64 = 1e-10;

#[derive(Deserialize)]
struct Reference {
    package: String,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    neighbours: usize,
    mollify_factor: f64,
    points: Vec<[f64; 3]>,
    #[serde(rename = "L_upper")]
    l_upper: Vec<(usize, usize, f64)>,
    #[serde(rename = "M")]
    m: Vec<f64>,
}

#[test]
fn point_cloud_laplacian_matches_robust_laplacian() {
    let r: Reference = serde_json::from_str(REFERENCE).expect("reference parses");
    assert!(r.package.starts_with("robust-laplacian"));
    assert!(r.cases.len() >= 5);
    for case in &r.cases {
        let lap = point_cloud_laplacian(&case.points, case.neighbours, case.mollify_factor)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let n = case.points.len();
        let mut want = std::collections::BTreeMap::new();
        for &(i, j, v) in &case.l_upper {
            want.insert((i, j), v);
        }
        let mut got = std::collections::BTreeMap::new();
        for (&v, (i, j)) in lap.stiffness.iter() {
            if i <= j {
                *got.entry((i, j)).or_insert(0.0) += v;
            }
        }
        let scale = want.values().fold(1.0f64, |a, v| a.max(v.abs()));
        let mut worst = (0.0f64, (0, 0));
        for (&ij, &w) in &want {
            let d = (got.get(&ij).copied().unwrap_or(0.0) - w).abs();
            if d > worst.0 {
                worst = (d, ij);
            }
        }
        for (&ij, &g) in &got {
            if !want.contains_key(&ij) && g.abs() > worst.0 {
                worst = (g.abs(), ij);
            }
        }
        assert!(
            worst.0 <= REF_TOL * scale,
            "{}: L differs by {:e} at {:?} (scale {scale:e})",
            case.name,
            worst.0,
            worst.1
        );
        assert_eq!(lap.mass.len(), n);
        let mscale = case.m.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for (i, (&a, &b)) in lap.mass.iter().zip(&case.m).enumerate() {
            assert!(
                (a - b).abs() <= REF_TOL * mscale,
                "{}: mass {i}: {a} vs {b}",
                case.name
            );
        }
    }
}

/// The stars are computed in Z-order and mapped back: the operator is, bit for bit, the one
/// of the same steps in the caller's order (the reference cases' clouds, in file order).
#[test]
fn the_spatial_order_leaves_every_bit_of_the_reference_operator() {
    use crate::cloud;
    let r: Reference = serde_json::from_str(REFERENCE).expect("reference parses");
    for case in &r.cases {
        let p = &case.points;
        let nb = cloud::k_nearest(p, case.neighbours).unwrap();
        let stars = cloud::local_stars(p, &nb, &cloud::normals(p, &nb));
        let soup = cloud::union_mesh(p, &stars);
        let mut want = super::robust::robust_laplacian(&soup, case.mollify_factor).unwrap();
        want.stiffness.map_inplace(|&v| v / 3.0);
        let got = point_cloud_laplacian(p, case.neighbours, case.mollify_factor).unwrap();
        assert_eq!(got.stiffness, want.stiffness, "{}", case.name);
        let mass: Vec<f64> = want.mass.iter().map(|m| m / 3.0).collect();
        assert_eq!(got.mass, mass, "{}", case.name);
    }
}

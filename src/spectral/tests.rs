//! Tests of the spectral layer against analytic spectra, hand-computed cotangents,
//! invariances and the dense reference path.
#![allow(clippy::needless_range_loop)] // index loops mirror the formulas
use super::dense::dense_eigenpairs;
use super::lanczos::lanczos_eigenpairs;
use super::*;
use super::{lanczos, problem};
use crate::mesh::repair::surface_area;
use crate::mesh::Mesh;
use crate::procedural::primitives::{disjoint_union, grid_square, icosphere, translate_mesh};
use std::f64::consts::PI;

/// Dense copy of the stiffness (small meshes only).
fn dense_a(lap: &Laplacian) -> Vec<Vec<f64>> {
    let n = lap.n();
    let mut a = vec![vec![0.0; n]; n];
    for (j, col) in lap.stiffness.outer_iterator().enumerate() {
        for (i, &v) in col.iter() {
            a[i][j] = v;
        }
    }
    a
}

/// y = A x through sprs' own iterators (independent of the solver's product).
fn a_times(lap: &Laplacian, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    for (j, col) in lap.stiffness.outer_iterator().enumerate() {
        for (i, &v) in col.iter() {
            y[i] += v * x[j];
        }
    }
    y
}

fn norm1(lap: &Laplacian) -> f64 {
    lap.stiffness
        .outer_iterator()
        .map(|c| c.iter().map(|(_, v)| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Checks B-orthonormality and the residual test of every returned pair.
fn check_pairs(lap: &Laplacian, e: &Eigenpairs, tol: f64) {
    let n = lap.n();
    assert_eq!(e.n, n);
    assert_eq!(e.vectors.len(), n * e.k());
    assert!(e.values.windows(2).all(|w| w[0] <= w[1]), "not ascending");
    let mut worst = 0.0f64;
    for i in 0..e.k() {
        let pi = e.vector(i).unwrap();
        for j in 0..=i {
            let pj = e.vector(j).unwrap();
            let g: f64 = (0..n).map(|r| pi[r] * lap.mass[r] * pj[r]).sum();
            let target = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((g - target).abs());
        }
    }
    assert!(worst < 1e-10, "B-orthonormality error {worst:e}");
    for (j, &lambda) in e.values.iter().enumerate() {
        let r = scaled_true_residual(lap, e.vector(j).unwrap(), lambda);
        assert!(r <= tol, "pair {j}: scaled residual {r:e} above {tol:e}");
    }
    assert!(e.stats.max_residual <= tol);
}

/// ‖Aφ − λBφ‖₂ / ((|λ| + ‖A‖₁)·‖φ‖_B), through sprs' iterators (independent of the solver).
fn scaled_true_residual(lap: &Laplacian, phi: &[f64], lambda: f64) -> f64 {
    let n = lap.n();
    let ap = a_times(lap, phi);
    let r: f64 = (0..n)
        .map(|i| (ap[i] - lambda * lap.mass[i] * phi[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let bn: f64 = (0..n)
        .map(|i| lap.mass[i] * phi[i] * phi[i])
        .sum::<f64>()
        .sqrt();
    r / ((lambda.abs() + norm1(lap)) * bn)
}

/// Icosphere with a smooth radial bump: no symmetry, so no repeated eigenvalues.
fn bumpy_sphere(s: u32) -> Mesh {
    let mut m = icosphere(s);
    for p in &mut m.vertices {
        let r = 1.0 + 0.15 * (3.0 * p[0]).sin() * (2.0 * p[1] + 0.3).cos() + 0.1 * p[2] * p[2];
        *p = [p[0] * r * 1.3, p[1] * r, p[2] * r * 0.8];
    }
    m
}

fn rel_close(a: f64, b: f64, tol: f64, floor: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(floor)
}

/// The first `count` eigenvalues of `got` equal the dense path's to 1e-10, relative to
/// max(|λ|, λ₁).
fn assert_matches_dense(got: &Eigenpairs, dense: &Eigenpairs, count: usize, what: &str) {
    let scale = dense.values[1];
    for j in 0..count {
        assert!(
            rel_close(got.values[j], dense.values[j], 1e-10, scale),
            "λ{j}: {what} {} dense {}",
            got.values[j],
            dense.values[j]
        );
    }
}

// ---------------------------------------------------------------- Laplacian ---------

#[test]
fn laplacian_of_two_triangles_by_hand() {
    // Face (0,1,2): cot at 0, 1, 2 = 1, 1, 0; area 1.
    // Face (0,3,1): cot at 0, 3, 1 = 1/2, 3/4, 1/2; area 2.
    let mesh = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, -2.0, 0.0],
        ],
        faces: vec![[0, 1, 2], [0, 3, 1]],
    };
    let lap = cotangent_laplacian(&mesh).unwrap();
    let a = dense_a(&lap);
    let expect = [
        [1.125, -0.375, -0.5, -0.25],
        [-0.375, 1.125, -0.5, -0.25],
        [-0.5, -0.5, 1.0, 0.0],
        [-0.25, -0.25, 0.0, 0.5],
    ];
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (a[i][j] - expect[i][j]).abs() < 1e-15,
                "A[{i}][{j}] = {}",
                a[i][j]
            );
        }
    }
    // (2,3) is not an edge: not stored at all.
    assert!(lap.stiffness.get(2, 3).is_none());
    let mass = [1.0, 1.0, 1.0 / 3.0, 2.0 / 3.0];
    for i in 0..4 {
        assert!((lap.mass[i] - mass[i]).abs() < 1e-15);
    }
}

#[test]
fn laplacian_of_right_and_obtuse_triangles() {
    // Right angle at vertex 0: cot 0, the two 45° angles cot 1.
    let right = Mesh {
        vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    let a = dense_a(&cotangent_laplacian(&right).unwrap());
    let expect = [[1.0, -0.5, -0.5], [-0.5, 0.5, 0.0], [-0.5, 0.0, 0.5]];
    for i in 0..3 {
        for j in 0..3 {
            assert!((a[i][j] - expect[i][j]).abs() < 1e-15);
        }
    }
    // Obtuse apex (cot = −3/4) gives a positive off-diagonal entry +3/8.
    let obtuse = Mesh {
        vertices: vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.5, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    let lap = cotangent_laplacian(&obtuse).unwrap();
    let a = dense_a(&lap);
    assert!((a[0][1] - 0.375).abs() < 1e-15);
    assert!((a[1][0] - 0.375).abs() < 1e-15);
    assert!(lap.mass.iter().all(|&m| (m - 0.5 / 3.0).abs() < 1e-15));
}

#[test]
fn non_manifold_edge_sums_all_triangles() {
    // Edge (0,1) shared by three triangles with apex cotangents 0, 3/4 and 0.
    let mesh = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 0.0, 2.0],
            [1.0, -1.0, 0.0],
        ],
        faces: vec![[0, 1, 2], [0, 1, 3], [1, 0, 4]],
    };
    let a = dense_a(&cotangent_laplacian(&mesh).unwrap());
    assert!((a[0][1] + 0.375).abs() < 1e-15, "A01 = {}", a[0][1]);
}

#[test]
fn laplacian_structural_properties() {
    for mesh in [bumpy_sphere(3), grid_square(7, 5)] {
        let lap = cotangent_laplacian(&mesh).unwrap();
        let n = lap.n();
        let a = dense_a(&lap);
        let scale = (0..n).map(|i| a[i][i].abs()).fold(0.0, f64::max);
        for i in 0..n {
            let row: f64 = a[i].iter().sum();
            assert!(row.abs() < 1e-13 * scale, "row {i} sums to {row:e}");
            for j in 0..n {
                assert_eq!(
                    a[i][j].to_bits(),
                    a[j][i].to_bits(),
                    "asymmetric at {i},{j}"
                );
            }
        }
        // xᵀAx ≥ 0 for pseudo-random x (A is PSD).
        let mut seed = 12345u64;
        for _ in 0..20 {
            let x: Vec<f64> = (0..n)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            let ax = a_times(&lap, &x);
            let q: f64 = x.iter().zip(&ax).map(|(p, q)| p * q).sum();
            assert!(q >= 0.0, "xᵀAx = {q:e}");
        }
        let total: f64 = lap.mass.iter().sum();
        let area = surface_area(&mesh);
        assert!(
            (total - area).abs() < 1e-12 * area,
            "mass {total} vs area {area}"
        );
    }
    let unit = cotangent_laplacian(&icosphere(5)).unwrap();
    let total: f64 = unit.mass.iter().sum();
    assert!((total - 4.0 * PI).abs() < 0.01 * 4.0 * PI);
}

#[test]
fn laplacian_is_deterministic_and_round_trips() {
    let mesh = bumpy_sphere(2);
    let a = cotangent_laplacian(&mesh).unwrap();
    let b = cotangent_laplacian(&mesh).unwrap();
    assert!(a.stiffness == b.stiffness && a.mass == b.mass);
    let bytes = bincode::serde::encode_to_vec(&a, bincode::config::standard()).unwrap();
    let (back, used): (Laplacian, usize) =
        bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
    assert_eq!(used, bytes.len());
    assert!(
        back.stiffness == a.stiffness,
        "stiffness changed in the round trip"
    );
    assert!(back.mass == a.mass, "mass changed in the round trip");
    assert!(back.stiffness.is_csc());
}

#[test]
fn laplacian_rejects_bad_meshes() {
    let tri = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let err = |vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>| {
        cotangent_laplacian(&Mesh { vertices, faces }).unwrap_err()
    };
    assert_eq!(err(vec![], vec![]), SpectralError::EmptyMesh);
    let mut isolated = tri.clone();
    isolated.push([5.0, 5.0, 5.0]);
    assert_eq!(
        err(isolated, vec![[0, 1, 2]]),
        SpectralError::IsolatedVertex { vertex: 3 }
    );
    assert_eq!(
        err(tri.clone(), vec![[0, 1, 3]]),
        SpectralError::FaceIndexOutOfRange {
            face: 0,
            index: 3,
            n: 3
        }
    );
    assert_eq!(
        err(tri.clone(), vec![[0, 1, 2], [0, 1, 1]]),
        SpectralError::DegenerateTriangle {
            face: 1,
            vertices: [0, 1, 1]
        }
    );
    let collinear = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    assert!(matches!(
        err(collinear, vec![[0, 1, 2]]),
        SpectralError::DegenerateTriangle { face: 0, .. }
    ));
    let mut nan = tri.clone();
    nan[1][2] = f64::NAN;
    assert_eq!(
        err(nan, vec![[0, 1, 2]]),
        SpectralError::NonFiniteVertex { vertex: 1 }
    );
    let msg = err(tri, vec![[0, 1, 7]]).to_string();
    assert!(
        msg.contains("vertex 7") && msg.contains("3 vertices"),
        "{msg}"
    );
}

// ---------------------------------------------------------------- eigenpairs --------

/// The unit sphere's first 49 eigenvalues: 0, then l(l+1) with multiplicity 2l+1 for
/// l = 1..6, each within 1% (the icosphere(5) discretisation error).
fn assert_unit_sphere_pattern(e: &Eigenpairs) {
    assert_sphere_pattern_to(e, 6);
}

/// The same for l = 1..`lmax`: (lmax + 1)² eigenvalues.
fn assert_sphere_pattern_to(e: &Eigenpairs, lmax: usize) {
    assert_eq!(e.k(), (lmax + 1) * (lmax + 1));
    assert!(e.values[0].abs() < 1e-8, "λ0 = {:e}", e.values[0]);
    let mut j = 1;
    for l in 1..=lmax {
        let exact = (l * (l + 1)) as f64;
        for _ in 0..2 * l + 1 {
            let v = e.values[j];
            assert!(
                (v - exact).abs() < 0.01 * exact,
                "λ{j} = {v}, expected ≈ {exact}"
            );
            j += 1;
        }
    }
}

#[test]
fn unit_sphere_spectrum() {
    let lap = cotangent_laplacian(&icosphere(5)).unwrap();
    assert_eq!(lap.n(), 10242);
    let params = EigenParams::new(49);
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    assert_unit_sphere_pattern(&e);
    check_pairs(&lap, &e, params.tol);
    assert!(e.stats.iterations > 0 && e.stats.operator_applications >= e.stats.iterations);
}

/// The Neumann spectrum of the unit square, π²(m² + n²) for m, n < 6, ascending: its 33
/// values below 36π² (where m or n = 6 would start) are the spectrum's first 33.
fn unit_square_neumann_eigenvalues() -> Vec<f64> {
    let mut exact: Vec<f64> = (0..6)
        .flat_map(|m| (0..6).map(move |n| PI * PI * (m * m + n * n) as f64))
        .collect();
    exact.sort_by(f64::total_cmp);
    exact
}

#[test]
fn unit_square_neumann_spectrum() {
    let lap = cotangent_laplacian(&grid_square(60, 60)).unwrap();
    let params = EigenParams::new(12);
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    let exact = unit_square_neumann_eigenvalues();
    assert!(e.values[0].abs() < 1e-8);
    for j in 1..12 {
        assert!(
            rel_close(e.values[j], exact[j], 0.015, 0.0),
            "λ{j} = {} vs {}",
            e.values[j],
            exact[j]
        );
    }
    check_pairs(&lap, &e, params.tol);
}

#[test]
fn disjoint_spheres_double_the_spectrum() {
    let one = icosphere(3);
    let two = disjoint_union(&[one.clone(), translate_mesh(&one, [3.0, 0.0, 0.0])]).unwrap();
    let lap1 = cotangent_laplacian(&one).unwrap();
    let lap2 = cotangent_laplacian(&two).unwrap();
    let params = EigenParams::new(20);
    let e1 = smallest_eigenpairs(&lap1, &EigenParams::new(10)).unwrap();
    let e2 = smallest_eigenpairs(&lap2, &params).unwrap();
    assert!(e2.values[0].abs() < 1e-8 && e2.values[1].abs() < 1e-8);
    assert!(
        e2.values[2] > 1.0,
        "only two zero eigenvalues: {:?}",
        &e2.values[..3]
    );
    for j in 1..10 {
        for c in 0..2 {
            assert!(
                rel_close(e2.values[2 * j + c], e1.values[j], 1e-9, 1.0),
                "λ{} = {} vs single sphere {}",
                2 * j + c,
                e2.values[2 * j + c],
                e1.values[j]
            );
        }
    }
    check_pairs(&lap2, &e2, params.tol);
}

#[test]
fn lanczos_matches_dense_path() {
    let lap = cotangent_laplacian(&icosphere(2)).unwrap();
    assert_eq!(lap.n(), 162);
    let params = EigenParams::new(20);
    let lz = lanczos_eigenpairs(&lap, &params, 16).unwrap();
    let de = dense_eigenpairs(&lap, 20).unwrap();
    assert!(lz.stats.iterations > 0, "the Lanczos path must run");
    assert_eq!(de.stats.iterations, 0);
    assert_matches_dense(&lz, &de, 20, "lanczos");
    check_pairs(&lap, &lz, params.tol);
    check_pairs(&lap, &de, params.tol);
    // The dispatcher takes the dense path here and agrees too.
    let auto = smallest_eigenpairs(&lap, &params).unwrap();
    assert_eq!(auto.stats.iterations, 0);
    assert_eq!(auto.values, de.values);
}

#[test]
fn multiplicity_above_block_width_is_found() {
    // Three identical spheres: λ0 = 0 three times and λ1 nine times (the icosahedral
    // l = 1 triple, exact), far above a block width of 2.
    let s = icosphere(1);
    let three = disjoint_union(&[
        s.clone(),
        translate_mesh(&s, [3.0, 0.0, 0.0]),
        translate_mesh(&s, [0.0, 3.0, 0.0]),
    ])
    .unwrap();
    let lap = cotangent_laplacian(&three).unwrap();
    let params = EigenParams::new(12);
    let lz = lanczos_eigenpairs(&lap, &params, 2).unwrap();
    let de = dense_eigenpairs(&lap, 12).unwrap();
    for j in 0..12 {
        assert!(
            rel_close(lz.values[j], de.values[j], 1e-9, de.values[3]),
            "λ{j}: lanczos {} dense {}",
            lz.values[j],
            de.values[j]
        );
    }
    assert!(lz.values[2].abs() < 1e-8 && lz.values[3] > 1.0);
    check_pairs(&lap, &lz, params.tol);
}

/// `mesh` with vertex i renumbered (i·step + offset) mod n (`step` coprime to n).
fn renumbered(mesh: &Mesh, step: usize, offset: usize) -> Mesh {
    let n = mesh.vertices.len();
    let perm: Vec<usize> = (0..n).map(|i| (i * step + offset) % n).collect();
    let mut vertices = vec![[0.0; 3]; n];
    for (i, &p) in perm.iter().enumerate() {
        vertices[p] = mesh.vertices[i];
    }
    Mesh {
        vertices,
        faces: mesh
            .faces
            .iter()
            .map(|f| f.map(|i| perm[i as usize] as u32))
            .collect(),
    }
}

#[test]
fn eigenvalues_invariant_to_rigid_motion_and_reordering() {
    let mesh = bumpy_sphere(3);
    let params = EigenParams::new(30);
    let base = smallest_eigenpairs(&cotangent_laplacian(&mesh).unwrap(), &params).unwrap();

    // Rotation about a skew axis plus a translation.
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let axis = [1.0 / 3f64.sqrt(); 3];
    let rot = |p: [f64; 3]| -> [f64; 3] {
        let d = axis[0] * p[0] + axis[1] * p[1] + axis[2] * p[2];
        let x = [
            axis[1] * p[2] - axis[2] * p[1],
            axis[2] * p[0] - axis[0] * p[2],
            axis[0] * p[1] - axis[1] * p[0],
        ];
        [0, 1, 2].map(|i| p[i] * c + x[i] * s + axis[i] * d * (1.0 - c))
    };
    let moved = Mesh {
        vertices: mesh.vertices.iter().map(|&p| rot(p)).collect(),
        faces: mesh.faces.clone(),
    };
    let moved = translate_mesh(&moved, [10.0, -4.0, 2.5]);

    // Vertex permutation i ↦ (i·7 + 3) mod n (7 is coprime to 642).
    let reordered = renumbered(&mesh, 7, 3);

    for other in [moved, reordered] {
        let e = smallest_eigenpairs(&cotangent_laplacian(&other).unwrap(), &params).unwrap();
        for j in 0..30 {
            assert!(
                rel_close(e.values[j], base.values[j], 1e-9, base.values[1]),
                "λ{j}: {} vs {}",
                e.values[j],
                base.values[j]
            );
        }
    }
}

#[test]
fn eigenvalues_scale_with_inverse_square_of_size() {
    let mesh = bumpy_sphere(3);
    let params = EigenParams::new(25);
    let e1 = smallest_eigenpairs(&cotangent_laplacian(&mesh).unwrap(), &params).unwrap();
    let big = Mesh {
        vertices: mesh.vertices.iter().map(|p| p.map(|x| 50.0 * x)).collect(),
        faces: mesh.faces.clone(),
    };
    let lap50 = cotangent_laplacian(&big).unwrap();
    let e50 = smallest_eigenpairs(&lap50, &params).unwrap();
    for j in 1..25 {
        assert!(
            rel_close(e50.values[j] * 2500.0, e1.values[j], 1e-9, 0.0),
            "λ{j}: {} · 2500 vs {}",
            e50.values[j],
            e1.values[j]
        );
    }
    check_pairs(&lap50, &e50, params.tol);
}

#[test]
fn solver_is_deterministic() {
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let params = EigenParams::new(20);
    let a = smallest_eigenpairs(&lap, &params).unwrap();
    let b = smallest_eigenpairs(&lap, &params).unwrap();
    assert_eq!(a.values, b.values);
    assert_eq!(a.vectors, b.vectors);
    assert_eq!(a.stats.iterations, b.stats.iterations);
}

#[test]
fn phase_times_are_parts_of_the_solve_and_never_stored() {
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let t = std::time::Instant::now();
    let e = smallest_eigenpairs(&lap, &EigenParams::new(20)).unwrap();
    let wall = t.elapsed().as_secs_f64();
    let p = e.stats.phases;
    for (name, v) in [
        ("solve", p.solve),
        ("orthogonalise", p.orthogonalise),
        ("projected_evd", p.projected_evd),
        ("ritz_vectors", p.ritz_vectors),
        ("residual_check", p.residual_check),
    ] {
        assert!(v > 0.0, "{name} took no time: {p:?}");
    }
    assert!(
        e.stats.factor_seconds + p.total() <= wall,
        "parts {p:?} + factorisation {} exceed the whole {wall}",
        e.stats.factor_seconds
    );
    // Timings are not a function of the input: the serialised stats ignore them.
    let cfg = bincode::config::standard();
    let bytes = bincode::serde::encode_to_vec(&e.stats, cfg).unwrap();
    let zeroed = EigenStats {
        phases: EigenPhases::default(),
        ..e.stats.clone()
    };
    assert_eq!(bytes, bincode::serde::encode_to_vec(&zeroed, cfg).unwrap());
    let (back, _): (EigenStats, usize) = bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
    assert_eq!(back, zeroed);
}

#[test]
fn batched_residual_checks_match_one_at_a_time() {
    // The batch must give every column's λ and residual bit for bit as the scalar path.
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let n = lap.n();
    let a = problem::SymCsc::new(&lap);
    let norm_a = a.norm1();
    let w: Vec<f64> = lap.mass.iter().map(|m| m.sqrt()).collect();
    let c = lanczos::CHECK_BLOCK;
    let x: Vec<f64> = (0..n * c)
        .map(|i| ((i * 7919) % 1013) as f64 / 1013.0 - 0.5)
        .collect();
    let mut batched = Vec::new();
    let mut check = lanczos::PairCheck::new(n);
    check.pairs::<{ lanczos::CHECK_BLOCK }>(&a, &lap.mass, &w, norm_a, &x, &mut batched);
    for (j, &(lambda, residual)) in batched.iter().enumerate() {
        let phi: Vec<f64> = x[j * n..(j + 1) * n]
            .iter()
            .zip(&w)
            .map(|(v, w)| v / w)
            .collect();
        let mut aphi = vec![0.0; n];
        a.mul(&phi, &mut aphi);
        let l = problem::rayleigh_quotient(&aphi, &lap.mass, &phi);
        assert_eq!(lambda.to_bits(), l.to_bits(), "λ of column {j}");
        let r = problem::scaled_residual(&aphi, &lap.mass, &phi, l, norm_a);
        assert_eq!(residual.to_bits(), r.to_bits(), "residual of column {j}");
    }
}

#[test]
fn solver_reports_errors() {
    let lap = cotangent_laplacian(&icosphere(3)).unwrap();
    let n = lap.n();
    let run = |p: EigenParams| smallest_eigenpairs(&lap, &p).unwrap_err();
    assert_eq!(
        run(EigenParams::new(n)),
        SpectralError::TooManyEigenpairs { k: n, n }
    );
    assert!(matches!(
        run(EigenParams::new(0)),
        SpectralError::InvalidParams(_)
    ));
    let bad_tol = EigenParams {
        tol: 0.5,
        ..EigenParams::new(5)
    };
    assert!(matches!(run(bad_tol), SpectralError::InvalidParams(_)));
    let nan_shift = EigenParams {
        shift: f64::NAN,
        ..EigenParams::new(5)
    };
    assert!(matches!(run(nan_shift), SpectralError::InvalidParams(_)));
    // σ = 1 lies above λ0 = 0: A − σB is indefinite.
    let big_shift = EigenParams {
        shift: 1.0,
        ..EigenParams::new(5)
    };
    let e = run(big_shift);
    assert_eq!(e, SpectralError::NotPositiveDefinite { shift: 1.0 });
    assert!(e.to_string().contains("shift may be too large"));
    // An unreachable tolerance with no restarts cannot converge.
    let strict = EigenParams {
        tol: 1e-17,
        max_restarts: 0,
        ..EigenParams::new(40)
    };
    assert!(matches!(
        run(strict),
        SpectralError::NoConvergence { restarts: 0, .. }
    ));
    // A malformed Laplacian is rejected, not trusted.
    let mut short = lap.clone();
    short.mass.pop();
    assert!(matches!(
        smallest_eigenpairs(&short, &EigenParams::new(5)),
        Err(SpectralError::MalformedLaplacian(_))
    ));
    let mut zero_mass = lap.clone();
    zero_mass.mass[7] = 0.0;
    assert_eq!(
        smallest_eigenpairs(&zero_mass, &EigenParams::new(5)).unwrap_err(),
        SpectralError::IsolatedVertex { vertex: 7 }
    );
}

// ------------------------------------------------------------ data benchmark -------

/// Minimal OBJ reader (`v x y z` and triangular `f a b c`, 1-based, `a/b/c` forms).
fn read_obj_for_test(path: &std::path::Path) -> Option<Mesh> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.take(3).filter_map(|t| t.parse().ok()).collect();
                vertices.push([*c.first()?, *c.get(1)?, *c.get(2)?]);
            }
            Some("f") => {
                let idx: Vec<u32> = it
                    .filter_map(|t| t.split('/').next()?.parse::<u32>().ok())
                    .collect();
                for w in 1..idx.len().saturating_sub(1) {
                    faces.push([idx[0] - 1, idx[w] - 1, idx[w + 1] - 1]);
                }
            }
            _ => {}
        }
    }
    Some(Mesh { vertices, faces })
}

#[test]
#[ignore = "needs /work/shared/data/humans/0000.obj; run with --ignored --nocapture"]
fn human_benchmark() {
    let path = std::path::Path::new("/work/shared/data/humans/0000.obj");
    let mesh = read_obj_for_test(path).expect("benchmark mesh present");
    for scale in [1.0, 50.0] {
        let m = Mesh {
            vertices: mesh.vertices.iter().map(|p| p.map(|x| x * scale)).collect(),
            faces: mesh.faces.clone(),
        };
        let t0 = std::time::Instant::now();
        let lap = cotangent_laplacian(&m).unwrap();
        let t1 = std::time::Instant::now();
        let params = EigenParams::new(100);
        let e = smallest_eigenpairs(&lap, &params).unwrap();
        let t2 = std::time::Instant::now();
        println!(
            "scale {scale}: n = {}, laplacian {:.1} ms, eigen {:.1} ms (factor {:.1} ms), \
             iterations {}, operator applications {}, max residual {:.2e}, λ1 = {:.6e}, λ99 = {:.6e}",
            lap.n(),
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            e.stats.factor_seconds * 1e3,
            e.stats.iterations,
            e.stats.operator_applications,
            e.stats.max_residual,
            e.values[1],
            e.values[99]
        );
        check_pairs(&lap, &e, params.tol);
    }
}

#[test]
fn eigenpairs_do_not_depend_on_the_shift() {
    // Any σ below λ₀ = 0 defines the same problem; only the conditioning differs. The tiny
    // reference shift is moved to −10⁻²·4π/area (= −0.01 on the unit sphere) internally.
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let at = |shift: f64| {
        let p = EigenParams {
            shift,
            ..EigenParams::new(30)
        };
        let e = smallest_eigenpairs(&lap, &p).unwrap();
        check_pairs(&lap, &e, p.tol);
        e.values
    };
    let (tiny, far) = (at(-1e-5), at(-0.7));
    for j in 0..30 {
        assert!(
            rel_close(tiny[j], far[j], 1e-10, far[1]),
            "λ{j}: σ = −1e−5 gives {}, σ = −0.7 gives {}",
            tiny[j],
            far[j]
        );
    }
}

// ---------------------------------------------------------------- spectrum slicing --

#[test]
fn inertia_counts_the_eigenvalues_below_the_shift() {
    // Sylvester: the LDLᵀ of A − σB has as many negative pivots as eigenvalues below σ.
    let lap = cotangent_laplacian(&bumpy_sphere(2)).unwrap();
    let n = lap.n();
    let de = dense_eigenpairs(&lap, n - 1).unwrap();
    let a = problem::SymCsc::new(&lap);
    let pattern = factor::ShiftedPattern::new(&a, &lap.mass);
    let symbolic = pattern.symbolic().unwrap();
    for j in [3usize, 17, 40, 100] {
        let sigma = 0.5 * (de.values[j - 1] + de.values[j]);
        let (_, below) = factor::ShiftInvert::ldlt(&symbolic, &pattern, sigma, 1).unwrap();
        assert_eq!(below, j, "σ = {sigma} between λ{} and λ{j}", j - 1);
    }
}

#[test]
fn simplicial_and_supernodal_factors_agree() {
    // The row-major simplicial solve against faer's supernodal one, LLᵀ and LDLᵀ, and
    // the inertia read from either factor's pivots.
    use faer::sparse::linalg::SupernodalThreshold;
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let n = lap.n();
    let de = dense_eigenpairs(&lap, 30).unwrap();
    let a = problem::SymCsc::new(&lap);
    let pattern = factor::ShiftedPattern::new(&a, &lap.mass);
    let simp = pattern
        .symbolic_with(SupernodalThreshold::FORCE_SIMPLICIAL)
        .unwrap();
    let sup = pattern
        .symbolic_with(SupernodalThreshold::FORCE_SUPERNODAL)
        .unwrap();
    let src: Vec<f64> = (0..n * 8)
        .map(|i| ((i * 7919) % 1013) as f64 / 1013.0 - 0.5)
        .collect();
    let close = |x: &[f64], y: &[f64]| {
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-11 * scale)
    };
    for c in [1usize, 3, 8] {
        let (mut p, mut q) = (vec![0.0; n * c], vec![0.0; n * c]);
        factor::ShiftInvert::llt(&simp, &pattern, -0.1, c)
            .unwrap()
            .apply(&src, &mut p, c);
        factor::ShiftInvert::llt(&sup, &pattern, -0.1, c)
            .unwrap()
            .apply(&src, &mut q, c);
        assert!(close(&p, &q), "LLᵀ solves differ for {c} columns");
        let sigma = 0.5 * (de.values[20] + de.values[21]);
        let (mut op1, below1) = factor::ShiftInvert::ldlt(&simp, &pattern, sigma, c).unwrap();
        let (mut op2, below2) = factor::ShiftInvert::ldlt(&sup, &pattern, sigma, c).unwrap();
        assert_eq!((below1, below2), (21, 21));
        op1.apply(&src, &mut p, c);
        op2.apply(&src, &mut q, c);
        assert!(close(&p, &q), "LDLᵀ solves differ for {c} columns");
    }
}

#[test]
fn automatic_slices_follow_the_factor_size() {
    // slices = 0 takes the path auto_slices names, bit for bit, on either side of the rule.
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let n = lap.n();
    let entries = lanczos::Analysis::new(&lap).unwrap().symbolic.len_val();
    let per_vertex = entries as f64 / n as f64;
    let k_one = (per_vertex / eigen::AUTO_FILL_PER_PAIR) as usize - 4;
    let k_sliced = (per_vertex / eigen::AUTO_FILL_PER_PAIR) as usize + 4;
    assert!(n > 2 * k_sliced + 32, "the mesh must take the Lanczos path");
    assert_eq!(eigen::auto_slices(n, entries, k_one), 1);
    assert_eq!(eigen::auto_slices(n, entries, k_sliced), eigen::AUTO_SLICES);
    for (k, expect) in [(k_one, 1), (k_sliced, eigen::AUTO_SLICES)] {
        let with = |slices| {
            smallest_eigenpairs(
                &lap,
                &EigenParams {
                    slices,
                    ..EigenParams::new(k)
                },
            )
            .unwrap()
        };
        let (auto, fixed) = (with(0), with(expect));
        assert_eq!(auto.stats.slices, expect, "k = {k}");
        assert_eq!(auto.values, fixed.values);
        assert_eq!(auto.vectors, fixed.vectors);
        check_pairs(&lap, &auto, EigenParams::DEFAULT_TOL);
    }
}

#[test]
fn sliced_unit_sphere_keeps_every_multiplicity() {
    // l(l+1) with multiplicity 2l+1, l ≤ 6: slice boundaries fall inside clusters' reach,
    // and each cluster (up to 13 copies) is wider than the slices' block of 4.
    let lap = cotangent_laplacian(&icosphere(5)).unwrap();
    let params = EigenParams::new(49);
    let e = slicing::sliced_eigenpairs(&lap, &params, 3).unwrap();
    assert_eq!(e.stats.slices, 3);
    assert_unit_sphere_pattern(&e);
    check_pairs(&lap, &e, params.tol);
    // The single-shift solver finds the same values.
    let single = lanczos_eigenpairs(&lap, &params, eigen::DEFAULT_BLOCK).unwrap();
    for j in 0..49 {
        assert!(
            rel_close(e.values[j], single.values[j], 1e-10, 1.0),
            "λ{j}: sliced {} single {}",
            e.values[j],
            single.values[j]
        );
    }
}

#[test]
fn sliced_matches_dense_path() {
    let lap = cotangent_laplacian(&bumpy_sphere(2)).unwrap();
    let k = 60;
    let de = dense_eigenpairs(&lap, k).unwrap();
    for slices in [2, 4] {
        let e = slicing::sliced_eigenpairs(&lap, &EigenParams::new(k), slices).unwrap();
        assert_matches_dense(&e, &de, k, &format!("{slices} slices"));
        check_pairs(&lap, &e, EigenParams::DEFAULT_TOL);
    }
}

#[test]
fn sliced_disjoint_spheres_find_both_zero_eigenvalues() {
    let one = icosphere(3);
    let two = disjoint_union(&[one.clone(), translate_mesh(&one, [3.0, 0.0, 0.0])]).unwrap();
    let lap = cotangent_laplacian(&two).unwrap();
    let e = slicing::sliced_eigenpairs(&lap, &EigenParams::new(70), 3).unwrap();
    assert!(e.values[0].abs() < 1e-8 && e.values[1].abs() < 1e-8);
    assert!(e.values[2] > 1.0, "{:?}", &e.values[..3]);
    // Every eigenvalue of the pair comes twice.
    for j in 0..35 {
        assert!(
            rel_close(e.values[2 * j], e.values[2 * j + 1], 1e-9, 1.0),
            "λ{} = {} vs λ{} = {}",
            2 * j,
            e.values[2 * j],
            2 * j + 1,
            e.values[2 * j + 1]
        );
    }
    check_pairs(&lap, &e, EigenParams::DEFAULT_TOL);
}

#[test]
fn lowdin_step_orthonormalises_and_bounds_the_residuals() {
    // Exact eigenvectors (working coordinates x = B^{1/2} φ), then the second half tilted
    // towards the first by ~1e-9, as vectors of neighbouring slices are.
    let lap = cotangent_laplacian(&bumpy_sphere(2)).unwrap();
    let (n, m) = (lap.n(), 40);
    let de = dense_eigenpairs(&lap, m).unwrap();
    let sqrt_mass: Vec<f64> = lap.mass.iter().map(|v| v.sqrt()).collect();
    let mut x: Vec<f64> = (0..m)
        .flat_map(|j| {
            let phi = de.vector(j).unwrap();
            phi.iter()
                .zip(&sqrt_mass)
                .map(|(p, w)| p * w)
                .collect::<Vec<_>>()
        })
        .collect();
    for j in m / 2..m {
        for i in 0..m / 2 {
            let c = 1e-9 * (((i * 7 + j * 3) % 11) as f64 - 5.0) / 5.0;
            for r in 0..n {
                x[j * n + r] += c * x[i * n + r];
            }
        }
    }
    let na = norm1(&lap);
    let true_residual = |x: &[f64], j: usize, lambda: f64| {
        let phi: Vec<f64> = x[j * n..(j + 1) * n]
            .iter()
            .zip(&sqrt_mass)
            .map(|(v, w)| v / w)
            .collect();
        scaled_true_residual(&lap, &phi, lambda)
    };
    let mut pairs: Vec<(f64, f64)> = (0..m)
        .map(|j| (de.values[j], true_residual(&x, j, de.values[j])))
        .collect();
    let max_w = sqrt_mass.iter().copied().fold(0.0, f64::max);
    assert!(slicing::lowdin_step(&mut x, n, &mut pairs, na, max_w, 1e-8));
    let mut worst = 0.0f64;
    for i in 0..m {
        for j in 0..=i {
            let g: f64 = (0..n).map(|r| x[i * n + r] * x[j * n + r]).sum();
            worst = worst.max((g - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    assert!(
        worst < 1e-13,
        "orthonormality error {worst:e} after the step"
    );
    for (j, &(lambda, bound)) in pairs.iter().enumerate() {
        let r = true_residual(&x, j, lambda);
        assert!(
            r <= bound,
            "pair {j}: residual {r:e} above its bound {bound:e}"
        );
    }
    // A large tilt is refused (the caller runs a Rayleigh–Ritz instead) and x is kept.
    let before = x.clone();
    for r in 0..n {
        x[(m - 1) * n + r] += 1e-3 * x[r];
    }
    let kept = x.clone();
    assert!(!slicing::lowdin_step(
        &mut x, n, &mut pairs, na, max_w, 1e-8
    ));
    assert_eq!(x, kept);
    assert_ne!(x, before);
}

/// Runs `f` on a fresh rayon pool of `threads` threads.
fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn single_shift_result_does_not_depend_on_the_thread_count() {
    // Solves and basis products run as fixed halves that rayon may put on two threads.
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    assert_one_shift_same_on_one_and_two_threads(&lap, &EigenParams::new(60));
}

/// One shift's pairs on one thread and on two: the same bits, and valid.
fn assert_one_shift_same_on_one_and_two_threads(lap: &Laplacian, params: &EigenParams) {
    let run = |threads| on_threads(threads, || smallest_eigenpairs(lap, params).unwrap());
    let (one, two) = (run(1), run(2));
    assert_eq!(one.stats.slices, 1);
    assert_eq!(one.values, two.values);
    assert_eq!(one.vectors, two.vectors);
    check_pairs(lap, &one, params.tol);
}

#[test]
fn sliced_result_does_not_depend_on_the_thread_count() {
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let params = EigenParams::new(100);
    let run = |threads| {
        on_threads(threads, || {
            slicing::sliced_eigenpairs(&lap, &params, 3).unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.values, two.values);
    assert_eq!(one.vectors, two.vectors);
    // The dispatcher slices when asked, and keeps one shift by default; both agree.
    let asked = EigenParams {
        slices: 3,
        ..params.clone()
    };
    assert_eq!(
        smallest_eigenpairs(&lap, &asked).unwrap().values,
        one.values
    );
    let single = smallest_eigenpairs(&lap, &params).unwrap();
    assert_eq!(single.stats.slices, 1);
    for j in 0..100 {
        assert!(
            rel_close(single.values[j], one.values[j], 1e-10, 1.0),
            "λ{j}"
        );
    }
    let bad = EigenParams {
        slices: slicing::MAX_SLICES + 1,
        ..params.clone()
    };
    assert!(matches!(
        smallest_eigenpairs(&lap, &bad),
        Err(SpectralError::InvalidParams(_))
    ));
}

// ------------------------------------------- bounded work on huge null spaces -------

/// Every face with its own three vertex copies: one connected component per face.
fn unweld(m: &Mesh) -> Mesh {
    let mut vertices = Vec::with_capacity(3 * m.faces.len());
    let mut faces = Vec::with_capacity(m.faces.len());
    for f in &m.faces {
        let b = vertices.len() as u32;
        vertices.extend(f.iter().map(|&v| m.vertices[v as usize]));
        faces.push([b, b + 1, b + 2]);
    }
    Mesh { vertices, faces }
}

fn scaled(m: &Mesh, s: f64) -> Mesh {
    Mesh {
        vertices: m.vertices.iter().map(|p| p.map(|x| x * s)).collect(),
        faces: m.faces.clone(),
    }
}

fn tetrahedron() -> Mesh {
    Mesh {
        vertices: vec![
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ],
        faces: vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]],
    }
}

#[test]
fn null_components_count_the_pieces() {
    let s = icosphere(1);
    let one = cotangent_laplacian(&s).unwrap();
    assert_eq!(problem::null_components(&problem::SymCsc::new(&one)), 1);
    let three = disjoint_union(&[
        s.clone(),
        translate_mesh(&s, [3.0, 0.0, 0.0]),
        translate_mesh(&tetrahedron(), [0.0, 3.0, 0.0]),
    ])
    .unwrap();
    let lap = cotangent_laplacian(&three).unwrap();
    assert_eq!(problem::null_components(&problem::SymCsc::new(&lap)), 3);
    let soup = cotangent_laplacian(&unweld(&s)).unwrap();
    assert_eq!(
        problem::null_components(&problem::SymCsc::new(&soup)),
        s.faces.len()
    );
}

#[test]
fn soup_fails_before_any_factorisation_with_a_clear_message() {
    // icosphere(3): 1280 faces, so 3840 vertices and 1280 components; k = 10.
    let lap = cotangent_laplacian(&unweld(&icosphere(3))).unwrap();
    for slices in [0, 1, 3] {
        let params = EigenParams {
            slices,
            ..EigenParams::new(10)
        };
        let err = smallest_eigenpairs(&lap, &params).unwrap_err();
        assert_eq!(
            err,
            SpectralError::TooManyComponents {
                components: 1280,
                k: 10
            }
        );
        let msg = err.to_string();
        assert!(!msg.contains('\n'), "{msg}");
        assert!(
            msg.contains("1280 connected components") && msg.contains("mesh.components"),
            "{msg}"
        );
    }
    let err = slicing::sliced_eigenpairs(&lap, &EigenParams::new(10), 3).unwrap_err();
    assert!(matches!(err, SpectralError::TooManyComponents { .. }));
    // Exactly k components is refused too; k − 1 is solved (k − 1 zeros, then the rest).
    let pieces: Vec<Mesh> = (0..6)
        .map(|i| translate_mesh(&icosphere(1), [3.0 * i as f64, 0.0, 0.0]))
        .collect();
    let lap = cotangent_laplacian(&disjoint_union(&pieces).unwrap()).unwrap();
    assert!(matches!(
        smallest_eigenpairs(&lap, &EigenParams::new(6)),
        Err(SpectralError::TooManyComponents {
            components: 6,
            k: 6
        })
    ));
    let e = smallest_eigenpairs(&lap, &EigenParams::new(7)).unwrap();
    assert!(
        e.values[5].abs() < 1e-8 && e.values[6] > 1.0,
        "{:?}",
        e.values
    );
    check_pairs(&lap, &e, EigenParams::DEFAULT_TOL);
}

#[test]
fn cluster_far_wider_than_k_falls_back_to_one_shift_within_its_bound() {
    // 20 identical icospheres: λ = 0 twenty times, the l = 1 triple sixty times. With
    // k = 25 the count below the slicing's top exceeds 2k + 8, so the sliced solve refuses
    // and the one shift, with its rounds bounded by k, returns 20 zeros and 5 copies.
    let s = icosphere(1);
    let pieces: Vec<Mesh> = (0..20)
        .map(|i| translate_mesh(&s, [3.0 * i as f64, 0.0, 0.0]))
        .collect();
    let lap = cotangent_laplacian(&disjoint_union(&pieces).unwrap()).unwrap();
    let params = EigenParams {
        slices: 3,
        ..EigenParams::new(25)
    };
    assert!(matches!(
        slicing::sliced_eigenpairs(&lap, &params, 3),
        Err(SpectralError::SliceCountTooLarge { k: 25, max: 58, .. })
    ));
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    check_pairs(&lap, &e, params.tol);
    let zeros = e.values.iter().filter(|v| v.abs() < 1e-8).count();
    assert_eq!(zeros, 20, "{:?}", e.values);
    for w in e.values[20..].windows(2) {
        assert!(rel_close(w[0], w[1], 1e-9, 1.0), "{:?}", e.values);
    }
    assert!(e.stats.iterations <= eigen::max_block_steps(lap.n(), &params));
}

/// `../shared/data/humans/0000.obj` beside the repository (or beside a worktree folder).
fn shared_human() -> Option<std::path::PathBuf> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    [
        "../shared/data/humans/0000.obj",
        "../../shared/data/humans/0000.obj",
    ]
    .iter()
    .map(|p| root.join(p))
    .find(|p| p.is_file())
}

#[test]
fn unwelded_human_fails_fast() {
    let Some(path) = shared_human() else {
        println!("skipped: ../shared/data/humans/0000.obj is not present beside the repository");
        return;
    };
    let mesh = crate::mesh::read_mesh(&path).unwrap();
    let soup = unweld(&mesh);
    let lap = cotangent_laplacian(&soup).unwrap();
    for slices in [0, 1, 3] {
        let t0 = std::time::Instant::now();
        let params = EigenParams {
            slices,
            ..EigenParams::new(10)
        };
        let err = smallest_eigenpairs(&lap, &params).unwrap_err();
        println!(
            "unwelded human, {} vertices, slices {slices}: {err} ({:.1} ms)",
            lap.n(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!(
            err,
            SpectralError::TooManyComponents {
                components: mesh.faces.len(),
                k: 10
            }
        );
    }
}

/// A random triangle p, p + u, p + v with |u × v| ≥ 0.2 (well shaped enough that its
/// nonzero eigenvalues are far from 0).
fn random_triangle(rng: &mut rand_chacha::ChaCha8Rng) -> [[f64; 3]; 3] {
    use rand::Rng;
    let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    loop {
        let p = [unit() * 10.0, unit() * 10.0, unit() * 10.0];
        let u = [unit(), unit(), unit()];
        let v = [unit(), unit(), unit()];
        let c = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        if (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() >= 0.2 {
            return [
                p,
                std::array::from_fn(|d| p[d] + u[d]),
                std::array::from_fn(|d| p[d] + v[d]),
            ];
        }
    }
}

/// `pieces` disjoint components: random triangles (kind 0), tetrahedra (1) or
/// icospheres(1) (2), the solids of one size (`identical`, so clusters of multiplicity
/// pieces × the piece's own) or of random sizes in [0.5, 2].
fn many_pieces(kind: u8, pieces: usize, identical: bool, seed: u64) -> Mesh {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    if kind == 0 {
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        for _ in 0..pieces {
            let b = vertices.len() as u32;
            vertices.extend(random_triangle(&mut rng));
            faces.push([b, b + 1, b + 2]);
        }
        return Mesh { vertices, faces };
    }
    let base = if kind == 1 {
        tetrahedron()
    } else {
        icosphere(1)
    };
    let parts: Vec<Mesh> = (0..pieces)
        .map(|i| {
            let s = if identical {
                1.0
            } else {
                0.5 + 1.5 * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
            };
            translate_mesh(&scaled(&base, s), [5.0 * i as f64, 0.0, 0.0])
        })
        .collect();
    disjoint_union(&parts).unwrap()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(96))]

    /// Soups and meshes of many pieces: the solver returns k verified pairs with exactly
    /// one zero eigenvalue per piece when there are fewer pieces than k, the component
    /// error otherwise, and never more block steps than its documented bound.
    #[test]
    fn many_components_give_k_pairs_or_the_component_error(
        kind in 0u8..3,
        pieces in proptest::prop_oneof![1usize..30, 1usize..200],
        k in 3usize..30,
        identical in proptest::bool::ANY,
        slices in proptest::sample::select(vec![0usize, 1, 3]),
        seed in proptest::num::u64::ANY,
    ) {
        let mesh = many_pieces(kind, pieces, identical, seed);
        let lap = cotangent_laplacian(&mesh).unwrap();
        let n = lap.n();
        proptest::prop_assume!(k < n);
        let params = EigenParams { slices, ..EigenParams::new(k) };
        match smallest_eigenpairs(&lap, &params) {
            Ok(e) => {
                proptest::prop_assert!(pieces < k, "{pieces} pieces, k = {k}: no error");
                proptest::prop_assert_eq!(e.k(), k);
                check_pairs(&lap, &e, params.tol);
                let zeros = e.values.iter().filter(|v| v.abs() < 1e-6).count();
                proptest::prop_assert_eq!(zeros, pieces, "{:?}", e.values);
                proptest::prop_assert!(e.values[pieces] > 1e-2, "{:?}", e.values);
                proptest::prop_assert!(
                    e.stats.iterations <= eigen::max_block_steps(n, &params),
                    "{} block steps above the bound {}",
                    e.stats.iterations,
                    eigen::max_block_steps(n, &params)
                );
            }
            Err(err) => proptest::prop_assert_eq!(
                err,
                SpectralError::TooManyComponents { components: pieces, k }
            ),
        }
    }
}

#[test]
fn tree_split_halves_are_whole_subtrees_and_solve_as_one_thread() {
    // The two-thread split of a supernodal factor's elimination tree: every supernode in
    // exactly one half or among the shared ancestors, each half's parents in the same half
    // or among the ancestors, the ancestors' parents ancestors; and its block solves (LLᵀ
    // and LDLᵀ, 8 and 3 columns) agree with the one-thread solve to rounding.
    use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
    use faer::sparse::linalg::SupernodalThreshold;
    let lap = cotangent_laplacian(&bumpy_sphere(6)).unwrap();
    let n = lap.n();
    assert!(n >= factor::PAR_SOLVE_MIN_N);
    let a = problem::SymCsc::new(&lap);
    let pattern = factor::ShiftedPattern::new(&a, &lap.mass);
    let mut sym = pattern.symbolic().unwrap();
    if !matches!(sym.raw(), SymbolicCholeskyRaw::Supernodal(_)) {
        sym = pattern
            .symbolic_with(SupernodalThreshold::FORCE_SUPERNODAL)
            .unwrap();
    }
    let SymbolicCholeskyRaw::Supernodal(s) = sym.raw() else {
        panic!("a supernodal factor");
    };
    let split = factor::tree_split(s).expect("a balanced split of a sphere's tree");
    let nsn = s.supernode_begin().len();
    let mut col_sn = vec![0usize; n];
    for sn in 0..nsn {
        col_sn[s.supernode_begin()[sn]..s.supernode_end()[sn]].fill(sn);
    }
    let parent = |sn: usize| s.supernode(sn).pattern().first().map(|&r| col_sn[r]);
    let mut owner = vec![usize::MAX; nsn];
    for (h, list) in split.halves.iter().enumerate() {
        assert!(!list.is_empty(), "half {h} is empty");
        assert!(list.windows(2).all(|p| p[0] < p[1]));
        for &sn in list {
            assert_eq!(owner[sn], usize::MAX);
            owner[sn] = h;
        }
    }
    for &sn in &split.top {
        assert_eq!(owner[sn], usize::MAX);
        owner[sn] = 2;
    }
    for sn in 0..nsn {
        assert_ne!(owner[sn], usize::MAX, "supernode {sn} in no part");
        if let Some(p) = parent(sn) {
            assert!(
                owner[p] == 2 || (owner[p] == owner[sn] && owner[sn] < 2),
                "supernode {sn} (part {}) has its parent {p} in part {}",
                owner[sn],
                owner[p]
            );
        }
    }
    let src: Vec<f64> = (0..n * 8)
        .map(|i| ((i * 7919) % 1013) as f64 / 1013.0 - 0.5)
        .collect();
    let diff = |x: &[f64], y: &[f64]| {
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale
    };
    for c in [8usize, 3] {
        let (mut p, mut q) = (vec![0.0; n * c], vec![0.0; n * c]);
        let mut two = factor::ShiftInvert::llt(&sym, &pattern, -0.1, c).unwrap();
        assert!(two.has_split());
        two.apply(&src, &mut p, c);
        let mut one = factor::ShiftInvert::llt(&sym, &pattern, -0.1, c)
            .unwrap()
            .without_split();
        one.apply(&src, &mut q, c);
        let d = diff(&p, &q);
        assert!(
            d <= 1e-12,
            "LLᵀ tree-split solve differs by {d:e} for {c} columns"
        );
        let (mut two, _) = factor::ShiftInvert::ldlt(&sym, &pattern, 30.0, c).unwrap();
        two.apply(&src, &mut p, c);
        let (one, _) = factor::ShiftInvert::ldlt(&sym, &pattern, 30.0, c).unwrap();
        one.without_split().apply(&src, &mut q, c);
        // Indefinite K: rounding differences grow with its condition number.
        let d = diff(&p, &q);
        assert!(
            d <= 1e-9,
            "LDLᵀ tree-split solve differs by {d:e} for {c} columns"
        );
    }
}

#[test]
fn block_solves_split_in_halves_keep_every_bit() {
    // Above PAR_SOLVE_MIN_N a block is solved as two column halves (4 + 4, 6 + 6): each
    // column must come out exactly as when solved alone, for both factor kinds.
    use faer::sparse::linalg::SupernodalThreshold;
    let lap = cotangent_laplacian(&bumpy_sphere(6)).unwrap();
    let n = lap.n();
    assert!(n >= factor::PAR_SOLVE_MIN_N);
    let a = problem::SymCsc::new(&lap);
    let pattern = factor::ShiftedPattern::new(&a, &lap.mass);
    let src: Vec<f64> = (0..n * 12)
        .map(|i| ((i * 7919) % 1013) as f64 / 1013.0 - 0.5)
        .collect();
    for threshold in [
        SupernodalThreshold::FORCE_SIMPLICIAL,
        SupernodalThreshold::FORCE_SUPERNODAL,
    ] {
        let sym = pattern.symbolic_with(threshold).unwrap();
        let (mut ldlt, below) = factor::ShiftInvert::ldlt(&sym, &pattern, 30.0, 12).unwrap();
        assert!(below > 5, "{below} eigenvalues below 30");
        let mut llt = factor::ShiftInvert::llt(&sym, &pattern, -0.1, 12).unwrap();
        for op in [&mut llt, &mut ldlt] {
            for c in [8usize, 12, 3] {
                let mut block = vec![0.0; n * c];
                op.apply(&src[..n * c], &mut block, c);
                for j in 0..c {
                    let mut one = vec![0.0; n];
                    op.apply(&src[j * n..(j + 1) * n], &mut one, 1);
                    assert!(
                        one.iter()
                            .zip(&block[j * n..(j + 1) * n])
                            .all(|(p, q)| p == q),
                        "column {j} of a {c}-column solve differs from its own solve"
                    );
                }
            }
        }
    }
}

#[test]
fn large_mesh_path_recovers_the_sphere_spectrum() {
    // The path above the small-mesh thresholds (faer's choice of factor, halves in
    // parallel): the unit sphere's l(l+1) pattern, residuals and B-orthonormality.
    let lap = cotangent_laplacian(&icosphere(6)).unwrap();
    assert_eq!(lap.n(), 40962);
    let params = EigenParams::new(49);
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    assert_unit_sphere_pattern(&e);
    check_pairs(&lap, &e, params.tol);
    let sliced = slicing::sliced_eigenpairs(&lap, &params, 3).unwrap();
    for (p, q) in e.values.iter().zip(&sliced.values) {
        assert!(rel_close(*p, *q, 1e-9, 1.0), "one shift {p} vs sliced {q}");
    }
}

/// From 16k rows the solver works in a breadth-first order of the graph and maps the
/// vectors back: on a shuffled sphere the pairs are those of the caller's order (residuals
/// and B-orthonormality checked against the shuffled operator) and of the unshuffled one.
#[test]
fn large_problems_solved_in_breadth_first_order_come_back_in_the_callers() {
    let sphere = icosphere(6);
    let n = sphere.vertices.len();
    assert!(n >= eigen::PREORDER_MIN_N);
    // 7919 is prime and does not divide 40,962.
    let shuffled = renumbered(&sphere, 7919, 11);
    let params = EigenParams::new(16);
    let lap = cotangent_laplacian(&shuffled).unwrap();
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    check_pairs(&lap, &e, params.tol);
    // l(l + 1) with multiplicity 2l + 1 for l = 0..=3.
    let want = (0..4usize).flat_map(|l| std::iter::repeat_n((l * (l + 1)) as f64, 2 * l + 1));
    for (j, (v, w)) in e.values.iter().zip(want).enumerate() {
        assert!(
            (v - w).abs() < 0.01 * w.max(1e-6) + 1e-8,
            "λ{j} = {v}, want {w}"
        );
    }
    let base = smallest_eigenpairs(&cotangent_laplacian(&sphere).unwrap(), &params).unwrap();
    for (p, q) in e.values.iter().zip(&base.values) {
        assert!(rel_close(*p, *q, 1e-9, 1.0), "shuffled {p} vs given {q}");
    }
}

#[test]
fn memory_check_refuses_or_falls_back_to_one_shift() {
    let (n, entries, k) = (1_000_000usize, 80_000_000usize, 100usize);
    let one = eigen::memory_estimate(n, entries, k, 1);
    let three = eigen::memory_estimate(n, entries, k, 3);
    // The one-shift bound: factor, two solve workspaces, locked and active columns within
    // 1.5k from 16k rows (the Ritz vectors are written over them), result; no more than
    // the same with the 1.3k active basis beside all k locked columns.
    assert!(one >= 8 * (entries + n * 150 + n * k) as u64, "{one}");
    assert!(one < 8 * (entries + n * (k + 130) + n * k) as u64, "{one}");
    // Below RITZ_IN_PLACE_MIN_N rows all kept Ritz vectors have a buffer of their own.
    let small = lanczos::RITZ_IN_PLACE_MIN_N - 1;
    let below = eigen::memory_estimate(small, 80 * small, k, 1);
    assert!(below >= 8 * (80 * small + small * (k + 2 * 250) + small * k) as u64);
    assert!(three > one, "slices hold several factors: {three} vs {one}");
    assert!(eigen::memory_estimate(2 * n, entries, k, 1) > one);
    assert_eq!(eigen::fit_memory(n, entries, k, 3, None), Ok(3));
    assert_eq!(eigen::fit_memory(n, entries, k, 3, Some(three)), Ok(3));
    assert_eq!(eigen::fit_memory(n, entries, k, 3, Some(three - 1)), Ok(1));
    assert_eq!(eigen::fit_memory(n, entries, k, 1, Some(one)), Ok(1));
    let err = eigen::fit_memory(n, entries, k, 3, Some(one - 1)).unwrap_err();
    assert!(matches!(
        err,
        SpectralError::OutOfMemory {
            n: 1_000_000,
            k: 100,
            ..
        }
    ));
    let line = err.to_string();
    assert!(!line.contains('\n') && line.contains("MiB"), "{line}");
}

#[test]
fn large_meshes_are_never_sliced_automatically() {
    let n = eigen::AUTO_SLICES_MAX_N;
    assert_eq!(eigen::auto_slices(n, 10 * n, 100), eigen::AUTO_SLICES);
    assert_eq!(eigen::auto_slices(n + 1, 10 * (n + 1), 100), 1);
    assert_eq!(eigen::auto_slices(n, 30 * n, 100), 1);
}

// ------------------------------------------------- early end of a restart cycle ------

/// A Lanczos run with the early test forced on: at least one cycle ended early, the dense
/// path's eigenvalues to 1e-10, every pair verified.
fn early_run_matches_dense(lap: &Laplacian, k: usize, block: usize) -> Eigenpairs {
    let params = EigenParams::new(k);
    let early = lanczos::with_early_exit(true, || lanczos_eigenpairs(lap, &params, block)).unwrap();
    assert!(
        early.stats.phases.early_exits >= 1,
        "{:?}",
        early.stats.phases
    );
    assert_matches_dense(&early, &dense_eigenpairs(lap, k).unwrap(), k, "early");
    check_pairs(lap, &early, params.tol);
    early
}

#[test]
fn early_cycle_end_matches_dense_path_with_fewer_steps() {
    // The early test is forced on below its size threshold, and takes fewer block steps
    // than full cycles.
    let lap = cotangent_laplacian(&bumpy_sphere(3)).unwrap();
    let early = early_run_matches_dense(&lap, 40, 8);
    let full =
        lanczos::with_early_exit(false, || lanczos_eigenpairs(&lap, &EigenParams::new(40), 8))
            .unwrap();
    assert_eq!(full.stats.phases.early_exits, 0);
    assert!(
        early.stats.iterations < full.stats.iterations,
        "early {} full {}",
        early.stats.iterations,
        full.stats.iterations
    );
}

#[test]
fn early_cycle_end_keeps_every_multiplicity() {
    // The unit sphere's l(l+1) groups are wider than a block of 4: copies the first
    // Krylov space cannot hold come from the deflated rounds, which an early end of the
    // first round's cycles must not cut short.
    early_run_matches_dense(&cotangent_laplacian(&icosphere(3)).unwrap(), 36, 4);
}

#[test]
fn small_meshes_keep_full_cycles_bit_for_bit() {
    // Below EARLY_EXIT_MIN_N (the 5k–7k meshes of a build) the default path is the one
    // with full cycles, to the last bit.
    let lap = cotangent_laplacian(&bumpy_sphere(4)).unwrap();
    assert!(lap.n() < lanczos::EARLY_EXIT_MIN_N);
    let params = EigenParams {
        slices: 1,
        ..EigenParams::new(30)
    };
    let auto = smallest_eigenpairs(&lap, &params).unwrap();
    let full = lanczos::with_early_exit(false, || smallest_eigenpairs(&lap, &params)).unwrap();
    assert_eq!(auto.stats.phases.early_exits, 0);
    assert_eq!(auto.values, full.values);
    assert_eq!(auto.vectors, full.vectors);
}

// ------------------------------------------------- large-mesh path: Ritz, proof ------

#[test]
fn ritz_vectors_in_place_match_the_buffered_product() {
    // X = V·Y written over the basis (destination below, on and above V's own columns)
    // equals the product into a separate buffer, to rounding, and the columns outside the
    // destination are left as they were.
    let (n, ma, c) = (1000usize, 37usize, 23usize);
    let fill = |i: usize| ((i * 7919 + 13) % 1009) as f64 / 1009.0 - 0.5;
    let y: Vec<f64> = (0..ma * c).map(|i| fill(3 * i + 1)).collect();
    for (src, dst) in [(10usize, 4usize), (10, 10), (10, 30), (5, 0)] {
        let cols = src.max(dst) + ma.max(c) + 2;
        let mut v: Vec<f64> = (0..n * cols).map(fill).collect();
        let before = v.clone();
        let mut want = vec![0.0; n * c];
        faer::linalg::matmul::matmul(
            faer::MatMut::from_column_major_slice_mut(&mut want, n, c),
            faer::Accum::Replace,
            faer::MatRef::from_column_major_slice(&before[src * n..(src + ma) * n], n, ma),
            faer::MatRef::from_column_major_slice(&y, ma, c),
            1.0,
            faer::Par::Seq,
        );
        lanczos::ritz_in_place_for_tests(&mut v, n, src, ma, &y, c, dst);
        for j in 0..cols {
            let got = &v[j * n..(j + 1) * n];
            if (dst..dst + c).contains(&j) {
                let w = &want[(j - dst) * n..(j - dst + 1) * n];
                assert!(
                    got.iter().zip(w).all(|(p, q)| (p - q).abs() <= 1e-13),
                    "column {j} (src {src}, dst {dst})"
                );
            } else if !(src..src + ma).contains(&j) {
                assert_eq!(got, &before[j * n..(j + 1) * n], "column {j} untouched");
            }
        }
    }
}

#[test]
fn column_moves_match_reading_every_source_first() {
    // Chains, cycles, moves up and down and fixed points, as the restart's in-place Ritz
    // vectors need: every destination gets its source's old values, other columns stay.
    use rand::{Rng, SeedableRng};
    let n = 5usize;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut below = |m: usize| (rng.next_u64() % m as u64) as usize;
    for trial in 0..300 {
        let cols = 2 + trial % 40;
        let count = below(cols + 1);
        let mut srcs: Vec<usize> = (0..cols).collect();
        let mut dsts: Vec<usize> = (0..cols).collect();
        for i in (1..cols).rev() {
            srcs.swap(i, below(i + 1));
            dsts.swap(i, below(i + 1));
        }
        let moves: Vec<(usize, usize)> = srcs[..count]
            .iter()
            .copied()
            .zip(dsts[..count].iter().copied())
            .collect();
        let before: Vec<f64> = (0..n * cols).map(|i| i as f64).collect();
        let mut v = before.clone();
        let mut spare = vec![0.0; n];
        lanczos::move_columns_for_tests(&mut v, n, &moves, &mut spare);
        for c in 0..cols {
            let got = &v[c * n..(c + 1) * n];
            if let Some(&(s, _)) = moves.iter().find(|m| m.1 == c) {
                assert_eq!(got, &before[s * n..(s + 1) * n], "trial {trial}: {moves:?}");
            } else if !moves.iter().any(|m| m.0 == c) {
                assert_eq!(
                    got,
                    &before[c * n..(c + 1) * n],
                    "trial {trial}: column {c}"
                );
            }
        }
    }
}

/// The eigenvalues of `lap` by the dense path and a shared analysis for counts.
fn proof_fixture(mesh: &Mesh, k: usize) -> (Laplacian, Vec<f64>) {
    let lap = cotangent_laplacian(mesh).unwrap();
    let values = dense_eigenpairs(&lap, k).unwrap().values;
    (lap, values)
}

#[test]
fn one_shift_proof_accepts_complete_results_and_catches_a_missed_eigenvalue() {
    // No ties: the k smallest pass with or without an estimate of the next eigenvalue;
    // dropping any one of them (the next one takes its place) fails.
    let (lap, values) = proof_fixture(&bumpy_sphere(3), 31);
    let an = lanczos::Analysis::new(&lap).unwrap();
    let k = 30;
    eigen::prove_one_shift(&an, &values[..k], Some(values[k])).unwrap();
    eigen::prove_one_shift(&an, &values[..k], None).unwrap();
    for missing in [0usize, 1, 17, k - 1] {
        let mut v: Vec<f64> = values[..=k].to_vec();
        v.remove(missing);
        let err = eigen::prove_one_shift(&an, &v, None).unwrap_err();
        assert!(
            matches!(err, SpectralError::InertiaMismatch { .. }),
            "missing λ{missing}: {err:?}"
        );
    }
}

#[test]
fn one_shift_proof_accepts_a_multiplicity_cut_by_k() {
    // The unit sphere's l = 7 group holds λ49..λ63 (split by the icosahedral symmetry into
    // exactly repeated sub-groups): k = 50 takes one copy of λ49's, which is a complete
    // result (the count above λ_k is more than 50, the count below its group 49);
    // without a copy of the l = 6 group it is not.
    let (lap, values) = proof_fixture(&icosphere(3), 64);
    let an = lanczos::Analysis::new(&lap).unwrap();
    assert!(values[50] - values[49] < 1e-9 * values[49], "{values:?}");
    assert!(values[48] < 0.9 * values[49]);
    eigen::prove_one_shift(&an, &values[..50], Some(values[50])).unwrap();
    eigen::prove_one_shift(&an, &values[..50], None).unwrap();
    let mut v: Vec<f64> = values[..51].to_vec();
    v.remove(40);
    assert!(matches!(
        eigen::prove_one_shift(&an, &v, None),
        Err(SpectralError::InertiaMismatch { .. })
    ));
}

/// k = 100 on the 40,962-vertex icosphere through the large one-shift path (early exit,
/// in-place Ritz vectors, the 1.3k active basis, the inertia proof): 0 and l(l + 1) with
/// multiplicity 2l + 1 for l = 1..9 within 1% (the discretisation), every pair verified.
#[test]
fn large_one_shift_run_finds_the_sphere_spectrum() {
    let lap = cotangent_laplacian(&icosphere(6)).unwrap();
    assert!(lap.n() >= lanczos::LARGE_BASIS_MIN_N);
    let params = EigenParams {
        slices: 1,
        ..EigenParams::new(100)
    };
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    assert_sphere_pattern_to(&e, 9);
    check_pairs(&lap, &e, params.tol);
    assert!(
        e.stats.iterations < 100,
        "{} block steps",
        e.stats.iterations
    );
}

/// From 2¹⁸ rows a one-shift run keeps its locked and active columns within 1.5k, so
/// late in the run, with most pairs locked, the active part is small: the 263,169-vertex
/// unit square still gives the Neumann spectrum π²(i² + j²) for its 20 smallest pairs,
/// every pair verified.
#[test]
fn capped_basis_run_finds_the_square_spectrum() {
    let lap = cotangent_laplacian(&grid_square(512, 512)).unwrap();
    assert!(lap.n() >= lanczos::LARGE_TOTAL_MIN_N);
    let params = EigenParams {
        slices: 1,
        ..EigenParams::new(20)
    };
    let e = smallest_eigenpairs(&lap, &params).unwrap();
    let exact = unit_square_neumann_eigenvalues();
    assert!(e.values[0].abs() < 1e-8);
    for j in 1..20 {
        assert!(
            rel_close(e.values[j], exact[j], 1e-3, 0.0),
            "λ{j} = {} vs {}",
            e.values[j],
            exact[j]
        );
    }
    check_pairs(&lap, &e, params.tol);
}

/// Giving the Laplacian up (it is freed once its breadth-first copy exists) changes no
/// bit of the result.
#[test]
fn an_owned_laplacian_gives_the_borrowed_result() {
    let lap = cotangent_laplacian(&icosphere(6)).unwrap();
    assert!(lap.n() >= eigen::PREORDER_MIN_N);
    let params = EigenParams::new(12);
    let borrowed = smallest_eigenpairs(&lap, &params).unwrap();
    let owned = smallest_eigenpairs_owned(lap, &params).unwrap();
    assert_eq!(borrowed.values, owned.values);
    assert_eq!(borrowed.vectors, owned.vectors);
}

#[test]
fn large_mesh_result_does_not_depend_on_the_thread_count() {
    // Above 16,384 rows (early exit, in-place Ritz vectors, the factor's tree split): the
    // solves and basis products run as fixed halves that rayon may put on two threads.
    let lap = cotangent_laplacian(&icosphere(6)).unwrap();
    assert!(lap.n() >= lanczos::EARLY_EXIT_MIN_N);
    assert_one_shift_same_on_one_and_two_threads(&lap, &EigenParams::new(30));
}

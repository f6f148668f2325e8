use super::report::plural;
use super::*;
use crate::mesh::repair::surface_area;
use crate::procedural::primitives::{grid_square, icosphere};

/// Every undirected edge has exactly two faces, used once in each direction.
fn closed_and_oriented(m: &Mesh) -> bool {
    let mut d: Vec<(u32, u32)> = m
        .faces
        .iter()
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
        .collect();
    d.sort_unstable();
    let unique = d.windows(2).all(|w| w[0] != w[1]);
    unique && d.iter().all(|&(a, b)| d.binary_search(&(b, a)).is_ok())
}

/// Every face's edges, undirected (low, high) and sorted, an edge once per face.
fn sorted_edges(m: &Mesh) -> Vec<(u32, u32)> {
    let mut e: Vec<(u32, u32)> = m
        .faces
        .iter()
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    e.sort_unstable();
    e
}

/// V − E + F over the vertices faces use.
fn euler(m: &Mesh) -> i64 {
    let mut used: Vec<u32> = m.faces.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let mut e = sorted_edges(m);
    e.dedup();
    used.len() as i64 - e.len() as i64 + m.faces.len() as i64
}

fn without_faces(m: &Mesh, drop: impl Fn(&[u32; 3]) -> bool) -> Mesh {
    Mesh {
        vertices: m.vertices.clone(),
        faces: m.faces.iter().copied().filter(|f| !drop(f)).collect(),
    }
}

fn centroid(m: &Mesh, f: &[u32; 3]) -> V3 {
    let [a, b, c] = f.map(|k| m.vertices[k as usize]);
    scale(add(add(a, b), c), 1.0 / 3.0)
}

/// The icosphere with the faces whose centroid has z > h removed (a cap).
fn sphere_with_cap(s: u32, h: f64) -> Mesh {
    let m = icosphere(s);
    without_faces(&m, |f| centroid(&m, f)[2] > h)
}

fn assert_prefix(input: &Mesh, output: &Mesh) {
    assert_eq!(output.vertices[..input.vertices.len()], input.vertices[..]);
    assert_eq!(output.faces[..input.faces.len()], input.faces[..]);
}

#[test]
fn closed_mesh_is_unchanged() {
    let m = icosphere(2);
    let (out, report) = fill_holes(&m, DEFAULT_MAX_EDGES);
    assert_eq!(out, m);
    assert!(report.is_closed());
    assert_eq!(report, HoleReport::default());
    assert_eq!(report.to_string(), "no holes");
}

#[test]
fn vertex_star_is_filled_closed_and_oriented() {
    let sphere = icosphere(3);
    let holed = without_faces(&sphere, |f| f.contains(&0));
    assert!(!closed_and_oriented(&holed));
    let (out, report) = fill_holes(&holed, DEFAULT_MAX_EDGES);
    assert_eq!(report.loops, 1);
    assert_eq!(report.filled, vec![5]);
    assert!(report.open.is_empty() && report.skipped.is_empty());
    assert_eq!(report.untraced_edges, 0);
    assert_eq!(report.new_faces, out.faces.len() - holed.faces.len());
    assert_eq!(
        report.new_vertices,
        out.vertices.len() - holed.vertices.len()
    );
    assert_prefix(&holed, &out);
    assert!(closed_and_oriented(&out));
    assert_eq!(euler(&holed), 1);
    assert_eq!(euler(&out), 2);
    let (a0, a1) = (surface_area(&sphere), surface_area(&out));
    assert!((a1 - a0).abs() / a0 < 0.01, "area {a1} vs {a0}");
    // Outwards like the sphere.
    for f in &out.faces[holed.faces.len()..] {
        let [a, b, c] = f.map(|k| out.vertices[k as usize]);
        assert!(dot(normal(a, b, c), centroid(&out, f)) > 0.0);
    }
    assert_eq!(
        report.to_string(),
        format!(
            "filled 1 hole (5 boundary edges; {}, {}; 1 on a fitted surface)",
            plural(report.new_faces, "new face", "new faces"),
            plural(report.new_vertices, "new vertex", "new vertices")
        )
    );
}

/// A closed tube of radius r = 0.3 (40 × 120 quads split in two, capped by fans) with
/// the faces whose centroid lies within `reach` of (r, 0, 0), measured along the
/// surface (arc length around, height along), cut out.
fn tube_with_disc_cut(reach: f64) -> Mesh {
    let (nt, nz, r) = (40usize, 120usize, 0.3);
    let mut vertices = Vec::new();
    for j in 0..nz {
        let z = -1.5 + 3.0 * j as f64 / (nz - 1) as f64;
        for i in 0..nt {
            let t = std::f64::consts::TAU * i as f64 / nt as f64;
            vertices.push([r * t.cos(), r * t.sin(), z]);
        }
    }
    let mut faces = Vec::new();
    let id = |i: usize, j: usize| (j * nt + i % nt) as u32;
    for j in 0..nz - 1 {
        for i in 0..nt {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let (bottom, top) = (vertices.len() as u32, vertices.len() as u32 + 1);
    vertices.push([0.0, 0.0, -1.5]);
    vertices.push([0.0, 0.0, 1.5]);
    for i in 0..nt {
        faces.push([bottom, id(i + 1, 0), id(i, 0)]);
        faces.push([top, id(i, nz - 1), id(i + 1, nz - 1)]);
    }
    let m = Mesh { vertices, faces };
    assert!(closed_and_oriented(&m));
    without_faces(&m, |f| {
        let c = centroid(&m, f);
        let arc = r * c[1].atan2(c[0]).abs();
        c[0].hypot(c[1]) > 0.5 * r && arc.hypot(c[2]) < reach
    })
}

/// The closed tube of [`tube_with_disc_cut`] with a geodesic disc of `share` of its area
/// cut out: faces in order of Dijkstra distance over face centroids from the face
/// nearest (r, 0, 0), as the messy generator cuts holes.
fn tube_with_area_cut(share: f64) -> Mesh {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let m = tube_with_disc_cut(0.0);
    let cen: Vec<V3> = m.faces.iter().map(|f| centroid(&m, f)).collect();
    let area: Vec<f64> = m
        .faces
        .iter()
        .map(|f| {
            triangle_area(
                m.vertices[f[0] as usize],
                m.vertices[f[1] as usize],
                m.vertices[f[2] as usize],
            )
        })
        .collect();
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (i, f) in m.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    let seed = (0..cen.len())
        .min_by(|&i, &j| {
            let d = |k: usize| norm(sub(cen[k], [0.3, 0.0, 0.0]));
            d(i).total_cmp(&d(j))
        })
        .unwrap();
    let key = |d: f64| Reverse(d.to_bits()); // non-negative floats order as their bits
    let mut heap = BinaryHeap::from([(key(0.0), seed)]);
    let mut done = vec![false; cen.len()];
    let (mut got, total) = (0.0, area.iter().sum::<f64>());
    while let Some((Reverse(bits), f)) = heap.pop() {
        if got >= share * total {
            break;
        }
        if std::mem::replace(&mut done[f], true) {
            continue;
        }
        got += area[f];
        let fv = m.faces[f];
        for k in 0..3 {
            let (a, b) = (fv[k], fv[(k + 1) % 3]);
            for &g in &by_edge[&(a.min(b), a.max(b))] {
                if !done[g] {
                    let d = f64::from_bits(bits) + norm(sub(cen[g], cen[f]));
                    heap.push((key(d), g));
                }
            }
        }
    }
    let cut: std::collections::HashSet<[u32; 3]> = (0..cen.len())
        .filter(|&i| done[i])
        .map(|i| m.faces[i])
        .collect();
    without_faces(&m, |f| cut.contains(f))
}

#[test]
fn hole_wrapping_a_tube_is_refilled_round() {
    // Discs reaching 36°, 72° and 108° around each way (the last cut wraps 216° of
    // the tube), and geodesic discs of 10% and 20% of the area (the generator's kind
    // of hole). The bi-Laplacian fairing alone flattens the 20% one towards the axis
    // (a vertex at 0.07 r; bench/README.md); on the fitted surface every new vertex
    // stays within a few % of r.
    let cuts = [0.2, 0.4, 0.6].map(|f| (f, tube_with_disc_cut(f * std::f64::consts::PI * 0.3)));
    let shares = [0.1, 0.2].map(|a| (a, tube_with_area_cut(a)));
    for (frac, holed) in cuts.into_iter().chain(shares) {
        // The tube alone is a limb without its body: the widest cut's least cap is above
        // MAX_CAP_SHARE of it (an opening by the second rule), lifted here.
        let (out, report) = fill_holes_with(&holed, DEFAULT_MAX_EDGES, f64::INFINITY, true);
        assert_eq!(report.filled.len(), 1, "{frac}: {report}");
        assert_eq!(report.on_surface, 1, "{frac}: {report}");
        assert!(closed_and_oriented(&out), "{frac}");
        assert!(report.new_vertices > 10, "{frac}: {report}");
        let dev: Vec<f64> = out.vertices[holed.vertices.len()..]
            .iter()
            .map(|v| (v[0].hypot(v[1]) / 0.3 - 1.0).abs())
            .collect();
        let worst = dev.iter().copied().fold(0.0, f64::max);
        let mean = dev.iter().sum::<f64>() / dev.len() as f64;
        let (faired, _) = fill_holes_with(&holed, DEFAULT_MAX_EDGES, f64::INFINITY, false);
        let faired_worst = faired.vertices[holed.vertices.len()..]
            .iter()
            .map(|v| (v[0].hypot(v[1]) / 0.3 - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "tube {frac}: off by {mean:.4} r mean, {worst:.4} r worst; \
             faired {faired_worst:.4} r worst"
        );
        assert!(
            worst < faired_worst,
            "{frac}: {worst} r fitted, {faired_worst} r faired"
        );
        assert!(
            worst < 0.1 && mean < 0.03,
            "{frac}: new vertices off the tube by {mean} r on average, {worst} r at worst"
        );
        for f in &out.faces[holed.faces.len()..] {
            let [a, b, c] = f.map(|k| out.vertices[k as usize]);
            let mut out_dir = centroid(&out, f);
            out_dir[2] = 0.0;
            let cos = dot(unit_or_zero(normal(a, b, c)), unit_or_zero(out_dir));
            assert!(cos > 0.8, "{frac}: face normal · radial = {cos}");
        }
        let (a0, a1) = (surface_area(&tube_with_disc_cut(0.0)), surface_area(&out));
        assert!((a1 - a0).abs() / a0 < 0.01, "{frac}: area {a1} vs {a0}");
    }
}

#[test]
fn large_cap_is_left_open() {
    let holed = sphere_with_cap(3, 0.5);
    let (out, report) = fill_holes(&holed, 20);
    assert_eq!(out, holed);
    assert_eq!(report.loops, 1);
    assert_eq!(report.open.len(), 1);
    let m = report.open[0];
    assert!(m > 20, "{m}");
    assert!(report.filled.is_empty());
    assert_eq!(
        report.to_string(),
        format!("left 1 boundary of {m} edges open")
    );
    // The same loop under a larger limit is filled (its cap is a third of the surface:
    // an opening by the second rule, lifted here).
    let (out, report) = fill_holes_with(&holed, m, f64::INFINITY, true);
    assert_eq!(report.filled, vec![m]);
    assert!(closed_and_oriented(&out));
}

#[test]
fn open_grid_is_unchanged() {
    let g = grid_square(10, 10);
    let (out, report) = fill_holes(&g, 30);
    assert_eq!(out, g);
    assert_eq!(report.open, vec![40]);
    assert_eq!(report.loops, 1);
}

#[test]
fn two_holes() {
    let sphere = icosphere(3);
    // Vertex 0 and the vertex farthest from it.
    let far = (0..sphere.vertices.len())
        .max_by(|&i, &j| {
            let d = |k: usize| norm(sub(sphere.vertices[k], sphere.vertices[0]));
            d(i).total_cmp(&d(j))
        })
        .unwrap() as u32;
    let holed = without_faces(&sphere, |f| f.contains(&0) || f.contains(&far));
    let (out, report) = fill_holes(&holed, DEFAULT_MAX_EDGES);
    assert_eq!(report.filled, vec![5, 5]);
    assert!(closed_and_oriented(&out));
    assert_eq!(euler(&out), 2);
    assert!(report
        .to_string()
        .starts_with("filled 2 holes (5, 5 boundary edges;"));
}

#[test]
fn faired_patch_follows_the_sphere() {
    // A cap of about 16% of the sphere's height: the loop is a circle at z ≈ 0.8.
    let holed = sphere_with_cap(4, 0.8);
    let (out, report) = fill_holes_with(&holed, 200, f64::INFINITY, false);
    assert_eq!(report.filled.len(), 1, "{report}");
    assert_eq!(report.on_surface, 0, "{report}");
    assert!(closed_and_oriented(&out));
    let new = &out.vertices[holed.vertices.len()..];
    assert!(new.len() > 20, "{} new vertices", new.len());
    let dev: Vec<f64> = new.iter().map(|p| (norm(*p) - 1.0).abs()).collect();
    let max = dev.iter().copied().fold(0.0, f64::max);
    let mean = dev.iter().sum::<f64>() / dev.len() as f64;
    eprintln!(
        "cap fill: {} new vertices, radius deviation max {max:.4}, mean {mean:.4}",
        new.len()
    );
    // A flat (membrane) patch would lie 0.2 below the sphere at its centre.
    assert!(
        max < 0.02 && mean < 0.01,
        "radius deviation max {max}, mean {mean}"
    );
    let a0 = surface_area(&icosphere(4));
    let a1 = surface_area(&out);
    assert!((a1 - a0).abs() / a0 < 0.01, "area {a1} vs {a0}");
    // Edge lengths of the patch are close to the surrounding ones.
    let len = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|k| out.vertices[k as usize]);
        (norm(sub(a, b)) + norm(sub(b, c)) + norm(sub(c, a))) / 3.0
    };
    let mean_old = holed.faces.iter().map(len).sum::<f64>() / holed.faces.len() as f64;
    let patch = &out.faces[holed.faces.len()..];
    let mean_new = patch.iter().map(len).sum::<f64>() / patch.len() as f64;
    assert!(
        (mean_new / mean_old - 1.0).abs() < 0.3,
        "{mean_new} vs {mean_old}"
    );
}

#[test]
fn fitted_patch_follows_the_sphere() {
    // Caps cut at z = 0.8 and z = 0.3 (a third of the sphere's area). The bi-Laplacian
    // fill of the larger one comes down to 0.80 of the radius at its centre.
    let worst = |out: &Mesh, n0: usize| {
        out.vertices[n0..]
            .iter()
            .map(|p| (norm(*p) - 1.0).abs())
            .fold(0.0, f64::max)
    };
    for (h, tol) in [(0.8, 0.002), (0.3, 0.04)] {
        let holed = sphere_with_cap(4, h);
        // The larger cap is more than MAX_CAP_SHARE of the surface: lifted here.
        let (out, report) = fill_holes_with(&holed, 300, f64::INFINITY, true);
        assert_eq!((report.filled.len(), report.on_surface), (1, 1), "{report}");
        assert!(closed_and_oriented(&out));
        let max = worst(&out, holed.vertices.len());
        let (a0, a1) = (surface_area(&icosphere(4)), surface_area(&out));
        assert!(max < tol, "cap at {h}: radius deviation {max}");
        assert!((a1 - a0).abs() / a0 < tol, "cap at {h}: area {a1} vs {a0}");
        let (faired, report) = fill_holes_with(&holed, 300, f64::INFINITY, false);
        assert_eq!(report.on_surface, 0);
        let before = worst(&faired, holed.vertices.len());
        eprintln!("cap at {h}: radius deviation {max:.4} fitted, {before:.4} faired");
        assert!(
            before > 4.0 * max || before < 0.01,
            "cap at {h}: {before} faired"
        );
    }
}

#[test]
fn deterministic() {
    let holed = sphere_with_cap(3, 0.75);
    let (a, ra) = fill_holes(&holed, 200);
    let (b, rb) = fill_holes(&holed, 200);
    assert_eq!(ra, rb);
    assert_eq!(a.faces, b.faces);
    let bits =
        |m: &Mesh| -> Vec<u64> { m.vertices.iter().flatten().map(|x| x.to_bits()).collect() };
    assert_eq!(bits(&a), bits(&b));
    assert!(!ra.filled.is_empty());
}

#[test]
fn rigid_motion_invariance() {
    // An irregular input: an ellipsoid with an off-centre hole.
    let mut m = icosphere(3);
    for v in &mut m.vertices {
        *v = [v[0] * 1.3, v[1], v[2] * 0.7];
    }
    let c = unit_or_zero([0.3, 0.5, 0.8]);
    let holed = without_faces(&m, |f| dot(unit_or_zero(centroid(&m, f)), c) > 0.93);
    let (a, ra) = fill_holes(&holed, 200);
    assert_eq!(ra.filled.len(), 1);
    let (s, co) = (0.7f64.sin(), 0.7f64.cos());
    let motion = |p: V3| {
        [
            co * p[0] - s * p[1] + 3.0,
            s * p[0] + co * p[1] - 1.0,
            p[2] + 0.5,
        ]
    };
    let moved = Mesh {
        vertices: holed.vertices.iter().map(|&p| motion(p)).collect(),
        faces: holed.faces.clone(),
    };
    let (b, rb) = fill_holes(&moved, 200);
    assert_eq!(ra, rb);
    assert_eq!(a.faces, b.faces);
    for (p, q) in a.vertices.iter().zip(&b.vertices) {
        assert!(norm(sub(motion(*p), *q)) < 1e-9);
    }
}

#[test]
fn holes_touching_at_a_vertex() {
    // Remove two faces of vertex 0 that share only that vertex: two triangular holes
    // meet at vertex 0 (two incoming and two outgoing boundary edges there).
    let sphere = icosphere(2);
    let star: Vec<usize> = (0..sphere.faces.len())
        .filter(|&i| sphere.faces[i].contains(&0))
        .collect();
    let shares_edge = |i: usize, j: usize| {
        let common = sphere.faces[i]
            .iter()
            .filter(|v| sphere.faces[j].contains(v))
            .count();
        common >= 2
    };
    let (i, j) = star
        .iter()
        .flat_map(|&i| star.iter().map(move |&j| (i, j)))
        .find(|&(i, j)| i < j && !shares_edge(i, j))
        .unwrap();
    let mut holed = sphere.clone();
    holed.faces = (0..sphere.faces.len())
        .filter(|&k| k != i && k != j)
        .map(|k| sphere.faces[k])
        .collect();
    let (out, report) = fill_holes(&holed, DEFAULT_MAX_EDGES);
    assert_eq!(report.filled, vec![3, 3], "{report}");
    assert_eq!(report.untraced_edges, 0);
    assert!(closed_and_oriented(&out));
    let norm_face = |f: [u32; 3]| {
        let r = (0..3).min_by_key(|&k| f[k]).unwrap();
        [f[r], f[(r + 1) % 3], f[(r + 2) % 3]]
    };
    let mut got: Vec<[u32; 3]> = out.faces[holed.faces.len()..]
        .iter()
        .map(|&f| norm_face(f))
        .collect();
    let mut want = vec![norm_face(sphere.faces[i]), norm_face(sphere.faces[j])];
    got.sort_unstable();
    want.sort_unstable();
    assert_eq!(got, want);
}

/// Undirected edges with exactly one face.
fn boundary_edges(m: &Mesh) -> usize {
    sorted_edges(m)
        .chunk_by(|a, b| a == b)
        .filter(|r| r.len() == 1)
        .count()
}

#[test]
fn pinched_hole_is_filled_as_one() {
    // A ring of grid cells around cell (4, 3) whose ends, cells (3, 3) and (4, 4),
    // touch at vertex v = (4, 4) only: one hole whose loop passes v twice, with the
    // island cell (4, 3) hanging at v.
    let g = grid_square(8, 8);
    let cut = [(3, 3), (3, 2), (4, 2), (5, 2), (5, 3), (5, 4), (4, 4)];
    let cell = |f: &[u32; 3]| {
        let x = f.iter().map(|&k| k % 9).min().unwrap();
        let y = f.iter().map(|&k| k / 9).min().unwrap();
        (x, y)
    };
    let holed = without_faces(&g, |f| cut.contains(&cell(f)));
    assert_eq!(holed.faces.len(), g.faces.len() - 14);
    let (out, report) = fill_holes(&holed, 30);
    assert_eq!(report.open, vec![32], "{report}");
    assert_eq!(report.filled.len(), 1, "{report}");
    assert_eq!(report.untraced_edges, 0);
    // 4 edges around the island and 12 around the 3 × 3 block less its notch (3, 4).
    assert_eq!(report.filled[0], 16);
    assert_eq!(boundary_edges(&out), 32);
    assert_eq!(euler(&out), 1);
    assert!(
        (surface_area(&out) - 1.0).abs() < 1e-9,
        "{}",
        surface_area(&out)
    );
    assert!(out.vertices.iter().all(|p| p[2].abs() < 1e-12));
}

#[test]
fn flipped_face_beside_a_hole_uses_the_majority() {
    let sphere = icosphere(3);
    let mut holed = without_faces(&sphere, |f| f.contains(&0));
    // Turn over one face on the rim of the hole.
    let ring: Vec<u32> = sphere
        .faces
        .iter()
        .filter(|f| f.contains(&0))
        .flat_map(|f| f.iter().copied().filter(|&v| v != 0))
        .collect();
    let k = holed
        .faces
        .iter()
        .position(|f| f.iter().filter(|v| ring.contains(v)).count() == 2)
        .unwrap();
    holed.faces[k].swap(0, 1);
    let (out, report) = fill_holes(&holed, DEFAULT_MAX_EDGES);
    assert_eq!(report.filled, vec![5], "{report}");
    assert_eq!(report.reoriented, 1);
    assert!(report
        .to_string()
        .contains("1 filled hole had inconsistently oriented faces"));
    // Orientation of the patch follows the majority: outwards.
    for f in &out.faces[holed.faces.len()..] {
        let [a, b, c] = f.map(|i| out.vertices[i as usize]);
        assert!(dot(normal(a, b, c), centroid(&out, f)) > 0.0);
    }
    // Closed, and oriented once the flipped face is turned back.
    assert!(!closed_and_oriented(&out));
    let mut fixed = out.clone();
    fixed.faces[k].swap(0, 1);
    assert!(closed_and_oriented(&fixed));
}

#[test]
fn collinear_loop_is_skipped() {
    // Three faces around the degenerate triangle A, B, C (collinear): its loop has no
    // proper triangulation. The outer hexagon is over the limit.
    let m = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],  // A
            [1.0, 0.0, 0.0],  // B
            [2.0, 0.0, 0.0],  // C
            [0.5, 1.0, 0.0],  // P
            [1.5, 1.0, 0.0],  // Q
            [1.0, -1.0, 0.0], // R
        ],
        faces: vec![[1, 0, 3], [2, 1, 4], [0, 2, 5]],
    };
    let (out, report) = fill_holes(&m, 5);
    assert_eq!(out, m);
    assert_eq!(report.loops, 2);
    assert_eq!(report.skipped, vec![3]);
    assert_eq!(report.open, vec![6]);
    assert_eq!(
        report.to_string(),
        "left 1 boundary of 6 edges open, skipped 1 loop of 3 edges (ambiguous or degenerate)"
    );
}

#[test]
fn lone_triangle_is_not_doubled() {
    let m = Mesh {
        vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    let (out, report) = fill_holes(&m, 10);
    assert_eq!(out, m);
    assert_eq!(report.skipped, vec![3]);
}

#[test]
fn messy_inputs_do_not_panic() {
    // Random faces on few vertices (non-manifold edges, flips, repeated and
    // out-of-range indices): no panic, the input is a prefix, new faces are proper.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = |k: u64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) % k
    };
    for case in 0..300 {
        let nv = 4 + rnd(12) as usize;
        let vertices: Vec<V3> = (0..nv)
            .map(|_| [rnd(7) as f64, rnd(7) as f64, rnd(3) as f64])
            .collect();
        let nf = 1 + rnd(20) as usize;
        let faces: Vec<[u32; 3]> = (0..nf)
            .map(|_| {
                let r = |x: u64| x as u32;
                [r(rnd(nv as u64 + 1)), r(rnd(nv as u64)), r(rnd(nv as u64))]
            })
            .collect();
        let m = Mesh { vertices, faces };
        let (out, report) = fill_holes(&m, 20);
        assert_prefix(&m, &out);
        assert_eq!(
            out.faces.len() - m.faces.len(),
            report.new_faces,
            "case {case}"
        );
        for f in &out.faces[m.faces.len()..] {
            let [a, b, c] = f.map(|k| out.vertices[k as usize]);
            assert!(triangle_area(a, b, c) > 0.0, "case {case}");
        }
    }
    // A sphere with random faces removed, turned over or repeated: every new face is
    // proper and every edge of a new face has exactly two faces.
    let sphere = icosphere(2);
    let mut filled_any = 0;
    for case in 0..200 {
        let mut m = sphere.clone();
        let drop = 1 + rnd(40);
        m.faces.retain(|_| rnd(100) >= drop);
        for f in m.faces.iter_mut() {
            if rnd(50) == 0 {
                f.swap(0, 1);
            }
        }
        if rnd(4) == 0 && !m.faces.is_empty() {
            let f = m.faces[rnd(m.faces.len() as u64) as usize];
            m.faces.push(f);
        }
        let (out, report) = fill_holes(&m, 60);
        assert_prefix(&m, &out);
        filled_any += report.filled.len();
        let e = sorted_edges(&out);
        for f in &out.faces[m.faces.len()..] {
            let [a, b, c] = f.map(|k| out.vertices[k as usize]);
            assert!(proper(a, b, c), "case {case}");
            for (x, y) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                let k = (x.min(y), x.max(y));
                let n = e.partition_point(|&z| z <= k) - e.partition_point(|&z| z < k);
                assert_eq!(n, 2, "case {case}: edge {k:?}");
            }
        }
    }
    assert!(filled_any > 100, "{filled_any}");
    // Non-finite coordinates on the rim: skipped, no panic.
    let mut holed = without_faces(&icosphere(2), |f| f.contains(&0));
    let rim = holed.faces[0][0];
    holed.vertices[rim as usize] = [f64::NAN, 0.0, 0.0];
    let _ = fill_holes(&holed, DEFAULT_MAX_EDGES);
}

/// An icosphere of radius 1 (10,242 vertices, the resolution of the humans) without the
/// faces whose centroid's z lies in `cut`.
fn sphere_without(cut: impl Fn(f64) -> bool) -> Mesh {
    let m = icosphere(5);
    without_faces(&m, |f| cut(centroid(&m, f)[2]))
}

#[test]
fn openings_by_design_stay_open() {
    // Each: (mesh, rim loops, the least cap's share of the surface). All rims are under
    // DEFAULT_MAX_EDGES, so the loop length alone would close them all.
    let bowl = sphere_without(|z| z > 0.0); // an open hemispherical shell: cap 50%
    let lid = sphere_without(|z| (0.5..0.6).contains(&z)); // a lid's gap: two rims, ~20%
    let base = sphere_without(|z| z < -0.8); // a bunny-like base opening: ~10%
    for (name, mesh, open) in [("bowl", &bowl, 1), ("lid", &lid, 2), ("base", &base, 0)] {
        let (out, report) = fill_holes(mesh, DEFAULT_MAX_EDGES);
        assert!(report.open.is_empty(), "{name}: {report}");
        assert!(report.loops >= 1 && report.loops <= 2, "{name}: {report}");
        assert!(report.openings.iter().all(|&m| m <= DEFAULT_MAX_EDGES));
        assert_eq!(report.openings.len(), open, "{name}: {report}");
        assert_eq!(report.filled.len(), report.loops - open, "{name}: {report}");
        if open == report.loops {
            assert_eq!(&out, mesh);
            assert!(report
                .to_string()
                .contains("open (a cap over 15% of the surface)"));
        }
        // Without the second rule every one of them is closed.
        let (_, all) = fill_holes_with(mesh, DEFAULT_MAX_EDGES, f64::INFINITY, true);
        assert_eq!(all.filled.len(), report.loops, "{name}: {all}");
    }
}

#[test]
fn least_cap_is_the_flat_disc() {
    // A planar regular 40-gon: its least-area triangulation is the polygon's own area.
    let m = 40;
    let verts: Vec<V3> = (0..m)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / m as f64;
            [t.cos(), t.sin(), 0.3]
        })
        .collect();
    let lp = Loop {
        verts: (0..m as u32).collect(),
        faces: vec![0; m],
        flipped: vec![false; m],
    };
    let mesh = Mesh {
        vertices: verts,
        faces: Vec::new(),
    };
    let want = 0.5 * m as f64 * (std::f64::consts::TAU / m as f64).sin();
    let got = least_cap(&mesh, &lp).unwrap();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
}

/// The closed-mesh shortcut's test agrees with the traced topology: a boundary edge exists
/// exactly when some half-edge's undirected edge has one face (a lone face, a cut sphere, a
/// grid, a sphere whose missing face is shared by a non-manifold fin, degenerate faces).
#[test]
fn boundary_edge_test_agrees_with_the_topology() {
    let sphere = icosphere(2);
    let mut fin = sphere.clone();
    let f = fin.faces[0];
    fin.vertices.push([3.0, 0.0, 0.0]);
    let v = (fin.vertices.len() - 1) as u32;
    fin.faces.push([f[0], f[1], v]);
    let mut degenerate = sphere.clone();
    degenerate.faces.push([0, 0, 1]);
    degenerate.faces.push([0, 1, 99_999]);
    let cases = [
        ("icosphere", sphere.clone(), false),
        (
            "icosphere with a degenerate and an out-of-range face",
            degenerate,
            false,
        ),
        ("icosphere with a fin", fin, true),
        (
            "cut icosphere",
            without_faces(&sphere, |f| f.contains(&0)),
            true,
        ),
        ("grid", grid_square(4, 4), true),
        (
            "one face",
            Mesh {
                vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                faces: vec![[0, 1, 2]],
            },
            true,
        ),
    ];
    for (name, m, want) in cases {
        let traced = Topology::new(&m).halves.iter().any(|h| h.count == 1);
        assert_eq!(traced, want, "{name}: topology");
        assert_eq!(loops::has_boundary_edge(&m), want, "{name}");
    }
}

/// A scan's many holes make one short line: past eight loops of a kind, their range and
/// median instead of every count.
#[test]
fn many_holes_are_reported_as_a_range() {
    let few = HoleReport {
        loops: 3,
        filled: vec![12, 6, 31],
        new_faces: 57,
        new_vertices: 21,
        ..Default::default()
    };
    assert_eq!(
        few.to_string(),
        "filled 3 holes (12, 6, 31 boundary edges; 57 new faces, 21 new vertices; 0 on a fitted surface)"
    );
    let mut filled: Vec<usize> = (0..920).map(|i| 6 + (i * 7) % 5).collect();
    filled[17] = 26;
    filled[400] = 5;
    let many = HoleReport {
        loops: 921,
        filled,
        open: vec![400],
        skipped: vec![3; 9],
        new_faces: 7255,
        new_vertices: 1086,
        on_surface: 920,
        ..Default::default()
    };
    assert_eq!(
        many.to_string(),
        "filled 920 holes (5 to 26 boundary edges, median 8; 7255 new faces, 1086 new \
         vertices; 920 on a fitted surface), left 1 boundary of 400 edges open, skipped 9 \
         loops, ambiguous or degenerate (3 to 3 edges, median 3)"
    );
}

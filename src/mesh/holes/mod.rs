//! Closing the small holes of scanned meshes (Liepa 2003), keeping every original vertex and
//! face. Deterministic: the output depends only on the input bytes, never on hashing order.
//!
//! # Method
//!
//! P. Liepa, "Filling holes in meshes", Eurographics Symposium on Geometry Processing 2003:
//!
//! 1. **Boundary loops.** A boundary edge is an undirected edge used by exactly one face
//!    (faces with a repeated or out-of-range index are ignored). Loops are traced along the
//!    faces' edge direction, from the smallest unvisited boundary half-edge. A vertex with
//!    one incoming and one outgoing boundary edge is followed through. A vertex with two of
//!    each (two holes touching at a vertex) is resolved through the face fans: walking
//!    around the vertex from an incoming boundary edge through manifold, consistently
//!    oriented edges reaches the outgoing edge of the same fan, and the loop continues
//!    along the *other* fan's outgoing edge (the hole lies between the two fans). Any
//!    other vertex (three or more fans, fans that cannot be walked) stops the trace. A loop
//!    may pass a vertex twice (a hole pinched at a vertex, e.g. a C-shaped hole whose ends
//!    touch); it is filled as one polygon holding that vertex twice. The boundary edges
//!    left over are joined undirected through vertices with exactly two of them; such a
//!    loop has faces of inconsistent orientation, and the direction of the strict majority
//!    of its edges is used (a tie is skipped). Edges on no clean loop are counted in
//!    [`HoleReport::untraced_edges`], never filled.
//! 2. **Triangulation.** Liepa's dynamic program over the polygon (O(m³) time, O(m²)
//!    memory for m edges): the triangulation minimising, lexicographically, the largest
//!    dihedral angle between adjacent triangles (new–new and new–old across the loop), then
//!    the total area. Triangles of (nearly) zero area (area ≤ 1e−10·longest edge²) and
//!    diagonals that are already edges of the mesh are forbidden; a loop without an
//!    admissible triangulation (e.g. collinear) is skipped. New faces are oriented like
//!    the faces around the loop.
//! 3. **Refinement.** Liepa's rule: every loop vertex gets the density σ = mean length of
//!    its original edges; a triangle is split at its centroid c (σ_c the mean of its
//!    corners) when √2·|c − v| exceeds both σ_c and σ_v for each corner v; after each split
//!    and after each pass the patch edges are relaxed by flips (an edge is flipped when the
//!    opposite vertex lies inside the circumsphere of a triangle and the flip neither
//!    folds, makes a sliver nor creates an existing edge). Passes repeat until no triangle
//!    splits, so the new edges end up about as long as the surrounding ones.
//! 4. **Refinement on the fitted surface** (first choice). An implicit surface is fitted
//!    to the loop vertices and the original vertices reached from them by edges within
//!    twice the loop's radius of its centroid, at most 150 + 250 of them, with their
//!    area-weighted normals (`implicit`: a triharmonic RBF, Carr et al. 2001; off-surface
//!    points at a quarter of the loop's mean edge length). Step 3 then runs with every
//!    split moved onto that surface along its triangle's normal (so the three new faces
//!    keep its orientation), and with a flip refused when the new diagonal's midpoint lies
//!    farther from the surface than the old one's (by more than 1% of the edge): on a
//!    curved patch the circumsphere test alone flips an edge along the surface into one
//!    cutting through it. The result is kept if every split reached the surface, every
//!    face with a new vertex has its normal within 60° of the surface normal at its
//!    centroid (faces of loop vertices only are the loop's own ears, the same whatever the
//!    fill does) and step 7's checks hold. Unlike a fairing, this reproduces cylinders and
//!    spheres, which are not bi-harmonic: a geodesic disc of 20% of a thin tube's area
//!    comes back within 4% of the radius where step 5 alone flattens it to 0.07 of the
//!    radius, and a cap of a third of a sphere within 3% where step 5 gives 19% (tests
//!    `hole_wrapping_a_tube_is_refilled_round`, `fitted_patch_follows_the_sphere`).
//!    Loops whose surrounding faces are inconsistently oriented skip it (their normals
//!    have no common sense).
//! 5. **Fairing** (otherwise). The new vertices minimise the discrete thin-plate energy
//!    Σ_r |Δx(r)|² A_r over the new and the loop vertices r, Δ = A⁻¹L the cotangent
//!    Laplacian with lumped (barycentric) areas A on the whole mesh (old faces and
//!    patch). The loop vertices and their original neighbours are fixed, so the rows at the
//!    loop reach one ring into the surrounding surface: the minimiser (a discrete
//!    bi-Laplacian, Δ²x = 0 at the new vertices) continues the surface's slope and
//!    curvature into the hole. Laplacian (membrane) fairing only matches positions: over
//!    a planar loop it is the flat disc, so a spherical cap cut at height 0.8 would be
//!    refilled 0.2 below the sphere at its centre; the bi-Laplacian fill of that cap lies
//!    within 1.2% of the radius (0.4% mean; test `faired_patch_follows_the_sphere`),
//!    where the uniform umbrella Laplacian instead of the cotangent one gives 4.6% (1.7%
//!    mean): on the loop vertices, whose neighbours sit unevenly on both sides, uniform
//!    weights act like a wrong slope. The weights are those of the current patch, then
//!    recomputed once on the result and solved again (1.9% → 1.2% on that cap); each
//!    edge weight is clamped to [0.01, 10], which keeps the energy positive definite
//!    (obtuse triangles give negative cotangents) and stops slivers from dominating. The
//!    normal equations (symmetric positive definite) are solved by a sparse Cholesky
//!    factorisation (faer, simplicial, AMD, `Par::Seq`). Refinement and fairing alternate
//!    up to three rounds: fairing stretches a strongly curved patch, which is then split
//!    again where the density rule asks for it (on one 2% cut of a human, one round left
//!    a mean error of λ1..λ10 of 1.5%, three rounds 0.6%).
//! 6. **Projection.** When a surface was fitted, the faired new vertices are moved onto it
//!    along their vertex normals; the moved patch replaces the faired one if every face
//!    still faces the surface (step 4's 60°) and step 7's checks hold. On the messy humans
//!    step 4 fills 63% of the holes, this step another 17%, and 20% stay faired
//!    (bench/README.md).
//! 7. **Checks.** A patch is kept only if every face has non-zero area (repair's
//!    threshold, and no sliver) and no new vertex lies farther from the loop's centroid
//!    than twice its farthest loop vertex; otherwise the previous round's positions are
//!    kept. A patch failing the area check even then is dropped, and so is one that would
//!    give an edge other than two faces (e.g. a pinched loop joined twice to one vertex),
//!    and a three-edge loop that is the boundary of an existing face (a lone triangle).
//!
//! # `max_edges`
//!
//! Loops with more than `max_edges` boundary edges are left open: the real border of an open
//! surface, or a hole too large to guess. [`DEFAULT_MAX_EDGES`] (300) is chosen from the
//! figures of `examples/holes_measure.rs` (human meshes, patches of 0.5–10% of the faces
//! cut out and refilled), quoted on the constant. Loops above [`MAX_EDGES_LIMIT`] are never
//! filled.
//!
//! A second rule, independent of resolution: a loop whose least-area triangulation (a
//! lower bound of any fill's area) covers more than [`MAX_CAP_SHARE`] (15%) of the
//! mesh's area is an opening by design and stays open ([`HoleReport::openings`]). At the
//! humans' resolution the loop length alone closed a hemispherical bowl's rim (cap 50% of
//! the surface), both rims of a lid's gap (~20%) and a bunny-like base (~10%): all under
//! 300 edges. The scan holes of the messy humans (1–4% of the area each) are far below
//! 15%; the second rule closes the base and leaves the bowl and the lid's gap open (test
//! `openings_by_design_stay_open`). Planarity was not used: a scan hole on a flat patch is
//! as planar as a cut.
mod fairing;
mod implicit;
mod loops;
mod refinement;
mod report;
mod triangulation;

use super::repair::{triangle_area, ZERO_AREA_REL};
use super::Mesh;
use crate::vec3::{add, cross, dot, norm, scale, sub, unit_or_zero, V3};
use fairing::fair;
use loops::{has_boundary_edge, trace_loops, valid_face, Loop, Topology};
use refinement::{faces_surface, fit_surface, Patch};
pub use report::HoleReport;
use std::collections::HashMap;
use triangulation::{least_area, triangulate};
/// Default largest hole, in boundary edges, that [`fill_holes`] closes (`mesh.fill_holes`).
///
/// Measured with `examples/holes_measure.rs` on 16 of the humans (5002 vertices, 10 000
/// faces, mean edge h = 0.013–0.020 m), 4 seed faces each: the faces nearest the seed
/// (Dijkstra over centroids) cut out, refilled, and compared with the closed original.
/// Errors are medians over the cuts that leave one component (max in brackets); "eig" is
/// the mean relative error of λ1..λ10 of the cotangent Laplacian, "dist" the distance of
/// the new vertices to the removed surface in units of h:
///
/// | cut | cuts | loop edges min/med/max | area error open → filled | eig open → filled | dist mean/max | time |
/// |---|---|---|---|---|---|---|
/// | 0.5% | 64 | 12 / 24 / 30 | 0.07% → 0.003% | 0.13% → 0.006% (2.4% → 0.08%) | 0.07 / 0.13 | 12 ms |
/// | 1% | 60 | 12 / 34 / 50 | 0.13% → 0.024% | 0.24% → 0.051% (4.6% → 0.37%) | 0.09 / 0.21 | 20 ms |
/// | 2% | 60 | 24 / 36 / 76 | 0.31% → 0.085% | 0.64% → 0.22% (10% → 5.4%) | 0.13 / 0.30 | 22 ms |
/// | 5% | 19 | 48 / 60 / 92 | 0.73% → 0.043% | 0.58% → 0.052% (2.2% → 1.1%) | 0.17 / 0.51 | 56 ms |
/// | 10% | 50 | 16 / 30 / 112 | 4.1% → 3.2% | 12% → 8.9% (19% → 17%) | 0.25 / 0.81 | 12 ms |
///
/// (Times on an idle machine. With the fairing alone, before the fitted surface of step 4,
/// the medians were nearly the same and the worst cuts worse: at 1% 2.1% eig error at most,
/// at 2% 6.6%; 5–21 ms.
/// `cargo run --release --example holes_measure -- ../shared/data/humans 16 4`.)
/// (4, 4, 45 and 14 further cuts of 1–10% went through a limb and separated it, which no
/// filling undoes; the one-component 10% cuts mostly swallowed a hand, foot or the head,
/// so their loop is the stump's, 16–30 edges, and the cap cannot restore what was cut.)
/// Filling a disc-like hole always brought the spectrum closer to the closed mesh's, by
/// 3–14× at the median, up to the largest loops seen (92 edges at 5%); the time stays in
/// milliseconds. So the default closes every hole of up to about 5% of a body's surface
/// at this resolution, and a boundary longer than 100 edges — here 1.3–2 m, more than any
/// cross-section of a body — is taken for the real border of an open surface. Loop sizes
/// scale with the square root of the face count: at the paper's 20k faces the same holes
/// have √2 times the edges, and about 140 is the equivalent setting.
///
/// The pipeline default is 300 rather than 100: scans are finer than these 5k-vertex
/// bodies, and on the messy humans (re-triangulated to 4k–12k vertices, then, with the
/// generator of that time, 3–6 holes of 1–4% of the faces each, 16–116 boundary edges;
/// bench/README.md) closing all of them (300) gave CSD+LMNN 0.954 against 0.937 at 100 and
/// 0.881 open. 300 edges is still far below the
/// outline of an open scan at that resolution (a face mask's rim is several hundred to
/// thousands of edges), and the fill of a 290-edge loop (a cap of a 41k-vertex icosphere,
/// 5,134 new vertices on the fitted surface) takes 1.5 s.
pub const DEFAULT_MAX_EDGES: usize = 300;

/// Loops longer than this are never filled, whatever `max_edges` says: the dynamic program
/// holds m² entries and takes O(m³) time (m = 1000: ~50 MB, a few seconds).
pub const MAX_EDGES_LIMIT: usize = 1000;

/// A triangle is degenerate when its area is at most this times its longest edge squared.
const SLIVER: f64 = 1e-10;
/// Liepa's density factor α.
const DENSITY: f64 = std::f64::consts::SQRT_2;
/// Refinement passes (each pass at least triples the split triangles' count; the density
/// rule stops far earlier on any sensible input).
const MAX_REFINE_PASSES: usize = 40;
/// Cotangent edge weights (cot α + cot β)/2 are clamped to this range (10: both opposite
/// angles 5.7°; 0.01: both just under 90°): slivers that fairing produces would otherwise
/// dominate the next solve, and negative weights (obtuse angles) make the energy
/// indefinite.
const WEIGHT_MIN: f64 = 1e-2;
const WEIGHT_MAX: f64 = 10.0;
/// Rounds of refinement and fairing (module doc, steps 3 and 5).
const FAIR_ROUNDS: usize = 3;
/// Relaxation passes over all patch edges after a refinement pass.
const MAX_RELAX_PASSES: usize = 50;
/// Dihedral angles (radians) closer than this count as equal in the triangulation order,
/// so that exact ties are decided by area and then by the first candidate, not by rounding.
const ANGLE_TIE: f64 = 1e-9;
/// Surface refinement: how much farther from the surface (× the edge length) a flipped
/// diagonal's midpoint may lie (step 4).
const FLIP_SLACK: f64 = 1e-2;
/// Surface fit: loop vertices used (at most; evenly strided beyond).
const FIT_LOOP_POINTS: usize = 150;
/// Surface fit: other surrounding vertices used (at most; evenly strided beyond).
const FIT_RING_POINTS: usize = 250;
/// Surface fit: surrounding vertices are taken within this many times the loop's radius
/// of its centroid.
const FIT_REACH: f64 = 2.0;
/// Surface refinement: least cosine between a new face's normal and the surface normal at
/// its centroid.
const FACING_MIN: f64 = 0.5;
/// Surface refinement: how far (× the longest edge) a split may move onto the surface.
const RAY_REACH: f64 = 2.0;
/// A loop whose least-area cap covers more than this share of the mesh's area is an
/// opening by design, left open whatever its length (module doc, `max_edges`).
pub const MAX_CAP_SHARE: f64 = 0.15;
/// Relative area difference below which two candidates tie.
const AREA_TIE: f64 = 1e-10;

/// Angle between two unit vectors, accurate near 0 and π.
fn angle(a: V3, b: V3) -> f64 {
    norm(cross(a, b)).atan2(dot(a, b))
}
fn normal(a: V3, b: V3, c: V3) -> V3 {
    cross(sub(b, a), sub(c, a))
}
fn longest_sq(a: V3, b: V3, c: V3) -> f64 {
    let d = |p: V3, q: V3| dot(sub(p, q), sub(p, q));
    d(a, b).max(d(b, c)).max(d(c, a))
}
/// The vertex after `v` in face `f` (`v` must be a corner).
fn after<T: Copy + PartialEq>(f: &[T; 3], v: T) -> T {
    if f[0] == v {
        f[1]
    } else if f[1] == v {
        f[2]
    } else {
        f[0]
    }
}
/// Not (numerically) degenerate: area above [`SLIVER`] times the longest edge squared.
fn proper(a: V3, b: V3, c: V3) -> bool {
    let area = 0.5 * norm(normal(a, b, c));
    area > SLIVER * longest_sq(a, b, c)
}

/// Closes the boundary loops of `mesh` with at most `max_edges` edges (module doc: Liepa's
/// triangulation, refinement on a fitted implicit surface or bi-Laplacian fairing). The
/// result keeps every original vertex and face, with the same indices and order, and
/// appends the new vertices and faces loop by loop. Never panics; faces with an
/// out-of-range or repeated index are kept but ignored for the topology, and loops that
/// cannot be filled cleanly are left as they are and counted in the report.
pub fn fill_holes(mesh: &Mesh, max_edges: usize) -> (Mesh, HoleReport) {
    fill_holes_with(mesh, max_edges, MAX_CAP_SHARE, true)
}

/// [`fill_holes`], with the largest cap share `max_share` (module doc, `max_edges`), with
/// the surface fit (steps 4 and 6) or without it (fairing only).
fn fill_holes_with(
    mesh: &Mesh,
    max_edges: usize,
    max_share: f64,
    surface_fit: bool,
) -> (Mesh, HoleReport) {
    let max_edges = max_edges.min(MAX_EDGES_LIMIT);
    // A closed mesh (most scans after repair are not, most registered bodies are) has no
    // loop: its report is empty, and the topology is not built.
    if !has_boundary_edge(mesh) {
        return (mesh.clone(), HoleReport::default());
    }
    let topo = Topology::new(mesh);
    let (loops, untraced) = trace_loops(mesh, &topo);
    let mut report = HoleReport {
        loops: loops.len(),
        untraced_edges: untraced,
        ..Default::default()
    };
    let n = mesh.vertices.len();
    // Zero-area threshold of `repair`, on the vertices faces use.
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for f in &mesh.faces {
        if !valid_face(f, n) {
            continue;
        }
        for &k in f {
            let p = mesh.vertices[k as usize];
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
    }
    let diag2: f64 = (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum();
    let min_area = ZERO_AREA_REL * diag2;
    let max_cap = max_share
        * mesh
            .faces
            .iter()
            .filter(|f| valid_face(f, n))
            .map(|f| {
                let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
                triangle_area(a, b, c)
            })
            .sum::<f64>();

    let mut out = mesh.clone();
    for lp in loops {
        let m = lp.verts.len();
        if m > max_edges {
            report.open.push(m);
            continue;
        }
        let limits = Limits {
            min_area,
            max_cap,
            surface_fit,
        };
        match fill_loop(mesh, &topo, lp, out.vertices.len(), &limits) {
            Fill::Done(Filled {
                vertices,
                faces,
                reoriented,
                on_surface,
            }) => {
                report.filled.push(m);
                report.on_surface += usize::from(on_surface);
                report.reoriented += usize::from(reoriented);
                report.new_vertices += vertices.len();
                report.new_faces += faces.len();
                out.vertices.extend(vertices);
                out.faces.extend(faces);
            }
            Fill::Opening => report.openings.push(m),
            Fill::Skipped => report.skipped.push(m),
        }
    }
    (out, report)
}

/// What [`fill_loop`] may not exceed or go below.
struct Limits {
    /// Least face area (repair's zero-area threshold).
    min_area: f64,
    /// Largest area of the least-area cap over the loop (else an opening by design).
    max_cap: f64,
    /// Whether to fit a surface (steps 4 and 6).
    surface_fit: bool,
}

enum Fill {
    Done(Filled),
    /// Left open: the cap would cover more than [`MAX_CAP_SHARE`] of the surface.
    Opening,
    Skipped,
}

struct Filled {
    vertices: Vec<V3>,
    faces: Vec<[u32; 3]>,
    reoriented: bool,
    on_surface: bool,
}

/// Fills one loop; new vertices are numbered from `first_new`.
fn fill_loop(mesh: &Mesh, topo: &Topology, lp: Loop, first_new: usize, limits: &Limits) -> Fill {
    let (min_area, surface_fit) = (limits.min_area, limits.surface_fit);
    // A three-edge loop is never an opening (and may be a lone triangle's own boundary).
    if lp.verts.len() > 3 {
        if let Some(cap) = least_cap(mesh, &lp) {
            if cap > limits.max_cap {
                return Fill::Opening;
            }
        }
    }
    match fill_loop_inner(mesh, topo, lp, first_new, min_area, surface_fit) {
        Some(f) => Fill::Done(f),
        None => Fill::Skipped,
    }
}

/// The area of the least-area triangulation of the loop's polygon (a lower bound of any
/// fill's area), `None` if a coordinate is not finite.
fn least_cap(mesh: &Mesh, lp: &Loop) -> Option<f64> {
    let p: Vec<V3> = lp
        .verts
        .iter()
        .map(|&v| mesh.vertices[v as usize])
        .collect();
    if p.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    Some(least_area(&p))
}

/// [`fill_loop`] past the opening check.
fn fill_loop_inner(
    mesh: &Mesh,
    topo: &Topology,
    lp: Loop,
    first_new: usize,
    min_area: f64,
    surface_fit: bool,
) -> Option<Filled> {
    let m = lp.verts.len();
    if m < 3 {
        return None;
    }
    // Orientation: the strict majority of the faces along the loop.
    let against = lp.flipped.iter().filter(|&&f| f).count();
    let reoriented = against > 0 && against < m;
    if 2 * against == m {
        return None;
    }
    // The polygon runs against the loop's face direction, so that each new face holds the
    // reverse of its old neighbour's edge: p[j] = verts[m−1−j] and polygon edge j is the
    // loop edge m−2−j reversed.
    let along = 2 * against < m;
    let (poly, edge_of): (Vec<u32>, Vec<usize>) = if along {
        (
            (0..m).map(|j| lp.verts[m - 1 - j]).collect(),
            (0..m).map(|j| (2 * m - 2 - j) % m).collect(),
        )
    } else {
        ((0..m).map(|j| lp.verts[j]).collect(), (0..m).collect())
    };
    // A loop through a vertex twice (a hole pinched at a vertex) keeps both copies as
    // polygon corners; nothing may join them, and the final check rejects a fill that
    // would use one edge from both.
    let copies: Vec<Vec<usize>> = (0..m)
        .map(|j| (0..m).filter(|&k| poly[k] == poly[j]).collect())
        .collect();
    let pos = |v: u32| mesh.vertices[v as usize];
    let outside: Vec<&[u32]> = poly.iter().map(|&v| topo.neighbours(v)).collect();
    if outside
        .iter()
        .flat_map(|l| l.iter())
        .chain(poly.iter())
        .any(|&v| !pos(v).iter().all(|x| x.is_finite()))
    {
        return None;
    }
    if m == 3 {
        // A triangle: it must not repeat an existing face (a lone triangle's boundary).
        let dup = topo
            .directed(poly[0], poly[1])
            .iter()
            .chain(topo.directed(poly[1], poly[0]))
            .any(|h| {
                let f = mesh.faces[h.face];
                f.contains(&poly[2])
            });
        if dup {
            return None;
        }
    }
    let p: Vec<V3> = poly.iter().map(|&v| pos(v)).collect();
    // Unit normal of the old face across each polygon edge, oriented like the new faces
    // (the faces the majority disagrees with are turned over).
    let outer: Vec<V3> = (0..m)
        .map(|j| {
            let i = edge_of[j];
            let [a, b, c] = mesh.faces[lp.faces[i]].map(pos);
            let nrm = unit_or_zero(normal(a, b, c));
            if lp.flipped[i] == along {
                scale(nrm, -1.0)
            } else {
                nrm
            }
        })
        .collect();
    let diagonal_ok = |i: usize, k: usize| poly[i] != poly[k] && !topo.has_edge(poly[i], poly[k]);
    let tris = triangulate(&p, &outer, diagonal_ok)?;

    let sigma: Vec<f64> = poly
        .iter()
        .map(|&v| {
            let l = topo.neighbours(v);
            l.iter().map(|&u| norm(sub(pos(u), pos(v)))).sum::<f64>() / l.len().max(1) as f64
        })
        .collect();
    let orig_edge = |i: usize, k: usize| topo.has_edge(poly[i], poly[k]);
    let area_ok = |pos: &[V3], faces: &[[usize; 3]]| {
        faces.iter().all(|t| {
            let [a, b, c] = t.map(|v| pos[v]);
            triangle_area(a, b, c) > min_area && proper(a, b, c)
        })
    };
    let cap = m + 8 * m * m + 64;
    // A patch stays near its loop: no new vertex farther from the loop's centroid than
    // twice the farthest loop vertex.
    let centre = scale(p.iter().fold([0.0; 3], |a, &b| add(a, b)), 1.0 / m as f64);
    let radius = p.iter().map(|&q| norm(sub(q, centre))).fold(0.0, f64::max);
    let within = |q: &[V3]| q[m..].iter().all(|&x| norm(sub(x, centre)) <= 2.0 * radius);
    // Step 4: refinement on the surface fitted around the loop, kept if every split went
    // onto it and every face faces the way it does.
    let surface = if reoriented || !surface_fit {
        None
    } else {
        fit_surface(mesh, topo, &poly, centre, FIT_REACH * radius, &sigma)
    };
    let new_patch = |on_surface: bool| {
        let mut patch = Patch {
            pos: p.clone(),
            sigma: sigma.clone(),
            faces: Vec::new(),
            edge_face: HashMap::new(),
            m,
            orig_edge: &orig_edge,
            copies: copies.clone(),
            surface: surface.as_ref().filter(|_| on_surface),
            off_surface: false,
        };
        for &t in &tris {
            patch.push_face(t);
        }
        patch.relax_all();
        patch
    };
    if let Some(s) = &surface {
        let mut patch = new_patch(true);
        patch.refine(cap);
        let facing = faces_surface(s, &patch.pos, &patch.faces, m);
        if !patch.off_surface && facing && area_ok(&patch.pos, &patch.faces) && within(&patch.pos) {
            // A connectivity that does not close the mesh manifoldly falls back too.
            if let Some(filled) = finish(patch, m, &poly, first_new, topo, reoriented, true) {
                return Some(filled);
            }
        }
    }
    // Step 5: refine and fair, then refine the faired (curved) patch again where fairing
    // stretched it, up to FAIR_ROUNDS times. Each fairing uses the cotangent weights of
    // the current patch, then once more those of its result.
    let mut patch = new_patch(false);
    for round in 0..FAIR_ROUNDS {
        let before = patch.pos.len();
        patch.refine(cap);
        if round > 0 && patch.pos.len() == before {
            break;
        }
        let faired = fair(&patch.pos, &patch.faces, m, mesh, topo, &poly)
            .and_then(|q| fair(&q, &patch.faces, m, mesh, topo, &poly));
        match faired {
            Some(q) if area_ok(&q, &patch.faces) && within(&q) => {
                patch.pos = q;
                patch.relax_all();
            }
            _ => break,
        }
    }
    if !area_ok(&patch.pos, &patch.faces) {
        return None;
    }
    // Step 6: the faired vertices moved onto the surface along their normals, where that
    // keeps every face facing the way the surface does.
    if let Some(s) = &surface {
        let mut vn = vec![[0.0; 3]; patch.pos.len()];
        for t in &patch.faces {
            let n = normal(patch.pos[t[0]], patch.pos[t[1]], patch.pos[t[2]]);
            for &v in t {
                vn[v] = add(vn[v], n);
            }
        }
        let moved: Option<Vec<V3>> = (0..patch.pos.len())
            .map(|v| {
                if v < m {
                    Some(patch.pos[v])
                } else {
                    s.ray_hit(patch.pos[v], unit_or_zero(vn[v]), radius)
                }
            })
            .collect();
        if let Some(q) = moved {
            if faces_surface(s, &q, &patch.faces, m) && area_ok(&q, &patch.faces) && within(&q) {
                patch.pos = q;
                return finish(patch, m, &poly, first_new, topo, reoriented, true);
            }
        }
    }
    finish(patch, m, &poly, first_new, topo, reoriented, false)
}

/// The filled loop in global numbering, if it closes the mesh manifoldly.
fn finish(
    patch: Patch<'_>,
    m: usize,
    poly: &[u32],
    first_new: usize,
    topo: &Topology,
    reoriented: bool,
    on_surface: bool,
) -> Option<Filled> {
    let nnew = patch.pos.len() - m;
    u32::try_from(first_new + nnew).ok()?;
    let global = |v: usize| -> u32 {
        if v < m {
            poly[v]
        } else {
            (first_new + v - m) as u32
        }
    };
    let faces: Vec<[u32; 3]> = patch.faces.iter().map(|t| t.map(global)).collect();
    if !closes_manifold(topo, &faces) {
        return None;
    }
    Some(Filled {
        vertices: patch.pos[m..].to_vec(),
        faces,
        reoriented,
        on_surface,
    })
}

/// Whether adding `faces` leaves every one of their edges with exactly two faces, no new
/// directed edge repeated (so new faces are consistently oriented among themselves).
fn closes_manifold(topo: &Topology, faces: &[[u32; 3]]) -> bool {
    let mut d: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
        .collect();
    d.sort_unstable();
    if d.windows(2).any(|w| w[0] == w[1]) || d.iter().any(|&(a, b)| a == b) {
        return false;
    }
    d.iter().all(|&(a, b)| {
        let new = usize::from(d.binary_search(&(b, a)).is_ok()) + 1;
        let old = topo.directed(a, b).len() + topo.directed(b, a).len();
        new + old == 2
    })
}

#[cfg(test)]
mod tests;

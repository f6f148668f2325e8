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
use super::implicit::Implicit;
use super::repair::{triangle_area, ZERO_AREA_REL};
use super::Mesh;
use crate::vec3::{add, cross, dot, norm, scale, sub, unit_or_zero, V3};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use std::collections::HashMap;
use std::fmt;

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
/// Relative area difference below which two candidates tie.
const AREA_TIE: f64 = 1e-10;

/// What [`fill_holes`] found and did. Edge counts are boundary edges of the loops, in the
/// order the loops were traced.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HoleReport {
    /// Boundary loops traced (filled, left open and skipped together).
    pub loops: usize,
    /// Edge counts of the loops filled.
    pub filled: Vec<usize>,
    /// Edge counts of the loops left open because they have more than `max_edges` edges.
    pub open: Vec<usize>,
    /// Edge counts of the loops traced but not filled: a vertex repeated along the loop, a
    /// tie of orientations, a triangle that would duplicate a face, non-finite coordinates,
    /// or no triangulation without degenerate triangles.
    pub skipped: Vec<usize>,
    /// Boundary edges on no loop that could be traced cleanly (vertices with more than two
    /// boundary edges that the face fans do not resolve).
    pub untraced_edges: usize,
    /// Filled loops whose surrounding faces were inconsistently oriented (the majority's
    /// orientation was used).
    pub reoriented: usize,
    /// Filled loops whose patch lies on the surface fitted around them (module doc, steps 4
    /// and 6); the others were faired (step 5).
    pub on_surface: usize,
    /// Vertices appended.
    pub new_vertices: usize,
    /// Faces appended.
    pub new_faces: usize,
}

impl HoleReport {
    /// True if the mesh had no boundary at all.
    pub fn is_closed(&self) -> bool {
        self.loops == 0 && self.untraced_edges == 0
    }
}

fn list(v: &[usize]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

impl fmt::Display for HoleReport {
    /// For example `filled 3 holes (8, 12, 31 boundary edges; 57 new faces, 21 new
    /// vertices), left 1 boundary of 412 edges open`; `no holes` for a closed mesh.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if !self.filled.is_empty() {
            parts.push(format!(
                "filled {} ({} boundary edges; {}, {}; {} on a fitted surface)",
                plural(self.filled.len(), "hole", "holes"),
                list(&self.filled),
                plural(self.new_faces, "new face", "new faces"),
                plural(self.new_vertices, "new vertex", "new vertices"),
                self.on_surface,
            ));
        }
        if self.reoriented > 0 {
            parts.push(format!(
                "{} inconsistently oriented faces",
                plural(self.reoriented, "filled hole had", "filled holes had")
            ));
        }
        if !self.open.is_empty() {
            parts.push(format!(
                "left {} of {} edges open",
                plural(self.open.len(), "boundary", "boundaries"),
                list(&self.open)
            ));
        }
        if !self.skipped.is_empty() {
            parts.push(format!(
                "skipped {} of {} edges (ambiguous or degenerate)",
                plural(self.skipped.len(), "loop", "loops"),
                list(&self.skipped)
            ));
        }
        if self.untraced_edges > 0 {
            parts.push(format!(
                "{} on no clean loop",
                plural(self.untraced_edges, "boundary edge", "boundary edges")
            ));
        }
        if parts.is_empty() {
            f.write_str("no holes")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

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
/// Not (numerically) degenerate: area above [`SLIVER`] times the longest edge squared.
fn proper(a: V3, b: V3, c: V3) -> bool {
    let area = 0.5 * norm(normal(a, b, c));
    area > SLIVER * longest_sq(a, b, c)
}

// ---------------------------------------------------------------------------------------
// Topology of the input.

/// One directed half-edge of a face: `from → to` in face `face`; `count` faces share the
/// undirected edge.
#[derive(Clone, Copy, Debug)]
struct Half {
    from: u32,
    to: u32,
    face: usize,
    count: usize,
}

struct Topology {
    /// All half-edges sorted by (from, to, face).
    halves: Vec<Half>,
    /// Undirected vertex adjacency (CSR, neighbours ascending).
    adj_ptr: Vec<usize>,
    adj: Vec<u32>,
}

/// A face whose indices are all in range and distinct.
fn valid_face(f: &[u32; 3], n: usize) -> bool {
    f.iter().all(|&k| (k as usize) < n) && f[0] != f[1] && f[1] != f[2] && f[0] != f[2]
}

impl Topology {
    fn new(mesh: &Mesh) -> Topology {
        let n = mesh.vertices.len();
        // (lo, hi, from, to, face) grouped by the undirected edge.
        let mut und: Vec<(u32, u32, u32, u32, usize)> = Vec::with_capacity(3 * mesh.faces.len());
        for (fi, f) in mesh.faces.iter().enumerate() {
            if !valid_face(f, n) {
                continue;
            }
            for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                und.push((a.min(b), a.max(b), a, b, fi));
            }
        }
        und.sort_unstable();
        let mut halves = Vec::with_capacity(und.len());
        let mut degree = vec![0usize; n + 1];
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for run in und.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            for &(_, _, from, to, face) in run {
                halves.push(Half {
                    from,
                    to,
                    face,
                    count: run.len(),
                });
            }
            let (lo, hi) = (run[0].0, run[0].1);
            pairs.push((lo, hi));
            pairs.push((hi, lo));
            degree[lo as usize] += 1;
            degree[hi as usize] += 1;
        }
        halves.sort_unstable_by_key(|h| (h.from, h.to, h.face));
        pairs.sort_unstable();
        let mut adj_ptr = Vec::with_capacity(n + 1);
        adj_ptr.push(0);
        for d in degree.iter().take(n) {
            adj_ptr.push(adj_ptr.last().copied().unwrap_or(0) + d);
        }
        let adj = pairs.iter().map(|p| p.1).collect();
        Topology {
            halves,
            adj_ptr,
            adj,
        }
    }

    fn neighbours(&self, v: u32) -> &[u32] {
        &self.adj[self.adj_ptr[v as usize]..self.adj_ptr[v as usize + 1]]
    }

    fn has_edge(&self, a: u32, b: u32) -> bool {
        self.neighbours(a).binary_search(&b).is_ok()
    }

    /// The half-edges leaving `from`.
    fn directed_from(&self, from: u32) -> &[Half] {
        let lo = self.halves.partition_point(|h| h.from < from);
        let hi = self.halves.partition_point(|h| h.from <= from);
        &self.halves[lo..hi]
    }

    /// The half-edges `from → to`.
    fn directed(&self, from: u32, to: u32) -> &[Half] {
        let lo = self.halves.partition_point(|h| (h.from, h.to) < (from, to));
        let hi = self
            .halves
            .partition_point(|h| (h.from, h.to) <= (from, to));
        &self.halves[lo..hi]
    }
}

/// The vertex after `v` in face `f` (`v` must be a corner).
fn after(f: &[u32; 3], v: u32) -> u32 {
    if f[0] == v {
        f[1]
    } else if f[1] == v {
        f[2]
    } else {
        f[0]
    }
}

/// A boundary loop: `verts[i] → verts[i+1]` is an edge of face `faces[i]`, in that face's
/// direction unless `flipped[i]`.
struct Loop {
    verts: Vec<u32>,
    faces: Vec<usize>,
    flipped: Vec<bool>,
}

/// Traces the boundary loops (module doc, step 1). Returns the loops and the number of
/// boundary edges on none.
fn trace_loops(mesh: &Mesh, topo: &Topology) -> (Vec<Loop>, usize) {
    let n = mesh.vertices.len();
    // Boundary half-edges, sorted by (from, to).
    let bnd: Vec<Half> = topo
        .halves
        .iter()
        .copied()
        .filter(|h| h.count == 1)
        .collect();
    let mut out_ptr = vec![0usize; n + 1];
    let mut in_count = vec![0usize; n];
    for h in &bnd {
        out_ptr[h.from as usize + 1] += 1;
        in_count[h.to as usize] += 1;
    }
    for v in 0..n {
        out_ptr[v + 1] += out_ptr[v];
    }
    let outs = |v: u32| out_ptr[v as usize]..out_ptr[v as usize + 1];
    let faces = &mesh.faces;

    // Walks the fan of `v` from boundary half-edge `h` (ending at v) to the outgoing
    // boundary half-edge of the same fan.
    let fan_out = |h: usize| -> Option<usize> {
        let v = bnd[h].to;
        let mut f = bnd[h].face;
        let limit = topo.neighbours(v).len() + 1;
        for _ in 0..limit {
            let x = after(&faces[f], v);
            let fwd = topo.directed(v, x);
            if fwd.len() != 1 {
                return None;
            }
            if fwd[0].count == 1 {
                let r = outs(v);
                return (r.start..r.end).find(|&k| bnd[k].to == x);
            }
            let back = topo.directed(x, v);
            if fwd[0].count != 2 || back.len() != 1 || back[0].face == f {
                return None;
            }
            f = back[0].face;
        }
        None
    };
    // Boundary half-edges ending at each vertex.
    let mut in_list: Vec<usize> = (0..bnd.len()).collect();
    in_list.sort_unstable_by_key(|&k| (bnd[k].to, bnd[k].from));
    let ins = |v: u32| {
        let lo = in_list.partition_point(|&k| bnd[k].to < v);
        let hi = in_list.partition_point(|&k| bnd[k].to <= v);
        &in_list[lo..hi]
    };
    let next = |h: usize| -> Option<usize> {
        let v = bnd[h].to;
        let r = outs(v);
        match (r.len(), in_count[v as usize]) {
            (1, 1) => Some(r.start),
            (2, 2) => {
                // Two fans: continue along the other fan's outgoing edge, provided the
                // other incoming edge walks to the other outgoing one.
                let same = fan_out(h)?;
                let other = if same == r.start {
                    r.start + 1
                } else {
                    r.start
                };
                let &h2 = ins(v).iter().find(|&&k| k != h)?;
                (fan_out(h2)? == other).then_some(other)
            }
            _ => None,
        }
    };

    let mut state = vec![0u8; bnd.len()]; // 0 untouched, 1 on a loop, 2 failed
    let mut loops = Vec::new();
    for h0 in 0..bnd.len() {
        if state[h0] != 0 {
            continue;
        }
        let mut chain = vec![h0];
        state[h0] = 2;
        let mut cur = h0;
        let closed = loop {
            match next(cur) {
                Some(x) if x == h0 => break true,
                Some(x) if state[x] == 0 => {
                    state[x] = 2;
                    chain.push(x);
                    cur = x;
                }
                _ => break false,
            }
        };
        if closed {
            for &k in &chain {
                state[k] = 1;
            }
            loops.push(Loop {
                verts: chain.iter().map(|&k| bnd[k].from).collect(),
                faces: chain.iter().map(|&k| bnd[k].face).collect(),
                flipped: vec![false; chain.len()],
            });
        }
    }

    // Leftovers: undirected cycles through vertices with exactly two leftover edges.
    let rest: Vec<usize> = (0..bnd.len()).filter(|&k| state[k] == 2).collect();
    let mut deg = vec![0usize; n];
    for &k in &rest {
        deg[bnd[k].from as usize] += 1;
        deg[bnd[k].to as usize] += 1;
    }
    // Incident leftover edges per vertex (only needed where deg == 2).
    let mut inc: HashMap<u32, Vec<usize>> = HashMap::new();
    for &k in &rest {
        inc.entry(bnd[k].from).or_default().push(k);
        inc.entry(bnd[k].to).or_default().push(k);
    }
    let mut used = vec![false; bnd.len()];
    let mut untraced = 0;
    for &k0 in &rest {
        if used[k0] {
            continue;
        }
        // Walk from k0 in its own direction until back at its start or stuck.
        let start = bnd[k0].from;
        let mut verts = vec![start];
        let mut edges = vec![k0];
        let mut at = bnd[k0].to;
        let mut prev = k0;
        let ok = loop {
            if at == start {
                break true;
            }
            if deg[at as usize] != 2 || edges.len() > rest.len() {
                break false;
            }
            let e = &inc[&at];
            let nx = if e[0] == prev { e[1] } else { e[0] };
            if used[nx] || nx == k0 {
                break false;
            }
            verts.push(at);
            edges.push(nx);
            at = if bnd[nx].from == at {
                bnd[nx].to
            } else {
                bnd[nx].from
            };
            prev = nx;
        };
        if !ok || deg[start as usize] != 2 {
            // Mark the whole connected piece walked so far; the rest is found from its
            // own start and fails the same way.
            for &e in &edges {
                used[e] = true;
            }
            untraced += edges.len();
            continue;
        }
        for &e in &edges {
            used[e] = true;
        }
        let m = verts.len();
        let flipped: Vec<bool> = (0..m).map(|i| bnd[edges[i]].from != verts[i]).collect();
        loops.push(Loop {
            verts,
            faces: edges.iter().map(|&e| bnd[e].face).collect(),
            flipped,
        });
    }
    (loops, untraced)
}

// ---------------------------------------------------------------------------------------
// Triangulation (Liepa's dynamic program).

#[derive(Clone, Copy, Debug)]
struct Cost {
    angle: f64,
    area: f64,
}

const INFEASIBLE: Cost = Cost {
    angle: f64::INFINITY,
    area: f64::INFINITY,
};

/// Lexicographic (largest dihedral angle, area), with ties up to rounding.
fn better(a: Cost, b: Cost) -> bool {
    if a.angle < b.angle - ANGLE_TIE {
        true
    } else if a.angle > b.angle + ANGLE_TIE {
        false
    } else {
        a.area < b.area * (1.0 - AREA_TIE)
    }
}

/// Triangulates the polygon `p[0..m]` (edge j = p[j] → p[j+1], closing edge p[m−1] → p[0])
/// without new vertices. `outer[j]` is the unit normal of the old face across edge j
/// (oriented like the polygon's triangles); `diagonal_ok(i, k)` says whether the diagonal
/// between polygon vertices i and k may be used. Returns triangles of polygon indices, each
/// (i, j, k) with i < j < k, or `None` if every triangulation has a degenerate triangle or a
/// forbidden diagonal.
fn triangulate(
    p: &[V3],
    outer: &[V3],
    diagonal_ok: impl Fn(usize, usize) -> bool,
) -> Option<Vec<[usize; 3]>> {
    let m = p.len();
    if m < 3 {
        return None;
    }
    let at = |i: usize, k: usize| i * m + k;
    let mut w = vec![INFEASIBLE; m * m];
    let mut apex = vec![usize::MAX; m * m];
    let mut tri_n = vec![[0.0f64; 3]; m * m];
    for i in 0..m - 1 {
        w[at(i, i + 1)] = Cost {
            angle: 0.0,
            area: 0.0,
        };
    }
    for len in 2..m {
        for i in 0..m - len {
            let k = i + len;
            let closing = i == 0 && k == m - 1;
            if !closing && !diagonal_ok(i, k) {
                continue;
            }
            let mut best = INFEASIBLE;
            let mut best_j = usize::MAX;
            let mut best_n = [0.0; 3];
            for j in i + 1..k {
                let (wl, wr) = (w[at(i, j)], w[at(j, k)]);
                if !wl.angle.is_finite() || !wr.angle.is_finite() {
                    continue;
                }
                if !proper(p[i], p[j], p[k]) {
                    continue;
                }
                let nrm = normal(p[i], p[j], p[k]);
                let nu = unit_or_zero(nrm);
                let left = if j == i + 1 {
                    outer[i]
                } else {
                    tri_n[at(i, j)]
                };
                let right = if k == j + 1 {
                    outer[j]
                } else {
                    tri_n[at(j, k)]
                };
                let mut a = angle(nu, left).max(angle(nu, right));
                if closing {
                    a = a.max(angle(nu, outer[m - 1]));
                }
                let c = Cost {
                    angle: a.max(wl.angle).max(wr.angle),
                    area: wl.area + wr.area + 0.5 * norm(nrm),
                };
                if better(c, best) {
                    best = c;
                    best_j = j;
                    best_n = nu;
                }
            }
            w[at(i, k)] = best;
            apex[at(i, k)] = best_j;
            tri_n[at(i, k)] = best_n;
        }
    }
    if !w[at(0, m - 1)].angle.is_finite() {
        return None;
    }
    let mut tris = Vec::with_capacity(m - 2);
    let mut stack = vec![(0usize, m - 1)];
    while let Some((i, k)) = stack.pop() {
        if k - i < 2 {
            continue;
        }
        let j = apex[at(i, k)];
        tris.push([i, j, k]);
        stack.push((i, j));
        stack.push((j, k));
    }
    tris.sort_unstable();
    Some(tris)
}

// ---------------------------------------------------------------------------------------
// The patch: refinement and relaxation on local vertex indices (0..m the polygon, then
// the new vertices).

struct Patch<'a> {
    pos: Vec<V3>,
    sigma: Vec<f64>,
    faces: Vec<[usize; 3]>,
    /// Directed edge → face holding it.
    edge_face: HashMap<(usize, usize), usize>,
    /// Polygon size: local indices below `m` are loop vertices.
    m: usize,
    /// Whether two loop vertices (local) are joined by an original edge.
    orig_edge: &'a dyn Fn(usize, usize) -> bool,
    /// For each loop vertex, the local indices of the same vertex (a loop that passes a
    /// vertex twice holds it twice).
    copies: Vec<Vec<usize>>,
    /// The surface the patch is refined on (module doc, step 4), if any.
    surface: Option<&'a Implicit>,
    /// Set when a split found no point of `surface` within reach (the refinement stops).
    off_surface: bool,
}

impl Patch<'_> {
    fn edges(t: [usize; 3]) -> [(usize, usize); 3] {
        [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
    }

    fn push_face(&mut self, t: [usize; 3]) {
        let f = self.faces.len();
        self.faces.push(t);
        for e in Self::edges(t) {
            self.edge_face.insert(e, f);
        }
    }

    fn set_face(&mut self, f: usize, t: [usize; 3]) {
        for e in Self::edges(self.faces[f]) {
            if self.edge_face.get(&e) == Some(&f) {
                self.edge_face.remove(&e);
            }
        }
        self.faces[f] = t;
        for e in Self::edges(t) {
            self.edge_face.insert(e, f);
        }
    }

    /// Whether a–b is an edge already (of the patch or the mesh) or joins a vertex to itself.
    fn has_edge(&self, a: usize, b: usize) -> bool {
        let (sa, sb) = ([a], [b]);
        let ca: &[usize] = if a < self.m { &self.copies[a] } else { &sa };
        let cb: &[usize] = if b < self.m { &self.copies[b] } else { &sb };
        ca.iter().any(|&x| {
            cb.iter().any(|&y| {
                x == y
                    || self.edge_face.contains_key(&(x, y))
                    || self.edge_face.contains_key(&(y, x))
            })
        }) || (a < self.m && b < self.m && (self.orig_edge)(a, b))
    }

    /// Splits face `f` at its centroid if Liepa's density rule asks for it.
    fn maybe_split(&mut self, f: usize) -> bool {
        let [a, b, c] = self.faces[f];
        let (pa, pb, pc) = (self.pos[a], self.pos[b], self.pos[c]);
        let mut cen = scale(add(add(pa, pb), pc), 1.0 / 3.0);
        let sc = (self.sigma[a] + self.sigma[b] + self.sigma[c]) / 3.0;
        let wants = [a, b, c].iter().all(|&v| {
            let d = DENSITY * norm(sub(cen, self.pos[v]));
            d > sc && d > self.sigma[v]
        });
        if !wants {
            return false;
        }
        if let Some(s) = self.surface {
            // The new vertex goes onto the surface along the triangle's normal, so the three
            // new faces keep its orientation.
            match s.ray_hit(
                cen,
                unit_or_zero(normal(pa, pb, pc)),
                RAY_REACH * longest_sq(pa, pb, pc).sqrt(),
            ) {
                Some(q) => cen = q,
                None => self.off_surface = true,
            }
        }
        if !proper(pa, pb, cen) || !proper(pb, pc, cen) || !proper(pc, pa, cen) {
            return false;
        }
        let d = self.pos.len();
        self.pos.push(cen);
        self.sigma.push(sc);
        self.set_face(f, [a, b, d]);
        self.push_face([b, c, d]);
        self.push_face([c, a, d]);
        for (x, y) in [(a, b), (b, c), (c, a)] {
            self.relax(x, y);
        }
        true
    }

    /// Flips the interior edge a–b if the opposite vertex of one side lies inside the
    /// circumsphere of the other side's triangle and the flip is admissible.
    fn relax(&mut self, a: usize, b: usize) -> bool {
        let (Some(&f1), Some(&f2)) = (self.edge_face.get(&(a, b)), self.edge_face.get(&(b, a)))
        else {
            return false;
        };
        let c = after_usize(&self.faces[f1], b);
        let d = after_usize(&self.faces[f2], a);
        if c == d || self.has_edge(c, d) {
            return false;
        }
        let [pa, pb, pc, pd] = [a, b, c, d].map(|v| self.pos[v]);
        let inside = |x: V3, y: V3, z: V3, q: V3| match circumsphere(x, y, z) {
            Some((cc, r)) => norm(sub(q, cc)) < r * (1.0 - 1e-9),
            None => false,
        };
        if !inside(pa, pb, pc, pd) && !inside(pb, pa, pd, pc) {
            return false;
        }
        // f1 = (a, b, c), f2 = (b, a, d) become (c, a, d) and (d, b, c).
        let up = add(
            unit_or_zero(normal(pa, pb, pc)),
            unit_or_zero(normal(pb, pa, pd)),
        );
        let (n1, n2) = (normal(pc, pa, pd), normal(pd, pb, pc));
        if dot(n1, up) <= 0.0 || dot(n2, up) <= 0.0 || !proper(pc, pa, pd) || !proper(pd, pb, pc) {
            return false;
        }
        // On a surface, the circumsphere test would also flip an edge that follows the
        // surface to one that cuts through it (across a thin limb): the new diagonal's
        // midpoint may not lie farther from the surface, beyond 1% of the edge. Checked
        // last: each distance is a sum over the fit's nodes.
        if let Some(s) = self.surface {
            let mid = |x: V3, y: V3| scale(add(x, y), 0.5);
            let slack = FLIP_SLACK * norm(sub(pa, pb));
            if s.distance(mid(pc, pd)) > s.distance(mid(pa, pb)) + slack {
                return false;
            }
        }
        self.set_face(f1, [c, a, d]);
        self.set_face(f2, [d, b, c]);
        true
    }

    fn relax_all(&mut self) {
        for _ in 0..MAX_RELAX_PASSES {
            let mut any = false;
            for f in 0..self.faces.len() {
                for e in 0..3 {
                    let t = self.faces[f];
                    let (a, b) = (t[e], t[(e + 1) % 3]);
                    if a < b && self.relax(a, b) {
                        any = true;
                    }
                }
            }
            if !any {
                break;
            }
        }
    }

    /// Liepa's refinement: centroid splits with relaxation until the density rule holds,
    /// at most `cap` vertices in all.
    fn refine(&mut self, cap: usize) {
        for _ in 0..MAX_REFINE_PASSES {
            let mut any = false;
            for f in 0..self.faces.len() {
                if self.pos.len() >= cap || self.off_surface {
                    return;
                }
                any |= self.maybe_split(f);
            }
            if !any {
                break;
            }
            self.relax_all();
        }
    }
}

fn after_usize(f: &[usize; 3], v: usize) -> usize {
    if f[0] == v {
        f[1]
    } else if f[1] == v {
        f[2]
    } else {
        f[0]
    }
}

/// Centre and radius of the smallest sphere through a, b, c (centre in their plane).
fn circumsphere(a: V3, b: V3, c: V3) -> Option<(V3, f64)> {
    let (ab, ac) = (sub(b, a), sub(c, a));
    let n = cross(ab, ac);
    let nn = dot(n, n);
    if nn <= 0.0 {
        return None;
    }
    let t = add(
        scale(cross(n, ab), dot(ac, ac)),
        scale(cross(ac, n), dot(ab, ab)),
    );
    let off = scale(t, 0.5 / nn);
    Some((add(a, off), norm(off)))
}

// ---------------------------------------------------------------------------------------
// Fairing.

/// One row of the fairing energy: vertex key, (neighbour key, weight) pairs, row weight.
type Row = (usize, Vec<(usize, f64)>, f64);

/// Positions of the new vertices (local ≥ m) minimising Σ_r ρ_r |L_r x|² over the new and
/// the loop vertices r (module doc, step 5), with the cotangent weights and masses of the
/// geometry `pos` (patch) and `mesh` (the old faces at the loop). `global[j]` is the global
/// id of loop vertex j. Returns `None` if the system cannot be factorised or the solution is
/// not finite.
fn fair(
    pos: &[V3],
    faces: &[[usize; 3]],
    m: usize,
    mesh: &Mesh,
    topo: &Topology,
    global: &[u32],
) -> Option<Vec<V3>> {
    let total = pos.len();
    let nfree = total - m;
    if nfree == 0 {
        return Some(pos.to_vec());
    }
    // Key of a vertex in the combined mesh: loop and outside vertices by global id, new
    // ones after every original index.
    let nv = mesh.vertices.len();
    let key = |local: usize| -> usize {
        if local < m {
            global[local] as usize
        } else {
            nv + (local - m)
        }
    };
    let pos_of = |k: usize| -> V3 {
        if k < nv {
            mesh.vertices[k]
        } else {
            pos[m + (k - nv)]
        }
    };
    // Rows r (new and loop vertices): L_r x = Σ_j w_rj (x_j − x_r), energy weight ρ_r.
    let rows: Vec<Row> = {
        // Faces around the rows: the patch, and the old faces at the loop vertices.
        let mut tris: Vec<[usize; 3]> = faces.iter().map(|t| t.map(key)).collect();
        let mut old: Vec<usize> = global
            .iter()
            .flat_map(|&v| topo.directed_from(v).iter().map(|h| h.face))
            .collect();
        old.sort_unstable();
        old.dedup();
        tris.extend(old.iter().map(|&f| mesh.faces[f].map(|k| k as usize)));
        let mut w: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
        let mut mass: std::collections::BTreeMap<usize, f64> = Default::default();
        for t in &tris {
            let p = t.map(pos_of);
            let area2 = norm(normal(p[0], p[1], p[2]));
            for c in 0..3 {
                let (i, j) = ((c + 1) % 3, (c + 2) % 3);
                let (u, v) = (sub(p[i], p[c]), sub(p[j], p[c]));
                let cot = if area2 > 0.0 { dot(u, v) / area2 } else { 0.0 };
                let e = (t[i].min(t[j]), t[i].max(t[j]));
                *w.entry(e).or_default() += 0.5 * cot;
                *mass.entry(t[c]).or_default() += area2 / 6.0;
            }
        }
        let mut nb: std::collections::BTreeMap<usize, Vec<(usize, f64)>> = Default::default();
        for (&(a, b), &x) in &w {
            let x = x.clamp(WEIGHT_MIN, WEIGHT_MAX);
            nb.entry(a).or_default().push((b, x));
            nb.entry(b).or_default().push((a, x));
        }
        (0..total)
            .map(|r| {
                let k = key(r);
                let l = nb.remove(&k).unwrap_or_default();
                let a = mass.get(&k).copied().unwrap_or(0.0);
                (k, l, if a > 0.0 { 1.0 / a } else { 0.0 })
            })
            .collect()
    };
    // Normal equations N x = rhs, N = Σ_r ρ_r u_rᵀ u_r over the free columns of row r.
    let mut trip: Vec<(usize, usize, f64)> = Vec::new();
    let mut rhs = vec![0.0f64; 3 * nfree];
    let mut free_coef: Vec<(usize, f64)> = Vec::new();
    for (r, l, rho) in &rows {
        if l.is_empty() {
            continue;
        }
        free_coef.clear();
        let mut fixed = [0.0f64; 3];
        let mut term = |k: usize, c: f64, free_coef: &mut Vec<(usize, f64)>| {
            if k >= nv {
                free_coef.push((k - nv, c));
            } else {
                fixed = add(fixed, scale(mesh.vertices[k], c));
            }
        };
        let wsum: f64 = l.iter().map(|x| x.1).sum();
        term(*r, -wsum, &mut free_coef);
        for &(k, wk) in l {
            term(k, wk, &mut free_coef);
        }
        let sr = rho.sqrt();
        for c in free_coef.iter_mut() {
            c.1 *= sr;
        }
        fixed = scale(fixed, sr);
        for &(i, ci) in &free_coef {
            for d in 0..3 {
                rhs[d * nfree + i] -= ci * fixed[d];
            }
            for &(j, cj) in &free_coef {
                if i >= j {
                    trip.push((j, i, ci * cj));
                }
            }
        }
    }
    // Lower-triangular CSC (column j, rows i ≥ j ascending), duplicates summed in order.
    trip.sort_by_key(|&(j, i, _)| (j, i));
    let mut colptr = vec![0usize; nfree + 1];
    let mut rowidx = Vec::with_capacity(trip.len());
    let mut vals: Vec<f64> = Vec::with_capacity(trip.len());
    let mut last: Option<(usize, usize)> = None;
    for &(j, i, v) in &trip {
        if last == Some((j, i)) {
            *vals.last_mut()? += v;
        } else {
            rowidx.push(i);
            vals.push(v);
            colptr[j + 1] += 1;
            last = Some((j, i));
        }
    }
    for j in 0..nfree {
        colptr[j + 1] += colptr[j];
    }
    let structure = SymbolicSparseColMatRef::new_checked(nfree, nfree, &colptr, None, &rowidx);
    let symbolic = factorize_symbolic_cholesky(
        structure,
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        },
    )
    .ok()?;
    let mut lvals = vec![0.0f64; symbolic.len_val()];
    let mut mem = MemBuffer::try_new(
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
    )
    .ok()?;
    symbolic
        .factorize_numeric_llt(
            &mut lvals,
            SparseColMatRef::new(structure, &vals),
            Side::Lower,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .ok()?;
    let mut smem = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(3, Par::Seq)).ok()?;
    LltRef::<usize, f64>::new(&symbolic, &lvals).solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut rhs, nfree, 3),
        Par::Seq,
        MemStack::new(&mut smem),
    );
    let mut pos = pos.to_vec();
    for i in 0..nfree {
        let p = [rhs[i], rhs[nfree + i], rhs[2 * nfree + i]];
        if !p.iter().all(|x| x.is_finite()) {
            return None;
        }
        pos[m + i] = p;
    }
    Some(pos)
}

// ---------------------------------------------------------------------------------------
// Driver.

/// Closes the boundary loops of `mesh` with at most `max_edges` edges (module doc: Liepa's
/// triangulation, refinement on a fitted implicit surface or bi-Laplacian fairing). The
/// result keeps every original vertex and face, with the same indices and order, and
/// appends the new vertices and faces loop by loop. Never panics; faces with an
/// out-of-range or repeated index are kept but ignored for the topology, and loops that
/// cannot be filled cleanly are left as they are and counted in the report.
pub fn fill_holes(mesh: &Mesh, max_edges: usize) -> (Mesh, HoleReport) {
    fill_holes_with(mesh, max_edges, true)
}

/// [`fill_holes`], with the surface fit (steps 4 and 6) or without it (fairing only).
fn fill_holes_with(mesh: &Mesh, max_edges: usize, surface_fit: bool) -> (Mesh, HoleReport) {
    let max_edges = max_edges.min(MAX_EDGES_LIMIT);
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

    let mut out = mesh.clone();
    for lp in loops {
        let m = lp.verts.len();
        if m > max_edges {
            report.open.push(m);
            continue;
        }
        match fill_loop(mesh, &topo, lp, out.vertices.len(), min_area, surface_fit) {
            Some(Filled {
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
            None => report.skipped.push(m),
        }
    }
    (out, report)
}

struct Filled {
    vertices: Vec<V3>,
    faces: Vec<[u32; 3]>,
    reoriented: bool,
    on_surface: bool,
}

/// Fills one loop; new vertices are numbered from `first_new`.
fn fill_loop(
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

/// Whether every face with a new vertex (local index ≥ m) has its normal within
/// [`FACING_MIN`] (cosine) of the surface normal at its centroid. Faces of loop vertices
/// only are left out: they are fixed by the loop, whose zigzag along a jagged cut makes
/// small ears at any angle, whichever way the patch is shaped.
fn faces_surface(s: &Implicit, pos: &[V3], faces: &[[usize; 3]], m: usize) -> bool {
    faces.iter().filter(|t| t.iter().any(|&v| v >= m)).all(|t| {
        let [a, b, c] = t.map(|v| pos[v]);
        let cen = scale(add(add(a, b), c), 1.0 / 3.0);
        s.normal(cen)
            .is_some_and(|g| dot(unit_or_zero(normal(a, b, c)), g) > FACING_MIN)
    })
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

/// The implicit surface (module doc, step 4) through the loop vertices and the original
/// vertices reached from them by edges within `reach` of `centre`, with area-weighted
/// vertex normals of the original faces and off-surface distance a quarter of the mean
/// edge length `sigma` at the loop. Deterministic: vertices in breadth-first order from the
/// loop, evenly strided down to [`FIT_LOOP_POINTS`] + [`FIT_RING_POINTS`].
fn fit_surface(
    mesh: &Mesh,
    topo: &Topology,
    poly: &[u32],
    centre: V3,
    reach: f64,
    sigma: &[f64],
) -> Option<Implicit> {
    let mut seen: std::collections::HashSet<u32> = poly.iter().copied().collect();
    let mut ring: Vec<u32> = Vec::new();
    let mut queue: std::collections::VecDeque<u32> = poly.iter().copied().collect();
    let mut looped: Vec<u32> = Vec::new();
    for &v in poly {
        if !looped.contains(&v) {
            looped.push(v);
        }
    }
    while let Some(v) = queue.pop_front() {
        for &u in topo.neighbours(v) {
            if norm(sub(mesh.vertices[u as usize], centre)) <= reach && seen.insert(u) {
                ring.push(u);
                queue.push_back(u);
            }
        }
    }
    let strided = |v: &[u32], most: usize| -> Vec<u32> {
        let step = v.len().div_ceil(most).max(1);
        v.iter().step_by(step).copied().collect()
    };
    let mut pts = strided(&looped, FIT_LOOP_POINTS);
    pts.extend(strided(&ring, FIT_RING_POINTS));
    let normals: Vec<V3> = pts
        .iter()
        .map(|&v| {
            let n = topo.directed_from(v).iter().fold([0.0; 3], |acc, h| {
                let [a, b, c] = mesh.faces[h.face].map(|k| mesh.vertices[k as usize]);
                add(acc, normal(a, b, c))
            });
            unit_or_zero(n)
        })
        .collect();
    if normals.iter().any(|n| norm(*n) == 0.0) {
        return None;
    }
    let points: Vec<V3> = pts.iter().map(|&v| mesh.vertices[v as usize]).collect();
    let eps = 0.25 * sigma.iter().sum::<f64>() / sigma.len().max(1) as f64;
    Implicit::fit(&points, &normals, eps)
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
mod tests {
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

    /// V − E + F over the vertices faces use.
    fn euler(m: &Mesh) -> i64 {
        let mut used: Vec<u32> = m.faces.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        let mut e: Vec<(u32, u32)> = m
            .faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        e.sort_unstable();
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
            let (out, report) = fill_holes(&holed, DEFAULT_MAX_EDGES);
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
            let (faired, _) = fill_holes_with(&holed, DEFAULT_MAX_EDGES, false);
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
        // The same loop under a larger limit is filled.
        let (out, report) = fill_holes(&holed, m);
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
        let (out, report) = fill_holes_with(&holed, 200, false);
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
            let (out, report) = fill_holes(&holed, 300);
            assert_eq!((report.filled.len(), report.on_surface), (1, 1), "{report}");
            assert!(closed_and_oriented(&out));
            let max = worst(&out, holed.vertices.len());
            let (a0, a1) = (surface_area(&icosphere(4)), surface_area(&out));
            assert!(max < tol, "cap at {h}: radius deviation {max}");
            assert!((a1 - a0).abs() / a0 < tol, "cap at {h}: area {a1} vs {a0}");
            let (faired, report) = fill_holes_with(&holed, 300, false);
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
        let holed = sphere_with_cap(3, 0.6);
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
        let mut e: Vec<(u32, u32)> = m
            .faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        e.sort_unstable();
        e.chunk_by(|a, b| a == b).filter(|r| r.len() == 1).count()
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
            let mut e: Vec<(u32, u32)> = out
                .faces
                .iter()
                .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect();
            e.sort_unstable();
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
}

//! The robust ("tufted") Laplacian of Sharp & Crane, "A Laplacian for Nonmanifold Triangle
//! Meshes" (SGP 2020), as computed by geometry-central's `buildTuftedLaplacian` and the PyPI
//! package `robust-laplacian` (`mesh_laplacian(verts, faces, mollify_factor)`).
use super::laplacian::assemble_from;
use super::{Laplacian, SpectralError};
use crate::mesh::Mesh;
use crate::vec3::{cross, dot, norm, sub, unit_recip};
use rayon::prelude::*;
use std::collections::VecDeque;

/// Default relative mollification factor of [`robust_laplacian`] (the paper's and
/// `robust-laplacian`'s default): δ is computed with ε = 1e-5 · (mean edge length).
pub const DEFAULT_MOLLIFY_FACTOR: f64 = 1e-5;

/// An edge is flipped while its cotangent weight (cot α + cot β)/2 is below −1e-6
/// (geometry-central's `flipToDelaunay` default `delaunayEPS`).
const DELAUNAY_EPS: f64 = 1e-6;

/// Safety cap on Delaunay flips: this many per edge of the tufted cover (plus a constant).
/// Flipping provably terminates; real meshes need far fewer than one flip per edge.
const FLIPS_PER_EDGE: usize = 100;

/// Builds the robust Laplacian of `mesh` (Sharp & Crane 2020): the cotangent Laplacian of the
/// intrinsic Delaunay triangulation of the mesh's *tufted cover*, halved. The result has the
/// same conventions as [`super::cotangent_laplacian`] (0-based indices; stiffness A positive
/// semi-definite, symmetric with both triangles stored, rows summing to zero, diagonal always
/// stored; lumped mass vector) and matches `robust_laplacian.mesh_laplacian(verts, faces,
/// mollify_factor)` (whose `L` is A and whose `M` is `diag(mass)`) entry by entry up to
/// rounding.
///
/// The steps, with ℓ_ij the intrinsic length of edge ij:
///
/// 1. **Lengths.** ℓ_ij = ‖p_j − p_i‖ for every distinct vertex pair that is an edge of some
///    face.
/// 2. **Intrinsic mollification** (paper §4.5): with ε = `mollify_factor` · (mean of ℓ over the
///    distinct edges), δ = max(0, max over every face corner of (ε − ℓ_a − ℓ_b + ℓ_c)), where ℓ_c
///    is the edge opposite the corner and ℓ_a, ℓ_b the two others; then ℓ ← ℓ + δ on every
///    edge. Afterwards every triangle satisfies the triangle inequality with margin ≥ ε, so even
///    a zero-area input face gets finite cotangents. A `mollify_factor` of 0 skips this step.
/// 3. **Tufted cover** (paper §4.1–4.3): every face gets two copies (sheets) of opposite
///    orientation. Around each input edge e = (t → h) (t the tail of the edge's first
///    occurrence in face order), the incident faces are sorted radially: with a right-handed
///    orthonormal frame (b_x, b_y, ê) of the edge direction ê, face (t, h, o) gets the angle
///    atan2(b_y·u, b_x·u) of u = (p_o − p_t)/‖p_o − p_t‖, and faces are taken in *decreasing*
///    angle (ties by face index), cyclically. Between each pair of radially consecutive faces
///    (f_i, f_{i+1}) the sheet of f_i facing f_{i+1} (the one whose edge runs against ê) is glued
///    to the sheet of f_{i+1} facing f_i (the one whose edge runs along ê): every wedge of the
///    edge's star is closed. A boundary edge (one face) glues the face's front to its back; a
///    manifold edge glues the two faces on both sides. The cover is a closed, oriented
///    manifold triangulation (with the input's vertices; non-manifold vertices stay single
///    vertices), independent of the input's face orientations.
/// 4. **Intrinsic Delaunay** (paper §4.4, Fisher et al. 2007): edges are flipped (a FIFO queue
///    of edges, initially all of them; after a flip the four edges of the quad are re-queued)
///    while (cot α + cot β)/2 < −10⁻⁶, α, β the angles opposite the edge; the new length is the
///    diagonal of the two triangles laid out in the plane. An edge with the same triangle on
///    both sides (a vertex of degree one) and a flip that would give a non-finite length are
///    skipped, as in geometry-central; self-edges are allowed. At most 100 flips per cover
///    edge (+10⁴) are done, then [`SpectralError::DelaunayFlipLimit`] is returned.
/// 5. **Operators.** With triangle areas from Heron's formula
///    A_T = √max(0, s(s−a)(s−b)(s−c)), s = (a+b+c)/2, and cot θ_k = (a² + b² − c²)/(4A_T) at
///    the corner opposite c (law of cosines / Heron), each cover edge ij has weight
///    w_ij = (cot α_ij + cot β_ij)/2 (paper eq. 1). Since the cover counts every face twice:
///    - A_ij = −½ Σ_{cover edges ij} w_ij for i ≠ j (self-edges drop out),
///    - A_ii = −Σ_{j≠i} A_ij,
///    - mass_i = ½ Σ_{cover triangles T ∋ i} A_T / 3 (barycentric lumped mass, a triangle with
///      i at two corners counting twice).
///
///    On a Delaunay manifold mesh (no flips, δ = 0 when no triangle is within ε of degenerate)
///    both sheets are copies of the mesh and A, mass equal [`super::cotangent_laplacian`]'s.
///
/// Everything is deterministic (sorting, no hash maps) and O(F log F + flips).
///
/// Errors: no vertices, a non-finite coordinate, a face index out of range, a face with a
/// repeated vertex index, a `mollify_factor` that is negative or not finite, a vertex in no
/// face, the flip cap, a lumped mass that is zero (only possible without mollification) or a
/// non-finite entry (e.g. a zero-area face with `mollify_factor` = 0).
pub fn robust_laplacian(mesh: &Mesh, mollify_factor: f64) -> Result<Laplacian, SpectralError> {
    let n = mesh.vertices.len();
    if n == 0 {
        return Err(SpectralError::EmptyMesh);
    }
    if let Some(vertex) = mesh
        .vertices
        .iter()
        .position(|p| !p.iter().all(|x| x.is_finite()))
    {
        return Err(SpectralError::NonFiniteVertex { vertex });
    }
    if !(mollify_factor.is_finite() && mollify_factor >= 0.0) {
        return Err(SpectralError::InvalidParams(format!(
            "the mollify factor must be finite and non-negative, got {mollify_factor}"
        )));
    }
    let nf = mesh.faces.len();
    if !cover_fits_u32(nf) {
        return Err(SpectralError::TooManyFaces {
            faces: nf,
            max: MAX_COVER_FACES,
        });
    }
    let mut faces = Vec::with_capacity(nf);
    let mut referenced = vec![false; n];
    for (face, f) in mesh.faces.iter().enumerate() {
        let idx = f.map(|v| v as usize);
        if let Some(&index) = idx.iter().find(|&&v| v >= n) {
            return Err(SpectralError::FaceIndexOutOfRange { face, index, n });
        }
        if idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
            return Err(SpectralError::DegenerateTriangle {
                face,
                vertices: idx,
            });
        }
        for &v in &idx {
            referenced[v] = true;
        }
        faces.push(idx);
    }
    if let Some(vertex) = referenced.iter().position(|&r| !r) {
        return Err(SpectralError::IsolatedVertex { vertex });
    }

    let mut cover = TuftedCover::build(&mesh.vertices, &faces, mollify_factor, Radial::Geometric);
    let cap = FLIPS_PER_EDGE * cover.len.len() + 10_000;
    cover.flip_to_delaunay(cap)?;
    cover.assemble(n)
}

/// Validated faces as `usize` triples (tests build covers directly).
#[cfg(test)]
fn checked_faces(mesh: &Mesh) -> Vec<[usize; 3]> {
    mesh.faces.iter().map(|f| f.map(|v| v as usize)).collect()
}

/// How faces are ordered around an edge for gluing: the right way, and (tests only) two
/// others.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Radial {
    /// Decreasing angle in the frame of the edge's first-occurrence direction.
    Geometric,
    /// Increasing angle on every edge: the same cover with all sheets swapped.
    #[cfg(test)]
    Reversed,
    /// A plausible bug: the frame from the smaller to the larger vertex index while the
    /// sheets are named by the first-occurrence direction (order reversed on some edges).
    #[cfg(test)]
    IndexFrame,
}

/// The tufted cover as a closed oriented halfedge mesh with intrinsic edge lengths.
/// Cover face f < F is the front sheet of input face f, face F + f its back sheet; halfedge
/// 3f + k belongs to cover face f. For front face (v0, v1, v2), halfedge k runs v_k → v_{k+1};
/// its back-sheet copy 3(F+f) + k runs v_{k+1} → v_k. Edge and face bookkeeping (which
/// halfedge represents an edge or a face, the order of edges) follows geometry-central's, so
/// the arithmetic (and the flip order) is the same. Indices are `u32` (half the memory
/// traffic of the flips' random reads; [`robust_laplacian`] refuses covers they cannot
/// number).
struct TuftedCover {
    /// Next halfedge in the same face.
    next: Vec<u32>,
    /// Tail vertex.
    vert: Vec<u32>,
    /// The opposite halfedge (always in another sheet or face).
    twin: Vec<u32>,
    /// Edge index.
    edge: Vec<u32>,
    /// Face of each halfedge.
    face: Vec<u32>,
    /// Halfedge that starts each face (the order Heron's formula reads the lengths in).
    face_he: Vec<u32>,
    /// Representative halfedge of each edge.
    edge_he: Vec<u32>,
    /// Intrinsic edge lengths.
    len: Vec<f64>,
    /// Each face's Heron area from its current lengths (`face_area`): a flip changes only
    /// its own two faces' lengths, so it updates only theirs.
    area: Vec<f64>,
}

/// `usize` view of a cover index.
#[inline]
fn ix(i: u32) -> usize {
    i as usize
}

/// The most input faces whose tufted cover (6 halfedges per face, half as many edges) can
/// be numbered in `u32`, `u32::MAX` left free as a marker.
const MAX_COVER_FACES: usize = (u32::MAX as usize - 1) / 6;

/// Whether a mesh of `faces` triangles is within [`MAX_COVER_FACES`].
fn cover_fits_u32(faces: usize) -> bool {
    faces <= MAX_COVER_FACES
}

impl TuftedCover {
    fn build(
        positions: &[[f64; 3]],
        faces: &[[usize; 3]],
        mollify_factor: f64,
        radial_order: Radial,
    ) -> TuftedCover {
        #[cfg(not(test))]
        let _ = radial_order; // only the tests choose another order
        debug_assert!(cover_fits_u32(faces.len()) && positions.len() < u32::MAX as usize);
        let nf = faces.len();
        let nh = 3 * nf;
        let tail_of = |h: usize| faces[h / 3][h % 3];
        let tip_of = |h: usize| faces[h / 3][(h % 3 + 1) % 3];

        // Distinct edges, numbered by first occurrence (face order, then corner order); the
        // front halfedges of each edge in increasing halfedge order.
        // Sorted by (a, b, h), with distinct keys (h is), so any method gives this one
        // order: bucketed by a (counting), then each bucket's few entries sorted.
        let nv = positions.len();
        let mut first = vec![0u32; nv + 1];
        for f in faces {
            for k in 0..3 {
                first[f[k].min(f[(k + 1) % 3]) + 1] += 1;
            }
        }
        for v in 0..nv {
            first[v + 1] += first[v];
        }
        let mut keyed = vec![(0u32, 0u32, 0u32); nh];
        {
            let mut fill = first.clone();
            for h in 0..nh {
                let (a, b) = (tail_of(h), tip_of(h));
                let (lo, hi) = (a.min(b), a.max(b));
                keyed[ix(fill[lo])] = (lo as u32, hi as u32, h as u32);
                fill[lo] += 1;
            }
        }
        for v in 0..nv {
            keyed[ix(first[v])..ix(first[v + 1])].sort_unstable();
        }
        drop(first);
        // Each edge's first entry in `keyed`, at its first halfedge's index.
        let mut at = vec![u32::MAX; nh];
        let mut s = 0;
        while s < keyed.len() {
            let mut e = s + 1;
            while e < keyed.len() && keyed[e].0 == keyed[s].0 && keyed[e].1 == keyed[s].1 {
                e += 1;
            }
            at[ix(keyed[s].2)] = s as u32;
            s = e;
        }
        // The fronts of edge e: `fronts[front_start[e]..front_start[e + 1]]`, edges in order
        // of their first halfedge (distinct).
        let mut front_start: Vec<usize> = Vec::with_capacity(nh / 2 + 2);
        let mut fronts: Vec<u32> = Vec::with_capacity(nh);
        front_start.push(0);
        for &s in at.iter().filter(|&&s| s != u32::MAX) {
            let (a, b) = (keyed[ix(s)].0, keyed[ix(s)].1);
            fronts.extend(
                keyed[ix(s)..]
                    .iter()
                    .take_while(|k| k.0 == a && k.1 == b)
                    .map(|k| k.2),
            );
            front_start.push(fronts.len());
        }
        drop(at);
        drop(keyed);
        let n_orig_edges = front_start.len() - 1;
        let fronts_of = |e: usize| &fronts[front_start[e]..front_start[e + 1]];

        // Lengths from positions, along each edge's first halfedge.
        let mut len: Vec<f64> = (0..n_orig_edges)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|e| {
                let h = ix(fronts_of(e)[0]);
                norm(sub(positions[tip_of(h)], positions[tail_of(h)]))
            })
            .collect();
        let mut front_edge = vec![0u32; nh];
        for e in 0..n_orig_edges {
            for &h in fronts_of(e) {
                front_edge[ix(h)] = e as u32;
            }
        }

        // Intrinsic mollification.
        if mollify_factor > 0.0 {
            let mean = len.iter().sum::<f64>() / n_orig_edges as f64;
            let absolute = mean * mollify_factor;
            let mut delta = 0.0f64;
            for h in 0..nh {
                let base = h - h % 3;
                let la = len[ix(front_edge[h])];
                let lb = len[ix(front_edge[base + (h % 3 + 1) % 3])];
                let lc = len[ix(front_edge[base + (h % 3 + 2) % 3])];
                delta = delta.max(lc - la - lb + absolute);
            }
            for l in &mut len {
                *l += delta;
            }
        }
        drop(front_edge);

        // Halfedges of both sheets.
        let mut next = vec![0u32; 2 * nh];
        let mut vert = vec![0u32; 2 * nh];
        let mut face = vec![0u32; 2 * nh];
        for (t, f) in faces.iter().enumerate() {
            for k in 0..3 {
                let h = 3 * t + k;
                next[h] = (3 * t + (k + 1) % 3) as u32;
                vert[h] = f[k] as u32;
                face[h] = t as u32;
                let b = nh + h;
                next[b] = (nh + 3 * t + (k + 2) % 3) as u32;
                vert[b] = f[(k + 1) % 3] as u32;
                face[b] = (nf + t) as u32;
            }
        }
        let face_he: Vec<u32> = (0..2 * nf).map(|f| (3 * f) as u32).collect();

        // Each edge's fronts in radial order (decreasing angle), computed per edge on its own
        // (in parallel): the gluing below reads them in edge order.
        let radial_of = |e: usize, radial: &mut Vec<(f64, u32)>, out: &mut Vec<u32>| {
            let fr = fronts_of(e);
            let first = ix(fr[0]);
            if fr.len() == 1 {
                out.push(fr[0]);
                return;
            }
            let (t, h) = (tail_of(first), tip_of(first));
            #[cfg(test)]
            let (t, h) = if radial_order == Radial::IndexFrame {
                (t.min(h), t.max(h))
            } else {
                (t, h)
            };
            let p_tail = positions[t];
            let (bx, by) = tangent_basis(sub(positions[h], p_tail));
            radial.clear();
            for &x in fr {
                let x = ix(x);
                let opp = faces[x / 3][(x % 3 + 2) % 3];
                let u = unit_recip(sub(positions[opp], p_tail));
                radial.push((dot(by, u).atan2(dot(bx, u)), x as u32));
            }
            // Decreasing angle. Equal angles (copies of one triangle, as in the union of a
            // cloud's local triangulations) keep geometry-central's order: std::sort of so
            // few halfedges is an insertion sort, stable over the sibling cycle (the first
            // occurrence, then the later ones in decreasing order).
            let tie = |x: u32| if ix(x) == first { 0 } else { u32::MAX - x };
            radial.sort_by(|a, b| b.0.total_cmp(&a.0).then(tie(a.1).cmp(&tie(b.1))));
            #[cfg(test)]
            if radial_order == Radial::Reversed {
                radial.reverse();
            }
            out.extend(radial.iter().map(|r| r.1));
        };
        let chunks: Vec<Vec<u32>> = (0..n_orig_edges.div_ceil(PAR_MIN_LEN))
            .into_par_iter()
            .map(|c| {
                let edges = c * PAR_MIN_LEN..((c + 1) * PAR_MIN_LEN).min(n_orig_edges);
                let mut out = Vec::with_capacity(front_start[edges.end] - front_start[edges.start]);
                let mut radial = Vec::new();
                for e in edges {
                    radial_of(e, &mut radial, &mut out);
                }
                out
            })
            .collect();
        let sorted: Vec<u32> = chunks.concat();

        // Glue the sheets around every input edge.
        let mut twin = vec![u32::MAX; 2 * nh];
        let mut edge = vec![u32::MAX; 2 * nh];
        let mut edge_he = vec![u32::MAX; n_orig_edges];
        let mut cycle: Vec<usize> = Vec::new();
        for e in 0..n_orig_edges {
            let fr = fronts_of(e);
            let radial = &sorted[front_start[e]..front_start[e + 1]];
            let t = tail_of(ix(fr[0]));
            // A front halfedge runs along the edge's direction iff it starts at its tail; its
            // back copy runs the other way.
            let along = |x: usize| if tail_of(x) == t { x } else { x + nh };
            let against = |x: usize| if tail_of(x) == t { x + nh } else { x };

            // geometry-central's sibling cycle of the edge after the faces were doubled
            // (first occurrence, then the later ones in decreasing order, each followed by its
            // back copy); it decides which halfedge keeps representing the input edge.
            cycle.clear();
            cycle.push(ix(fr[0]));
            cycle.push(ix(fr[0]) + nh);
            for &x in fr[1..].iter().rev() {
                cycle.push(ix(x));
                cycle.push(ix(x) + nh);
            }
            let mut rep = ix(fr[0]);
            let k = radial.len();
            for i in 0..k {
                let a = against(ix(radial[i]));
                let b = along(ix(radial[(i + 1) % k]));
                twin[a] = b as u32;
                twin[b] = a as u32;
                let id = if cycle.len() <= 2 {
                    edge_he[e] = rep as u32;
                    e
                } else {
                    // Separate the pair onto a new edge; the input edge keeps the first
                    // remaining halfedge of its cycle, from its current representative on.
                    let start = cycle.iter().position(|&c| c == rep).unwrap_or(0);
                    rep = (0..cycle.len())
                        .map(|j| cycle[(start + j) % cycle.len()])
                        .find(|&c| c != a && c != b)
                        .unwrap_or(rep);
                    cycle.retain(|&c| c != a && c != b);
                    len.push(len[e]);
                    edge_he.push(a as u32);
                    len.len() - 1
                };
                edge[a] = id as u32;
                edge[b] = id as u32;
            }
        }

        let mut cover = TuftedCover {
            next,
            vert,
            twin,
            edge,
            face,
            face_he,
            edge_he,
            len,
            area: Vec::new(),
        };
        cover.area = (0..2 * nf)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|f| cover.face_area(f))
            .collect();
        cover
    }

    /// Heron's formula for cover face f, lengths read from its starting halfedge on.
    fn face_area(&self, f: usize) -> f64 {
        let h0 = ix(self.face_he[f]);
        let h1 = ix(self.next[h0]);
        let h2 = ix(self.next[h1]);
        triangle_area(
            self.len[ix(self.edge[h0])],
            self.len[ix(self.edge[h1])],
            self.len[ix(self.edge[h2])],
        )
    }

    /// Half the cotangent of the angle opposite halfedge h in its face.
    fn half_cot(&self, h: usize) -> f64 {
        let h1 = ix(self.next[h]);
        let h2 = ix(self.next[h1]);
        let lij = self.len[ix(self.edge[h])];
        let ljk = self.len[ix(self.edge[h1])];
        let lki = self.len[ix(self.edge[h2])];
        let cot = (-lij * lij + ljk * ljk + lki * lki) / (4.0 * self.area[ix(self.face[h])]);
        cot / 2.0
    }

    /// Length of the other diagonal of the quad around the edge of `ha1`, from a planar
    /// layout of its two triangles.
    fn flipped_length(&self, ha1: usize) -> f64 {
        let ha2 = ix(self.next[ha1]);
        let ha3 = ix(self.next[ha2]);
        let hb1 = ix(self.twin[ha1]);
        let hb2 = ix(self.next[hb1]);
        let hb3 = ix(self.next[hb2]);
        let l01 = self.len[ix(self.edge[ha2])];
        let l12 = self.len[ix(self.edge[ha3])];
        let l23 = self.len[ix(self.edge[hb2])];
        let l30 = self.len[ix(self.edge[hb3])];
        let l02 = self.len[ix(self.edge[ha1])];
        let p3 = [0.0, 0.0];
        let p0 = [l30, 0.0];
        let p2 = layout_triangle_vertex(p3, p0, l02, l23);
        let p1 = layout_triangle_vertex(p2, p0, l01, l12);
        norm2([p1[0] - p3[0], p1[1] - p3[1]])
    }

    /// Whether edge e fails the Delaunay test (reads only e's two faces and their edges'
    /// lengths). A NaN weight (a zero-area triangle without mollification) does not fail.
    fn fails_delaunay(&self, e: usize) -> bool {
        let ha1 = ix(self.edge_he[e]);
        let weight = self.half_cot(ha1) + self.half_cot(ix(self.twin[ha1]));
        weight < -DELAUNAY_EPS
    }

    /// Flips edge e if it is not Delaunay and can be flipped; true if it was.
    fn flip_if_not_delaunay(&mut self, e: usize) -> bool {
        if !self.fails_delaunay(e) {
            return false;
        }
        let ha1 = ix(self.edge_he[e]);
        let hb1 = ix(self.twin[ha1]);
        let new_len = self.flipped_length(ha1);
        if !new_len.is_finite() {
            return false;
        }
        // The same triangle on both sides: a vertex of degree one, no flip possible.
        if self.face[ha1] == self.face[hb1] {
            return false;
        }
        let ha2 = ix(self.next[ha1]);
        let ha3 = ix(self.next[ha2]);
        let hb2 = ix(self.next[hb1]);
        let hb3 = ix(self.next[hb2]);
        let (vc, vd) = (self.vert[ha3], self.vert[hb3]);
        let (fa, fb) = (ix(self.face[ha1]), ix(self.face[hb1]));
        self.face_he[fa] = ha1 as u32;
        self.face_he[fb] = hb1 as u32;
        self.next[ha1] = hb3 as u32;
        self.next[hb3] = ha2 as u32;
        self.next[ha2] = ha1 as u32;
        self.next[hb1] = ha3 as u32;
        self.next[ha3] = hb2 as u32;
        self.next[hb2] = hb1 as u32;
        self.vert[ha1] = vc;
        self.vert[hb1] = vd;
        self.face[ha3] = fb as u32;
        self.face[hb3] = fa as u32;
        self.len[e] = new_len;
        self.area[fa] = self.face_area(fa);
        self.area[fb] = self.face_area(fb);
        true
    }

    /// Flips to an intrinsic Delaunay triangulation; returns the number of flips, or an error
    /// once more than `cap` flips were needed.
    fn flip_to_delaunay(&mut self, cap: usize) -> Result<usize, SpectralError> {
        let ne = self.len.len();
        let mut queue: VecDeque<u32> = (0..ne as u32).collect();
        let mut in_queue = vec![true; ne];
        let mut flips = 0usize;
        // The test of every edge on the cover as built, in parallel: it stays the answer
        // (the same arithmetic on the same values) while no flip has touched either face
        // of the edge, so the queue skips those edges without testing them again.
        let fails: Vec<bool> = (0..ne)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|e| self.fails_delaunay(e))
            .collect();
        let mut touched = vec![false; self.face_he.len()];
        while let Some(e) = queue.pop_front() {
            let e = ix(e);
            in_queue[e] = false;
            let ha1 = ix(self.edge_he[e]);
            let (fa, fb) = (ix(self.face[ha1]), ix(self.face[ix(self.twin[ha1])]));
            if !fails[e] && !touched[fa] && !touched[fb] {
                continue;
            }
            if !self.flip_if_not_delaunay(e) {
                continue;
            }
            // A flip rewrites its two faces (they keep their ids) and e's length.
            touched[fa] = true;
            touched[fb] = true;
            flips += 1;
            if flips > cap {
                return Err(SpectralError::DelaunayFlipLimit {
                    flips: cap,
                    edges: ne,
                });
            }
            let he = ix(self.edge_he[e]);
            let hn = ix(self.next[he]);
            let ht = ix(self.twin[he]);
            let htn = ix(self.next[ht]);
            for h in [hn, ix(self.next[hn]), htn, ix(self.next[htn])] {
                let ne = self.edge[h];
                if !in_queue[ix(ne)] {
                    queue.push_back(ne);
                    in_queue[ix(ne)] = true;
                }
            }
        }
        Ok(flips)
    }

    /// Halved cotangent stiffness and lumped mass of the (flipped) cover.
    fn assemble(&self, n: usize) -> Result<Laplacian, SpectralError> {
        let ne = self.len.len();
        // Each edge's weight is computed on its own (in parallel); the sums over the
        // weights and the face areas run in edge and face order as before.
        let weights: Vec<(u32, u32, f64)> = (0..ne)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|e| {
                let he = ix(self.edge_he[e]);
                let tail = self.vert[he];
                let head = self.vert[ix(self.next[he])];
                // A self-edge adds w to the diagonal twice and −w twice (skipped below).
                if tail == head {
                    return (tail, head, 0.0);
                }
                let weight = self.half_cot(he) + self.half_cot(ix(self.twin[he]));
                (tail, head, -0.5 * weight)
            })
            .collect();
        // Each edge gives (column head, row tail) then (column tail, row head), in edge order.
        let triplets = || {
            weights
                .iter()
                .filter(|w| w.0 != w.1)
                .flat_map(|&(tail, head, w)| {
                    let (tail, head) = (ix(tail), ix(head));
                    [(head, tail, w), (tail, head, w)]
                })
        };
        let mut mass = vec![0.0f64; n];
        for (f, &a) in self.area.iter().enumerate() {
            let h0 = ix(self.face_he[f]);
            let h1 = ix(self.next[h0]);
            let h2 = ix(self.next[h1]);
            for h in [h0, h1, h2] {
                mass[ix(self.vert[h])] += a / 3.0;
            }
        }
        for m in &mut mass {
            *m *= 0.5;
        }

        // Duplicates (several cover edges between one vertex pair) are summed in edge order,
        // the same for (i, j) and (j, i), so A is bitwise symmetric.
        let lap = assemble_from(n, triplets, mass)?;
        if let Some(vertex) = lap.mass.iter().position(|&m| m <= 0.0) {
            return Err(SpectralError::ZeroMass { vertex });
        }
        Ok(lap)
    }
}

/// Fewest items per rayon task in the cover's parallel loops (each item's value is
/// computed on its own, so the split never changes a bit).
const PAR_MIN_LEN: usize = 4096;

/// Heron's formula, clamped at zero (NaN also gives zero).
fn triangle_area(a: f64, b: f64, c: f64) -> f64 {
    let s = (a + b + c) / 2.0;
    let arg = s * (s - a) * (s - b) * (s - c);
    arg.max(0.0).sqrt()
}

/// Position of C in the plane, left of A → B, from |BC| and |CA|.
fn layout_triangle_vertex(pa: [f64; 2], pb: [f64; 2], lbc: f64, lca: f64) -> [f64; 2] {
    let d = [pb[0] - pa[0], pb[1] - pa[1]];
    let lab = norm2(d);
    let area = triangle_area(lab, lbc, lca);
    let h = 2.0 * area / lab;
    let w = (lab * lab - lbc * lbc + lca * lca) / (2.0 * lab);
    let u = [d[0] / lab, d[1] / lab];
    let perp = [-u[1], u[0]];
    [
        pa[0] + w * u[0] + h * perp[0],
        pa[1] + w * u[1] + h * perp[1],
    ]
}

/// Right-handed orthonormal frame (b_x, b_y) with b_x × b_y = v/‖v‖.
fn tangent_basis(v: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let u = unit_recip(v);
    let test = if dot([1.0, 0.0, 0.0], u).abs() > 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let bx = unit_recip(cross(test, u));
    let by = unit_recip(cross(u, bx));
    (bx, by)
}

fn norm2(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

/// Sharp & Crane's point-cloud Laplacian (SGP 2020, §5.7), as
/// `robust_laplacian.point_cloud_laplacian(points, mollify_factor, n_neighbors)` computes it:
/// each point's star in its tangent-plane Delaunay triangulation of itself and its
/// `neighbours` nearest points ([`crate::cloud::local_stars`]), the union of all stars as one
/// polygon soup (a triangle the three stars agree on is in it three times), its
/// [`robust_laplacian`], divided by 3. A point in no triangle of any star is an error.
pub fn point_cloud_laplacian(
    points: &[[f64; 3]],
    neighbours: usize,
    mollify_factor: f64,
) -> Result<Laplacian, SpectralError> {
    let soup = cloud_soup(points, neighbours)?;
    Ok(third(robust_laplacian(&soup, mollify_factor)?))
}

/// The cotangent Laplacian ([`super::cotangent_laplacian`]) of the same union of local
/// triangulations as [`point_cloud_laplacian`], divided by 3: no tufted cover, no flips.
pub fn cloud_cotangent_laplacian(
    points: &[[f64; 3]],
    neighbours: usize,
) -> Result<Laplacian, SpectralError> {
    let soup = cloud_soup(points, neighbours)?;
    Ok(third(super::cotangent_laplacian(&soup)?))
}

/// The union of the points' stars as a polygon soup. The stars are computed on the points
/// in Z-order (`cloud::order`, memory locality) and mapped back: each is a function of its
/// point's neighbourhood alone, so the soup is the one of the caller's order.
fn cloud_soup(points: &[[f64; 3]], neighbours: usize) -> Result<Mesh, SpectralError> {
    // Before the reordering, so that an error names the caller's point.
    crate::cloud::check_finite(points)?;
    let order = crate::cloud::order::SpatialOrder::of(points);
    let local = order.gather(points);
    let nb = crate::cloud::k_nearest(&local, neighbours)?;
    let normals = crate::cloud::normals(&local, &nb);
    let stars = crate::cloud::local_stars(&local, &nb, &normals).relabelled(&order);
    // A point in no triangle at all is the operator's to report (no mass).
    if stars.tris.is_empty() {
        return Err(crate::cloud::CloudError::NoSurface.into());
    }
    Ok(crate::cloud::union_mesh(points, &stars))
}

/// Every triangle of a cloud's soup is in it once per corner that agrees on it.
fn third(mut lap: Laplacian) -> Laplacian {
    lap.stiffness.map_inplace(|&v| v / 3.0);
    for m in &mut lap.mass {
        *m /= 3.0;
    }
    lap
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::{grid_square, icosphere};
    use crate::spectral::cotangent_laplacian;
    use serde::Deserialize;

    /// Output of `bench/robust_reference.py` (robust-laplacian on small meshes).
    const REFERENCE: &str = include_str!("../../tests/data/robust/reference.json");

    /// Agreement with robust-laplacian: every entry of A and of the mass within
    /// `REF_TOL · max(1, max |entry|)` (absolute for matrices of order one, relative to the
    /// largest entry otherwise).
    const REF_TOL: f64 = 1e-10;

    #[derive(Deserialize)]
    struct Reference {
        package: String,
        cases: Vec<Case>,
    }

    #[derive(Deserialize)]
    struct Case {
        name: String,
        mollify_factor: f64,
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        #[serde(rename = "L_upper")]
        l_upper: Vec<(usize, usize, f64)>,
        #[serde(rename = "M")]
        m: Vec<f64>,
    }

    impl Case {
        fn mesh(&self) -> Mesh {
            Mesh {
                vertices: self.vertices.clone(),
                faces: self.faces.clone(),
            }
        }

        fn dense_l(&self) -> Vec<Vec<f64>> {
            let n = self.vertices.len();
            let mut d = vec![vec![0.0; n]; n];
            for &(i, j, v) in &self.l_upper {
                d[i][j] = v;
                d[j][i] = v;
            }
            d
        }
    }

    fn reference() -> Reference {
        serde_json::from_str(REFERENCE).expect("tests/data/robust/reference.json parses")
    }

    fn dense(lap: &Laplacian) -> Vec<Vec<f64>> {
        let n = lap.n();
        let mut d = vec![vec![0.0; n]; n];
        for (v, (r, c)) in lap.stiffness.iter() {
            d[r][c] += *v;
        }
        d
    }

    /// (max |ΔA|, max |A_ref|, max |Δmass|, max mass) against a case.
    fn deviation(lap: &Laplacian, case: &Case) -> (f64, f64, f64, f64) {
        let (a, r) = (dense(lap), case.dense_l());
        let mut dev = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for i in 0..r.len() {
            for j in 0..r.len() {
                dev.0 = dev.0.max((a[i][j] - r[i][j]).abs());
                dev.1 = dev.1.max(r[i][j].abs());
            }
            dev.2 = dev.2.max((lap.mass[i] - case.m[i]).abs());
            dev.3 = dev.3.max(case.m[i].abs());
        }
        dev
    }

    fn matches(dev: (f64, f64, f64, f64)) -> bool {
        dev.0 <= REF_TOL * dev.1.max(1.0) && dev.2 <= REF_TOL * dev.3.max(1.0)
    }

    /// The operator from a cover built with test switches.
    /// The operator with another radial order or without flips, and the number of flips.
    fn variant(case: &Case, radial: Radial, flip: bool) -> (Laplacian, usize) {
        let mesh = case.mesh();
        let faces = checked_faces(&mesh);
        let mut cover = TuftedCover::build(&mesh.vertices, &faces, case.mollify_factor, radial);
        let flips = if flip {
            cover.flip_to_delaunay(usize::MAX).unwrap()
        } else {
            0
        };
        (cover.assemble(mesh.vertices.len()).unwrap(), flips)
    }

    fn max_abs(d: &[Vec<f64>]) -> f64 {
        d.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    fn assert_close_dense(a: &Laplacian, b: &Laplacian, tol: f64, what: &str) {
        let (da, db) = (dense(a), dense(b));
        let scale = max_abs(&db).max(1.0);
        for i in 0..da.len() {
            for j in 0..da.len() {
                assert!(
                    (da[i][j] - db[i][j]).abs() <= tol * scale,
                    "{what}: A[{i}][{j}] {} vs {}",
                    da[i][j],
                    db[i][j]
                );
            }
            let ms = b.mass.iter().fold(0.0f64, |m, v| m.max(*v));
            assert!(
                (a.mass[i] - b.mass[i]).abs() <= tol * ms.max(1.0),
                "{what}: mass[{i}] {} vs {}",
                a.mass[i],
                b.mass[i]
            );
        }
    }

    #[test]
    fn robust_matches_robust_laplacian_reference() {
        let reference = reference();
        assert!(reference.package.starts_with("robust-laplacian"));
        assert!(reference.cases.len() >= 10);
        for case in &reference.cases {
            let lap = robust_laplacian(&case.mesh(), case.mollify_factor)
                .unwrap_or_else(|e| panic!("{}: {e}", case.name));
            let dev = deviation(&lap, case);
            eprintln!(
                "{:<22} max|dA| {:.2e} (max|A| {:.2e})  max|dM| {:.2e} (max M {:.2e})",
                case.name, dev.0, dev.1, dev.2, dev.3
            );
            assert!(matches(dev), "{}: deviation {dev:?}", case.name);
        }
    }

    /// The reference really checks the gluing order and the flips. Reversing the radial order
    /// on *every* edge gives the same cover with front and back swapped (the same operator);
    /// reversing it on some edges only (a frame from the smaller to the larger vertex index
    /// while the sheets are named by the edge's first direction) changes "fin", where a sheet
    /// region (the plane) touches several non-manifold edges and flips happen next to them (in
    /// "book" every page touches only the spine, so even that only relabels sheets; in "soup"
    /// the flips happen to avoid the affected edges); skipping the flips changes every case
    /// that flips.
    #[test]
    fn robust_reference_detects_wrong_gluing_and_missing_flips() {
        let reference = reference();
        let mut wrong = Vec::new();
        for case in &reference.cases {
            let (reversed, _) = variant(case, Radial::Reversed, true);
            let (index_frame, _) = variant(case, Radial::IndexFrame, true);
            let (unflipped, _) = variant(case, Radial::Geometric, false);
            let (_, flips) = variant(case, Radial::Geometric, true);
            let (r, i, u) = (
                deviation(&reversed, case),
                deviation(&index_frame, case),
                deviation(&unflipped, case),
            );
            eprintln!(
                "{:<22} {flips:>4} flips; max|dA| reversed {:.1e}, index frame {:.1e}, \
                 no flips {:.1e}",
                case.name, r.0, i.0, u.0
            );
            if !matches(r) {
                wrong.push(format!("{}: reversed order differs", case.name));
            }
            if case.name == "fin" && matches(i) {
                wrong.push(format!("{}: index frame not detected", case.name));
            }
            if flips > 0 && matches(u) {
                wrong.push(format!("{}: missing flips not detected", case.name));
            }
        }
        assert!(wrong.is_empty(), "{wrong:?}");
    }

    #[test]
    fn robust_equals_cotangent_laplacian_on_delaunay_icosphere() {
        for s in [1, 3] {
            let mesh = icosphere(s);
            // No flips and no mollification on this mesh.
            let mut cover = TuftedCover::build(
                &mesh.vertices,
                &checked_faces(&mesh),
                DEFAULT_MOLLIFY_FACTOR,
                Radial::Geometric,
            );
            let lengths = cover.len.clone();
            assert_eq!(cover.flip_to_delaunay(usize::MAX).unwrap(), 0);
            let plain = TuftedCover::build(
                &mesh.vertices,
                &checked_faces(&mesh),
                0.0,
                Radial::Geometric,
            );
            assert_eq!(lengths, plain.len, "mollification must be a no-op here");
            let robust = robust_laplacian(&mesh, DEFAULT_MOLLIFY_FACTOR).unwrap();
            let cotan = cotangent_laplacian(&mesh).unwrap();
            assert_close_dense(&robust, &cotan, 1e-12, "icosphere");
            assert_eq!(robust.stiffness.nnz(), cotan.stiffness.nnz());
        }
        // A regular grid (boundary, cocircular quads: no flip either way).
        let mesh = grid_square(6, 4);
        let robust = robust_laplacian(&mesh, DEFAULT_MOLLIFY_FACTOR).unwrap();
        let cotan = cotangent_laplacian(&mesh).unwrap();
        assert_close_dense(&robust, &cotan, 1e-12, "grid");
    }

    #[test]
    fn robust_structure_symmetric_rows_zero_off_diagonal_nonpositive() {
        for case in &reference().cases {
            let lap = robust_laplacian(&case.mesh(), case.mollify_factor).unwrap();
            let a = &lap.stiffness;
            assert!(a.is_csc());
            let d = dense(&lap);
            let scale = max_abs(&d);
            for (i, row) in d.iter().enumerate() {
                let sum: f64 = row.iter().sum();
                assert!(
                    sum.abs() <= 1e-12 * scale,
                    "{}: row {i} sums to {sum}",
                    case.name
                );
                for (j, &v) in row.iter().enumerate() {
                    assert_eq!(v.to_bits(), d[j][i].to_bits(), "{}: asymmetric", case.name);
                    // Intrinsic Delaunay: every cover edge weight is ≥ −1e-6, so the
                    // off-diagonal entries are ≤ 0 up to that tolerance.
                    if i != j {
                        assert!(v <= 1e-6, "{}: A[{i}][{j}] = {v}", case.name);
                    }
                }
                assert!(
                    a.get(i, i).is_some(),
                    "{}: diagonal {i} not stored",
                    case.name
                );
                assert!(lap.mass[i] > 0.0);
            }
            // Weakly diagonally dominant with a non-positive off-diagonal part: PSD, so
            // xᵀAx ≥ 0 (checked on a few vectors).
            for k in 0..4 {
                let x: Vec<f64> = (0..d.len())
                    .map(|i| ((i * 7 + k * 13) % 11) as f64 - 5.0)
                    .collect();
                let q: f64 = (0..d.len())
                    .map(|i| x[i] * (0..d.len()).map(|j| d[i][j] * x[j]).sum::<f64>())
                    .sum();
                assert!(q >= -1e-9 * scale, "{}: xᵀAx = {q}", case.name);
            }
        }
    }

    #[test]
    fn robust_cover_is_delaunay_after_flipping() {
        for case in &reference().cases {
            let mesh = case.mesh();
            let mut cover = TuftedCover::build(
                &mesh.vertices,
                &checked_faces(&mesh),
                case.mollify_factor,
                Radial::Geometric,
            );
            cover.flip_to_delaunay(usize::MAX).unwrap();
            for e in 0..cover.len.len() {
                let h = ix(cover.edge_he[e]);
                let t = ix(cover.twin[h]);
                assert_eq!(ix(cover.twin[t]), h);
                assert_eq!(ix(cover.edge[t]), e);
                if cover.face[h] == cover.face[t] {
                    continue; // cannot be flipped
                }
                let w = cover.half_cot(h) + cover.half_cot(t);
                assert!(w >= -DELAUNAY_EPS, "{}: edge {e} weight {w}", case.name);
            }
        }
    }

    /// A permutation of 0..n from a small LCG (deterministic, no rand dependency).
    fn permutation(n: usize, seed: u64) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        let mut s = seed;
        for i in (1..n).rev() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            p.swap(i, (s >> 33) as usize % (i + 1));
        }
        p
    }

    #[test]
    fn robust_invariant_to_vertex_and_face_order_and_orientation() {
        for case in &reference().cases {
            let mesh = case.mesh();
            let base = robust_laplacian(&mesh, case.mollify_factor).unwrap();
            let n = mesh.vertices.len();

            // new index of old vertex v: perm[v]; faces reordered and their corners rotated.
            let perm = permutation(n, 17);
            let mut vertices = vec![[0.0; 3]; n];
            for (v, &p) in perm.iter().enumerate() {
                vertices[p] = mesh.vertices[v];
            }
            let order = permutation(mesh.faces.len(), 5);
            let faces: Vec<[u32; 3]> = order
                .iter()
                .enumerate()
                .map(|(k, &t)| {
                    let f = mesh.faces[t].map(|v| perm[v as usize] as u32);
                    [f[k % 3], f[(k + 1) % 3], f[(k + 2) % 3]]
                })
                .collect();
            let moved = robust_laplacian(&Mesh { vertices, faces }, case.mollify_factor).unwrap();
            let (dm, db) = (dense(&moved), dense(&base));
            let scale = max_abs(&db).max(1.0);
            for i in 0..n {
                for j in 0..n {
                    let (x, y) = (dm[perm[i]][perm[j]], db[i][j]);
                    assert!((x - y).abs() <= 1e-11 * scale, "{}: reorder", case.name);
                }
                assert!((moved.mass[perm[i]] - base.mass[i]).abs() <= 1e-11 * scale);
            }

            // Reversing any subset of faces gives the same cover.
            for pick in [0usize, 1, 2] {
                let faces: Vec<[u32; 3]> = mesh
                    .faces
                    .iter()
                    .enumerate()
                    .map(|(t, f)| {
                        if pick == 0 || t % 3 == pick {
                            [f[0], f[2], f[1]]
                        } else {
                            *f
                        }
                    })
                    .collect();
                let flipped = Mesh {
                    vertices: mesh.vertices.clone(),
                    faces,
                };
                let lap = robust_laplacian(&flipped, case.mollify_factor).unwrap();
                assert_close_dense(&lap, &base, 1e-11, &case.name);
            }
        }
    }

    #[test]
    fn robust_handles_zero_area_faces_and_rejects_bad_input() {
        // Collinear triangle glued to a regular one: fine with mollification.
        let mesh = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        };
        let lap = robust_laplacian(&mesh, DEFAULT_MOLLIFY_FACTOR).unwrap();
        assert!(lap.mass.iter().all(|m| m.is_finite() && *m > 0.0));
        // Without mollification the collinear triangle's infinite cotangent makes its long
        // edge flip; either way no panic.
        if let Ok(lap) = robust_laplacian(&mesh, 0.0) {
            assert!(lap.mass.iter().all(|m| m.is_finite()));
        }

        let ok = icosphere(1);
        assert_eq!(
            robust_laplacian(
                &Mesh {
                    vertices: vec![],
                    faces: vec![]
                },
                1e-5
            )
            .unwrap_err(),
            SpectralError::EmptyMesh
        );
        let mut bad = ok.clone();
        bad.faces[3] = [1, 1, 2];
        assert!(matches!(
            robust_laplacian(&bad, 1e-5),
            Err(SpectralError::DegenerateTriangle { face: 3, .. })
        ));
        let mut bad = ok.clone();
        bad.faces[2][1] = 999;
        assert!(matches!(
            robust_laplacian(&bad, 1e-5),
            Err(SpectralError::FaceIndexOutOfRange { face: 2, .. })
        ));
        let mut bad = ok.clone();
        bad.vertices.push([5.0, 5.0, 5.0]);
        assert!(matches!(
            robust_laplacian(&bad, 1e-5),
            Err(SpectralError::IsolatedVertex { .. })
        ));
        let mut bad = ok.clone();
        bad.vertices[4][1] = f64::NAN;
        assert_eq!(
            robust_laplacian(&bad, 1e-5).unwrap_err(),
            SpectralError::NonFiniteVertex { vertex: 4 }
        );
        for f in [-1e-5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                robust_laplacian(&ok, f),
                Err(SpectralError::InvalidParams(_))
            ));
        }
        // The flip cap.
        let noisy = reference()
            .cases
            .into_iter()
            .find(|c| c.name == "noisy")
            .unwrap();
        let mesh = noisy.mesh();
        let mut cover = TuftedCover::build(
            &mesh.vertices,
            &checked_faces(&mesh),
            1e-5,
            Radial::Geometric,
        );
        assert!(matches!(
            cover.flip_to_delaunay(3),
            Err(SpectralError::DelaunayFlipLimit { flips: 3, .. })
        ));
    }

    #[test]
    fn robust_is_deterministic() {
        let case = reference()
            .cases
            .into_iter()
            .find(|c| c.name == "soup")
            .unwrap();
        let a = robust_laplacian(&case.mesh(), case.mollify_factor).unwrap();
        let b = robust_laplacian(&case.mesh(), case.mollify_factor).unwrap();
        assert_eq!(a.stiffness, b.stiffness);
        assert_eq!(a.mass, b.mass);
    }

    /// Timing on a ~7k-vertex human (`cargo test --release --lib robust_timing -- --ignored
    /// --nocapture`); skipped without ../shared/data/humans (or ../../shared/...).
    #[test]
    #[ignore]
    fn robust_timing_humans() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let Some((path, mesh)) = ["../shared", "../../shared"].iter().find_map(|s| {
            let path = root.join(s).join("data/humans/0000.obj");
            crate::mesh::read_mesh(&path).ok().map(|m| (path, m))
        }) else {
            eprintln!("skipped: no ../shared/data/humans/0000.obj");
            return;
        };
        let reps = 10;
        let time = |f: &dyn Fn() -> Laplacian| {
            let mut best = f64::INFINITY;
            for _ in 0..reps {
                let t = std::time::Instant::now();
                std::hint::black_box(f());
                best = best.min(t.elapsed().as_secs_f64());
            }
            best
        };
        let tc = time(&|| cotangent_laplacian(&mesh).unwrap());
        let tr = time(&|| robust_laplacian(&mesh, DEFAULT_MOLLIFY_FACTOR).unwrap());
        let mut cover = TuftedCover::build(
            &mesh.vertices,
            &checked_faces(&mesh),
            DEFAULT_MOLLIFY_FACTOR,
            Radial::Geometric,
        );
        let flips = cover.flip_to_delaunay(usize::MAX).unwrap();
        eprintln!(
            "{}: {} vertices, {} faces; cotangent {:.2} ms, robust {:.2} ms (best of {reps}), \
             {flips} flips on {} cover edges",
            path.display(),
            mesh.vertices.len(),
            mesh.faces.len(),
            tc * 1e3,
            tr * 1e3,
            cover.len.len()
        );
    }
}

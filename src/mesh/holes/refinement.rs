//! Steps 3 and 4: the patch, on local vertex indices (0..m the polygon, then the new
//! vertices), refined and relaxed; on the implicit surface fitted around the loop where
//! that fit holds (module doc of `holes`).
use super::super::Mesh;
use super::implicit::Implicit;
use super::loops::Topology;
use super::{
    after, longest_sq, normal, proper, DENSITY, FACING_MIN, FIT_LOOP_POINTS, FIT_RING_POINTS,
    FLIP_SLACK, MAX_REFINE_PASSES, MAX_RELAX_PASSES, RAY_REACH,
};
use crate::vec3::{add, cross, dot, norm, scale, sub, unit_or_zero, V3};
use std::collections::HashMap;

pub(super) struct Patch<'a> {
    pub(super) pos: Vec<V3>,
    pub(super) sigma: Vec<f64>,
    pub(super) faces: Vec<[usize; 3]>,
    /// Directed edge → face holding it.
    pub(super) edge_face: HashMap<(usize, usize), usize>,
    /// Polygon size: local indices below `m` are loop vertices.
    pub(super) m: usize,
    /// Whether two loop vertices (local) are joined by an original edge.
    pub(super) orig_edge: &'a dyn Fn(usize, usize) -> bool,
    /// For each loop vertex, the local indices of the same vertex (a loop that passes a
    /// vertex twice holds it twice).
    pub(super) copies: Vec<Vec<usize>>,
    /// The surface the patch is refined on (module doc, step 4), if any.
    pub(super) surface: Option<&'a Implicit>,
    /// Set when a split found no point of `surface` within reach (the refinement stops).
    pub(super) off_surface: bool,
}

impl Patch<'_> {
    pub(super) fn edges(t: [usize; 3]) -> [(usize, usize); 3] {
        [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
    }

    pub(super) fn push_face(&mut self, t: [usize; 3]) {
        let f = self.faces.len();
        self.faces.push(t);
        for e in Self::edges(t) {
            self.edge_face.insert(e, f);
        }
    }

    pub(super) fn set_face(&mut self, f: usize, t: [usize; 3]) {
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
    pub(super) fn has_edge(&self, a: usize, b: usize) -> bool {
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
    pub(super) fn maybe_split(&mut self, f: usize) -> bool {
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
    pub(super) fn relax(&mut self, a: usize, b: usize) -> bool {
        let (Some(&f1), Some(&f2)) = (self.edge_face.get(&(a, b)), self.edge_face.get(&(b, a)))
        else {
            return false;
        };
        let c = after(&self.faces[f1], b);
        let d = after(&self.faces[f2], a);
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

    pub(super) fn relax_all(&mut self) {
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
    pub(super) fn refine(&mut self, cap: usize) {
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

/// Centre and radius of the smallest sphere through a, b, c (centre in their plane).
pub(super) fn circumsphere(a: V3, b: V3, c: V3) -> Option<(V3, f64)> {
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

/// Whether every face with a new vertex (local index ≥ m) has its normal within
/// [`FACING_MIN`] (cosine) of the surface normal at its centroid. Faces of loop vertices
/// only are left out: they are fixed by the loop, whose zigzag along a jagged cut makes
/// small ears at any angle, whichever way the patch is shaped.
pub(super) fn faces_surface(s: &Implicit, pos: &[V3], faces: &[[usize; 3]], m: usize) -> bool {
    faces.iter().filter(|t| t.iter().any(|&v| v >= m)).all(|t| {
        let [a, b, c] = t.map(|v| pos[v]);
        let cen = scale(add(add(a, b), c), 1.0 / 3.0);
        s.normal(cen)
            .is_some_and(|g| dot(unit_or_zero(normal(a, b, c)), g) > FACING_MIN)
    })
}

/// The implicit surface (module doc, step 4) through the loop vertices and the original
/// vertices reached from them by edges within `reach` of `centre`, with area-weighted
/// vertex normals of the original faces and off-surface distance a quarter of the mean
/// edge length `sigma` at the loop. Deterministic: vertices in breadth-first order from the
/// loop, evenly strided down to [`FIT_LOOP_POINTS`] + [`FIT_RING_POINTS`].
pub(super) fn fit_surface(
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

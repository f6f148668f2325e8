//! A seeded generator of a "messy" copy of a dataset of closed manifold triangle meshes, as
//! scanners and exporters write data: every mesh is re-triangulated on its own (other
//! connectivity, 4k-12k vertices, the same surface), then gets one corruption (a [`Kind`]).
//!
//! Functions only, shared by `bench/messy.rs` (the command) and tests
//! (`#[path = "../bench/messy_gen.rs"] mod messy_gen;`). Uses the `csd` crate's public API
//! and rand / rand_chacha. Everything a mesh gets is a function of `(seed, model id)` and its
//! source mesh: no global state, no dependence on thread count or order.
#![allow(dead_code)]

use csd::mesh::decimate::decimate;
use csd::mesh::labels::ClassLabels;
use csd::mesh::{write_obj, Mesh};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::io::Write as _;

// ---------------------------------------------------------------------------------------
// Parameters (all in one place; the report and README quote them)
// ---------------------------------------------------------------------------------------

/// Re-triangulation: target vertex count drawn uniformly from this range (inclusive).
pub const TARGET_VERTICES: (usize, usize) = (4000, 12000);
/// Edge split position `t` along the edge (uniform), refinement splits.
pub const SPLIT_T: (f64, f64) = (0.3, 0.7);
/// Each refinement split takes this many random faces, the longest of their longest edges,
/// and follows the longest-edge propagation path to an edge that is the longest of both its
/// faces (Rivara), which it splits: the triangles' angles are kept.
pub const SPLIT_TOURNAMENT: usize = 4;
/// Edge flips: attempts per edge (each attempt a random edge).
pub const FLIP_ATTEMPTS_PER_EDGE: f64 = 0.5;
/// A flip needs a dihedral angle below this (degrees) before and after the flip.
pub const FLIP_MAX_DIHEDRAL_DEG: f64 = 10.0;
/// A flip needs the worse new triangle's quality `q = 4√3·area / Σ edge²` (1 = equilateral,
/// 0 = degenerate) to be at least min(worse old q, this): triangles at least this good (about
/// a 10° isosceles) are scrambled freely, worse ones may only improve, so flips never make
/// slivers.
pub const FLIP_QUALITY_CAP: f64 = 0.3;
/// Debris: number of floating triangles (inclusive range).
pub const DEBRIS_COUNT: (usize, usize) = (16, 24);
/// Debris: triangle edge length as a fraction of the bounding-box diagonal.
pub const DEBRIS_EDGE_REL: (f64, f64) = (0.005, 0.02);
/// Debris: centres are drawn in the bounding box grown by this fraction of its size per side.
pub const DEBRIS_BOX_GROW: f64 = 0.1;
/// Holes: number of patches removed (inclusive range).
pub const HOLE_COUNT: (usize, usize) = (3, 6);
/// Holes: each patch's share of the surface area.
pub const HOLE_FRACTION: (f64, f64) = (0.01, 0.04);
/// Holes: a patch is kept only if its area is at most this times the area of the cone over
/// its rim (from the rim's centroid). A disc on a smooth surface gives about 1, a cap up to
/// a hemisphere 2; a patch that swallowed a hand, a foot or the top of the head (rim: the
/// wrist, the ankle, the forehead) gives 4–16 on the humans. That is a missing part, which
/// no hole filling can restore, not a scanner's hole (a patch of surface it did not see).
pub const HOLE_MAX_CONE_RATIO: f64 = 2.0;
/// Non-manifold: number of fins (inclusive range).
pub const FIN_COUNT: (usize, usize) = (3, 6);
/// Non-manifold: a fin's tip sits this many times the edge length off the edge midpoint,
/// along the edge's normal.
pub const FIN_HEIGHT_REL: (f64, f64) = (0.3, 1.0);
/// Non-manifold: crack length in edges (inclusive range).
pub const CRACK_EDGES: (usize, usize) = (10, 20);
/// Flipped: share of faces whose winding is reversed.
pub const FLIP_WINDING_FRACTION: f64 = 0.3;
/// Flipped: share of edges split very near an endpoint (needles).
pub const NEEDLE_EDGE_FRACTION: f64 = 0.02;
/// Flipped: needle split position, distance from the nearer endpoint as a fraction of the edge.
pub const NEEDLE_T: (f64, f64) = (1e-3, 1e-2);

// ---------------------------------------------------------------------------------------
// Kinds, planning, seeding
// ---------------------------------------------------------------------------------------

/// The corruption a mesh gets after re-triangulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Closed manifold, written as OBJ.
    Clean,
    /// OBJ triangle soup: three own vertex copies per face.
    Unwelded,
    /// STL: binary for even plan indices, ASCII for odd ones.
    Stl,
    /// Tiny floating triangles around the body.
    Debris,
    /// Patches removed: boundary loops.
    Holes,
    /// Fins (edges with three faces) and a slit.
    Nonmanifold,
    /// 30% of windings reversed, needle triangles.
    Flipped,
}

/// All kinds, in the cycling order (`plan index mod 7`).
pub const KINDS: [Kind; 7] = [
    Kind::Clean,
    Kind::Unwelded,
    Kind::Stl,
    Kind::Debris,
    Kind::Holes,
    Kind::Nonmanifold,
    Kind::Flipped,
];

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Clean => "clean",
            Kind::Unwelded => "unwelded",
            Kind::Stl => "stl",
            Kind::Debris => "debris",
            Kind::Holes => "holes",
            Kind::Nonmanifold => "nonmanifold",
            Kind::Flipped => "flipped",
        }
    }

    pub fn from_name(s: &str) -> Option<Kind> {
        KINDS.iter().copied().find(|k| k.name() == s)
    }

    /// The kind of the mesh at `index` in the full `.cla` order (class by class, ids in the
    /// order listed): `KINDS[index mod 7]`. Classes of at least 7 models get every kind, and
    /// the first few models of every class (`--per-class`) still cover all kinds.
    pub fn for_index(index: usize) -> Kind {
        KINDS[index % KINDS.len()]
    }
}

/// One mesh to generate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Job {
    /// Position in the full `.cla` listing (decides the kind and the STL flavour).
    pub index: usize,
    /// PSB model id (the file stem's number).
    pub id: u64,
    /// Class index into `ClassLabels::class_names`.
    pub class: usize,
    pub kind: Kind,
}

/// The `.cla` listing in file order: `(class name, ids in the order listed)`. Read from the
/// text (the parsed [`ClassLabels`] keeps models sorted by id, not in listed order).
pub fn cla_listing(text: &str) -> Result<Vec<(String, Vec<u64>)>, String> {
    let labels = csd::mesh::parse_cla(text).map_err(|e| e.to_string())?;
    // parse_cla accepted it, so the structure is: header, counts, then class lines each
    // followed by `count` integer lines (blank lines anywhere).
    let mut lines = text
        .strip_prefix('\u{FEFF}')
        .unwrap_or(text)
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .skip(2);
    let mut out = Vec::new();
    while let Some(l) = lines.next() {
        let t: Vec<&str> = l.split_whitespace().collect();
        let count: usize = t.last().and_then(|c| c.parse().ok()).ok_or("bad class")?;
        let mut ids = Vec::with_capacity(count);
        for _ in 0..count {
            let id = lines.next().and_then(|x| x.parse().ok()).ok_or("bad id")?;
            ids.push(id);
        }
        out.push((t[0].to_owned(), ids));
    }
    let names: Vec<&String> = out.iter().map(|(n, _)| n).collect();
    if names.len() != labels.class_names.len()
        || names.iter().zip(&labels.class_names).any(|(a, b)| *a != b)
    {
        return Err("class listing differs from the parsed labels".into());
    }
    Ok(out)
}

/// The jobs for a listing: every model, or the first `per_class` of each class (in listed
/// order), optionally only those of one kind. A model's index, kind and seed do not depend
/// on `per_class` or `only`, so a subset holds exactly the same files as the full set.
pub fn plan(
    listing: &[(String, Vec<u64>)],
    per_class: Option<usize>,
    only: Option<Kind>,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    let mut index = 0;
    for (class, (_, ids)) in listing.iter().enumerate() {
        for (rank, &id) in ids.iter().enumerate() {
            let kind = Kind::for_index(index);
            let keep = per_class.is_none_or(|n| rank < n) && only.is_none_or(|k| k == kind);
            if keep {
                jobs.push(Job {
                    index,
                    id,
                    class,
                    kind,
                });
            }
            index += 1;
        }
    }
    jobs
}

/// The PSB `.cla` text of the planned models: classes in the listing's order (classes
/// without a planned model left out), ids in listed order.
pub fn cla_text(listing: &[(String, Vec<u64>)], jobs: &[Job]) -> String {
    let planned: HashSet<u64> = jobs.iter().map(|j| j.id).collect();
    let classes: Vec<(&str, Vec<u64>)> = listing
        .iter()
        .map(|(name, ids)| {
            let kept = ids
                .iter()
                .copied()
                .filter(|i| planned.contains(i))
                .collect();
            (name.as_str(), kept)
        })
        .filter(|(_, ids): &(&str, Vec<u64>)| !ids.is_empty())
        .collect();
    let total: usize = classes.iter().map(|(_, ids)| ids.len()).sum();
    let mut s = format!("PSB 1\n{} {}\n\n", classes.len(), total);
    for (name, ids) in classes {
        let _ = writeln!(s, "{name} 0 {}", ids.len());
        for id in ids {
            let _ = writeln!(s, "{id}");
        }
        s.push('\n');
    }
    s
}

/// The random stream of model `id` under `seed`: ChaCha8 keyed by both (no collisions, no
/// dependence on which other meshes are generated).
pub fn mesh_rng(seed: u64, id: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&id.to_le_bytes());
    key[16..24].copy_from_slice(b"csdmessy");
    ChaCha8Rng::from_seed(key)
}

// ---------------------------------------------------------------------------------------
// Geometry helpers
// ---------------------------------------------------------------------------------------

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn mul(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    if n > 0.0 {
        mul(a, 1.0 / n)
    } else {
        [0.0; 3]
    }
}
/// Twice-area normal of (a, b, c).
fn tri_normal(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f64; 3] {
    cross(sub(b, a), sub(c, a))
}
/// `4√3·area / Σ edge²`: 1 for an equilateral triangle, 0 for a degenerate one.
fn quality(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let s = dot(sub(b, a), sub(b, a)) + dot(sub(c, b), sub(c, b)) + dot(sub(a, c), sub(a, c));
    if s > 0.0 {
        2.0 * 3f64.sqrt() * norm(tri_normal(a, b, c)) / s
    } else {
        0.0
    }
}

/// Bounding box (min, max) of the vertices.
pub fn bbox(v: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Total triangle area.
pub fn area(m: &Mesh) -> f64 {
    m.faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|k| m.vertices[k as usize]);
            0.5 * norm(tri_normal(a, b, c))
        })
        .sum()
}

// ---------------------------------------------------------------------------------------
// Topology checks
// ---------------------------------------------------------------------------------------

/// Edge and vertex topology of a triangle mesh (faces repeating an index are skipped).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Topology {
    /// Vertices some face uses.
    pub used_vertices: usize,
    pub edges: usize,
    pub faces: usize,
    /// Edges with one face.
    pub boundary_edges: usize,
    /// Edges with three or more faces.
    pub nonmanifold_edges: usize,
    /// Two-face edges whose faces run it in the same direction (inconsistent winding).
    pub inconsistent_edges: usize,
    /// Most boundary edges at one vertex (> 2: a pinch where boundary loops touch).
    pub max_boundary_at_vertex: usize,
    /// Connected components (faces sharing a vertex are connected).
    pub components: usize,
}

impl Topology {
    /// `V - E + F` over the used vertices.
    pub fn euler(&self) -> i64 {
        self.used_vertices as i64 - self.edges as i64 + self.faces as i64
    }
    /// Every edge has exactly two faces running it in opposite directions.
    pub fn is_closed_oriented_manifold(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.inconsistent_edges == 0
    }
}

pub fn topology(nv: usize, faces: &[[u32; 3]]) -> Topology {
    let mut e: Vec<(u32, u32, bool)> = Vec::with_capacity(3 * faces.len());
    let mut parent: Vec<u32> = (0..nv as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    let mut used = vec![false; nv];
    let mut nf = 0;
    for f in faces {
        if f[0] == f[1] || f[1] == f[2] || f[2] == f[0] {
            continue;
        }
        nf += 1;
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            e.push((a.min(b), a.max(b), a < b));
            used[a as usize] = true;
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
    }
    e.sort_unstable();
    let mut t = Topology {
        faces: nf,
        ..Topology::default()
    };
    let mut boundary_at = vec![0usize; nv];
    for run in e.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
        t.edges += 1;
        match run.len() {
            1 => {
                t.boundary_edges += 1;
                boundary_at[run[0].0 as usize] += 1;
                boundary_at[run[0].1 as usize] += 1;
            }
            2 => {
                if run[0].2 == run[1].2 {
                    t.inconsistent_edges += 1;
                }
            }
            _ => t.nonmanifold_edges += 1,
        }
    }
    t.max_boundary_at_vertex = boundary_at.into_iter().max().unwrap_or(0);
    t.used_vertices = used.iter().filter(|&&u| u).count();
    t.components = (0..nv as u32)
        .filter(|&v| used[v as usize] && find(&mut parent, v) == v)
        .count();
    t
}

/// The mesh of `faces` over the vertices they use, renumbered in their original order.
pub fn compact(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Mesh {
    let mut new_index = vec![u32::MAX; vertices.len()];
    for &k in faces.iter().flatten() {
        new_index[k as usize] = 0;
    }
    let mut out = Vec::new();
    for (i, v) in vertices.iter().enumerate() {
        if new_index[i] == 0 {
            new_index[i] = out.len() as u32;
            out.push(*v);
        }
    }
    Mesh {
        vertices: out,
        faces: faces
            .iter()
            .map(|f| f.map(|k| new_index[k as usize]))
            .collect(),
    }
}

// ---------------------------------------------------------------------------------------
// A closed, consistently oriented manifold with a directed-edge map
// ---------------------------------------------------------------------------------------

fn key(a: u32, b: u32) -> u64 {
    (u64::from(a) << 32) | u64::from(b)
}

/// Faces plus the map directed edge -> the face running it. Valid while the surface is an
/// oriented manifold (every directed edge in at most one face).
struct Surface {
    v: Vec<[f64; 3]>,
    f: Vec<[u32; 3]>,
    he: HashMap<u64, u32>,
}

impl Surface {
    /// Fails unless `m` is a closed, consistently oriented manifold.
    fn new(m: &Mesh) -> Result<Surface, String> {
        let t = topology(m.vertices.len(), &m.faces);
        if !t.is_closed_oriented_manifold() || t.faces != m.faces.len() {
            return Err(format!("not a closed oriented manifold: {t:?}"));
        }
        let mut s = Surface {
            v: m.vertices.clone(),
            f: Vec::with_capacity(m.faces.len()),
            he: HashMap::with_capacity(3 * m.faces.len()),
        };
        for f in &m.faces {
            s.add_face(*f);
        }
        Ok(s)
    }

    fn mesh(&self) -> Mesh {
        Mesh {
            vertices: self.v.clone(),
            faces: self.f.clone(),
        }
    }

    fn add_face(&mut self, f: [u32; 3]) -> u32 {
        let i = self.f.len() as u32;
        self.f.push(f);
        for k in 0..3 {
            self.he.insert(key(f[k], f[(k + 1) % 3]), i);
        }
        i
    }

    fn set_face(&mut self, i: u32, f: [u32; 3]) {
        let old = self.f[i as usize];
        for k in 0..3 {
            self.he.remove(&key(old[k], old[(k + 1) % 3]));
        }
        self.f[i as usize] = f;
        for k in 0..3 {
            self.he.insert(key(f[k], f[(k + 1) % 3]), i);
        }
    }

    /// The face running a→b and its third vertex.
    fn opposite(&self, a: u32, b: u32) -> Option<(u32, u32)> {
        let fi = *self.he.get(&key(a, b))?;
        let f = self.f[fi as usize];
        let k = f.iter().position(|&x| x == a)?;
        Some((fi, f[(k + 2) % 3]))
    }

    /// A uniformly random directed edge (random face, random side).
    fn random_edge(&self, rng: &mut ChaCha8Rng) -> (u32, u32) {
        let f = self.f[rng.random_range(0..self.f.len())];
        let k = rng.random_range(0..3);
        (f[k], f[(k + 1) % 3])
    }

    /// The longest edge of face `fi` (the first of equals), as a directed edge of the face.
    fn longest_edge(&self, fi: usize) -> (u32, u32) {
        let f = self.f[fi];
        let mut best = (f[0], f[1]);
        for k in 1..3 {
            let e = (f[k], f[(k + 1) % 3]);
            if self.edge_len(e.0, e.1) > self.edge_len(best.0, best.1) {
                best = e;
            }
        }
        best
    }

    /// Rivara's longest-edge propagation path from directed edge `e`: while the face on the
    /// other side has a longer edge, move to it; ends on an edge that is the longest of both
    /// its faces, whose split keeps the smallest angles.
    fn terminal_edge(&self, mut e: (u32, u32)) -> (u32, u32) {
        for _ in 0..256 {
            let Some(&f2) = self.he.get(&key(e.1, e.0)) else {
                break;
            };
            let e2 = self.longest_edge(f2 as usize);
            if e2 == (e.1, e.0) || self.edge_len(e2.0, e2.1) <= self.edge_len(e.0, e.1) {
                break;
            }
            e = e2;
        }
        e
    }

    fn edge_len(&self, a: u32, b: u32) -> f64 {
        norm(sub(self.v[a as usize], self.v[b as usize]))
    }

    /// Splits edge a-b at `a + t(b - a)`: the two faces become four, the surface stays the
    /// same. Returns the new vertex.
    fn split(&mut self, a: u32, b: u32, t: f64) -> Option<u32> {
        let (f1, c) = self.opposite(a, b)?;
        let (f2, d) = self.opposite(b, a)?;
        let pa = self.v[a as usize];
        let pb = self.v[b as usize];
        let m = self.v.len() as u32;
        self.v.push(add(pa, mul(sub(pb, pa), t)));
        self.set_face(f1, [a, m, c]);
        self.add_face([m, b, c]);
        self.set_face(f2, [b, m, d]);
        self.add_face([m, a, d]);
        Some(m)
    }

    /// Flips edge a-b (faces (a,b,c), (b,a,d) -> (c,a,d), (d,b,c)) if it is nearly flat,
    /// stays nearly flat, keeps both triangles well shaped, and c-d is not an edge yet.
    fn try_flip(&mut self, a: u32, b: u32) -> bool {
        let (Some((f1, c)), Some((f2, d))) = (self.opposite(a, b), self.opposite(b, a)) else {
            return false;
        };
        if c == d || self.he.contains_key(&key(c, d)) || self.he.contains_key(&key(d, c)) {
            return false;
        }
        let p = |i: u32| self.v[i as usize];
        let cos_max = FLIP_MAX_DIHEDRAL_DEG.to_radians().cos();
        let n1 = unit(tri_normal(p(a), p(b), p(c)));
        let n2 = unit(tri_normal(p(b), p(a), p(d)));
        if dot(n1, n2) < cos_max {
            return false;
        }
        let m1 = unit(tri_normal(p(c), p(a), p(d)));
        let m2 = unit(tri_normal(p(d), p(b), p(c)));
        let avg = add(n1, n2);
        if dot(m1, m2) < cos_max || dot(m1, avg) <= 0.0 || dot(m2, avg) <= 0.0 {
            return false;
        }
        let old = quality(p(a), p(b), p(c)).min(quality(p(b), p(a), p(d)));
        let new = quality(p(c), p(a), p(d)).min(quality(p(d), p(b), p(c)));
        if new < old.min(FLIP_QUALITY_CAP) || new <= 0.0 {
            return false;
        }
        self.set_face(f1, [c, a, d]);
        self.set_face(f2, [d, b, c]);
        true
    }

    /// Neighbours of every vertex (sorted, deterministic).
    fn neighbours(&self) -> Vec<Vec<u32>> {
        let mut n = vec![Vec::new(); self.v.len()];
        for f in &self.f {
            for k in 0..3 {
                n[f[k] as usize].push(f[(k + 1) % 3]);
            }
        }
        n
    }

    /// Unit normal of edge a-b (sum of its two faces' unit normals).
    fn edge_normal(&self, a: u32, b: u32) -> [f64; 3] {
        let p = |i: u32| self.v[i as usize];
        let mut n = [0.0; 3];
        for (x, y) in [(a, b), (b, a)] {
            if let Some((_, c)) = self.opposite(x, y) {
                n = add(n, unit(tri_normal(p(x), p(y), p(c))));
            }
        }
        unit(n)
    }
}

// ---------------------------------------------------------------------------------------
// Step 1: re-triangulation
// ---------------------------------------------------------------------------------------

/// What [`retriangulate`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Retri {
    pub vertices_before: usize,
    pub target: usize,
    pub vertices_after: usize,
    pub splits: usize,
    /// Decimated with meshopt (target below the input count).
    pub decimated: bool,
    pub flips: usize,
}

/// Re-triangulates a closed oriented manifold: a random vertex target in
/// [`TARGET_VERTICES`]; above the input count, splits (the longest of
/// [`SPLIT_TOURNAMENT`] random edges, at `t` in [`SPLIT_T`]; the surface is unchanged);
/// below, meshopt's quadric simplification (csd's `decimate`); then random flips of nearly
/// flat edges. The result is a closed oriented manifold with the input's Euler
/// characteristic (checked; an error otherwise).
pub fn retriangulate(m: &Mesh, rng: &mut ChaCha8Rng) -> Result<(Mesh, Retri), String> {
    let t0 = topology(m.vertices.len(), &m.faces);
    let n0 = m.vertices.len();
    let target = rng.random_range(TARGET_VERTICES.0..=TARGET_VERTICES.1);
    let mut r = Retri {
        vertices_before: n0,
        target,
        ..Retri::default()
    };
    let mut s = if target < n0 {
        // Closed surface: F = 2 (V - χ).
        let chi = t0.euler();
        let mut target_faces = (2 * (target as i64 - chi)).max(4) as usize;
        let mut out = None;
        // meshopt may rarely leave a non-manifold edge; aim a little higher and retry.
        for _ in 0..6 {
            let (d, _) = decimate(m, target_faces);
            let td = topology(d.vertices.len(), &d.faces);
            if td.is_closed_oriented_manifold() && td.euler() == chi && td.components == 1 {
                out = Some(d);
                break;
            }
            target_faces += target_faces / 50 + 2;
        }
        let d = out.ok_or("decimation kept breaking the manifold")?;
        r.decimated = true;
        Surface::new(&d)?
    } else {
        let mut s = Surface::new(m)?;
        while s.v.len() < target {
            let mut best = s.longest_edge(rng.random_range(0..s.f.len()));
            for _ in 1..SPLIT_TOURNAMENT {
                let e = s.longest_edge(rng.random_range(0..s.f.len()));
                if s.edge_len(e.0, e.1) > s.edge_len(best.0, best.1) {
                    best = e;
                }
            }
            let best = s.terminal_edge(best);
            let t = rng.random_range(SPLIT_T.0..SPLIT_T.1);
            s.split(best.0, best.1, t)
                .ok_or("split of a boundary edge")?;
            r.splits += 1;
        }
        s
    };
    let edges = 3 * s.f.len() / 2;
    let attempts = (FLIP_ATTEMPTS_PER_EDGE * edges as f64).round() as usize;
    for _ in 0..attempts {
        let (a, b) = s.random_edge(rng);
        if s.try_flip(a, b) {
            r.flips += 1;
        }
    }
    let out = s.mesh();
    let t = topology(out.vertices.len(), &out.faces);
    if !t.is_closed_oriented_manifold() || t.euler() != t0.euler() || t.components != 1 {
        return Err(format!("re-triangulation broke the surface: {t:?}"));
    }
    r.vertices_after = out.vertices.len();
    Ok((out, r))
}

// ---------------------------------------------------------------------------------------
// Step 2: corruptions
// ---------------------------------------------------------------------------------------

/// Every face with its own three vertex copies.
pub fn unweld(m: &Mesh) -> Mesh {
    let vertices = m
        .faces
        .iter()
        .flat_map(|f| f.map(|k| m.vertices[k as usize]))
        .collect();
    let faces = (0..m.faces.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    Mesh { vertices, faces }
}

/// Adds floating triangles ([`DEBRIS_COUNT`], edges [`DEBRIS_EDGE_REL`] of the bbox
/// diagonal, centres in the bbox grown by [`DEBRIS_BOX_GROW`]) that keep clear of every
/// vertex by their size plus the longest edge of the mesh (so they touch no face). Returns
/// the mesh, the count, and their share of the total area.
pub fn add_debris(m: &Mesh, rng: &mut ChaCha8Rng) -> (Mesh, usize, f64) {
    let (lo, hi) = bbox(&m.vertices);
    let size = sub(hi, lo);
    let diag = norm(size);
    let longest = m
        .faces
        .iter()
        .flat_map(|f| {
            (0..3).map(move |k| {
                norm(sub(
                    m.vertices[f[k] as usize],
                    m.vertices[f[(k + 1) % 3] as usize],
                ))
            })
        })
        .fold(0.0, f64::max);
    let body_area = area(m);
    let count = rng.random_range(DEBRIS_COUNT.0..=DEBRIS_COUNT.1);
    let mut out = m.clone();
    let mut added = 0;
    let mut debris_area = 0.0;
    let mut tries = 0;
    while added < count && tries < 100 * count {
        tries += 1;
        let edge = rng.random_range(DEBRIS_EDGE_REL.0..DEBRIS_EDGE_REL.1) * diag;
        let c: [f64; 3] = std::array::from_fn(|k| {
            let g = DEBRIS_BOX_GROW * size[k];
            rng.random_range(lo[k] - g..hi[k] + g)
        });
        let clear = edge + longest;
        if m.vertices
            .iter()
            .any(|v| dot(sub(*v, c), sub(*v, c)) < clear * clear)
        {
            continue;
        }
        // A random orthonormal frame (u, w) and a roughly equilateral triangle in it.
        let mut dir = [0.0; 3];
        while norm(dir) < 1e-3 {
            dir = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        }
        let u = unit(dir);
        let helper = if u[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let w = unit(cross(u, helper));
        let u = cross(w, u);
        let phase = rng.random_range(0.0..std::f64::consts::TAU);
        let radius = edge / 3f64.sqrt();
        let base = out.vertices.len() as u32;
        let mut corners = [[0.0; 3]; 3];
        for (k, corner) in corners.iter_mut().enumerate() {
            let ang = phase + k as f64 * std::f64::consts::TAU / 3.0 + rng.random_range(-0.3..0.3);
            *corner = add(
                c,
                add(mul(u, radius * ang.cos()), mul(w, radius * ang.sin())),
            );
        }
        debris_area += 0.5 * norm(tri_normal(corners[0], corners[1], corners[2]));
        out.vertices.extend(corners);
        out.faces.push([base, base + 1, base + 2]);
        added += 1;
    }
    (out, added, debris_area / (body_area + debris_area))
}

/// Removes [`HOLE_COUNT`] patches. Each is a geodesic disc of [`HOLE_FRACTION`] of the
/// surface *area*: faces are taken in order of their distance from a random seed face
/// (Dijkstra over edge-adjacent faces, steps between face centroids) until the drawn area
/// is reached. Area and distance make the hole a function of the surface, not of the
/// re-triangulation (a face count or a breadth-first search would cut larger, ragged holes
/// where the faces are large). A patch is kept only when the surface stays connected, no
/// edge or vertex becomes non-manifold and the Euler characteristic drops by exactly one
/// (one new disc-shaped hole); patches keep one ring of faces apart. Unreferenced vertices
/// are removed. Returns the mesh, the hole count, the removed face count and the removed
/// share of the area.
pub fn punch_holes(m: &Mesh, rng: &mut ChaCha8Rng) -> Result<(Mesh, usize, usize, f64), String> {
    let s = Surface::new(m)?;
    let nf = s.f.len();
    let area: Vec<f64> =
        s.f.iter()
            .map(|f| {
                csd::mesh::repair::triangle_area(
                    s.v[f[0] as usize],
                    s.v[f[1] as usize],
                    s.v[f[2] as usize],
                )
            })
            .collect();
    let centroid: Vec<[f64; 3]> =
        s.f.iter()
            .map(|f| {
                let [a, b, c] = f.map(|k| s.v[k as usize]);
                std::array::from_fn(|d| (a[d] + b[d] + c[d]) / 3.0)
            })
            .collect();
    let total: f64 = area.iter().sum();
    let want = rng.random_range(HOLE_COUNT.0..=HOLE_COUNT.1);
    let mut removed = vec![false; nf];
    let mut blocked = vec![false; nf];
    let mut holes = 0;
    let mut euler = topology(m.vertices.len(), &m.faces).euler();
    let mut tries = 0;
    let adjacent = |fi: usize| -> [Option<u32>; 3] {
        let f = s.f[fi];
        std::array::from_fn(|k| s.opposite(f[(k + 1) % 3], f[k]).map(|x| x.0))
    };
    let mut dist = vec![f64::INFINITY; nf];
    while holes < want && tries < 50 * want {
        tries += 1;
        let target = rng.random_range(HOLE_FRACTION.0..HOLE_FRACTION.1) * total;
        let seed = rng.random_range(0..nf);
        if blocked[seed] {
            continue;
        }
        // Dijkstra from the seed; ties broken by face index, so the patch is deterministic.
        let mut patch = Vec::new();
        let mut got = 0.0;
        let mut touched = vec![seed];
        dist[seed] = 0.0;
        let mut heap = std::collections::BinaryHeap::from([(std::cmp::Reverse(Dist(0.0)), seed)]);
        while let Some((std::cmp::Reverse(Dist(d)), fi)) = heap.pop() {
            if d > dist[fi] {
                continue;
            }
            if got >= target {
                break;
            }
            dist[fi] = -1.0; // settled
            patch.push(fi);
            got += area[fi];
            for g in adjacent(fi).into_iter().flatten() {
                let g = g as usize;
                if blocked[g] || dist[g] < 0.0 {
                    continue;
                }
                let c = sub(centroid[g], centroid[fi]);
                let dg = d + (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                if dg < dist[g] {
                    if dist[g].is_infinite() {
                        touched.push(g);
                    }
                    dist[g] = dg;
                    heap.push((std::cmp::Reverse(Dist(dg)), g));
                }
            }
        }
        for &fi in &touched {
            dist[fi] = f64::INFINITY;
        }
        if got < target / 2.0 {
            continue;
        }
        for &fi in &patch {
            removed[fi] = true;
        }
        // The patch's rim (its faces' edges whose other face stays) and the cone over the
        // rim from the rim's centroid: about the patch's area for a disc, half of it for a
        // hemispherical cap, a small fraction for a swallowed hand (the wrist's disc).
        let rim: Vec<(u32, u32)> = patch
            .iter()
            .flat_map(|&fi| {
                let f = s.f[fi];
                (0..3).map(move |k| (f[k], f[(k + 1) % 3]))
            })
            .filter(|&(a, b)| s.opposite(b, a).is_some_and(|(g, _)| !removed[g as usize]))
            .collect();
        let mut centre = [0.0; 3];
        for &(a, _) in &rim {
            let p = s.v[a as usize];
            centre = std::array::from_fn(|d| centre[d] + p[d] / rim.len() as f64);
        }
        let cone: f64 = rim
            .iter()
            .map(|&(a, b)| {
                csd::mesh::repair::triangle_area(centre, s.v[a as usize], s.v[b as usize])
            })
            .sum();
        let disc_like = got <= HOLE_MAX_CONE_RATIO * cone;
        let faces: Vec<[u32; 3]> = (0..nf).filter(|&i| !removed[i]).map(|i| s.f[i]).collect();
        let t = topology(s.v.len(), &faces);
        if disc_like
            && t.components == 1
            && t.nonmanifold_edges == 0
            && t.max_boundary_at_vertex <= 2
            && t.euler() == euler - 1
        {
            euler -= 1;
            holes += 1;
            // Block the patch and every face sharing a vertex with it.
            let verts: HashSet<u32> = patch.iter().flat_map(|&fi| s.f[fi]).collect();
            for (i, f) in s.f.iter().enumerate() {
                if f.iter().any(|k| verts.contains(k)) {
                    blocked[i] = true;
                }
            }
        } else {
            for &fi in &patch {
                removed[fi] = false;
            }
        }
    }
    let faces: Vec<[u32; 3]> = (0..nf).filter(|&i| !removed[i]).map(|i| s.f[i]).collect();
    let count = removed.iter().filter(|&&r| r).count();
    let share = (0..nf)
        .filter(|&i| removed[i])
        .map(|i| area[i])
        .sum::<f64>()
        / total;
    Ok((compact(&s.v, &faces), holes, count, share))
}

/// A distance ordered totally (Dijkstra's heap; distances are finite and non-negative).
#[derive(Clone, Copy, PartialEq)]
struct Dist(f64);

impl Eq for Dist {}

impl PartialOrd for Dist {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Dist {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Adds fins ([`FIN_COUNT`] extra triangles on existing edges, tip [`FIN_HEIGHT_REL`]
/// edge lengths off the edge along its normal: edges with three faces) and a crack: a
/// simple, chordless edge path of [`CRACK_EDGES`] edges whose interior vertices are
/// duplicated for the faces on its left, leaving a slit (a boundary loop of twice the path
/// length, geometrically closed). Returns the mesh, the fin count and the crack length.
pub fn add_nonmanifold(m: &Mesh, rng: &mut ChaCha8Rng) -> Result<(Mesh, usize, usize), String> {
    let mut s = Surface::new(m)?;
    let nbr = s.neighbours();
    let want = rng.random_range(CRACK_EDGES.0..=CRACK_EDGES.1);
    let mut path: Vec<u32> = Vec::new();
    'search: for _ in 0..200 {
        let start = rng.random_range(0..s.v.len()) as u32;
        let first = nbr[start as usize][rng.random_range(0..nbr[start as usize].len())];
        path = vec![start, first];
        let mut on_path: HashSet<u32> = HashSet::from([start, first]);
        // Vertices adjacent to the path except through its last vertex are off limits.
        let mut near: HashSet<u32> = nbr[start as usize].iter().copied().collect();
        while path.len() <= want {
            let cur = *path.last().unwrap_or(&start);
            let prev = path[path.len() - 2];
            let dir = unit(sub(s.v[cur as usize], s.v[prev as usize]));
            let mut best: Option<(f64, u32)> = None;
            for &w in &nbr[cur as usize] {
                if on_path.contains(&w) || near.contains(&w) {
                    continue;
                }
                let score = dot(dir, unit(sub(s.v[w as usize], s.v[cur as usize])))
                    + rng.random_range(0.0..0.5);
                if best.is_none_or(|(b, _)| score > b) {
                    best = Some((score, w));
                }
            }
            let Some((_, w)) = best else {
                continue 'search;
            };
            near.extend(nbr[prev as usize].iter().copied());
            near.extend(nbr[cur as usize].iter().copied());
            path.push(w);
            on_path.insert(w);
        }
        break;
    }
    if path.len() != want + 1 {
        return Err("no crack path found".into());
    }
    // Left fan of every interior vertex: faces from the one running v_i -> v_{i+1},
    // turning around v_i until the third vertex is v_{i-1}.
    let mut replace: Vec<(u32, u32, u32)> = Vec::new(); // (face, old vertex, new vertex)
    for i in 1..path.len() - 1 {
        let (prev, vi, next) = (path[i - 1], path[i], path[i + 1]);
        let dup = s.v.len() as u32;
        s.v.push(s.v[vi as usize]);
        let mut w = next;
        for _ in 0..64 {
            let (fi, x) = s.opposite(vi, w).ok_or("open fan")?;
            replace.push((fi, vi, dup));
            if x == prev {
                break;
            }
            w = x;
        }
    }
    for (fi, old, new) in replace {
        for k in s.f[fi as usize].iter_mut() {
            if *k == old {
                *k = new;
            }
        }
    }
    // Rebuild the edge map for the fins (the surface is still an oriented manifold).
    let cracked = Mesh {
        vertices: s.v.clone(),
        faces: s.f.clone(),
    };
    let tc = topology(cracked.vertices.len(), &cracked.faces);
    if tc.boundary_edges != 2 * want || tc.components != 1 || tc.nonmanifold_edges != 0 {
        return Err(format!("crack went wrong: {tc:?}"));
    }
    s.he.clear();
    for (i, f) in s.f.iter().enumerate() {
        for k in 0..3 {
            s.he.insert(key(f[k], f[(k + 1) % 3]), i as u32);
        }
    }
    let on_crack: HashSet<u32> = path.iter().copied().collect();
    let fins = rng.random_range(FIN_COUNT.0..=FIN_COUNT.1);
    let mut used_edges = HashSet::new();
    let mut new_faces = Vec::new();
    let mut tries = 0;
    while new_faces.len() < fins && tries < 1000 {
        tries += 1;
        let (a, b) = s.random_edge(rng);
        if on_crack.contains(&a) || on_crack.contains(&b) || s.opposite(b, a).is_none() {
            continue;
        }
        if !used_edges.insert((a.min(b), a.max(b))) {
            continue;
        }
        let (pa, pb) = (s.v[a as usize], s.v[b as usize]);
        let h = rng.random_range(FIN_HEIGHT_REL.0..FIN_HEIGHT_REL.1) * norm(sub(pb, pa));
        let tip = add(mul(add(pa, pb), 0.5), mul(s.edge_normal(a, b), h));
        let t = s.v.len() as u32;
        s.v.push(tip);
        new_faces.push(if rng.random_bool(0.5) {
            [a, b, t]
        } else {
            [b, a, t]
        });
    }
    let mut out = s.mesh();
    out.faces.extend(new_faces.iter().copied());
    Ok((out, new_faces.len(), want))
}

/// Splits [`NEEDLE_EDGE_FRACTION`] of the edges (distinct, random) at [`NEEDLE_T`] of their
/// length from a random endpoint (needle triangles, the surface unchanged), then reverses
/// the winding of [`FLIP_WINDING_FRACTION`] of the faces. Returns the mesh, the needle
/// split count and the reversed face count.
pub fn flip_and_needles(m: &Mesh, rng: &mut ChaCha8Rng) -> Result<(Mesh, usize, usize), String> {
    let mut s = Surface::new(m)?;
    let mut edges: Vec<(u32, u32)> =
        s.f.iter()
            .flat_map(|f| (0..3).map(move |k| (f[k], f[(k + 1) % 3])))
            .filter(|(a, b)| a < b)
            .collect();
    let needles = (NEEDLE_EDGE_FRACTION * edges.len() as f64).round() as usize;
    let (chosen, _) = edges.partial_shuffle(rng, needles);
    let chosen = chosen.to_vec();
    let mut split = 0;
    for (a, b) in chosen {
        let t = rng.random_range(NEEDLE_T.0..NEEDLE_T.1);
        let (a, b) = if rng.random_bool(0.5) { (a, b) } else { (b, a) };
        if s.split(a, b, t).is_some() {
            split += 1;
        }
    }
    let mut out = s.mesh();
    let mut order: Vec<usize> = (0..out.faces.len()).collect();
    let flips = (FLIP_WINDING_FRACTION * order.len() as f64).round() as usize;
    let (chosen, _) = order.partial_shuffle(rng, flips);
    for &i in chosen.iter() {
        out.faces[i].swap(1, 2);
    }
    Ok((out, split, flips))
}

// ---------------------------------------------------------------------------------------
// Writers
// ---------------------------------------------------------------------------------------

fn facet_normal(m: &Mesh, f: &[u32; 3]) -> [f32; 3] {
    let [a, b, c] = f.map(|k| m.vertices[k as usize]);
    unit(tri_normal(a, b, c)).map(|x| x as f32)
}

/// Binary STL: 80-byte header, u32 facet count, per facet normal and three vertices (f32
/// little endian) and a zero u16 attribute.
pub fn stl_binary(m: &Mesh, name: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(84 + 50 * m.faces.len());
    let mut header = format!("csd messy binary STL {name}").into_bytes();
    header.resize(80, b' ');
    out.extend_from_slice(&header);
    out.extend_from_slice(&(m.faces.len() as u32).to_le_bytes());
    for f in &m.faces {
        for x in facet_normal(m, f) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for &k in f {
            for x in m.vertices[k as usize] {
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}

/// ASCII STL: `solid NAME`, per facet `facet normal`, `outer loop`, three `vertex` lines,
/// `endloop`, `endfacet`, then `endsolid NAME`; numbers are f32 in `{:e}` notation.
pub fn stl_ascii(m: &Mesh, name: &str) -> Vec<u8> {
    let mut s = String::with_capacity(260 * m.faces.len());
    let _ = writeln!(s, "solid {name}");
    for f in &m.faces {
        let [nx, ny, nz] = facet_normal(m, f);
        let _ = writeln!(s, "  facet normal {nx:e} {ny:e} {nz:e}\n    outer loop");
        for &k in f {
            let [x, y, z] = m.vertices[k as usize].map(|c| c as f32);
            let _ = writeln!(s, "      vertex {x:e} {y:e} {z:e}");
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s.into_bytes()
}

pub fn obj_bytes(m: &Mesh) -> Vec<u8> {
    let mut out = Vec::new();
    write_obj(m, &mut out).expect("writing to memory");
    out
}

// ---------------------------------------------------------------------------------------
// One mesh
// ---------------------------------------------------------------------------------------

/// One generated file.
#[derive(Clone, Debug)]
pub struct Generated {
    /// File extension (`obj` or `stl`).
    pub ext: &'static str,
    pub bytes: Vec<u8>,
    /// Vertices and faces as stored in the file (STL: three vertices per facet).
    pub vertices: usize,
    pub faces: usize,
    /// `key=value` items: what the re-triangulation and the corruption did.
    pub detail: String,
    /// The mesh after re-triangulation, before the corruption.
    pub retriangulated: Mesh,
}

/// The messy version of `src` (model `job.id`, a closed oriented manifold) under `seed`.
pub fn generate(src: &Mesh, job: &Job, seed: u64, stem: &str) -> Result<Generated, String> {
    let mut rng = mesh_rng(seed, job.id);
    let (m, r) = retriangulate(src, &mut rng)?;
    let mut detail = format!(
        "retri={}:{}->{},target={},flips={}",
        if r.decimated { "decimate" } else { "split" },
        r.vertices_before,
        r.vertices_after,
        r.target,
        r.flips
    );
    let (ext, bytes, nv, nf) = match job.kind {
        Kind::Clean => ("obj", obj_bytes(&m), m.vertices.len(), m.faces.len()),
        Kind::Unwelded => {
            let u = unweld(&m);
            ("obj", obj_bytes(&u), u.vertices.len(), u.faces.len())
        }
        Kind::Stl => {
            let binary = job.index.is_multiple_of(2);
            let _ = write!(
                detail,
                " stl={},welded_vertices={}",
                if binary { "binary" } else { "ascii" },
                m.vertices.len()
            );
            let bytes = if binary {
                stl_binary(&m, stem)
            } else {
                stl_ascii(&m, stem)
            };
            ("stl", bytes, 3 * m.faces.len(), m.faces.len())
        }
        Kind::Debris => {
            let (d, n, share) = add_debris(&m, &mut rng);
            let _ = write!(detail, " debris={n},area_share={share:.2e}");
            ("obj", obj_bytes(&d), d.vertices.len(), d.faces.len())
        }
        Kind::Holes => {
            let (h, n, removed, share) = punch_holes(&m, &mut rng)?;
            let _ = write!(
                detail,
                " holes={n},removed_faces={removed},removed_area_share={share:.3}"
            );
            ("obj", obj_bytes(&h), h.vertices.len(), h.faces.len())
        }
        Kind::Nonmanifold => {
            let (x, fins, crack) = add_nonmanifold(&m, &mut rng)?;
            let _ = write!(detail, " fins={fins},crack_edges={crack}");
            ("obj", obj_bytes(&x), x.vertices.len(), x.faces.len())
        }
        Kind::Flipped => {
            let (x, needles, flipped) = flip_and_needles(&m, &mut rng)?;
            let _ = write!(detail, " needles={needles},flipped_faces={flipped}");
            ("obj", obj_bytes(&x), x.vertices.len(), x.faces.len())
        }
    };
    Ok(Generated {
        ext,
        bytes,
        vertices: nv,
        faces: nf,
        detail,
        retriangulated: m,
    })
}

/// The manifest line of a generated file: `id file kind vertices faces detail`.
pub fn manifest_line(job: &Job, file: &str, g: &Generated) -> String {
    format!(
        "{} {} {} {} {} {}",
        job.id,
        file,
        job.kind.name(),
        g.vertices,
        g.faces,
        g.detail
    )
}

/// Writes `bytes` to `path` (through a temporary file renamed into place).
pub fn write_file(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp-messy");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
    }
    std::fs::rename(tmp, path)
}

/// Labels of the planned models, for checks: `(id, class index)` sorted by id.
pub fn planned_labels(listing: &[(String, Vec<u64>)], jobs: &[Job]) -> ClassLabels {
    csd::mesh::parse_cla(&cla_text(listing, jobs)).expect("own .cla parses")
}

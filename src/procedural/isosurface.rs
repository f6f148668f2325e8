//! Meshing the zero level set of a [`ConeUnion`] into a closed, consistently oriented
//! triangle surface: sample on a regular grid, extract with Naive Surface Nets
//! (`fast-surface-nets`), project the vertices onto the level set, re-split the quads in
//! f64, weld and clean, then verify that the result is a closed genus-0 2-manifold.
//! Everything here is sequential and uses only correctly rounded operations, so the output
//! is bit-identical on every machine.
use super::sdf::ConeUnion;
use crate::disjoint_sets::DisjointSets;
use crate::mesh::Mesh;
use crate::vec3::{add, cross, dot, norm, scale, sub, V3};
use fast_surface_nets::ndshape::{RuntimeShape, Shape};
use fast_surface_nets::{surface_nets, SurfaceNetsBuffer};

/// Why a level set could not be meshed into a closed genus-0 surface.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum IsoError {
    #[error("grid spacing {0} is not a positive finite number")]
    Spacing(f64),
    #[error("grid of {0} nodes exceeds the limit of {MAX_NODES}")]
    GridTooLarge(u64),
    #[error("the level set is empty at this grid spacing")]
    Empty,
    #[error("{0} edges are not shared by exactly two consistently oriented faces")]
    NonManifoldEdges(usize),
    #[error("{0} vertices have a link that is not a single cycle")]
    NonManifoldVertices(usize),
    #[error("{0} faces have zero area")]
    DegenerateFaces(usize),
    #[error("euler characteristic is {0}, not 2 (the surface is not a sphere)")]
    NotGenusZero(i64),
    #[error("the extractor emitted a quad that is not two triangles sharing an edge")]
    MalformedQuad,
    #[error("{0} faces formed components apart from the largest")]
    Fragments(usize),
    #[error("enclosed volume {0} is not positive")]
    Volume(f64),
}

/// Largest grid (nodes) the sampler accepts: 2²⁶ f32 values, 256 MiB.
const MAX_NODES: u64 = 1 << 26;

/// Edge of the cubic blocks the sampler skips when provably far from the surface.
const BLOCK: usize = 8;

/// Newton steps projecting each extracted vertex onto the zero level set.
const PROJECTION_STEPS: usize = 3;

/// Newton steps re-projecting a vertex after each tangential relaxation move (it starts
/// within a fraction of a cell of the surface, and Newton converges quadratically).
const REPROJECTION_STEPS: usize = 2;

/// A regular grid of nodes `origin + h·(i, j, k)`, `dims` nodes per axis, x fastest.
struct Grid {
    origin: V3,
    h: f64,
    dims: [usize; 3],
}

impl Grid {
    fn node(&self, i: usize, j: usize, k: usize) -> V3 {
        [
            self.origin[0] + self.h * i as f64,
            self.origin[1] + self.h * j as f64,
            self.origin[2] + self.h * k as f64,
        ]
    }
}

/// Samples `field` on `grid` (x fastest), skipping blocks that are provably at least two
/// cells from the surface: `field` is 1-Lipschitz, so if |f(c)| > R + 2h at a block centre
/// c with block radius R, every node of the block has f of the same sign and |f| > 2h, and
/// no cell touching it crosses the surface; those nodes get the bound sign(f(c))(|f(c)| − R).
fn sample(field: &ConeUnion, grid: &Grid) -> Vec<f32> {
    let [nx, ny, nz] = grid.dims;
    let mut values = vec![0f32; nx * ny * nz];
    let h = grid.h;
    for bz in (0..nz).step_by(BLOCK) {
        for by in (0..ny).step_by(BLOCK) {
            for bx in (0..nx).step_by(BLOCK) {
                let ex = (bx + BLOCK).min(nx);
                let ey = (by + BLOCK).min(ny);
                let ez = (bz + BLOCK).min(nz);
                let half = [
                    0.5 * h * (ex - bx - 1) as f64,
                    0.5 * h * (ey - by - 1) as f64,
                    0.5 * h * (ez - bz - 1) as f64,
                ];
                let centre = add(grid.node(bx, by, bz), half);
                let radius = norm(half);
                let fc = field.eval(centre);
                let far = fc.abs() > radius + 2.0 * h;
                for k in bz..ez {
                    for j in by..ey {
                        let row = nx * (j + ny * k);
                        for i in bx..ex {
                            let v = if far {
                                fc.signum() * (fc.abs() - radius)
                            } else {
                                field.eval(grid.node(i, j, k))
                            };
                            values[row + i] = v as f32;
                        }
                    }
                }
            }
        }
    }
    values
}

/// Meshes the zero level set of `field` on a grid of spacing `h` covering its bounds into a
/// closed genus-0 surface (0-based indices, outward normals), or says why it cannot.
///
/// Steps ([`extract`]): sample (f32 values for the extractor; their signs decide the
/// topology), [`disambiguate`] the sign patterns Surface Nets cannot mesh as a manifold,
/// Naive Surface Nets (one vertex per sign-changing cell, one quad per sign-changing grid
/// edge), [`PROJECTION_STEPS`] Newton steps onto the f64 level set, [`relax`], split each
/// quad along its shorter diagonal, [`clean`]. Then: no component may have been dropped
/// (a part the grid cannot resolve), and [`check_sphere`] must pass.
pub(crate) fn mesh_zero_set(field: &ConeUnion, h: f64) -> Result<Mesh, IsoError> {
    let (mesh, dropped) = extract(field, h)?;
    if dropped > 0 {
        return Err(IsoError::Fragments(dropped));
    }
    check_sphere(&mesh, h)?;
    Ok(mesh)
}

/// [`mesh_zero_set`] without the final checks: the cleaned extraction, whatever its
/// topology, and the number of faces [`clean`] dropped with smaller components.
pub(crate) fn extract(field: &ConeUnion, h: f64) -> Result<(Mesh, usize), IsoError> {
    if !(h.is_finite() && h > 0.0) {
        return Err(IsoError::Spacing(h));
    }
    if field.cones.is_empty() {
        return Err(IsoError::Empty);
    }
    let (lo, hi) = field.bounds();
    let pad = 2.0 * h;
    let origin = sub(lo, [pad; 3]);
    let mut dims = [0usize; 3];
    let mut total: u64 = 1;
    for k in 0..3 {
        let extent = hi[k] - lo[k] + 2.0 * pad;
        let n = (extent / h).ceil();
        if !n.is_finite() || n > 1e6 {
            return Err(IsoError::GridTooLarge(u64::MAX));
        }
        dims[k] = n as usize + 1;
        total = total.saturating_mul(dims[k] as u64);
    }
    if total > MAX_NODES {
        return Err(IsoError::GridTooLarge(total));
    }
    let grid = Grid { origin, h, dims };
    let mut values = sample(field, &grid);
    disambiguate(&mut values, dims, (1e-3 * h) as f32);

    let shape = RuntimeShape::<u32, 3>::new([dims[0] as u32, dims[1] as u32, dims[2] as u32]);
    debug_assert_eq!(shape.usize(), values.len());
    let mut buffer = SurfaceNetsBuffer::default();
    let max = [dims[0] as u32 - 1, dims[1] as u32 - 1, dims[2] as u32 - 1];
    surface_nets(&values, &shape, [0; 3], max, &mut buffer);
    if buffer.positions.is_empty() {
        return Err(IsoError::Empty);
    }

    let mut vertices: Vec<V3> = buffer
        .positions
        .iter()
        .map(|p| {
            add(
                origin,
                [
                    h * f64::from(p[0]),
                    h * f64::from(p[1]),
                    h * f64::from(p[2]),
                ],
            )
        })
        .collect();
    let quads = quads(&buffer.indices, vertices.len())?;
    for v in &mut vertices {
        *v = project(field, *v, h, PROJECTION_STEPS);
    }
    relax(field, &mut vertices, &quads, h);
    let faces = split_quads(&quads, &vertices);
    Ok(clean(Mesh { vertices, faces }, h))
}

/// Passes of [`disambiguate`] before giving up (the final check then rejects the mesh).
const DISAMBIGUATION_PASSES: usize = 8;

/// For each of the 256 sign patterns of a cell's corners (bit i set when corner
/// (i & 1, i >> 1 & 1, i >> 2 & 1) is negative): whether Surface Nets' single vertex
/// there is a manifold disk, i.e. no face has a checkerboard pattern and both the
/// negative and the positive corners are connected along cube edges.
fn simple_patterns() -> [bool; 256] {
    let mut table = [false; 256];
    for (mask, ok) in table.iter_mut().enumerate() {
        let neg = mask as u8;
        let pos = !neg;
        let checkerboard = (0..3).any(|axis| {
            let bit = 1u8 << axis;
            // The two faces orthogonal to `axis`; corners listed around each face.
            (0..2).any(|side| {
                let face: Vec<u8> = (0u8..8)
                    .filter(|c| ((c & bit) != 0) == (side == 1))
                    .collect();
                let (a, b, c, d) = (face[0], face[1], face[2], face[3]);
                // In index order a, b, c, d the diagonals are (a, d) and (b, c).
                let n = |x: u8| neg & (1 << x) != 0;
                n(a) == n(d) && n(b) == n(c) && n(a) != n(b)
            })
        });
        *ok = !checkerboard && connected(neg) && connected(pos);
    }
    table
}

/// Whether the corners in `set` (bit i = corner i) are connected along cube edges
/// (corners differing in one coordinate bit); the empty set counts as connected.
fn connected(set: u8) -> bool {
    if set == 0 {
        return true;
    }
    let start = set.trailing_zeros() as u8;
    let mut seen = 1u8 << start;
    let mut stack = vec![start];
    while let Some(c) = stack.pop() {
        for axis in 0..3 {
            let n = c ^ (1 << axis);
            if set & (1 << n) != 0 && seen & (1 << n) == 0 {
                seen |= 1 << n;
                stack.push(n);
            }
        }
    }
    seen == set
}

/// Removes the sign patterns for which Surface Nets is not manifold (see
/// [`simple_patterns`]): in every such cell the corner nearest the surface (smallest |f|,
/// lowest index on ties) among those not yet changed gets the opposite sign, value ±`eps`.
/// A sweep in fixed order, repeated until no cell changes; each node changes at most
/// once, so it terminates. This moves the surface by less than a cell where the grid
/// cannot resolve it (thin slivers in a face, near-touching sheets).
fn disambiguate(values: &mut [f32], dims: [usize; 3], eps: f32) {
    let table = simple_patterns();
    let [nx, ny, nz] = dims;
    if nx < 2 || ny < 2 || nz < 2 {
        return;
    }
    let offsets: [usize; 8] =
        std::array::from_fn(|c| (c & 1) + ((c >> 1) & 1) * nx + ((c >> 2) & 1) * nx * ny);
    let mut changed = vec![false; values.len()];
    for _ in 0..DISAMBIGUATION_PASSES {
        let mut flips = 0usize;
        for z in 0..nz - 1 {
            for y in 0..ny - 1 {
                for x in 0..nx - 1 {
                    let base = x + nx * (y + ny * z);
                    let mut mask = 0usize;
                    for (c, off) in offsets.iter().enumerate() {
                        if values[base + off] < 0.0 {
                            mask |= 1 << c;
                        }
                    }
                    if mask == 0 || mask == 255 || table[mask] {
                        continue;
                    }
                    let pick = offsets
                        .iter()
                        .map(|off| base + off)
                        .filter(|&i| !changed[i])
                        .min_by(|&i, &j| {
                            values[i].abs().total_cmp(&values[j].abs()).then(i.cmp(&j))
                        });
                    if let Some(i) = pick {
                        values[i] = if values[i] < 0.0 { eps } else { -eps };
                        changed[i] = true;
                        flips += 1;
                    }
                }
            }
        }
        if flips == 0 {
            break;
        }
    }
}

/// The extractor's quads as boundary cycles (it emits each quad as two triangles, six
/// indices; see [`quad_cycle`]).
fn quads(indices: &[u32], vertices: usize) -> Result<Vec<[u32; 4]>, IsoError> {
    let mut out = Vec::with_capacity(indices.len() / 6);
    for q in indices.chunks_exact(6) {
        let cycle = quad_cycle([q[0], q[1], q[2]], [q[3], q[4], q[5]])
            .filter(|c| c.iter().all(|&v| (v as usize) < vertices))
            .ok_or(IsoError::MalformedQuad)?;
        out.push(cycle);
    }
    Ok(out)
}

/// Tangential relaxation steps (each followed by a projection onto the level set).
const RELAX_STEPS: usize = 4;

/// Improves triangle shapes: [`RELAX_STEPS`] Jacobi steps moving each vertex halfway to the
/// mean of its quad neighbours within the tangent plane (normal = ∇f), then projecting it
/// back onto the level set. Sequential and in index order, so deterministic.
fn relax(field: &ConeUnion, vertices: &mut [V3], quads: &[[u32; 4]], h: f64) {
    let n = vertices.len();
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(quads.len() * 8);
    for q in quads {
        for r in 0..4 {
            let (a, b) = (q[r], q[(r + 1) % 4]);
            pairs.push((a, b));
            pairs.push((b, a));
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    let mut start = vec![0usize; n + 1];
    for &(a, _) in &pairs {
        start[a as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    for _ in 0..RELAX_STEPS {
        let old = vertices.to_vec();
        for (i, v) in vertices.iter_mut().enumerate() {
            let nbrs = &pairs[start[i]..start[i + 1]];
            if nbrs.is_empty() {
                continue;
            }
            let mut mean = [0.0; 3];
            for &(_, j) in nbrs {
                mean = add(mean, old[j as usize]);
            }
            let mean = scale(mean, 1.0 / nbrs.len() as f64);
            let p = old[i];
            let (_, g) = field.eval_gradient(p);
            let gn = norm(g);
            if gn < 1e-6 {
                continue;
            }
            let nrm = scale(g, 1.0 / gn);
            let d = sub(mean, p);
            let t = sub(d, scale(nrm, dot(d, nrm)));
            *v = project(field, add(p, scale(t, 0.5)), h, REPROJECTION_STEPS);
        }
    }
}

/// `steps` Newton steps p ← p − f(p)∇f/|∇f|² towards the zero level set, each capped at one
/// cell.
fn project(field: &ConeUnion, mut p: V3, h: f64, steps: usize) -> V3 {
    for _ in 0..steps {
        let (f, g) = field.eval_gradient(p);
        let gg = dot(g, g);
        if gg < 1e-12 {
            break;
        }
        let mut step = scale(g, f / gg);
        let len = norm(step);
        if len > h {
            step = scale(step, h / len);
        }
        p = sub(p, step);
    }
    p
}

/// Splits each quad cycle (w, a, u, b) along its shorter diagonal in `vertices` (ties:
/// w–u), keeping its orientation.
fn split_quads(quads: &[[u32; 4]], vertices: &[V3]) -> Vec<[u32; 3]> {
    let mut faces = Vec::with_capacity(quads.len() * 2);
    for &[w, a, u, b] in quads {
        if dist2(vertices, a, b) < dist2(vertices, w, u) {
            faces.push([a, u, b]);
            faces.push([b, w, a]);
        } else {
            faces.push([w, a, u]);
            faces.push([u, b, w]);
        }
    }
    faces
}

fn dist2(vertices: &[V3], i: u32, j: u32) -> f64 {
    match (vertices.get(i as usize), vertices.get(j as usize)) {
        (Some(&p), Some(&q)) => {
            let d = sub(p, q);
            dot(d, d)
        }
        _ => f64::INFINITY,
    }
}

/// The boundary cycle (w, a, u, b) of two triangles sharing the edge u → w (in `t1`) and
/// w → u (in `t2`); `None` if they do not share an oppositely oriented edge.
fn quad_cycle(t1: [u32; 3], t2: [u32; 3]) -> Option<[u32; 4]> {
    for r in 0..3 {
        let (u, w, a) = (t1[r], t1[(r + 1) % 3], t1[(r + 2) % 3]);
        for s in 0..3 {
            if t2[s] == w && t2[(s + 1) % 3] == u {
                let b = t2[(s + 2) % 3];
                if b != a && b != u && b != w && a != u && a != w {
                    return Some([w, a, u, b]);
                }
            }
        }
    }
    None
}

/// Twice the area vector of face `f` (NaN if an index is out of range).
fn face_normal(vertices: &[V3], f: [u32; 3]) -> V3 {
    let at = |i: u32| vertices.get(i as usize).copied().unwrap_or([f64::NAN; 3]);
    let (p, q, r) = (at(f[0]), at(f[1]), at(f[2]));
    cross(sub(q, p), sub(r, p))
}

/// Welds exactly coincident vertices, drops faces with a repeated vertex or (numerically)
/// zero area (|area| ≤ 1e-12·h²), keeps the largest edge-connected component (ties: the one
/// holding the lowest face index), removes unreferenced vertices (keeping the original
/// order), and flips all faces if the enclosed volume is negative, so normals point out.
/// Returns the mesh and the number of (non-degenerate) faces dropped with smaller
/// components.
pub(crate) fn clean(mesh: Mesh, h: f64) -> (Mesh, usize) {
    let Mesh { vertices, faces } = mesh;
    // Weld: sort by position, map each run of equal positions to its lowest index.
    let mut order: Vec<u32> = (0..vertices.len() as u32).collect();
    order.sort_by(|&i, &j| {
        let (p, q) = (vertices[i as usize], vertices[j as usize]);
        p[0].total_cmp(&q[0])
            .then(p[1].total_cmp(&q[1]))
            .then(p[2].total_cmp(&q[2]))
            .then(i.cmp(&j))
    });
    let mut rep: Vec<u32> = (0..vertices.len() as u32).collect();
    for pair in order.windows(2) {
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        if vertices[i] == vertices[j] {
            rep[j] = rep[i];
        }
    }
    let min_area2 = (1e-12 * h * h) * 2.0;
    let faces: Vec<[u32; 3]> = faces
        .iter()
        .filter(|f| f.iter().all(|&v| (v as usize) < vertices.len()))
        .map(|f| [rep[f[0] as usize], rep[f[1] as usize], rep[f[2] as usize]])
        .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
        .filter(|f| norm(face_normal(&vertices, *f)) > min_area2)
        .collect();

    // Components by union-find over vertices.
    let mut sets = DisjointSets::new(vertices.len());
    for f in &faces {
        sets.union(f[0] as usize, f[1] as usize);
        sets.union(f[0] as usize, f[2] as usize);
    }
    // The root of a component is its lowest vertex index, after the unions above.
    let mut count = vec![0usize; vertices.len()];
    let mut first_face = vec![usize::MAX; vertices.len()];
    let roots: Vec<u32> = faces
        .iter()
        .map(|f| sets.find(f[0] as usize) as u32)
        .collect();
    for (fi, &r) in roots.iter().enumerate() {
        count[r as usize] += 1;
        first_face[r as usize] = first_face[r as usize].min(fi);
    }
    let best = (0..vertices.len())
        .filter(|&r| count[r] > 0)
        .max_by(|&a, &b| {
            count[a]
                .cmp(&count[b])
                .then(first_face[b].cmp(&first_face[a]))
        });
    let total_faces = faces.len();
    let faces: Vec<[u32; 3]> = match best {
        Some(b) => faces
            .iter()
            .zip(&roots)
            .filter(|(_, &r)| r as usize == b)
            .map(|(f, _)| *f)
            .collect(),
        None => Vec::new(),
    };

    // Compact, keeping the original vertex order.
    let Mesh {
        vertices: kept,
        mut faces,
    } = crate::mesh::components::compact(&vertices, faces);
    if signed_volume(&kept, &faces) < 0.0 {
        for f in &mut faces {
            f.swap(1, 2);
        }
    }
    let dropped = total_faces - faces.len();
    (
        Mesh {
            vertices: kept,
            faces,
        },
        dropped,
    )
}

/// Enclosed volume Σ_f (p₀ − c)·((p₁ − c) × (p₂ − c))/6 about the vertex centroid c;
/// positive when the faces are oriented with outward normals (NaN if a face index is out
/// of range).
pub(crate) fn signed_volume(vertices: &[V3], faces: &[[u32; 3]]) -> f64 {
    if vertices.is_empty() {
        return 0.0;
    }
    let mut c = [0.0; 3];
    for p in vertices {
        c = add(c, *p);
    }
    let c = scale(c, 1.0 / vertices.len() as f64);
    let at = |i: u32| {
        sub(
            vertices.get(i as usize).copied().unwrap_or([f64::NAN; 3]),
            c,
        )
    };
    let vol: f64 = faces
        .iter()
        .map(|f| dot(at(f[0]), cross(at(f[1]), at(f[2]))))
        .sum();
    vol / 6.0
}

/// Total surface area Σ_f |(p₁ − p₀) × (p₂ − p₀)|/2.
#[cfg(test)]
pub(crate) fn surface_area(mesh: &Mesh) -> f64 {
    mesh.faces
        .iter()
        .map(|f| 0.5 * norm(face_normal(&mesh.vertices, *f)))
        .sum()
}

/// Topological facts about a triangle mesh, computed from its faces alone.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Topology {
    /// Undirected edges used by other than exactly two faces, or whose two faces traverse
    /// them in the same direction.
    pub bad_edges: usize,
    /// Vertices whose incident faces do not form one closed fan (or that no face uses).
    pub bad_vertices: usize,
    /// V − E + F.
    pub euler: i64,
    /// Connected components (vertices linked by faces; unused vertices count alone).
    pub components: usize,
}

/// Computes [`Topology`]: sorts directed edges to find edges not shared by exactly one
/// face in each direction, walks each vertex's link (the edge opposite it in each incident
/// face) to check it is a single cycle, and counts components with union-find.
pub(crate) fn topology(mesh: &Mesh) -> Topology {
    let n = mesh.vertices.len();
    let valid = |f: &[u32; 3]| f.iter().all(|&v| (v as usize) < n);
    let faces: Vec<[u32; 3]> = mesh.faces.iter().filter(|f| valid(f)).copied().collect();
    let invalid_faces = mesh.faces.len() - faces.len();

    let mut directed: Vec<(u32, u32)> = Vec::with_capacity(faces.len() * 3);
    for f in &faces {
        for r in 0..3 {
            directed.push((f[r], f[(r + 1) % 3]));
        }
    }
    let mut undirected: Vec<(u32, u32, bool)> = directed
        .iter()
        .map(|&(a, b)| if a < b { (a, b, true) } else { (b, a, false) })
        .collect();
    undirected.sort_unstable();
    let mut bad_edges = invalid_faces;
    let mut edges = 0i64;
    let mut i = 0;
    while i < undirected.len() {
        let mut j = i;
        while j < undirected.len()
            && undirected[j].0 == undirected[i].0
            && undirected[j].1 == undirected[i].1
        {
            j += 1;
        }
        edges += 1;
        // Exactly two uses, one in each direction (sorted: false before true).
        if !(j - i == 2 && !undirected[i].2 && undirected[i + 1].2) {
            bad_edges += 1;
        }
        i = j;
    }

    // Vertex links: for face (a, b, c) the link of a holds b → c.
    let mut link: Vec<(u32, u32, u32)> = Vec::with_capacity(faces.len() * 3);
    for f in &faces {
        for r in 0..3 {
            link.push((f[r], f[(r + 1) % 3], f[(r + 2) % 3]));
        }
    }
    link.sort_unstable();
    let mut bad_vertices = 0;
    let mut seen = vec![false; n];
    let mut i = 0;
    while i < link.len() {
        let v = link[i].0;
        let mut j = i;
        while j < link.len() && link[j].0 == v {
            j += 1;
        }
        seen[v as usize] = true;
        let fan = &link[i..j];
        if !single_cycle(fan) {
            bad_vertices += 1;
        }
        i = j;
    }
    bad_vertices += seen.iter().filter(|s| !**s).count();

    let mut sets = DisjointSets::new(n);
    for f in &faces {
        sets.union(f[0] as usize, f[1] as usize);
        sets.union(f[0] as usize, f[2] as usize);
    }
    let components = (0..n).filter(|&x| sets.find(x) == x).count();
    Topology {
        bad_edges,
        bad_vertices,
        euler: n as i64 - edges + faces.len() as i64,
        components,
    }
}

/// Whether the link edges `(v, from, to)` (sorted by `from`) form one directed cycle.
fn single_cycle(fan: &[(u32, u32, u32)]) -> bool {
    if fan.len() < 3 || fan.windows(2).any(|w| w[0].1 == w[1].1) {
        return false;
    }
    let start = fan[0].1;
    let mut at = start;
    for step in 0..fan.len() {
        let Ok(k) = fan.binary_search_by(|e| e.1.cmp(&at)) else {
            return false;
        };
        at = fan[k].2;
        if at == start {
            return step + 1 == fan.len();
        }
    }
    false
}

/// Checks that `mesh` is a closed, consistently oriented genus-0 2-manifold with no
/// zero-area face (|area| ≤ 1e-12·h²) and positive enclosed volume.
pub(crate) fn check_sphere(mesh: &Mesh, h: f64) -> Result<(), IsoError> {
    if mesh.faces.is_empty() {
        return Err(IsoError::Empty);
    }
    let t = topology(mesh);
    if t.bad_edges > 0 {
        return Err(IsoError::NonManifoldEdges(t.bad_edges));
    }
    if t.bad_vertices > 0 {
        return Err(IsoError::NonManifoldVertices(t.bad_vertices));
    }
    let min_area2 = (1e-12 * h * h) * 2.0;
    let degenerate = mesh
        .faces
        .iter()
        .filter(|f| {
            let a = norm(face_normal(&mesh.vertices, **f));
            a.is_nan() || a <= min_area2
        })
        .count();
    if degenerate > 0 {
        return Err(IsoError::DegenerateFaces(degenerate));
    }
    if t.euler != 2 || t.components != 1 {
        return Err(IsoError::NotGenusZero(t.euler));
    }
    let vol = signed_volume(&mesh.vertices, &mesh.faces);
    if vol.is_nan() || vol <= 0.0 {
        return Err(IsoError::Volume(vol));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::sdf::RoundCone;
    use super::*;

    fn sphere(r: f64) -> ConeUnion {
        ConeUnion {
            cones: vec![RoundCone::new([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], r, r)],
            blend: 0.01,
        }
    }

    #[test]
    fn sphere_meshes_to_a_closed_genus_zero_surface() {
        let m = mesh_zero_set(&sphere(1.0), 0.1).expect("a sphere is meshable");
        let t = topology(&m);
        assert_eq!(
            (t.bad_edges, t.bad_vertices, t.euler, t.components),
            (0, 0, 2, 1)
        );
        // Area and volume of the unit sphere within discretisation error.
        let area = surface_area(&m);
        assert!(
            (area / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01,
            "area {area}"
        );
        let vol = signed_volume(&m.vertices, &m.faces);
        assert!(
            (vol / (4.0 / 3.0 * std::f64::consts::PI) - 1.0).abs() < 0.01,
            "volume {vol}"
        );
        // Projected vertices lie on the sphere.
        for p in &m.vertices {
            let r = norm(sub(*p, [0.1, 0.2, 0.3]));
            assert!((r - 1.0).abs() < 1e-9, "radius {r}");
        }
    }

    #[test]
    fn torus_like_ring_is_rejected_as_not_genus_zero() {
        // Four capsules around a square: a ring, Euler characteristic 0.
        let c = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let cones = (0..4)
            .map(|i| RoundCone::new(c[i], c[(i + 1) % 4], 0.2, 0.2))
            .collect();
        let field = ConeUnion { cones, blend: 0.02 };
        assert_eq!(mesh_zero_set(&field, 0.05), Err(IsoError::NotGenusZero(0)));
    }

    #[test]
    fn clean_welds_flips_and_keeps_the_largest_component() {
        // An inward-oriented tetrahedron with a duplicated vertex, plus a stray triangle.
        let vertices = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0], // duplicate of 1
            [5.0, 5.0, 5.0],
            [6.0, 5.0, 5.0],
            [5.0, 6.0, 5.0],
        ];
        let faces = vec![
            [0, 1, 2],
            [0, 3, 4],
            [0, 2, 3],
            [1, 3, 2],
            [5, 6, 7],
            [0, 0, 1],
        ];
        let (m, dropped) = clean(Mesh { vertices, faces }, 1.0);
        assert_eq!(dropped, 1);
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces.len(), 4);
        assert!((signed_volume(&m.vertices, &m.faces) - 1.0 / 6.0).abs() < 1e-15);
        check_sphere(&m, 1.0).expect("a tetrahedron is a sphere");
    }

    #[test]
    fn topology_flags_open_and_inconsistent_surfaces() {
        let vertices = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let open = Mesh {
            vertices: vertices.clone(),
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2]],
        };
        assert!(topology(&open).bad_edges > 0);
        let flipped = Mesh {
            vertices,
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 3, 2]],
        };
        assert_eq!(topology(&flipped).bad_edges, 3);
        assert_eq!(
            check_sphere(&flipped, 1.0),
            Err(IsoError::NonManifoldEdges(3))
        );
    }

    #[test]
    fn two_tetrahedra_sharing_a_vertex_are_not_manifold() {
        let vertices = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, -1.0],
        ];
        let faces = vec![
            [0, 2, 1],
            [0, 1, 3],
            [0, 3, 2],
            [1, 2, 3],
            [0, 4, 5],
            [0, 6, 4],
            [0, 5, 6],
            [4, 6, 5],
        ];
        let t = topology(&Mesh { vertices, faces });
        assert_eq!(t.bad_edges, 0);
        assert_eq!(t.bad_vertices, 1);
    }

    #[test]
    fn simple_patterns_flag_ambiguous_cells() {
        let t = simple_patterns();
        assert!(t[0b0000_0001], "one corner inside");
        assert!(t[0b0000_0011], "an edge inside");
        assert!(t[0b0000_1111], "a face inside");
        assert!(!t[0b1000_0001], "opposite corners (body diagonal)");
        assert!(!t[0b0000_1001], "face diagonal: checkerboard face");
        assert!(!t[0b0110_1001], "checkerboard cube");
        for m in 0..256 {
            assert_eq!(t[m], t[255 - m], "pattern {m:08b} and its complement");
        }
    }

    #[test]
    fn thin_capsules_in_any_orientation_mesh_to_spheres() {
        // Radii of 2–3 cells, skewed against the grid: without the disambiguation several
        // of these have checkerboard faces (non-manifold edges).
        for k in 0..120 {
            let t = k as f64 * 0.37;
            let a = [t.sin() * 0.3, (1.3 * t).cos() * 0.2, 0.1 * t.sin()];
            let b = [
                1.0 + 0.2 * (0.7 * t).sin(),
                0.5 * (t * 2.1).cos(),
                0.3 * (t * 0.9).sin(),
            ];
            let r = 0.08 + 0.05 * (t * 1.7).sin().abs();
            let field = ConeUnion {
                cones: vec![RoundCone::new(a, b, r, r * 0.8)],
                blend: 0.05,
            };
            if let Err(e) = mesh_zero_set(&field, 0.04) {
                panic!("capsule {k}: {e}");
            }
        }
    }
}

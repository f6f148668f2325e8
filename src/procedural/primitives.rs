//! Procedural meshes with known spectra, for tests and benchmarks: the unit icosphere
//! (Laplace–Beltrami eigenvalues l(l+1), multiplicity 2l+1), the unit square grid (free
//! boundary, Neumann eigenvalues π²(m²+n²)), plus rigid translation and disjoint union.
//! All indices are 0-based.
use crate::mesh::Mesh;
use crate::vec3::unit;
use std::collections::HashMap;

/// Largest subdivision level [`icosphere`] builds (10·4¹² + 2 ≈ 168M vertices is already
/// far beyond any test; higher levels would overflow the `u32` face indices).
pub const MAX_ICOSPHERE_SUBDIVISIONS: u32 = 12;

/// Unit icosphere: the regular icosahedron, each triangle split into four `subdivisions`
/// times (edge midpoints shared between neighbouring triangles), every vertex projected
/// onto the unit sphere. Vertex count 10·4^s + 2 (s = 5: 10242), face count 20·4^s,
/// faces oriented outwards. Levels above [`MAX_ICOSPHERE_SUBDIVISIONS`] are clamped to it.
pub fn icosphere(subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let raw: [[f64; 3]; 12] = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut vertices: Vec<[f64; 3]> = raw.iter().map(|&p| unit(p)).collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions.min(MAX_ICOSPHERE_SUBDIVISIONS) {
        // Midpoint cache keyed by the sorted edge; only looked up, never iterated, so the
        // vertex numbering follows the face order and is deterministic.
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 3 / 2);
        let mut next = Vec::with_capacity(faces.len() * 4);
        for &[a, b, c] in &faces {
            let mut mid = |i: u32, j: u32| -> u32 {
                let key = (i.min(j), i.max(j));
                *midpoint.entry(key).or_insert_with(|| {
                    let (p, q) = (vertices[i as usize], vertices[j as usize]);
                    vertices.push(unit([p[0] + q[0], p[1] + q[1], p[2] + q[2]]));
                    (vertices.len() - 1) as u32
                })
            };
            let ab = mid(a, b);
            let bc = mid(b, c);
            let ca = mid(c, a);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    Mesh { vertices, faces }
}

/// Flat unit square [0,1]² at z = 0 as a regular `nx × ny` grid of cells, each cell split
/// into two triangles along the same diagonal. Vertex (i, j) (0-based, i along x) has index
/// j·(nx+1) + i and position (i/nx, j/ny, 0). The boundary is free (no vertex is pinned), so
/// the cotangent Laplacian approximates the Neumann problem. `nx` and `ny` below 1 are
/// treated as 1.
pub fn grid_square(nx: usize, ny: usize) -> Mesh {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let mut vertices = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            vertices.push([i as f64 / nx as f64, j as f64 / ny as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut faces = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh { vertices, faces }
}

/// The mesh moved rigidly by `offset` (added to every vertex); faces unchanged.
pub fn translate_mesh(mesh: &Mesh, offset: [f64; 3]) -> Mesh {
    let vertices = mesh
        .vertices
        .iter()
        .map(|p| [p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]])
        .collect();
    Mesh {
        vertices,
        faces: mesh.faces.clone(),
    }
}

/// Disjoint union: the vertices of all parts in order, each part's face indices shifted by
/// the number of vertices before it. Returns `None` if the total vertex count does not fit
/// the `u32` indices.
pub fn disjoint_union(parts: &[Mesh]) -> Option<Mesh> {
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for part in parts {
        let base = u32::try_from(vertices.len()).ok()?;
        u32::try_from(vertices.len() + part.vertices.len()).ok()?;
        vertices.extend_from_slice(&part.vertices);
        for f in &part.faces {
            faces.push([
                f[0].checked_add(base)?,
                f[1].checked_add(base)?,
                f[2].checked_add(base)?,
            ]);
        }
    }
    Some(Mesh { vertices, faces })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_and_radius() {
        for s in 0..4u32 {
            let m = icosphere(s);
            let p = 4usize.pow(s);
            assert_eq!(m.vertices.len(), 10 * p + 2);
            assert_eq!(m.faces.len(), 20 * p);
            for v in &m.vertices {
                let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                assert!((r - 1.0).abs() < 1e-14);
            }
            // Closed 2-manifold: every edge has exactly two incident faces.
            let mut edges: Vec<(u32, u32)> = m
                .faces
                .iter()
                .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect();
            edges.sort_unstable();
            for w in edges.chunks(2) {
                assert_eq!(w.len(), 2);
                assert_eq!(w[0], w[1]);
            }
            assert!(edges.windows(3).all(|w| !(w[0] == w[1] && w[1] == w[2])));
        }
        assert_eq!(icosphere(5).vertices.len(), 10242);
    }

    #[test]
    fn icosphere_faces_point_outwards() {
        let m = icosphere(2);
        for f in &m.faces {
            let [a, b, c] = f.map(|i| m.vertices[i as usize]);
            let n = crate::mesh::repair::triangle_normal(a, b, c);
            let centroid = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
            assert!(n[0] * centroid[0] + n[1] * centroid[1] + n[2] * centroid[2] > 0.0);
        }
    }

    #[test]
    fn grid_square_layout() {
        let m = grid_square(3, 2);
        assert_eq!(m.vertices.len(), 12);
        assert_eq!(m.faces.len(), 12);
        assert_eq!(m.vertices[6], [2.0 / 3.0, 0.5, 0.0]);
        assert_eq!(m.vertices[11], [1.0, 1.0, 0.0]);
        assert_eq!(grid_square(0, 0).faces.len(), 2);
    }

    #[test]
    fn union_and_translate() {
        let a = grid_square(1, 1);
        let b = translate_mesh(&a, [2.0, 0.0, -1.0]);
        assert_eq!(b.vertices[3], [3.0, 1.0, -1.0]);
        let u = disjoint_union(&[a.clone(), b]).expect("small meshes fit u32");
        assert_eq!(u.vertices.len(), 8);
        assert_eq!(u.faces[2], [4, 5, 7]);
        assert_eq!(u.faces[0], a.faces[0]);
    }
}

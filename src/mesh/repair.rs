//! Validation and the standard repairs applied to every input mesh, plus topology counts the
//! engine logs. Deterministic: results depend only on the input order, never on hashing.
use super::error::{Location, MeshError};
use super::Mesh;
use crate::disjoint_sets::DisjointSets;
use std::collections::HashSet;
use std::fmt;

/// Relative area threshold: a face is zero-area if `area <= ZERO_AREA_REL * diag^2`, where
/// `diag` is the bounding-box diagonal of the vertices the faces use (scale-aware).
pub const ZERO_AREA_REL: f64 = 1e-14;

/// What [`repair`] removed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RepairReport {
    /// Vertices no remaining face uses.
    pub unreferenced_vertices: usize,
    /// Faces with the same vertex set as an earlier face (any orientation or rotation).
    pub duplicate_faces: usize,
    /// Faces that repeat a vertex index.
    pub degenerate_faces: usize,
    /// Faces with three distinct vertices but (numerically) zero area.
    pub zero_area_faces: usize,
}

impl RepairReport {
    /// True if nothing was removed.
    pub fn is_empty(&self) -> bool {
        *self == RepairReport::default()
    }
}

impl fmt::Display for RepairReport {
    /// For example `removed 3 unreferenced vertices, 2 duplicate faces`; only non-zero items;
    /// `nothing removed` when empty.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let items = [
            (
                self.unreferenced_vertices,
                "unreferenced vertex",
                "unreferenced vertices",
            ),
            (self.duplicate_faces, "duplicate face", "duplicate faces"),
            (self.degenerate_faces, "degenerate face", "degenerate faces"),
            (self.zero_area_faces, "zero-area face", "zero-area faces"),
        ];
        let parts: Vec<String> = items
            .iter()
            .filter(|(n, _, _)| *n > 0)
            .map(|&(n, one, many)| format!("{n} {}", if n == 1 { one } else { many }))
            .collect();
        if parts.is_empty() {
            f.write_str("nothing removed")
        } else {
            write!(f, "removed {}", parts.join(", "))
        }
    }
}

/// Validates a mesh and applies the standard repairs, in this order:
/// 1. reject non-finite coordinates and face indices `>= vertices.len()` (0-based);
/// 2. remove faces that repeat a vertex index;
/// 3. remove zero-area faces: `|(b - a) x (c - a)| / 2 <= 1e-14 * diag^2`, `diag` the
///    bounding-box diagonal of the vertices used by faces;
/// 4. remove duplicate faces (same vertex set, any orientation/rotation), keeping the first;
/// 5. remove vertices no face uses, compacting indices and keeping vertex order.
///
/// Rules 2 and 3 matter for PAPER.md §1: such faces have undefined cotangent weights and zero
/// mass. Each face is counted under the first rule that removes it. Fails with
/// [`MeshError::NoFacesAfterRepair`] if no face remains.
pub fn repair(mesh: Mesh) -> Result<(Mesh, RepairReport), MeshError> {
    validate(&mesh)?;
    let Mesh { vertices, faces } = mesh;
    // Indices are valid from here on.
    let pos = |k: u32| vertices[k as usize];
    let mut report = RepairReport::default();

    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &k in faces.iter().flatten() {
        let p = pos(k);
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let diag2: f64 = (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum();
    let min_area = ZERO_AREA_REL * diag2;

    let mut seen: HashSet<[u32; 3]> = HashSet::with_capacity(faces.len());
    let mut kept: Vec<[u32; 3]> = Vec::with_capacity(faces.len());
    for f in faces {
        let [a, b, c] = f;
        if a == b || b == c || a == c {
            report.degenerate_faces += 1;
            continue;
        }
        if triangle_area(pos(a), pos(b), pos(c)) <= min_area {
            report.zero_area_faces += 1;
            continue;
        }
        let mut key = f;
        key.sort_unstable();
        if !seen.insert(key) {
            report.duplicate_faces += 1;
            continue;
        }
        kept.push(f);
    }
    if kept.is_empty() {
        return Err(MeshError::NoFacesAfterRepair);
    }

    let mut used = vec![false; vertices.len()];
    for &k in kept.iter().flatten() {
        used[k as usize] = true;
    }
    let mut new_index = vec![0u32; vertices.len()];
    let mut out_vertices = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        if used[i] {
            // At most one more than the largest used index, which is a u32.
            new_index[i] = out_vertices.len() as u32;
            out_vertices.push(*v);
        } else {
            report.unreferenced_vertices += 1;
        }
    }
    let out_faces = kept
        .into_iter()
        .map(|f| f.map(|k| new_index[k as usize]))
        .collect();
    Ok((
        Mesh {
            vertices: out_vertices,
            faces: out_faces,
        },
        report,
    ))
}

/// Rule 1 of [`repair`]: every coordinate finite, every face index `< vertices.len()`; the
/// first violation is the error.
pub fn validate(mesh: &Mesh) -> Result<(), MeshError> {
    for (i, v) in mesh.vertices.iter().enumerate() {
        if let Some(bad) = v.iter().find(|c| !c.is_finite()) {
            return Err(MeshError::NonFinite {
                at: Location::Vertex(i),
                value: bad.to_string(),
            });
        }
    }
    for (i, f) in mesh.faces.iter().enumerate() {
        if let Some(&bad) = f.iter().find(|&&k| k as usize >= mesh.vertices.len()) {
            return Err(MeshError::IndexOutOfRange {
                at: Location::Face(i),
                index: i128::from(bad),
                count: mesh.vertices.len(),
            });
        }
    }
    Ok(())
}

/// Normal of the triangle `abc` by the right-hand rule, unnormalised: `(b - a) x (c - a)`,
/// whose length is twice the area.
pub fn triangle_normal(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f64; 3] {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

/// Area of the triangle `abc`: `|(b - a) x (c - a)| / 2`.
pub fn triangle_area(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let n = triangle_normal(a, b, c);
    0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
}

/// Total area of the faces of `mesh` (indices must be in range).
pub fn surface_area(mesh: &Mesh) -> f64 {
    mesh.faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
            triangle_area(a, b, c)
        })
        .sum()
}

/// Number of connected components of the surface, two faces being connected when they share
/// a vertex. Vertices no face uses are not counted; faces with an out-of-range index are
/// ignored (this never fails, it is only logged).
pub fn connected_components(mesh: &Mesh) -> usize {
    let n = mesh.vertices.len();
    let mut sets = DisjointSets::new(n);
    let mut used = vec![false; n];
    for f in &mesh.faces {
        if f.iter().any(|&k| k as usize >= n) {
            continue;
        }
        let [a, b, c] = f.map(|k| k as usize);
        used[a] = true;
        used[b] = true;
        used[c] = true;
        sets.union(a, b);
        sets.union(a, c);
    }
    (0..n).filter(|&v| used[v] && sets.find(v) == v).count()
}

/// Number of undirected edges with more than two incident faces (non-manifold edges).
/// Edges of repeated-index faces that join a vertex to itself and faces with an out-of-range
/// index are ignored.
pub fn non_manifold_edges(mesh: &Mesh) -> usize {
    let n = mesh.vertices.len();
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(3 * mesh.faces.len());
    for f in &mesh.faces {
        if f.iter().any(|&k| k as usize >= n) {
            continue;
        }
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            if a != b {
                edges.push((a.min(b), a.max(b)));
            }
        }
    }
    // Sorting groups equal edges; a run longer than 2 is one non-manifold edge.
    edges.sort_unstable();
    edges
        .chunk_by(|x, y| x == y)
        .filter(|run| run.len() > 2)
        .count()
}

/// Multiplies every coordinate by `s` (about the origin): the one global shape constant of
/// PAPER.md §1 (SHREC'14: 53.7 real, 138.3 synthetic), applied before the Laplacian.
pub fn scale(mesh: &mut Mesh, s: f64) {
    for v in &mut mesh.vertices {
        for c in v.iter_mut() {
            *c *= s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_each_kind_and_compacts() {
        let mesh = Mesh {
            vertices: vec![
                [9.0, 9.0, 9.0], // 0: unreferenced
                [0.0, 0.0, 0.0], // 1
                [1.0, 0.0, 0.0], // 2
                [0.0, 1.0, 0.0], // 3
                [2.0, 0.0, 0.0], // 4: only in a zero-area face (collinear with 1, 2)
                [0.0, 0.0, 1.0], // 5
            ],
            faces: vec![
                [1, 2, 3],
                [3, 2, 1], // duplicate, reversed
                [2, 3, 1], // duplicate, rotated
                [1, 1, 2], // degenerate
                [1, 2, 4], // zero area
                [1, 3, 5],
                [5, 3, 1], // duplicate
            ],
        };
        let (out, report) = repair(mesh).unwrap();
        assert_eq!(
            out,
            Mesh {
                vertices: vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.0, 0.0, 1.0]
                ],
                faces: vec![[0, 1, 2], [0, 2, 3]],
            }
        );
        assert_eq!(
            report,
            RepairReport {
                unreferenced_vertices: 2,
                duplicate_faces: 3,
                degenerate_faces: 1,
                zero_area_faces: 1,
            }
        );
        assert!(!report.is_empty());
        assert_eq!(
            report.to_string(),
            "removed 2 unreferenced vertices, 3 duplicate faces, 1 degenerate face, 1 zero-area face"
        );
    }

    #[test]
    fn clean_mesh_is_unchanged() {
        let mesh = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let (out, report) = repair(mesh.clone()).unwrap();
        assert_eq!(out, mesh);
        assert!(report.is_empty());
        assert_eq!(report.to_string(), "nothing removed");
        let one = RepairReport {
            duplicate_faces: 1,
            ..Default::default()
        };
        assert_eq!(one.to_string(), "removed 1 duplicate face");
    }

    #[test]
    fn zero_area_threshold_is_scale_aware() {
        // A sliver of relative area 2.5e-16 next to a unit triangle: removed at every scale.
        let sliver = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.5, 5e-16, 0.0],
            ],
            faces: vec![[0, 1, 2], [0, 1, 3]],
        };
        // A proper triangle of absolute area 5e-19 (relative 0.25): kept at every scale.
        for s in [1.0, 1e-9, 1e6] {
            let mut m = sliver.clone();
            scale(&mut m, s);
            let (out, report) = repair(m).unwrap();
            assert_eq!(report.zero_area_faces, 1, "scale {s}");
            assert_eq!(out.faces, vec![[0, 1, 2]]);
            let mut tiny = Mesh {
                vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                faces: vec![[0, 1, 2]],
            };
            scale(&mut tiny, s * 1e-9);
            assert!(repair(tiny).unwrap().1.is_empty(), "scale {s}");
        }
    }

    #[test]
    fn errors() {
        let tri = Mesh {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            faces: vec![[0, 1, 2]],
        };
        let mut m = tri.clone();
        m.vertices[2][1] = f64::INFINITY;
        assert_eq!(
            repair(m).unwrap_err(),
            MeshError::NonFinite {
                at: Location::Vertex(2),
                value: "inf".into()
            }
        );
        let mut m = tri.clone();
        m.faces.push([0, 1, 3]);
        assert_eq!(
            repair(m).unwrap_err(),
            MeshError::IndexOutOfRange {
                at: Location::Face(1),
                index: 3,
                count: 3
            }
        );
        let mut m = tri.clone();
        m.faces = vec![[0, 0, 1], [2, 2, 2]];
        assert_eq!(repair(m).unwrap_err(), MeshError::NoFacesAfterRepair);
        let mut m = tri;
        m.vertices = vec![[1.0, 1.0, 1.0]; 3];
        assert_eq!(repair(m).unwrap_err(), MeshError::NoFacesAfterRepair);
    }

    #[test]
    fn topology_counts() {
        let mut m = Mesh {
            vertices: vec![[0.0; 3]; 10],
            faces: vec![[0, 1, 2], [2, 3, 4], [5, 6, 7]],
        };
        // {0..4} share vertex 2, {5, 6, 7} alone, 8 and 9 unused.
        assert_eq!(connected_components(&m), 2);
        m.faces.push([4, 5, 9]);
        assert_eq!(connected_components(&m), 1);
        m.faces.push([0, 1, 99]); // out of range: ignored
        assert_eq!(connected_components(&m), 1);

        // A closed tetrahedron is manifold; a fan of three faces on edge (0, 1) is not.
        let tet = Mesh {
            vertices: vec![[0.0; 3]; 5],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        assert_eq!(non_manifold_edges(&tet), 0);
        let mut fan3 = tet.clone();
        fan3.faces.push([1, 0, 4]);
        assert_eq!(non_manifold_edges(&fan3), 1);
        fan3.faces.push([4, 0, 1]);
        assert_eq!(non_manifold_edges(&fan3), 1);
        fan3.faces.push([2, 3, 4]);
        assert_eq!(non_manifold_edges(&fan3), 2);
    }

    #[test]
    fn scale_multiplies_coordinates() {
        let mut m = Mesh {
            vertices: vec![[1.0, -2.0, 0.5]],
            faces: vec![],
        };
        scale(&mut m, 4.0);
        assert_eq!(m.vertices, vec![[4.0, -8.0, 2.0]]);
    }
}

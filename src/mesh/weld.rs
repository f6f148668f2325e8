//! Vertex welding: merges vertex copies that lie (numerically) at the same place, as an STL
//! soup (three copies per facet) or an OBJ with seams needs before it is one surface.
//!
//! Deterministic and O(n) expected: a spatial hash grid of cell size `tol`, looked up in
//! vertex order, never iterated.
use super::Mesh;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Default weld tolerance, relative to the bounding-box diagonal of the vertices faces use.
///
/// Why 1e-6:
/// - **Above f32 round-off.** STL stores f32; vertex copies that an exporter computed
///   separately differ by a few units in the last place. The f32 spacing at `x` is at most
///   `2^-23·|x| ≈ 1.2e-7·|x|`, so a copy one unit off in each coordinate is
///   `≤ √3·1.2e-7·|x| ≈ 2.1e-7·|x|` away. For a shape whose bounding box holds the origin,
///   `|x| ≤ diag`, and 1e-6 covers about four units of difference; one unit is covered up to
///   about 4.8 diagonals away from the origin. (1e-7 would not even cover one unit at
///   `|x| ≈ diag`.) Farther out f32 cannot represent the shape anyway.
/// - **Far below any edge.** A 30k-vertex mesh has edges of about 1e-3 of its diagonal; the
///   shortest edge of `humans/0000.obj` (5k vertices) is 8.5e-5 of it, the closest two
///   distinct vertices too: 1e-6 is 85 times below that. A vertex merges only with a
///   representative within the tolerance (no chaining), so a run of close vertices never
///   collapses transitively.
/// - **Scale-free.** Relative to the diagonal, like `repair::ZERO_AREA_REL`.
pub const WELD_TOL_REL: f64 = 1e-6;

/// Merges vertices within `tol_rel · diag` of each other (Euclidean distance), `diag` the
/// bounding-box diagonal of the finite vertices that faces use (the same box as
/// `repair::ZERO_AREA_REL`). Returns the welded mesh and the number of vertices merged away.
///
/// Vertices are visited in index order; each one merges into the nearest earlier
/// *representative* within the tolerance (ties: the lowest index), or becomes one. So a
/// representative is the lowest index of its group, keeps its own position (no averaging),
/// and the output vertices are the representatives in index order (for a soup: the order in
/// which the faces first use them). Every merged vertex is within the tolerance of its
/// representative (no chaining). A mesh with no two vertices that close is returned
/// bit-identical.
///
/// Faces are re-indexed and kept as they are: faces that become degenerate or duplicate are
/// `repair`'s to remove. Never fails: `tol_rel <= 0`, NaN, or a diagonal that is zero or not
/// finite weld only exactly equal positions (`-0.0 == 0.0`); vertices with a non-finite
/// coordinate are never merged; a face index out of range becomes `u32::MAX` (still out of
/// range: `repair` and `clean` reject such meshes before welding).
pub fn weld(mesh: Mesh, tol_rel: f64) -> (Mesh, usize) {
    let Mesh { vertices, faces } = mesh;
    let n = vertices.len();
    let finite = |p: &[f64; 3]| p.iter().all(|c| c.is_finite());

    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &k in faces.iter().flatten() {
        if let Some(p) = vertices.get(k as usize).filter(|p| finite(p)) {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
    }
    let tol = tol_rel * diagonal(lo, hi);
    let exact = !(tol > 0.0 && tol.is_finite());

    // Representatives per cell as linked lists: `head[cell]` is the latest representative
    // inserted into the cell, `next[r]` the one inserted before it (NONE ends the list).
    const NONE: u32 = u32::MAX;
    let mut head: HashMap<u64, u32, BuildHasherDefault<Premixed>> =
        HashMap::with_capacity_and_hasher(n, Default::default());
    let mut next: Vec<u32> = vec![NONE; n];
    let mut new_index: Vec<u32> = vec![NONE; n];
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(n);
    let cell_of = |p: &[f64; 3]| -> [i64; 3] {
        // `as` saturates (and maps NaN to 0): far vertices share a cell, which only costs
        // distance checks.
        std::array::from_fn(|d| ((p[d] - lo[d]) / tol).floor() as i64)
    };
    for (i, p) in vertices.iter().enumerate() {
        let mut found: Option<(f64, u32)> = None;
        if finite(p) {
            if exact {
                let key = cell_key(p.map(|c| (c + 0.0).to_bits() as i64));
                let mut r = head.get(&key).copied().unwrap_or(NONE);
                while r != NONE && found.is_none() {
                    if vertices[r as usize] == *p {
                        found = Some((0.0, r));
                    }
                    r = next[r as usize];
                }
            } else {
                let c = cell_of(p);
                for dx in -1..=1i64 {
                    for dy in -1..=1i64 {
                        for dz in -1..=1i64 {
                            let key = cell_key([
                                c[0].saturating_add(dx),
                                c[1].saturating_add(dy),
                                c[2].saturating_add(dz),
                            ]);
                            let mut r = head.get(&key).copied().unwrap_or(NONE);
                            while r != NONE {
                                let q = vertices[r as usize];
                                // In units of tol, so squares do not overflow.
                                let d2 = (0..3).map(|d| ((p[d] - q[d]) / tol).powi(2)).sum::<f64>();
                                let better = match found {
                                    None => true,
                                    Some((best, rb)) => d2 < best || (d2 == best && r < rb),
                                };
                                if d2 <= 1.0 && better {
                                    found = Some((d2, r));
                                }
                                r = next[r as usize];
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some((_, r)) => new_index[i] = new_index[r as usize],
            None => {
                // A Mesh's vertices are indexed by u32 (the readers check the count).
                new_index[i] = out.len() as u32;
                out.push(*p);
                if finite(p) {
                    let key = if exact {
                        cell_key(p.map(|c| (c + 0.0).to_bits() as i64))
                    } else {
                        cell_key(cell_of(p))
                    };
                    if let Some(prev) = head.insert(key, i as u32) {
                        next[i] = prev;
                    }
                }
            }
        }
    }
    let merged = n - out.len();
    let faces = faces
        .into_iter()
        .map(|f| f.map(|k| new_index.get(k as usize).copied().unwrap_or(NONE)))
        .collect();
    (
        Mesh {
            vertices: out,
            faces,
        },
        merged,
    )
}

/// The length of the box diagonal `hi - lo` without overflow for large finite extents;
/// 0 for an empty box, infinite when an extent itself overflows.
fn diagonal(lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let ext: [f64; 3] = std::array::from_fn(|d| (hi[d] - lo[d]).max(0.0));
    let m = ext.iter().copied().fold(0.0, f64::max);
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * ext.iter().map(|e| (e / m).powi(2)).sum::<f64>().sqrt()
}

/// A well-mixed 64-bit key for a cell (splitmix64 finaliser over the three coordinates).
/// Two cells with one key share a list, which costs distance checks, never correctness.
fn cell_key(c: [i64; 3]) -> u64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15;
    for x in c {
        h ^= x as u64;
        h = h.wrapping_add(0x9E37_79B9_7F4A_7C15);
        h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        h ^= h >> 31;
    }
    h
}

/// Hasher for keys that are already hashes ([`cell_key`]): passes the `u64` through.
#[derive(Default)]
struct Premixed(u64);

impl Hasher for Premixed {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        // Not used by u64 keys; a plain fold keeps it correct for anything else.
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x100_0000_01B3);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = x;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::mesh::repair::scale;
    use crate::procedural::primitives::icosphere;
    use std::path::{Path, PathBuf};

    /// The soup of `mesh`: three fresh vertex copies per face, in face order.
    pub(crate) fn soup(mesh: &Mesh) -> Mesh {
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        for f in &mesh.faces {
            let k = vertices.len() as u32;
            vertices.extend(f.iter().map(|&i| mesh.vertices[i as usize]));
            faces.push([k, k + 1, k + 2]);
        }
        Mesh { vertices, faces }
    }

    /// `mesh` with its vertices renumbered in the order faces first use them (all used).
    pub(crate) fn first_use_order(mesh: &Mesh) -> Mesh {
        let mut new_index = vec![u32::MAX; mesh.vertices.len()];
        let mut vertices = Vec::new();
        let faces = mesh
            .faces
            .iter()
            .map(|f| {
                f.map(|k| {
                    if new_index[k as usize] == u32::MAX {
                        new_index[k as usize] = vertices.len() as u32;
                        vertices.push(mesh.vertices[k as usize]);
                    }
                    new_index[k as usize]
                })
            })
            .collect();
        Mesh { vertices, faces }
    }

    /// `../shared/data/humans/0000.obj` beside the repository, if present.
    pub(crate) fn humans() -> Option<Mesh> {
        let candidates = [
            PathBuf::from("/work/shared/data/humans/0000.obj"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/humans/0000.obj"),
        ];
        match candidates.iter().find(|p| p.exists()) {
            Some(p) => Some(crate::mesh::read_mesh(p).unwrap()),
            None => {
                println!("skipped humans: 0000.obj not found in {candidates:?}");
                None
            }
        }
    }

    fn bits(m: &Mesh) -> Vec<u64> {
        m.vertices.iter().flatten().map(|c| c.to_bits()).collect()
    }

    #[test]
    fn soup_welds_back_to_the_mesh() {
        let mut meshes = vec![("icosphere 3", icosphere(3))];
        meshes.extend(humans().map(|m| ("humans 0000", m)));
        for (name, mesh) in meshes {
            let s = soup(&mesh);
            let (w, merged) = weld(s.clone(), WELD_TOL_REL);
            let want = first_use_order(&mesh);
            assert_eq!(merged, s.vertices.len() - mesh.vertices.len(), "{name}");
            assert_eq!(w, want, "{name}");
            assert_eq!(bits(&w), bits(&want), "{name}");
            // Already in first-use order: exactly the mesh itself.
            let (again, merged) = weld(soup(&want), WELD_TOL_REL);
            assert_eq!((merged > 0, &again), (true, &want), "{name}");
        }
    }

    #[test]
    fn clean_meshes_are_unchanged_bit_for_bit() {
        let mut meshes = vec![icosphere(4)];
        meshes.extend(humans());
        // -0.0 and 0.0 at distinct vertices stay as written.
        meshes.push(Mesh {
            vertices: vec![[-0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, -0.0]],
            faces: vec![[0, 1, 2]],
        });
        for mesh in meshes {
            for tol in [WELD_TOL_REL, 0.0] {
                let (w, merged) = weld(mesh.clone(), tol);
                assert_eq!(merged, 0);
                assert_eq!(w, mesh);
                assert_eq!(bits(&w), bits(&mesh));
            }
        }
    }

    /// A unit right triangle plus a vertex `d` away from vertex 1, used by a second face.
    fn near_pair(d: [f64; 3]) -> Mesh {
        Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0 + d[0], d[1], d[2]],
                [1.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 2], [3, 4, 2]],
        }
    }

    #[test]
    fn merges_within_the_tolerance_only() {
        // diag = sqrt(2); the tolerance is tol_rel * sqrt(2).
        let tol = WELD_TOL_REL * 2f64.sqrt();
        for (d, merges) in [
            ([0.0, 0.0, 0.0], true),
            ([0.99 * tol, 0.0, 0.0], true),
            ([0.0, -0.99 * tol, 0.0], true),
            ([0.57 * tol, 0.57 * tol, 0.57 * tol], true), // length 0.987 tol
            ([1.01 * tol, 0.0, 0.0], false),
            ([0.0, 0.0, -1.01 * tol], false),
            ([0.58 * tol, 0.58 * tol, 0.58 * tol], false), // length 1.005 tol
            ([2.0 * tol, 0.0, 0.0], false),
        ] {
            let (w, merged) = weld(near_pair(d), WELD_TOL_REL);
            if merges {
                assert_eq!(merged, 1, "{d:?}");
                assert_eq!(w.vertices.len(), 4);
                assert_eq!(w.vertices[1], [1.0, 0.0, 0.0], "the lower index's position");
                assert_eq!(w.faces, vec![[0, 1, 2], [1, 3, 2]], "{d:?}");
            } else {
                assert_eq!((merged, w), (0, near_pair(d)), "{d:?}");
            }
        }
    }

    #[test]
    fn no_chaining_and_nearest_representative() {
        // Vertices 0, 5, 6 on a line, 0.6 tol apart: 5 joins 0; 6 is 0.6 tol from 5 but
        // 1.2 tol from 0, the representative, and stays.
        let tol = 1e-3 * 2f64.sqrt();
        let mut m = near_pair([0.0; 3]);
        m.vertices[3] = [0.0, 1.0, 0.0];
        m.vertices.push([0.6 * tol, 0.0, 0.0]);
        m.vertices.push([1.2 * tol, 0.0, 0.0]);
        m.faces.push([5, 6, 1]);
        let (w, merged) = weld(m, 1e-3);
        assert_eq!(merged, 2, "vertex 3 joins 2, vertex 5 joins 0");
        assert_eq!(w.vertices[4], [1.2 * tol, 0.0, 0.0]);
        assert_eq!(w.faces[2], [0, 4, 1]);
        // Of two representatives within reach, the nearer one wins, whatever its index.
        let m = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0 + 1.5 * tol, 0.0, 0.0],
                [1.0 + 0.9 * tol, 0.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 4], [0, 2, 4], [0, 3, 4]],
        };
        let (w, merged) = weld(m, 1e-3);
        assert_eq!(merged, 1);
        assert_eq!(
            w.faces[2],
            [0, 2, 3],
            "vertex 3 joins 2 (0.6 tol), not 1 (0.9 tol)"
        );
    }

    #[test]
    fn welding_is_scale_invariant() {
        // A soup with copies perturbed by 0.3 tol in a fixed pattern, welded at three scales.
        let mesh = icosphere(2);
        let mut s = soup(&mesh);
        let diag = 2.0 * 3f64.sqrt(); // the unit sphere's box, closely enough
        for (i, v) in s.vertices.iter_mut().enumerate() {
            let e = 0.3 * WELD_TOL_REL * diag / 3f64.sqrt();
            v[i % 3] += if i % 2 == 0 { e } else { -e };
        }
        let (base, merged) = weld(s.clone(), WELD_TOL_REL);
        assert_eq!(merged, s.vertices.len() - mesh.vertices.len());
        assert_eq!(base.faces, first_use_order(&mesh).faces);
        for k in [1e-6, 1e6] {
            let mut t = s.clone();
            scale(&mut t, k);
            let (w, m) = weld(t, WELD_TOL_REL);
            assert_eq!((m, &w.faces), (merged, &base.faces), "scale {k}");
        }
    }

    #[test]
    fn order_and_degenerate_inputs() {
        // Exact mode (tol 0) merges bitwise-equal positions and -0.0 with 0.0.
        let m = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [-0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 3], [2, 3, 1]],
        };
        let (w, merged) = weld(m, 0.0);
        assert_eq!(merged, 1);
        assert_eq!(w.faces, vec![[0, 1, 2], [0, 2, 1]]);
        // Non-finite vertices never merge; out-of-range indices stay out of range; a mesh
        // without faces welds exactly.
        let m = Mesh {
            vertices: vec![[f64::NAN; 3], [f64::NAN; 3], [0.0; 3], [0.0; 3]],
            faces: vec![[0, 1, 9]],
        };
        let (w, merged) = weld(m, WELD_TOL_REL);
        assert_eq!(merged, 1);
        assert_eq!(w.faces, vec![[0, 1, u32::MAX]]);
        // Huge extents do not overflow the diagonal.
        let m = Mesh {
            vertices: vec![
                [-1e300, 0.0, 0.0],
                [1e300, 0.0, 0.0],
                [0.0, 1e300, 0.0],
                [1e300, 0.0, 1e293],
            ],
            faces: vec![[0, 1, 2], [3, 2, 0]],
        };
        let (w, merged) = weld(m, WELD_TOL_REL);
        assert_eq!((merged, w.faces), (1, vec![[0, 1, 2], [1, 2, 0]]));
    }
}

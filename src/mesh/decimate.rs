//! Decimation as the paper's preprocessing (PAPER.md: Meshlab quadric edge collapse to 20k
//! faces), through meshoptimizer's simplifier (quadric error metric, edge collapse), and
//! the largest-component filter (by area) applied after it. Deterministic for a given input.
use super::Mesh;

/// What [`decimate`] and [`largest_component`] did, for the build log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Decimation {
    pub faces_before: usize,
    pub faces_after: usize,
}

/// Collapses edges (quadric error) until about `target_faces` faces remain; a mesh with at
/// most `target_faces` faces is returned unchanged. The simplifier only moves a vertex onto
/// another existing one, so the kept vertices keep their exact f64 coordinates (meshopt sees
/// f32 copies, used only to rank collapses). Vertices no face uses any more are dropped,
/// the others keep their relative order. The error bound is 1 (relative to the mesh
/// extent), i.e. the face count alone stops it; it may stop above the target when no
/// collapse keeps the topology valid.
pub fn decimate(mesh: &Mesh, target_faces: usize) -> (Mesh, Decimation) {
    let before = mesh.faces.len();
    if before <= target_faces {
        let d = Decimation {
            faces_before: before,
            faces_after: before,
        };
        return (mesh.clone(), d);
    }
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.map(|c| c as f32)).collect();
    let indices: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let out = meshopt::simplify_decoder(
        &indices,
        &positions,
        3 * target_faces,
        1.0,
        meshopt::SimplifyOptions::None,
        None,
    );
    let faces: Vec<[u32; 3]> = out.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let m = super::components::compact(&mesh.vertices, faces);
    let d = Decimation {
        faces_before: before,
        faces_after: m.faces.len(),
    };
    (m, d)
}

/// Keeps the connected component of largest area (faces linked through shared vertices;
/// ties: the lowest first face) and returns it with the number of components dropped: the
/// one implementation, [`components::largest_component`](super::components::largest_component),
/// with its report cut to the count. Face order and relative vertex order are kept.
pub fn largest_component(mesh: &Mesh) -> (Mesh, usize) {
    let (m, report) = super::components::largest_component(mesh);
    (m, report.dropped_components)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::{disjoint_union, icosphere, translate_mesh};

    #[test]
    fn largest_component_keeps_the_biggest_part() {
        let big = icosphere(2);
        let small = translate_mesh(&icosphere(0), [5.0, 0.0, 0.0]);
        let both = disjoint_union(&[small.clone(), big.clone()]).unwrap();
        let (m, dropped) = largest_component(&both);
        assert_eq!(dropped, 1);
        assert_eq!(m, big);
        let (same, none) = largest_component(&big);
        assert_eq!((same, none), (big, 0));
    }

    #[test]
    fn small_meshes_are_left_alone() {
        let m = icosphere(1);
        let (d, r) = decimate(&m, 1000);
        assert_eq!(d, m);
        assert_eq!(r.faces_after, m.faces.len());
    }
}

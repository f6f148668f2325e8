//! From the points' stars to triangles: their union (the reference operator's input) or
//! their consensus (a mesh).
use super::local::Stars;
use crate::mesh::Mesh;
use std::fmt;

/// Every star triangle as a face, duplicates kept: a triangle on which the stars of its three
/// corners agree appears three times. This is the polygon soup of Sharp & Crane's
/// point-cloud Laplacian (`robust_laplacian.point_cloud_laplacian`), whose operator is the
/// tufted Laplacian of this soup divided by 3.
pub fn union_mesh(points: &[[f64; 3]], stars: &Stars) -> Mesh {
    Mesh {
        vertices: points.to_vec(),
        faces: stars.tris.clone(),
    }
}

/// What [`consensus_mesh`] kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ConsensusReport {
    /// Distinct triangles in the union of the stars.
    pub candidates: usize,
    /// Triangles in all three of their corners' stars.
    pub unanimous: usize,
    /// Triangles in exactly two (kept too).
    pub majority: usize,
}

impl fmt::Display for ConsensusReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} local triangles agreed by their corners ({} by all three)",
            self.unanimous + self.majority,
            self.candidates,
            self.unanimous
        )
    }
}

/// The consensus surface: a triangle of some point's star is kept when the stars of at
/// least two of its three corners contain it (the local Delaunay triangulations of those
/// corners agree on it). Where the tangent planes of nearby points disagree (thin parts,
/// two surfaces close together, noise) a triangle gets one vote and is dropped, so the
/// result connects only points that see each other as Delaunay neighbours: a nearly
/// manifold mesh whose few gaps and fins are the mesh stage's to repair. Each kept
/// triangle appears once, oriented as in the first star (in point order) that holds it;
/// the mesh stage makes orientations consistent. Deterministic: a sort, no hashing.
pub fn consensus_mesh(points: &[[f64; 3]], stars: &Stars) -> (Mesh, ConsensusReport) {
    // (sorted corners, position in the union) for every star triangle.
    let mut all: Vec<([u32; 3], u32)> = stars
        .tris
        .iter()
        .enumerate()
        .map(|(t, tri)| {
            let mut s = *tri;
            s.sort_unstable();
            (s, t as u32)
        })
        .collect();
    all.sort_unstable();
    let mut report = ConsensusReport::default();
    let mut kept: Vec<u32> = Vec::new();
    let mut start = 0;
    while start < all.len() {
        let mut end = start + 1;
        while end < all.len() && all[end].0 == all[start].0 {
            end += 1;
        }
        report.candidates += 1;
        // A star holds a triangle at most once, so the run length is the number of votes.
        match end - start {
            1 => {}
            2 => {
                report.majority += 1;
                kept.push(all[start].1);
            }
            _ => {
                report.unanimous += 1;
                kept.push(all[start].1);
            }
        }
        start = end;
    }
    kept.sort_unstable();
    let faces = kept.iter().map(|&t| stars.tris[t as usize]).collect();
    (
        Mesh {
            vertices: points.to_vec(),
            faces,
        },
        report,
    )
}

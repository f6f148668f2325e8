//! From the points' stars to triangles: their union, the reference operator's input.
use super::local::Stars;
use crate::mesh::Mesh;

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

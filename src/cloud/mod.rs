//! Point clouds: what a scanner writes before anyone meshes it.
//!
//! A cloud is a [`crate::mesh::Mesh`] with no faces. This module holds the geometry that
//! turns one into a surface the spectral layer can take:
//! - [`knn`]: the k nearest neighbours of every point (a k-d tree, `kiddo`);
//! - [`local`]: per point a normal (PCA of its neighbours, with the reference's sign from
//!   `svd`) and the *star* of its local Delaunay triangulation in the tangent plane,
//!   Sharp & Crane 2020 §5.7, as robust-laplacian 1.1 sweeps it;
//! - [`cells`]: each point's restricted Voronoi cell on its tangent plane (its mass);
//! - [`clean`]: duplicate points merged, outlier clusters dropped, noise projected away;
//! - [`order`]: a Z-order of the points, in which the stages above work (memory locality);
//! - [`surface`]: the union of the stars (the reference operator's triangles).
pub mod cells;
pub mod clean;
pub mod delaunay;
pub mod knn;
pub mod local;
pub mod order;
pub mod surface;
mod svd;

pub use clean::{clean_cloud, CleanParams, CleanReport, Denoise};
pub use knn::{k_nearest, Neighbourhoods};
pub use local::{local_stars, normals, Stars};
pub use surface::union_mesh;

/// The neighbourhood size of Sharp & Crane's point-cloud Laplacian (`robust_laplacian`'s
/// `n_neighbors` default).
pub const DEFAULT_NEIGHBOURS: usize = 30;

/// Why a cloud cannot be turned into a surface.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudError {
    #[error("the cloud has {points} distinct points; at least {needed} are needed (cloud.neighbors + 1)")]
    TooFewPoints { points: usize, needed: usize },
    #[error("point {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("the points span no surface (they are all equal or all on one line)")]
    NoSurface,
    #[error("{0}")]
    Invalid(String),
}

/// The axis-aligned bounding box (min, max) of `points` (±∞ for none).
pub fn bounding_box(points: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    (lo, hi)
}

/// Length of the bounding-box diagonal of `points` (0 for none).
pub fn diagonal(points: &[[f64; 3]]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (lo, hi) = bounding_box(points);
    crate::vec3::dist2(lo, hi).sqrt()
}

/// Rejects a non-finite coordinate (the first one, by index).
pub fn check_finite(points: &[[f64; 3]]) -> Result<(), CloudError> {
    match points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        Some(index) => Err(CloudError::NonFinite { index }),
        None => Ok(()),
    }
}

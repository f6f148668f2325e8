//! Spectral layer: the cotangent Laplace–Beltrami operator with lumped mass
//! ([`laplacian`], PAPER.md §1) and the smallest eigenpairs of A φ = λ B φ ([`eigen`]:
//! block shift-invert Lanczos on a sparse Cholesky factor; [`dense`] for small meshes).
//! Pure numerics: no I/O. All faer calls run with `Par::Seq`; the only parallelism inside
//! one solve is `rayon::join` over fixed halves of a block (or slices), so results do not
//! depend on the thread count.
pub mod dense;
pub mod eigen;
mod factor;
pub(crate) mod lanczos;
pub mod laplacian;
mod ordering;
pub(crate) mod problem;
mod robust;
pub mod slicing;
mod stars;
mod tall;
#[doc(hidden)]
pub use tall::subtract_basis_times;

pub use eigen::{
    smallest_eigenpairs, smallest_eigenpairs_owned, EigenParams, EigenPhases, EigenStats,
    Eigenpairs,
};
pub use laplacian::{cotangent_laplacian, Laplacian};
pub use robust::{
    cloud_cotangent_laplacian, point_cloud_laplacian, robust_laplacian, DEFAULT_MOLLIFY_FACTOR,
};
pub use stars::{
    star_laplacian, star_laplacian_cells, star_laplacian_on, star_normals, NORMAL_NEIGHBOURS,
};

/// Errors of the spectral layer. Vertex and triangle indices are 0-based.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectralError {
    #[error("mesh has no vertices")]
    EmptyMesh,
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFiniteVertex { vertex: usize },
    #[error(
        "triangle {face} refers to vertex {index}, but the mesh has only {n} vertices (0-based)"
    )]
    FaceIndexOutOfRange { face: usize, index: usize, n: usize },
    #[error(
        "triangle {face} (vertices {vertices:?}) has zero area, so its cotangents are infinite"
    )]
    DegenerateTriangle { face: usize, vertices: [usize; 3] },
    #[error("vertex {vertex} belongs to no triangle: its lumped mass is zero")]
    IsolatedVertex { vertex: usize },
    #[error("the cotangent laplacian has a non-finite entry at row {row}, column {col}")]
    NonFiniteEntry { row: usize, col: usize },
    #[error("the lumped mass of vertex {vertex} is not finite")]
    NonFiniteMass { vertex: usize },
    #[error("the lumped mass of vertex {vertex} is zero (all its triangles have zero area)")]
    ZeroMass { vertex: usize },
    #[error(
        "intrinsic Delaunay flipping stopped after {flips} flips on a cover of {edges} edges \
         (safety cap)"
    )]
    DelaunayFlipLimit { flips: usize, edges: usize },
    #[error(
        "the mesh has {faces} triangles, more than the robust Laplacian's {max} (its \
         tufted cover is numbered in 32 bits): decimate or split the mesh"
    )]
    TooManyFaces { faces: usize, max: usize },
    #[error("{0}")]
    Cloud(#[from] crate::cloud::CloudError),
    #[error("malformed laplacian: {0}")]
    MalformedLaplacian(String),
    #[error("invalid eigensolver parameter: {0}")]
    InvalidParams(String),
    #[error("{k} eigenpairs requested but the operator has only {n} rows (k must be below n)")]
    TooManyEigenpairs { k: usize, n: usize },
    #[error(
        "cholesky factorisation of A - σB failed for σ = {shift:e}: the matrix is not positive \
         definite; the shift may be too large (it must lie below the smallest eigenvalue, e.g. -1e-5)"
    )]
    NotPositiveDefinite { shift: f64 },
    /// The solve would hold more than the memory available ([`eigen::memory_estimate`]),
    /// checked after the symbolic analysis and before any numeric factorisation.
    #[error(
        "the eigensolver needs about {needed_mib} MiB for {n} vertices and k = {k} (the \
         sparse factor holds {factor_entries} values), but only {available_mib} MiB are \
         available: lower eigen.k or simplify the mesh"
    )]
    OutOfMemory {
        n: usize,
        k: usize,
        factor_entries: usize,
        needed_mib: u64,
        available_mib: u64,
    },
    #[error("sparse cholesky factorisation failed: {0}")]
    Factorization(String),
    #[error(
        "no convergence after {restarts} restarts: eigenpair {pair} (0-based, ascending) has \
         relative residual {residual:.3e} above the tolerance {tol:.1e}"
    )]
    NoConvergence {
        restarts: usize,
        pair: usize,
        residual: f64,
        tol: f64,
    },
    #[error("the dense symmetric eigensolver did not converge")]
    DenseNoConvergence,
    #[error(
        "spectrum slice [{lower:e}, {upper:e}): the inertia count says {count} eigenvalues, \
         the Lanczos iteration found {found}"
    )]
    InertiaMismatch {
        lower: f64,
        upper: f64,
        count: usize,
        found: usize,
    },
    /// λ = 0 has multiplicity at least `components` ≥ k (one per connected component of
    /// the stiffness graph): the k smallest pairs would be an arbitrary basis of the null
    /// space. Raised by [`smallest_eigenpairs`] and [`slicing::sliced_eigenpairs`] before
    /// any factorisation.
    #[error(
        "the Laplacian has {components} connected components, so the eigenvalue 0 has \
         multiplicity at least {components} >= k = {k} and the {k} smallest eigenpairs would \
         be an arbitrary basis of its null space: set mesh.components = \"largest\" (the \
         default) or lower eigen.k"
    )]
    TooManyComponents { components: usize, k: usize },
    /// The inertia count at the top of the sliced range exceeds what a sliced solve holds
    /// ([`slicing::max_sliced_count`]): a cluster far wider than k straddles λ_k.
    /// [`smallest_eigenpairs`] then solves from one shift instead.
    #[error(
        "the inertia count says {count} eigenvalues below {upper:e}, more than the {max} a \
         sliced solve for k = {k} may hold (a cluster of repeated eigenvalues straddles \
         the k-th); solve with one slice"
    )]
    SliceCountTooLarge {
        count: usize,
        upper: f64,
        k: usize,
        max: usize,
    },
}

#[cfg(test)]
mod robust_cloud_tests;
#[cfg(test)]
mod tests;

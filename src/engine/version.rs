//! Algorithm versions: bump one when its stage's output changes for the same inputs.
pub const MESH: u32 = 4;
/// The point-cloud stage (stored under the `mesh` stage: a cleaned cloud is a mesh without
/// faces).
pub const CLOUD: u32 = 2;
pub const LAPLACIAN: u32 = 1;
pub const EIGEN: u32 = 5;
pub const WKS: u32 = 3;
pub const SIHKS: u32 = 3;
pub const HKS: u32 = 3;
pub const POOLED: u32 = 1;
pub const LMNN: u32 = 2;
pub const METRICS: u32 = 1;
pub const IMPORT: u32 = 1;
pub const SEARCH: u32 = 2;
pub const TRIAL: u32 = 2;
pub const SCALE: u32 = 1;
pub const THUMBNAIL: u32 = 1;
pub const QUERY_INDEX: u32 = 2;
pub const DATABASE: u32 = 1;

/// Every stage version above (the query index is keyed by them all).
pub const ALL: [u32; 16] = [
    MESH, CLOUD, LAPLACIAN, EIGEN, WKS, SIHKS, HKS, POOLED, LMNN, METRICS, IMPORT, SEARCH, TRIAL,
    SCALE, THUMBNAIL, DATABASE,
];

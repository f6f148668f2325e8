//! csd: non-rigid 3D shape retrieval with the Combined Spectral Descriptor and LMNN
//! (Chiotellis et al., ECCV 2016), built as an incremental, content-addressed dataflow.
//!
//! Layers, each depending only on those above it in this list:
//! - [`atomic_file`]: atomic writes whose files honour the umask.
//! - [`disjoint_sets`]: union–find, for connected components.
//! - [`linalg`]: the small dense matrix type and the row-halves matrix product shared by
//!   the numeric layers.
//! - [`mesh`]: mesh I/O, checks and repairs, class labels.
//! - [`procedural`]: generated datasets (demo humanoids, blobs, primitives).
//! - [`render`]: CPU thumbnails of meshes (canonical view, z-buffer, Lambert, PNG).
//! - [`spectral`]: cotangent Laplace–Beltrami operator and its smallest eigenpairs.
//! - [`descriptors`]: HKS, WKS, siHKS point descriptors and area-weighted pooling.
//! - [`learn`]: LMNN metric learning and kNN classification.
//! - [`eval`]: stratified splits and SHREC'14 retrieval metrics.
//! - [`engine`]: pipeline config, content-addressed store, salsa queries, builds.
//! - [`cli`]: argument parsing and printing only.
pub mod atomic_file;
pub mod bench;
pub mod cli;
pub mod cloud;
pub mod descriptors;
pub mod disjoint_sets;
pub mod engine;
pub mod eval;
pub mod learn;
pub mod linalg;
pub mod mesh;
pub mod procedural;
pub mod render;
pub mod report;
pub mod spectral;
pub mod vec3;

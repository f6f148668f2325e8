//! Triangle meshes: reading OBJ/OFF/PLY/STL, validation and standard repairs, class labels,
//! and the procedural demo dataset. No numerics beyond what checks need.
use serde::{Deserialize, Serialize};

pub mod blob;
pub mod clean;
pub mod components;
pub mod decimate;
pub mod demo;
pub mod format;
pub mod holes;
mod isosurface;
pub mod labels;
mod obj;
mod off;
mod ply;
pub mod primitives;
pub mod repair;
pub(crate) mod sdf;
mod stl;
pub mod weld;
pub mod write;

pub use format::{parse_mesh, read_mesh, Location, MeshError, MeshFormat};
pub use labels::{labels_from_regex, parse_cla, ClassLabels, LabelError};
pub use repair::{connected_components, non_manifold_edges, repair, scale, RepairReport};
pub use write::{
    write_obj, write_off, write_ply_ascii, write_ply_binary, write_stl_ascii, write_stl_binary,
};

/// A triangle mesh. Indices are 0-based into `vertices`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
}

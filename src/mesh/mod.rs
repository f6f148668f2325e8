//! Triangle meshes as files hold them: reading OBJ/OFF/PLY/STL and the point cloud formats
//! XYZ/PCD (a file with vertices and no faces is a point cloud, a `Mesh` without faces),
//! validation, standard repairs, welding, components, hole filling, decimation, class labels
//! and writing. No numerics beyond what checks and repairs need; generated shapes live in
//! `procedural`.
use serde::{Deserialize, Serialize};

pub mod clean;
pub mod components;
pub mod decimate;
mod error;
pub mod format;
pub mod holes;
pub mod labels;
mod obj;
mod off;
mod parse;
mod pcd;
mod ply;
pub mod probe;
pub mod repair;
mod stl;
pub mod weld;
pub mod write;
mod xyz;

pub use error::{Location, MeshError};
pub use format::{parse_mesh, read_mesh, MeshFormat};
pub use labels::{labels_from_regex, parse_cla, ClassLabels, LabelError};
pub use repair::{connected_components, non_manifold_edges, repair, scale, RepairReport};
pub use write::{
    write_obj, write_off, write_pcd_ascii, write_pcd_binary, write_ply_ascii, write_ply_binary,
    write_stl_ascii, write_stl_binary, write_xyz,
};

/// A triangle mesh, or a point cloud when `faces` is empty. Indices are 0-based into
/// `vertices`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
}

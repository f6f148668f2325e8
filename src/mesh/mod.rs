//! Triangle meshes: reading OBJ/OFF/PLY, validation and standard repairs, class labels,
//! and the procedural demo dataset. No numerics beyond what checks need.
use serde::{Deserialize, Serialize};

/// A triangle mesh. Indices are 0-based into `vertices`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
}

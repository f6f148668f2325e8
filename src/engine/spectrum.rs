//! `csd spectrum` and `csd render`: one mesh file through the mesh stage, then its smallest
//! eigenvalues or its picture, without the cache.
use crate::engine::config::{CloudCfg, EigenCfg, LaplacianCfg, MeshCfg};
use crate::engine::queries::{laplacian_of, prepare_shape};
use crate::mesh::{self, MeshFormat};
use crate::spectral;

pub struct Spectrum {
    pub vertices: usize,
    pub faces: usize,
    pub eigenvalues: Vec<f64>,
    /// Repairs applied (one line each).
    pub notes: Vec<String>,
}

/// Runs the pipeline's mesh stage (`mesh`: weld, repairs, components, holes) on the file,
/// scales it, builds the `laplacian` operator and solves for the `k` smallest eigenpairs.
/// Errors are one line without the path (the caller prefixes it).
#[allow(clippy::too_many_arguments)]
pub fn spectrum(
    path: &std::path::Path,
    k: usize,
    scale: f64,
    shift: f64,
    slices: usize,
    mesh_cfg: &MeshCfg,
    cloud_cfg: &CloudCfg,
    laplacian: &LaplacianCfg,
) -> Result<Spectrum, String> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(format!("--scale must be a finite number > 0, got {scale}"));
    }
    let (mut m, notes) = prepared_mesh(path, mesh_cfg, cloud_cfg)?;
    mesh::repair::scale(&mut m, scale);
    let n = m.vertices.len();
    if k == 0 || k >= n {
        return Err(format!(
            "--k {k} must be in 1..{n} (the {} has {n} {})",
            if m.faces.is_empty() { "cloud" } else { "mesh" },
            if m.faces.is_empty() {
                "points"
            } else {
                "vertices"
            }
        ));
    }
    let lap = laplacian_of(&m, laplacian, cloud_cfg).map_err(|e| e.to_string())?;
    // The solve is most of the peak memory on a large mesh: the mesh is not needed in it.
    let faces = m.faces.len();
    drop(m);
    let params = EigenCfg {
        k,
        shift,
        slices,
        ..EigenCfg::default()
    }
    .params();
    let pairs = spectral::smallest_eigenpairs_owned(lap, &params).map_err(|e| e.to_string())?;
    Ok(Spectrum {
        vertices: n,
        faces,
        eigenvalues: pairs.values,
        notes,
    })
}

/// Reads a mesh file and runs the pipeline's mesh stage on it (weld, repairs, components,
/// holes), or the point-cloud stage on a file without faces, returning the mesh (for a
/// cloud: the cleaned points, no faces) and the notes. Errors are one line without the path.
pub fn prepared_mesh(
    path: &std::path::Path,
    mesh_cfg: &MeshCfg,
    cloud_cfg: &CloudCfg,
) -> Result<(mesh::Mesh, Vec<String>), String> {
    let format = MeshFormat::from_path(path)
        .ok_or("unknown mesh format (expected .obj, .off, .ply or .stl)")?;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let raw = mesh::parse_mesh(&bytes, format).map_err(|e| e.to_string())?;
    let mut notes = Vec::new();
    let at = path.display().to_string();
    let m = prepare_shape(raw, mesh_cfg, cloud_cfg, &at, &mut notes).map_err(|e| e.message)?;
    Ok((m, notes))
}

/// A mesh file's picture (`csd render`): PNG bytes and the mesh stage's notes.
pub struct Rendered {
    pub png: Vec<u8>,
    pub notes: Vec<String>,
}

/// The mesh stage on the file, then [`crate::render::render_png`] in the canonical view:
/// the same picture as the thumbnail stage draws for this file and `[mesh]` section.
pub fn render_file(
    path: &std::path::Path,
    mesh_cfg: &MeshCfg,
    cloud_cfg: &CloudCfg,
    view: &crate::render::ViewParams,
) -> Result<Rendered, String> {
    let (m, notes) = prepared_mesh(path, mesh_cfg, cloud_cfg)?;
    let png = crate::render::render_png(&m, view).map_err(|e| e.to_string())?;
    Ok(Rendered { png, notes })
}

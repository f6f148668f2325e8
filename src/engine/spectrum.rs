//! `csd spectrum`: one mesh's smallest eigenvalues, without the cache.
use crate::engine::config::EigenCfg;
use crate::mesh::{self, MeshFormat};
use crate::spectral;

pub struct Spectrum {
    pub vertices: usize,
    pub faces: usize,
    pub eigenvalues: Vec<f64>,
    /// Repairs applied (one line each).
    pub notes: Vec<String>,
}

/// Reads, repairs and scales the mesh, then solves for the `k` smallest eigenpairs.
/// Errors are one line without the path (the caller prefixes it).
pub fn spectrum(
    path: &std::path::Path,
    k: usize,
    scale: f64,
    shift: f64,
    slices: usize,
) -> Result<Spectrum, String> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(format!("--scale must be a finite number > 0, got {scale}"));
    }
    let format = MeshFormat::from_path(path)
        .ok_or("unknown mesh format (expected .obj, .off, .ply or .stl)")?;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let raw = mesh::parse_mesh(&bytes, format).map_err(|e| e.to_string())?;
    let (mut m, report) = mesh::repair::repair(raw).map_err(|e| e.to_string())?;
    let mut notes = Vec::new();
    if !report.is_empty() {
        notes.push(format!("{}: repaired: {report}", path.display()));
    }
    mesh::repair::scale(&mut m, scale);
    let n = m.vertices.len();
    if k == 0 || k >= n {
        return Err(format!(
            "--k {k} must be in 1..{n} (the mesh has {n} vertices)"
        ));
    }
    let lap = spectral::cotangent_laplacian(&m).map_err(|e| e.to_string())?;
    let params = EigenCfg {
        k,
        shift,
        slices,
        ..EigenCfg::default()
    }
    .params();
    let pairs = spectral::smallest_eigenpairs(&lap, &params).map_err(|e| e.to_string())?;
    Ok(Spectrum {
        vertices: n,
        faces: m.faces.len(),
        eigenvalues: pairs.values,
        notes,
    })
}

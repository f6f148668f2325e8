//! Cotangent Laplace–Beltrami operator with lumped mass (PAPER.md §1).
use super::SpectralError;
use crate::mesh::Mesh;
use crate::vec3::{cross, dot, norm, sub};
use serde::{Deserialize, Serialize};
use sprs::CsMat;

/// Discrete Laplace–Beltrami operator of a triangle mesh: the generalised eigenproblem
/// `stiffness · φ = λ · diag(mass) · φ` (PAPER.md §1). Indices are 0-based vertex indices.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Laplacian {
    /// Cotangent stiffness A: n×n, CSC, symmetric with both triangles stored, positive
    /// semi-definite, every row summing to zero; the diagonal is always stored.
    pub stiffness: CsMat<f64>,
    /// Lumped (diagonal) mass B: `mass[i]` = one third of the total area of the triangles
    /// incident to vertex i. Strictly positive.
    pub mass: Vec<f64>,
}

impl Laplacian {
    /// Number of vertices n.
    pub fn n(&self) -> usize {
        self.mass.len()
    }
}

/// Builds the cotangent Laplacian of `mesh` (PAPER.md §1, 0-based indices):
///
/// - A_ij = −(cot α_ij + cot β_ij)/2 for every edge (i, j), α_ij and β_ij the angles opposite
///   the edge in its incident triangles. A boundary edge has one such angle; a non-manifold
///   edge sums over all its incident triangles.
/// - A_ii = −Σ_{j≠i} A_ij (rows sum to zero).
/// - B_ii = (Σ areas of the triangles incident to i)/3.
///
/// The cotangent of the angle at corner c of triangle (c, a, b) is
/// ((a−c)·(b−c)) / ‖(a−c)×(b−c)‖. Assembly is deterministic: the per-triangle contributions
/// are stably sorted by (column, row) and duplicates summed in triangle order, so A is
/// bitwise symmetric.
///
/// Errors: no vertices, a non-finite coordinate, a face index out of range, a triangle of
/// zero area (its cotangents would be infinite), a vertex in no triangle (zero mass), or a
/// non-finite entry in the result.
pub fn cotangent_laplacian(mesh: &Mesh) -> Result<Laplacian, SpectralError> {
    let n = mesh.vertices.len();
    if n == 0 {
        return Err(SpectralError::EmptyMesh);
    }
    if let Some(vertex) = mesh
        .vertices
        .iter()
        .position(|p| !p.iter().all(|x| x.is_finite()))
    {
        return Err(SpectralError::NonFiniteVertex { vertex });
    }

    // Off-diagonal contributions (col, row, value), six per triangle.
    let mut triplets: Vec<(usize, usize, f64)> = Vec::with_capacity(6 * mesh.faces.len());
    let mut mass = vec![0.0f64; n];
    for (face, f) in mesh.faces.iter().enumerate() {
        let mut idx = [0usize; 3];
        for (slot, &v) in idx.iter_mut().zip(f.iter()) {
            let v = v as usize;
            if v >= n {
                return Err(SpectralError::FaceIndexOutOfRange { face, index: v, n });
            }
            *slot = v;
        }
        let p = idx.map(|i| mesh.vertices[i]);
        let double_area = norm(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        if double_area == 0.0 || !double_area.is_finite() {
            return Err(SpectralError::DegenerateTriangle {
                face,
                vertices: idx,
            });
        }
        for c in 0..3 {
            let (a, b) = ((c + 1) % 3, (c + 2) % 3);
            let cot = dot(sub(p[a], p[c]), sub(p[b], p[c])) / double_area;
            let w = -0.5 * cot;
            triplets.push((idx[b], idx[a], w));
            triplets.push((idx[a], idx[b], w));
        }
        let third = double_area / 6.0;
        for &i in &idx {
            mass[i] += third;
        }
    }
    if let Some(vertex) = mass.iter().position(|&m| m <= 0.0) {
        return Err(SpectralError::IsolatedVertex { vertex });
    }

    // Stable sort keeps triangle order among duplicates: fixed summation order.
    assemble(n, triplets, mass)
}

/// The operator from off-diagonal contributions (col, row, value) and the lumped mass:
/// stably sorts the triplets and sums duplicates in their given order (so a caller that
/// pushes (i, j) and (j, i) together gets a bitwise symmetric A), sets each diagonal to minus
/// its column's off-diagonal sum, and checks that every entry and mass is finite.
pub(super) fn assemble(
    n: usize,
    triplets: Vec<(usize, usize, f64)>,
    mass: Vec<f64>,
) -> Result<Laplacian, SpectralError> {
    assemble_from(n, || triplets.iter().copied(), mass)
}

/// [`assemble`] from a source of triplets read twice (a counting pass, then the fill), so
/// that a caller with many of them (the robust Laplacian's cover) need not hold them all.
pub(super) fn assemble_from<I: Iterator<Item = (usize, usize, f64)>>(
    n: usize,
    triplets: impl Fn() -> I,
    mass: Vec<f64>,
) -> Result<Laplacian, SpectralError> {
    // The triplets in the order of a stable sort by (column, row), duplicates in their
    // given order (the order their sums below run in): bucketed by column (stable), then
    // each column's few entries sorted by row (stable). The same order as one stable sort
    // of all of them, in O(n + T) instead of O(T log T).
    let triplets = || triplets().filter(|&(c, _, _)| c < n);
    let mut first = vec![0usize; n + 1];
    for (c, _, _) in triplets() {
        first[c + 1] += 1;
    }
    for c in 0..n {
        first[c + 1] += first[c];
    }
    let mut fill = first.clone();
    let mut by_col = vec![(0usize, 0.0f64); first[n]];
    for (c, r, v) in triplets() {
        by_col[fill[c]] = (r, v);
        fill[c] += 1;
    }
    drop(fill);
    let mut indptr = Vec::with_capacity(n + 1);
    let mut indices = Vec::with_capacity(by_col.len() / 2 + n);
    let mut data = Vec::with_capacity(by_col.len() / 2 + n);
    indptr.push(0usize);
    for col in 0..n {
        // Merge this column's off-diagonals, then insert the diagonal in row order.
        let entries = &mut by_col[first[col]..first[col + 1]];
        entries.sort_by_key(|&(r, _)| r);
        let start = indices.len();
        let mut t = 0usize;
        while t < entries.len() {
            let (row, mut v) = entries[t];
            t += 1;
            while t < entries.len() && entries[t].0 == row {
                v += entries[t].1;
                t += 1;
            }
            indices.push(row);
            data.push(v);
        }
        let diag: f64 = -data[start..].iter().sum::<f64>();
        let pos = start + indices[start..].partition_point(|&r| r < col);
        indices.insert(pos, col);
        data.insert(pos, diag);
        indptr.push(indices.len());
    }
    for col in 0..n {
        for p in indptr[col]..indptr[col + 1] {
            if !data[p].is_finite() {
                return Err(SpectralError::NonFiniteEntry {
                    row: indices[p],
                    col,
                });
            }
        }
    }
    if let Some(vertex) = mass.iter().position(|m| !m.is_finite()) {
        return Err(SpectralError::NonFiniteMass { vertex });
    }
    let stiffness = CsMat::try_new_csc((n, n), indptr, indices, data)
        .map_err(|(_, _, _, e)| SpectralError::MalformedLaplacian(e.to_string()))?;
    Ok(Laplacian { stiffness, mass })
}

//! What a raw cloud needs before its operator: duplicate points merged, outlier clusters
//! dropped, noise projected onto a fitted surface.
use super::knn::{k_nearest, Neighbourhoods};
use super::local::{pca_normal_of, tangent_basis};
use super::{check_finite, diagonal, CloudError};
use crate::disjoint_sets::DisjointSets;
use rayon::prelude::*;
use std::fmt;

/// Points within this fraction of the bounding-box diagonal are one point (the mesh
/// stage's weld tolerance, `mesh::weld::WELD_TOL_REL`).
pub const MERGE_TOL_REL: f64 = crate::mesh::weld::WELD_TOL_REL;

/// A point's *spacing* s_i is its distance to its 4th nearest neighbour.
pub const SPACING_RANK: usize = 4;
/// Two points are linked when one is among the other's 10 nearest neighbours and their
/// distance is at most 3·min(s_i, s_j).
pub const LINK_NEIGHBOURS: usize = 10;
pub const LINK_FACTOR: f64 = 3.0;

/// Settings of [`clean_cloud`] (the pipeline's `[cloud]` section).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanParams {
    /// Neighbourhood size of the surface fit.
    pub neighbours: usize,
    /// Keep only the largest linked cluster (`cloud.components = "largest"`).
    pub largest_cluster: bool,
    /// Passes of the surface projection (0: none).
    pub denoise: usize,
}

/// What [`clean_cloud`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanReport {
    pub points_in: usize,
    pub merged: usize,
    pub dropped_clusters: usize,
    pub dropped_points: usize,
}

impl CleanReport {
    pub fn is_empty(&self) -> bool {
        self.merged == 0 && self.dropped_clusters == 0
    }
}

impl fmt::Display for CleanReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if self.merged > 0 {
            parts.push(format!("merged {} duplicate points", self.merged));
        }
        if self.dropped_clusters > 0 {
            parts.push(format!(
                "dropped {} outlier cluster(s) of {} point(s) in all",
                self.dropped_clusters, self.dropped_points
            ));
        }
        f.write_str(&parts.join(", "))
    }
}

/// Cleans a cloud, in this order:
/// 1. **Duplicates.** Points within [`MERGE_TOL_REL`] of the bounding-box diagonal of an
///    earlier point merge into it (the earliest keeps its position).
/// 2. **Outliers** (`largest_cluster`). Points are linked when one is among the other's
///    [`LINK_NEIGHBOURS`] nearest and their distance is at most [`LINK_FACTOR`]·min(s_i, s_j),
///    s the distance to the [`SPACING_RANK`]-th neighbour: the threshold follows the local
///    density, so a sparse region stays linked to itself while an isolated point (whose
///    neighbours are all much closer to each other than to it) or a small floating cluster
///    is cut off. The largest linked cluster (most points, ties: lowest first index) is kept.
/// 3. **Noise** (`denoise` passes). Each point moves to the weighted least-squares quadric
///    height field h(u, v) = a + bu + cv + du² + euv + fv² fitted to its `neighbours`
///    nearest in the frame of their principal plane (weights (1 − r²/R²)², R just beyond
///    the farthest neighbour), at its own (u, v): noise across the surface is averaged
///    away while curvature is kept (a plane fit would flatten it). A move is capped at R;
///    an ill-conditioned fit uses the plane instead. All points move at once (from the
///    previous pass's positions), so the result does not depend on the order.
pub fn clean_cloud(
    points: &[[f64; 3]],
    params: &CleanParams,
) -> Result<(Vec<[f64; 3]>, CleanReport), CloudError> {
    check_finite(points)?;
    let mut report = CleanReport {
        points_in: points.len(),
        ..Default::default()
    };
    let pts = merge_duplicates(points);
    report.merged = points.len() - pts.len();
    let needed = params.neighbours.max(LINK_NEIGHBOURS) + 1;
    if pts.len() < needed {
        return Err(CloudError::TooFewPoints {
            points: pts.len(),
            needed,
        });
    }
    // One neighbour query serves the cluster rule (a prefix of each row) and, when no
    // point is dropped, the first projection pass.
    let mut pts = pts;
    let mut nb = None;
    if params.largest_cluster {
        let all = k_nearest(&pts, params.neighbours.max(LINK_NEIGHBOURS))?;
        let (keep, clusters) = largest_cluster(&all);
        if clusters > 1 {
            report.dropped_clusters = clusters - 1;
            report.dropped_points = pts.len() - keep.len();
            pts = keep.iter().map(|&i| pts[i]).collect();
            if pts.len() < needed {
                return Err(CloudError::TooFewPoints {
                    points: pts.len(),
                    needed,
                });
            }
        } else if all.k == params.neighbours {
            nb = Some(all);
        }
    }
    for _ in 0..params.denoise {
        let nb = match nb.take() {
            Some(nb) => nb,
            None => k_nearest(&pts, params.neighbours)?,
        };
        pts = project(&pts, &nb);
    }
    Ok((pts, report))
}

/// Step 1 of [`clean_cloud`].
pub fn merge_duplicates(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let n = points.len();
    let tol = MERGE_TOL_REL * diagonal(points);
    let k = 8.min(n.saturating_sub(1));
    let Ok(nb) = k_nearest(points, k) else {
        return points.to_vec();
    };
    let mut rep: Vec<u32> = (0..n as u32).collect();
    for i in 0..n {
        for (&j, &d) in nb.of(i).iter().zip(nb.dist_of(i)) {
            if d > tol {
                break;
            }
            if (j as usize) < i {
                rep[i] = rep[j as usize];
                break;
            }
        }
    }
    (0..n)
        .filter(|&i| rep[i] as usize == i)
        .map(|i| points[i])
        .collect()
}

/// Step 2 of [`clean_cloud`]: the indices of the largest linked cluster, ascending, and the
/// number of clusters.
pub fn largest_cluster(nb: &Neighbourhoods) -> (Vec<usize>, usize) {
    let n = nb.len();
    let rank = SPACING_RANK.min(nb.k) - 1;
    let s: Vec<f64> = (0..n).map(|i| nb.dist_of(i)[rank]).collect();
    let mut sets = DisjointSets::new(n);
    for i in 0..n {
        for (&j, &d) in nb.of(i).iter().zip(nb.dist_of(i)).take(LINK_NEIGHBOURS) {
            if d <= LINK_FACTOR * s[i].min(s[j as usize]) {
                sets.union(i, j as usize);
            }
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n {
        size[sets.find(i)] += 1;
    }
    let clusters = size.iter().filter(|&&c| c > 0).count();
    // The largest; ties go to the root found first (the lowest first index).
    let mut best = 0;
    for i in 0..n {
        let r = sets.find(i);
        if size[r] > size[best] {
            best = r;
        }
    }
    let best = sets.find(best);
    let keep = (0..n).filter(|&i| sets.find(i) == best).collect();
    (keep, clusters)
}

/// One pass of step 3 of [`clean_cloud`].
fn project(points: &[[f64; 3]], nb: &Neighbourhoods) -> Vec<[f64; 3]> {
    (0..points.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| project_one(points, i, nb.of(i), nb.dist_of(i)))
        .collect()
}

fn project_one(points: &[[f64; 3]], i: usize, of: &[u32], dist: &[f64]) -> [f64; 3] {
    let p = points[i];
    let r = dist.last().copied().unwrap_or(0.0) * 1.01;
    if r.is_nan() || r <= 0.0 {
        return p;
    }
    let n = pca_normal_of(points, i, of);
    let (bx, by) = tangent_basis(n);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // Normal equations of the weighted fit in coordinates scaled by R.
    let mut ata = [[0.0f64; 6]; 6];
    let mut atb = [0.0f64; 6];
    let (mut wsum, mut hsum) = (0.0, 0.0);
    for (&j, &d) in of.iter().zip(dist) {
        let q = points[j as usize];
        let v = [(q[0] - p[0]) / r, (q[1] - p[1]) / r, (q[2] - p[2]) / r];
        let (u, w, h) = (dot(v, bx), dot(v, by), dot(v, n));
        let t = 1.0 - (d / r) * (d / r);
        let wt = t * t;
        let row = [1.0, u, w, u * u, u * w, w * w];
        for a in 0..6 {
            for b in 0..6 {
                ata[a][b] += wt * row[a] * row[b];
            }
            atb[a] += wt * row[a] * h;
        }
        wsum += wt;
        hsum += wt * h;
    }
    if wsum.is_nan() || wsum <= 0.0 {
        return p;
    }
    let height = solve6(ata, atb).map_or(hsum / wsum, |c| c[0]);
    let height = height.clamp(-1.0, 1.0) * r;
    [
        p[0] + height * n[0],
        p[1] + height * n[1],
        p[2] + height * n[2],
    ]
}

/// Solves the symmetric positive definite 6×6 system by Cholesky; `None` when a pivot falls
/// below 10⁻¹⁰ of the largest diagonal entry (neighbours too close to a line for a quadric).
fn solve6(a: [[f64; 6]; 6], b: [f64; 6]) -> Option<[f64; 6]> {
    let scale = (0..6).map(|i| a[i][i]).fold(0.0, f64::max);
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 1e-10 * scale {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; 6];
    for i in 0..6 {
        y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        x[i] = (y[i] - (i + 1..6).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

//! What a raw cloud needs before its operator: duplicate points merged, outlier clusters
//! dropped, noise projected onto a fitted surface.
use super::knn::{k_nearest, restrict, Neighbourhoods};
use super::local::{pca_normal_of, pca_plane, tangent_basis};
use super::order::SpatialOrder;
use super::{check_finite, diagonal, CloudError};
use crate::disjoint_sets::DisjointSets;
use crate::vec3::{dot, sub};
use rayon::prelude::*;
use std::fmt;

/// Points within this fraction of the bounding-box diagonal are one point (the mesh
/// stage's weld tolerance, `mesh::weld::WELD_TOL_REL`).
pub const MERGE_TOL_REL: f64 = crate::mesh::weld::WELD_TOL_REL;

/// A point's *spacing* s_i is its distance to its 4th nearest neighbour.
pub const SPACING_RANK: usize = 4;
/// Two points are linked when each is among the other's 10 nearest neighbours and their
/// distance is at most 3·min(s_i, s_j).
pub const LINK_NEIGHBOURS: usize = 10;
pub const LINK_FACTOR: f64 = 3.0;
/// A point is off the surface when its distance to the plane of its [`LINK_NEIGHBOURS`]
/// nearest exceeds this fraction of its mean distance to them.
pub const OFF_SURFACE_RATIO: f64 = 0.75;

/// A projection whose corrections of neighbouring points correlate less than this is
/// taken to be averaging noise away ([`Denoise::Auto`], [`coherence`]). Measured on the
/// humans as clouds of 4,000–9,000 points (300 each): clean area-uniform clouds 0.17–0.33,
/// the meshes' own vertices (dense on face and hands) 0.18–0.42, with Gaussian noise of
/// 0.2% of the diagonal and 1% outliers −0.08–0.02; 0.1% noise about −0.05, 0.05% noise
/// 0.08–0.16 (where the projection changes little either way).
pub const NOISE_COHERENCE_MAX: f64 = 0.1;
/// The neighbours of a point whose corrections [`coherence`] compares with its own.
pub const COHERENCE_NEIGHBOURS: usize = 3;

/// Step 3 of [`clean_cloud`]: whether the points are projected onto their fitted surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Denoise {
    /// One pass where the cloud is noisy: the pass is computed and kept only when its
    /// corrections of neighbouring points are unalike ([`coherence`] below
    /// [`NOISE_COHERENCE_MAX`]).
    Auto,
    /// This many passes, noisy or not (0: none).
    Passes(usize),
}

/// Settings of [`clean_cloud`] (the pipeline's `[cloud]` section).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanParams {
    /// Neighbourhood size of the surface fit.
    pub neighbours: usize,
    /// Keep only the largest linked cluster (`cloud.components = "largest"`).
    pub largest_cluster: bool,
    /// The surface projection.
    pub denoise: Denoise,
}

/// What [`clean_cloud`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CleanReport {
    pub points_in: usize,
    pub merged: usize,
    pub dropped_clusters: usize,
    pub dropped_points: usize,
    /// Points dropped by the off-surface rule.
    pub off_surface: usize,
    /// With [`Denoise::Auto`]: the first pass's [`coherence`] and whether it was kept.
    pub noise: Option<NoiseCheck>,
}

/// What [`Denoise::Auto`] measured and decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseCheck {
    pub coherence: f64,
    pub projected: bool,
}

impl CleanReport {
    pub fn is_empty(&self) -> bool {
        self.merged == 0
            && self.dropped_clusters == 0
            && self.off_surface == 0
            && self.noise.is_none()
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
        if self.off_surface > 0 {
            parts.push(format!(
                "dropped {} isolated point(s) off the surface",
                self.off_surface
            ));
        }
        if let Some(c) = self.noise {
            parts.push(if c.projected {
                format!(
                    "noise found (neighbouring corrections correlate {:.2} < {NOISE_COHERENCE_MAX}): projected once",
                    c.coherence
                )
            } else {
                format!(
                    "no noise found (neighbouring corrections correlate {:.2} ≥ {NOISE_COHERENCE_MAX}): points left in place",
                    c.coherence
                )
            });
        }
        f.write_str(&parts.join(", "))
    }
}

/// Cleans a cloud, in this order:
/// 1. **Duplicates.** Points within [`MERGE_TOL_REL`] of the bounding-box diagonal of an
///    earlier point merge into it (the earliest keeps its position).
/// 2. **Outliers** (`largest_cluster`). Points are linked when each is among the other's
///    [`LINK_NEIGHBOURS`] nearest and their distance is at most [`LINK_FACTOR`]·min(s_i, s_j),
///    s the distance to the [`SPACING_RANK`]-th neighbour: the threshold follows the local
///    density, so a sparse region stays linked to itself while an isolated point (whose
///    neighbours are all much closer to each other than to it) or a small floating cluster
///    is cut off. Both ways, because outliers are sparse: with one way, a chain of them
///    links outwards from one near the surface, each to the next, their threshold growing
///    with their sparseness. The largest linked cluster (most points, ties: lowest first index) is kept.
///    (A point in the gap between two limbs, which would bridge them, is wanted as a
///    neighbour by neither, so it is linked to nothing.) Then a point is dropped when it
///    floats above the surface its neighbours sample: its distance to the least-squares
///    plane of its [`LINK_NEIGHBOURS`] nearest (itself left out) exceeds
///    [`OFF_SURFACE_RATIO`] times its mean distance to them. Scale-free and local, it
///    catches the outliers close enough to link to the surface (from about 1.5 spacings
///    above it) while a point on the surface, noisy or at a fold, passes (measured on the
///    humans sampled at 5,000 points with 0.2% noise: at most 3 of 5,000 surface points
///    above the ratio, against a median of 0.16).
/// 3. **Noise** (`denoise`). Each point moves to the weighted least-squares quadric
///    height field h(u, v) = a + bu + cv + du² + euv + fv² fitted to its `neighbours`
///    nearest in the frame of their principal plane (weights (1 − r²/R²)², R just beyond
///    the farthest neighbour), at its own (u, v): noise across the surface is averaged
///    away while curvature is kept (a plane fit would flatten it). A move is capped at R;
///    an ill-conditioned fit uses the plane instead. All points move at once (from the
///    previous pass's positions), so the result does not depend on the order.
///    [`Denoise::Auto`] keeps one pass only when the cloud is noisy. On a clean surface the
///    quadric misses what it cannot bend to (a finger, a heel, a dense patch next to a
///    sparse one), and its corrections there are alike from point to point: keeping them
///    would distort the surface (on the humans' own vertices as clouds the pass moves points
///    a median 0.09 spacings, 0.5 at the 90th percentile, and costs 0.11 of no-learning NN).
///    Noise makes neighbouring corrections unalike, so their [`coherence`] tells the cases
///    apart where the size of the moves cannot (noisy clouds: a median 0.20 spacings).
pub fn clean_cloud(
    points: &[[f64; 3]],
    params: &CleanParams,
) -> Result<(Vec<[f64; 3]>, CleanReport), CloudError> {
    check_finite(points)?;
    let mut report = CleanReport {
        points_in: points.len(),
        ..Default::default()
    };
    let k = params.neighbours.max(LINK_NEIGHBOURS);
    let needed = k + 1;
    let too_few = |points: usize| CloudError::TooFewPoints { points, needed };
    if points.len() < needed {
        return Err(too_few(merge_duplicates(points).len()));
    }
    // The work runs on the points in Z-order (`super::order`, memory locality); `ids`
    // holds each working point's index in `points`, which decides wherever the order does
    // (which copy a duplicate merges into, a tie between clusters, the order of sums), so
    // the result is the one the same steps give in the caller's order.
    let order = SpatialOrder::of(points);
    let mut pts = order.gather(points);
    let mut ids = order.perm;
    let retain = |pts: &mut Vec<[f64; 3]>, ids: &mut Vec<u32>, keep: &[usize]| {
        *pts = keep.iter().map(|&i| pts[i]).collect();
        *ids = keep.iter().map(|&i| ids[i]).collect();
    };
    // One neighbour query serves the merge (the rows' prefixes within the tolerance), the
    // cluster rule and the off-surface rule (prefixes again) and the first projection
    // pass; where points go, only the rows that held one are queried again.
    let mut all = k_nearest(&pts, k)?;
    let keep = merge_keep(&pts, &all, &ids);
    report.merged = pts.len() - keep.len();
    if keep.len() < needed {
        return Err(too_few(keep.len()));
    }
    if report.merged > 0 {
        retain(&mut pts, &mut ids, &keep);
        all = restrict(&all, &keep, &pts)?;
    }
    if params.largest_cluster {
        let (keep, clusters) = largest_cluster_in(&all, &ids);
        if clusters > 1 {
            report.dropped_clusters = clusters - 1;
            report.dropped_points = pts.len() - keep.len();
            if keep.len() < needed {
                return Err(too_few(keep.len()));
            }
            retain(&mut pts, &mut ids, &keep);
            all = restrict(&all, &keep, &pts)?;
        }
        let off = off_surface(&pts, &all);
        if !off.is_empty() {
            report.off_surface = off.len();
            let mut drop = vec![false; pts.len()];
            for &i in &off {
                drop[i] = true;
            }
            let keep: Vec<usize> = (0..pts.len()).filter(|&i| !drop[i]).collect();
            if keep.len() < needed {
                return Err(too_few(keep.len()));
            }
            retain(&mut pts, &mut ids, &keep);
            all = restrict(&all, &keep, &pts)?;
        }
    }
    let mut nb = (all.k == params.neighbours).then_some(all);
    let passes = match params.denoise {
        Denoise::Auto => 1,
        Denoise::Passes(p) => p,
    };
    let caller = by_id(&ids);
    for _ in 0..passes {
        let nb = match nb.take() {
            Some(nb) => nb,
            None => k_nearest(&pts, params.neighbours)?,
        };
        let moved = project(&pts, &nb);
        if params.denoise == Denoise::Auto {
            let coherence = coherence_in(&pts, &moved, &nb, &caller);
            let projected = coherence < NOISE_COHERENCE_MAX;
            report.noise = Some(NoiseCheck {
                coherence,
                projected,
            });
            if !projected {
                break;
            }
        }
        pts = moved;
    }
    Ok((caller.into_iter().map(|i| pts[i]).collect(), report))
}

/// The working indices in the order of `ids` (the caller's order).
fn by_id(ids: &[u32]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..ids.len()).collect();
    order.sort_unstable_by_key(|&i| ids[i]);
    order
}

/// Step 1 of [`clean_cloud`].
pub fn merge_duplicates(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let k = 8.min(points.len().saturating_sub(1));
    let Ok(nb) = k_nearest(points, k) else {
        return points.to_vec();
    };
    let ids: Vec<u32> = (0..points.len() as u32).collect();
    merge_keep(points, &nb, &ids)
        .into_iter()
        .map(|i| points[i])
        .collect()
}

/// The points that stay after step 1 (ascending), given each point's nearest neighbours
/// and its place `ids` in the caller's order: a point within the tolerance of an earlier
/// one (in that order) merges into it.
fn merge_keep(points: &[[f64; 3]], nb: &Neighbourhoods, ids: &[u32]) -> Vec<usize> {
    let n = points.len();
    let tol = MERGE_TOL_REL * diagonal(points);
    let mut rep: Vec<u32> = (0..n as u32).collect();
    // In the caller's order, so that a point's earlier copies have their representative.
    for i in by_id(ids) {
        for (&j, &d) in nb.of(i).iter().zip(nb.dist_of(i)) {
            if d > tol {
                break;
            }
            if ids[j as usize] < ids[i] {
                rep[i] = rep[j as usize];
                break;
            }
        }
    }
    (0..n).filter(|&i| rep[i] as usize == i).collect()
}

/// Step 2 of [`clean_cloud`]: the indices of the largest linked cluster, ascending, and the
/// number of clusters (of equal sizes, the one holding the lowest index).
pub fn largest_cluster(nb: &Neighbourhoods) -> (Vec<usize>, usize) {
    let ids: Vec<u32> = (0..nb.len() as u32).collect();
    largest_cluster_in(nb, &ids)
}

/// [`largest_cluster`] of points whose places in the caller's order are `ids`: of clusters
/// of equal size, the one holding the point first in that order.
fn largest_cluster_in(nb: &Neighbourhoods, ids: &[u32]) -> (Vec<usize>, usize) {
    let n = nb.len();
    let rank = SPACING_RANK.min(nb.k) - 1;
    let s: Vec<f64> = (0..n).map(|i| nb.dist_of(i)[rank]).collect();
    let mut sets = DisjointSets::new(n);
    for i in 0..n {
        for (&j, &d) in nb.of(i).iter().zip(nb.dist_of(i)).take(LINK_NEIGHBOURS) {
            let j = j as usize;
            let mutual = nb.of(j)[..LINK_NEIGHBOURS.min(nb.k)].contains(&(i as u32));
            if mutual && d <= LINK_FACTOR * s[i].min(s[j]) {
                sets.union(i, j);
            }
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n {
        size[sets.find(i)] += 1;
    }
    let clusters = size.iter().filter(|&&c| c > 0).count();
    // The largest; ties go to the root found first in the caller's order.
    let order = by_id(ids);
    let mut best = sets.find(order[0]);
    for i in order {
        let r = sets.find(i);
        if size[r] > size[best] {
            best = r;
        }
    }
    let keep = (0..n).filter(|&i| sets.find(i) == best).collect();
    (keep, clusters)
}

/// The off-surface rule of step 2 of [`clean_cloud`]: the indices (ascending) of the points
/// farther than [`OFF_SURFACE_RATIO`] × their mean neighbour distance from the plane of
/// their [`LINK_NEIGHBOURS`] nearest.
pub fn off_surface(points: &[[f64; 3]], nb: &Neighbourhoods) -> Vec<usize> {
    let k = LINK_NEIGHBOURS.min(nb.k);
    let flags: Vec<bool> = (0..points.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let of = &nb.of(i)[..k];
            let mean_dist = nb.dist_of(i)[..k].iter().sum::<f64>() / k as f64;
            let (c, n) = pca_plane(of.iter().map(|&j| points[j as usize]));
            let h = dot(n, sub(points[i], c)).abs();
            h > OFF_SURFACE_RATIO * mean_dist
        })
        .collect();
    (0..points.len()).filter(|&i| flags[i]).collect()
}

/// How alike a projection's corrections of neighbouring points are: with dᵢ = moved[i] −
/// points[i] and C = [`COHERENCE_NEIGHBOURS`],
/// ρ = Σᵢ Σⱼ dᵢ·dⱼ / (C Σᵢ |dᵢ|²) over each point's C nearest neighbours j.
/// Corrections that follow a smooth misfit give ρ well above 0 (about 0.25 on clean
/// bodies); independent noise gives ρ near 0 (slightly below: a point's noise enters its
/// neighbours' fits with the opposite sign). 0 when nothing moved.
pub fn coherence(points: &[[f64; 3]], moved: &[[f64; 3]], nb: &Neighbourhoods) -> f64 {
    let order: Vec<usize> = (0..points.len()).collect();
    coherence_in(points, moved, nb, &order)
}

/// [`coherence`] with the per-point terms summed in `order`.
fn coherence_in(
    points: &[[f64; 3]],
    moved: &[[f64; 3]],
    nb: &Neighbourhoods,
    order: &[usize],
) -> f64 {
    let c = COHERENCE_NEIGHBOURS.min(nb.k);
    let d: Vec<[f64; 3]> = points.iter().zip(moved).map(|(p, q)| sub(*q, *p)).collect();
    // Per-point terms summed in a fixed order: the same value on any number of threads.
    let terms: Vec<(f64, f64)> = (0..points.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let near: f64 = nb.of(i)[..c]
                .iter()
                .map(|&j| dot(d[i], d[j as usize]))
                .sum();
            (near, c as f64 * dot(d[i], d[i]))
        })
        .collect();
    let (num, den) = order
        .iter()
        .map(|&i| terms[i])
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::icosphere;
    use crate::procedural::scan::{sample_surface, scan_noise};
    use crate::vec3::{add, norm};

    /// A jittered unit-spacing grid of `n × n` points in the plane z = `z`.
    fn sheet(n: usize, z: f64, seed: u64) -> Vec<[f64; 3]> {
        let jitter = sample_surface(&icosphere(2), n * n, seed);
        (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f64, (i / n) as f64);
                [x + 0.2 * jitter[i][0], y + 0.2 * jitter[i][1], z]
            })
            .collect()
    }

    fn sphere(n: usize, seed: u64) -> Vec<[f64; 3]> {
        sample_surface(&icosphere(5), n, seed)
            .into_iter()
            .map(crate::vec3::unit)
            .collect()
    }

    fn params(denoise: usize) -> CleanParams {
        CleanParams {
            neighbours: 30,
            largest_cluster: true,
            denoise: Denoise::Passes(denoise),
        }
    }

    #[test]
    fn duplicates_merge_into_the_first_copy() {
        let mut p = sphere(500, 1);
        p.push(p[7]);
        p.push(p[10]);
        let (c, r) = clean_cloud(&p, &params(0)).unwrap();
        assert_eq!(r.merged, 2);
        assert!(c == sphere(500, 1));
    }

    /// The cleaning works in Z-order, but "first" is the caller's order: a near copy that
    /// comes later in the file and earlier in Z-order merges into the first copy, which
    /// keeps its position.
    #[test]
    fn a_near_copy_merges_into_the_copy_first_in_the_file() {
        let p = sphere(500, 1);
        let tol = MERGE_TOL_REL * diagonal(&p);
        for dx in [0.8 * tol, -0.8 * tol] {
            let mut q = p.clone();
            q.push([p[7][0] + dx, p[7][1], p[7][2]]);
            let (c, r) = clean_cloud(&q, &params(0)).unwrap();
            assert_eq!(r.merged, 1);
            assert!(c == p, "dx = {dx}");
        }
    }

    /// Of two clusters of equal size, the one holding the file's first point stays,
    /// wherever the two lie in Z-order.
    #[test]
    fn equal_clusters_keep_the_one_first_in_the_file() {
        let a = sheet(12, 0.0, 4);
        let b: Vec<[f64; 3]> = a
            .iter()
            .map(|p| [p[0] - 100.0, p[1] - 100.0, p[2]])
            .collect();
        for (first, second) in [(&a, &b), (&b, &a)] {
            let p: Vec<[f64; 3]> = first.iter().chain(second.iter()).copied().collect();
            let (c, r) = clean_cloud(&p, &params(0)).unwrap();
            assert_eq!(r.dropped_clusters, 1, "{r}");
            assert!(c == *first);
        }
    }

    /// A far cluster and a chain of ever sparser points stepping off a plane both go; the
    /// plane stays whole.
    #[test]
    fn far_clusters_and_outlier_chains_are_dropped() {
        let plane = sheet(30, 0.0, 2);
        let mut p = plane.clone();
        for k in 0..5 {
            p.push([10.0 + 0.3 * k as f64, 10.0, 40.0]);
        }
        for (k, h) in [2.0, 4.5, 8.0, 13.0, 20.0].iter().enumerate() {
            p.push([14.5 + k as f64 * 0.5, 14.5, *h]);
        }
        let (c, r) = clean_cloud(&p, &params(0)).unwrap();
        assert_eq!(c, plane, "{r}");
        assert!(r.dropped_clusters >= 1, "{r}");
    }

    /// The off-surface rule flags points floating 2 spacings off a plane, and no plane
    /// point; the cleaning drops them and a point in the gap between two sheets.
    #[test]
    fn points_off_the_surface_are_dropped() {
        let mut p = sheet(20, 0.0, 3);
        let n = p.len();
        p.push([5.5, 5.5, 2.0]);
        p.push([12.5, 12.5, -2.0]);
        let nb = k_nearest(&p, 10).unwrap();
        assert_eq!(off_surface(&p, &nb), vec![n, n + 1]);
        let (c, r) = clean_cloud(&p, &params(0)).unwrap();
        assert_eq!((c.len(), r.off_surface + r.dropped_points), (n, 2), "{r}");
        // Two sheets 5 spacings apart joined by a strip (one surface), a point half way.
        let mut q = sheet(20, 0.0, 4);
        q.extend(sheet(20, 5.0, 5));
        for k in 0..20 {
            for h in 1..5 {
                q.push([-0.5, k as f64, h as f64]);
            }
        }
        let m = q.len();
        q.push([9.5, 9.5, 2.5]);
        let (c, r) = clean_cloud(&q, &params(0)).unwrap();
        assert_eq!(c.len(), m, "{r}");
    }

    /// Clean samples of a sphere and of a cube (edges and corners included) lose nothing.
    #[test]
    fn clean_surfaces_lose_no_point() {
        let s = sphere(3000, 5);
        let (c, r) = clean_cloud(&s, &params(0)).unwrap();
        assert_eq!((c.len(), r.is_empty()), (3000, true), "{r}");
        let mut cube = Vec::new();
        for (f, q) in sheet(25, 0.0, 6).chunks(625).enumerate().take(1) {
            let _ = f;
            for &[x, y, _] in q {
                let (u, v) = (x / 24.0, y / 24.0);
                for axis in 0..3 {
                    for side in [0.0, 1.0] {
                        let mut p = [0.0; 3];
                        p[axis] = side;
                        p[(axis + 1) % 3] = u.clamp(0.0, 1.0);
                        p[(axis + 2) % 3] = v.clamp(0.0, 1.0);
                        cube.push(p);
                    }
                }
            }
        }
        let (c, r) = clean_cloud(&cube, &params(0)).unwrap();
        assert_eq!(c.len() + r.merged, cube.len(), "{r}");
        assert_eq!(r.off_surface + r.dropped_points, 0, "{r}");
    }

    /// A clean body: the quadric's corrections follow its misfit and are alike from point to
    /// point, so "auto" leaves the points where they are; with noise they are unalike and
    /// "auto" is exactly one pass. (The demo body is a mesh of 2,336 vertices, faceted at
    /// the scale of a cloud of 4,000 points sampled from it; 2,000 see its smooth shape.)
    #[test]
    fn auto_denoise_projects_noisy_clouds_only() {
        use crate::procedural::demo::{generate_shape, DemoSpec};
        let body = generate_shape(&DemoSpec::default(), 1, 0);
        let clean = sample_surface(&body, 2000, 3);
        let diag = crate::cloud::diagonal(&clean);
        let noisy = scan_noise(&clean, 0.002, 0.0, 4);
        let auto = CleanParams {
            denoise: Denoise::Auto,
            ..params(0)
        };
        let (c, r) = clean_cloud(&clean, &auto).unwrap();
        let check = r.noise.unwrap();
        assert!(!check.projected && check.coherence > 0.15, "{r}");
        assert_eq!(c, clean_cloud(&clean, &params(0)).unwrap().0);
        let (c1, _) = clean_cloud(&clean, &params(1)).unwrap();
        let moved = c
            .iter()
            .zip(&c1)
            .filter(|(a, b)| norm(sub(**a, **b)) > 1e-6 * diag);
        assert!(
            moved.count() > 1000,
            "one pass would have moved the clean points"
        );
        let (n, r) = clean_cloud(&noisy, &auto).unwrap();
        let check = r.noise.unwrap();
        assert!(check.projected && check.coherence < 0.05, "{r}");
        assert_eq!(n, clean_cloud(&noisy, &params(1)).unwrap().0);
        assert!(r.to_string().contains("noise found"), "{r}");
    }

    /// One projection pass halves the noise on a sphere without shrinking it, and moving
    /// the cloud moves the result (the normals do not depend on the origin).
    #[test]
    fn denoising_reduces_noise_keeps_the_radius_and_commutes_with_translation() {
        let clean = sphere(4000, 7);
        let noisy = scan_noise(&clean, 0.003, 0.0, 8);
        let radial = |p: &[[f64; 3]]| {
            let r: Vec<f64> = p.iter().map(|q| norm(*q)).collect();
            let mean = r.iter().sum::<f64>() / r.len() as f64;
            let rms =
                (r.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / r.len() as f64).sqrt();
            (mean, rms)
        };
        let (_, before) = radial(&noisy);
        let (c, _) = clean_cloud(&noisy, &params(1)).unwrap();
        let (mean, after) = radial(&c);
        assert!(after < 0.5 * before, "rms {before} → {after}");
        assert!((mean - 1.0).abs() < 0.005, "mean radius {mean}");
        let t = [30.0, -12.0, 7.0];
        let moved: Vec<[f64; 3]> = noisy.iter().map(|p| add(*p, t)).collect();
        let (cm, _) = clean_cloud(&moved, &params(1)).unwrap();
        assert_eq!(cm.len(), c.len());
        for (a, b) in c.iter().zip(&cm) {
            assert!(norm(crate::vec3::sub(add(*a, t), *b)) < 1e-9, "{a:?} {b:?}");
        }
    }
}

//! Per point: a normal and the star of its local Delaunay triangulation in the tangent
//! plane (Sharp & Crane, "A Laplacian for Nonmanifold Triangle Meshes", SGP 2020, §5.7, as
//! `robust_laplacian.point_cloud_laplacian` builds it).
use super::knn::Neighbourhoods;
use crate::linalg::symmetric_eigen3;
use crate::vec3::{cross, sub, unit};
use rayon::prelude::*;

/// The unit normal of each point, as the reference computes it: the last left singular
/// vector of the offsets p_j − c of its neighbours from c = (Σ_j p_j)/(k + 1) (sic: the sum
/// leaves the point itself out but the count does not), i.e. the eigenvector of the
/// smallest eigenvalue of Σ_j (p_j − c)(p_j − c)ᵀ. The sign is arbitrary; nothing here
/// depends on it.
pub fn normals(points: &[[f64; 3]], nb: &Neighbourhoods) -> Vec<[f64; 3]> {
    (0..points.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| normal_of(points, nb.of(i)))
        .collect()
}

/// The normal of the neighbourhood `of` (see [`normals`]), with the reference's sign
/// ([`super::svd`]); fewer than 3 neighbours fall back to a symmetric eigensolver.
pub fn normal_of(points: &[[f64; 3]], of: &[u32]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for &j in of {
        let p = points[j as usize];
        for d in 0..3 {
            c[d] += p[d];
        }
    }
    let c = c.map(|x| x / (of.len() + 1) as f64);
    let cols: Vec<[f64; 3]> = of
        .iter()
        .map(|&j| {
            let p = points[j as usize];
            [p[0] - c[0], p[1] - c[1], p[2] - c[2]]
        })
        .collect();
    if cols.len() >= 3 {
        return unit(super::svd::eigen_jacobi_svd_u2(&cols));
    }
    symmetric_eigen3(scatter(cols.iter().copied(), [0.0; 3])).1[2]
}

/// Σ (p − c)(p − c)ᵀ over `points`.
fn scatter(points: impl Iterator<Item = [f64; 3]>, c: [f64; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for p in points {
        let d = sub(p, c);
        for r in 0..3 {
            for s in 0..3 {
                m[r][s] += d[r] * d[s];
            }
        }
    }
    m
}

/// The least-squares plane of `points`: their mean and the unit normal of smallest spread
/// (its sign arbitrary).
pub fn pca_plane<I>(points: I) -> ([f64; 3], [f64; 3])
where
    I: Iterator<Item = [f64; 3]> + Clone,
{
    let (mut c, mut count) = ([0.0; 3], 0usize);
    for p in points.clone() {
        for d in 0..3 {
            c[d] += p[d];
        }
        count += 1;
    }
    let c = c.map(|x| x / count as f64);
    (c, symmetric_eigen3(scatter(points, c)).1[2])
}

/// The unit normal of each point by principal component analysis: the eigenvector of the
/// smallest eigenvalue of Σ (p − c)(p − c)ᵀ over the point and its neighbours, c their
/// mean. Unlike [`normals`] (the reference's, whose centre is (Σ neighbours)/(k + 1)) it
/// does not depend on where the origin is: the reference's centre is pulled towards the
/// origin by |p|/(k + 1), which on a body in metres is the size of the neighbourhood
/// itself and tilts the normal. The sign is arbitrary.
pub fn pca_normals(points: &[[f64; 3]], nb: &Neighbourhoods) -> Vec<[f64; 3]> {
    pca_normals_of_nearest(points, nb, nb.k)
}

/// [`pca_normals`] from each point's `q` nearest only (`q` ≤ `nb.k`).
pub fn pca_normals_of_nearest(points: &[[f64; 3]], nb: &Neighbourhoods, q: usize) -> Vec<[f64; 3]> {
    (0..points.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| pca_normal_of(points, i, &nb.of(i)[..q]))
        .collect()
}

/// The normal of point `i` with neighbours `of` (see [`pca_normals`]).
pub fn pca_normal_of(points: &[[f64; 3]], i: usize, of: &[u32]) -> [f64; 3] {
    pca_plane(std::iter::once(points[i]).chain(of.iter().map(|&j| points[j as usize]))).1
}

/// Two unit vectors that make (x, y, n) a right-handed orthonormal frame
/// (geometry-central's `Vector3::buildTangentBasis`: x = e₁ × n, or e₂ × n when n is
/// within 0.9 of e₁).
pub fn tangent_basis(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let a = if n[0].abs() > 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let x = unit(cross(a, n));
    (x, unit(cross(n, x)))
}

/// Every point's local triangles: `tris[offsets[i]..offsets[i+1]]` are the triangles
/// (i, a, b) of point i's star, counter-clockwise in i's tangent frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Stars {
    pub offsets: Vec<usize>,
    pub tris: Vec<[u32; 3]>,
}

impl Stars {
    pub fn of(&self, i: usize) -> &[[u32; 3]] {
        &self.tris[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The stars `star(i)` of points 0..n, computed in parallel, stored in index order.
    pub fn collect(n: usize, star: impl Fn(usize) -> Vec<[u32; 3]> + Sync + Send) -> Stars {
        Self::collect_with(n, || (), |_, i| star(i))
    }

    /// [`Stars::collect`] with per-task scratch made by `init` (the result does not depend
    /// on how the points are split into tasks).
    pub fn collect_with<S>(
        n: usize,
        init: impl Fn() -> S + Sync + Send,
        star: impl Fn(&mut S, usize) -> Vec<[u32; 3]> + Sync + Send,
    ) -> Stars {
        let per: Vec<Vec<[u32; 3]>> = (0..n)
            .into_par_iter()
            .with_min_len(64)
            .map_init(init, star)
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0);
        let mut tris = Vec::with_capacity(per.iter().map(Vec::len).sum());
        for s in per {
            tris.extend_from_slice(&s);
            offsets.push(tris.len());
        }
        Stars { offsets, tris }
    }

    /// These stars, computed on the points in `order`'s working order, in the caller's
    /// order and indices (each star's triangles as they were).
    pub fn relabelled(&self, order: &super::order::SpatialOrder) -> Stars {
        let mut offsets = Vec::with_capacity(self.offsets.len());
        offsets.push(0);
        let mut tris = Vec::with_capacity(self.tris.len());
        for &l in &order.inv {
            let to = |v: u32| order.perm[v as usize];
            tris.extend(self.of(l as usize).iter().map(|t| t.map(to)));
            offsets.push(tris.len());
        }
        Stars { offsets, tris }
    }

    /// Every star in [`start_at_lowest`]'s form (after [`Stars::relabelled`], the form the
    /// Delaunay stars have when computed in the caller's order).
    pub fn start_each_at_lowest(mut self) -> Stars {
        for w in self.offsets.windows(2) {
            start_at_lowest(&mut self.tris[w[0]..w[1]]);
        }
        self
    }
}

/// Rotates a Delaunay star (its triangles (i, a, b) in turn around i) to start at the
/// triangle of lowest second corner: one fixed form of the star, which fixes the order in
/// which its triangles add to the mass.
pub fn start_at_lowest(star: &mut [[u32; 3]]) {
    if let Some(m) = (0..star.len()).min_by_key(|&s| star[s][1]) {
        star.rotate_left(m);
    }
}

/// The star of every point (Sharp & Crane §5.7, as robust-laplacian 1.1 builds it): the
/// point's k neighbours are projected onto its tangent plane (normal from [`normals`]) and
/// the triangles of their Delaunay triangulation that have the point as a corner are found
/// by a sweep around it ([`star_of`]).
pub fn local_stars(points: &[[f64; 3]], nb: &Neighbourhoods, normals: &[[f64; 3]]) -> Stars {
    Stars::collect(points.len(), |i| star_of(points, i, nb.of(i), normals[i]))
}

/// Relative distance below which a neighbour is moved off the point.
const PERTURB_THRESH: f64 = 1e-7;
/// |sin| of the angle below which two neighbours count as collinear with the point.
const ANGLE_COLLINEAR_THRESH: f64 = 1e-5;
/// Relative slack of the empty-circle test (a barely empty circle is accepted).
const OUTSIDE_EPS: f64 = 1e-4;

/// The star of point `i` with neighbours `of` and normal `n`, by the reference's sweep: with
/// ℓ the projected distance of the farthest neighbour, neighbours within 10⁻⁷ℓ of the point
/// are pushed out to (1 + j/k)·10⁻⁶ℓ; the neighbours are sorted by angle; the sweep starts
/// after the largest angular gap if it is at least π − 10⁻⁵ (the point is on a boundary),
/// else at the nearest neighbour; from each start neighbour it takes the first later one
/// (cyclically when there is no boundary) that is not collinear with it through the point
/// and whose circle through the point and both has no other neighbour closer than 10⁻⁴ℓ
/// inside, emits that triangle and continues from its end.
pub fn star_of(points: &[[f64; 3]], i: usize, of: &[u32], n: [f64; 3]) -> Vec<[u32; 3]> {
    let k = of.len();
    let (bx, by) = tangent_basis(n);
    let c = points[i];
    let mut q: Vec<[f64; 2]> = of
        .iter()
        .map(|&j| {
            let p = points[j as usize];
            let v = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            let h = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
            let v = [v[0] - h * n[0], v[1] - h * n[1], v[2] - h * n[2]];
            [
                bx[0] * v[0] + bx[1] * v[1] + bx[2] * v[2],
                by[0] * v[0] + by[1] * v[1] + by[2] * v[2],
            ]
        })
        .collect();
    let Some(last) = q.last() else {
        return Vec::new();
    };
    let scale = last[0].hypot(last[1]);
    if !(scale.is_finite() && scale > 0.0) {
        return Vec::new();
    }
    let norm = |p: [f64; 2]| (p[0] * p[0] + p[1] * p[1]).sqrt();
    for (j, p) in q.iter_mut().enumerate() {
        let d = norm(*p);
        if d < scale * PERTURB_THRESH {
            let mut dir = [p[0] / d, p[1] / d];
            if !(dir[0].is_finite() && dir[1].is_finite()) {
                let t = std::f64::consts::TAU * j as f64 / k as f64;
                dir = [t.cos(), t.sin()];
            }
            let len = (1.0 + j as f64 / k as f64) * scale * PERTURB_THRESH * 10.0;
            *p = [len * dir[0], len * dir[1]];
        }
    }
    let mut closest = 0;
    let mut closest_dist = f64::INFINITY;
    for (j, p) in q.iter().enumerate() {
        if norm(*p) < closest_dist {
            closest_dist = norm(*p);
            closest = j;
        }
    }
    let angle: Vec<f64> = q.iter().map(|p| p[1].atan2(p[0])).collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| angle[a].total_cmp(&angle[b]));
    // The reference's gap scan: the wrap-around gap comes out negative, so it never counts.
    let mut largest_gap = -1.0;
    let mut gap_end = 0;
    for s in 0..k {
        let t = (s + 1) % k;
        let gap = if s + 1 == k {
            angle[order[t]] - (angle[order[s]] + std::f64::consts::TAU)
        } else {
            angle[order[t]] - angle[order[s]]
        };
        if gap > largest_gap {
            largest_gap = gap;
            gap_end = t;
        }
    }
    let boundary = largest_gap > std::f64::consts::PI - ANGLE_COLLINEAR_THRESH;
    let first = if boundary {
        gap_end
    } else {
        order.iter().position(|&j| j == closest).unwrap_or(0)
    };
    order.rotate_left(first);
    let search_end = k + usize::from(!boundary);
    let unit2 = |p: [f64; 2]| {
        let l = norm(p);
        [p[0] / l, p[1] / l]
    };
    let eps = scale * OUTSIDE_EPS;
    let mut out = Vec::new();
    let mut start = 0;
    while start < k {
        let a = order[start];
        let pa = q[a];
        let da = unit2(pa);
        let mut found = false;
        for end in start + 1..search_end {
            let b = order[end % k];
            let pb = q[b];
            let db = unit2(pb);
            if (da[0] * db[1] - da[1] * db[0]).abs() < ANGLE_COLLINEAR_THRESH {
                continue;
            }
            let centre = circumcentre(pa, pb);
            let radius = norm(centre);
            let conservative = (radius - eps) * (radius - eps);
            let mut nearest = f64::INFINITY;
            for (t, pt) in q.iter().enumerate() {
                if t == a || t == b {
                    continue;
                }
                let dx = centre[0] - pt[0];
                let dy = centre[1] - pt[1];
                nearest = nearest.min(dx * dx + dy * dy);
                if nearest < conservative {
                    break;
                }
            }
            if nearest.sqrt() + eps > radius {
                out.push([i as u32, of[a], of[b]]);
                start = end;
                found = true;
                break;
            }
        }
        if !found {
            start += 1;
        }
    }
    out
}

/// Centre of the circle through the origin, `a` and `b` (not collinear).
fn circumcentre(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let d = 2.0 * (a[0] * b[1] - a[1] * b[0]);
    let (na, nb) = (a[0] * a[0] + a[1] * a[1], b[0] * b[0] + b[1] * b[1]);
    [(b[1] * na - a[1] * nb) / d, (a[0] * nb - b[0] * na) / d]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::k_nearest;

    #[test]
    fn normals_of_a_plane_are_its_normal() {
        let pts: Vec<[f64; 3]> = (0..400)
            .map(|i| {
                let (u, v) = ((i % 20) as f64 + 0.3 * (i as f64).sin(), (i / 20) as f64);
                [u, v, 0.5 * u - 0.25 * v]
            })
            .collect();
        let nb = k_nearest(&pts, 12).unwrap();
        let want = unit([-0.5, 0.25, 1.0]);
        for n in normals(&pts, &nb) {
            let d = (n[0] * want[0] + n[1] * want[1] + n[2] * want[2]).abs();
            assert!((d - 1.0).abs() < 1e-12, "{n:?}");
        }
    }

    #[test]
    fn stars_of_a_jittered_grid_tile_its_interior() {
        // Interior points of a planar jittered grid: their stars close around them, so the
        // star angles sum to 2π.
        let m = 15;
        let pts: Vec<[f64; 3]> = (0..m * m)
            .map(|i| {
                let (x, y) = ((i % m) as f64, (i / m) as f64);
                let t = i as f64;
                [x + 0.2 * (t * 1.3).sin(), y + 0.2 * (t * 2.1).cos(), 0.0]
            })
            .collect();
        let nb = k_nearest(&pts, 30).unwrap();
        let st = local_stars(&pts, &nb, &normals(&pts, &nb));
        for i in 0..pts.len() {
            let (x, y) = (i % m, i / m);
            if x < 4 || y < 4 || x >= m - 4 || y >= m - 4 {
                continue;
            }
            let mut angle = 0.0;
            for t in st.of(i) {
                let a = pts[t[1] as usize];
                let b = pts[t[2] as usize];
                let c = pts[i];
                let (ua, ub) = ([a[0] - c[0], a[1] - c[1]], [b[0] - c[0], b[1] - c[1]]);
                angle += (ua[0] * ub[1] - ua[1] * ub[0])
                    .atan2(ua[0] * ub[0] + ua[1] * ub[1])
                    .abs();
            }
            assert!(
                (angle - std::f64::consts::TAU).abs() < 1e-9,
                "point {i}: {angle}"
            );
        }
    }
}

//! The point-cloud operator csd uses by default (`cloud.operator = "stars"`): every point's
//! star in the exact Delaunay triangulation of its neighbours in its tangent plane gives
//! the cotangent weights of its own spokes, and the two ends of a spoke average them.
use super::{Laplacian, SpectralError};
use crate::cloud::delaunay::project;
use crate::cloud::local::tangent_basis;
use crate::cloud::{self, CloudError};
use crate::vec3::{cross, norm, sub};
use rayon::prelude::*;
use sprs::TriMat;

/// The star Laplacian of a cloud (finite points, more than `neighbours`).
///
/// With `nb` the `neighbours` nearest points, normals by PCA of each point and its
/// [`NORMAL_NEIGHBOURS`] nearest ([`star_normals`]), and Sᵢ the triangles at point i of the
/// Delaunay triangulation of i and its neighbours on its own sheet
/// ([`cloud::delaunay::sheet_of`]) placed in i's tangent plane at their 3D distances
/// ([`cloud::delaunay::delaunay_stars`]):
///
/// - wᵢⱼ = max(0, ½ Σ cot θ) over the triangles of Sᵢ on the spoke ij, θ the angle
///   opposite the spoke in i's chart, the tangent plane where Sᵢ is Delaunay (the
///   cotangent formula, PAPER.md eq. 1, on i's own ring). The Delaunay property makes the
///   sum non-negative on every spoke between two triangles; only a rim spoke of an open
///   star can be clamped. The 3D angles of the same triangles need the clamp on obtuse
///   pairs, which removes stiffness (the clamped cotangent Laplacian of the humans' own
///   meshes loses 0.07 of no-learning NN against their intrinsic Delaunay one), and put
///   λ1..λ30 of 5,000-point humans 1.62% from the meshes' against 1.44% in the chart;
/// - Aᵢⱼ = −½ (wᵢⱼ + wⱼᵢ) for i ≠ j, Aᵢᵢ = −Σⱼ Aᵢⱼ;
/// - Bᵢᵢ = Σ |t| / 9 over the triangles t ∋ i of all stars (each surface triangle is in
///   the stars of its three corners, and gives a third of its area to each); see
///   [`star_laplacian_cells`] for a mass closer to the surface's.
///
/// On a flat cloud this is the cotangent Laplacian of its Delaunay triangulation. Unlike
/// Sharp & Crane's operator it takes no intrinsic Delaunay flips on the union of stars: on
/// a cloud those flips join triangles of different stars that overlap, which lowers the Dirichlet energy below the surface's (every λ of a random
/// unit-sphere cloud comes out 5% low). The weights are non-negative, so A is positive
/// semi-definite by construction.
pub fn star_laplacian(points: &[[f64; 3]], neighbours: usize) -> Result<Laplacian, SpectralError> {
    let StarParts {
        order,
        normals,
        stars,
        ..
    } = stars_of(points, neighbours)?;
    // The neighbourhoods and the reordered copy go before the matrix is assembled.
    let normals = order.scatter(&normals);
    drop(order);
    star_laplacian_on(points, &stars, &normals)
}

/// What [`star_laplacian`] computes from the points: the neighbours, normals and stars, in
/// the points' spatial order (`cloud::order`, for memory locality) with that order's
/// copy of the points; `stars` in the caller's order and indices.
struct StarParts {
    order: cloud::order::SpatialOrder,
    local: Vec<[f64; 3]>,
    nb: cloud::Neighbourhoods,
    normals: Vec<[f64; 3]>,
    stars: cloud::Stars,
}

fn stars_of(points: &[[f64; 3]], neighbours: usize) -> Result<StarParts, SpectralError> {
    // Before the reordering, so that an error names the caller's point.
    cloud::check_finite(points)?;
    let order = cloud::order::SpatialOrder::of(points);
    let local = order.gather(points);
    let nb = cloud::k_nearest(&local, neighbours)?;
    let normals = star_normals(&local, &nb);
    let stars = cloud::delaunay::delaunay_stars(&local, &nb, &normals)
        .relabelled(&order)
        .start_each_at_lowest();
    Ok(StarParts {
        order,
        local,
        nb,
        normals,
        stars,
    })
}

/// [`star_laplacian`]'s stiffness with each point's mass the area of its restricted Voronoi
/// cell on its tangent plane ([`cloud::cells::cell_areas`]), `cloud.operator = "cells"`.
///
/// The stars' mass comes out short where a body is a few spacings thick: the stars of such
/// points lose triangles to the other side. On the humans as clouds of 5,000 points it sums
/// to 0.967 of the meshes' areas, a tenth of the points 10–45% short, and λ1..λ30 are 1.6%
/// (median) off the meshes' after the default cleaning (2.6% with a denoise pass), λ3 25%
/// high at 4,000 points; with the cells 1.3%, at most 5% on any of λ1..λ12. Yet the
/// builds on those clouds classify no better with the cells (CSD + LMNN 0.988 → 0.982,
/// no-learning NN 0.880 → 0.883; noisy clouds 0.984 → 0.968 and 0.84 → 0.82): the short
/// mass weighs down the thin parts (hands, feet), whose eigenfunctions a cloud this
/// sparse resolves worst. So the stars' mass stays the default, and this operator is for
/// spectra (bench/README.md, "Stop 27" and "Stop 28").
pub fn star_laplacian_cells(
    points: &[[f64; 3]],
    neighbours: usize,
) -> Result<Laplacian, SpectralError> {
    let StarParts {
        order,
        local,
        nb,
        normals,
        stars,
    } = stars_of(points, neighbours)?;
    let cells = order.scatter(&cloud::cells::cell_areas(&local, &nb, &normals));
    let normals = order.scatter(&normals);
    // As in `star_laplacian`: the neighbourhoods go before the matrix is assembled.
    drop((order, local, nb));
    let mut lap = star_laplacian_on(points, &stars, &normals)?;
    lap.mass = cells;
    // The stars' checks (no surface, a point in no star) hold; a cell is positive unless
    // its point coincides with a neighbour, which the cleaning merges.
    if let Some(vertex) = lap.mass.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        return Err(SpectralError::IsolatedVertex { vertex });
    }
    Ok(lap)
}

/// Neighbours of the PCA normal that orients each star: the nearest 16 of the 30.
///
/// A plane through 30 neighbours tilts wherever the surface bends within them: on a wrist,
/// a finger or a heel, where a body sampled at 5,000 points is two or three spacings
/// across, it lies 40–50° off the surface, and the star projected onto it collapses. With
/// 16 the spectra of the humans as clouds come closer to their meshes' (λ1..λ30 at 5,000
/// points, median error 3.2% → 2.6% clean, 2.4% → 2.2% noisy), and so do the builds'
/// no-learning NN (0.88 → 0.90 clean, 0.83 → 0.84 noisy; bench/README.md). Fewer (6–12)
/// is as good on clean clouds but follows the noise.
pub const NORMAL_NEIGHBOURS: usize = 16;

/// The normals of [`star_laplacian`]: PCA of each point and its [`NORMAL_NEIGHBOURS`]
/// nearest (all of `nb` where it holds fewer), about their centroid.
pub fn star_normals(points: &[[f64; 3]], nb: &cloud::Neighbourhoods) -> Vec<[f64; 3]> {
    cloud::local::pca_normals_of_nearest(points, nb, NORMAL_NEIGHBOURS.min(nb.k))
}

/// [`star_laplacian`] on given stars: `stars.of(i)` are the triangles (i, a, b) of point
/// i's star, Delaunay in the chart of its normal `normals[i]` ([`cloud::delaunay::project`]).
pub fn star_laplacian_on(
    points: &[[f64; 3]],
    stars: &cloud::Stars,
    normals: &[[f64; 3]],
) -> Result<Laplacian, SpectralError> {
    let n = points.len();
    let spokes: Vec<Vec<(u32, f64)>> = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map(|i| spoke_weights(points, stars.of(i), normals[i]))
        .collect();
    let mut mass = vec![0.0; n];
    for t in &stars.tris {
        let a = area(points, *t);
        for &v in t {
            mass[v as usize] += a / 9.0;
        }
    }
    let massless = mass.iter().filter(|&&m| m <= 0.0).count();
    // Most points in no triangle: the cloud spans no surface (a line, up to round-off).
    if 2 * massless > n {
        return Err(CloudError::NoSurface.into());
    }
    if let Some(vertex) = mass.iter().position(|&m| m <= 0.0) {
        return Err(SpectralError::IsolatedVertex { vertex });
    }
    if let Some(vertex) = mass.iter().position(|m| !m.is_finite()) {
        return Err(SpectralError::NonFiniteMass { vertex });
    }
    let entries: usize = spokes.iter().map(Vec::len).sum();
    let mut tri = TriMat::with_capacity((n, n), 2 * entries + n);
    let mut diag = vec![0.0; n];
    for (i, row) in spokes.iter().enumerate() {
        for &(j, w) in row {
            let (j, h) = (j as usize, 0.5 * w);
            tri.add_triplet(i, j, -h);
            tri.add_triplet(j, i, -h);
            diag[i] += h;
            diag[j] += h;
        }
    }
    for (i, d) in diag.into_iter().enumerate() {
        tri.add_triplet(i, i, d);
    }
    let stiffness = tri.to_csc();
    for (v, (r, c)) in stiffness.iter() {
        if !v.is_finite() {
            return Err(SpectralError::NonFiniteEntry { row: r, col: c });
        }
    }
    Ok(Laplacian { stiffness, mass })
}

/// The clamped cotangent weight of each spoke of one star (i, a, b)…, by neighbour index,
/// from the angles in i's chart (normal `n`).
fn spoke_weights(points: &[[f64; 3]], star: &[[u32; 3]], n: [f64; 3]) -> Vec<(u32, f64)> {
    let (bx, by) = tangent_basis(n);
    let mut w: Vec<(u32, f64)> = Vec::with_capacity(2 * star.len());
    for &[i, a, b] in star {
        let c = points[i as usize];
        let (pa, pb) = (project(points, c, bx, by, a), project(points, c, bx, by, b));
        let area2 = (pa.0 * pb.1 - pa.1 * pb.0).abs();
        if area2.is_nan() || area2 <= 0.0 {
            continue;
        }
        // The angle at b is opposite the spoke ia, the angle at a opposite ib; the centre
        // is the chart's origin.
        let cot_at =
            |p: (f64, f64), q: (f64, f64)| (-p.0 * (q.0 - p.0) - p.1 * (q.1 - p.1)) / area2;
        w.push((a, 0.5 * cot_at(pb, pa)));
        w.push((b, 0.5 * cot_at(pa, pb)));
    }
    w.sort_by_key(|&(j, _)| j);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(w.len());
    for (j, x) in w {
        match out.last_mut() {
            Some((k, s)) if *k == j => *s += x,
            _ => out.push((j, x)),
        }
    }
    for e in &mut out {
        e.1 = e.1.max(0.0);
    }
    out.retain(|e| e.1 > 0.0);
    out
}

fn area(points: &[[f64; 3]], t: [u32; 3]) -> f64 {
    let [a, b, c] = t.map(|v| points[v as usize]);
    0.5 * norm(cross(sub(b, a), sub(c, a)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::{grid_square, icosphere};
    use crate::procedural::scan::sample_surface;
    use crate::spectral::{point_cloud_laplacian, smallest_eigenpairs, EigenParams};

    /// `n` random points on the unit sphere (area-uniform on a fine icosphere, pushed out).
    fn sphere_cloud(n: usize, seed: u64) -> Vec<[f64; 3]> {
        sample_surface(&icosphere(5), n, seed)
            .into_iter()
            .map(crate::vec3::unit)
            .collect()
    }

    fn eigenvalues(lap: &Laplacian, k: usize) -> Vec<f64> {
        let p = EigenParams {
            k,
            ..Default::default()
        };
        smallest_eigenpairs(lap, &p).unwrap().values
    }

    /// λ0 = 0, λ1..λ3 within `tol1` of 2 and λ4..λ8 within `tol2` of 6 (the unit sphere).
    fn assert_sphere_spectrum(l: &[f64], tol1: f64, tol2: f64) {
        assert!(l[0].abs() < 1e-8, "{l:?}");
        for (i, &x) in l.iter().enumerate().skip(1) {
            let (want, tol) = if i <= 3 { (2.0, tol1) } else { (6.0, tol2) };
            assert!(
                (x / want - 1.0).abs() < tol,
                "λ{i} = {x}, want {want}: {l:?}"
            );
        }
    }

    fn dense(lap: &Laplacian) -> Vec<Vec<f64>> {
        let n = lap.n();
        let mut a = vec![vec![0.0; n]; n];
        for (v, (r, c)) in lap.stiffness.iter() {
            a[r][c] += *v;
        }
        a
    }

    /// The operator is computed in the points' spatial order and mapped back: it is, bit for
    /// bit, the operator of the same steps in the caller's order (and the cells' mass too).
    #[test]
    fn the_spatial_order_leaves_every_bit_of_the_operator() {
        let pts = sphere_cloud(3000, 7);
        let nb = cloud::k_nearest(&pts, 30).unwrap();
        let normals = star_normals(&pts, &nb);
        let stars = cloud::delaunay::delaunay_stars(&pts, &nb, &normals);
        let want = star_laplacian_on(&pts, &stars, &normals).unwrap();
        let got = star_laplacian(&pts, 30).unwrap();
        assert_eq!(got.stiffness, want.stiffness);
        assert_eq!(got.mass, want.mass);
        let cells = star_laplacian_cells(&pts, 30).unwrap();
        assert_eq!(cells.mass, cloud::cells::cell_areas(&pts, &nb, &normals));
    }

    /// The unit sphere's l(l + 1) with multiplicity 2l + 1, from 4,000 random points: within
    /// 1.5% for l = 1 and 2.5% for l = 2. Sharp & Crane's operator as robust-laplacian 1.1
    /// builds it is 5% low on the same cloud (its normals are tilted, and the intrinsic
    /// flips on the union of stars lower the energy).
    #[test]
    fn random_sphere_cloud_has_the_spheres_spectrum() {
        let pts = sphere_cloud(4000, 3);
        let lap = star_laplacian(&pts, 30).unwrap();
        let area: f64 = lap.mass.iter().sum();
        assert!(
            (area / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01,
            "{area}"
        );
        assert_sphere_spectrum(&eigenvalues(&lap, 9), 0.015, 0.025);
        let r = eigenvalues(&point_cloud_laplacian(&pts, 30, 1e-5).unwrap(), 4);
        assert!(
            r[1] < 2.0 * 0.97,
            "the reference was expected 3%+ low: {r:?}"
        );
    }

    /// The cells' version on the same cloud: at unit area as a build takes them (λ·A/4π),
    /// within 1% for l = 1 and 1.5% for l = 2; the cells add up to the sphere's area within
    /// 3% (a random cloud's gaps lose a little to the clipping disc); the stiffness is the
    /// stars'.
    #[test]
    fn cell_mass_keeps_the_spheres_spectrum() {
        let pts = sphere_cloud(4000, 3);
        let lap = star_laplacian_cells(&pts, 30).unwrap();
        let area: f64 = lap.mass.iter().sum();
        let sphere = 4.0 * std::f64::consts::PI;
        assert!((area / sphere - 1.0).abs() < 0.03, "{area}");
        let l: Vec<f64> = eigenvalues(&lap, 9)
            .iter()
            .map(|x| x * area / sphere)
            .collect();
        assert_sphere_spectrum(&l, 0.01, 0.015);
        let stars = star_laplacian(&pts, 30).unwrap();
        assert_eq!(stars.stiffness, lap.stiffness);
        assert!(stars.mass != lap.mass);
    }

    /// Moving the cloud changes nothing: normals, stars and weights only see differences.
    #[test]
    fn translation_and_rotation_leave_the_operator_unchanged() {
        let pts = sphere_cloud(1500, 5);
        let base = star_laplacian(&pts, 20).unwrap();
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let moved: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| {
                [
                    c * p[0] - s * p[1] + 40.0,
                    s * p[0] + c * p[1] - 25.0,
                    p[2] + 90.0,
                ]
            })
            .collect();
        let other = star_laplacian(&moved, 20).unwrap();
        let (a, b) = (dense(&base), dense(&other));
        for i in 0..pts.len() {
            assert!((base.mass[i] - other.mass[i]).abs() < 1e-9 * base.mass[i]);
            for j in 0..pts.len() {
                assert!(
                    (a[i][j] - b[i][j]).abs() < 1e-8 * (1.0 + a[i][i].abs()),
                    "{i} {j}"
                );
            }
        }
    }

    /// Listing the points in another order permutes the operator.
    #[test]
    fn reordering_the_points_permutes_the_operator() {
        let pts = sphere_cloud(800, 9);
        let n = pts.len();
        let perm: Vec<usize> = (0..n).map(|i| (i * 37 + 11) % n).collect();
        let shuffled: Vec<[f64; 3]> = perm.iter().map(|&i| pts[i]).collect();
        let (a, b) = (
            star_laplacian(&pts, 20).unwrap(),
            star_laplacian(&shuffled, 20).unwrap(),
        );
        let (da, db) = (dense(&a), dense(&b));
        for (x, &i) in perm.iter().enumerate() {
            assert!((a.mass[i] - b.mass[x]).abs() < 1e-12 * a.mass[i]);
            for (y, &j) in perm.iter().enumerate() {
                assert!(
                    (da[i][j] - db[x][y]).abs() < 1e-10 * (1.0 + da[i][i]),
                    "{i} {j}"
                );
            }
        }
    }

    /// One star triangle (0, a, b) bent out of the tangent plane z = 0: a = (1, 0, h) and
    /// b = (0, 1, h) lie in the chart at their 3D distance s = √(1 + h²) along the axes, a
    /// right isosceles triangle with cot 1 at a and b; the 3D triangle is narrower at the
    /// centre (cos θ = h²/s²) and its base angles' cotangent is tan(θ/2) = 0.817 at h = ½.
    #[test]
    fn spoke_weights_come_from_the_chart() {
        let h = 0.5;
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, h], [0.0, 1.0, h]];
        let stars = cloud::Stars {
            offsets: vec![0, 1, 1, 1],
            tris: vec![[0, 1, 2]],
        };
        let lap = star_laplacian_on(&pts, &stars, &[[0.0, 0.0, 1.0]; 3]).unwrap();
        let a = dense(&lap);
        // Aᵢⱼ = −½ (wᵢⱼ + wⱼᵢ), wᵢⱼ = ½ cot 45° from point 0's star, none from theirs.
        for j in [1, 2] {
            assert!((a[0][j] + 0.25).abs() < 1e-15, "{:?}", a[0]);
        }
        assert_eq!(a[1][2], 0.0);
    }

    /// On a flat cloud every interior star is the global Delaunay ring, so the operator is the
    /// planar cotangent Laplacian: it annihilates linear functions away from the boundary,
    /// every weight is non-negative and the rows sum to zero.
    #[test]
    fn flat_cloud_reproduces_linear_functions() {
        let g = grid_square(24, 24);
        // Jitter the grid (seeded) so that no four points are cocircular.
        let pts: Vec<[f64; 3]> = g
            .vertices
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let h = crate::procedural::scan::sample_surface(&icosphere(1), 1, i as u64)[0];
                [p[0] + 0.01 * h[0], p[1] + 0.01 * h[1], 0.0]
            })
            .collect();
        let lap = star_laplacian(&pts, 30).unwrap();
        let a = dense(&lap);
        for (i, p) in pts.iter().enumerate() {
            let row_sum: f64 = a[i].iter().sum();
            assert!(row_sum.abs() < 1e-12 * a[i][i], "row {i} sums to {row_sum}");
            for (j, &v) in a[i].iter().enumerate() {
                assert!(i == j || v <= 0.0, "positive off-diagonal at {i} {j}: {v}");
            }
            let interior = (0..2).all(|d| p[d] > 0.15 && p[d] < 0.85);
            if interior {
                for d in 0..2 {
                    let lx: f64 = (0..pts.len()).map(|j| a[i][j] * pts[j][d]).sum();
                    assert!(lx.abs() < 1e-10, "point {i}: (A x_{d}) = {lx}");
                }
            }
        }
    }

    #[test]
    fn too_few_points_or_a_line_is_an_error() {
        let line: Vec<[f64; 3]> = (0..100)
            .map(|i| [i as f64, 2.0 * i as f64, 0.5 * i as f64])
            .collect();
        let e = star_laplacian(&line, 30).unwrap_err();
        assert!(e.to_string().contains("span no surface"), "{e}");
        let e = star_laplacian(&line[..10], 30).unwrap_err();
        assert!(e.to_string().contains("at least 31"), "{e}");
    }

    /// Two concentric sphere clouds 0.2 apart (about 3 spacings of the inner one, 2.6 of
    /// the outer): the 30 nearest of most outer points reach the inner sphere. Stars on the
    /// points' own sheets keep the spheres almost apart (a few sparse outer points still
    /// link across: 5% of the weight across that stars on all 30 neighbours put there).
    #[test]
    fn close_parallel_sheets_stay_apart() {
        let mut pts = sphere_cloud(3000, 5);
        pts.extend(
            sphere_cloud(3000, 6)
                .into_iter()
                .map(|p| p.map(|c| 1.2 * c)),
        );
        let nb = cloud::k_nearest(&pts, 30).unwrap();
        let crossing = (3000..6000)
            .filter(|&i| nb.of(i).iter().any(|&j| j < 3000))
            .count();
        assert!(
            crossing > 1500,
            "{crossing}: the test needs mixed neighbourhoods"
        );
        let across = |lap: &Laplacian| -> f64 {
            lap.stiffness
                .iter()
                .filter(|(_, (r, c))| *r < 3000 && *c >= 3000)
                .map(|(v, _)| v.abs())
                .sum()
        };
        let sheets = across(&star_laplacian(&pts, 30).unwrap());
        let normals = star_normals(&pts, &nb);
        let all = cloud::Stars::collect(pts.len(), |i| {
            cloud::delaunay::delaunay_star(&pts, i, nb.of(i), normals[i])
        });
        let unfiltered = across(&star_laplacian_on(&pts, &all, &normals).unwrap());
        eprintln!("weight across: {sheets:.4} on sheets, {unfiltered:.4} on all neighbours");
        // 13% with the chart's angles (5% with the triangles' 3D angles, which weaken the
        // steep triangles that bridge the gap but clamp obtuse pairs on the surface).
        assert!(sheets < 0.2 * unfiltered, "{sheets} vs {unfiltered}");
    }

    /// Near a fold (two planes at a right angle, one point per unit area) a plane through
    /// 30 neighbours takes points of the other side and tilts towards the bisector; the
    /// star's normals (16 neighbours) stay closer to their own plane's.
    #[test]
    fn star_normals_tilt_less_at_a_fold() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<[f64; 3]> = (0..400)
            .flat_map(|_| {
                let (u, v, w, t) = (uniform(), uniform(), uniform(), uniform());
                [
                    [10.0 * u, 20.0 * v - 10.0, 0.0],
                    [0.0, 20.0 * t - 10.0, 10.0 * w],
                ]
            })
            .collect();
        let nb = cloud::k_nearest(&pts, 30).unwrap();
        // Points of the floor z = 0 one to two and a half spacings from the fold.
        let median_tilt = |normals: &[[f64; 3]]| {
            let mut t: Vec<f64> = (0..pts.len())
                .filter(|&i| pts[i][2] == 0.0 && (1.0..2.5).contains(&pts[i][0]))
                .filter(|&i| pts[i][1].abs() < 7.0)
                .map(|i| normals[i][2].abs().min(1.0).acos().to_degrees())
                .collect();
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        };
        let ours = median_tilt(&star_normals(&pts, &nb));
        let all = median_tilt(&cloud::local::pca_normals(&pts, &nb));
        eprintln!("median tilt: {ours:.2}° from {NORMAL_NEIGHBOURS}, {all:.2}° from 30");
        assert!(ours < 0.5 * all && all > 1.0, "{ours} vs {all}");
    }
}

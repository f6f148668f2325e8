//! Each point's share of the surface: its restricted Voronoi cell, taken on its tangent
//! plane (the lumped mass of `cloud.operator = "cells"`).
use super::local::tangent_basis;
use super::Neighbourhoods;
use crate::vec3::{dot, sub};
use rayon::prelude::*;

/// Radius of the disc a cell is clipped to, in local spacings √(π d_k² / k) (d_k the
/// distance to the farthest of the k neighbours: the side of the square one point's share
/// of the surface would fill at that density). A cell that its neighbours leave open (the
/// tip of a finger, where the surface turns away from the tangent plane, or a boundary)
/// would otherwise grow over area the surface does not have. Measured on the humans as
/// clouds of 5,000 points (median error of λ1..λ30 against the meshes',
/// `bench/cloud_spectra.rs`, after the default cleaning): a disc of 0.77, 0.93, 1.08 or 1.24
/// spacings gives 1.44%, 1.34%, 1.26% and 1.12% on clean clouds and 1.41%, 1.27%, 1.19%
/// and 1.47% on noisy ones.
pub const CELL_RADIUS: f64 = 1.08;

/// The area of each point's cell: the part of its tangent plane (through the point, normal
/// `normals[i]`) nearer in 3D to the point than to any of its neighbours `nb.of(i)`, within
/// [`CELL_RADIUS`] local spacings of it.
///
/// For a plane point x = pᵢ + u and a neighbour pⱼ = pᵢ + d, |x − pⱼ| ≥ |x − pᵢ| is the
/// half-plane 2 u·d_∥ ≤ |d|², d_∥ the tangential part of d: the cell is the power cell of
/// the projected neighbours weighted by minus their squared height. A neighbour on the far
/// side of a thin part (a palm and the back of the hand, a few spacings apart) projects
/// close to pᵢ but is far in 3D, and takes none of pᵢ's area; in a Voronoi diagram or a
/// triangulation of the projections it would take half. On a smooth surface sampled
/// densely the cells tile it, so their sum is its area (Edelsbroner & Shah's restricted
/// Voronoi diagram, with the tangent plane standing for the surface near each point).
///
/// Each cell is a function of its point's neighbourhood alone: the result does not depend
/// on the number of threads.
pub fn cell_areas(points: &[[f64; 3]], nb: &Neighbourhoods, normals: &[[f64; 3]]) -> Vec<f64> {
    let k = nb.k.max(1) as f64;
    (0..points.len())
        .into_par_iter()
        .with_min_len(256)
        .map_init(
            || (Vec::with_capacity(64), Vec::with_capacity(64)),
            |(poly, out), i| {
                let far = nb.dist_of(i).iter().copied().fold(0.0, f64::max);
                let radius = CELL_RADIUS * far * (std::f64::consts::PI / k).sqrt();
                cell_area(points, i, nb.of(i), normals[i], radius, poly, out)
            },
        )
        .collect()
}

/// One point's cell area (see [`cell_areas`]); `poly` and `out` are scratch.
fn cell_area(
    points: &[[f64; 3]],
    i: usize,
    of: &[u32],
    normal: [f64; 3],
    radius: f64,
    poly: &mut Vec<[f64; 2]>,
    out: &mut Vec<[f64; 2]>,
) -> f64 {
    let (e1, e2) = tangent_basis(normal);
    poly.clear();
    // A square about the disc: the cell within it, clipped to the disc exactly below.
    poly.extend([
        [-radius, -radius],
        [radius, -radius],
        [radius, radius],
        [-radius, radius],
    ]);
    for &j in of {
        let d = sub(points[j as usize], points[i]);
        let (a, b, c) = (dot(d, e1), dot(d, e2), 0.5 * dot(d, d));
        if c.is_nan() || c <= 0.0 {
            continue;
        }
        clip(poly, out, [a, b], c);
        std::mem::swap(poly, out);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    (0..poly.len())
        .map(|s| disc_wedge(poly[s], poly[(s + 1) % poly.len()], radius))
        .sum::<f64>()
        .abs()
}

/// The signed area of the triangle (0, p, q) within the disc of radius r about 0: the
/// edge is cut where it crosses the circle; a piece inside adds its triangle, a piece
/// outside the circular sector it spans. Summed over a polygon's edges this is the area of
/// the polygon within the disc, whatever its orientation in the plane.
fn disc_wedge(p: [f64; 2], q: [f64; 2], r: f64) -> f64 {
    let d = [q[0] - p[0], q[1] - p[1]];
    // |p + t d|² = r²: t² |d|² + 2 t p·d + |p|² − r² = 0.
    let (a, b, c) = (
        d[0] * d[0] + d[1] * d[1],
        p[0] * d[0] + p[1] * d[1],
        p[0] * p[0] + p[1] * p[1] - r * r,
    );
    let mut cuts = [0.0, 1.0, 1.0, 1.0];
    let mut len = 1;
    let disc = b * b - a * c;
    if a > 0.0 && disc > 0.0 {
        let s = disc.sqrt();
        for t in [(-b - s) / a, (-b + s) / a] {
            if t > 0.0 && t < 1.0 {
                cuts[len] = t;
                len += 1;
            }
        }
    }
    cuts[len] = 1.0;
    let at = |t: f64| [p[0] + t * d[0], p[1] + t * d[1]];
    (0..len)
        .map(|s| {
            let (u, v) = (at(cuts[s]), at(cuts[s + 1]));
            let mid = at(0.5 * (cuts[s] + cuts[s + 1]));
            let cross = u[0] * v[1] - u[1] * v[0];
            if mid[0] * mid[0] + mid[1] * mid[1] <= r * r {
                0.5 * cross
            } else {
                0.5 * r * r * cross.atan2(u[0] * v[0] + u[1] * v[1])
            }
        })
        .sum()
}

/// Sutherland–Hodgman: `out` ← the convex polygon `poly` cut to the half-plane g·u ≤ c.
fn clip(poly: &[[f64; 2]], out: &mut Vec<[f64; 2]>, g: [f64; 2], c: f64) {
    out.clear();
    let side = |p: [f64; 2]| g[0] * p[0] + g[1] * p[1] - c;
    for s in 0..poly.len() {
        let (p, q) = (poly[s], poly[(s + 1) % poly.len()]);
        let (fp, fq) = (side(p), side(q));
        if fp <= 0.0 {
            out.push(p);
        }
        if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
            let t = fp / (fp - fq);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::k_nearest;

    /// A grid of `side`² points of spacing 1 in the plane z = `z`, shifted by `shift`.
    fn grid(side: usize, z: f64, shift: f64) -> Vec<[f64; 3]> {
        let mut p = Vec::new();
        for a in 0..side {
            for b in 0..side {
                p.push([a as f64 + shift, b as f64 + shift, z]);
            }
        }
        p
    }

    fn areas_of(pts: &[[f64; 3]], k: usize) -> Vec<f64> {
        let nb = k_nearest(pts, k).unwrap();
        let normals = crate::cloud::local::pca_normals_of_nearest(pts, &nb, 16);
        cell_areas(pts, &nb, &normals)
    }

    /// Cells with every normal along z (the grids' planes), so that only the cells are
    /// tested.
    fn flat_areas(pts: &[[f64; 3]], k: usize) -> Vec<f64> {
        let nb = k_nearest(pts, k).unwrap();
        cell_areas(pts, &nb, &vec![[0.0, 0.0, 1.0]; pts.len()])
    }

    /// `n` random points on the unit sphere: no two distances tie.
    fn sphere_cloud(n: usize) -> Vec<[f64; 3]> {
        let ico = crate::procedural::primitives::icosphere(5);
        crate::procedural::scan::sample_surface(&ico, n, 11)
            .into_iter()
            .map(crate::vec3::unit)
            .collect()
    }

    fn interior(side: usize, margin: usize) -> impl Iterator<Item = usize> {
        (0..side * side).filter(move |&i| {
            let (a, b) = (i / side, i % side);
            a >= margin && b >= margin && a < side - margin && b < side - margin
        })
    }

    #[test]
    fn a_square_grid_has_unit_cells() {
        let pts = grid(20, 0.0, 0.0);
        let areas = flat_areas(&pts, 30);
        for i in interior(20, 3) {
            assert!((areas[i] - 1.0).abs() < 1e-12, "cell {i}: {}", areas[i]);
        }
    }

    /// Two sheets one spacing apart, their grids offset by half a spacing: every point
    /// still owns its own sheet's unit square. A Voronoi diagram of the projections would
    /// give it a half.
    #[test]
    fn the_far_side_of_a_thin_slab_takes_no_area() {
        let mut pts = grid(20, 0.0, 0.0);
        pts.extend(grid(20, 1.0, 0.5));
        let areas = flat_areas(&pts, 30);
        for i in interior(20, 4) {
            assert!((areas[i] - 1.0).abs() < 1e-9, "cell {i}: {}", areas[i]);
            assert!((areas[400 + i] - 1.0).abs() < 1e-9);
        }
    }

    /// An icosphere's vertices (nearly even spacing): the cells tile the sphere. A random
    /// cloud of the same size loses 2% to the clipping disc where it leaves gaps.
    #[test]
    fn a_sphere_cloud_adds_up_to_its_area() {
        let want = 4.0 * std::f64::consts::PI;
        let sphere = crate::procedural::primitives::icosphere(4);
        let total: f64 = areas_of(&sphere.vertices, 30).iter().sum();
        assert!((total / want - 1.0).abs() < 0.005, "{total} vs {want}");
        let total: f64 = areas_of(&sphere_cloud(2562), 30).iter().sum();
        assert!((total / want - 1.0).abs() < 0.03, "{total} vs {want}");
    }

    #[test]
    fn cells_move_with_the_cloud() {
        let pts = sphere_cloud(1500);
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let moved: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| {
                let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
                [
                    q[0] + 2.0,
                    c * q[1] - s * q[2] - 1.0,
                    s * q[1] + c * q[2] + 0.5,
                ]
            })
            .collect();
        let (a, b) = (areas_of(&pts, 30), areas_of(&moved, 30));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9 * x, "{x} vs {y}");
        }
    }

    /// An open cell is clipped to the disc: a grid's corner point keeps the part of the
    /// disc with u, v ≤ ½, which a fine lattice counts independently.
    #[test]
    fn an_open_cell_is_clipped_to_the_disc() {
        let pts = grid(20, 0.0, 0.0);
        let areas = flat_areas(&pts, 30);
        let far = k_nearest(&pts, 30).unwrap().dist_of(0)[29];
        let r = CELL_RADIUS * far * (std::f64::consts::PI / 30.0).sqrt();
        let steps = 2000;
        let h = 2.0 * r / steps as f64;
        let mut inside = 0usize;
        for a in 0..steps {
            for b in 0..steps {
                let (u, v) = (-r + (a as f64 + 0.5) * h, -r + (b as f64 + 0.5) * h);
                if u * u + v * v <= r * r && u <= 0.5 && v <= 0.5 {
                    inside += 1;
                }
            }
        }
        let want = inside as f64 * h * h;
        assert!(
            (areas[0] - want).abs() < 1e-3 * want,
            "{} vs {want}",
            areas[0]
        );
        assert!(want < 0.9 * std::f64::consts::PI * r * r);
    }

    /// The wedge sum is the polygon's area within the disc: a square inside it, a square
    /// holding it, one crossing it.
    #[test]
    fn disc_wedges_add_up() {
        let area = |poly: &[[f64; 2]], r: f64| -> f64 {
            (0..poly.len())
                .map(|s| disc_wedge(poly[s], poly[(s + 1) % poly.len()], r))
                .sum()
        };
        let square = |h: f64| [[-h, -h], [h, -h], [h, h], [-h, h]];
        assert!((area(&square(0.5), 1.0) - 1.0).abs() < 1e-14);
        assert!((area(&square(2.0), 1.0) - std::f64::consts::PI).abs() < 1e-14);
        // The unit disc within |x|, |y| ≤ 0.8: π − 4 segments of height 0.2.
        let seg = (0.8f64).acos() - 0.8 * (1.0 - 0.64f64).sqrt();
        let want = std::f64::consts::PI - 4.0 * seg;
        assert!((area(&square(0.8), 1.0) - want).abs() < 1e-14);
    }
}

//! Point clouds drawn as splats: each point a small disc in its estimated tangent plane,
//! z-buffered at pixel centres, flat Lambert shaded with the faces' light and outlined as
//! they are. Sequential f64 arithmetic: the pixels are a pure function of cloud and view.
//!
//! Per point (model coordinates, so the estimates turn with a rigid motion):
//! - normal: the least-variance axis of its [`NORMAL_NEIGHBOURS`] nearest points (itself
//!   included); none where they span no plane (fewer than 3 points, a line), and such a
//!   point is drawn as a disc facing the viewer;
//! - spacing: the distance to its nearest point at another position.
//!
//! Radius (pixels) = [`SPACINGS`] × the cloud's median spacing, at most [`MAX_RADIUS`] of
//! the fitted extent and at least [`MIN_RADIUS_PX`]. For points spread at random on a
//! surface, a share 2^(−c²) of it lies farther than c median spacings from every point, so
//! c = 3.5 leaves 0.02% open, and the pixels so left open inside the picture are filled
//! from their neighbours ([`fill_pinholes`]): a dense cloud reads as a closed surface. A
//! sparse one reaches the cap first and reads as dots (a body below a few thousand points,
//! a sphere below ~20k). Without a spacing (one point, or all at one position) or when the
//! cloud projects to one spot, the radius is the cap. Splats lie in their tangent planes,
//! so those at the rim are seen edge-on and the silhouette does not grow by the radius.
use super::raster::{
    lambert, outlined, pixel_from, pixel_to, shade_level, BACKGROUND, CREASE_DEPTH_PX, OUTLINE,
};
use super::GreyImage;
use crate::linalg::symmetric_eigen3;
use crate::vec3::dot;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZero;

/// Neighbours (the point included) whose principal axes give a point's normal.
pub const NORMAL_NEIGHBOURS: usize = 12;
/// Splat radius in median nearest-neighbour distances.
pub const SPACINGS: f64 = 3.5;
/// Largest splat radius as a share of the fitted extent (`size · (1 − 2·MARGIN)`).
pub const MAX_RADIUS: f64 = 0.02;
/// Covered nearer neighbours (of 8) that make a pixel a pinhole ([`fill_pinholes`]).
pub const PINHOLE_NEIGHBOURS: usize = 7;
/// Smallest splat radius in pixels: a face-on disc then covers at least one pixel centre
/// (none lies farther than √½ from any point).
pub const MIN_RADIUS_PX: f64 = 0.75;

/// What the picture needs of a cloud besides its view: per-point unit normals (model
/// coordinates, unsigned) and the median spacing.
pub struct CloudShape {
    pub normals: Vec<Option<[f64; 3]>>,
    pub spacing: Option<f64>,
}

/// Normals and spacing of the module doc (finite coordinates).
pub fn estimate(points: &[[f64; 3]]) -> CloudShape {
    let mut spacings = Vec::with_capacity(points.len());
    let mut normals = vec![None; points.len()];
    let Some(k) = NonZero::new(NORMAL_NEIGHBOURS.min(points.len())) else {
        return CloudShape {
            normals,
            spacing: None,
        };
    };
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(points);
    let mut near: Vec<(f64, u32)> = Vec::with_capacity(NORMAL_NEIGHBOURS);
    for (i, p) in points.iter().enumerate() {
        near.clear();
        near.extend(
            tree.nearest_n::<SquaredEuclidean>(p, k)
                .iter()
                .map(|f| (f.distance, f.item as u32)),
        );
        if let Some(&(d, _)) = near.iter().find(|x| x.0 > 0.0) {
            spacings.push(d.sqrt());
        }
        normals[i] = plane_normal(points, &near);
    }
    // The median as a value does not depend on the order the spacings came in.
    let spacing = (!spacings.is_empty()).then(|| {
        let mid = spacings.len() / 2;
        *spacings.select_nth_unstable_by(mid, f64::total_cmp).1
    });
    CloudShape { normals, spacing }
}

/// Least-variance axis of the neighbours; `None` unless the two larger variances are both
/// clearly positive (a plane is spanned).
fn plane_normal(points: &[[f64; 3]], near: &[(f64, u32)]) -> Option<[f64; 3]> {
    let n = near.len() as f64;
    let mut mu = [0.0; 3];
    for &(_, i) in near {
        for k in 0..3 {
            mu[k] += points[i as usize][k] / n;
        }
    }
    let mut c = [[0.0; 3]; 3];
    for &(_, i) in near {
        let p = points[i as usize];
        let d = [p[0] - mu[0], p[1] - mu[1], p[2] - mu[2]];
        for (a, row) in c.iter_mut().enumerate() {
            for (b, cab) in row.iter_mut().enumerate() {
                *cab += d[a] * d[b];
            }
        }
    }
    let (values, vectors) = symmetric_eigen3(c);
    let planar = values[1] > 1e-12 * values[0] && values.iter().all(|v| v.is_finite());
    planar.then_some(vectors[2])
}

/// Splat radius in pixels from the median spacing in pixels (`None`: no spacing, or a cloud
/// projected to one spot) and the fitted extent in pixels.
pub fn radius_px(spacing_px: Option<f64>, fit_px: f64) -> f64 {
    let cap = MAX_RADIUS * fit_px;
    let r = match spacing_px {
        Some(h) if h.is_finite() => (SPACINGS * h).min(cap),
        _ => cap,
    };
    r.max(MIN_RADIUS_PX)
}

/// Draws splats of radius `r` pixels centred at `screen` (x right and y down in pixels, z
/// towards the viewer in pixel units) with unit normals in view coordinates (x right, y
/// up, z towards the viewer; `None`: facing the viewer) into a `size × size` image.
pub fn rasterize(
    screen: &[[f64; 3]],
    normals: &[Option<[f64; 3]>],
    r: f64,
    size: usize,
) -> GreyImage {
    let mut depth = vec![f64::NEG_INFINITY; size * size];
    let mut level = vec![BACKGROUND; size * size];
    for (c, n) in screen.iter().zip(normals) {
        if !c.iter().all(|x| x.is_finite()) {
            continue;
        }
        // Two-sided: the normal turned towards the viewer; screen y points down.
        let n = n.unwrap_or([0.0, 0.0, 1.0]);
        let n = if n[2] < 0.0 { n.map(|x| -x) } else { n };
        let shade = shade_level(lambert(n));
        let (nx, ny, nz) = (n[0], -n[1], n[2].max(1e-9));
        let (x0, x1) = (pixel_from(c[0] - r), pixel_to(c[0] + r, size));
        let (y0, y1) = (pixel_from(c[1] - r), pixel_to(c[1] + r, size));
        for y in y0..y1 {
            let dy = y as f64 + 0.5 - c[1];
            for x in x0..x1 {
                let dx = x as f64 + 0.5 - c[0];
                // The pixel's ray meets the splat's plane at depth offset dz; inside the
                // disc if that point lies within r of the centre.
                let dz = -(nx * dx + ny * dy) / nz;
                if dx * dx + dy * dy + dz * dz > r * r {
                    continue;
                }
                let p = y * size + x;
                let z = c[2] + dz;
                if z > depth[p] {
                    depth[p] = z;
                    level[p] = shade;
                }
            }
        }
    }
    let (depth, level) = fill_pinholes(&depth, &level, size);
    let pixels = (0..size * size)
        .map(|p| {
            if level[p] != BACKGROUND && outlined(&depth, size, p) {
                OUTLINE
            } else {
                level[p]
            }
        })
        .collect();
    GreyImage {
        width: size,
        height: size,
        pixels,
    }
}

/// Pixels that the splats leave open while their surroundings are covered (the 2^(−c²)
/// share of the module doc: the back of the shape or the background shows through one or
/// two pixels, and the crease outline would turn each into a dark speck): a pixel with at
/// least [`PINHOLE_NEIGHBOURS`] of its 8 neighbours nearer by more than
/// [`CREASE_DEPTH_PX`] takes the nearest one's depth and shade. One pass over the unfilled
/// buffers, so the result does not depend on the scan order; a notch of background one
/// pixel wide has at most 6 such neighbours and stays.
fn fill_pinholes(depth: &[f64], level: &[u8], size: usize) -> (Vec<f64>, Vec<u8>) {
    let (mut d, mut l) = (depth.to_vec(), level.to_vec());
    for y in 1..size.saturating_sub(1) {
        for x in 1..size - 1 {
            let p = y * size + x;
            let (mut count, mut best) = (0, None::<usize>);
            for (dx, dy) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let q = (p as isize + dy * size as isize + dx) as usize;
                if level[q] != BACKGROUND && depth[q] > depth[p] + CREASE_DEPTH_PX {
                    count += 1;
                    if best.is_none_or(|b| depth[q] > depth[b]) {
                        best = Some(q);
                    }
                }
            }
            if let (true, Some(b)) = (count >= PINHOLE_NEIGHBOURS, best) {
                d[p] = depth[b];
                l[p] = level[b];
            }
        }
    }
    (d, l)
}

/// The normals of [`CloudShape`] in view coordinates (rows of the view rotation).
pub fn view_normals(shape: &CloudShape, rows: &[[f64; 3]; 3]) -> Vec<Option<[f64; 3]>> {
    shape
        .normals
        .iter()
        .map(|n| n.map(|n| rows.map(|r| dot(r, n))))
        .collect()
}

//! Software rasteriser: orthographic projection, z-buffer at pixel centres, flat Lambert
//! shading and an outline. Sequential f64 arithmetic, so the pixels are a pure function of
//! the mesh and the view.
use super::GreyImage;
use crate::vec3::{cross, dot, sub, unit_or_self};

/// Grey level of the background (never produced by shading, so the silhouette is exactly
/// the set of pixels that are not this value).
pub const BACKGROUND: u8 = 255;
/// Grey level of outline pixels.
pub const OUTLINE: u8 = 40;
/// Shading maps intensity I ∈ [0, 1] to `SHADE_BLACK + SHADE_RANGE · I` (60..=240).
pub const SHADE_BLACK: f64 = 60.0;
pub const SHADE_RANGE: f64 = 180.0;
/// Ambient share of the intensity: I = a + (1 − a)·max(0, n·l).
pub const AMBIENT: f64 = 0.25;
/// Direction towards the light in view coordinates (x right, y up, z towards the viewer):
/// upper left, in front.
pub const LIGHT: [f64; 3] = [-0.45, 0.55, 0.70];
/// A pixel is outlined where a 4-neighbour is background or nearer by more than this many
/// pixel widths (depth is in pixel units): the silhouette and the rims of parts in front.
pub const CREASE_DEPTH_PX: f64 = 4.0;

/// Lambert intensity of a unit normal facing the viewer: a + (1 − a)·max(0, n·l̂).
pub fn lambert(n: [f64; 3]) -> f64 {
    AMBIENT + (1.0 - AMBIENT) * dot(n, unit_or_self(LIGHT)).max(0.0)
}

/// Grey level of intensity `i` (see [`SHADE_BLACK`]).
pub fn shade_level(i: f64) -> u8 {
    (SHADE_BLACK + SHADE_RANGE * i.clamp(0.0, 1.0)).round() as u8
}

/// Twice the signed area of the screen triangle (a, b, p): the edge function.
fn edge(a: [f64; 3], b: [f64; 3], px: f64, py: f64) -> f64 {
    (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])
}

/// Draws triangles given in screen coordinates (x right and y down in pixels, z towards
/// the viewer in pixel units) into a `size × size` image.
pub fn rasterize(screen: &[[f64; 3]], faces: &[[u32; 3]], size: usize) -> GreyImage {
    let mut depth = vec![f64::NEG_INFINITY; size * size];
    let mut face_of = vec![u32::MAX; size * size];
    for (fi, f) in faces.iter().enumerate() {
        let [a, b, c] = f.map(|i| screen[i as usize]);
        let area = edge(a, b, c[0], c[1]);
        if area.abs() < 1e-12 {
            continue; // seen edge-on: covers no pixel centre
        }
        let lo = |k: usize| a[k].min(b[k]).min(c[k]);
        let hi = |k: usize| a[k].max(b[k]).max(c[k]);
        let (x0, x1) = (pixel_from(lo(0)), pixel_to(hi(0), size));
        let (y0, y1) = (pixel_from(lo(1)), pixel_to(hi(1), size));
        for y in y0..y1 {
            let py = y as f64 + 0.5;
            for x in x0..x1 {
                let px = x as f64 + 0.5;
                // Barycentric weights, positive inside for either winding.
                let w0 = edge(b, c, px, py) / area;
                let w1 = edge(c, a, px, py) / area;
                let w2 = edge(a, b, px, py) / area;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let p = y * size + x;
                if z > depth[p] {
                    depth[p] = z;
                    face_of[p] = fi as u32;
                }
            }
        }
    }
    let level: Vec<u8> = faces
        .iter()
        .map(|f| shade_level(lambert(facing_normal(f.map(|i| screen[i as usize])))))
        .collect();
    let mut pixels = vec![BACKGROUND; size * size];
    for p in 0..size * size {
        if face_of[p] != u32::MAX {
            pixels[p] = if outlined(&depth, size, p) {
                OUTLINE
            } else {
                level[face_of[p] as usize]
            };
        }
    }
    GreyImage {
        width: size,
        height: size,
        pixels,
    }
}

/// First pixel whose centre can lie at or after coordinate `v`.
pub(super) fn pixel_from(v: f64) -> usize {
    (v - 0.5).ceil().max(0.0) as usize
}

/// One past the last pixel whose centre can lie at or before `v`, clipped to the image.
pub(super) fn pixel_to(v: f64, size: usize) -> usize {
    ((v - 0.5).floor() + 1.0).clamp(0.0, size as f64) as usize
}

/// Unit normal of a screen triangle in view coordinates (x right, y up, z towards the
/// viewer), turned towards the viewer (two-sided lighting: winding is not trusted).
fn facing_normal(t: [[f64; 3]; 3]) -> [f64; 3] {
    // Screen y points down: flip it back to view coordinates.
    let v = t.map(|p| [p[0], -p[1], p[2]]);
    let n = unit_or_self(cross(sub(v[1], v[0]), sub(v[2], v[0])));
    if n[2] < 0.0 {
        n.map(|x| -x)
    } else {
        n
    }
}

/// Outline test of a covered pixel: a 4-neighbour (or the image border) is background, or
/// a 4-neighbour is nearer by more than [`CREASE_DEPTH_PX`].
pub(super) fn outlined(depth: &[f64], size: usize, p: usize) -> bool {
    let (x, y) = (p % size, p / size);
    let here = depth[p];
    let mut neighbours = [None; 4];
    if x > 0 {
        neighbours[0] = Some(p - 1);
    }
    if x + 1 < size {
        neighbours[1] = Some(p + 1);
    }
    if y > 0 {
        neighbours[2] = Some(p - size);
    }
    if y + 1 < size {
        neighbours[3] = Some(p + size);
    }
    neighbours.iter().any(|q| match q {
        None => true,
        Some(q) => depth[*q] == f64::NEG_INFINITY || depth[*q] > here + CREASE_DEPTH_PX,
    })
}

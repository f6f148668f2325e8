//! Thumbnails: a mesh drawn on the CPU (no GPU, no browser) in its canonical view, as a
//! small greyscale PNG.
//!
//! The view: the shape's canonical frame ([`frame::canonical_frame`]: principal axes of the
//! area-weighted surface, signs by third moments) puts e₁ (largest variance, a body's height)
//! along the screen's vertical, its skewed end down, and e₃ (smallest, a body's depth)
//! towards the viewer; the shape is then turned
//! by `yaw` about the vertical and tilted by `pitch` towards the viewer, projected
//! orthographically and scaled so that its larger projected extent fills the image less a
//! margin. Pixels are sampled at their centres with a z-buffer ([`raster`]), flat Lambert
//! shading from a fixed light and an outline on the silhouette and where a part lies in
//! front of another. Pure: the same mesh and view give the same bytes.
//!
//! A mesh without faces is a point cloud, its vertices the points ([`splat`]): its frame
//! weighs every point the same ([`frame::cloud_frame`]), its points' projected bounding box
//! is fitted as a mesh's is, and each point is drawn as a small disc in the tangent plane
//! of its nearest neighbours (a `kiddo` k-d tree), shaded by that plane's normal with the same light,
//! z-buffer and outline, its radius a multiple of the cloud's median point spacing (so a
//! dense cloud looks closed and a sparse one dotted). One point, or a cloud seen end-on so
//! that it projects to one spot, is one centred dot.
pub mod frame;
pub mod raster;
pub mod splat;

use crate::vec3::{dot, sub};
use frame::canonical_frame;
use serde::{Deserialize, Serialize};

/// Share of the image left blank on each side.
pub const MARGIN: f64 = 0.06;
/// Smallest and largest image side in pixels.
pub const SIZE_RANGE: (u32, u32) = (16, 2048);

/// What a picture depends on besides the mesh (part of the thumbnail stage's key).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ViewParams {
    /// Image side in pixels (square).
    pub size: u32,
    /// Turn about the vertical (e₁), degrees; positive shows more of the shape's left side.
    pub yaw: f64,
    /// Tilt towards the viewer, degrees (the camera above the shape for positive values).
    pub pitch: f64,
}

impl ViewParams {
    /// The report's thumbnails: 112 px, a three-quarter view from slightly above.
    pub const THUMBNAIL: ViewParams = ViewParams {
        size: 112,
        yaw: 25.0,
        pitch: 10.0,
    };
    /// `csd render`'s view at a given size.
    pub fn with_size(size: u32) -> ViewParams {
        ViewParams {
            size,
            ..ViewParams::THUMBNAIL
        }
    }
}

/// Why a mesh cannot be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    #[error("image size {0} is outside {min}..={max} pixels", min = SIZE_RANGE.0, max = SIZE_RANGE.1)]
    Size(u32),
    #[error("the view angles must be finite")]
    Angles,
    #[error("the mesh has nothing to draw (faces all degenerate, or no faces and no points)")]
    NoArea,
    #[error("a face refers to vertex {0}, which does not exist")]
    BadIndex(u32),
    #[error("a vertex coordinate is not finite")]
    NonFinite,
    #[error("cannot encode the PNG: {0}")]
    Encode(String),
}

/// An 8-bit greyscale image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl GreyImage {
    /// Pixels that are not background: the silhouette.
    pub fn covered(&self) -> usize {
        self.pixels
            .iter()
            .filter(|&&p| p != raster::BACKGROUND)
            .count()
    }
}

/// The view rotation: rows are the view's x (right), y (up) and z (towards the viewer)
/// directions in model coordinates, with the frame's origin. View coordinates of a point x
/// are `rows · (x − origin)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewTransform {
    pub origin: [f64; 3],
    pub rows: [[f64; 3]; 3],
}

impl ViewTransform {
    /// View coordinates of a model point.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let d = sub(x, self.origin);
        self.rows.map(|r| dot(r, d))
    }
}

fn check(m: &crate::mesh::Mesh, view: &ViewParams) -> Result<(), RenderError> {
    if view.size < SIZE_RANGE.0 || view.size > SIZE_RANGE.1 {
        return Err(RenderError::Size(view.size));
    }
    if !(view.yaw.is_finite() && view.pitch.is_finite()) {
        return Err(RenderError::Angles);
    }
    let n = m.vertices.len();
    if let Some(&i) = m.faces.iter().flatten().find(|&&i| i as usize >= n) {
        return Err(RenderError::BadIndex(i));
    }
    if m.vertices.iter().flatten().any(|c| !c.is_finite()) {
        return Err(RenderError::NonFinite);
    }
    Ok(())
}

/// The canonical view of `m` turned by the view's angles: base rows (e₂, −e₁, e₃), so the
/// skewed end of the long axis points down (a body's legs: their long thin tail is what
/// skews its height distribution) and the skewed side of the short axis faces the viewer;
/// a proper rotation (the frame's, turned 180° about e₃). Then yaw about the view's y, then
/// pitch about its x.
pub fn view_transform(
    m: &crate::mesh::Mesh,
    view: &ViewParams,
) -> Result<ViewTransform, RenderError> {
    check(m, view)?;
    let f = canonical_frame(m).ok_or(RenderError::NoArea)?;
    let [e1, e2, e3] = f.axes;
    let base = [e2, e1.map(|x| -x), e3];
    let (sy, cy) = view.yaw.to_radians().sin_cos();
    let (sp, cp) = view.pitch.to_radians().sin_cos();
    // Yaw about y: x' = c·x + s·z, z' = −s·x + c·z.
    let yawed = [
        lin(cy, base[0], sy, base[2]),
        base[1],
        lin(-sy, base[0], cy, base[2]),
    ];
    // Pitch about x: y' = c·y − s·z, z' = s·y + c·z (the top turns towards the viewer).
    let rows = [
        yawed[0],
        lin(cp, yawed[1], -sp, yawed[2]),
        lin(sp, yawed[1], cp, yawed[2]),
    ];
    Ok(ViewTransform {
        origin: f.origin,
        rows,
    })
}

fn lin(a: f64, u: [f64; 3], b: f64, v: [f64; 3]) -> [f64; 3] {
    [
        a * u[0] + b * v[0],
        a * u[1] + b * v[1],
        a * u[2] + b * v[2],
    ]
}

/// Pixel size in model units and the screen coordinates of every vertex: x right and y
/// down in pixels, z towards the viewer in pixels; the projected bounding box (of the
/// faces' vertices, or of every point of a cloud) is centred and its larger side spans
/// `size · (1 − 2·MARGIN)` pixels. A cloud that projects to one spot (an extent below 1e-9
/// of its depth range: round-off, not shape) is centred at zero scale (pixel size ∞).
pub fn screen_coordinates(
    m: &crate::mesh::Mesh,
    t: &ViewTransform,
    size: u32,
) -> Result<(f64, Vec<[f64; 3]>), RenderError> {
    let v: Vec<[f64; 3]> = m.vertices.iter().map(|&x| t.apply(x)).collect();
    let cloud = m.faces.is_empty();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut extend = |p: [f64; 3]| {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    if cloud {
        v.iter().for_each(|&p| extend(p));
    } else {
        m.faces
            .iter()
            .flatten()
            .for_each(|&i| extend(v[i as usize]));
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let spot = cloud && (extent == 0.0 || extent <= 1e-9 * (hi[2] - lo[2]));
    if !(extent > 0.0 && extent.is_finite() || spot) {
        return Err(RenderError::NoArea);
    }
    let s = size as f64;
    let k = if spot {
        0.0
    } else {
        s * (1.0 - 2.0 * MARGIN) / extent
    };
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let screen = v
        .iter()
        .map(|p| {
            [
                s / 2.0 + (p[0] - cx) * k,
                s / 2.0 - (p[1] - cy) * k,
                p[2] * k,
            ]
        })
        .collect();
    Ok((1.0 / k, screen))
}

/// Draws `m` in its canonical view (module doc): its faces, or its points if it has none.
pub fn render_mesh(m: &crate::mesh::Mesh, view: &ViewParams) -> Result<GreyImage, RenderError> {
    let t = view_transform(m, view)?;
    let (pixel, screen) = screen_coordinates(m, &t, view.size)?;
    let size = view.size as usize;
    if !m.faces.is_empty() {
        return Ok(raster::rasterize(&screen, &m.faces, size));
    }
    let shape = splat::estimate(&m.vertices);
    let spacing_px = shape
        .spacing
        .filter(|_| pixel.is_finite())
        .map(|h| h / pixel);
    let r = splat::radius_px(spacing_px, size as f64 * (1.0 - 2.0 * MARGIN));
    let normals = splat::view_normals(&shape, &t.rows);
    Ok(splat::rasterize(&screen, &normals, r, size))
}

/// 8-bit greyscale PNG of an image (deflate "high", adaptive filters: small, and the same
/// bytes for the same pixels).
pub fn encode_png(img: &GreyImage) -> Result<Vec<u8>, RenderError> {
    let e = |x: png::EncodingError| RenderError::Encode(x.to_string());
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, img.width as u32, img.height as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        let mut w = enc.write_header().map_err(e)?;
        w.write_image_data(&img.pixels).map_err(e)?;
        w.finish().map_err(e)?;
    }
    Ok(out)
}

/// Decodes an 8-bit greyscale PNG (what [`encode_png`] writes); for tests and checks.
pub fn decode_png(bytes: &[u8]) -> Result<GreyImage, String> {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = dec.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; r.output_buffer_size().ok_or("image too large")?];
    let info = r.next_frame(&mut buf).map_err(|e| e.to_string())?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Eight {
        return Err(format!(
            "expected 8-bit greyscale, got {:?} {:?}",
            info.color_type, info.bit_depth
        ));
    }
    buf.truncate(info.buffer_size());
    Ok(GreyImage {
        width: info.width as usize,
        height: info.height as usize,
        pixels: buf,
    })
}

/// The mesh rendered and encoded: the thumbnail stage's value and `csd render`'s output.
pub fn render_png(m: &crate::mesh::Mesh, view: &ViewParams) -> Result<Vec<u8>, RenderError> {
    encode_png(&render_mesh(m, view)?)
}

#[cfg(test)]
mod tests;

//! What a picture must show: silhouette area, a shaded disc, invariance under rigid motions.
use super::raster::{lambert, shade_level, BACKGROUND, OUTLINE};
use super::*;
use crate::mesh::repair::triangle_area;
use crate::mesh::Mesh;
use crate::procedural::primitives::icosphere;
use frame::{cross, normalize};

/// A convex ellipsoid with semi-axes 3, 2, 1.2.
fn ellipsoid() -> Mesh {
    let mut m = icosphere(4);
    for v in &mut m.vertices {
        *v = [3.0 * v[0], 2.0 * v[1], 1.2 * v[2]];
    }
    m
}

/// No symmetry: a stretched sphere with bulges towards +x and +z (third moments ≠ 0).
fn lopsided() -> Mesh {
    let mut m = icosphere(4);
    for v in &mut m.vertices {
        let bump = 0.4 * v[0].max(0.0).powi(2) + 0.3 * v[2].max(0.0).powi(2);
        *v = [
            3.0 * v[0] * (1.0 + bump),
            2.0 * v[1] + 0.3 * v[0] * v[0],
            v[2] * (1.0 + bump),
        ];
    }
    m
}

/// Rotation about a unit axis by `angle` (Rodrigues), applied to every vertex, then a shift.
fn moved(m: &Mesh, axis: [f64; 3], angle: f64, shift: [f64; 3]) -> Mesh {
    let k = normalize(axis);
    let (s, c) = angle.sin_cos();
    let rot = |v: [f64; 3]| {
        let kv = cross(k, v);
        let kd = frame::dot(k, v);
        [0, 1, 2].map(|i| v[i] * c + kv[i] * s + k[i] * kd * (1.0 - c) + shift[i])
    };
    Mesh {
        vertices: m.vertices.iter().map(|&v| rot(v)).collect(),
        faces: m.faces.clone(),
    }
}

/// Area of a convex closed mesh's orthographic shadow along unit `d`: every line along d
/// crosses the surface twice, so it is ½ Σ_t A_t |n_t · d|.
fn convex_shadow_area(m: &Mesh, d: [f64; 3]) -> f64 {
    m.faces
        .iter()
        .map(|f| {
            let t = f.map(|i| m.vertices[i as usize]);
            let n = normalize(cross(frame::sub(t[1], t[0]), frame::sub(t[2], t[0])));
            triangle_area(t[0], t[1], t[2]) * frame::dot(n, d).abs()
        })
        .sum::<f64>()
        / 2.0
}

#[test]
fn silhouette_area_matches_the_projected_area() {
    let m = ellipsoid();
    for (yaw, pitch) in [(0.0, 0.0), (25.0, 10.0), (60.0, 40.0), (-80.0, 75.0)] {
        let view = ViewParams {
            size: 256,
            yaw,
            pitch,
        };
        let t = view_transform(&m, &view).unwrap();
        let (pixel, _) = screen_coordinates(&m, &t, view.size).unwrap();
        let expected = convex_shadow_area(&m, t.rows[2]) / (pixel * pixel);
        let got = render_mesh(&m, &view).unwrap().covered() as f64;
        let rel = (got - expected).abs() / expected;
        eprintln!("yaw {yaw} pitch {pitch}: {got} px, projected {expected:.1} px");
        assert!(
            rel < 0.002,
            "yaw {yaw} pitch {pitch}: {got} px vs {expected:.1} px"
        );
    }
}

#[test]
fn a_sphere_is_a_disc_shaded_away_from_the_light() {
    let m = icosphere(4);
    let view = ViewParams {
        size: 128,
        yaw: 0.0,
        pitch: 0.0,
    };
    let img = render_mesh(&m, &view).unwrap();
    let t = view_transform(&m, &view).unwrap();
    let (pixel, screen) = screen_coordinates(&m, &t, 128).unwrap();
    // Centre and radius in pixels from the vertices (the icosphere's vertices are on the unit sphere).
    let c = screen
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let c = c.map(|x| x / screen.len() as f64);
    let r = 1.0 / pixel;
    let (mut errors, mut count) = (0.0, 0usize);
    let mut bins = [(0.0, 0usize); 5];
    for y in 0..128 {
        for x in 0..128 {
            let v = img.pixels[y * 128 + x];
            let (dx, dy) = (x as f64 + 0.5 - c[0], y as f64 + 0.5 - c[1]);
            let d = (dx * dx + dy * dy).sqrt();
            // A disc: covered inside r − 1, background outside r + 1.
            if d < r - 1.0 {
                assert_ne!(v, BACKGROUND, "hole at ({x}, {y})");
            }
            if d > r + 1.0 {
                assert_eq!(v, BACKGROUND, "outside the disc at ({x}, {y})");
            }
            if d < 0.85 * r && v != OUTLINE {
                // The sphere's normal at this pixel, in view coordinates (y up).
                let n = [dx / r, -dy / r, (1.0 - (d / r).powi(2)).sqrt()];
                errors += (v as f64 - shade_level(lambert(n)) as f64).abs();
                count += 1;
                let ndl = frame::dot(n, normalize(raster::LIGHT));
                let b = (((ndl + 1.0) / 2.0 * 5.0) as usize).min(4);
                bins[b].0 += v as f64;
                bins[b].1 += 1;
            }
        }
    }
    let mean_error = errors / count as f64;
    assert!(
        mean_error < 3.0,
        "mean |shade − Lambert| = {mean_error} grey levels"
    );
    // Falls off from the light: mean grey rises with n·l bin by bin.
    let means: Vec<f64> = bins
        .iter()
        .filter(|b| b.1 > 20)
        .map(|b| b.0 / b.1 as f64)
        .collect();
    assert!(means.len() >= 3, "{bins:?}");
    assert!(means.windows(2).all(|w| w[1] > w[0] + 5.0), "{means:?}");
    // The brightest pixel faces the light: up and to the left of the centre.
    let (best, _) = img
        .pixels
        .iter()
        .enumerate()
        .filter(|(_, &v)| v != BACKGROUND)
        .max_by_key(|(i, &v)| (v, std::cmp::Reverse(*i)))
        .unwrap();
    let l = normalize(raster::LIGHT);
    let at = [c[0] + r * l[0], c[1] - r * l[1]];
    let (bx, by) = ((best % 128) as f64 + 0.5, (best / 128) as f64 + 0.5);
    assert!(((bx - at[0]).powi(2) + (by - at[1]).powi(2)).sqrt() < 0.15 * r);
}

#[test]
fn rotated_and_translated_copies_give_the_same_picture() {
    let m = lopsided();
    let view = ViewParams::THUMBNAIL;
    let a = render_mesh(&m, &view).unwrap();
    let bytes = encode_png(&a).unwrap();
    for (axis, angle, shift) in [
        ([0.3, -1.0, 0.5], 1.1, [10.0, -3.0, 7.5]),
        ([1.0, 1.0, 1.0], 2.9, [0.0, 0.0, -100.0]),
        ([0.0, 0.0, 1.0], std::f64::consts::PI, [0.25, 0.5, 0.0]),
    ] {
        let b = render_mesh(&moved(&m, axis, angle, shift), &view).unwrap();
        // Same pixels up to round-off (~1e-15 of the size) deciding a pixel centre that
        // lies on an edge, or a grey level at a rounding boundary: near-identical, not
        // guaranteed identical bytes.
        let differ = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(x, y)| x != y)
            .count();
        eprintln!(
            "rotation about {axis:?}: {differ} of {} pixels differ",
            a.pixels.len()
        );
        assert!(differ <= 10, "{differ} pixels differ (axis {axis:?})");
        if differ == 0 {
            assert_eq!(encode_png(&b).unwrap(), bytes);
        }
    }
    // A mirror image is a different picture (the frame is right-handed, never mirrored).
    let mirrored = Mesh {
        vertices: m.vertices.iter().map(|v| [-v[0], v[1], v[2]]).collect(),
        faces: m.faces.clone(),
    };
    let c = render_mesh(&mirrored, &view).unwrap();
    let differ = a
        .pixels
        .iter()
        .zip(&c.pixels)
        .filter(|(x, y)| x != y)
        .count();
    assert!(differ > 200, "{differ}");
}

#[test]
fn png_round_trips_and_is_deterministic() {
    let m = lopsided();
    let view = ViewParams::with_size(64);
    let img = render_mesh(&m, &view).unwrap();
    let png = render_png(&m, &view).unwrap();
    assert_eq!(png, render_png(&m, &view).unwrap());
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(decode_png(&png).unwrap(), img);
    assert!(img.covered() > 64 * 64 / 10);
}

#[test]
fn bad_input_is_an_error() {
    let m = lopsided();
    assert_eq!(
        render_mesh(&m, &ViewParams::with_size(8)),
        Err(RenderError::Size(8))
    );
    let empty = Mesh {
        vertices: vec![[0.0; 3]; 3],
        faces: vec![[0, 1, 2]],
    };
    assert_eq!(
        render_mesh(&empty, &ViewParams::THUMBNAIL),
        Err(RenderError::NoArea)
    );
    let bad = Mesh {
        vertices: vec![[0.0; 3]; 2],
        faces: vec![[0, 1, 2]],
    };
    assert_eq!(
        render_mesh(&bad, &ViewParams::THUMBNAIL),
        Err(RenderError::BadIndex(2))
    );
    let nan = Mesh {
        vertices: vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    assert_eq!(
        render_mesh(&nan, &ViewParams::THUMBNAIL),
        Err(RenderError::NonFinite)
    );
}

/// Silhouette intersection over union of two pictures of one size.
fn silhouette_iou(a: &GreyImage, b: &GreyImage) -> f64 {
    let on = |p: u8| p != BACKGROUND;
    let both = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(x, y)| on(**x) && on(**y))
        .count();
    let any = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(x, y)| on(**x) || on(**y))
        .count();
    both as f64 / any as f64
}

#[test]
fn one_body_in_random_rigid_motions_gives_one_picture() {
    // The demo's rest pose (pose_noise 0): instances differ only by a random rotation and
    // shift, and by how the meshing grid cuts them, so the pictures agree up to that.
    let spec = crate::procedural::demo::DemoSpec {
        pose_noise: 0.0,
        ..Default::default()
    };
    let view = ViewParams::THUMBNAIL;
    let first = render_mesh(&crate::procedural::demo::generate_shape(&spec, 0, 0), &view).unwrap();
    for i in 1..4 {
        let other =
            render_mesh(&crate::procedural::demo::generate_shape(&spec, 0, i), &view).unwrap();
        let iou = silhouette_iou(&first, &other);
        eprintln!("instance {i}: silhouette IoU {iou:.3}");
        assert!(iou > 0.95, "instance {i}: silhouette IoU {iou}");
    }
    // Upside down is another picture: the sign rule is what makes them agree.
    let flipped = {
        let m = crate::procedural::demo::generate_shape(&spec, 0, 0);
        let t = view_transform(&m, &view).unwrap();
        let (_, mut screen) = screen_coordinates(&m, &t, view.size).unwrap();
        let s = view.size as f64;
        for p in &mut screen {
            // A half turn about the view direction.
            *p = [s - p[0], s - p[1], p[2]];
        }
        raster::rasterize(&screen, &m.faces, view.size as usize)
    };
    let iou = silhouette_iou(&first, &flipped);
    eprintln!("upside down: silhouette IoU {iou:.3}");
    assert!(iou < 0.6);
}

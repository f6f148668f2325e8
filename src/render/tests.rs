//! What a picture must show: silhouette area, a shaded disc, invariance under rigid motions.
use super::raster::{lambert, shade_level, BACKGROUND, OUTLINE};
use super::*;
use crate::mesh::repair::triangle_area;
use crate::mesh::Mesh;
use crate::procedural::primitives::icosphere;
use crate::vec3::{cross, dot, sub, unit_or_self};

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
    let k = unit_or_self(axis);
    let (s, c) = angle.sin_cos();
    let rot = |v: [f64; 3]| {
        let kv = cross(k, v);
        let kd = dot(k, v);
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
            let n = unit_or_self(cross(sub(t[1], t[0]), sub(t[2], t[0])));
            triangle_area(t[0], t[1], t[2]) * dot(n, d).abs()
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
                let ndl = dot(n, unit_or_self(raster::LIGHT));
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
    let l = unit_or_self(raster::LIGHT);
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

// ------------------------------------------------------------------ point clouds

/// `n` points on `m`'s surface, area-uniform: a triangle with probability ∝ area, then a
/// uniform barycentric point.
fn sample_surface(m: &Mesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut cumulative = Vec::with_capacity(m.faces.len());
    let mut total = 0.0;
    for f in &m.faces {
        let t = f.map(|i| m.vertices[i as usize]);
        total += triangle_area(t[0], t[1], t[2]);
        cumulative.push(total);
    }
    (0..n)
        .map(|_| {
            let u: f64 = rng.random_range(0.0..total);
            let fi = cumulative
                .partition_point(|&c| c <= u)
                .min(m.faces.len() - 1);
            let [a, b, c] = m.faces[fi].map(|i| m.vertices[i as usize]);
            let (r1, r2): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            let s = r1.sqrt();
            let w = [1.0 - s, s * (1.0 - r2), s * r2];
            [0, 1, 2].map(|k| w[0] * a[k] + w[1] * b[k] + w[2] * c[k])
        })
        .collect()
}

fn cloud(points: Vec<[f64; 3]>) -> Mesh {
    Mesh {
        vertices: points,
        faces: Vec::new(),
    }
}

/// `n` points uniform on the unit sphere (z uniform in [−1, 1], longitude uniform).
fn unit_sphere_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z: f64 = rng.random_range(-1.0..1.0);
            let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let rho = (1.0 - z * z).sqrt();
            [rho * phi.cos(), rho * phi.sin(), z]
        })
        .collect()
}

fn differing_pixels(a: &GreyImage, b: &GreyImage) -> usize {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(x, y)| x != y)
        .count()
}

#[test]
fn a_dense_sphere_cloud_is_a_closed_disc_shaded_like_the_mesh() {
    let m = cloud(unit_sphere_points(40_000, 1));
    let view = ViewParams {
        size: 128,
        yaw: 0.0,
        pitch: 0.0,
    };
    let img = render_mesh(&m, &view).unwrap();
    let t = view_transform(&m, &view).unwrap();
    let (pixel, screen) = screen_coordinates(&m, &t, 128).unwrap();
    // The centre projects to the mean of the points (the frame's origin, view z = 0).
    let o = t.apply([0.0; 3]);
    let c0 = screen.iter().zip(&m.vertices).next().unwrap();
    let c = [
        c0.0[0] - (t.apply(*c0.1)[0] - o[0]) / pixel,
        c0.0[1] + (t.apply(*c0.1)[1] - o[1]) / pixel,
    ];
    let r = 1.0 / pixel;
    let disc = std::f64::consts::PI * r * r;
    let covered = img.covered() as f64;
    eprintln!("covered {covered} px, π r² = {disc:.1} px (r = {r:.2} px)");
    assert!((covered - disc).abs() < 0.02 * disc, "{covered} vs {disc}");
    let (mut errors, mut count, mut holes) = (0.0, 0usize, 0usize);
    let mut bins = [(0.0, 0usize); 5];
    for y in 0..128 {
        for x in 0..128 {
            let v = img.pixels[y * 128 + x];
            let (dx, dy) = (x as f64 + 0.5 - c[0], y as f64 + 0.5 - c[1]);
            let d = (dx * dx + dy * dy).sqrt();
            if d > r + 1.0 {
                assert_eq!(v, BACKGROUND, "outside the disc at ({x}, {y})");
            }
            if d < 0.85 * r {
                holes += usize::from(v == BACKGROUND || v == OUTLINE);
                if v == BACKGROUND || v == OUTLINE {
                    continue;
                }
                let n = [dx / r, -dy / r, (1.0 - (d / r).powi(2)).sqrt()];
                errors += (v as f64 - shade_level(lambert(n)) as f64).abs();
                count += 1;
                let ndl = dot(n, unit_or_self(raster::LIGHT));
                let b = (((ndl + 1.0) / 2.0 * 5.0) as usize).min(4);
                bins[b].0 += v as f64;
                bins[b].1 += 1;
            }
        }
    }
    let mean_error = errors / count as f64;
    eprintln!("mean |shade − Lambert| {mean_error:.2}, {holes} holes or specks of {count}");
    assert!(holes * 200 < count, "{holes} of {count} inner pixels open");
    assert!(mean_error < 4.0, "mean |shade − Lambert| = {mean_error}");
    let means: Vec<f64> = bins
        .iter()
        .filter(|b| b.1 > 20)
        .map(|b| b.0 / b.1 as f64)
        .collect();
    assert!(means.len() >= 3, "{bins:?}");
    assert!(means.windows(2).all(|w| w[1] > w[0] + 5.0), "{means:?}");
}

#[test]
fn a_sparse_cloud_is_dots() {
    // 300 points on the sphere: the radius reaches its cap, most of the disc stays open.
    let m = cloud(unit_sphere_points(300, 2));
    let view = ViewParams::with_size(128);
    let img = render_mesh(&m, &view).unwrap();
    let t = view_transform(&m, &view).unwrap();
    let (pixel, _) = screen_coordinates(&m, &t, 128).unwrap();
    let disc = std::f64::consts::PI / (pixel * pixel);
    let share = img.covered() as f64 / disc;
    eprintln!("sparse cloud covers {share:.3} of its disc");
    assert!(share > 0.05 && share < 0.5, "{share}");
}

#[test]
fn a_cloud_gets_the_frame_of_the_surface_it_was_sampled_from() {
    let m = lopsided();
    let f = frame::canonical_frame(&m).unwrap();
    let g = frame::canonical_frame(&cloud(sample_surface(&m, 50_000, 3))).unwrap();
    let g2 = frame::cloud_frame(&sample_surface(&m, 50_000, 3)).unwrap();
    assert_eq!(g, g2);
    for k in 0..3 {
        let cos = dot(f.axes[k], g.axes[k]);
        eprintln!(
            "axis {k}: cos {cos:.5}, variance {} vs {}",
            f.variances[k], g.variances[k]
        );
        assert!(cos > 0.995, "axis {k}: {:?} vs {:?}", f.axes[k], g.axes[k]);
        assert!((f.origin[k] - g.origin[k]).abs() < 0.02);
        assert!((f.variances[k] / g.variances[k] - 1.0).abs() < 0.03);
    }
}

#[test]
fn a_sampled_cloud_has_the_silhouette_of_its_mesh() {
    let spec = crate::procedural::demo::DemoSpec::default();
    let body = crate::procedural::demo::generate_shape(&spec, 1, 0);
    for (name, m, n) in [("lopsided", lopsided(), 30_000), ("body", body, 30_000)] {
        for view in [ViewParams::THUMBNAIL, ViewParams::with_size(256)] {
            let a = render_mesh(&m, &view).unwrap();
            let b = render_mesh(&cloud(sample_surface(&m, n, 4)), &view).unwrap();
            let iou = silhouette_iou(&a, &b);
            eprintln!("{name} at {} px: silhouette IoU {iou:.3}", view.size);
            assert!(iou > 0.9, "{name} at {} px: IoU {iou}", view.size);
        }
    }
}

#[test]
fn rotated_and_translated_clouds_give_the_same_picture() {
    let points = sample_surface(&lopsided(), 20_000, 5);
    let view = ViewParams::THUMBNAIL;
    let a = render_mesh(&cloud(points.clone()), &view).unwrap();
    for (axis, angle, shift) in [
        ([0.3, -1.0, 0.5], 1.1, [10.0, -3.0, 7.5]),
        ([1.0, 1.0, 1.0], 2.9, [0.0, 0.0, -100.0]),
    ] {
        let m = moved(&cloud(points.clone()), axis, angle, shift);
        let b = render_mesh(&m, &view).unwrap();
        // Round-off can flip a pixel centre on a splat's rim or a z-test between nearly
        // coincident splats.
        let differ = differing_pixels(&a, &b);
        eprintln!("cloud rotated about {axis:?}: {differ} pixels differ");
        assert!(differ <= 20, "{differ} pixels differ (axis {axis:?})");
    }
}

#[test]
fn cloud_pictures_are_deterministic() {
    let m = cloud(sample_surface(&lopsided(), 20_000, 6));
    let view = ViewParams::with_size(96);
    let png = render_png(&m, &view).unwrap();
    assert_eq!(png, render_png(&m, &view).unwrap());
    // On a one-thread pool too (nothing in the renderer may depend on the pool).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    assert_eq!(pool.install(|| render_png(&m, &view).unwrap()), png);
}

#[test]
fn tiny_and_degenerate_clouds_are_dots() {
    let view = ViewParams::with_size(100);
    let dot_area = |img: &GreyImage| img.covered();
    // One point, and many at one position: one centred dot of the largest radius.
    let one = render_mesh(&cloud(vec![[1.0, 2.0, 3.0]]), &view).unwrap();
    let same = render_mesh(&cloud(vec![[1.0, 2.0, 3.0]; 50]), &view).unwrap();
    assert_eq!(one, same);
    let r = splat::MAX_RADIUS * 100.0 * (1.0 - 2.0 * MARGIN);
    let area = std::f64::consts::PI * r * r;
    assert!(
        (dot_area(&one) as f64 - area).abs() < 0.5 * area + 4.0,
        "{}",
        dot_area(&one)
    );
    for y in [49, 50] {
        for x in [49, 50] {
            assert_ne!(one.pixels[y * 100 + x], BACKGROUND);
        }
    }
    // Two points: two dots, one at the top and one at the bottom of the fitted box (the
    // long axis is vertical).
    let two = render_mesh(&cloud(vec![[0.0; 3], [0.0, 0.0, 5.0]]), &view).unwrap();
    assert!(
        dot_area(&two) >= 2 * dot_area(&one) - 4,
        "{}",
        dot_area(&two)
    );
    let row = |y: usize| (0..100).any(|x| two.pixels[y * 100 + x] != BACKGROUND);
    assert!(row(6) && row(93) && !row(50));
    // Seen end-on (pitch 90°: the long axis along the view), they project to one spot.
    let end_on = ViewParams {
        size: 100,
        yaw: 0.0,
        pitch: 90.0,
    };
    let spot = render_mesh(&cloud(vec![[0.0; 3], [0.0, 0.0, 5.0]]), &end_on).unwrap();
    assert!(spot.covered() > 0 && spot.pixels[50 * 100 + 50] != BACKGROUND);
    // Collinear points: no plane, drawn as discs facing the viewer.
    let line: Vec<[f64; 3]> = (0..40).map(|i| [i as f64, 0.0, 0.0]).collect();
    assert!(render_mesh(&cloud(line), &view).unwrap().covered() > 0);
}

#[test]
fn bad_clouds_are_errors() {
    let view = ViewParams::THUMBNAIL;
    assert_eq!(
        render_mesh(&cloud(Vec::new()), &view),
        Err(RenderError::NoArea)
    );
    assert_eq!(
        render_mesh(&cloud(vec![[0.0; 3], [f64::NAN, 0.0, 0.0]]), &view),
        Err(RenderError::NonFinite)
    );
    assert_eq!(
        render_mesh(&cloud(vec![[f64::INFINITY, 0.0, 0.0]]), &view),
        Err(RenderError::NonFinite)
    );
    // Moments that overflow.
    assert_eq!(
        render_mesh(&cloud(vec![[1e300, 0.0, 0.0], [-1e300, 1.0, 0.0]]), &view),
        Err(RenderError::NoArea)
    );
    let m = cloud(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    assert_eq!(
        render_mesh(&m, &ViewParams::with_size(8)),
        Err(RenderError::Size(8))
    );
}

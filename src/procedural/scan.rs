//! Clouds as a scanner would write them, sampled from a mesh: area-uniform points, then
//! optional Gaussian noise and outliers. Seeded and bit-identical on every machine.
use super::random::{mix, sin_cos, unit};
use crate::mesh::Mesh;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `n` points uniformly distributed by area on `mesh`'s triangles (a triangle with
/// probability ∝ area, then a uniform barycentric point). Empty for a mesh without area.
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut cumulative = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
        total += crate::mesh::repair::triangle_area(a, b, c);
        cumulative.push(total);
    }
    if total.is_nan() || total <= 0.0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ 0x5CA7));
    (0..n)
        .map(|_| {
            let t = unit(&mut rng) * total;
            let f = cumulative
                .partition_point(|&c| c <= t)
                .min(mesh.faces.len() - 1);
            let [a, b, c] = mesh.faces[f].map(|i| mesh.vertices[i as usize]);
            let (r1, r2) = (unit(&mut rng).sqrt(), unit(&mut rng));
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            [0, 1, 2].map(|d| wa * a[d] + wb * b[d] + wc * c[d])
        })
        .collect()
}

/// A noisy scan of `points`: every coordinate gets Gaussian noise of standard deviation
/// `noise_rel` × the bounding-box diagonal, and `outlier_frac` × n extra points are drawn
/// uniformly in the bounding box grown by 10% of its size on every side (appended last).
pub fn scan_noise(
    points: &[[f64; 3]],
    noise_rel: f64,
    outlier_frac: f64,
    seed: u64,
) -> Vec<[f64; 3]> {
    let (lo, hi) = crate::cloud::bounding_box(points);
    let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let sigma = noise_rel * crate::cloud::diagonal(points);
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ 0x0015E));
    let mut out: Vec<[f64; 3]> = points
        .iter()
        .map(|p| [0, 1, 2].map(|d| p[d] + sigma * gaussian(&mut rng)))
        .collect();
    let extra = (outlier_frac * points.len() as f64).round() as usize;
    for _ in 0..extra {
        out.push([0, 1, 2].map(|d| lo[d] - 0.1 * size[d] + 1.2 * size[d] * unit(&mut rng)));
    }
    out
}

/// A standard normal draw (Box–Muller; portable sin/cos, `libm` log).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - unit(rng);
    let u2 = unit(rng);
    let r = (-2.0 * libm::log(u1)).sqrt();
    r * sin_cos(2.0 * std::f64::consts::PI * u2).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::icosphere;

    #[test]
    fn samples_lie_on_the_surface_and_cover_it_evenly() {
        let m = icosphere(3);
        let p = sample_surface(&m, 4000, 7);
        assert_eq!(p.len(), 4000);
        // On the inscribed polyhedron: radius within the icosphere's facet sag.
        assert!(p.iter().all(|q| {
            let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
            r <= 1.0 + 1e-12 && r > 0.97
        }));
        // Area-uniform: each octant holds ~1/8 of the points.
        let mut oct = [0usize; 8];
        for q in &p {
            oct[(q[0] > 0.0) as usize + 2 * (q[1] > 0.0) as usize + 4 * (q[2] > 0.0) as usize] += 1;
        }
        assert!(oct.iter().all(|&c| (400..600).contains(&c)), "{oct:?}");
        assert_eq!(p, sample_surface(&m, 4000, 7));
        assert_ne!(p, sample_surface(&m, 4000, 8));
    }

    #[test]
    fn noise_has_the_asked_spread_and_outliers_fill_the_grown_box() {
        let m = icosphere(3);
        let p = sample_surface(&m, 5000, 1);
        let q = scan_noise(&p, 0.01, 0.02, 3);
        assert_eq!(q.len(), 5100);
        let diag = 12f64.sqrt() * 0.999;
        let var: f64 = p
            .iter()
            .zip(&q)
            .map(|(a, b)| crate::vec3::dist2(*a, *b))
            .sum::<f64>()
            / (3.0 * p.len() as f64);
        let sd = var.sqrt() / diag;
        assert!((sd - 0.01).abs() < 0.001, "{sd}");
        assert!(q[5000..]
            .iter()
            .all(|o| o.iter().all(|c| c.abs() <= 1.2 + 1e-9)));
    }
}

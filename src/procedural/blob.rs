//! Cheap procedural shapes for scale tests: a unit icosphere with smooth radial bumps.
//!
//! A class is a set of [`BUMPS`] bump directions and heights (drawn once per class); an
//! instance jitters them slightly and applies a random rigid motion. About 1 ms per
//! 642-vertex shape, so datasets of 10⁴–10⁵ meshes are quick to write; the humanoids of
//! [`super::demo`] are the benchmark of retrieval quality, these of throughput and memory.
use super::primitives::icosphere;
use super::random::{signed_unit, unit};
use crate::mesh::Mesh;
use crate::vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Bumps per class.
pub const BUMPS: usize = 6;
/// Icosphere subdivisions: 642 vertices, 1280 faces.
pub const SUBDIVISIONS: u32 = 3;

fn random_direction(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v = [0; 3].map(|_| signed_unit(rng));
        let n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if n2 > 1e-4 && n2 <= 1.0 {
            let n = n2.sqrt();
            return v.map(|x| x / n);
        }
    }
}

/// Instance `instance` of class `class` from the streams of `seed`: r(p) = 1 + Σⱼ hⱼ
/// exp((p·dⱼ − 1)/w²) on the unit sphere (w = 0.35), dⱼ and hⱼ ∈ [0.15, 0.6) per class,
/// jittered per instance by `noise` (directions by up to `noise` radians-ish, heights by
/// ±`noise`·50%), then rotated and translated at random.
pub fn blob_shape(seed: u64, class: usize, instance: usize, noise: f64) -> Mesh {
    let mut crng = ChaCha8Rng::seed_from_u64(seed ^ (0xb10b_u64 << 32) ^ class as u64);
    let bumps: Vec<([f64; 3], f64)> = (0..BUMPS)
        .map(|_| (random_direction(&mut crng), 0.15 + 0.45 * unit(&mut crng)))
        .collect();
    let mut irng = ChaCha8Rng::seed_from_u64(
        seed ^ (0x1a57_u64 << 48) ^ ((class as u64) << 24) ^ instance as u64,
    );
    let bumps: Vec<([f64; 3], f64)> = bumps
        .into_iter()
        .map(|(d, h)| {
            let j = random_direction(&mut irng);
            let d = vec3::unit([0, 1, 2].map(|i| d[i] + noise * j[i]));
            (d, h * (1.0 + noise * (unit(&mut irng) - 0.5)))
        })
        .collect();
    let rot = super::random::random_rotation(&mut irng);
    let shift = [0; 3].map(|_| unit(&mut irng) - 0.5);
    let mut mesh = icosphere(SUBDIVISIONS);
    let w2 = 0.35f64 * 0.35;
    for p in &mut mesh.vertices {
        let r = 1.0
            + bumps
                .iter()
                .map(|(d, h)| h * ((p[0] * d[0] + p[1] * d[1] + p[2] * d[2] - 1.0) / w2).exp())
                .sum::<f64>();
        let s = p.map(|c| c * r);
        let r = super::random::apply(&rot, s);
        *p = [0, 1, 2].map(|i| r[i] + shift[i]);
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blobs_are_deterministic_closed_and_differ_by_class() {
        let a = blob_shape(1, 0, 0, 0.1);
        assert_eq!(a, blob_shape(1, 0, 0, 0.1));
        assert_eq!(a.vertices.len(), 642);
        assert_eq!(a.faces.len(), 1280);
        assert_ne!(a.vertices, blob_shape(1, 0, 1, 0.1).vertices);
        // Radii (about the centroid) lie in [1, 1 + Σ heights).
        let c: Vec<f64> = (0..3)
            .map(|i| a.vertices.iter().map(|v| v[i]).sum::<f64>() / 642.0)
            .collect();
        for v in &a.vertices {
            let r = ((v[0] - c[0]).powi(2) + (v[1] - c[1]).powi(2) + (v[2] - c[2]).powi(2)).sqrt();
            assert!(r > 0.8 && r < 1.0 + 0.6 * 1.1 * BUMPS as f64, "{r}");
        }
        // Same instance index, other class: other bumps, so other surface area.
        let area = crate::mesh::repair::surface_area;
        assert!((area(&a) - area(&blob_shape(1, 1, 0, 0.1))).abs() > 1e-3);
    }
}

//! Deterministic numbers and rotations shared by the procedural datasets: seed mixing,
//! uniform draws from the top bits of a ChaCha8 stream, a portable sin/cos, and 3×3
//! rotations. Everything is bit-identical on every platform (no libm transcendentals).
use crate::vec3::V3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

// ------------------------------------------------------------ deterministic numbers

/// SplitMix64 finaliser: a bijective 64-bit mix used to derive independent seeds.
pub(super) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of one random stream from the dataset seed, a stream tag and two indices.
pub(super) fn stream_seed(seed: u64, tag: u64, a: u64, b: u64) -> u64 {
    mix(mix(mix(mix(seed) ^ tag) ^ a) ^ b)
}

/// Uniform in [0, 1) from the top 53 bits (independent of `rand`'s float algorithms).
pub(super) fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform in [−1, 1).
pub(super) fn signed_unit(rng: &mut ChaCha8Rng) -> f64 {
    2.0 * unit(rng) - 1.0
}

/// Uniform integer in 0..n (n ≥ 1), by rejection so without modulo bias.
pub(super) fn below(rng: &mut ChaCha8Rng, n: u64) -> u64 {
    let zone = u64::MAX - (u64::MAX % n.max(1));
    loop {
        let x = rng.next_u64();
        if x < zone {
            return x % n.max(1);
        }
    }
}

/// sin and cos from +, −, ×, ÷ only, so bit-identical on every platform (libm's are not
/// guaranteed to be): reduce x to [−π, π], Taylor series at x/8 (10 terms are exact to
/// rounding for |x/8| ≤ π/8), then three double-angle steps.
pub(super) fn sin_cos(x: f64) -> (f64, f64) {
    let two_pi = 2.0 * std::f64::consts::PI;
    let x = x - two_pi * (x / two_pi).round();
    let y = x / 8.0;
    let y2 = y * y;
    let (mut s, mut c) = (0.0, 0.0);
    let (mut ts, mut tc) = (y, 1.0);
    for n in 0..10 {
        s += ts;
        c += tc;
        let k = 2.0 * n as f64;
        ts *= -y2 / ((k + 2.0) * (k + 3.0));
        tc *= -y2 / ((k + 1.0) * (k + 2.0));
    }
    for _ in 0..3 {
        (s, c) = (2.0 * s * c, c * c - s * s);
    }
    (s, c)
}

// ------------------------------------------------------------------- rotations

pub(super) type M3 = [[f64; 3]; 3];

pub(super) fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

pub(super) fn apply(m: &M3, v: V3) -> V3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

pub(super) const X_AXIS: usize = 0;
pub(super) const Y_AXIS: usize = 1;
pub(super) const Z_AXIS: usize = 2;

/// Right-handed rotation by `deg` degrees about coordinate axis `axis`.
pub(super) fn rot(axis: usize, deg: f64) -> M3 {
    let (s, c) = sin_cos(deg.to_radians());
    match axis {
        X_AXIS => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        Y_AXIS => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// Product of rotations, applied right to left.
pub(super) fn chain(rs: &[M3]) -> M3 {
    rs.iter().fold(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        |m, r| mat_mul(&m, r),
    )
}

/// Uniformly random rotation: Shoemake's unit quaternion from three uniforms.
pub(super) fn random_rotation(rng: &mut ChaCha8Rng) -> M3 {
    let u1 = unit(rng);
    let (s2, c2) = sin_cos(2.0 * std::f64::consts::PI * unit(rng));
    let (s3, c3) = sin_cos(2.0 * std::f64::consts::PI * unit(rng));
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (x, y, z, w) = (a * s2, a * c2, b * s3, b * c3);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sin_cos_agrees_with_libm() {
        // The angles used are within ±2π (radians of joint angles and of rotations).
        let mut worst: f64 = 0.0;
        for i in -7000..=7000 {
            let x = f64::from(i) * 1e-3;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-15, "largest error {worst}");
        let (s, c) = sin_cos(std::f64::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() < 1e-15 && c.abs() < 1e-15);
    }

    #[test]
    fn random_rotations_are_proper_orthogonal() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..100 {
            let r = random_rotation(&mut rng);
            let t = [
                [r[0][0], r[1][0], r[2][0]],
                [r[0][1], r[1][1], r[2][1]],
                [r[0][2], r[1][2], r[2][2]],
            ];
            let rt = mat_mul(&r, &t);
            for (i, row) in rt.iter().enumerate() {
                for (j, x) in row.iter().enumerate() {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((x - want).abs() < 1e-14);
                }
            }
            let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
            assert!((det - 1.0).abs() < 1e-14);
        }
    }
}

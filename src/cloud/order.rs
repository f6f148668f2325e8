//! A spatial order of a cloud's points (the Z-order of their positions), in which the
//! stages that read each point's neighbours touch nearby memory.
//!
//! Clouds are often stored in no spatial order (samplers, merged scans, photogrammetry):
//! then every neighbour lookup of the cleaning and the star operator is a cache miss, and
//! from about 10⁵ points these stages run at memory latency. Working on a copy in Z-order
//! took the stage and its operator from 3.4 to 1.9 s at 100,000 shuffled points (one core)
//! and from 35 to 22 s of CPU at 10⁶ (bench/README.md, "Stop 29"). Every per-point result is a
//! function of the point's neighbourhood alone, so the callers map the results back to the
//! caller's order and get the values they would have got in it.

/// A permutation of a cloud's points into Z-order: working index `l` is the caller's point
/// `perm[l]`, and the caller's point `g` works at `inv[g]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialOrder {
    pub perm: Vec<u32>,
    pub inv: Vec<u32>,
}

impl SpatialOrder {
    /// The Z-order of `points` (ties by index).
    pub fn of(points: &[[f64; 3]]) -> SpatialOrder {
        let perm: Vec<u32> = morton_order(points).into_iter().map(|i| i as u32).collect();
        let mut inv = vec![0u32; perm.len()];
        for (l, &g) in perm.iter().enumerate() {
            inv[g as usize] = l as u32;
        }
        SpatialOrder { perm, inv }
    }

    /// `values` (in the caller's order) in the working order.
    pub fn gather<T: Copy>(&self, values: &[T]) -> Vec<T> {
        self.perm.iter().map(|&g| values[g as usize]).collect()
    }

    /// `values` (in the working order) in the caller's order.
    pub fn scatter<T: Copy>(&self, values: &[T]) -> Vec<T> {
        self.inv.iter().map(|&l| values[l as usize]).collect()
    }
}

/// The points' indices sorted by the Morton code of their position in the bounding box
/// (21 bits per axis; ties by index).
pub fn morton_order(points: &[[f64; 3]]) -> Vec<usize> {
    let (lo, hi) = super::bounding_box(points);
    let scale: Vec<f64> = (0..3)
        .map(|d| {
            let e = hi[d] - lo[d];
            if e > 0.0 {
                ((1u64 << 21) - 1) as f64 / e
            } else {
                0.0
            }
        })
        .collect();
    let spread = |mut x: u64| {
        x &= 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        (x | x << 2) & 0x1249_2492_4924_9249
    };
    let mut keyed: Vec<(u64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = |d: usize| ((p[d] - lo[d]) * scale[d]) as u64;
            (spread(q(0)) | spread(q(1)) << 1 | spread(q(2)) << 2, i)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{seq::SliceRandom, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn gather_and_scatter_are_inverse_and_the_order_is_spatial() {
        // A shuffled 8×8×8 grid: in Z-order, consecutive points are mostly one step apart.
        let mut pts: Vec<[f64; 3]> = (0..512)
            .map(|i| [(i % 8) as f64, (i / 8 % 8) as f64, (i / 64) as f64])
            .collect();
        pts.shuffle(&mut ChaCha8Rng::seed_from_u64(12345));
        let order = SpatialOrder::of(&pts);
        let local = order.gather(&pts);
        assert_eq!(order.scatter(&local), pts);
        let mut sorted = order.perm.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..512).collect::<Vec<u32>>());
        let step = |a: [f64; 3], b: [f64; 3]| crate::vec3::dist2(a, b);
        let unit = local.windows(2).filter(|w| step(w[0], w[1]) == 1.0).count();
        let before = pts.windows(2).filter(|w| step(w[0], w[1]) == 1.0).count();
        assert!(unit >= 511 / 2, "{unit} unit steps in Z-order");
        assert!(before < 511 / 10, "{before} unit steps shuffled");
    }
}

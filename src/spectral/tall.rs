//! The basis update of the block orthogonalisation, w ← w − Q·T, for a tall basis Q
//! (n × m, column-major) and a thin block w (n × c).
//!
//! A general matrix product packs Q, and for c ≤ 8 the packing costs more than the
//! arithmetic: faer 0.24 moves 2.7–3.5 GB/s of Q through this product on the 2-core VM,
//! one thread (`bench/basis_products.rs`). Here Q is read once, eight columns at a time
//! over [`ROWS`] rows, and each 4-row slice of w takes the eight columns' contribution in
//! one subtraction: 6–9 GB/s.

/// Rows per pass over eight columns: eight column segments of 8 KB stream well and the
/// block's rows (c × 8 KB) stay in L2.
const ROWS: usize = 1024;
/// Columns of Q per pass.
const PANEL: usize = 8;
/// The widest block the kernel takes (the caller falls back to a general product above).
pub(super) const MAX_BLOCK: usize = 16;

/// w (n × c, column-major) ← w − Q·t for Q (n × m, column-major) and t (m × c,
/// column-major), c ≤ [`MAX_BLOCK`]. Rows are split at n/2 into two halves that rayon may
/// run on two threads; each entry's arithmetic is fixed (w − Σ over eight-column panels,
/// each panel's sum left to right, no fused multiply-add), so the result is the same on
/// one thread or two and with or without AVX2. Public for `bench/basis_products.rs`.
#[doc(hidden)]
pub fn subtract_basis_times(q: &[f64], m: usize, w: &mut [f64], c: usize, n: usize, t: &[f64]) {
    assert!(c <= MAX_BLOCK && q.len() >= n * m && w.len() >= n * c && t.len() >= m * c);
    let half = n / 2;
    let mut top: Vec<&mut [f64]> = Vec::with_capacity(c);
    let mut bottom: Vec<&mut [f64]> = Vec::with_capacity(c);
    for col in w[..n * c].chunks_exact_mut(n) {
        let (a, b) = col.split_at_mut(half);
        top.push(a);
        bottom.push(b);
    }
    rayon::join(
        || subtract_rows(q, n, m, &mut top, 0, t),
        || subtract_rows(q, n, m, &mut bottom, half, t),
    );
}

/// [`subtract_basis_times`] on the rows `first..first + w[0].len()`, w given by columns.
fn subtract_rows(q: &[f64], n: usize, m: usize, w: &mut [&mut [f64]], first: usize, t: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { subtract_rows_avx2(q, n, m, w, first, t) };
    }
    subtract_rows_impl(q, n, m, w, first, t)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn subtract_rows_avx2(
    q: &[f64],
    n: usize,
    m: usize,
    w: &mut [&mut [f64]],
    first: usize,
    t: &[f64],
) {
    subtract_rows_impl(q, n, m, w, first, t)
}

#[inline(always)]
fn load4(s: &[f64], r: usize) -> [f64; 4] {
    s[r..r + 4].try_into().expect("four values")
}

/// Σ_p x[p]·t[p], left to right.
#[inline(always)]
fn panel_sum(x: &[f64; PANEL], t: &[f64; PANEL]) -> f64 {
    let mut a = x[0] * t[0];
    for p in 1..PANEL {
        a += x[p] * t[p];
    }
    a
}

#[inline(always)]
fn subtract_rows_impl(
    q: &[f64],
    n: usize,
    m: usize,
    w: &mut [&mut [f64]],
    first: usize,
    t: &[f64],
) {
    let c = w.len();
    let rows = w.first().map_or(0, |col| col.len());
    // The panel's coefficients per block column; columns past m count zero.
    let mut coef = [[0.0f64; PANEL]; MAX_BLOCK];
    let mut start = 0;
    while start < rows {
        let end = (start + ROWS).min(rows);
        let len = end - start;
        let len4 = len / 4 * 4;
        let mut i = 0;
        while i < m {
            let p = (m - i).min(PANEL);
            let cols: [&[f64]; PANEL] = std::array::from_fn(|pp| {
                let col = i + pp.min(p - 1);
                &q[col * n + first + start..col * n + first + end]
            });
            for (j, cj) in coef[..c].iter_mut().enumerate() {
                for (pp, x) in cj.iter_mut().enumerate() {
                    *x = if pp < p { t[i + pp + j * m] } else { 0.0 };
                }
            }
            let mut r = 0;
            while r < len4 {
                let x: [[f64; 4]; PANEL] = std::array::from_fn(|pp| load4(cols[pp], r));
                for (wj, cj) in w.iter_mut().zip(&coef[..c]) {
                    // Four rows at once (one AVX2 register), each as `panel_sum`.
                    let mut s = [0.0f64; 4];
                    for (l, sl) in s.iter_mut().enumerate() {
                        let mut a = x[0][l] * cj[0];
                        for pp in 1..PANEL {
                            a += x[pp][l] * cj[pp];
                        }
                        *sl = a;
                    }
                    let out = &mut wj[start + r..start + r + 4];
                    for (o, sl) in out.iter_mut().zip(s) {
                        *o -= sl;
                    }
                }
                r += 4;
            }
            for r in len4..len {
                let x: [f64; PANEL] = std::array::from_fn(|pp| cols[pp][r]);
                for (wj, cj) in w.iter_mut().zip(&coef[..c]) {
                    wj[start + r] -= panel_sum(&x, cj);
                }
            }
            i += PANEL;
        }
        start = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..len).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    /// Against the plain triple loop, for shapes that leave remainders everywhere: rows
    /// past a multiple of 4 and of [`ROWS`], a last panel of fewer than 8 columns, odd n.
    #[test]
    fn the_basis_update_equals_the_plain_product() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for &(n, m, c) in &[
            (2 * ROWS + 37, 19, 8),
            (9, 3, 1),
            (4 * ROWS, 16, 4),
            (1031, 8, 16),
            (5, 0, 2),
        ] {
            let q = random(n * m, &mut rng);
            let t = random(m * c, &mut rng);
            let w0 = random(n * c, &mut rng);
            let mut w = w0.clone();
            subtract_basis_times(&q, m, &mut w, c, n, &t);
            for j in 0..c {
                for r in 0..n {
                    let s: f64 = (0..m).map(|i| q[r + i * n] * t[i + j * m]).sum();
                    let want = w0[r + j * n] - s;
                    assert!(
                        (w[r + j * n] - want).abs() <= 1e-13 * (1.0 + s.abs()),
                        "n {n} m {m} c {c}: row {r} col {j}"
                    );
                }
            }
            let mut plain = w0.clone();
            let half = n / 2;
            let mut top: Vec<&mut [f64]> = Vec::new();
            let mut bottom: Vec<&mut [f64]> = Vec::new();
            for col in plain.chunks_exact_mut(n) {
                let (a, b) = col.split_at_mut(half);
                top.push(a);
                bottom.push(b);
            }
            subtract_rows_impl(&q, n, m, &mut top, 0, &t);
            subtract_rows_impl(&q, n, m, &mut bottom, half, &t);
            assert_eq!(
                w, plain,
                "the AVX2 build gives other bits than the portable one"
            );
        }
    }
}

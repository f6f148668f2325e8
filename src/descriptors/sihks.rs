//! Scale-invariant Heat Kernel Signature (Bronstein & Kokkinos 2010; PAPER.md §2).
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::{
    check_eigen, grid_len, log_grid, squared_rows, weighted_rows, DescriptorError, PointDescriptors,
};

/// siHKS parameters: log base `alpha`, log_α time grid `t` = [start, end, step] (τ, t = α^τ),
/// and the number `freqs` of |FFT| bins kept after the DC term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SihksParams {
    pub alpha: f64,
    pub t: [f64; 3],
    pub freqs: usize,
}

impl Default for SihksParams {
    /// The reference α = 2, τ = 1:0.2:20 (96 samples), 50 frequencies (bins 2..51, 1-based).
    fn default() -> Self {
        SihksParams {
            alpha: 2.0,
            t: [1.0, 20.0, 0.2],
            freqs: 50,
        }
    }
}

impl SihksParams {
    /// α > 1 and finite; a valid grid with α^end finite; 1 ≤ freqs ≤ samples − 1 (the bins
    /// after DC must exist).
    pub fn validate(&self) -> Result<(), DescriptorError> {
        if !(self.alpha > 1.0 && self.alpha.is_finite()) {
            return Err(DescriptorError::InvalidParameter {
                name: "sihks.alpha",
                requirement: "> 1 and finite",
                value: self.alpha.to_string(),
            });
        }
        let samples = grid_len(self.t[0], self.t[1], self.t[2], "sihks.t")?;
        if !self.alpha.powf(self.t[1]).is_finite() {
            return Err(DescriptorError::InvalidParameter {
                name: "sihks.t",
                requirement: "a grid whose largest time alpha^end is finite",
                value: format!("{:?} with alpha {}", self.t, self.alpha),
            });
        }
        if self.freqs == 0 || self.freqs >= samples {
            return Err(DescriptorError::InvalidParameter {
                name: "sihks.freqs",
                requirement: "between 1 and the number of time samples minus 1",
                value: format!("{} (with {samples} samples)", self.freqs),
            });
        }
        Ok(())
    }
}

/// Below this a shifted heat sum is treated as underflowed and the vertex recomputed with its
/// own shift (subnormals would lose relative accuracy).
const TINY: f64 = 1e-280;

/// Vertices per matrix product (bounds the n×2S sums to CHUNK·2S values).
const CHUNK: usize = 2048;

/// siHKS per vertex (PAPER.md §2): with a_s = α^{τ_s} over the grid `params.t`,
///   sc(x, s) = −ln α · Σ_k λ_k a_s e^{−λ_k a_s} φ_k(x)² / Σ_k e^{−λ_k a_s} φ_k(x)²
/// (the derivative of ln HKS with respect to τ), then |DFT_s(sc(x, ·))| (unnormalised, as
/// MATLAB's `fft`) at 0-based bins 1..=freqs, i.e. MATLAB's bins 2..freqs+1: the DC term is
/// dropped. Output columns = `freqs`.
///
/// Numerics: numerator and denominator are both multiplied by e^{λ_min a_s} (exact in the
/// ratio), so the λ_min term never underflows. A vertex where φ of λ_min vanishes, so the
/// shifted denominator still underflows, is recomputed with the smallest λ whose φ(x) ≠ 0 as
/// its shift; a vertex where every φ_k(x) = 0 has zero heat at all times and gets sc = 0.
/// One FFT plan per call, reused for all vertices. `vectors` is column-major n×K.
pub fn sihks(
    values: &[f64],
    vectors: &[f64],
    n: usize,
    params: &SihksParams,
) -> Result<PointDescriptors, DescriptorError> {
    params.validate()?;
    let k = check_eigen(values, vectors, n, "sihks", 1)?;
    let a: Vec<f64> = log_grid(params.t[0], params.t[1], params.t[2])
        .into_iter()
        .map(|tau| params.alpha.powf(tau))
        .collect();
    let samples = a.len();
    let ln_alpha = params.alpha.ln();
    let lambda_min = values.iter().copied().fold(f64::INFINITY, f64::min);
    // K×2S table shifted by λ_min: row k = (num_k | den_k) with den_k(s) = e^{−(λ_k−λ_min)a_s}
    // and num_k(s) = λ_k a_s den_k(s); one matrix product gives every vertex's sums.
    let width = 2 * samples;
    let mut table = vec![0.0; k * width];
    for (row, &lambda) in table.chunks_exact_mut(width).zip(values) {
        let (num_t, den_t) = row.split_at_mut(samples);
        for ((nt, dt), &a_s) in num_t.iter_mut().zip(den_t.iter_mut()).zip(&a) {
            let d = (-(lambda - lambda_min) * a_s).exp();
            *dt = d;
            *nt = if d == 0.0 { 0.0 } else { lambda * a_s * d };
        }
    }
    let phi2 = squared_rows(vectors, n, k);
    let fft = FftPlanner::<f64>::new().plan_fft_forward(samples);
    let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut buf = vec![Complex::new(0.0, 0.0); samples];
    let mut sc = vec![0.0; samples];
    let dim = params.freqs;
    let mut data = vec![0.0; n * dim];
    // Vertex chunks bound the n×2S sums' memory.
    let mut x0 = 0;
    while x0 < n {
        let rows = CHUNK.min(n - x0);
        let sums = weighted_rows(&phi2[x0 * k..(x0 + rows) * k], rows, k, &table, width);
        for (r, nd) in sums.chunks_exact(width).enumerate() {
            let x = x0 + r;
            let (num, den) = nd.split_at(samples);
            let p = &phi2[x * k..(x + 1) * k];
            let out = &mut data[x * dim..(x + 1) * dim];
            if den.iter().all(|&d| d > TINY) {
                for ((c, &nu), &de) in sc.iter_mut().zip(num).zip(den) {
                    *c = -ln_alpha * nu / de;
                }
            } else {
                vertex_fallback(values, p, &a, ln_alpha, &mut sc);
            }
            for (b, &c) in buf.iter_mut().zip(&sc) {
                *b = Complex::new(c, 0.0);
            }
            fft.process_with_scratch(&mut buf, &mut scratch);
            for (o, b) in out.iter_mut().zip(buf.iter().skip(1)) {
                *o = b.norm();
            }
            if out.iter().any(|v| !v.is_finite()) {
                return Err(DescriptorError::Overflow {
                    what: "sihks",
                    vertex: x,
                });
            }
        }
        x0 += rows;
    }
    Ok(PointDescriptors { n, dim, data })
}

/// sc for one vertex with its own shift λ* = min{λ_k : φ_k(x)² > 0}, so the λ* term of the
/// denominator is exactly φ*² > 0 at every time. All φ_k(x) = 0 → sc = 0.
fn vertex_fallback(values: &[f64], p: &[f64], a: &[f64], ln_alpha: f64, sc: &mut [f64]) {
    let shift = values
        .iter()
        .zip(p)
        .filter(|(_, &pk)| pk > 0.0)
        .map(|(&l, _)| l)
        .fold(f64::INFINITY, f64::min);
    if !shift.is_finite() {
        sc.fill(0.0);
        return;
    }
    for (c, &a_s) in sc.iter_mut().zip(a) {
        let mut num = 0.0;
        let mut den = 0.0;
        for (&lambda, &pk) in values.iter().zip(p) {
            if pk > 0.0 {
                let d = (-(lambda - shift) * a_s).exp();
                if d > 0.0 {
                    den += pk * d;
                    num += pk * lambda * a_s * d;
                }
            }
        }
        *c = -ln_alpha * num / den;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descriptors::pool;

    /// sc and its naive DFT, straight from the formula (no shift): the oracle for moderate λ.
    fn naive(values: &[f64], vectors: &[f64], n: usize, p: &SihksParams) -> Vec<Vec<f64>> {
        let taus = log_grid(p.t[0], p.t[1], p.t[2]);
        let m = taus.len();
        (0..n)
            .map(|x| {
                let sc: Vec<f64> = taus
                    .iter()
                    .map(|tau| {
                        let a = p.alpha.powf(*tau);
                        let (mut nu, mut de) = (0.0, 0.0);
                        for (k, l) in values.iter().enumerate() {
                            let w = (-l * a).exp() * vectors[k * n + x].powi(2);
                            nu += l * a * w;
                            de += w;
                        }
                        -p.alpha.ln() * nu / de
                    })
                    .collect();
                (1..=p.freqs)
                    .map(|f| {
                        let (mut re, mut im) = (0.0, 0.0);
                        for (j, v) in sc.iter().enumerate() {
                            let ang = -2.0 * std::f64::consts::PI * (f * j) as f64 / m as f64;
                            re += v * ang.cos();
                            im += v * ang.sin();
                        }
                        re.hypot(im)
                    })
                    .collect()
            })
            .collect()
    }

    fn toy() -> (Vec<f64>, Vec<f64>, usize) {
        let n = 3;
        let values = vec![0.0, 1e-3, 4e-3, 2e-2];
        let vectors = vec![
            0.5, 0.5, 0.5, 0.9, -0.2, -0.6, 0.1, 0.8, -0.7, -0.4, 0.3, 0.6,
        ];
        (values, vectors, n)
    }

    #[test]
    fn matches_the_formula_and_matlab_bins() {
        let (values, vectors, n) = toy();
        let p = SihksParams::default();
        let d = sihks(&values, &vectors, n, &p).unwrap();
        assert_eq!(d.dim, 50);
        let want = naive(&values, &vectors, n, &p);
        for (x, wrow) in want.iter().enumerate() {
            for (f, w) in wrow.iter().enumerate() {
                assert!((d.data[x * 50 + f] - w).abs() < 1e-9, "x {x} f {f}");
            }
        }
        let mut flipped = vectors.clone();
        for v in &mut flipped[3..6] {
            *v = -*v;
        }
        assert_eq!(sihks(&values, &flipped, n, &p).unwrap(), d);
    }

    #[test]
    fn exactly_scale_invariant_on_a_long_window() {
        // Area scaling c² = α: λ → λ/α, φ → φ/√α shifts sc by one unit of τ (5 samples).
        // On τ = −30..30 sc ≈ 0 at both ends, so the shift is circular and |FFT| is unchanged.
        let (values, vectors, n) = (
            vec![0.0, 1.0, 2.5, 6.0],
            vec![
                0.5, 0.5, 0.5, 0.9, -0.2, -0.6, 0.1, 0.8, -0.7, -0.4, 0.3, 0.6,
            ],
            3,
        );
        let p = SihksParams {
            alpha: 2.0,
            t: [-30.0, 30.0, 0.2],
            freqs: 50,
        };
        let scaled_v: Vec<f64> = values.iter().map(|l| l / 2.0).collect();
        let scaled_phi: Vec<f64> = vectors.iter().map(|v| v / 2f64.sqrt()).collect();
        let d = sihks(&values, &vectors, n, &p).unwrap();
        let s = sihks(&scaled_v, &scaled_phi, n, &p).unwrap();
        let peak = d.data.iter().copied().fold(0.0, f64::max);
        assert!(peak > 1.0);
        for (a, b) in d.data.iter().zip(&s.data) {
            assert!((a - b).abs() < 1e-7 * peak);
        }
        let mass = [1.0, 2.0, 3.0];
        let pd = pool(&d, &mass, false).unwrap();
        let ps = pool(&s, &mass, false).unwrap();
        let diff: f64 = pd.iter().zip(&ps).map(|(a, b)| (a - b).abs()).sum();
        assert!(diff < 1e-7);
        // Any other scale is a sub-sample shift of a smooth sc: still nearly invariant.
        let sum_diff =
            |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>();
        let off: Vec<f64> = values.iter().map(|l| l * 1.7).collect();
        let po = pool(&sihks(&off, &vectors, n, &p).unwrap(), &mass, false).unwrap();
        assert!(sum_diff(&pd, &po) < 1e-6);
        // A different spectrum (not a rescaling) does change it, so the test can fail.
        let other = [0.0, 1.0, 5.0, 6.0];
        let pq = pool(&sihks(&other, &vectors, n, &p).unwrap(), &mass, false).unwrap();
        assert!(sum_diff(&pd, &pq) > 0.05);
        // The reference window τ = 1..20 on a toy spectrum inside it: only window effects
        // (measured 0.0064 in L2 on the unit vectors).
        let (tv, tphi, tn) = toy();
        let r = SihksParams::default();
        let pr = pool(&sihks(&tv, &tphi, tn, &r).unwrap(), &mass, false).unwrap();
        let half: Vec<f64> = tv.iter().map(|l| l / 2.0).collect();
        let halfphi: Vec<f64> = tphi.iter().map(|v| v / 2f64.sqrt()).collect();
        let ph = pool(&sihks(&half, &halfphi, tn, &r).unwrap(), &mass, false).unwrap();
        let l2: f64 = pr
            .iter()
            .zip(&ph)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(l2 < 0.02, "{l2}");
    }

    #[test]
    fn large_eigenvalues_give_no_nan() {
        // λ up to 1e4 on τ up to 20: e^{−λ·2^20} underflows for every k ≥ 1. Vertex 1 has
        // φ_0 = 0, so even the shifted sum underflows there and the per-vertex shift is used.
        let n = 3;
        let values = vec![-1e-9, 50.0, 400.0, 1e4];
        let vectors = vec![
            0.5, 0.0, 0.5, 0.9, -0.2, -0.6, 0.1, 0.8, -0.7, -0.4, 0.3, 0.6,
        ];
        let p = SihksParams::default();
        let d = sihks(&values, &vectors, n, &p).unwrap();
        assert_eq!(d.dim, p.freqs);
        assert!(d.data.iter().all(|v| v.is_finite()));
        // At vertex 1 the heat is dominated by λ = 50 for all τ ≥ 1: sc ≈ −ln2·50·2^τ, huge.
        let row1 = d.row(1).unwrap();
        assert!(row1.iter().any(|v| *v > 1e6));
        // The per-vertex fallback agrees with the formula wherever the formula is computable.
        let mut sc = vec![0.0; 3];
        let a = [2.0, 4.0, 8.0];
        vertex_fallback(&values, &[0.0, 0.04, 0.64], &a, 2f64.ln(), &mut sc);
        for (c, a_s) in sc.iter().zip(a) {
            let w = [0.04 * (-50.0 * a_s).exp(), 0.64 * (-400.0 * a_s).exp()];
            let want = -(2f64.ln()) * (50.0 * a_s * w[0] + 400.0 * a_s * w[1]) / (w[0] + w[1]);
            assert!((c - want).abs() < 1e-12 * want.abs());
        }
        // A vertex where all φ vanish has sc = 0, hence a zero descriptor.
        let z = sihks(&values, &[0.0; 4], 1, &p).unwrap();
        assert!(z.data.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn parameters_are_validated() {
        let bad = SihksParams {
            freqs: 96,
            ..SihksParams::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("sihks.freqs must be"));
        let bad = SihksParams {
            alpha: 1.0,
            ..SihksParams::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "sihks.alpha must be > 1 and finite, got 1"
        );
        assert!(SihksParams::default().validate().is_ok());
        let bad = SihksParams {
            t: [1.0, 2000.0, 0.5],
            ..SihksParams::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("alpha^end is finite"));
        let p = SihksParams {
            freqs: 95,
            ..SihksParams::default()
        };
        assert!(p.validate().is_ok());
    }
}

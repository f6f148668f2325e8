//! Wave Kernel Signature, exactly as the authors' MATLAB computes it (PAPER.md §2).
use serde::{Deserialize, Serialize};

use super::{check_eigen, squared_rows, weighted_rows, DescriptorError, PointDescriptors};

/// WKS parameters: `dim` energies (N), Gaussian width factor `variance`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WksParams {
    pub dim: usize,
    pub variance: f64,
}

impl Default for WksParams {
    /// The reference N = 100, variance 6.
    fn default() -> Self {
        WksParams {
            dim: 100,
            variance: 6.0,
        }
    }
}

impl WksParams {
    /// dim ≥ 2 (σ uses e_2 − e_1), 0 < variance < ∞.
    pub fn validate(&self) -> Result<(), DescriptorError> {
        if self.dim < 2 || self.dim > 100_000 {
            return Err(DescriptorError::InvalidParameter {
                name: "wks.dim",
                requirement: "between 2 and 100000",
                value: self.dim.to_string(),
            });
        }
        if !(self.variance > 0.0 && self.variance.is_finite()) {
            return Err(DescriptorError::InvalidParameter {
                name: "wks.variance",
                requirement: "> 0 and finite",
                value: self.variance.to_string(),
            });
        }
        Ok(())
    }
}

/// The N WKS energies and σ (PAPER.md §2): ℓ_k = ln(max(|λ_k|, 1e−6)); energies linearly
/// spaced (MATLAB `linspace`, last point exact) from ℓ of the second eigenvalue (1-based;
/// `values[1]` here) to (max_k ℓ_k)/1.02; σ = (e_2 − e_1)·variance.
///
/// The end point is taken literally: when every ℓ_k < 0 (eigenvalues below 1, e.g. a shape
/// scaled down) max ℓ / 1.02 lies *above* max ℓ, and when it falls below ℓ_2 the energies
/// decrease (σ < 0; only σ² is used). Only a collapsed range (σ = 0) is an error.
fn energies(
    values: &[f64],
    params: &WksParams,
) -> Result<(Vec<f64>, Vec<f64>, f64), DescriptorError> {
    let logs: Vec<f64> = values.iter().map(|l| l.abs().max(1e-6).ln()).collect();
    let start = logs.get(1).copied().ok_or(DescriptorError::TooFew {
        what: "wks",
        needed: 2,
        unit: "eigenpairs",
        got: values.len(),
    })?;
    let end = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max) / 1.02;
    let n = params.dim;
    let step = (end - start) / (n - 1) as f64;
    let mut e: Vec<f64> = (0..n).map(|i| start + i as f64 * step).collect();
    if let Some(last) = e.last_mut() {
        *last = end;
    }
    let sigma = (e[1] - e[0]) * params.variance;
    if sigma == 0.0 || !sigma.is_finite() {
        return Err(DescriptorError::EmptyEnergyRange { start, end });
    }
    Ok((logs, e, sigma))
}

/// WKS per vertex (PAPER.md §2, the authors' code):
/// WKS(x, i) = Σ_k φ_k(x)² g_ik / Σ_k g_ik with g_ik = exp(−(e_i − ℓ_k)² / (2σ²)),
/// energies e_i and σ as in `energies` above. Column i (0-based) is energy e_{i+1} (1-based).
/// Each g_i· is scaled by exp(+min_k (e_i − ℓ_k)²/(2σ²)) before normalising, which cancels
/// exactly in the ratio and keeps the normaliser ≥ 1 (no 0/0 for narrow Gaussians).
/// Needs K ≥ 2 eigenpairs; `vectors` is column-major n×K.
pub fn wks(
    values: &[f64],
    vectors: &[f64],
    n: usize,
    params: &WksParams,
) -> Result<PointDescriptors, DescriptorError> {
    params.validate()?;
    let k = check_eigen(values, vectors, n, "wks", 2)?;
    let (logs, e, sigma) = energies(values, params)?;
    let dim = params.dim;
    let two_s2 = 2.0 * sigma * sigma;
    // Normalised weights, K×N row-major (row k = eigenpair k): WKS = Φ² · table.
    let mut table = vec![0.0; k * dim];
    let mut d2 = vec![0.0; k];
    for (i, &ei) in e.iter().enumerate() {
        for (d, &l) in d2.iter_mut().zip(&logs) {
            *d = (ei - l) * (ei - l);
        }
        let dmin = d2.iter().copied().fold(f64::INFINITY, f64::min);
        let mut total = 0.0;
        for (j, &d) in d2.iter().enumerate() {
            let g = (-(d - dmin) / two_s2).exp();
            table[j * dim + i] = g;
            total += g;
        }
        for j in 0..k {
            table[j * dim + i] /= total;
        }
    }
    let data = weighted_rows(&squared_rows(vectors, n, k), n, k, &table, dim);
    Ok(PointDescriptors { n, dim, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_three_eigenpairs() {
        // λ = (0, e, e²) → ℓ = (ln 1e−6, 1, 2). N = 2: e_1 = ℓ_2 = 1, e_2 = max ℓ/1.02 = 2/1.02.
        // σ = (2/1.02 − 1)·1 = 0.96078…; weights g_ik = exp(−(e_i − ℓ_k)²/(2σ²)).
        let values = [0.0, 1f64.exp(), 2f64.exp()];
        let n = 2;
        let vectors = [0.6, 0.8, 1.0, 0.0, 0.0, -1.0];
        let p = WksParams {
            dim: 2,
            variance: 1.0,
        };
        let d = wks(&values, &vectors, n, &p).unwrap();
        let l = [(1e-6f64).ln(), 1.0, 2.0];
        let e = [1.0, 2.0 / 1.02];
        let sigma = e[1] - e[0];
        let phi2 = [[0.36, 1.0, 0.0], [0.64, 0.0, 1.0]];
        for (x, p) in phi2.iter().enumerate() {
            for (i, ei) in e.iter().enumerate() {
                let g: Vec<f64> = l
                    .iter()
                    .map(|lk| (-(ei - lk).powi(2) / (2.0 * sigma * sigma)).exp())
                    .collect();
                let want =
                    p.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>() / g.iter().sum::<f64>();
                assert!((d.data[x * 2 + i] - want).abs() < 1e-14, "x {x} i {i}");
            }
        }
        // e_1 = 1 = ℓ_2: vertex 0 is dominated by φ_1² = 1 with a tail from φ_2, φ_0.
        // g = (exp(−(1 + 13.8155)²/(2σ²)) ≈ 0, 1, exp(−1/(2σ²)) = 0.581788)
        // → WKS = 1/1.581788 = 0.632196.
        assert!((d.data[0] - 0.632_196).abs() < 1e-6);
    }

    #[test]
    fn rows_are_convex_combinations_and_sign_invariant() {
        let n = 4;
        let values = [0.0, 0.5, 1.3, 2.0, 7.5];
        let vectors: Vec<f64> = (0..n * 5)
            .map(|i| ((i * 37 % 11) as f64 - 5.0) / 7.0)
            .collect();
        let d = wks(&values, &vectors, n, &WksParams::default()).unwrap();
        assert_eq!(d.dim, 100);
        for x in 0..n {
            let p: Vec<f64> = (0..5).map(|k| vectors[k * n + x].powi(2)).collect();
            let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for v in d.row(x).unwrap() {
                assert!(*v >= lo - 1e-12 && *v <= hi + 1e-12);
            }
        }
        let mut flipped = vectors.clone();
        for v in &mut flipped[2 * n..3 * n] {
            *v = -*v;
        }
        assert_eq!(wks(&values, &flipped, n, &WksParams::default()).unwrap(), d);
    }

    #[test]
    fn narrow_gaussians_do_not_produce_nan() {
        // Widely spread ℓ with a tiny σ: the unshifted weights would all underflow to 0.
        let values = [0.0, 1e-5, 1e5];
        let vectors = [1.0, 0.5, 0.25];
        let p = WksParams {
            dim: 3,
            variance: 1e-3,
        };
        let d = wks(&values, &vectors, 1, &p).unwrap();
        assert!(d.data.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn literal_end_point_for_negative_logs() {
        // All λ < 1 → ℓ < 0 → max ℓ / 1.02 lies above max ℓ (documented, taken literally).
        let values = [0.0, 0.01, 0.1];
        let (_, e, _) = energies(&values, &WksParams::default()).unwrap();
        assert!((e[0] - 0.01f64.ln()).abs() < 1e-15);
        assert_eq!(e[99], 0.1f64.ln() / 1.02);
        assert!(e[99] > 0.1f64.ln());
    }

    #[test]
    fn errors_are_typed() {
        let e = WksParams {
            dim: 100,
            variance: -1.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.to_string(), "wks.variance must be > 0 and finite, got -1");
        assert!(WksParams {
            dim: 1,
            variance: 6.0
        }
        .validate()
        .is_err());
        assert!(matches!(
            wks(&[0.0], &[1.0], 1, &WksParams::default()),
            Err(DescriptorError::TooFew { needed: 2, .. })
        ));
        // ℓ_2 = max ℓ / 1.02 only when both are 0: λ = (0, 1, 1).
        assert!(matches!(
            wks(&[0.0, 1.0, 1.0], &[1.0, 1.0, 1.0], 1, &WksParams::default()),
            Err(DescriptorError::EmptyEnergyRange { .. })
        ));
    }
}

//! Heat Kernel Signature (PAPER.md §2).
use serde::{Deserialize, Serialize};

use super::{check_eigen, grid_len, log_grid, squared_rows, weighted_rows};
use super::{DescriptorError, PointDescriptors};

/// HKS parameters: `t` = [start, end, step] of the log2 time grid τ (t = 2^τ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HksParams {
    pub t: [f64; 3],
}

impl Default for HksParams {
    /// The reference grid τ = 5:0.2:16 (56 times).
    fn default() -> Self {
        HksParams {
            t: [5.0, 16.0, 0.2],
        }
    }
}

impl HksParams {
    /// Checks the grid (finite, step > 0, end ≥ start, bounded length, 2^end finite).
    pub fn validate(&self) -> Result<(), DescriptorError> {
        grid_len(self.t[0], self.t[1], self.t[2], "hks.t")?;
        if !self.t[1].exp2().is_finite() {
            return Err(DescriptorError::InvalidParameter {
                name: "hks.t",
                requirement: "a grid whose largest time 2^end is finite",
                value: format!("{:?}", self.t),
            });
        }
        Ok(())
    }

    /// Number of output columns (time samples).
    pub fn dim(&self) -> Result<usize, DescriptorError> {
        grid_len(self.t[0], self.t[1], self.t[2], "hks.t")
    }
}

/// HKS per vertex: k_t(x) = Σ_k e^{−λ_k t} φ_k(x)² at t = 2^τ, τ over the grid `params.t`
/// (PAPER.md §2). Column s (0-based) is the s-th grid time. `vectors` is column-major n×K.
/// The e^{−λ_k t} table is computed once per (k, t); each vertex is one vector–matrix product.
/// Errors: bad parameters or eigenpair layout, non-finite inputs, or overflow (λ ≪ 0).
pub fn hks(
    values: &[f64],
    vectors: &[f64],
    n: usize,
    params: &HksParams,
) -> Result<PointDescriptors, DescriptorError> {
    params.validate()?;
    let k = check_eigen(values, vectors, n, "hks", 1)?;
    let times: Vec<f64> = log_grid(params.t[0], params.t[1], params.t[2])
        .into_iter()
        .map(f64::exp2)
        .collect();
    let dim = times.len();
    let mut table = vec![0.0; k * dim];
    for (row, &lambda) in table.chunks_exact_mut(dim).zip(values) {
        for (e, &t) in row.iter_mut().zip(&times) {
            *e = (-lambda * t).exp();
        }
    }
    let data = weighted_rows(&squared_rows(vectors, n, k), n, k, &table, dim);
    if let Some(x) = data
        .chunks_exact(dim)
        .position(|row| row.iter().any(|v| !v.is_finite()))
    {
        return Err(DescriptorError::Overflow {
            what: "hks",
            vertex: x,
        });
    }
    Ok(PointDescriptors { n, dim, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_eigenvector_gives_inverse_area() {
        // One eigenpair λ = 0, φ = 1/√area: k_t = φ² = 1/area at every t.
        let area = 4.0_f64;
        let n = 5;
        let phi = vec![1.0 / area.sqrt(); n];
        let d = hks(&[0.0], &phi, n, &HksParams::default()).unwrap();
        assert_eq!(d.dim, 56);
        assert_eq!(d.n, n);
        for v in &d.data {
            assert!((v - 0.25).abs() < 1e-15);
        }
    }

    #[test]
    fn matches_direct_sum_and_sign_flips() {
        let n = 3;
        let values = [0.0, 0.01, 0.003];
        let vectors = [0.5, 0.5, 0.5, 1.0, -0.5, 0.2, 0.3, 0.0, -0.9];
        let p = HksParams { t: [0.0, 8.0, 2.0] };
        let d = hks(&values, &vectors, n, &p).unwrap();
        assert_eq!(d.dim, 5);
        for x in 0..n {
            for (s, tau) in [0.0, 2.0, 4.0, 6.0, 8.0].iter().enumerate() {
                let t = 2f64.powf(*tau);
                let want: f64 = (0..3)
                    .map(|k| (-values[k] * t).exp() * vectors[k * n + x].powi(2))
                    .sum();
                assert!((d.data[x * 5 + s] - want).abs() < 1e-14);
            }
        }
        let mut flipped = vectors;
        for v in &mut flipped[3..6] {
            *v = -*v;
        }
        assert_eq!(hks(&values, &flipped, n, &p).unwrap(), d);
    }

    #[test]
    fn errors_are_typed() {
        let e = HksParams {
            t: [5.0, 16.0, -0.2],
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().starts_with("hks.t must be"));
        assert!(HksParams {
            t: [0.0, 1100.0, 1.0]
        }
        .validate()
        .is_err());
        assert!(matches!(
            hks(&[-1.0], &[1.0], 1, &HksParams::default()),
            Err(DescriptorError::Overflow { vertex: 0, .. })
        ));
        assert!(matches!(
            hks(&[], &[], 1, &HksParams::default()),
            Err(DescriptorError::TooFew { .. })
        ));
    }
}

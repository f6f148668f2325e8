//! Area-weighted pooling of point descriptors and the combined descriptor (PAPER.md §3).
use super::{DescriptorError, PointDescriptors};

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// One vector per shape (PAPER.md §3): optionally L2-normalise each vertex's descriptor first
/// (`normalise_points`: the paper does it for WKS, not for siHKS; the caller decides; a zero
/// row stays zero), then y = Σ_x w_x d(x) with w_x = B_xx / Σ_y B_yy (`mass` = the lumped mass
/// diagonal, one entry per vertex), then y / ‖y‖₂.
/// Errors: shape/length mismatch, a negative or non-finite mass, zero total mass, ‖y‖ = 0.
pub fn pool(
    desc: &PointDescriptors,
    mass: &[f64],
    normalise_points: bool,
) -> Result<Vec<f64>, DescriptorError> {
    let (n, dim) = (desc.n, desc.dim);
    if n.checked_mul(dim) != Some(desc.data.len()) || dim == 0 {
        return Err(DescriptorError::DescriptorShape {
            n,
            dim,
            got: desc.data.len(),
        });
    }
    if mass.len() != n {
        return Err(DescriptorError::MassLength { n, got: mass.len() });
    }
    if let Some(index) = mass.iter().position(|m| !(m.is_finite() && *m >= 0.0)) {
        return Err(DescriptorError::InvalidMass {
            index,
            value: mass[index],
        });
    }
    let total: f64 = mass.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(DescriptorError::ZeroTotalMass { total });
    }
    let mut y = vec![0.0; dim];
    for (row, &m) in desc.data.chunks_exact(dim).zip(mass) {
        let w = m / total;
        let scale = if normalise_points {
            let r = norm(row);
            if r > 0.0 {
                w / r
            } else {
                0.0
            }
        } else {
            w
        };
        for (yi, &v) in y.iter_mut().zip(row) {
            *yi += scale * v;
        }
    }
    let ny = norm(&y);
    if !(ny > 0.0 && ny.is_finite()) {
        return Err(DescriptorError::ZeroPooled { norm: ny });
    }
    y.iter_mut().for_each(|v| *v /= ny);
    Ok(y)
}

/// The combined descriptor (PAPER.md §3, CSD = [WKS | siHKS]): the concatenation of `parts`
/// in order, L2-normalised. A zero concatenation is returned unchanged (all zeros).
pub fn combine(parts: &[&[f64]]) -> Vec<f64> {
    let mut out: Vec<f64> = parts.iter().flat_map(|p| p.iter().copied()).collect();
    let r = norm(&out);
    if r > 0.0 && r.is_finite() {
        out.iter_mut().for_each(|v| *v /= r);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desc() -> PointDescriptors {
        // Rows (3, 4) and (0, 2), masses 1 and 3 → weights 1/4, 3/4.
        PointDescriptors {
            n: 2,
            dim: 2,
            data: vec![3.0, 4.0, 0.0, 2.0],
        }
    }

    #[test]
    fn pooling_by_hand() {
        // Raw: y = (3/4, 1 + 3/2) = (0.75, 2.5); ‖y‖ = √(0.5625 + 6.25) = √6.8125.
        let y = pool(&desc(), &[1.0, 3.0], false).unwrap();
        let r = 6.8125f64.sqrt();
        assert!((y[0] - 0.75 / r).abs() < 1e-15 && (y[1] - 2.5 / r).abs() < 1e-15);
        // Normalised rows (0.6, 0.8), (0, 1): y = (0.15, 0.2 + 0.75) = (0.15, 0.95).
        let y = pool(&desc(), &[1.0, 3.0], true).unwrap();
        let r = (0.15f64 * 0.15 + 0.95 * 0.95).sqrt();
        assert!((y[0] - 0.15 / r).abs() < 1e-15 && (y[1] - 0.95 / r).abs() < 1e-15);
        // Multiplying all masses by a constant changes nothing.
        assert_eq!(pool(&desc(), &[2.0, 6.0], true).unwrap(), y);
    }

    #[test]
    fn pooling_errors() {
        assert!(matches!(
            pool(&desc(), &[1.0], false),
            Err(DescriptorError::MassLength { n: 2, got: 1 })
        ));
        assert!(matches!(
            pool(&desc(), &[1.0, -1.0], false),
            Err(DescriptorError::InvalidMass { index: 1, .. })
        ));
        assert!(matches!(
            pool(&desc(), &[0.0, 0.0], false),
            Err(DescriptorError::ZeroTotalMass { .. })
        ));
        let zero = PointDescriptors {
            n: 2,
            dim: 2,
            data: vec![0.0; 4],
        };
        assert!(matches!(
            pool(&zero, &[1.0, 1.0], true),
            Err(DescriptorError::ZeroPooled { .. })
        ));
        let bad = PointDescriptors {
            n: 2,
            dim: 2,
            data: vec![0.0; 3],
        };
        assert!(matches!(
            pool(&bad, &[1.0, 1.0], true),
            Err(DescriptorError::DescriptorShape { got: 3, .. })
        ));
    }

    #[test]
    fn combine_concatenates_and_normalises() {
        let c = combine(&[&[3.0], &[0.0, 4.0]]);
        assert_eq!(c, vec![0.6, 0.0, 0.8]);
        assert_eq!(combine(&[&[0.0], &[]]), vec![0.0]);
    }
}

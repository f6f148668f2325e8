//! The log2 time grids of HKS and siHKS (MATLAB `start:step:end`, PAPER.md §2).
use super::DescriptorError;

/// Largest number of grid samples accepted (guards against a tiny step allocating gigabytes).
pub const MAX_GRID_SAMPLES: usize = 100_000;

/// Number of samples of the grid `start:step:end`: round((end − start)/step) + 1
/// (96 for 1:0.2:20, 56 for 5:0.2:16). `what` names the parameter in errors (e.g. `sihks.t`).
/// Requires finite values, step > 0, end ≥ start and at most [`MAX_GRID_SAMPLES`] samples.
pub fn grid_len(
    start: f64,
    end: f64,
    step: f64,
    what: &'static str,
) -> Result<usize, DescriptorError> {
    let bad = |requirement: &'static str| DescriptorError::InvalidParameter {
        name: what,
        requirement,
        value: format!("[{start}, {end}, {step}]"),
    };
    if !(start.is_finite() && end.is_finite() && step.is_finite()) {
        return Err(bad("finite [start, end, step]"));
    }
    if step <= 0.0 {
        return Err(bad("[start, end, step] with step > 0"));
    }
    if end < start {
        return Err(bad("[start, end, step] with end >= start"));
    }
    let steps = ((end - start) / step).round();
    if steps.is_nan() || steps >= MAX_GRID_SAMPLES as f64 {
        return Err(bad("a grid of at most 100000 samples"));
    }
    Ok(steps as usize + 1)
}

/// The grid values start + i·step for i = 0..[`grid_len`] (each computed directly, so there is
/// no accumulated drift). Returns an empty vector for parameters that [`grid_len`] rejects;
/// the parameter structs' `validate` reports those as errors.
pub fn log_grid(start: f64, end: f64, step: f64) -> Vec<f64> {
    match grid_len(start, end, step, "grid") {
        Ok(len) => (0..len).map(|i| start + i as f64 * step).collect(),
        Err(_) => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_grids_have_the_matlab_lengths() {
        let s = log_grid(1.0, 20.0, 0.2);
        assert_eq!(s.len(), 96);
        assert_eq!(s[0], 1.0);
        assert!((s[95] - 20.0).abs() < 1e-12);
        assert!((s[5] - 2.0).abs() < 1e-15);
        let h = log_grid(5.0, 16.0, 0.2);
        assert_eq!(h.len(), 56);
        assert!((h[55] - 16.0).abs() < 1e-12);
        assert_eq!(log_grid(3.0, 3.0, 0.5), vec![3.0]);
    }

    #[test]
    fn bad_grids_are_rejected() {
        assert!(log_grid(1.0, 20.0, 0.0).is_empty());
        assert!(log_grid(1.0, 20.0, -0.2).is_empty());
        assert!(log_grid(5.0, 1.0, 0.2).is_empty());
        assert!(log_grid(f64::NAN, 1.0, 0.2).is_empty());
        assert!(log_grid(0.0, 1.0, 1e-9).is_empty());
        let e = grid_len(1.0, 20.0, 0.0, "sihks.t").unwrap_err();
        assert_eq!(
            e.to_string(),
            "sihks.t must be [start, end, step] with step > 0, got [1, 20, 0]"
        );
    }
}

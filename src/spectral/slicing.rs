//! Spectrum slicing: the k smallest eigenpairs of A φ = λ B φ as the union of independent
//! slices [σ_i, σ_{i+1}), each solved by shift-invert Lanczos at a shift inside it
//! (Cholesky below 0 for the bottom slice, LDLᵀ at the midpoint for the others).
//!
//! Why: one shift below the spectrum needs a basis of ~2.5k vectors (1.3k from 16k rows),
//! and orthogonalising against it costs O(n·k²) per restart cycle. S slices of k/S pairs
//! each need smaller bases and run in parallel. Each slice pays two factorisations and a
//! Krylov space of its own, so slicing saves CPU where the factor is small next to k (27%
//! on the 5k humans at k = 100) and costs CPU where it is large (`eigen::auto_slices` has
//! the figures); it also gives parallelism inside one mesh, deterministically, and a proof
//! of completeness where the single shift relies on its cluster test.
//!
//! Proof that nothing is missed: by Sylvester's law of inertia, the LDLᵀ factor of
//! K = A − σB has as many negative pivots N(σ) as there are eigenvalues below σ. Slice i
//! holds exactly N(σ_{i+1}) − N(σ_i) eigenvalues, and its run does not stop before it has
//! locked that many (fresh deflated random starts find copies of repeated eigenvalues that
//! one block Krylov space cannot hold). The bottom slice starts below 0 and uses Cholesky.
//!
//! Eigenvectors of different slices are B-orthogonal only to residual/gap (1e-10–1e-8
//! here); where that leaves more than [`CROSS_ORTHO_TOL`], a first-order Löwdin step
//! X ← X(I − E/2), E = XᵀX − I, restores B-orthonormality to O(‖E‖²) for two cheap
//! products, with a proven bound on the residuals it changes; a Rayleigh–Ritz on the
//! union is the fallback when E is not small.
use super::factor::ShiftInvert;
use super::lanczos::{lanczos_run, Analysis, Run, Target, SEED};
use super::problem::{
    check_laplacian, check_null_space, effective_shift, rayleigh_quotient, scaled_residual,
    unscaled_columns, EigenParams, EigenPhases, EigenStats, Eigenpairs, SymCsc,
};
use super::{dense, Laplacian, SpectralError};
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;
use std::time::Instant;

pub use super::problem::MAX_SLICES;
/// Largest |φ_iᵀ B φ_j − δ_ij| left in the result.
pub const CROSS_ORTHO_TOL: f64 = 1e-12;
/// Largest |E_ij| for which the first-order Löwdin step is used (its error is O(‖E‖²)).
const LOWDIN_MAX: f64 = 1e-6;
/// Tries at finding an upper bound σ_S with N(σ_S) ≥ k.
const UPPER_TRIES: usize = 12;

/// Block width of a slice's Lanczos run: a slice's basis is small, and narrow blocks
/// need the fewest operator applications there (measured with `csd bench`: 4 against 8).
pub(crate) const SLICE_BLOCK: usize = 4;

/// Most eigenvalues a sliced solve for k pairs may hold below its top shift: 2k + 8. The
/// slices' exact-count runs need bases (and rounds) that grow with their counts, so a
/// cluster much wider than k straddling λ_k (many identical pieces) is left to the one
/// shift, whose basis and rounds depend on k only.
pub fn max_sliced_count(k: usize) -> usize {
    2 * k + 2 * SLICE_BLOCK
}

/// The k smallest eigenpairs by `slices` spectrum slices (see the module doc), λ ascending,
/// φ B-orthonormal. Slices run in parallel on the current rayon pool; each is
/// deterministic, so the result does not depend on the thread count.
pub fn sliced_eigenpairs(
    lap: &Laplacian,
    params: &EigenParams,
    slices: usize,
) -> Result<Eigenpairs, SpectralError> {
    let n = check_laplacian(lap)?;
    params.validate(n)?;
    check_null_space(lap, params.k)?;
    sliced_on(&Analysis::new(lap)?, lap, params, slices)
}

/// [`sliced_eigenpairs`] on a shared analysis (parameters valid).
pub(crate) fn sliced_on(
    an: &Analysis,
    lap: &Laplacian,
    params: &EigenParams,
    slices: usize,
) -> Result<Eigenpairs, SpectralError> {
    let n = lap.n();
    let k = params.k;
    let slices = slices.max(1);
    let a = &an.a;
    let norm_a = a.norm1();
    let mass = &lap.mass;
    let t0 = Instant::now();
    let bottom = effective_shift(params.shift, mass);
    let (pattern, symbolic) = (&an.pattern, &an.symbolic);

    // Upper end: Weyl's law λ_j ≈ 4πj/area, then inertia counts until k ≤ N(τ) ≤ k + slack
    // (eigenvalues between λ_k and τ are computed and dropped).
    let area: f64 = mass.iter().sum();
    let mut tau = 4.0 * std::f64::consts::PI * (k as f64 + 0.5) / area;
    let slack = k / 20 + 2;
    let mut top: Option<(f64, usize)> = None;
    for _ in 0..UPPER_TRIES {
        let count = match ShiftInvert::ldlt(symbolic, pattern, tau, 1) {
            Ok((_, count)) => count,
            Err(_) => {
                tau *= 1.0 + 1e-6;
                continue;
            }
        };
        if count >= k && top.is_none_or(|(_, c)| count < c) {
            top = Some((tau, count));
        }
        if count >= k && count <= k + slack {
            break;
        }
        // Eigenvalue counts grow about linearly in λ: aim at k + slack/2.
        let aim = (k as f64 + 0.5 * slack as f64) / count.max(1) as f64;
        tau *= aim.clamp(0.5, 4.0);
    }
    let (tau, top) = top.ok_or_else(|| {
        SpectralError::Factorization(format!(
            "no shift below {tau:e} has {k} eigenvalues below it"
        ))
    })?;
    if top > max_sliced_count(k) {
        return Err(SpectralError::SliceCountTooLarge {
            count: top,
            upper: tau,
            k,
            max: max_sliced_count(k),
        });
    }

    // Boundaries of equal width in λ (about equal counts, by Weyl); each interior one is
    // factorised for its inertia, each slice above the bottom for its midpoint shift.
    let mut bounds: Vec<f64> = (0..=slices)
        .map(|i| tau * i as f64 / slices as f64)
        .collect();
    bounds[0] = bottom;
    let jobs: Vec<(usize, bool)> = (1..slices)
        .map(|i| (i, false))
        .chain((0..slices).map(|i| (i, true)))
        .collect();
    let factors: Vec<(ShiftInvert, usize)> = jobs
        .par_iter()
        .map(|&(i, solve)| {
            let width = if solve { SLICE_BLOCK } else { 1 };
            if solve && i == 0 {
                return ShiftInvert::llt(symbolic, pattern, bounds[0], width).map(|op| (op, 0));
            }
            let sigma = if solve {
                0.5 * (bounds[i] + bounds[i + 1])
            } else {
                bounds[i]
            };
            // A zero pivot means σ sits on an eigenvalue (to rounding): nudge it.
            ShiftInvert::ldlt(symbolic, pattern, sigma, width)
                .or_else(|_| ShiftInvert::ldlt(symbolic, pattern, sigma * (1.0 + 1e-6), width))
        })
        .collect::<Result<_, _>>()?;
    let mut counts = vec![0usize];
    let mut ops = Vec::with_capacity(slices);
    for ((i, solve), (op, count)) in jobs.into_iter().zip(factors) {
        if solve {
            ops.push(op);
        } else {
            bounds[i] = op.shift;
            counts.push(count);
        }
    }
    counts.push(top);
    if counts.windows(2).any(|w| w[0] > w[1]) {
        return Err(SpectralError::Factorization(format!(
            "inertia counts {counts:?} at shifts {bounds:?} are not monotone"
        )));
    }
    let factor_seconds = an.seconds + t0.elapsed().as_secs_f64();

    // Solve the slices (in parallel), each for exactly its count.
    let runs: Vec<Option<Run>> = ops
        .par_iter_mut()
        .enumerate()
        .map(|(i, op)| {
            let count = counts[i + 1] - counts[i];
            if count == 0 {
                return Ok(None);
            }
            let target = Target {
                count,
                lower: bounds[i],
                upper: bounds[i + 1],
                exact: true,
            };
            let seed = SEED.wrapping_add(i as u64);
            lanczos_run(a, mass, norm_a, op, target, params, SLICE_BLOCK, seed).map(Some)
        })
        .collect::<Result<_, _>>()?;
    let sqrt_mass = &ops[0].sqrt_mass;

    // The k smallest over all slices (slices are disjoint and ascending).
    let mut x = Vec::with_capacity(n * k);
    let mut pairs: Vec<(f64, f64)> = Vec::with_capacity(k);
    let (mut iterations, mut applications) = (0, 0);
    let mut phases = EigenPhases {
        factor_values: an.symbolic.len_val(),
        supernodal: an.supernodal(),
        ..Default::default()
    };
    for run in runs.iter() {
        let Some(run) = run else { continue };
        iterations += run.iterations;
        applications += run.applications;
        phases.add(&run.phases);
        let mut idx: Vec<usize> = (0..run.locked.len()).collect();
        idx.sort_by(|&i, &j| {
            run.locked[i]
                .lambda
                .total_cmp(&run.locked[j].lambda)
                .then(i.cmp(&j))
        });
        for c in idx.into_iter().take(k - pairs.len()) {
            x.extend_from_slice(&run.x[c * n..(c + 1) * n]);
            pairs.push((run.locked[c].lambda, run.locked[c].residual));
        }
    }
    // B-orthonormality across slices (see the module doc).
    let max_sqrt_mass = sqrt_mass.iter().copied().fold(0.0, f64::max);
    if !lowdin_step(&mut x, n, &mut pairs, norm_a, max_sqrt_mass, params.tol) {
        let fixed = rayleigh_ritz(a, mass, sqrt_mass, norm_a, &mut x, n)?;
        // The Ritz vectors of the union mix slices; where that leaves a pair above the
        // tolerance, the caller's one-shift run answers instead.
        if let Some(p) = fixed.iter().find(|p| p.1.is_nan() || p.1 > params.tol) {
            return Err(SpectralError::Factorization(format!(
                "a Rayleigh–Ritz across slices left a residual of {:e}",
                p.1
            )));
        }
        pairs = fixed;
    }
    let mut order: Vec<usize> = (0..pairs.len()).collect();
    order.sort_by(|&i, &j| pairs[i].0.total_cmp(&pairs[j].0).then(i.cmp(&j)));
    let pairs: Vec<(f64, f64)> = order.iter().map(|&j| pairs[j]).collect();

    let vectors = unscaled_columns(&x, n, &order, sqrt_mass);
    Ok(Eigenpairs {
        values: pairs.iter().map(|p| p.0).collect(),
        n,
        vectors,
        stats: EigenStats {
            iterations,
            operator_applications: applications,
            max_residual: pairs.iter().map(|p| p.1).fold(0.0, f64::max),
            factor_seconds,
            slices,
            phases,
        },
    })
}

/// Makes the columns of `x` (working coordinates, each slice's block orthonormal)
/// orthonormal by X ← X·(I − E/2), E = XᵀX − I, when max|E| ≤ [`LOWDIN_MAX`]: then
/// XᵀX = I + O(‖E‖²). Each φ_i moves by Σ_j M_ji φ_j with |M_ji| ≤ ‖E‖, so its residual
/// for the same λ_i is at most Σ_j |M_ji| ‖R_j‖ + Σ_{j≠i} |M_ji| |λ_j − λ_i| ‖Bφ_j‖₂ with
/// ‖Bφ_j‖₂ ≤ max √m_k: that bound replaces the residual in `pairs` (λ_i, the Rayleigh
/// quotient, moves by O(‖E‖²·Δλ), below rounding). Returns false, leaving `x` as it
/// was, when E is too large or a bound exceeds `tol`: the caller then runs a
/// Rayleigh–Ritz.
pub(super) fn lowdin_step(
    x: &mut Vec<f64>,
    n: usize,
    pairs: &mut [(f64, f64)],
    norm_a: f64,
    max_sqrt_mass: f64,
    tol: f64,
) -> bool {
    let m = pairs.len();
    let xm = MatRef::from_column_major_slice(&x[..n * m], n, m);
    let mut e = vec![0.0f64; m * m];
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(&mut e, m, m),
        Accum::Replace,
        xm.transpose(),
        xm,
        1.0,
        Par::Seq,
    );
    for i in 0..m {
        e[i + i * m] -= 1.0;
    }
    let worst = e.iter().fold(0.0f64, |w, v| w.max(v.abs()));
    if worst <= CROSS_ORTHO_TOL {
        return true;
    }
    if worst > LOWDIN_MAX {
        return false;
    }
    // M = I − E/2 (column i holds the coefficients of the new φ_i).
    let mut mm: Vec<f64> = e.iter().map(|v| -0.5 * v).collect();
    for i in 0..m {
        mm[i + i * m] += 1.0;
    }
    let res_norm: Vec<f64> = pairs
        .iter()
        .map(|&(lambda, r)| r * (lambda.abs() + norm_a))
        .collect();
    let mut bounds = Vec::with_capacity(m);
    for i in 0..m {
        let li = pairs[i].0;
        let mut bound = 0.0;
        for j in 0..m {
            let c = mm[j + i * m].abs();
            bound += c * res_norm[j];
            if j != i {
                bound += c * (pairs[j].0 - li).abs() * max_sqrt_mass;
            }
        }
        // ‖φ_i'‖_B ≥ 1 − O(‖E‖²); the margin covers it.
        let scaled = bound / ((li.abs() + norm_a) * (1.0 - 2.0 * worst));
        if scaled.is_nan() || scaled > tol {
            return false;
        }
        bounds.push(scaled);
    }
    let mut out = vec![0.0f64; n * m];
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(&mut out, n, m),
        Accum::Replace,
        xm,
        MatRef::from_column_major_slice(&mm, m, m),
        1.0,
        Par::Seq,
    );
    *x = out;
    for (p, b) in pairs.iter_mut().zip(bounds) {
        p.1 = b;
    }
    true
}

/// Rayleigh–Ritz on the span of the columns of `x` (working coordinates x = B^{1/2} φ,
/// nearly orthonormal): the small generalised problem (XᵀÂX) y = μ (XᵀX) y with
/// Â = B^{-1/2} A B^{-1/2}, reduced by the Cholesky factor of XᵀX, and `x` rewritten as
/// X·Y (orthonormal Ritz vectors, μ ascending). Returns each pair's Rayleigh quotient and
/// scaled residual. Three n×m×m products and 2m sparse products.
fn rayleigh_ritz(
    a: &SymCsc,
    mass: &[f64],
    sqrt_mass: &[f64],
    norm_a: f64,
    x: &mut Vec<f64>,
    n: usize,
) -> Result<Vec<(f64, f64)>, SpectralError> {
    let m = x.len() / n;
    let gram = |u: &[f64], w: &[f64]| {
        let mut g = vec![0.0f64; m * m];
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(&mut g, m, m),
            Accum::Replace,
            MatRef::from_column_major_slice(u, n, m).transpose(),
            MatRef::from_column_major_slice(w, n, m),
            1.0,
            Par::Seq,
        );
        g
    };
    // Âx_j = B^{-1/2} A φ_j with φ_j = B^{-1/2} x_j.
    let mut ax = vec![0.0f64; n * m];
    let mut phi = vec![0.0f64; n];
    for j in 0..m {
        for ((p, &v), &w) in phi.iter_mut().zip(&x[j * n..(j + 1) * n]).zip(sqrt_mass) {
            *p = v / w;
        }
        let col = &mut ax[j * n..(j + 1) * n];
        a.mul(&phi, col);
        for (c, &w) in col.iter_mut().zip(sqrt_mass) {
            *c /= w;
        }
    }
    let g = gram(x, x);
    let h = gram(x, &ax);
    let rinv = upper_cholesky_inverse(&g, m).ok_or_else(|| {
        SpectralError::Factorization("eigenvectors of adjacent slices are dependent".into())
    })?;
    // H̃ = R⁻ᵀ H R⁻¹ (m×m), symmetrised; Y = R⁻¹ Z with H̃ Z = Z M.
    let small = |l: &[f64], lt: bool, r: &[f64]| {
        let mut out = vec![0.0f64; m * m];
        let lm = MatRef::from_column_major_slice(l, m, m);
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(&mut out, m, m),
            Accum::Replace,
            if lt { lm.transpose() } else { lm },
            MatRef::from_column_major_slice(r, m, m),
            1.0,
            Par::Seq,
        );
        out
    };
    let mut ht = small(&rinv, true, &small(&h, false, &rinv));
    for i in 0..m {
        for j in 0..i {
            let s = 0.5 * (ht[i + j * m] + ht[j + i * m]);
            ht[i + j * m] = s;
            ht[j + i * m] = s;
        }
    }
    let (_, z) = dense::symmetric_evd(&ht, m)?;
    let y = small(&rinv, false, &z);
    let mut out = vec![0.0f64; n * m];
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(&mut out, n, m),
        Accum::Replace,
        MatRef::from_column_major_slice(x, n, m),
        MatRef::from_column_major_slice(&y, m, m),
        1.0,
        Par::Seq,
    );
    *x = out;
    let mut aphi = vec![0.0f64; n];
    Ok((0..m)
        .map(|j| {
            for ((p, &v), &w) in phi.iter_mut().zip(&x[j * n..(j + 1) * n]).zip(sqrt_mass) {
                *p = v / w;
            }
            a.mul(&phi, &mut aphi);
            let lambda = rayleigh_quotient(&aphi, mass, &phi);
            (lambda, scaled_residual(&aphi, mass, &phi, lambda, norm_a))
        })
        .collect())
}

/// R⁻¹ (column-major m×m, upper triangular) for the Cholesky factor G = RᵀR of a
/// symmetric positive definite `g`; `None` if G is not numerically positive definite.
fn upper_cholesky_inverse(g: &[f64], m: usize) -> Option<Vec<f64>> {
    let mut r = vec![0.0f64; m * m];
    for j in 0..m {
        for i in 0..=j {
            let mut s = g[i + j * m];
            for p in 0..i {
                s -= r[p + i * m] * r[p + j * m];
            }
            if i == j {
                if s <= 1e-3 {
                    return None;
                }
                r[j + j * m] = s.sqrt();
            } else {
                r[i + j * m] = s / r[i + i * m];
            }
        }
    }
    // Back substitution R · Rinv = I, column by column.
    let mut inv = vec![0.0f64; m * m];
    for c in 0..m {
        for i in (0..=c).rev() {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for p in i + 1..=c {
                s -= r[i + p * m] * inv[p + c * m];
            }
            inv[i + c * m] = s / r[i + i * m];
        }
    }
    Some(inv)
}

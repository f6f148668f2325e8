//! The k smallest eigenpairs of A φ = λ B φ (PAPER.md §1): chooses the path (dense for
//! small n, one shift-invert Lanczos run, or parallel spectrum slices) and states the
//! bounds on the work, whatever the spectrum. The iteration is in [`super::lanczos`].
use super::factor::ShiftInvert;
pub use super::lanczos::EARLY_EXIT_MIN_N;
use super::lanczos::{lanczos_on, run_memory, run_step_bound, Analysis};
use super::problem::{check_laplacian, check_null_space};
use super::{dense, slicing, Laplacian, SpectralError};
use std::borrow::Cow;

pub use super::problem::{EigenParams, EigenPhases, EigenStats, Eigenpairs};

/// Default block width of the Lanczos iteration. Measured on the 5k-vertex humans at k = 100
/// (`csd bench`): 8 needs 392 operator applications and the least CPU; 16 needs 544 and
/// ~30% more, 24 more still (orthogonalisation against the basis dominates the cost and
/// grows with the basis the wider blocks need).
pub const DEFAULT_BLOCK: usize = 8;
/// The `params.k` smallest eigenpairs of A φ = λ B φ for the cotangent Laplacian (A =
/// `lap.stiffness`, B = diag(`lap.mass`), PAPER.md §1), φ B-orthonormal, λ ascending.
///
/// Method: shift-invert block Lanczos. K = A − σB (σ = `params.shift`) is factorised once
/// by sparse Cholesky (AMD ordering; above 16k vertices the better of AMD and nested
/// dissection, simplicial or supernodal as faer's flop ratio says); Op = K⁻¹B is applied to blocks of [`DEFAULT_BLOCK`] vectors; every
/// new block is B-orthogonalised twice as dense matrix products ("twice is enough"): first
/// against the blocks the recurrence couples it to, then against the whole basis; Rayleigh–Ritz with a dense symmetric EVD; thick restart keeps the
/// best Ritz vectors; pairs passing the residual test ‖Aφ − λBφ‖₂ ≤ tol·(|λ| + ‖A‖₁)·‖φ‖_B
/// (‖A‖₁ = max absolute column sum) are locked. From [`EARLY_EXIT_MIN_N`] rows on, a cycle
/// ends as soon as the Lanczos relation shows every wanted Ritz pair below half the
/// tolerance (exact residuals of all Ritz pairs from b sparse products and a b×b Gram
/// matrix), instead of always filling the basis; the explicit test still decides, and one
/// estimate it contradicts switches the run back to full cycles. An eigenvalue of multiplicity ≥ the block
/// width triggers another pass from a fresh random block, deflated against the locked
/// vectors, so all copies are found (at most ⌈k/b⌉ + 2 such passes: see the bounds below). The start block is a fixed-seed ChaCha8 stream: results
/// are deterministic. Small problems (n < 200 or n ≤ 2k + 32) use the dense path
/// ([`dense::dense_eigenpairs`]). With `params.slices` > 1 (or 0 and [`auto_slices`]
/// choosing slices) the spectrum is cut into slices solved in parallel, with inertia
/// counts proving completeness
/// ([`slicing::sliced_eigenpairs`]); should slicing fail (a zero pivot, a count the
/// iteration cannot match), one shift is used instead. From [`ONE_SHIFT_PROOF_MIN_N`]
/// rows the one-shift result is proven complete by inertia as well ([`prove_one_shift`]:
/// one more LDLᵀ just above λ_k must count exactly the k returned eigenvalues below it);
/// should the proof fail, [`PROOF_FALLBACK_SLICES`] slices with exact counts answer, or
/// their error's cause, the mismatch, is returned. The path depends only on the input
/// and the parameters, so a given input always gets the same bits.
///
/// Bounds, whatever the spectrum (multiplicities in the thousands, clusters wider than the
/// block, a null space of any size). With r = `params.max_restarts`, b = [`DEFAULT_BLOCK`]
/// (narrowed only when n is tiny) and m = min(max(⌊f·k⌋, k + 4b), n − k − b) the active
/// basis (f = 2.5 below 16k rows, 1.3 from 16k rows):
/// - λ = 0 of multiplicity ≥ k (one per connected component of the stiffness graph,
///   counted in O(nnz(A)) before any factorisation): [`SpectralError::TooManyComponents`],
///   since the k smallest pairs would be an arbitrary basis of the null space.
/// - Dense path (n < 200 or n ≤ 2k + 32): n² values of memory, O(n³) time.
/// - One shift: at most R = ⌈k/b⌉ + 3 rounds (fresh deflated starts that find copies of
///   repeated eigenvalues; past them the verified pairs are returned) and r + R restart
///   cycles of at most ⌊m/b⌋ block steps, so `stats.iterations` ≤ (r + R)·⌊m/b⌋. A step is
///   one block solve (O(nnz(L)·b)) and one orthogonalisation (O(n·(k + m + b)·b)); a cycle
///   adds a dense EVD (O(m³)) and Ritz vectors (O(n·m²)). Memory: the factor plus
///   n·(k + 2m + 3b + 8) + (m + b)² values below 16k rows; from 16k rows, where the kept
///   Ritz vectors are written over the basis, n·(t + 3b + 10) + (m + b)² with t = k + m
///   (from 2¹⁸ rows, where locked and active columns together stay within it,
///   t = min(max(⌊1.5k⌋, k + 4b, m), k + m)).
/// - S slices: at most 4S + 9 numeric factorisations (inertia counts, nudged retries and
///   the slices' operators). If more than
///   2k + 8 eigenvalues ([`slicing::max_sliced_count`]) lie below the top shift, slicing
///   stops ([`SpectralError::SliceCountTooLarge`]) and the one shift runs. Otherwise slice
///   i holds c_i ≤ 2k + 8 eigenvalues (Σ c_i ≤ 2k + 8), with basis m_i = min(max(⌊f·c_i⌋,
///   c_i + 16), n − c_i − 4), at most (c_i + 1)·4 rounds and (r + 4(c_i + 1))·⌊m_i/4⌋ block
///   steps of width 4; memory 2S factors plus Σ_i n·(c_i + 2m_i + 20) + (m_i + 4)² values.
///
/// Peak memory past the symbolic analysis is [`memory_estimate`] (for k = 100 about
/// 3.0 kB per vertex from 16k vertices, 2.4 kB from 2¹⁸, 6.0 kB below 16k, plus 8 bytes
/// per factor value for one shift); where it exceeds 1 GiB
/// and what Linux reports as available ([`fit_memory`]), the sliced path falls back to
/// one shift, and if that does not fit either the solve stops with
/// [`SpectralError::OutOfMemory`] before any numeric factorisation.
///
/// [`max_block_steps`] evaluates the bound on `stats.iterations`.
///
/// Errors: invalid parameters or k ≥ n, a malformed Laplacian, λ = 0 of multiplicity ≥ k
/// ([`SpectralError::TooManyComponents`]), K not positive definite (the shift is too
/// large), no convergence within `params.max_restarts` restarts.
pub fn smallest_eigenpairs(
    lap: &Laplacian,
    params: &EigenParams,
) -> Result<Eigenpairs, SpectralError> {
    solve(Cow::Borrowed(lap), params)
}

/// [`smallest_eigenpairs`] of a Laplacian the caller no longer needs: from
/// [`PREORDER_MIN_N`] rows it is freed as soon as its breadth-first copy exists, so the
/// solve holds one copy of A instead of two (60 MB at 537k vertices).
pub fn smallest_eigenpairs_owned(
    lap: Laplacian,
    params: &EigenParams,
) -> Result<Eigenpairs, SpectralError> {
    solve(Cow::Owned(lap), params)
}

fn solve(lap: Cow<'_, Laplacian>, params: &EigenParams) -> Result<Eigenpairs, SpectralError> {
    let n = check_laplacian(&lap)?;
    params.validate(n)?;
    check_null_space(&lap, params.k)?;
    if n < 200 || n <= 2 * params.k + 32 {
        return dense::dense_eigenpairs(&lap, params.k);
    }
    if n >= PREORDER_MIN_N {
        return preordered(lap, params);
    }
    in_given_order(&lap, params)
}

/// From this many rows on, the problem is solved in a breadth-first order of its graph.
///
/// Every product of the solver walks the rows in storage order and reads each row's
/// neighbours. In the order a file gives (a sampler's random cloud, a subdivided mesh whose
/// new vertices come after all old ones) half or more of the nonzeros lie over 4,096 rows
/// from the diagonal, so from ~10⁵ rows those reads miss the cache; in breadth-first order
/// none does. On a shuffled cloud of 10⁶ points the factorisation (ordering, symbolic and
/// numeric, and the inertia proof) went from 15.8 to 7.5 s, the solves from 12.3 to 9.7 s,
/// the residuals from 2.9 to 0.7 s; on a subdivided 164k-vertex mesh the solver took 3% less
/// time (one thread).
pub const PREORDER_MIN_N: usize = super::lanczos::EARLY_EXIT_MIN_N;

/// [`smallest_eigenpairs`] on A and B permuted to a breadth-first order of A's graph
/// ([`super::ordering::breadth_first_order`]), the eigenvectors permuted back. Holds a
/// second copy of the Laplacian while it runs, unless the caller gave its own up.
fn preordered(lap: Cow<'_, Laplacian>, params: &EigenParams) -> Result<Eigenpairs, SpectralError> {
    let t0 = std::time::Instant::now();
    let n = lap.n();
    let a = &lap.stiffness;
    let order = super::ordering::breadth_first_order(n, &a.proper_indptr(), a.indices());
    let mass = order.iter().map(|&g| lap.mass[g]).collect();
    let perm = sprs::PermOwned::new(order);
    let permuted = Laplacian {
        stiffness: sprs::transform_mat_papt(a.view(), perm.view()),
        mass,
    };
    // A caller's own copy is freed here ([`smallest_eigenpairs_owned`]).
    drop(lap);
    let seconds = t0.elapsed().as_secs_f64();
    let mut pairs = in_given_order(&permuted, params)?;
    drop(permuted);
    let at = perm.inv_vec();
    for v in pairs.vectors.chunks_exact_mut(n) {
        let p: Vec<f64> = at.iter().map(|&l| v[l]).collect();
        v.copy_from_slice(&p);
    }
    pairs.stats.factor_seconds += seconds;
    Ok(pairs)
}

/// [`smallest_eigenpairs`] past its checks, in the order A and B are given.
fn in_given_order(lap: &Laplacian, params: &EigenParams) -> Result<Eigenpairs, SpectralError> {
    let n = lap.n();
    let an = Analysis::new(lap)?;
    let entries = an.symbolic.len_val();
    let mut slices = match params.slices {
        0 => auto_slices(n, entries, params.k),
        s => s,
    };
    if memory_estimate(n, entries, params.k, slices) > MEMORY_CHECK_MIN {
        slices = fit_memory(n, entries, params.k, slices, available_memory())?;
    }
    if slices > 1 {
        // Any failure of the slicing (a zero pivot, an inertia count the iteration cannot
        // match) falls back to the single shift, which needs no inertia.
        if let Ok(pairs) = slicing::sliced_on(&an, lap, params, slices) {
            return Ok(pairs);
        }
    }
    let (mut pairs, next) = lanczos_on(&an, lap, params, DEFAULT_BLOCK)?;
    if n >= ONE_SHIFT_PROOF_MIN_N {
        let t0 = std::time::Instant::now();
        let proof = prove_one_shift(&an, &pairs.values, next);
        pairs.stats.factor_seconds += t0.elapsed().as_secs_f64();
        if let Err(err) = proof {
            // Some eigenvalue below the returned ones was missed: the slices' exact counts
            // find every one, or the mismatch is the answer.
            return slicing::sliced_on(&an, lap, params, PROOF_FALLBACK_SLICES).map_err(|_| err);
        }
    }
    Ok(pairs)
}

/// From this many rows on, the one-shift result is proven complete by Sylvester's law of
/// inertia ([`prove_one_shift`]), as the slices' results are.
pub const ONE_SHIFT_PROOF_MIN_N: usize = super::lanczos::EARLY_EXIT_MIN_N;
/// Slices of the fallback when the one-shift proof fails.
const PROOF_FALLBACK_SLICES: usize = 2;
/// Relative width of the group of returned eigenvalues tied with the largest one.
const TIE_TOL: f64 = 1e-6;

/// Eigenvalues of A φ = λ B φ below σ: the negative pivots of the LDLᵀ of A − σB, with σ
/// nudged by a relative 1e-6 (up to twice; `up` or down, away from the returned values)
/// where a pivot is zero (σ on an eigenvalue to rounding). Returns (the σ used, the count).
fn count_below(an: &Analysis, sigma: f64, up: bool) -> Result<(f64, usize), SpectralError> {
    let mut s = sigma;
    let mut last = None;
    for _ in 0..3 {
        match ShiftInvert::ldlt(&an.symbolic, &an.pattern, s, 1) {
            Ok((_, count)) => return Ok((s, count)),
            Err(e) => last = Some(e),
        }
        let step = s.abs().max(f64::MIN_POSITIVE) * 1e-6;
        s += if up { step } else { -step };
    }
    Err(last.expect("three tries"))
}

/// Proves that the ascending `values` (each verified by its residual) are the k smallest
/// eigenvalues: the inertia of A − σ'B at σ' between λ_k and `next` (the run's estimate
/// of the next eigenvalue; λ_k·(1 + 10⁻⁶) without one) must count exactly k eigenvalues
/// below σ'. A larger count is accepted only where the count at σ_lo = (the group of
/// returned values within [`TIE_TOL`] of λ_k, less 10⁻⁶ relative) equals the returned
/// values below σ_lo: then every eigenvalue below σ_lo is returned and the extra ones tie
/// with λ_k (a multiplicity the k pairs cut) or lie above it. Anything else is
/// [`SpectralError::InertiaMismatch`]. Costs one numeric LDLᵀ (two where λ_k is tied).
pub(crate) fn prove_one_shift(
    an: &Analysis,
    values: &[f64],
    next: Option<f64>,
) -> Result<(), SpectralError> {
    let k = values.len();
    let Some(&top) = values.last() else {
        return Ok(());
    };
    let nudge = top.abs().max(f64::MIN_POSITIVE) * TIE_TOL;
    let above = match next {
        Some(next) if next > top + nudge => 0.5 * (top + next),
        _ => top + nudge,
    };
    let (upper, count) = count_below(an, above, true)?;
    if count == k {
        return Ok(());
    }
    if count > k {
        let group = values
            .iter()
            .copied()
            .find(|&v| v >= top - nudge)
            .unwrap_or(top);
        let lower = group - group.abs().max(f64::MIN_POSITIVE) * TIE_TOL;
        let (lower, below) = count_below(an, lower, false)?;
        let returned = values.iter().filter(|&&v| v < lower).count();
        if below == returned {
            return Ok(());
        }
        return Err(SpectralError::InertiaMismatch {
            lower: f64::NEG_INFINITY,
            upper: lower,
            count: below,
            found: returned,
        });
    }
    Err(SpectralError::InertiaMismatch {
        lower: f64::NEG_INFINITY,
        upper,
        count,
        found: k,
    })
}

/// Slices chosen for `slices = 0`: [`AUTO_SLICES`] when the Cholesky factor holds at most
/// [`AUTO_FILL_PER_PAIR`]·k entries per vertex, else 1. Slicing trades orthogonalisation
/// (∝ n·k², fewer for smaller bases) for more factorisations and solves (∝ the factor's
/// size). Measured (`csd bench`, one thread, eigen CPU): 5k humans (10.7 entries per
/// vertex, k = 100) 135 → 98 ms, the same at 20k (18.4) 737 → 547 ms, demo figures at 7k
/// (23.3) 221 → 199 ms, but at 30k (34.5) 1.04 → 1.30 s, 2.7k demo figures at k = 60
/// (17.1) 44.8 → 43.3 ms and 642-vertex blobs at k = 20 (22.6) 5.2 → 7.1 ms. Above
/// [`AUTO_SLICES_MAX_N`] vertices always 1: the bases' orthogonalisation no longer fits
/// in cache and each slice's extra factor and solves cost more than its smaller basis
/// saves (the human subdivided to 80k, 24.7 entries per vertex, k = 100, two threads:
/// 3 slices 5.58 s CPU and 11.8 s wall, one shift 5.05 s and 10.9 s, on a loaded machine).
pub fn auto_slices(n: usize, factor_entries: usize, k: usize) -> usize {
    if n <= AUTO_SLICES_MAX_N && (factor_entries as f64) <= AUTO_FILL_PER_PAIR * k as f64 * n as f64
    {
        AUTO_SLICES
    } else {
        1
    }
}

/// Estimates at or below this many bytes are not checked against the available memory
/// (so the small meshes of a build never read it).
pub const MEMORY_CHECK_MIN: u64 = 1 << 30;

/// Peak bytes of [`smallest_eigenpairs`] past the symbolic analysis, for n rows, a
/// Cholesky factor of `factor_entries` values and `slices` (≥ 1) slices, from the bounds
/// in its documentation: one shift holds one factor (plus its two row-major solve
/// workspaces of n·b values) and n·(k + 2m + 3b + 8) + (m + b)² values, plus the n·k
/// result; S slices hold up to 2S − 1 factors at once and their runs' workspaces for
/// ⌈(2k + 8)/S⌉ pairs each. With k = 100 and a surface mesh's factor (~50–100 values per
/// vertex) that is ~3.6 kB per vertex for one shift from 16k vertices, ~3.0 kB from 2¹⁸
/// (6.6 kB below 16k).
pub fn memory_estimate(n: usize, factor_entries: usize, k: usize, slices: usize) -> u64 {
    let values = if slices <= 1 {
        factor_entries + 2 * n * DEFAULT_BLOCK + run_memory(n, k, DEFAULT_BLOCK, false) + n * k
    } else {
        let per = slicing::max_sliced_count(k).div_ceil(slices);
        (2 * slices - 1) * factor_entries
            + slices
                * (2 * n * slicing::SLICE_BLOCK + run_memory(n, per, slicing::SLICE_BLOCK, true))
            + n * k
    };
    8 * values as u64
}

/// The slices to use within `available` bytes: `slices` if its estimate fits, else one
/// shift if that fits, else [`SpectralError::OutOfMemory`] (a refusal before any numeric
/// factorisation). `None` (unknown memory) keeps `slices`.
pub(crate) fn fit_memory(
    n: usize,
    entries: usize,
    k: usize,
    slices: usize,
    available: Option<u64>,
) -> Result<usize, SpectralError> {
    let Some(available) = available else {
        return Ok(slices);
    };
    if memory_estimate(n, entries, k, slices) <= available {
        return Ok(slices);
    }
    let one = memory_estimate(n, entries, k, 1);
    if one <= available {
        return Ok(1);
    }
    Err(SpectralError::OutOfMemory {
        n,
        k,
        factor_entries: entries,
        needed_mib: one >> 20,
        available_mib: available >> 20,
    })
}

/// Bytes this process may still allocate, as far as Linux says: the least of the
/// kernel's MemAvailable, the room left under a cgroup v2 memory.max and under the soft
/// address-space limit (`ulimit -v`). None where none can be read.
fn available_memory() -> Option<u64> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let field = |text: &str, key: &str, at: usize| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line[key.len()..].split_whitespace().nth(at)?.parse().ok()
    };
    let meminfo =
        read("/proc/meminfo").and_then(|t| field(&t, "MemAvailable:", 0).map(|k| k * 1024));
    let cgroup = match (
        read("/sys/fs/cgroup/memory.max"),
        read("/sys/fs/cgroup/memory.current"),
    ) {
        (Some(max), Some(cur)) => match (max.trim().parse::<u64>(), cur.trim().parse::<u64>()) {
            (Ok(max), Ok(cur)) => Some(max.saturating_sub(cur)),
            _ => None,
        },
        _ => None,
    };
    // The address-space limit counts what the process has mapped already.
    let mapped = read("/proc/self/status").and_then(|t| field(&t, "VmSize:", 0).map(|k| k * 1024));
    let address = read("/proc/self/limits")
        .and_then(|t| field(&t, "Max address space", 0))
        .map(|limit| limit.saturating_sub(mapped.unwrap_or(0)));
    [meminfo, cgroup, address].into_iter().flatten().min()
}

/// Most vertices for which slicing is chosen automatically.
pub const AUTO_SLICES_MAX_N: usize = 32_768;
/// Slices used when slicing is chosen automatically.
pub const AUTO_SLICES: usize = 3;
/// Factor entries per vertex and wanted pair below which slicing is chosen.
pub const AUTO_FILL_PER_PAIR: f64 = 0.25;

/// An upper bound on [`EigenStats::iterations`] (block Lanczos steps, each one block solve
/// and one orthogonalisation against at most k + m_max + b vectors) of
/// [`smallest_eigenpairs`] with `params` on an operator of n rows, whatever its spectrum:
/// the larger of the one-shift bound and the sliced bound (see [`smallest_eigenpairs`]).
/// The work of a failed slicing before the one-shift fallback is at most the sliced bound
/// more (not counted in the returned stats). 0 on the dense path.
pub fn max_block_steps(n: usize, params: &EigenParams) -> usize {
    let k = params.k;
    if k == 0 || k >= n || n < 200 || n <= 2 * k + 32 {
        return 0;
    }
    let single = run_step_bound(n, k, DEFAULT_BLOCK, false, params.max_restarts);
    let slices = match params.slices {
        0 => AUTO_SLICES,
        s => s,
    };
    let sliced = if slices > 1 {
        // Each slice holds at most max_sliced_count(k) eigenvalues (the bound is not
        // monotone in the count once n caps the basis: take the largest).
        let per_slice = (1..=slicing::max_sliced_count(k))
            .map(|c| run_step_bound(n, c, slicing::SLICE_BLOCK, true, params.max_restarts))
            .max()
            .unwrap_or(0);
        slices * per_slice
    } else {
        0
    };
    single.max(sliced)
}

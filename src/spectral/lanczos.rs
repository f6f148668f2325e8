//! The k smallest eigenpairs of the generalised problem A φ = λ B φ (PAPER.md §1) by block
//! shift-invert Lanczos with thick restarts and locking, on faer's sparse Cholesky factor of
//! K = A − σB (see [`super::factor`]).
//!
//! Working coordinates: with B diagonal, x = B^{1/2} φ turns the B-inner product into the
//! Euclidean one, and Op = K⁻¹B (B-self-adjoint) into the symmetric C = B^{1/2} K⁻¹ B^{1/2}.
//! So B-orthogonalisation of φ is plain orthogonalisation of x. The largest eigenvalues θ of
//! C give λ = σ + 1/θ; the returned λ is the Rayleigh quotient φᵀAφ / φᵀBφ of the final
//! vector, which is accurate to the square of the vector error.
//!
//! Above [`EARLY_EXIT_MIN_N`] rows a restart cycle may end before the basis is full, when
//! the Lanczos relation shows every wanted Ritz pair converged (`EarlyExit`): the
//! second cycle of a k = 100 run then takes ~12 block steps instead of 20. From
//! [`RITZ_IN_PLACE_MIN_N`] rows the kept Ritz vectors are written over the basis.
use super::factor::{ShiftInvert, ShiftedPattern};
use super::problem::{
    effective_shift, unscaled_columns, EigenParams, EigenPhases, EigenStats, Eigenpairs, SymCsc,
};
use super::tall;
use super::{dense, Laplacian, SpectralError};
use crate::linalg::matmul_row_halves;
use faer::sparse::linalg::cholesky::SymbolicCholesky;
use faer::{Accum, MatMut, MatRef, Par};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Adds the seconds since `t` to `acc` and restarts `t`.
fn lap_time(t: &mut Instant, acc: &mut f64) {
    let now = Instant::now();
    *acc += (now - *t).as_secs_f64();
    *t = now;
}

/// Active basis size m_max = BASIS_FACTOR · k (at least k + 4 blocks).
const BASIS_FACTOR: f64 = 2.5;
/// The same from [`LARGE_BASIS_MIN_N`] rows. There the basis is most of the memory and
/// its orthogonalisation streams it from DRAM on every block step, so a smaller one that
/// restarts more often costs no more block steps (44 against 43–44 on 41k–655k-vertex
/// meshes at k = 100) and less time and memory (`bench/README.md`, stop 30).
const LARGE_BASIS_FACTOR: f64 = 1.3;
/// Locked and active columns together of a one-shift run from [`LARGE_TOTAL_MIN_N`] rows,
/// as a multiple of k ([`total_columns`]). Late in a run most wanted pairs are locked and
/// the few left need less room. The basis is most of the memory at scan sizes: 150
/// columns instead of 240 at k = 100 take 537k vertices from 1.77 to 1.49 GB peak RSS, for
/// more, shorter cycles (52 block steps against 45, 10–20% more solver time; 1.4 took 58
/// steps at 164k, 1.8 and 2.0 45 against 43; bench/README.md, stop 31).
const LARGE_TOTAL_FACTOR: f64 = 1.5;
/// From this many rows on, [`LARGE_TOTAL_FACTOR`]: where the uncapped basis would pass
/// ~0.5 GB (k = 100) memory is the constraint; below it the faster, uncapped run.
pub const LARGE_TOTAL_MIN_N: usize = 1 << 18;
/// From this many rows on, [`LARGE_BASIS_FACTOR`]; below it (the per-shape path of a
/// build on the 5k–7k humans) every bit as before.
pub const LARGE_BASIS_MIN_N: usize = EARLY_EXIT_MIN_N;
/// At a thick restart, beyond the candidates, this fraction of the remaining room is kept.
const KEEP_FACTOR: f64 = 0.4;

pub(crate) const SEED: u64 = 0x5eed_0c5d;
/// A new basis vector whose norm falls below this fraction of its norm before
/// orthogonalisation is numerically in the span: it is replaced by a random direction.
const DROP_TOL: f64 = 1e-12;

fn random_fill(rng: &mut ChaCha8Rng, x: &mut [f64]) {
    for v in x.iter_mut() {
        // 53 random bits mapped to [-0.5, 0.5).
        *v = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64) - 0.5;
    }
}

/// Dot product with eight interleaved partial sums (fixed order, so deterministic): a
/// single running sum is latency-bound and cost ~5% of the solve in the in-block
/// Gram–Schmidt.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0f64; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ac
        .remainder()
        .iter()
        .zip(bc.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ac.zip(bc) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// One classical Gram–Schmidt pass as two matrix products: with Q = `q` (n×m, orthonormal
/// columns), tmp = Qᵀw, w ← w − Q·tmp, and coef[i + j·ld] += tmp[i, j] (tmp m×c
/// column-major; `tmp` holds 3·m·c values).
///
/// Both products are split at row n/2 into two halves that rayon may run on two threads:
/// Qᵀw = Q₁ᵀw₁ + Q₂ᵀw₂ (added in that order) and the two row halves of the update. The
/// split is fixed, so the arithmetic, and every bit of the result, is the same on one
/// thread or two.
#[allow(clippy::too_many_arguments)]
fn project_out(
    q: &[f64],
    m: usize,
    w: &mut [f64],
    c: usize,
    n: usize,
    coef: &mut [f64],
    ld: usize,
    tmp: &mut [f64],
) {
    if m == 0 || c == 0 {
        return;
    }
    let half = n / 2;
    let (q_top, q_bot) = MatRef::from_column_major_slice(&q[..n * m], n, m).split_at_row(half);
    {
        // (Qᵀw)ᵀ = wᵀQ: faer streams Q without packing it this way round.
        let (w_top, w_bot) = MatRef::from_column_major_slice(&w[..n * c], n, c).split_at_row(half);
        let (t, rest) = tmp[..3 * m * c].split_at_mut(m * c);
        let (t1, t2) = rest.split_at_mut(m * c);
        rayon::join(
            || gemm(t1, c, m, Accum::Replace, w_top.transpose(), q_top, 1.0),
            || gemm(t2, c, m, Accum::Replace, w_bot.transpose(), q_bot, 1.0),
        );
        for i in 0..m {
            for j in 0..c {
                t[i + j * m] = t1[j + i * c] + t2[j + i * c];
            }
        }
    }
    if n >= TALL_UPDATE_MIN_N && c <= tall::MAX_BLOCK {
        tall::subtract_basis_times(q, m, w, c, n, tmp);
    } else {
        matmul_row_halves(
            MatMut::from_column_major_slice_mut(&mut w[..n * c], n, c),
            Accum::Add,
            MatRef::from_column_major_slice(&q[..n * m], n, m),
            MatRef::from_column_major_slice(&tmp[..m * c], m, c),
            -1.0,
        );
    }
    for j in 0..c {
        for i in 0..m {
            coef[i + j * ld] += tmp[i + j * m];
        }
    }
}

/// From this many rows on, the update w ← w − Q·(Qᵀw) runs on [`tall`]'s kernel (three
/// times faer's speed there); below it (the per-shape path of a build on the 5k–7k
/// humans) on faer's product, every bit as it was.
pub const TALL_UPDATE_MIN_N: usize = EARLY_EXIT_MIN_N;

/// out (rows×cols, column-major slice) ← / += alpha·a·b, sequential.
fn gemm(
    out: &mut [f64],
    rows: usize,
    cols: usize,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(&mut out[..rows * cols], rows, cols),
        accum,
        a,
        b,
        alpha,
        Par::Seq,
    );
}

/// Block orthonormalisation with its workspace and the random stream for replacements.
struct Ortho {
    n: usize,
    coef: Vec<f64>,
    tmp: Vec<f64>,
    scratch: Vec<f64>,
    rng: ChaCha8Rng,
}

impl Ortho {
    fn new(n: usize, max_q: usize, max_c: usize, seed: u64) -> Self {
        Ortho {
            n,
            coef: vec![0.0; max_q * max_c],
            tmp: vec![0.0; 3 * max_q * max_c],
            scratch: vec![0.0; max_q],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Subtracts from `wj` its components along the columns `done` (n×j), twice, adding the
    /// coefficients to `r` if given.
    fn mgs_inside(
        &self,
        done: &[f64],
        j: usize,
        wj: &mut [f64],
        mut r: Option<&mut [f64]>,
        passes: usize,
    ) {
        let n = self.n;
        for _ in 0..passes {
            for i in 0..j {
                let qi = &done[i * n..(i + 1) * n];
                let d = dot(qi, wj);
                for (x, &y) in wj.iter_mut().zip(qi) {
                    *x -= d * y;
                }
                if let Some(r) = r.as_deref_mut() {
                    r[i] += d;
                }
            }
        }
    }

    /// Orthonormalises the n×c block `w` against the orthonormal columns `q` (n×m) and
    /// within itself, so that w_in = q·coef + w_out·r with r (c×c, column-major) upper
    /// triangular; `self.coef` (m×c) holds the coefficients afterwards.
    ///
    /// Against q: two passes as matrix products ("twice is enough"), a third (full) for any
    /// column that still lost half its norm in the second. Locked (converged) columns are
    /// in the full pass: they are eigenvectors only to the residual tolerance, so the
    /// operator regrows components along them far above rounding. Inside the block, modified Gram–Schmidt twice.
    /// A column numerically in the span (norm below DROP_TOL of its input norm) gets
    /// r_jj = 0 and is replaced by a random direction orthogonal to everything. Returns the
    /// number of replaced columns.
    ///
    /// `local`, when given, names the columns of q that hold all of w's components in exact
    /// arithmetic (for w = C·v in block Lanczos: the previous block, v's own block, and
    /// after a restart the kept Ritz vectors). The first pass then runs against those
    /// columns only and the second, full pass removes what rounding and the locked
    /// vectors' residual couplings left (small next to w, so one CGS pass suffices; the
    /// half-norm test above still catches any large remainder).
    fn block(
        &mut self,
        q: &[f64],
        m: usize,
        w: &mut [f64],
        c: usize,
        r: &mut [f64],
        local: Option<std::ops::Range<usize>>,
    ) -> usize {
        let n = self.n;
        self.coef[..m * c].fill(0.0);
        r[..c * c].fill(0.0);
        let orig: Vec<f64> = (0..c).map(|j| norm(&w[j * n..(j + 1) * n])).collect();
        match local {
            Some(range) if range.end <= m => project_out(
                &q[range.start * n..range.end * n],
                range.len(),
                w,
                c,
                n,
                &mut self.coef[range.start..],
                m,
                &mut self.tmp,
            ),
            _ => project_out(q, m, w, c, n, &mut self.coef, m, &mut self.tmp),
        }
        let after1: Vec<f64> = (0..c).map(|j| norm(&w[j * n..(j + 1) * n])).collect();
        project_out(q, m, w, c, n, &mut self.coef, m, &mut self.tmp);
        for j in 0..c {
            let nj = norm(&w[j * n..(j + 1) * n]);
            if nj < 0.5 * after1[j] && nj > DROP_TOL * orig[j] {
                project_out(
                    q,
                    m,
                    &mut w[j * n..(j + 1) * n],
                    1,
                    n,
                    &mut self.coef[j * m..(j + 1) * m],
                    m,
                    &mut self.tmp,
                );
            }
        }
        let mut replaced = 0;
        for j in 0..c {
            let (done, rest) = w.split_at_mut(j * n);
            let wj = &mut rest[..n];
            let before = norm(wj);
            self.mgs_inside(done, j, wj, Some(&mut r[j * c..j * c + c]), 2);
            let mut nj = norm(wj);
            if nj < 0.5 * before && nj > DROP_TOL * orig[j] {
                // Heavy cancellation inside the block: one more pass against q and the
                // earlier block columns restores orthogonality.
                project_out(
                    q,
                    m,
                    wj,
                    1,
                    n,
                    &mut self.coef[j * m..(j + 1) * m],
                    m,
                    &mut self.tmp,
                );
                self.mgs_inside(done, j, wj, Some(&mut r[j * c..j * c + c]), 1);
                nj = norm(wj);
            }
            if nj > DROP_TOL * orig[j] && nj > 0.0 {
                r[j + j * c] = nj;
                let s = 1.0 / nj;
                wj.iter_mut().for_each(|x| *x *= s);
                continue;
            }
            // Numerically dependent: a fresh random direction orthogonal to q and the block.
            replaced += 1;
            r[j + j * c] = 0.0;
            for _attempt in 0..8 {
                random_fill(&mut self.rng, wj);
                let start = norm(wj);
                for _ in 0..2 {
                    project_out(q, m, wj, 1, n, &mut self.scratch, m, &mut self.tmp);
                    self.mgs_inside(done, j, wj, None, 1);
                }
                let nr = norm(wj);
                if nr > 1e-3 * start {
                    let s = 1.0 / nr;
                    wj.iter_mut().for_each(|x| *x *= s);
                    break;
                }
            }
        }
        replaced
    }
}

/// Dense symmetric EVD of the projected matrix (faer, `Par::Seq`).
struct ProjectedEvd {
    values: Vec<f64>,
    /// Column-major dim×dim eigenvectors.
    vectors: Vec<f64>,
    dim: usize,
}

impl ProjectedEvd {
    /// EVD of the leading dim×dim block of `h` (column-major, leading dimension `ld`).
    fn compute(h: &[f64], ld: usize, dim: usize) -> Result<Self, SpectralError> {
        let mut a = vec![0.0f64; dim * dim];
        for j in 0..dim {
            a[j * dim..(j + 1) * dim].copy_from_slice(&h[j * ld..j * ld + dim]);
        }
        let (values, vectors) = dense::symmetric_evd(&a, dim)?;
        Ok(ProjectedEvd {
            values,
            vectors,
            dim,
        })
    }

    /// Eigenvalue indices by decreasing |θ| (ties by index): the Ritz values nearest the
    /// shift first, on either side of it (below the spectrum all θ are positive).
    fn descending(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.dim).collect();
        idx.sort_by(|&i, &j| {
            self.values[j]
                .abs()
                .total_cmp(&self.values[i].abs())
                .then(i.cmp(&j))
        });
        idx
    }
}

/// A converged pair, stored as a basis column in working coordinates x = B^{1/2} φ.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LockedPair {
    pub lambda: f64,
    pub residual: f64,
    /// The pass (fresh random start) that found it.
    round: usize,
}

/// Where a member of the new locked set comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// Already locked, at this basis column.
    Old(usize),
    /// Ritz vector j of this restart.
    New(usize),
}

/// True if the sorted-by-value `values` contain a group of at least `b` numerically equal
/// eigenvalues: a block Krylov space holds at most b vectors of one eigenspace, so such a
/// group may be missing copies.
fn has_large_cluster(values: &[f64], b: usize, scale: f64) -> bool {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mut run = 1usize;
    for w in v.windows(2) {
        let close = (w[1] - w[0]).abs() <= 1e-8 * w[0].abs().max(w[1].abs()) + 1e-10 * scale;
        run = if close { run + 1 } else { 1 };
        if run >= b {
            return true;
        }
    }
    !v.is_empty() && b <= 1
}

/// Shift-invert block Lanczos with block width `block` from one shift below the spectrum.
/// See [`smallest_eigenpairs`]; this entry point skips the dense path and the spectrum
/// slicing, except for problems too small to hold the basis (tests compare paths with it).
#[cfg(test)]
pub(crate) fn lanczos_eigenpairs(
    lap: &Laplacian,
    params: &EigenParams,
    block: usize,
) -> Result<Eigenpairs, SpectralError> {
    let n = super::problem::check_laplacian(lap)?;
    params.validate(n)?;
    // The basis (k locked + m_max active + one pending block) must fit in n dimensions.
    if n < 2 * params.k + 4 {
        return dense::dense_eigenpairs(lap, params.k);
    }
    lanczos_on(&Analysis::new(lap)?, lap, params, block).map(|(pairs, _)| pairs)
}

/// The sparse analysis every shift of one Laplacian shares: the stiffness view, the
/// pattern of K = A − σB and its symbolic Cholesky (fill-reducing ordering included).
pub(crate) struct Analysis<'a> {
    pub a: SymCsc<'a>,
    pub pattern: ShiftedPattern<'a>,
    pub symbolic: SymbolicCholesky<usize>,
    /// Wall time of the analysis (part of `factor_seconds`).
    pub seconds: f64,
}

impl<'a> Analysis<'a> {
    pub fn supernodal(&self) -> bool {
        matches!(
            self.symbolic.raw(),
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(_)
        )
    }

    pub fn new(lap: &'a Laplacian) -> Result<Self, SpectralError> {
        let t0 = Instant::now();
        let a = SymCsc::new(lap);
        let pattern = ShiftedPattern::new(&a, &lap.mass);
        let symbolic = pattern.symbolic()?;
        Ok(Analysis {
            a,
            pattern,
            symbolic,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

/// One shift below the spectrum on a shared analysis (n ≥ 2k + 4, parameters valid): the
/// pairs and the run's estimate of the next eigenvalue above them ([`Run::next`]).
pub(super) fn lanczos_on(
    an: &Analysis,
    lap: &Laplacian,
    params: &EigenParams,
    block: usize,
) -> Result<(Eigenpairs, Option<f64>), SpectralError> {
    let n = lap.n();
    let k = params.k;
    let a = &an.a;
    let norm_a = a.norm1();
    let mass = &lap.mass;

    let t0 = Instant::now();
    let shift = effective_shift(params.shift, mass);
    let mut op = ShiftInvert::llt(&an.symbolic, &an.pattern, shift, block.max(1))?;
    let factor_seconds = an.seconds + t0.elapsed().as_secs_f64();
    let target = Target {
        count: k,
        lower: shift,
        upper: f64::INFINITY,
        exact: false,
    };
    let run = lanczos_run(a, mass, norm_a, &mut op, target, params, block, SEED)?;
    // The factor is not needed past the run: freed before the result is assembled.
    let sqrt_mass = std::mem::take(&mut op.sqrt_mass);
    drop(op);
    let pairs = finish(
        run.x,
        n,
        k,
        &run.locked,
        &sqrt_mass,
        EigenStats {
            iterations: run.iterations,
            operator_applications: run.applications,
            max_residual: 0.0,
            factor_seconds,
            slices: 1,
            phases: EigenPhases {
                factor_values: an.symbolic.len_val(),
                supernodal: an.supernodal(),
                ..run.phases
            },
        },
    );
    Ok((pairs, run.next))
}

/// What one Lanczos run looks for: the `count` eigenvalues nearest the operator's shift
/// in [`lower`, `upper`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Target {
    pub count: usize,
    pub lower: f64,
    /// Only λ < `upper` are wanted (∞: no bound).
    pub upper: f64,
    /// `count` is exact (an inertia count of [lower, upper)): the run stops when it is
    /// reached and starts fresh deflated rounds until then. Otherwise `count` is a request
    /// and repeated eigenvalues are detected by the cluster test.
    pub exact: bool,
}

/// The converged pairs of one run: `x` holds them as columns in working coordinates
/// x = B^{1/2} φ (n × locked.len()).
pub(crate) struct Run {
    pub locked: Vec<LockedPair>,
    pub x: Vec<f64>,
    pub iterations: usize,
    pub applications: usize,
    pub phases: EigenPhases,
    /// The smallest Ritz value of the last Rayleigh–Ritz above the largest locked λ that
    /// was not locked (an estimate of the next eigenvalue; None if there is none).
    pub next: Option<f64>,
}

/// Fresh deflated rounds allowed in a row that lock nothing before an exact-count run
/// gives up (the count then disagrees with what the Krylov spaces find).
const MAX_EMPTY_ROUNDS: usize = 3;

/// Last round index of a request run (not an exact count) for k pairs with block width b:
/// ⌈k/b⌉ + 2. A round that goes on found ≥ b copies of one eigenvalue, and no eigenvalue
/// needs more than k copies, so ⌈k/b⌉ fresh rounds after round 0 find every copy the k
/// smallest pairs hold (two more for slack). Past it, the locked pairs (each verified by
/// its residual) are returned: further rounds could only swap copies of an eigenvalue
/// whose multiplicity exceeds what the k pairs hold, e.g. the null space of a mesh of
/// many identical pieces.
fn max_request_rounds(k: usize, b: usize) -> usize {
    k.div_ceil(b.max(1)) + 2
}

/// Block width and active basis size (b, m_max) of a Lanczos run for `count` pairs with
/// block width `block` on n rows (n ≥ 2·count + 4).
fn run_shape(n: usize, count: usize, block: usize) -> (usize, usize) {
    let b = block.clamp(1, ((n - 2 * count - 2) / 2).max(1));
    let factor = if n >= LARGE_BASIS_MIN_N {
        LARGE_BASIS_FACTOR
    } else {
        BASIS_FACTOR
    };
    let m_max = ((factor * count as f64) as usize)
        .max(count + 4 * b)
        .min(n - count - b)
        .max(count + b);
    (b, m_max)
}

/// Locked plus active columns of a [`lanczos_run`] (the pending block comes on top): k +
/// m_max, or from [`LARGE_TOTAL_MIN_N`] rows for a run that is not an exact count
/// max(⌊[`LARGE_TOTAL_FACTOR`]·k⌋, k + 4b, m_max), capped at k + m_max: there the active
/// part shrinks as pairs lock, to m_max − (locked beyond the total − m_max).
fn total_columns(n: usize, count: usize, b: usize, m_max: usize, exact: bool) -> usize {
    let full = count + m_max;
    if n < LARGE_TOTAL_MIN_N || exact {
        return full;
    }
    ((LARGE_TOTAL_FACTOR * count as f64) as usize)
        .max(count + 4 * b)
        .max(m_max)
        .min(full)
}

/// Values (f64) one [`lanczos_run`] for `count` pairs holds besides its factor (basis,
/// Ritz vectors, blocks, residual checks and the projected matrix; see
/// [`smallest_eigenpairs`]): below [`RITZ_IN_PLACE_MIN_N`] rows n·(count + 2m + 3b + 8) +
/// (m + b)² (an n × m buffer of Ritz vectors); from it n·(t + 3b + 10) + (m + b)² with t
/// the [`total_columns`] (k + m for an exact count; the Ritz vectors written over the
/// basis, [`ritz_in_place`]).
pub(super) fn run_memory(n: usize, count: usize, block: usize, exact: bool) -> usize {
    if n < 2 * count + 4 {
        return 0;
    }
    let (b, m_max) = run_shape(n, count, block);
    let columns = if n >= RITZ_IN_PLACE_MIN_N {
        total_columns(n, count, b, m_max, exact) + 3 * b + 10
    } else {
        count + 2 * m_max + 3 * b + 8
    };
    n * columns + (m_max + b) * (m_max + b)
}

/// The most block steps one [`lanczos_run`] for `count` pairs can take (see
/// [`smallest_eigenpairs`] for the derivation): (max_restarts + R) · ⌊m_max/b⌋ with R the
/// number of rounds allowed, ⌈count/b⌉ + 3 for a request and
/// (count + 1)·(MAX_EMPTY_ROUNDS + 1) for an exact count.
pub(super) fn run_step_bound(
    n: usize,
    count: usize,
    block: usize,
    exact: bool,
    max_restarts: usize,
) -> usize {
    if n < 2 * count + 4 {
        return 0;
    }
    let (b, m_max) = run_shape(n, count, block);
    let rounds = if exact {
        (count + 1) * (MAX_EMPTY_ROUNDS + 1)
    } else {
        max_request_rounds(count, b) + 1
    };
    (max_restarts + rounds) * (m_max / b)
}

/// The thick-restart block Lanczos iteration on one factorised operator.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lanczos_run(
    a: &SymCsc,
    mass: &[f64],
    norm_a: f64,
    op: &mut ShiftInvert,
    target: Target,
    params: &EigenParams,
    block: usize,
    seed: u64,
) -> Result<Run, SpectralError> {
    let n = a.n;
    let k = target.count;
    let shift = op.shift;
    if n < 2 * k + 4 {
        return Err(SpectralError::TooManyEigenpairs { k, n });
    }
    let (b, m_max) = run_shape(n, k, block);
    let ld = m_max + b;
    let total = total_columns(n, k, b, m_max, target.exact);
    // The active part's limit with nl locked columns: the total stays within `total`.
    let m_lim = |nl: usize| m_max.min(total - nl);
    let cap = total + b;
    let mut v = vec![0.0f64; n * cap];
    let mut h = vec![0.0f64; ld * ld];
    let mut wbuf = vec![0.0f64; n * b];
    // From RITZ_IN_PLACE_MIN_N rows the kept Ritz vectors are written over the basis
    // itself: no buffer for them.
    let in_place = n >= RITZ_IN_PLACE_MIN_N;
    let mut xbuf = vec![0.0f64; if in_place { 0 } else { n * m_max }];
    // One column for the early test's products and one that breaks cycles when the
    // in-place Ritz vectors move to their columns.
    let mut column = vec![0.0f64; n];
    let mut spare = vec![0.0f64; if in_place { n } else { 0 }];
    let mut pending = vec![0.0f64; n * b];
    let mut rblk = vec![0.0f64; b * b];
    let mut ortho = Ortho::new(n, cap, b, seed);
    let mut locked: Vec<LockedPair> = Vec::new();
    let mut round = 0usize;
    let mut iterations = 0usize;
    let mut applications = 0usize;
    let mut checker = PairCheck::new(n);
    let mut phases = EigenPhases::default();
    let mut clock = Instant::now();

    let fresh_start = |v: &mut [f64], nl: usize, ortho: &mut Ortho, rblk: &mut [f64]| {
        let (prev, rest) = v.split_at_mut(nl * n);
        let blk = &mut rest[..b * n];
        random_fill(&mut ortho.rng, blk);
        ortho.block(prev, nl, blk, b, rblk, None);
    };
    fresh_start(&mut v, 0, &mut ortho, &mut rblk);
    lap_time(&mut clock, &mut phases.orthogonalise);
    let mut ma = 0usize; // complete active columns; the pending block follows them
    let mut arrow_end = 0usize; // active columns kept at the last restart (0 at a fresh start)
    let mut cycle = 0usize;
    let mut empty_rounds = 0usize;
    let mut early = EarlyExit::new(n, k, target.exact);

    loop {
        let nl = locked.len();
        early.new_cycle();
        clock = Instant::now();
        // This cycle's active limit (below m_max once the total binds): the expansion, the
        // early test and the restart's `keep` below all use it.
        let m_max = m_lim(nl);
        // Expand: apply C to the pending block, orthogonalise, append the next block.
        while ma + b <= m_max {
            let p0 = (nl + ma) * n;
            op.apply(&v[p0..p0 + b * n], &mut wbuf, b);
            lap_time(&mut clock, &mut phases.solve);
            iterations += 1;
            applications += b;
            let mq = nl + ma + b;
            // Exact-arithmetic support of C·v: the arrowhead (kept Ritz vectors) for the
            // first block of a cycle, else the previous block; plus v's own block.
            let local = if ma == arrow_end {
                nl..mq
            } else {
                nl + ma - b..mq
            };
            ortho.block(&v[..mq * n], mq, &mut wbuf, b, &mut rblk, Some(local));
            lap_time(&mut clock, &mut phases.orthogonalise);
            let coef = &ortho.coef;
            for jj in 0..b {
                let col = ma + jj;
                for i in 0..ma {
                    let val = coef[nl + i + jj * mq];
                    h[i + col * ld] = val;
                    h[col + i * ld] = val;
                }
                for ii in 0..b {
                    h[ma + ii + col * ld] =
                        0.5 * (coef[nl + ma + ii + jj * mq] + coef[nl + ma + jj + ii * mq]);
                }
                for ii in 0..b {
                    let val = rblk[ii + jj * b];
                    h[ma + b + ii + col * ld] = val;
                    h[col + (ma + b + ii) * ld] = val;
                }
            }
            let dst = (nl + ma + b) * n;
            v[dst..dst + b * n].copy_from_slice(&wbuf);
            ma += b;
            lap_time(&mut clock, &mut phases.orthogonalise);
            if early.armed(round, nl, ma, m_max, b)
                && early.converged(
                    a,
                    mass,
                    &op.sqrt_mass,
                    shift,
                    norm_a,
                    params.tol,
                    (&h, ld, ma, b),
                    &v[(nl + ma) * n..(nl + ma + b) * n],
                    k - nl,
                    (&mut wbuf, &mut column),
                )?
            {
                early.taken = true;
                phases.early_exits += 1;
            }
            lap_time(&mut clock, &mut phases.projected_evd);
            if early.taken {
                break;
            }
        }
        phases.cycles += 1;

        // Rayleigh–Ritz on the complete active part, Ritz values descending.
        let evd = ProjectedEvd::compute(&h, ld, ma)?;
        lap_time(&mut clock, &mut phases.projected_evd);
        let order = evd.descending();
        let theta: Vec<f64> = order.iter().map(|&i| evd.values[i]).collect();
        // Coupling of the pending block to the last complete block (C V = V H + P R_last Eᵀ).
        let mut rlast = vec![0.0f64; b * b];
        for q in 0..b {
            for p in 0..b {
                rlast[p + q * b] = h[(ma + p) + (ma - b + q) * ld];
            }
        }
        // Wanted: λ in [shift, lambda_cut). An exact-count run wants its whole interval in
        // every round; otherwise round 0 takes the best pairs and later rounds only what
        // lies below the largest locked λ (copies of a cluster the block missed).
        let lambda_cut = if target.exact {
            target.upper
        } else if round == 0 {
            f64::INFINITY
        } else {
            locked
                .iter()
                .map(|p| p.lambda)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        // Candidates: round 0 the k − nl best Ritz pairs; later rounds those above the cut
        // plus the first one below it (whose convergence ends the round).
        let ncand = if round == 0 {
            (k - nl).min(ma)
        } else {
            let above = theta
                .iter()
                .filter(|&&t| {
                    let lambda = shift + 1.0 / t;
                    lambda >= target.lower && lambda < lambda_cut
                })
                .count();
            (above + 1).min(ma)
        };
        let extra = b.max(((m_max - b).saturating_sub(ncand) as f64 * KEEP_FACTOR) as usize);
        let keep = (ncand + extra).min(m_max - b).max(ncand).min(ma);

        // Ritz vectors X = V_active · Y[:, order[..keep]].
        let mut ysel = vec![0.0f64; ma * keep];
        for (c, &i) in order[..keep].iter().enumerate() {
            ysel[c * ma..(c + 1) * ma].copy_from_slice(&evd.vectors[i * ma..(i + 1) * ma]);
        }
        // Below RITZ_IN_PLACE_MIN_N rows the candidates first, into a buffer, and the other
        // kept vectors only if the iteration goes on; from it all kept vectors at once,
        // over the active basis (its first `keep` columns).
        let nc = ncand.min(keep);
        if in_place {
            ritz_in_place(&mut v, n, nl, ma, &ysel, 0..keep, nl);
        } else {
            ritz_vectors(&v[nl * n..(nl + ma) * n], n, ma, &ysel, 0..nc, &mut xbuf);
        }
        lap_time(&mut clock, &mut phases.ritz_vectors);
        let x: &[f64] = if in_place {
            &v[nl * n..(nl + keep) * n]
        } else {
            &xbuf[..n * nc]
        };

        // Explicit residual test of the candidates.
        let mut fresh: Vec<(usize, LockedPair)> = Vec::new();
        let mut first_unconverged: Option<f64> = None;
        let mut round_over = false;
        let mut all_before_locked = true;
        let mut consecutive_failures = 0usize;
        let ncheck = ncand.min(keep);
        let mut checked: Vec<(f64, f64)> = Vec::with_capacity(ncheck);
        for j in 0..ncheck {
            if j == checked.len() {
                // The next few candidates at once: one pass over A for all of them.
                let c = (ncheck - j).min(CHECK_BLOCK);
                let cols = &x[j * n..(j + c) * n];
                if c == CHECK_BLOCK {
                    checker.pairs::<CHECK_BLOCK>(
                        a,
                        mass,
                        &op.sqrt_mass,
                        norm_a,
                        cols,
                        &mut checked,
                    );
                } else {
                    for q in 0..c {
                        let col = &cols[q * n..(q + 1) * n];
                        checker.pairs::<1>(a, mass, &op.sqrt_mass, norm_a, col, &mut checked);
                    }
                }
            }
            let (lambda, residual) = checked[j];
            let converged = residual <= params.tol;
            let wanted =
                (round == 0 && !target.exact) || (lambda >= target.lower && lambda < lambda_cut);
            if converged && wanted {
                fresh.push((
                    j,
                    LockedPair {
                        lambda,
                        residual,
                        round,
                    },
                ));
                consecutive_failures = 0;
                continue;
            }
            if converged && all_before_locked {
                round_over = true;
            }
            all_before_locked = false;
            if !converged {
                if first_unconverged.is_none() {
                    first_unconverged = Some(residual);
                }
                // Ritz pairs converge roughly in order of θ: after two blocks' worth of
                // failures in a row, the rest of this restart's candidates will fail too.
                consecutive_failures += 1;
                if round == 0 && consecutive_failures >= 2 * b {
                    break;
                }
            }
        }

        lap_time(&mut clock, &mut phases.residual_check);

        // The new locked set; beyond k (later rounds) only the k smallest λ stay.
        let mut members: Vec<(Source, LockedPair)> = locked
            .iter()
            .enumerate()
            .map(|(c, p)| (Source::Old(c), *p))
            .chain(fresh.iter().map(|&(j, p)| (Source::New(j), p)))
            .collect();
        if members.len() > k && target.exact {
            return Err(SpectralError::InertiaMismatch {
                lower: target.lower,
                upper: target.upper,
                count: k,
                found: members.len(),
            });
        }
        if members.len() > k {
            let mut idx: Vec<usize> = (0..members.len()).collect();
            idx.sort_by(|&i, &j| {
                members[i]
                    .1
                    .lambda
                    .total_cmp(&members[j].1.lambda)
                    .then(i.cmp(&j))
            });
            let mut retain = vec![false; members.len()];
            for &i in &idx[..k] {
                retain[i] = true;
            }
            members = members
                .into_iter()
                .zip(retain)
                .filter_map(|(m, r)| r.then_some(m))
                .collect();
        }
        if round == 0 && members.len() >= k {
            round_over = true;
        }
        if early.taken && members.len() < k {
            // The estimate promised more than the explicit test found: full cycles from
            // here on, so a misleading estimate costs one restart at most.
            early.enabled = false;
        }
        early.taken = false;
        let mut done = false;
        let mut new_round = false;
        if target.exact {
            if members.len() >= k {
                done = true;
            } else if round_over {
                let found_now = members.iter().any(|(_, p)| p.round == round);
                empty_rounds = if found_now { 0 } else { empty_rounds + 1 };
                if empty_rounds > MAX_EMPTY_ROUNDS {
                    return Err(SpectralError::InertiaMismatch {
                        lower: target.lower,
                        upper: target.upper,
                        count: k,
                        found: members.len(),
                    });
                }
                new_round = true;
            }
        } else if round_over {
            let found: Vec<f64> = members
                .iter()
                .filter(|(_, p)| p.round == round)
                .map(|(_, p)| p.lambda)
                .collect();
            let scale = members
                .iter()
                .map(|(_, p)| p.lambda.abs())
                .fold(0.0, f64::max);
            if round > 0 && found.is_empty() {
                done = true;
            } else if round < max_request_rounds(k, b) && has_large_cluster(&found, b, scale) {
                new_round = true;
            } else {
                done = true;
            }
        }
        if !done && !new_round && cycle >= params.max_restarts {
            return Err(SpectralError::NoConvergence {
                restarts: params.max_restarts,
                pair: members.len(),
                residual: first_unconverged.unwrap_or(f64::NAN),
                tol: params.tol,
            });
        }
        cycle += 1;
        let goes_on = !done && !new_round;
        if goes_on && !in_place {
            clock = Instant::now();
            ritz_vectors(&v[nl * n..(nl + ma) * n], n, ma, &ysel, nc..keep, &mut xbuf);
            lap_time(&mut clock, &mut phases.ritz_vectors);
        }

        // Rewrite the basis: locked (old compacted, then new), kept Ritz vectors, pending.
        pending.copy_from_slice(&v[(nl + ma) * n..(nl + ma + b) * n]);
        let mut col = 0usize;
        locked.clear();
        for (src, p) in &members {
            if let Source::Old(c) = *src {
                if c != col {
                    v.copy_within(c * n..(c + 1) * n, col * n);
                }
                locked.push(*p);
                col += 1;
            }
        }
        let nl_new = col
            + members
                .iter()
                .filter(|(src, _)| matches!(src, Source::New(_)))
                .count();
        // Kept active: the first `keep` Ritz vectors that were not locked, in order.
        let is_fresh: Vec<bool> = {
            let mut f = vec![false; keep];
            for &(j, _) in &fresh {
                f[j] = true;
            }
            f
        };
        let kept: Vec<usize> = (0..keep).filter(|&j| !is_fresh[j]).collect();
        if in_place {
            // Ritz vector j is column nl + j: the new locked pairs and (if the iteration
            // goes on) the kept vectors move to their columns.
            let mut moves: Vec<(usize, usize)> = Vec::with_capacity(keep);
            for (src, p) in &members {
                if let Source::New(j) = *src {
                    moves.push((nl + j, col));
                    locked.push(*p);
                    col += 1;
                }
            }
            if goes_on {
                moves.extend(kept.iter().enumerate().map(|(c, &j)| (nl + j, nl_new + c)));
            }
            move_columns(&mut v, n, &moves, &mut spare);
        } else {
            let x = &xbuf[..n * keep];
            for (src, p) in &members {
                if let Source::New(j) = *src {
                    v[col * n..(col + 1) * n].copy_from_slice(&x[j * n..(j + 1) * n]);
                    locked.push(*p);
                    col += 1;
                }
            }
        }
        debug_assert_eq!(col, nl_new);

        if done {
            v.truncate(nl_new * n);
            let top = locked
                .iter()
                .map(|p| p.lambda)
                .fold(f64::NEG_INFINITY, f64::max);
            let mut taken = vec![false; ma];
            for (src, _) in &members {
                if let Source::New(j) = *src {
                    taken[j] = true;
                }
            }
            let next = (0..ma)
                .filter(|&j| !taken[j] && theta[j] > 0.0)
                .map(|j| shift + 1.0 / theta[j])
                .filter(|&l| l > top)
                .reduce(f64::min);
            return Ok(Run {
                locked,
                x: v,
                iterations,
                applications,
                phases,
                next,
            });
        }
        h.fill(0.0);
        if new_round {
            round += 1;
            clock = Instant::now();
            fresh_start(&mut v, nl_new, &mut ortho, &mut rblk);
            lap_time(&mut clock, &mut phases.orthogonalise);
            ma = 0;
            arrow_end = 0;
            continue;
        }

        // Thick restart: the kept Ritz vectors stay active, H = diag(θ) plus the pending
        // block's coupling S = R_last · Y_last.
        let nk = kept.len();
        if !in_place {
            for (c, &j) in kept.iter().enumerate() {
                let dst = (nl_new + c) * n;
                v[dst..dst + n].copy_from_slice(&xbuf[j * n..(j + 1) * n]);
            }
        }
        let pdst = (nl_new + nk) * n;
        v[pdst..pdst + b * n].copy_from_slice(&pending);
        for (c, &j) in kept.iter().enumerate() {
            h[c + c * ld] = theta[j];
            let y = &evd.vectors[order[j] * ma..(order[j] + 1) * ma];
            for p in 0..b {
                let s: f64 = (0..b).map(|q| rlast[p + q * b] * y[ma - b + q]).sum();
                h[nk + p + c * ld] = s;
                h[c + (nk + p) * ld] = s;
            }
        }
        ma = nk;
        arrow_end = nk;
    }
}

/// From this many rows on, a one-shift run checks after every block step (once the
/// active basis holds [`EARLY_MIN_FACTOR`] times the missing pairs) whether all wanted Ritz
/// pairs already meet the tolerance, and if so ends the cycle there instead of filling the
/// basis to m_max. Below it (the per-shape path of a build on the 5k–7k humans) cycles
/// always run to the full basis, bit for bit as before.
pub const EARLY_EXIT_MIN_N: usize = 16_384;
/// Active basis, in multiples of the pairs still missing, before the early test starts.
const EARLY_MIN_FACTOR: f64 = 1.5;
/// The estimate must be below this fraction of the tolerance (it uses λ = σ + 1/θ, the
/// explicit test the Rayleigh quotient).
const EARLY_SAFETY: f64 = 0.5;

/// The early convergence test of a one-shift run (see [`EARLY_EXIT_MIN_N`]).
///
/// With V the active basis, H = VᵀCV and P the pending block, the block Lanczos relation
/// C V = V H + P R Eᵀ (R the last coupling, E the last b columns of the identity) gives, for
/// a Ritz pair H y = θ y, x = V y: C x − θ x = P s with s = R·(last b entries of y). With
/// φ = B^{-1/2} x and K = A − σB this is exactly (A − λ̃B) φ = −(1/θ)·K B^{-1/2} P s,
/// λ̃ = σ + 1/θ, so every Ritz pair's residual follows from U = K B^{-1/2} P (b sparse
/// products) and the b×b Gram matrix G = UᵀU: ‖(A − λ̃B)φ‖ = √(sᵀGs)/|θ|, with ‖φ‖_B = 1.
/// The cost per test is one dense EVD of H and O(nnz(A)·b + n·b²); the explicit test of
/// the Ritz vectors still decides what is locked.
struct EarlyExit {
    enabled: bool,
    /// The current cycle ended early (cleared after its residual test).
    taken: bool,
    k: usize,
    /// This cycle's last test: active columns and the worst estimate / tol.
    last: Option<(usize, f64)>,
    /// No test before the active basis holds this many columns.
    next_ma: usize,
}

impl EarlyExit {
    fn new(n: usize, k: usize, exact: bool) -> Self {
        let forced = EARLY_EXIT_OVERRIDE.with(|c| c.get());
        let on = match forced {
            Some(on) => on,
            None => n >= EARLY_EXIT_MIN_N,
        };
        EarlyExit {
            enabled: on && !exact,
            taken: false,
            k,
            last: None,
            next_ma: 0,
        }
    }

    fn new_cycle(&mut self) {
        self.last = None;
        self.next_ma = 0;
    }

    /// Whether to test after the step that made `ma` active columns.
    fn armed(&self, round: usize, nl: usize, ma: usize, m_max: usize, b: usize) -> bool {
        let missing = self.k.saturating_sub(nl);
        self.enabled
            && round == 0
            && missing > 0
            && ma + b <= m_max
            && ma >= self.next_ma
            && ma as f64 >= EARLY_MIN_FACTOR * missing as f64
            && ma >= missing + b
    }

    /// Schedules the next test from the worst ratio estimate/tol `worst` at `ma` columns:
    /// residuals fall about geometrically per step, so with the rate seen since this
    /// cycle's previous test the next one comes at ~70% of the predicted steps (two
    /// steps on when no rate is known yet).
    fn schedule(&mut self, ma: usize, b: usize, worst: f64) {
        let steps = match self.last {
            Some((ma0, w0)) if worst < w0 && ma > ma0 && worst.is_finite() => {
                let per_step = (worst / w0).ln() / ((ma - ma0) / b) as f64;
                let need = (EARLY_SAFETY / worst).ln() / per_step;
                ((0.7 * need) as usize).clamp(1, 64)
            }
            _ => 2,
        };
        self.last = Some((ma, worst));
        self.next_ma = ma + steps * b;
    }

    /// True if the `want` Ritz pairs of largest |θ| all have an estimated scaled residual
    /// below EARLY_SAFETY·tol. `proj` is (H, its leading dimension, ma, b); `pending` the
    /// n×b pending block; `work` an n×b and an n scratch.
    #[allow(clippy::too_many_arguments)]
    fn converged(
        &mut self,
        a: &SymCsc,
        mass: &[f64],
        sqrt_mass: &[f64],
        shift: f64,
        norm_a: f64,
        tol: f64,
        proj: (&[f64], usize, usize, usize),
        pending: &[f64],
        want: usize,
        work: (&mut [f64], &mut [f64]),
    ) -> Result<bool, SpectralError> {
        let (h, ld, ma, b) = proj;
        let n = a.n;
        let evd = ProjectedEvd::compute(h, ld, ma)?;
        let order = evd.descending();
        let (u, phi) = work;
        for p in 0..b {
            let col = &pending[p * n..(p + 1) * n];
            for ((f, &x), &w) in phi.iter_mut().zip(col).zip(sqrt_mass) {
                *f = x / w;
            }
            let up = &mut u[p * n..(p + 1) * n];
            a.mul(phi, up);
            for ((y, &f), &m) in up.iter_mut().zip(phi.iter()).zip(mass) {
                *y -= shift * m * f;
            }
        }
        let mut g = vec![0.0f64; b * b];
        for p in 0..b {
            for q in 0..=p {
                let d = dot(&u[p * n..(p + 1) * n], &u[q * n..(q + 1) * n]);
                g[p + q * b] = d;
                g[q + p * b] = d;
            }
        }
        let mut s = vec![0.0f64; b];
        let mut worst = 0.0f64;
        for &i in order.iter().take(want.min(ma)) {
            let theta = evd.values[i];
            if theta == 0.0 {
                worst = f64::INFINITY;
                break;
            }
            let y = &evd.vectors[i * ma..(i + 1) * ma];
            for (p, sp) in s.iter_mut().enumerate() {
                *sp = (0..b)
                    .map(|q| h[(ma + p) + (ma - b + q) * ld] * y[ma - b + q])
                    .sum();
            }
            let mut sgs = 0.0;
            for p in 0..b {
                for q in 0..b {
                    sgs += s[p] * g[p + q * b] * s[q];
                }
            }
            let lambda = shift + 1.0 / theta;
            let est = sgs.max(0.0).sqrt() / (theta.abs() * (lambda.abs() + norm_a));
            if est.is_nan() {
                worst = f64::INFINITY;
                break;
            }
            worst = worst.max(est / tol);
        }
        if worst <= EARLY_SAFETY {
            return Ok(true);
        }
        self.schedule(ma, b, worst);
        Ok(false)
    }
}

thread_local! {
    /// Tests force the early test on (or off) whatever n is.
    static EARLY_EXIT_OVERRIDE: std::cell::Cell<Option<bool>> = const { std::cell::Cell::new(None) };
}

/// Runs `f` with the early convergence test forced on or off (tests only: the solver
/// path then does not depend on n).
#[cfg(test)]
pub(crate) fn with_early_exit<R>(on: bool, f: impl FnOnce() -> R) -> R {
    EARLY_EXIT_OVERRIDE.with(|c| c.set(Some(on)));
    let r = f();
    EARLY_EXIT_OVERRIDE.with(|c| c.set(None));
    r
}

/// Candidates whose residual is tested together (one pass over A for all of them; a
/// restart's tests stop at the first run of failures, so wider batches waste work).
pub(crate) const CHECK_BLOCK: usize = 4;

/// Rayleigh quotients and scaled residuals of several vectors with one pass over A, on
/// row-major copies. Each column's sums run in the same order as [`SymCsc::mul`],
/// [`rayleigh_quotient`] and [`scaled_residual`], so the figures are those of one vector
/// at a time, bit for bit.
pub(crate) struct PairCheck {
    phi: Vec<f64>,
    aphi: Vec<f64>,
}

impl PairCheck {
    pub(crate) fn new(n: usize) -> Self {
        PairCheck {
            phi: vec![0.0; n * CHECK_BLOCK],
            aphi: vec![0.0; n * CHECK_BLOCK],
        }
    }

    /// Appends (λ, scaled residual) of φ = B^{-1/2} x for the C columns of `x` (n×C,
    /// column-major, working coordinates) to `out`.
    pub(crate) fn pairs<const C: usize>(
        &mut self,
        a: &SymCsc,
        mass: &[f64],
        sqrt_mass: &[f64],
        norm_a: f64,
        x: &[f64],
        out: &mut Vec<(f64, f64)>,
    ) {
        let n = a.n;
        let (phi, _) = self.phi[..n * C].as_chunks_mut::<C>();
        let (aphi, _) = self.aphi[..n * C].as_chunks_mut::<C>();
        for (i, (p, &w)) in phi.iter_mut().zip(sqrt_mass).enumerate() {
            for (t, v) in p.iter_mut().enumerate() {
                *v = x[t * n + i] / w;
            }
        }
        for (i, y) in aphi.iter_mut().enumerate() {
            let (lo, hi) = (a.colptr[i], a.colptr[i + 1]);
            // -0.0 is the neutral element `Sum` for f64 starts from.
            let mut acc = [-0.0f64; C];
            for (&r, &v) in a.rowidx[lo..hi].iter().zip(&a.vals[lo..hi]) {
                let xr = &phi[r];
                for t in 0..C {
                    acc[t] += v * xr[t];
                }
            }
            *y = acc;
        }
        let (mut num, mut den) = ([0.0f64; C], [0.0f64; C]);
        for ((ap, p), &m) in aphi.iter().zip(phi.iter()).zip(mass) {
            for t in 0..C {
                num[t] += p[t] * ap[t];
                den[t] += m * p[t] * p[t];
            }
        }
        let lambda: [f64; C] = std::array::from_fn(|t| num[t] / den[t]);
        let (mut r2, mut b2) = ([0.0f64; C], [0.0f64; C]);
        for ((ap, p), &m) in aphi.iter().zip(phi.iter()).zip(mass) {
            for t in 0..C {
                let r = ap[t] - lambda[t] * m * p[t];
                r2[t] += r * r;
                b2[t] += m * p[t] * p[t];
            }
        }
        for t in 0..C {
            let res = r2[t].sqrt() / ((lambda[t].abs() + norm_a) * b2[t].sqrt());
            out.push((lambda[t], res));
        }
    }
}

/// Columns `cols` of X = V·Y into the same columns of `x` (n×·, column-major), with V
/// n×ma and Y ma×· column-major, in two row halves ([`matmul_row_halves`]).
fn ritz_vectors(
    v: &[f64],
    n: usize,
    ma: usize,
    y: &[f64],
    cols: std::ops::Range<usize>,
    x: &mut [f64],
) {
    if cols.is_empty() {
        return;
    }
    let c = cols.len();
    matmul_row_halves(
        MatMut::from_column_major_slice_mut(&mut x[cols.start * n..cols.end * n], n, c),
        Accum::Replace,
        MatRef::from_column_major_slice(&v[..n * ma], n, ma),
        MatRef::from_column_major_slice(&y[cols.start * ma..cols.end * ma], ma, c),
        1.0,
    );
}

/// From this many rows on, a restart writes the kept Ritz vectors over the basis
/// ([`ritz_in_place`], then [`move_columns`]) instead of into an n × m_max buffer; all of
/// them at once, so the last cycle also computes the kept vectors it does not need. Below
/// it (the per-shape path of a build on the 5k–7k humans) every bit stays as it was.
pub const RITZ_IN_PLACE_MIN_N: usize = 16_384;
/// Rows of the basis per block of [`ritz_in_place`].
const RITZ_ROWS: usize = 128;

/// Columns `cols` of X = V·Y written over `v` itself: V is the n×ma block of columns
/// `src..src + ma` of `v` (column-major, n rows), Y ma×· column-major, and X's columns
/// go to columns `dst..` of `v`. Each block of [`RITZ_ROWS`] rows of V is multiplied into
/// a small buffer and copied back to the same rows: a row of X depends only on the same
/// row of V, so the destination may overlap V. Two fixed row halves under `rayon::join`
/// (as [`matmul_row_halves`]), so the bits do not depend on the thread count.
fn ritz_in_place(
    v: &mut [f64],
    n: usize,
    src: usize,
    ma: usize,
    y: &[f64],
    cols: std::ops::Range<usize>,
    dst: usize,
) {
    let c = cols.len();
    if c == 0 {
        return;
    }
    let lo = src.min(dst);
    let hi = (src + ma).max(dst + c);
    let all = MatMut::from_column_major_slice_mut(&mut v[lo * n..hi * n], n, hi - lo);
    let ym = MatRef::from_column_major_slice(&y[cols.start * ma..cols.end * ma], ma, c);
    let run = |mut part: MatMut<'_, f64>| {
        let rows = part.nrows();
        let mut tmp = vec![0.0f64; RITZ_ROWS.min(rows) * c];
        let mut r0 = 0;
        while r0 < rows {
            let len = RITZ_ROWS.min(rows - r0);
            let chunk = part.as_mut().subrows_mut(r0, len);
            let mut t = MatMut::from_column_major_slice_mut(&mut tmp[..len * c], len, c);
            faer::linalg::matmul::matmul(
                t.as_mut(),
                Accum::Replace,
                chunk.as_ref().subcols(src - lo, ma),
                ym,
                1.0,
                Par::Seq,
            );
            chunk.subcols_mut(dst - lo, c).copy_from(t.as_ref());
            r0 += len;
        }
    };
    let (top, bot) = all.split_at_row_mut(n / 2);
    rayon::join(|| run(top), || run(bot));
}

/// Moves columns of `v` (n rows each): column `dst` gets what column `src` held, for every
/// (src, dst) of `moves` (distinct sources, distinct destinations), as if every source
/// were read first; other columns keep their values, except sources that are no
/// destination, which become unspecified. A move runs once no pending move reads its
/// destination; a cycle of moves parks one source in `spare` (n values).
fn move_columns(v: &mut [f64], n: usize, moves: &[(usize, usize)], spare: &mut [f64]) {
    const NONE: usize = usize::MAX;
    let cols = moves.iter().map(|&(s, d)| s.max(d) + 1).max().unwrap_or(0);
    // reader[c]: the pending move that reads column c.
    let mut reader = vec![NONE; cols];
    // A pending move's source column, or None once done or parked.
    let mut src: Vec<Option<usize>> = moves.iter().map(|&(s, d)| (s != d).then_some(s)).collect();
    let mut parked: Option<usize> = None;
    let mut left = 0usize;
    for (i, s) in src.iter().enumerate() {
        if let Some(s) = *s {
            reader[s] = i;
            left += 1;
        }
    }
    while left > 0 {
        let mut progressed = false;
        for (i, &(_, d)) in moves.iter().enumerate() {
            if (src[i].is_none() && parked != Some(i)) || reader[d] != NONE {
                continue;
            }
            match src[i].take() {
                Some(s) => {
                    v.copy_within(s * n..(s + 1) * n, d * n);
                    reader[s] = NONE;
                }
                None => {
                    v[d * n..(d + 1) * n].copy_from_slice(&spare[..n]);
                    parked = None;
                }
            }
            left -= 1;
            progressed = true;
        }
        if !progressed {
            // Only cycles are left: park one source and unwind its cycle.
            debug_assert!(parked.is_none());
            let i = (0..moves.len())
                .find(|&i| src[i].is_some())
                .expect("a pending move");
            let s = src[i].take().expect("pending");
            spare[..n].copy_from_slice(&v[s * n..(s + 1) * n]);
            reader[s] = NONE;
            parked = Some(i);
        }
    }
}

/// [`move_columns`] (tests).
#[cfg(test)]
pub(crate) fn move_columns_for_tests(
    v: &mut [f64],
    n: usize,
    moves: &[(usize, usize)],
    spare: &mut [f64],
) {
    move_columns(v, n, moves, spare);
}

/// [`ritz_in_place`] of the first `c` columns of Y (tests).
#[cfg(test)]
pub(crate) fn ritz_in_place_for_tests(
    v: &mut [f64],
    n: usize,
    src: usize,
    ma: usize,
    y: &[f64],
    c: usize,
    dst: usize,
) {
    ritz_in_place(v, n, src, ma, y, 0..c, dst);
}

/// Sorts the locked pairs by λ (ascending; ties by basis order), keeps the first k and maps
/// them back to φ = B^{-1/2} x. From [`RITZ_IN_PLACE_MIN_N`] rows in place: the basis `v`
/// becomes the result (its columns moved into order and scaled, the same divisions), so the
/// n·k result is never allocated beside the basis; the vector keeps the basis' allocation
/// (and its resident pages) while it lives.
fn finish(
    mut v: Vec<f64>,
    n: usize,
    k: usize,
    locked: &[LockedPair],
    sqrt_mass: &[f64],
    mut stats: EigenStats,
) -> Eigenpairs {
    let mut idx: Vec<usize> = (0..locked.len()).collect();
    idx.sort_by(|&i, &j| {
        locked[i]
            .lambda
            .total_cmp(&locked[j].lambda)
            .then(i.cmp(&j))
    });
    idx.truncate(k);
    let mut values = Vec::with_capacity(idx.len());
    for &i in &idx {
        values.push(locked[i].lambda);
        stats.max_residual = stats.max_residual.max(locked[i].residual);
    }
    let vectors = if n >= RITZ_IN_PLACE_MIN_N {
        let moves: Vec<(usize, usize)> = idx.iter().enumerate().map(|(c, &i)| (i, c)).collect();
        move_columns(&mut v, n, &moves, &mut vec![0.0; n]);
        v.truncate(idx.len() * n);
        for col in v.chunks_exact_mut(n) {
            for (x, w) in col.iter_mut().zip(sqrt_mass) {
                *x /= w;
            }
        }
        // Not shrunk: a shrink copies (mimalloc), and the basis plus a copy of the result
        // is the process's peak. Callers that keep the result long copy what they need
        // (the engine's f32 StoredEigen) and drop it.
        v
    } else {
        unscaled_columns(&v, n, &idx, sqrt_mass)
    };
    Eigenpairs {
        values,
        n,
        vectors,
        stats,
    }
}

//! Sparse factorisations of the shifted operator K = A − σB, all on one symbolic analysis
//! (AMD or nested-dissection ordering, faer's supernodal or simplicial Cholesky, on two
//! threads from [`PAR_FACTOR_MIN_N`] rows): LLᵀ below the spectrum, LDLᵀ inside it. The
//! LDLᵀ's pivots give the inertia of K, which by Sylvester's law of inertia is the number
//! of eigenvalues of A φ = λ B φ below σ.
//!
//! The factor is simplicial up to [`SIMPLICIAL_MAX_N`] vertices, as faer's flop ratio
//! chooses above. faer's block solves walk the right-hand sides a column at a time
//! (simplicial) or run dense kernels on every, mostly tiny, supernode; csd's own solve on
//! a row-major copy of the block ([`RowMajorSolve`]) updates all c columns per nonzero of
//! L (simplicial) or per register tile of a supernode's dense block (supernodal, with AVX2
//! where the CPU has it): 392 block-8 solves of a 5k human take 14 ms instead of 25. From
//! [`PAR_SOLVE_MIN_N`] rows a supernodal solve runs the two halves of its elimination tree
//! on two threads ([`tree_split`]); a simplicial one (or a tree without a balanced split)
//! two column halves.
use super::ordering::nested_dissection;
use super::problem::SymCsc;
use super::SpectralError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};

/// Up to this many vertices the factor is simplicial, whatever faer's flop heuristic
/// says (the per-shape path of a build on the 5k–7k humans, kept bit for bit); above it
/// faer's flop ratio chooses. Both kinds are solved by csd's own row-major loops, so a
/// supernodal factor no longer costs slower solves: on a 41k-vertex scan-like sphere
/// (`bench/scanlike.py 6`, k = 100) the factorisation takes 0.14 s instead of 0.92 s
/// and the 51 block solves 1.69 s instead of 1.86 s. (With faer's supernodal solve the
/// threshold was 150k: 1.7–1.9× slower solves outweighed the faster factorisation.)
pub(crate) const SIMPLICIAL_MAX_N: usize = 16_384;

/// The lower triangle of A with every diagonal entry present, and the mass: K(σ) for any
/// σ is this pattern with −σ·m_j added on the diagonal.
pub(crate) struct ShiftedPattern<'a> {
    n: usize,
    colptr: Vec<usize>,
    rowidx: Vec<usize>,
    a_vals: Vec<f64>,
    diag_pos: Vec<usize>,
    mass: &'a [f64],
}

impl<'a> ShiftedPattern<'a> {
    pub fn new(a: &SymCsc, mass: &'a [f64]) -> Self {
        let n = a.n;
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowidx = Vec::with_capacity(a.vals.len() / 2 + n);
        let mut a_vals = Vec::with_capacity(a.vals.len() / 2 + n);
        let mut diag_pos = Vec::with_capacity(n);
        colptr.push(0usize);
        for j in 0..n {
            let mut has_diag = false;
            for p in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowidx[p];
                if i < j {
                    continue;
                }
                if i > j && !has_diag {
                    // Rows are sorted: the diagonal is missing, insert it first.
                    diag_pos.push(rowidx.len());
                    rowidx.push(j);
                    a_vals.push(0.0);
                    has_diag = true;
                }
                if i == j {
                    diag_pos.push(rowidx.len());
                    has_diag = true;
                }
                rowidx.push(i);
                a_vals.push(a.vals[p]);
            }
            if !has_diag {
                diag_pos.push(rowidx.len());
                rowidx.push(j);
                a_vals.push(0.0);
            }
            colptr.push(rowidx.len());
        }
        ShiftedPattern {
            n,
            colptr,
            rowidx,
            a_vals,
            diag_pos,
            mass,
        }
    }

    fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.colptr, None, &self.rowidx)
    }

    /// Values of the lower triangle of K = A − σB.
    fn values(&self, shift: f64) -> Vec<f64> {
        let mut v = self.a_vals.clone();
        for (j, &p) in self.diag_pos.iter().enumerate() {
            v[p] -= shift * self.mass[j];
        }
        v
    }

    /// The symbolic analysis shared by every shift (the pattern does not depend on σ):
    /// simplicial on AMD up to [`SIMPLICIAL_MAX_N`] vertices; above that the smaller of
    /// the factors on AMD and on [`nested_dissection`], simplicial or supernodal as
    /// faer chooses. The second analysis costs a fraction of one numeric factorisation.
    pub fn symbolic(&self) -> Result<SymbolicCholesky<usize>, SpectralError> {
        if self.n <= SIMPLICIAL_MAX_N {
            return self.symbolic_with(SupernodalThreshold::FORCE_SIMPLICIAL);
        }
        // The two analyses are independent: one on each of two threads.
        let (amd, nd) = rayon::join(
            || self.symbolic_with(SupernodalThreshold::AUTO),
            || {
                let fwd = nested_dissection(self.n, &self.colptr, &self.rowidx);
                let mut inv = vec![0usize; self.n];
                for (i, &v) in fwd.iter().enumerate() {
                    inv[v] = i;
                }
                self.symbolic_ordered(
                    SupernodalThreshold::AUTO,
                    SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, self.n)),
                )
            },
        );
        let (amd, nd) = (amd?, nd?);
        Ok(if nd.len_val() < amd.len_val() {
            nd
        } else {
            amd
        })
    }

    /// The symbolic analysis on AMD with faer's supernodal threshold given.
    pub fn symbolic_with(
        &self,
        threshold: SupernodalThreshold,
    ) -> Result<SymbolicCholesky<usize>, SpectralError> {
        self.symbolic_ordered(threshold, SymmetricOrdering::Amd)
    }

    fn symbolic_ordered(
        &self,
        threshold: SupernodalThreshold,
        ordering: SymmetricOrdering<'_, usize>,
    ) -> Result<SymbolicCholesky<usize>, SpectralError> {
        factorize_symbolic_cholesky(
            self.structure(),
            Side::Lower,
            ordering,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: threshold,
                ..Default::default()
            },
        )
        .map_err(|e| SpectralError::Factorization(format!("{e:?}")))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Llt,
    Ldlt,
}

/// The factorised shift-invert operator x ↦ C x = B^{1/2} K⁻¹ B^{1/2} x on blocks: C is
/// symmetric, and its eigenvalue θ belongs to λ = σ + 1/θ.
pub(crate) struct ShiftInvert<'s> {
    symbolic: &'s SymbolicCholesky<usize>,
    values: Vec<f64>,
    kind: Kind,
    pub shift: f64,
    pub sqrt_mass: Vec<f64>,
    /// The block solve's workspaces ([`RowMajorSolve`]), one per column half.
    rows: [RowMajorSolve; 2],
    /// The two-thread split of a supernodal factor's tree ([`tree_split`]), from
    /// [`PAR_SOLVE_MIN_N`] rows.
    split: Option<TreeSplit>,
}

/// From this many rows on, a block solve runs on two threads (where the pool has them):
/// a supernodal factor with a [`TreeSplit`] as its two tree halves under `rayon::join`
/// (any width; the split is fixed, so the bits do not depend on the threads), otherwise a
/// block of at least [`PAR_SOLVE_MIN_C`] columns as two fixed column halves. Each column's
/// arithmetic is the same whichever half or width it is solved in; below the threshold
/// (the 5k–7k humans of a build, which run in parallel across shapes anyway) nothing
/// changes at all.
pub(crate) const PAR_SOLVE_MIN_N: usize = 16_384;
/// Narrowest block split in halves: each half reads the whole factor, so halves of
/// fewer than 4 columns cost more memory traffic than the second thread saves (the
/// slices' 4-wide blocks, which run in parallel across slices anyway, stay whole).
pub(crate) const PAR_SOLVE_MIN_C: usize = 8;

/// Block solves with a simplicial factor on a row-major copy of the block, so that each
/// nonzero of L updates a row of c contiguous values (one short SIMD loop) instead of c
/// strided columns. The fill-reducing permutation and the B^{1/2} scalings are fused
/// into the copies in and out.
#[derive(Clone)]
struct RowMajorSolve {
    /// Row i of the permuted system is row `fwd[i]` of the original.
    fwd: Vec<usize>,
    /// √m at the permuted rows.
    sqrt_mass: Vec<f64>,
    /// n × c row-major workspace.
    x: Vec<f64>,
}

/// From this many rows on, the numeric factorisations run faer's dense supernode kernels
/// on two threads: the top separators of a surface mesh of 10⁵–10⁶ vertices are dense
/// blocks of 10³ columns and more. The split is faer's for two threads whatever the pool
/// holds, so the bits do not depend on the thread count. The same threshold as the
/// two-thread solves.
pub const PAR_FACTOR_MIN_N: usize = PAR_SOLVE_MIN_N;

fn numeric_par(n: usize) -> Par {
    if n >= PAR_FACTOR_MIN_N {
        Par::rayon(2)
    } else {
        Par::Seq
    }
}

fn out_of_memory() -> SpectralError {
    SpectralError::Factorization("out of memory".to_string())
}

impl<'s> ShiftInvert<'s> {
    /// Cholesky LLᵀ of K; fails unless σ lies below the spectrum.
    pub fn llt(
        symbolic: &'s SymbolicCholesky<usize>,
        pattern: &ShiftedPattern,
        shift: f64,
        ncols: usize,
    ) -> Result<Self, SpectralError> {
        let kvals = pattern.values(shift);
        let mut values = vec![0.0f64; symbolic.len_val()];
        let par = numeric_par(pattern.n);
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| out_of_memory())?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                SparseColMatRef::new(pattern.structure(), &kvals),
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|_| SpectralError::NotPositiveDefinite { shift })?;
        Self::finish(symbolic, values, Kind::Llt, shift, pattern, ncols)
    }

    /// LDLᵀ of K (no pivoting) and the number of negative pivots, i.e. of eigenvalues
    /// below σ. A zero pivot (σ on an eigenvalue, to rounding) is an error.
    pub fn ldlt(
        symbolic: &'s SymbolicCholesky<usize>,
        pattern: &ShiftedPattern,
        shift: f64,
        ncols: usize,
    ) -> Result<(Self, usize), SpectralError> {
        let kvals = pattern.values(shift);
        let mut values = vec![0.0f64; symbolic.len_val()];
        let par = numeric_par(pattern.n);
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| out_of_memory())?;
        symbolic
            .factorize_numeric_ldlt(
                &mut values,
                SparseColMatRef::new(pattern.structure(), &kvals),
                Side::Lower,
                LdltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| {
                SpectralError::Factorization(format!("LDLT of A - σB at σ = {shift:e}: {e:?}"))
            })?;
        let negative = negative_pivots(symbolic, &values)?;
        let op = Self::finish(symbolic, values, Kind::Ldlt, shift, pattern, ncols)?;
        Ok((op, negative))
    }

    fn finish(
        symbolic: &'s SymbolicCholesky<usize>,
        values: Vec<f64>,
        kind: Kind,
        shift: f64,
        pattern: &ShiftedPattern,
        ncols: usize,
    ) -> Result<Self, SpectralError> {
        let sqrt_mass: Vec<f64> = pattern.mass.iter().map(|m| m.sqrt()).collect();
        let n = sqrt_mass.len();
        let fwd: Vec<usize> = match symbolic.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..n).collect(),
        };
        let half = RowMajorSolve {
            sqrt_mass: fwd.iter().map(|&i| sqrt_mass[i]).collect(),
            fwd,
            x: vec![0.0; n * ncols.max(1)],
        };
        let rows = [half.clone(), half];
        let split = match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) if n >= PAR_SOLVE_MIN_N => tree_split(s),
            _ => None,
        };
        Ok(ShiftInvert {
            symbolic,
            values,
            kind,
            shift,
            sqrt_mass,
            rows,
            split,
        })
    }

    /// The same operator solved on one thread (tests compare it with the tree split).
    #[cfg(test)]
    pub(crate) fn without_split(mut self) -> Self {
        self.split = None;
        self
    }

    /// Whether the solves run on a [`TreeSplit`].
    #[cfg(test)]
    pub(crate) fn has_split(&self) -> bool {
        self.split.is_some()
    }

    /// dst = C src for an n×c column-major block (c ≤ the width given at construction).
    pub fn apply(&mut self, src: &[f64], dst: &mut [f64], c: usize) {
        let n = self.sqrt_mass.len();
        let unit = self.kind == Kind::Ldlt;
        let l = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => Factor::Simplicial(Lower {
                col_ptr: s.col_ptr(),
                row_idx: s.row_idx(),
                values: &self.values,
                unit,
            }),
            SymbolicCholeskyRaw::Supernodal(s) => Factor::Supernodal(Supernodes {
                s,
                values: &self.values,
                unit,
                split: self.split.as_ref(),
                avx2: has_avx2(),
            }),
        };
        let [r0, r1] = &mut self.rows;
        // A tree split runs its two threads inside the solve, on all c columns.
        let halves = self.split.is_none();
        if halves && c >= PAR_SOLVE_MIN_C && n >= PAR_SOLVE_MIN_N {
            let h = c / 2;
            let (src0, src1) = src[..n * c].split_at(n * h);
            let (dst0, dst1) = dst[..n * c].split_at_mut(n * h);
            rayon::join(
                || r0.solve(&l, src0, dst0, h, &mut []),
                || r1.solve(&l, src1, dst1, c - h, &mut []),
            );
        } else {
            r0.solve(&l, src, dst, c, &mut r1.x);
        }
    }
}

/// A factor as the block solve reads it.
enum Factor<'a> {
    Simplicial(Lower<'a>),
    Supernodal(Supernodes<'a>),
}

/// A supernodal factor: each supernode's columns as one dense column-major block of
/// (its width + its off-diagonal rows) rows, the diagonal first (LLᵀ) or D on the
/// diagonal of a unit L (LDLᵀ, `unit`).
struct Supernodes<'a> {
    s: &'a SymbolicSupernodalCholesky<usize>,
    values: &'a [f64],
    unit: bool,
    split: Option<&'a TreeSplit>,
    /// The CPU has AVX2.
    avx2: bool,
}

/// A simplicial factor: L column by column with the diagonal first (LLᵀ), or unit L with
/// D on its diagonal (LDLᵀ, `unit`).
struct Lower<'a> {
    col_ptr: &'a [usize],
    row_idx: &'a [usize],
    values: &'a [f64],
    unit: bool,
}

impl RowMajorSolve {
    /// dst = C src for c columns: the widths the kernels are unrolled for, else one by one.
    /// `spare` (n·c values, or empty without a tree split) holds the second thread's
    /// updates to the shared ancestors of a [`TreeSplit`].
    fn solve(&mut self, l: &Factor, src: &[f64], dst: &mut [f64], c: usize, spare: &mut [f64]) {
        let n = self.fwd.len();
        match c {
            8 => self.apply::<8, 4>(l, src, dst, spare),
            4 => self.apply::<4, 8>(l, src, dst, spare),
            2 => self.apply::<2, 8>(l, src, dst, spare),
            _ => {
                for j in 0..c {
                    let (s, d) = (&src[j * n..(j + 1) * n], &mut dst[j * n..(j + 1) * n]);
                    self.apply::<1, 8>(l, s, d, spare);
                }
            }
        }
    }

    /// dst = B^{1/2} K⁻¹ B^{1/2} src for C columns (column-major n×C), K = P Lᵀ… as factorised:
    /// x = P B^{1/2} src; L y = x; (D y for LDLᵀ); Lᵀ z = y; dst = B^{1/2} Pᵀ z.
    fn apply<const C: usize, const T: usize>(
        &mut self,
        l: &Factor,
        src: &[f64],
        dst: &mut [f64],
        spare: &mut [f64],
    ) {
        let n = self.fwd.len();
        let (spare, _) = spare.as_chunks_mut::<C>();
        let (x, _) = self.x[..n * C].as_chunks_mut::<C>();
        for ((xi, &r), &w) in x.iter_mut().zip(&self.fwd).zip(&self.sqrt_mass) {
            for (t, v) in xi.iter_mut().enumerate() {
                *v = src[r + t * n] * w;
            }
        }
        match l {
            Factor::Simplicial(l) => simplicial_solve(l, x),
            Factor::Supernodal(l) => supernodal_solve::<C, T>(l, x, spare),
        }
        for ((xi, &r), &w) in x.iter().zip(&self.fwd).zip(&self.sqrt_mass) {
            for (t, &v) in xi.iter().enumerate() {
                dst[r + t * n] = v * w;
            }
        }
    }
}

/// L (D) Lᵀ z = x in place on the rows of x, for a simplicial factor.
fn simplicial_solve<const C: usize>(l: &Lower, x: &mut [[f64; C]]) {
    let n = x.len();
    // Forward: column j of L scatters x_j into the rows below it.
    for j in 0..n {
        let (lo, hi) = (l.col_ptr[j], l.col_ptr[j + 1]);
        let mut xj = x[j];
        if !l.unit {
            let d = 1.0 / l.values[lo];
            xj.iter_mut().for_each(|v| *v *= d);
            x[j] = xj;
        }
        for (&row, &lv) in l.row_idx[lo + 1..hi].iter().zip(&l.values[lo + 1..hi]) {
            let xr = &mut x[row];
            for t in 0..C {
                xr[t] -= lv * xj[t];
            }
        }
    }
    if l.unit {
        for (xj, &p) in x.iter_mut().zip(&l.col_ptr[..n]) {
            let d = 1.0 / l.values[p];
            xj.iter_mut().for_each(|v| *v *= d);
        }
    }
    // Backward: row j of Lᵀ gathers the solved rows below it.
    for j in (0..n).rev() {
        let (lo, hi) = (l.col_ptr[j], l.col_ptr[j + 1]);
        let mut acc = x[j];
        for (&row, &lv) in l.row_idx[lo + 1..hi].iter().zip(&l.values[lo + 1..hi]) {
            let xr = &x[row];
            for t in 0..C {
                acc[t] -= lv * xr[t];
            }
        }
        if !l.unit {
            let d = 1.0 / l.values[lo];
            acc.iter_mut().for_each(|v| *v *= d);
        }
        x[j] = acc;
    }
}

/// The same for a supernodal factor: column j of supernode [b, e) has the rows b + j + 1..e
/// (contiguous) and then the supernode's pattern below them, all columns one dense
/// column-major block. The diagonal triangle is solved row by row as in the simplicial
/// solve; the rectangle below it as small dense products on register tiles of T rows
/// (forward) or T columns (backward) by C, so each pattern row of x is read and written
/// once per supernode instead of once per nonzero. With a [`TreeSplit`] its two halves of
/// the elimination tree run on two threads, each reading its part of L once for all C
/// columns (column halves would each read all of L). `spare` (n rows, or empty without
/// a split) collects the second half's updates to the shared ancestors.
fn supernodal_solve<const C: usize, const T: usize>(
    l: &Supernodes,
    x: &mut [[f64; C]],
    spare: &mut [[f64; C]],
) {
    let nsn = l.s.supernode_begin().len();
    let px = x.as_mut_ptr();
    let Some(split) = l.split else {
        let rows = Rows {
            x: px,
            top: px,
            top_row: None,
        };
        // SAFETY: one thread, all rows of x.
        unsafe {
            forward_steps::<C, T>(l, 0..nsn, &rows);
            backward_steps::<C, T>(l, (0..nsn).rev(), &rows);
        }
        return;
    };
    let (begin, end) = (l.s.supernode_begin(), l.s.supernode_end());
    for &sn in &split.top {
        spare[begin[sn]..end[sn]].fill([0.0; C]);
    }
    let ps = spare.as_mut_ptr();
    let first = Rows {
        x: px,
        top: px,
        top_row: None,
    };
    let second = Rows {
        x: px,
        top: ps,
        top_row: Some(&split.top_row),
    };
    let [h0, h1] = &split.halves;
    // SAFETY: the halves are unions of whole subtrees, so each writes only its own
    // supernodes' rows and those of their common ancestors (`split.top`), which the second
    // half redirects to `spare`; the backward halves read the ancestors' rows, final by
    // then, and write only their own.
    unsafe {
        rayon::join(
            || forward_steps::<C, T>(l, h0.iter().copied(), &first),
            || forward_steps::<C, T>(l, h1.iter().copied(), &second),
        );
    }
    for &sn in &split.top {
        for (xr, sr) in x[begin[sn]..end[sn]]
            .iter_mut()
            .zip(&spare[begin[sn]..end[sn]])
        {
            for t in 0..C {
                xr[t] += sr[t];
            }
        }
    }
    let px = x.as_mut_ptr();
    let all = Rows {
        x: px,
        top: px,
        top_row: None,
    };
    // SAFETY: as above.
    unsafe {
        forward_steps::<C, T>(l, split.top.iter().copied(), &all);
        backward_steps::<C, T>(l, split.top.iter().rev().copied(), &all);
        rayon::join(
            || backward_steps::<C, T>(l, h0.iter().rev().copied(), &all),
            || backward_steps::<C, T>(l, h1.iter().rev().copied(), &all),
        );
    }
}

/// Where the steps of one thread read and write x: rows of x at `x`; a forward step's
/// updates to the rows flagged in `top_row` go to the same rows at `top` instead.
struct Rows<'a, const C: usize> {
    x: *mut [f64; C],
    top: *mut [f64; C],
    top_row: Option<&'a [bool]>,
}

// SAFETY: the pointers are only dereferenced under the contract of `forward_steps`.
unsafe impl<const C: usize> Sync for Rows<'_, C> {}

/// Forward steps of the supernodes `order` (each after its descendants), with AVX2 where
/// the CPU has it (mul and add stay separate operations, so the bits do not depend on it).
///
/// # Safety
/// `rows` covers every row of the factor, and no other thread touches the rows of these
/// supernodes or the rows they update (their ancestors' rows) at the same time.
unsafe fn forward_steps<const C: usize, const T: usize>(
    l: &Supernodes,
    order: impl Iterator<Item = usize>,
    rows: &Rows<C>,
) {
    unsafe { steps::<true, C, T>(l, order, rows) }
}

/// Backward steps of the supernodes `order` (each after its ancestors; AVX2 as
/// [`forward_steps`]).
///
/// # Safety
/// As [`forward_steps`], except that other threads may read the ancestors' rows.
unsafe fn backward_steps<const C: usize, const T: usize>(
    l: &Supernodes,
    order: impl Iterator<Item = usize>,
    rows: &Rows<C>,
) {
    unsafe { steps::<false, C, T>(l, order, rows) }
}

/// [`forward_steps`] or [`backward_steps`], compiled for AVX2 where the CPU has it.
///
/// # Safety
/// As the one `FORWARD` names.
unsafe fn steps<const FORWARD: bool, const C: usize, const T: usize>(
    l: &Supernodes,
    order: impl Iterator<Item = usize>,
    rows: &Rows<C>,
) {
    #[cfg(target_arch = "x86_64")]
    if l.avx2 {
        // SAFETY: the CPU has AVX2 (`Supernodes::avx2` is set only when detected).
        return unsafe { steps_avx2::<FORWARD, C, T>(l, order, rows) };
    }
    unsafe { steps_impl::<FORWARD, C, T>(l, order, rows) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn steps_avx2<const FORWARD: bool, const C: usize, const T: usize>(
    l: &Supernodes,
    order: impl Iterator<Item = usize>,
    rows: &Rows<C>,
) {
    unsafe { steps_impl::<FORWARD, C, T>(l, order, rows) }
}

#[inline(always)]
unsafe fn steps_impl<const FORWARD: bool, const C: usize, const T: usize>(
    l: &Supernodes,
    order: impl Iterator<Item = usize>,
    rows: &Rows<C>,
) {
    let s = l.s;
    let ptr = s.col_ptr_for_val();
    let (begin, end) = (s.supernode_begin(), s.supernode_end());
    for sn in order {
        let vals = &l.values[ptr[sn]..ptr[sn + 1]];
        let (b, w) = (begin[sn], end[sn] - begin[sn]);
        let pattern = s.supernode(sn).pattern();
        if FORWARD {
            unsafe { supernode_forward::<C, T>(vals, b, w, pattern, l.unit, rows) };
        } else {
            unsafe { supernode_backward::<C, T>(vals, b, w, pattern, l.unit, rows) };
        }
    }
}

/// Forward step of one supernode: x[b..b+w] ← L₁₁⁻¹ x[b..b+w], then
/// x[pattern] −= L₂₁ · x[b..b+w] (T pattern rows at a time).
///
/// # Safety
/// As [`forward_steps`] for this supernode.
#[inline(always)]
unsafe fn supernode_forward<const C: usize, const T: usize>(
    vals: &[f64],
    b: usize,
    w: usize,
    pattern: &[usize],
    unit: bool,
    rows: &Rows<C>,
) {
    let nrows = w + pattern.len();
    // SAFETY: the supernode's own rows, which only this step touches; pattern rows lie
    // below them.
    let xs = unsafe { std::slice::from_raw_parts_mut(rows.x.add(b), w) };
    for j in 0..w {
        let col = &vals[j * nrows..j * nrows + w];
        let mut xj = xs[j];
        if !unit {
            let d = 1.0 / col[j];
            xj.iter_mut().for_each(|v| *v *= d);
            xs[j] = xj;
        }
        for (xr, &lv) in xs[j + 1..].iter_mut().zip(&col[j + 1..w]) {
            for t in 0..C {
                xr[t] -= lv * xj[t];
            }
        }
    }
    let xs: &[[f64; C]] = xs;
    let target = |row: usize| -> &mut [f64; C] {
        let p = match rows.top_row {
            Some(flag) if flag[row] => rows.top,
            _ => rows.x,
        };
        // SAFETY: an ancestor's row, which no other thread touches now.
        unsafe { &mut *p.add(row) }
    };
    let p = pattern.len();
    let mut r = 0;
    while r + T <= p {
        let acc = tile_rows::<C, T>(vals, nrows, w + r, xs);
        for (i, a) in acc.iter().enumerate() {
            let xr = target(pattern[r + i]);
            for t in 0..C {
                xr[t] -= a[t];
            }
        }
        r += T;
    }
    for (i, &row) in pattern.iter().enumerate().skip(r) {
        let a = tile_rows::<C, 1>(vals, nrows, w + i, xs)[0];
        let xr = target(row);
        for t in 0..C {
            xr[t] -= a[t];
        }
    }
}

/// Σ_j L[off + i, j] · xs[j] for the T rows off.. of a supernode's column-major block
/// (`nrows` rows a column), as T × C register accumulators.
#[inline(always)]
fn tile_rows<const C: usize, const T: usize>(
    vals: &[f64],
    nrows: usize,
    off: usize,
    xs: &[[f64; C]],
) -> [[f64; C]; T] {
    let mut acc = [[0.0f64; C]; T];
    for (j, xj) in xs.iter().enumerate() {
        let lc: &[f64; T] = vals[j * nrows + off..][..T].try_into().expect("T rows");
        for i in 0..T {
            for t in 0..C {
                acc[i][t] += lc[i] * xj[t];
            }
        }
    }
    acc
}

/// Σ_r L[w + r, j0 + q] · x[pattern[r]] for the T columns j0.. of a supernode's block.
#[inline(always)]
fn tile_cols<'a, const C: usize, const T: usize>(
    vals: &[f64],
    nrows: usize,
    w: usize,
    j0: usize,
    pattern: &[usize],
    row: impl Fn(usize) -> &'a [f64; C],
) -> [[f64; C]; T] {
    let mut acc = [[0.0f64; C]; T];
    let p = pattern.len();
    let cols: [&[f64]; T] = std::array::from_fn(|q| &vals[(j0 + q) * nrows + w..][..p]);
    for (rr, &r) in pattern.iter().enumerate() {
        let xr = row(r);
        for q in 0..T {
            let lv = cols[q][rr];
            for t in 0..C {
                acc[q][t] += lv * xr[t];
            }
        }
    }
    acc
}

/// Backward step of one supernode: x[b..b+w] ← L₁₁⁻ᵀ (D⁻¹ x[b..b+w] − L₂₁ᵀ x[pattern])
/// (D only for a unit L), T columns of L₂₁ at a time.
///
/// # Safety
/// As [`backward_steps`] for this supernode.
#[inline(always)]
unsafe fn supernode_backward<const C: usize, const T: usize>(
    vals: &[f64],
    b: usize,
    w: usize,
    pattern: &[usize],
    unit: bool,
    rows: &Rows<C>,
) {
    let nrows = w + pattern.len();
    // SAFETY: the supernode's own rows, which only this step touches.
    let xs = unsafe { std::slice::from_raw_parts_mut(rows.x.add(b), w) };
    if unit {
        for (j, xj) in xs.iter_mut().enumerate() {
            let d = 1.0 / vals[j * nrows + j];
            xj.iter_mut().for_each(|v| *v *= d);
        }
    }
    let px = rows.x as *const [f64; C];
    // SAFETY: ancestors' rows, final and only read while this step runs.
    let row = |r: usize| -> &[f64; C] { unsafe { &*px.add(r) } };
    if !pattern.is_empty() {
        let mut j = 0;
        while j + T <= w {
            let acc = tile_cols::<C, T>(vals, nrows, w, j, pattern, row);
            for (q, a) in acc.iter().enumerate() {
                for t in 0..C {
                    xs[j + q][t] -= a[t];
                }
            }
            j += T;
        }
        for (q, xq) in xs.iter_mut().enumerate().skip(j) {
            let a = tile_cols::<C, 1>(vals, nrows, w, q, pattern, row)[0];
            for t in 0..C {
                xq[t] -= a[t];
            }
        }
    }
    for j in (0..w).rev() {
        let col = &vals[j * nrows..j * nrows + w];
        let mut acc = xs[j];
        for (xr, &lv) in xs[j + 1..].iter().zip(&col[j + 1..w]) {
            for t in 0..C {
                acc[t] -= lv * xr[t];
            }
        }
        if !unit {
            let d = 1.0 / col[j];
            acc.iter_mut().for_each(|v| *v *= d);
        }
        xs[j] = acc;
    }
}

/// A split of a supernodal elimination tree for a two-thread solve: two sets of whole
/// subtrees, so neither half touches the other's rows, and the supernodes above them
/// (their common ancestors, the top separators of a nested dissection), solved on one
/// thread after the halves (forward) or before them (backward).
pub(crate) struct TreeSplit {
    /// Each half's supernodes, ascending (children before parents).
    pub halves: [Vec<usize>; 2],
    /// The common ancestors, ascending.
    pub top: Vec<usize>,
    /// Per row: whether it is a column of a `top` supernode.
    top_row: Vec<bool>,
}

/// Most of the factor's values the heavier half of a [`TreeSplit`] may hold.
const SPLIT_MAX_SHARE: f64 = 0.6;
/// Most of the factor's values the common ancestors of a [`TreeSplit`] may hold.
const SPLIT_MAX_TOP: f64 = 0.25;

/// The [`TreeSplit`] of a supernodal factor (supernode s's parent is the supernode of its
/// first pattern row): from the roots down, the heaviest hanging subtree moves its root
/// to the ancestors while it outweighs all the others together; the hanging subtrees
/// then go, heaviest first, to the lighter half. None where the heavier half would hold
/// more than [`SPLIT_MAX_SHARE`] of the factor or the ancestors more than
/// [`SPLIT_MAX_TOP`].
pub(crate) fn tree_split(s: &SymbolicSupernodalCholesky<usize>) -> Option<TreeSplit> {
    let (begin, end) = (s.supernode_begin(), s.supernode_end());
    let nsn = begin.len();
    let n = *end.last()?;
    let ptr = s.col_ptr_for_val();
    let mut col_sn = vec![0usize; n];
    for sn in 0..nsn {
        col_sn[begin[sn]..end[sn]].fill(sn);
    }
    let mut parent = vec![usize::MAX; nsn];
    let mut work: Vec<f64> = (0..nsn).map(|sn| (ptr[sn + 1] - ptr[sn]) as f64).collect();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); nsn];
    let mut hanging = Vec::new();
    for sn in 0..nsn {
        match s.supernode(sn).pattern().first() {
            Some(&r) => {
                let p = col_sn[r];
                if p <= sn {
                    return None;
                }
                parent[sn] = p;
                work[p] += work[sn];
                children[p].push(sn);
            }
            None => hanging.push(sn),
        }
    }
    let total: f64 = hanging.iter().map(|&r| work[r]).sum();
    let mut top_work = 0.0;
    let mut is_top = vec![false; nsn];
    loop {
        let sum: f64 = hanging.iter().map(|&r| work[r]).sum();
        let (i, &heavy) = hanging
            .iter()
            .enumerate()
            .max_by(|a, b| work[*a.1].total_cmp(&work[*b.1]).then(b.0.cmp(&a.0)))?;
        if work[heavy] <= 0.5 * sum || children[heavy].is_empty() {
            break;
        }
        hanging.swap_remove(i);
        is_top[heavy] = true;
        let own = work[heavy] - children[heavy].iter().map(|&c| work[c]).sum::<f64>();
        top_work += own;
        if top_work > SPLIT_MAX_TOP * total {
            return None;
        }
        hanging.extend_from_slice(&children[heavy]);
    }
    hanging.sort_by(|&a, &b| work[b].total_cmp(&work[a]).then(a.cmp(&b)));
    let mut label = vec![u8::MAX; nsn];
    let mut load = [0.0f64; 2];
    for &r in &hanging {
        let h = usize::from(load[1] < load[0]);
        load[h] += work[r];
        label[r] = h as u8;
    }
    if load[0].max(load[1]) > SPLIT_MAX_SHARE * total {
        return None;
    }
    // Parents come after children: label whole subtrees from the top down.
    for sn in (0..nsn).rev() {
        if label[sn] == u8::MAX && !is_top[sn] {
            label[sn] = label[parent[sn]];
        }
    }
    let mut halves = [Vec::new(), Vec::new()];
    let mut top = Vec::new();
    let mut top_row = vec![false; n];
    for sn in 0..nsn {
        if is_top[sn] {
            top.push(sn);
            top_row[begin[sn]..end[sn]].fill(true);
        } else {
            halves[usize::from(label[sn])].push(sn);
        }
    }
    Some(TreeSplit {
        halves,
        top,
        top_row,
    })
}

/// Whether the CPU has AVX2 (detected once by std).
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Negative entries of D in an LDLᵀ factor (faer stores D on L's diagonal).
fn negative_pivots(
    symbolic: &SymbolicCholesky<usize>,
    values: &[f64],
) -> Result<usize, SpectralError> {
    let mut negative = 0usize;
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(s) => {
            let ptr = s.col_ptr_for_val();
            for (sn, (&begin, &end)) in s
                .supernode_begin()
                .iter()
                .zip(s.supernode_end())
                .enumerate()
            {
                let ncols = end - begin;
                let nrows = ncols + s.supernode(sn).pattern().len();
                let block = &values[ptr[sn]..ptr[sn + 1]];
                negative += (0..ncols).filter(|&j| block[j * nrows + j] < 0.0).count();
            }
        }
        SymbolicCholeskyRaw::Simplicial(s) => {
            let (ptr, rows) = (s.col_ptr(), s.row_idx());
            for j in 0..s.ncols() {
                if rows[ptr[j]] != j {
                    return Err(SpectralError::Factorization(
                        "LDLT factor without a leading diagonal entry".to_string(),
                    ));
                }
                negative += usize::from(values[ptr[j]] < 0.0);
            }
        }
    }
    Ok(negative)
}

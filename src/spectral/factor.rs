//! Sparse factorisations of the shifted operator K = A − σB, all on one symbolic analysis
//! (AMD ordering, faer's supernodal or simplicial Cholesky, `Par::Seq`): LLᵀ below the
//! spectrum, LDLᵀ inside it. The LDLᵀ's pivots give the inertia of K, which by Sylvester's
//! law of inertia is the number of eigenvalues of A φ = λ B φ below σ.
//!
//! The factor is simplicial up to [`SIMPLICIAL_MAX_N`] vertices, as faer's flop ratio
//! chooses above. faer's block solves walk the right-hand sides a column at a time
//! (simplicial) or run dense kernels on every, mostly tiny, supernode; csd's own solve on
//! a row-major copy of the block ([`RowMajorSolve`]) updates all c columns per nonzero of
//! L, for both kinds: 392 block-8 solves of a 5k human take 14 ms instead of 25. Large
//! blocks are solved as two column halves in parallel ([`PAR_SOLVE_MIN_N`]).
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
        let amd = self.symbolic_with(SupernodalThreshold::AUTO)?;
        let fwd = nested_dissection(self.n, &self.colptr, &self.rowidx);
        let mut inv = vec![0usize; self.n];
        for (i, &v) in fwd.iter().enumerate() {
            inv[v] = i;
        }
        let nd = self.symbolic_ordered(
            SupernodalThreshold::AUTO,
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, self.n)),
        )?;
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
}

/// From this many rows on, a block solve of at least [`PAR_SOLVE_MIN_C`] columns runs as
/// two fixed column halves under `rayon::join` (two threads where the pool has them).
/// Each column's arithmetic is the same whichever half or width it is solved in, so the
/// split leaves every bit of the result as it was; below the threshold (the 5k–7k humans
/// of a build, which run in parallel across shapes anyway) nothing changes at all.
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
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| out_of_memory())?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                SparseColMatRef::new(pattern.structure(), &kvals),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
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
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| out_of_memory())?;
        symbolic
            .factorize_numeric_ldlt(
                &mut values,
                SparseColMatRef::new(pattern.structure(), &kvals),
                Side::Lower,
                LdltRegularization::default(),
                Par::Seq,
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
        Ok(ShiftInvert {
            symbolic,
            values,
            kind,
            shift,
            sqrt_mass,
            rows,
        })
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
            }),
        };
        let [r0, r1] = &mut self.rows;
        if c >= PAR_SOLVE_MIN_C && n >= PAR_SOLVE_MIN_N {
            let h = c / 2;
            let (src0, src1) = src[..n * c].split_at(n * h);
            let (dst0, dst1) = dst[..n * c].split_at_mut(n * h);
            rayon::join(
                || r0.solve(&l, src0, dst0, h),
                || r1.solve(&l, src1, dst1, c - h),
            );
        } else {
            r0.solve(&l, src, dst, c);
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
    fn solve(&mut self, l: &Factor, src: &[f64], dst: &mut [f64], c: usize) {
        let n = self.fwd.len();
        match c {
            8 => self.apply::<8>(l, src, dst),
            4 => self.apply::<4>(l, src, dst),
            2 => self.apply::<2>(l, src, dst),
            _ => {
                for j in 0..c {
                    self.apply::<1>(l, &src[j * n..(j + 1) * n], &mut dst[j * n..(j + 1) * n]);
                }
            }
        }
    }

    /// dst = B^{1/2} K⁻¹ B^{1/2} src for C columns (column-major n×C), K = P Lᵀ… as factorised:
    /// x = P B^{1/2} src; L y = x; (D y for LDLᵀ); Lᵀ z = y; dst = B^{1/2} Pᵀ z.
    fn apply<const C: usize>(&mut self, l: &Factor, src: &[f64], dst: &mut [f64]) {
        let n = self.fwd.len();
        let (x, _) = self.x[..n * C].as_chunks_mut::<C>();
        for ((xi, &r), &w) in x.iter_mut().zip(&self.fwd).zip(&self.sqrt_mass) {
            for (t, v) in xi.iter_mut().enumerate() {
                *v = src[r + t * n] * w;
            }
        }
        match l {
            Factor::Simplicial(l) => simplicial_solve(l, x),
            Factor::Supernodal(l) => supernodal_solve(l, x),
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
/// (contiguous) and then the supernode's pattern below them. The same loops as the
/// simplicial solve, with row indices stored once per supernode: faer's own supernodal
/// solve, dense kernels on every (mostly tiny) supernode, was 1.7–1.9× slower.
fn supernodal_solve<const C: usize>(l: &Supernodes, x: &mut [[f64; C]]) {
    let s = l.s;
    let ptr = s.col_ptr_for_val();
    let (begin, end) = (s.supernode_begin(), s.supernode_end());
    let nsn = begin.len();
    let block = |sn: usize| {
        let (b, w) = (begin[sn], end[sn] - begin[sn]);
        let pattern = s.supernode(sn).pattern();
        (
            b,
            w,
            w + pattern.len(),
            pattern,
            &l.values[ptr[sn]..ptr[sn + 1]],
        )
    };
    for sn in 0..nsn {
        let (b, w, nrows, pattern, vals) = block(sn);
        for j in 0..w {
            let col = &vals[j * nrows..(j + 1) * nrows];
            let mut xj = x[b + j];
            if !l.unit {
                let d = 1.0 / col[j];
                xj.iter_mut().for_each(|v| *v *= d);
                x[b + j] = xj;
            }
            for (xr, &lv) in x[b + j + 1..b + w].iter_mut().zip(&col[j + 1..w]) {
                for t in 0..C {
                    xr[t] -= lv * xj[t];
                }
            }
            for (&row, &lv) in pattern.iter().zip(&col[w..]) {
                let xr = &mut x[row];
                for t in 0..C {
                    xr[t] -= lv * xj[t];
                }
            }
        }
    }
    if l.unit {
        for sn in 0..nsn {
            let (b, w, nrows, _, vals) = block(sn);
            for j in 0..w {
                let d = 1.0 / vals[j * nrows + j];
                x[b + j].iter_mut().for_each(|v| *v *= d);
            }
        }
    }
    for sn in (0..nsn).rev() {
        let (b, w, nrows, pattern, vals) = block(sn);
        for j in (0..w).rev() {
            let col = &vals[j * nrows..(j + 1) * nrows];
            let mut acc = x[b + j];
            for (xr, &lv) in x[b + j + 1..b + w].iter().zip(&col[j + 1..w]) {
                for t in 0..C {
                    acc[t] -= lv * xr[t];
                }
            }
            for (&row, &lv) in pattern.iter().zip(&col[w..]) {
                let xr = &x[row];
                for t in 0..C {
                    acc[t] -= lv * xr[t];
                }
            }
            if !l.unit {
                let d = 1.0 / col[j];
                acc.iter_mut().for_each(|v| *v *= d);
            }
            x[b + j] = acc;
        }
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

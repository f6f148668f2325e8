//! Sparse factorisations of the shifted operator K = A − σB, all on one symbolic analysis
//! (AMD ordering, faer's supernodal or simplicial Cholesky, `Par::Seq`): LLᵀ below the
//! spectrum, LDLᵀ inside it. The LDLᵀ's pivots give the inertia of K, which by Sylvester's
//! law of inertia is the number of eigenvalues of A φ = λ B φ below σ.
use super::eigen::SymCsc;
use super::SpectralError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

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

    /// The symbolic analysis shared by every shift (the pattern does not depend on σ).
    pub fn symbolic(&self) -> Result<SymbolicCholesky<usize>, SpectralError> {
        factorize_symbolic_cholesky(
            self.structure(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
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
    stack: MemBuffer,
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
        let stack = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(ncols, Par::Seq))
            .map_err(|_| out_of_memory())?;
        Ok(ShiftInvert {
            symbolic,
            values,
            kind,
            shift,
            sqrt_mass: pattern.mass.iter().map(|m| m.sqrt()).collect(),
            stack,
        })
    }

    /// dst = C src for an n×c column-major block (c ≤ the width given at construction).
    pub fn apply(&mut self, src: &[f64], dst: &mut [f64], c: usize) {
        let n = self.sqrt_mass.len();
        for j in 0..c {
            let (s, d) = (&src[j * n..(j + 1) * n], &mut dst[j * n..(j + 1) * n]);
            for ((d, &s), &w) in d.iter_mut().zip(s).zip(&self.sqrt_mass) {
                *d = s * w;
            }
        }
        let rhs = MatMut::from_column_major_slice_mut(&mut dst[..n * c], n, c);
        let stack = MemStack::new(&mut self.stack);
        match self.kind {
            Kind::Llt => LltRef::<usize, f64>::new(self.symbolic, &self.values)
                .solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack),
            Kind::Ldlt => LdltRef::<usize, f64>::new(self.symbolic, &self.values)
                .solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack),
        }
        for j in 0..c {
            for (d, &w) in dst[j * n..(j + 1) * n].iter_mut().zip(&self.sqrt_mass) {
                *d *= w;
            }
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

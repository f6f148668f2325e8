//! The vocabulary of the eigenproblem A φ = λ B φ shared by every solver path: its
//! parameters ([`EigenParams`]), result ([`Eigenpairs`]) and counters, the symmetric
//! stiffness view ([`SymCsc`]), input checks and residuals. Imports no sibling solver.
use super::{Laplacian, SpectralError};
use crate::disjoint_sets::DisjointSets;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// Most spectrum slices ([`EigenParams::slices`]): each costs two factorisations.
pub const MAX_SLICES: usize = 8;

/// Parameters of [`smallest_eigenpairs`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EigenParams {
    /// Number of eigenpairs wanted (the k smallest), 1 ≤ k < n.
    pub k: usize,
    /// Shift σ of the factorised K = A − σB; must lie below the smallest eigenvalue (0),
    /// tiny next to λ₁. The reference uses −1e−5 (PAPER.md §1). A negative shift closer
    /// to 0 than 10⁻²·4π/area is moved down to that value before factorising (same
    /// eigenpairs, better conditioned; see `effective_shift`).
    pub shift: f64,
    /// Residual tolerance: pair (λ, φ) is accepted when
    /// ‖Aφ − λBφ‖₂ ≤ tol·(|λ| + ‖A‖₁)·‖φ‖_B. Must lie in (0, 1e−2).
    pub tol: f64,
    /// Thick restarts allowed before giving up (0 = a single Lanczos cycle).
    pub max_restarts: usize,
    /// Spectrum slices (0..=[`MAX_SLICES`]): 1 solves from one shift; more cut
    /// [0, λ_k] into that many slices solved in parallel ([`slicing::sliced_eigenpairs`]);
    /// 0 chooses from the factor's size ([`auto_slices`]).
    pub slices: usize,
}

impl EigenParams {
    /// The reference shift σ = −1e−5 (PAPER.md §1).
    pub const DEFAULT_SHIFT: f64 = -1e-5;
    /// Default residual tolerance.
    pub const DEFAULT_TOL: f64 = 1e-8;
    /// Default restart budget; well-posed problems need a handful.
    pub const DEFAULT_MAX_RESTARTS: usize = 100;

    /// `k` pairs with the default shift (−1e−5), tolerance (1e−8), restart budget (100)
    /// and one slice.
    pub fn new(k: usize) -> Self {
        EigenParams {
            k,
            shift: Self::DEFAULT_SHIFT,
            tol: Self::DEFAULT_TOL,
            max_restarts: Self::DEFAULT_MAX_RESTARTS,
            slices: 1,
        }
    }

    /// Checks the parameters against an operator of size `n`: 1 ≤ k < n, finite shift,
    /// 0 < tol < 1e−2, slices ≤ [`MAX_SLICES`].
    pub fn validate(&self, n: usize) -> Result<(), SpectralError> {
        if self.k == 0 {
            return Err(SpectralError::InvalidParams(
                "k must be at least 1".to_string(),
            ));
        }
        if self.k >= n {
            return Err(SpectralError::TooManyEigenpairs { k: self.k, n });
        }
        if !self.shift.is_finite() {
            return Err(SpectralError::InvalidParams(format!(
                "shift must be finite, got {}",
                self.shift
            )));
        }
        if self.slices > MAX_SLICES {
            return Err(SpectralError::InvalidParams(format!(
                "slices must be in 0..={} (0: automatic), got {}",
                MAX_SLICES, self.slices
            )));
        }
        if !(self.tol > 0.0 && self.tol < 1e-2) {
            return Err(SpectralError::InvalidParams(format!(
                "tol must lie in (0, 1e-2), got {}",
                self.tol
            )));
        }
        Ok(())
    }
}

impl Default for EigenParams {
    /// k = 100 (the paper's K) with the default shift, tolerance and restart budget.
    fn default() -> Self {
        EigenParams::new(100)
    }
}

/// Counters of one solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EigenStats {
    /// Block Lanczos steps (each applies the operator to one block); 0 on the dense path.
    pub iterations: usize,
    /// Single-vector applications of K⁻¹B (block steps × block width).
    pub operator_applications: usize,
    /// Largest scaled residual ‖Aφ − λBφ‖₂ / ((|λ| + ‖A‖₁)·‖φ‖_B) over the returned pairs
    /// (directly comparable to `EigenParams::tol`).
    pub max_residual: f64,
    /// Wall time of the sparse factorisations (symbolic + every numeric one), seconds.
    pub factor_seconds: f64,
    /// Spectrum slices solved: 1 for a single shift, 0 on the dense path.
    pub slices: usize,
    /// Where the iteration's time went (summed over slices). Wall times, not a function of
    /// the input: never stored (a cached result reads back zeros).
    #[serde(skip)]
    pub phases: EigenPhases,
}

/// Seconds spent in each part of the Lanczos iteration (the factorisation is
/// [`EigenStats::factor_seconds`]): what `csd bench` reports as the eigen breakdown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EigenPhases {
    /// Block solves with the sparse factor (K⁻¹ applied to B^{1/2}-scaled blocks).
    pub solve: f64,
    /// B-orthogonalisation of new blocks against the basis and within the block.
    pub orthogonalise: f64,
    /// Dense EVDs of the projected matrix.
    pub projected_evd: f64,
    /// Ritz vectors V·Y (candidates and kept vectors).
    pub ritz_vectors: f64,
    /// Explicit residual tests ‖Aφ − λBφ‖ of the candidates.
    pub residual_check: f64,
    /// Values of one numeric Cholesky factor (0 on the dense path).
    pub factor_values: usize,
    /// Whether the factor is supernodal (else simplicial).
    pub supernodal: bool,
    /// Restart cycles (Rayleigh–Ritz with an explicit residual test), summed over slices.
    pub cycles: usize,
    /// Cycles ended early because the wanted pairs' estimated residuals met the tolerance.
    pub early_exits: usize,
}

impl EigenPhases {
    /// Sum of the parts.
    pub fn total(&self) -> f64 {
        self.solve
            + self.orthogonalise
            + self.projected_evd
            + self.ritz_vectors
            + self.residual_check
    }

    /// Part-wise sum (slices solved on different threads add up to CPU-like totals).
    pub fn add(&mut self, o: &EigenPhases) {
        self.solve += o.solve;
        self.orthogonalise += o.orthogonalise;
        self.projected_evd += o.projected_evd;
        self.ritz_vectors += o.ritz_vectors;
        self.residual_check += o.residual_check;
        self.factor_values = self.factor_values.max(o.factor_values);
        self.supernodal |= o.supernodal;
        self.cycles += o.cycles;
        self.early_exits += o.early_exits;
    }
}

/// The k smallest eigenpairs of A φ = λ B φ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eigenpairs {
    /// Eigenvalues, ascending (index 0 = λ₀ ≈ 0; PAPER.md counts from λ₁ 1-based where the
    /// reference code does). A near-zero eigenvalue is kept as computed (may be ±1e−12).
    pub values: Vec<f64>,
    /// Number of vertices (rows of each eigenvector).
    pub n: usize,
    /// Column-major n×k: `vectors[j*n..(j+1)*n]` is φ_j, B-orthonormal (φ_iᵀBφ_j = δ_ij).
    pub vectors: Vec<f64>,
    pub stats: EigenStats,
}

impl Eigenpairs {
    /// Number of pairs k.
    pub fn k(&self) -> usize {
        self.values.len()
    }

    /// Eigenvector φ_j (0-based), or `None` if j ≥ k.
    pub fn vector(&self, j: usize) -> Option<&[f64]> {
        self.vectors.get(j * self.n..(j + 1) * self.n)
    }
}

/// The shift actually factorised: σ itself, or, for a tiny negative σ, −10⁻² · 4π/area
/// (4π/area is Weyl's estimate of λ₁, exact for a round sphere). A shift of −1e−5 on a
/// metre-sized mesh makes θ = 1/(λ − σ) of the null space 10⁵ times the others: rounding
/// at that scale then floors the residuals of the higher pairs near the tolerance and
/// the iteration can stagnate. Any σ below λ₀ = 0 gives the same eigenpairs; a σ ≥ 0 is
/// kept as given (and rejected by the factorisation).
pub(crate) fn effective_shift(shift: f64, mass: &[f64]) -> f64 {
    let area: f64 = mass.iter().sum();
    if shift < 0.0 && area > 0.0 && area.is_finite() {
        shift.min(-1e-2 * 4.0 * std::f64::consts::PI / area)
    } else {
        shift
    }
}

/// Validates the Laplacian's shape and values; returns n.
pub(crate) fn check_laplacian(lap: &Laplacian) -> Result<usize, SpectralError> {
    let n = lap.mass.len();
    if n == 0 {
        return Err(SpectralError::EmptyMesh);
    }
    let (rows, cols) = lap.stiffness.shape();
    if rows != n || cols != n {
        return Err(SpectralError::MalformedLaplacian(format!(
            "stiffness is {rows}×{cols} but there are {n} masses"
        )));
    }
    for (vertex, &m) in lap.mass.iter().enumerate() {
        if !m.is_finite() {
            return Err(SpectralError::NonFiniteMass { vertex });
        }
        if m <= 0.0 {
            return Err(SpectralError::IsolatedVertex { vertex });
        }
    }
    let a = SymCsc::new(lap);
    for col in 0..n {
        for p in a.colptr[col]..a.colptr[col + 1] {
            if !a.vals[p].is_finite() {
                return Err(SpectralError::NonFiniteEntry {
                    row: a.rowidx[p],
                    col,
                });
            }
        }
    }
    Ok(n)
}

/// A lower bound on the multiplicity of λ = 0: the connected components of the stiffness
/// graph (i ~ j when A_ij ≠ 0) whose rows all sum to zero, to rounding (|Σ_j A_ij| ≤
/// 1e−8 · Σ_j |A_ij|). Each such component's indicator vector is a null vector of A, and
/// the indicators of different components are B-orthogonal. For the cotangent Laplacian
/// this is exactly the multiplicity (A is positive semi-definite and its null space is
/// the functions constant on each connected component of the mesh). One pass over A,
/// union–find: O(nnz(A)) time, O(n) memory, no factorisation.
pub(crate) fn null_components(a: &SymCsc) -> usize {
    let n = a.n;
    let mut sets = DisjointSets::new(n);
    let mut zero_sum = vec![true; n];
    for (col, zero) in zero_sum.iter_mut().enumerate() {
        let (lo, hi) = (a.colptr[col], a.colptr[col + 1]);
        let (mut sum, mut abs) = (0.0f64, 0.0f64);
        for (&row, &v) in a.rowidx[lo..hi].iter().zip(&a.vals[lo..hi]) {
            sum += v;
            abs += v.abs();
            if row < col && v != 0.0 {
                sets.union(row, col);
            }
        }
        *zero = sum.abs() <= 1e-8 * abs;
    }
    // A component counts only if every one of its rows sums to zero.
    let mut comp_ok = vec![true; n];
    let mut is_root = vec![false; n];
    for (i, &zero) in zero_sum.iter().enumerate() {
        let r = sets.find(i);
        is_root[r] = true;
        comp_ok[r] &= zero;
    }
    (0..n).filter(|&r| is_root[r] && comp_ok[r]).count()
}

/// Fails with [`SpectralError::TooManyComponents`] when λ = 0 has multiplicity ≥ k
/// ([`null_components`]): the k smallest pairs would then be an arbitrary basis of the null
/// space, and finding them by Krylov iteration inside a cluster of thousands of equal
/// eigenvalues (a triangle soup: one per face) is what made the solver run without bound.
pub(crate) fn check_null_space(lap: &Laplacian, k: usize) -> Result<(), SpectralError> {
    let components = null_components(&SymCsc::new(lap));
    if components >= k {
        return Err(SpectralError::TooManyComponents { components, k });
    }
    Ok(())
}

/// Compressed-column view of the symmetric stiffness. A CSR matrix is read as the CSC of
/// its transpose, which is the same matrix since A is symmetric.
pub(crate) struct SymCsc<'a> {
    pub n: usize,
    pub colptr: Cow<'a, [usize]>,
    pub rowidx: &'a [usize],
    pub vals: &'a [f64],
}

impl<'a> SymCsc<'a> {
    pub fn new(lap: &'a Laplacian) -> Self {
        SymCsc {
            n: lap.stiffness.cols(),
            colptr: lap.stiffness.proper_indptr(),
            rowidx: lap.stiffness.indices(),
            vals: lap.stiffness.data(),
        }
    }

    /// y = A x, as row dot products (column j of the symmetric A is row j): a gather
    /// with one running sum per row vectorises, the column scatter did not.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let (lo, hi) = (self.colptr[i], self.colptr[i + 1]);
            *yi = self.rowidx[lo..hi]
                .iter()
                .zip(&self.vals[lo..hi])
                .map(|(&r, &v)| v * x[r])
                .sum();
        }
    }

    /// ‖A‖₁: the largest absolute column sum (= row sum, A symmetric).
    pub fn norm1(&self) -> f64 {
        (0..self.n)
            .map(|j| {
                self.vals[self.colptr[j]..self.colptr[j + 1]]
                    .iter()
                    .map(|v| v.abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }
}

/// Scaled residual ‖Aφ − λBφ‖₂ / ((|λ| + ‖A‖₁)·‖φ‖_B) given `a_phi` = Aφ.
pub(crate) fn scaled_residual(
    a_phi: &[f64],
    mass: &[f64],
    phi: &[f64],
    lambda: f64,
    norm_a: f64,
) -> f64 {
    let mut r2 = 0.0;
    let mut b2 = 0.0;
    for ((&ap, &m), &p) in a_phi.iter().zip(mass).zip(phi) {
        let r = ap - lambda * m * p;
        r2 += r * r;
        b2 += m * p * p;
    }
    r2.sqrt() / ((lambda.abs() + norm_a) * b2.sqrt())
}

/// Eigenvectors φ = x / √B from working-coordinate columns: columns `cols` of `x` (n rows
/// each, column-major), in that order, each divided entrywise by `sqrt_mass`.
pub(crate) fn unscaled_columns(x: &[f64], n: usize, cols: &[usize], sqrt_mass: &[f64]) -> Vec<f64> {
    let mut vectors = Vec::with_capacity(cols.len() * n);
    for &j in cols {
        vectors.extend(
            x[j * n..(j + 1) * n]
                .iter()
                .zip(sqrt_mass)
                .map(|(x, w)| x / w),
        );
    }
    vectors
}

/// Rayleigh quotient φᵀAφ / φᵀBφ given `a_phi` = Aφ.
pub(crate) fn rayleigh_quotient(a_phi: &[f64], mass: &[f64], phi: &[f64]) -> f64 {
    let mut num = 0.0;
    let mut den = 0.0;
    for ((&ap, &m), &p) in a_phi.iter().zip(mass).zip(phi) {
        num += p * ap;
        den += m * p * p;
    }
    num / den
}

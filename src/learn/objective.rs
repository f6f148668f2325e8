//! The LMNN loss and its gradient (PAPER.md §4), evaluated with preallocated buffers.
//!
//! ε(L) = μ Σ_{i, j⇝i} ‖L(x_i−x_j)‖² + (1−μ) Σ_{i, j⇝i} Σ_{l: y_l≠y_i} [1 + ‖L(x_i−x_j)‖² − ‖L(x_i−x_l)‖²]_+
//!
//! Indices are 0-based. Impostors are found afresh at every evaluation in the current
//! embedding, restricted to the margin: l is a candidate for anchor i only when
//! ‖L(x_i−x_l)‖² < max_{j⇝i} ‖L(x_i−x_j)‖² + 1; every triplet outside that set has a
//! non-positive hinge, so the restriction leaves ε unchanged.
//!
//! Gradient: ∂ε/∂L = 2 L Σ_{a,b} w_ab (x_a−x_b)(x_a−x_b)ᵀ with w_ij += μ for each target pair,
//! and for each active triplet (i, j, l) w_ij += 1−μ, w_il −= 1−μ. With S = W + Wᵀ and the graph
//! Laplacian C = diag(S·1) − S this is 2 L Xᵀ C X = 2 (C Z)ᵀ X with Z = X Lᵀ: dense products
//! of sizes n×m, n×n and m×d only, no d×d outer products. C Z is accumulated pair by pair
//! when few pairs carry weight, else as one dense product.
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// Loss value at one L and the number of active triplets (positive hinge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Eval {
    pub loss: f64,
    pub active: usize,
}

/// Pair-weight lists with at most n²/SPARSE_DIVISOR entries use the sparse gradient path.
const SPARSE_DIVISOR: usize = 16;

/// The fixed data of one LMNN problem plus reusable work buffers.
pub(crate) struct Objective {
    /// Training rows (n × d, row-major), centred: ε and its gradient depend on differences only,
    /// and centring keeps the Gram-based distances well conditioned.
    x: Vec<f64>,
    n: usize,
    d: usize,
    m: usize,
    labels: Vec<usize>,
    /// Target neighbours, n × k row-major: `targets[i*k + a]` is the a-th target of i.
    targets: Vec<usize>,
    k: usize,
    mu: f64,
    /// Z = X Lᵀ (n × m).
    z: Vec<f64>,
    /// Z Zᵀ (n × n), then reused for the Laplacian C on the dense gradient path.
    gram: Vec<f64>,
    /// ‖z_i‖² (n).
    sq: Vec<f64>,
    /// Squared embedded distances to the targets (n × k).
    dt: Vec<f64>,
    /// Active triplets per target pair (n × k).
    count_target: Vec<u32>,
    /// (anchor i, impostor l, active triplets) for every pair with at least one.
    imp: Vec<(usize, usize, u32)>,
    /// C Z (n × m), and one difference row z_a − z_b (m).
    y: Vec<f64>,
    diff: Vec<f64>,
    /// Largest number of weighted pairs for which C Z is accumulated pair by pair rather
    /// than as a dense product.
    sparse_limit: usize,
}

impl Objective {
    /// `x` (n×d row-major, already centred, n = `labels.len()`), `targets` (n×k), output
    /// dimension `m`. The caller has validated the sizes.
    pub(crate) fn new(
        x: Vec<f64>,
        d: usize,
        m: usize,
        labels: Vec<usize>,
        targets: Vec<usize>,
        k: usize,
        mu: f64,
    ) -> Self {
        let n = labels.len();
        Objective {
            x,
            n,
            d,
            m,
            labels,
            targets,
            k,
            mu,
            z: vec![0.0; n * m],
            gram: vec![0.0; n * n],
            sq: vec![0.0; n],
            dt: vec![0.0; n * k],
            count_target: vec![0; n * k],
            imp: Vec::new(),
            y: vec![0.0; n * m],
            diff: vec![0.0; m],
            sparse_limit: n * n / SPARSE_DIVISOR,
        }
    }

    /// Number of entries of L (m·d).
    #[cfg(test)]
    pub(crate) fn param_len(&self) -> usize {
        self.m * self.d
    }

    /// ε(L) for `l` (m×d row-major); when `grad` is given (length m·d) it receives ∂ε/∂L,
    /// row-major. Deterministic: fixed loop orders, faer products with `Par::Seq`.
    pub(crate) fn eval(&mut self, l: &[f64], grad: Option<&mut [f64]>) -> Eval {
        let (n, d, m, k) = (self.n, self.d, self.m, self.k);
        let xm = MatRef::from_row_major_slice(&self.x, n, d);
        let lm = MatRef::from_row_major_slice(l, m, d);
        {
            let zm = MatMut::from_row_major_slice_mut(&mut self.z, n, m);
            matmul(zm, Accum::Replace, xm, lm.transpose(), 1.0, Par::Seq);
        }
        {
            let zr = MatRef::from_row_major_slice(&self.z, n, m);
            let gm = MatMut::from_row_major_slice_mut(&mut self.gram, n, n);
            matmul(gm, Accum::Replace, zr, zr.transpose(), 1.0, Par::Seq);
        }
        for i in 0..n {
            self.sq[i] = self.gram[i * n + i];
        }
        // ‖z_i − z_b‖² = ‖z_i‖² + ‖z_b‖² − 2 z_i·z_b, always from anchor i's Gram row (so
        // target and impostor distances of one anchor are consistent), clamped at 0.
        let mut pull = 0.0;
        for i in 0..n {
            let row = &self.gram[i * n..(i + 1) * n];
            for a in 0..k {
                let j = self.targets[i * k + a];
                let v = (self.sq[i] + self.sq[j] - 2.0 * row[j]).max(0.0);
                self.dt[i * k + a] = v;
                pull += v;
            }
        }

        self.count_target.fill(0);
        self.imp.clear();
        let mut push = 0.0;
        let mut active = 0usize;
        for i in 0..n {
            let row = &self.gram[i * n..(i + 1) * n];
            let dti = &self.dt[i * k..(i + 1) * k];
            let cti = &mut self.count_target[i * k..(i + 1) * k];
            let radius = dti.iter().fold(f64::NEG_INFINITY, |r, &v| r.max(v)) + 1.0;
            let (yi, sqi) = (self.labels[i], self.sq[i]);
            for (l, (&g, &sql)) in row.iter().zip(&self.sq).enumerate() {
                let dil = (sqi + sql - 2.0 * g).max(0.0);
                if dil >= radius || self.labels[l] == yi {
                    continue;
                }
                let mut cnt = 0u32;
                for (&dij, c) in dti.iter().zip(cti.iter_mut()) {
                    let h = 1.0 + dij - dil;
                    if h > 0.0 {
                        push += h;
                        cnt += 1;
                        *c += 1;
                    }
                }
                if cnt > 0 {
                    active += cnt as usize;
                    self.imp.push((i, l, cnt));
                }
            }
        }
        let loss = self.mu * pull + (1.0 - self.mu) * push;

        if let Some(g) = grad {
            self.gradient(g);
        }
        Eval { loss, active }
    }

    /// Writes ∂ε/∂L = 2 (C Z)ᵀ X into `g`, from the active sets of the last evaluation.
    fn gradient(&mut self, g: &mut [f64]) {
        let (n, d, m, k) = (self.n, self.d, self.m, self.k);
        let push_w = 1.0 - self.mu;
        let pairs = n * k + self.imp.len();
        // Directed pair weights w_ab: targets μ + (1−μ)·#active, impostors −(1−μ)·#active.
        let targets = &self.targets;
        let count_target = &self.count_target;
        let weights = (0..n * k)
            .map(|e| {
                (
                    e / k,
                    targets[e],
                    self.mu + push_w * f64::from(count_target[e]),
                )
            })
            .chain(
                self.imp
                    .iter()
                    .map(|&(i, l, c)| (i, l, -push_w * f64::from(c))),
            );
        if pairs <= self.sparse_limit {
            // (C Z)_a = Σ_b S_ab (z_a − z_b), S = W + Wᵀ: two row updates per weight.
            self.y.fill(0.0);
            for (a, b, w) in weights {
                for ((t, za), zb) in self
                    .diff
                    .iter_mut()
                    .zip(&self.z[a * m..(a + 1) * m])
                    .zip(&self.z[b * m..(b + 1) * m])
                {
                    *t = w * (za - zb);
                }
                for (ya, t) in self.y[a * m..(a + 1) * m].iter_mut().zip(&self.diff) {
                    *ya += t;
                }
                for (yb, t) in self.y[b * m..(b + 1) * m].iter_mut().zip(&self.diff) {
                    *yb -= t;
                }
            }
        } else {
            // Dense Laplacian C = diag(S·1) − S in the Gram buffer, then Y = C Z.
            let c = &mut self.gram;
            c.fill(0.0);
            for (a, b, w) in weights {
                c[a * n + b] -= w;
                c[b * n + a] -= w;
                c[a * n + a] += w;
                c[b * n + b] += w;
            }
            let cm = MatRef::from_row_major_slice(c, n, n);
            let zr = MatRef::from_row_major_slice(&self.z, n, m);
            let ym = MatMut::from_row_major_slice_mut(&mut self.y, n, m);
            matmul(ym, Accum::Replace, cm, zr, 1.0, Par::Seq);
        }
        let yr = MatRef::from_row_major_slice(&self.y, n, m);
        let xm = MatRef::from_row_major_slice(&self.x, n, d);
        let gm = MatMut::from_row_major_slice_mut(g, m, d);
        matmul(gm, Accum::Replace, yr.transpose(), xm, 2.0, Par::Seq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::lmnn::target_neighbours;
    use crate::learn::pca::centre_rows;
    use crate::linalg::Matrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    struct Case {
        x: Matrix,
        labels: Vec<usize>,
        targets: Vec<usize>,
        k: usize,
        m: usize,
    }

    fn case(seed: u64) -> Case {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (per, classes, d, k, m) = (4, 3, 5, 2, 3);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for c in 0..classes {
            for _ in 0..per {
                let row: Vec<f64> = (0..d)
                    .map(|j| if j == c { 1.0 } else { 0.0 } + rng.random_range(-0.6..0.6))
                    .collect();
                rows.push(row);
                labels.push(c);
            }
        }
        let x = Matrix::from_rows(&rows).expect("rectangular");
        let targets = target_neighbours(&x, &labels, k);
        Case {
            x,
            labels,
            targets,
            k,
            m,
        }
    }

    fn objective(c: &Case, mu: f64) -> Objective {
        Objective::new(
            centre_rows(&c.x),
            c.x.cols,
            c.m,
            c.labels.clone(),
            c.targets.clone(),
            c.k,
            mu,
        )
    }

    /// ε(L) straight from PAPER.md §4: every triplet, no margin restriction, explicit L(x_i−x_j).
    fn brute_loss(c: &Case, l: &[f64], mu: f64) -> (f64, usize) {
        let (n, d, m) = (c.x.rows, c.x.cols, c.m);
        let emb_dist = |a: usize, b: usize| -> f64 {
            (0..m)
                .map(|r| {
                    let v: f64 = (0..d)
                        .map(|j| l[r * d + j] * (c.x.get(a, j) - c.x.get(b, j)))
                        .sum();
                    v * v
                })
                .sum()
        };
        let (mut pull, mut push, mut active) = (0.0, 0.0, 0usize);
        for i in 0..n {
            for a in 0..c.k {
                let j = c.targets[i * c.k + a];
                let dij = emb_dist(i, j);
                pull += dij;
                for lz in 0..n {
                    if c.labels[lz] != c.labels[i] {
                        let h = 1.0 + dij - emb_dist(i, lz);
                        if h > 0.0 {
                            push += h;
                            active += 1;
                        }
                    }
                }
            }
        }
        (mu * pull + (1.0 - mu) * push, active)
    }

    /// Smallest |hinge argument| over all triplets: how far L is from a kink of ε.
    fn kink_distance(c: &Case, l: &[f64]) -> f64 {
        let (n, d, m) = (c.x.rows, c.x.cols, c.m);
        let emb_dist = |a: usize, b: usize| -> f64 {
            (0..m)
                .map(|r| {
                    let v: f64 = (0..d)
                        .map(|j| l[r * d + j] * (c.x.get(a, j) - c.x.get(b, j)))
                        .sum();
                    v * v
                })
                .sum()
        };
        let mut best = f64::INFINITY;
        for i in 0..n {
            for a in 0..c.k {
                let dij = emb_dist(i, c.targets[i * c.k + a]);
                for lz in 0..n {
                    if c.labels[lz] != c.labels[i] {
                        best = best.min((1.0 + dij - emb_dist(i, lz)).abs());
                    }
                }
            }
        }
        best
    }

    fn random_l(seed: u64, len: usize, scale: f64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..len)
            .map(|_| scale * rng.random_range(-1.0..1.0))
            .collect()
    }

    #[test]
    fn loss_matches_brute_force_formula() {
        let c = case(7);
        for (seed, scale, mu) in [(1, 0.5, 0.5), (2, 2.0, 0.5), (3, 8.0, 0.3), (4, 1.0, 1.0)] {
            let mut obj = objective(&c, mu);
            let l = random_l(seed, obj.param_len(), scale);
            let got = obj.eval(&l, None);
            let (want, want_active) = brute_loss(&c, &l, mu);
            assert!(
                (got.loss - want).abs() <= 1e-10 * want.abs().max(1.0),
                "{} vs {want}",
                got.loss
            );
            assert_eq!(got.active, want_active);
        }
    }

    #[test]
    fn gradient_matches_central_differences_on_both_paths() {
        let c = case(11);
        let mut obj = objective(&c, 0.5);
        let l = random_l(5, obj.param_len(), 1.5);
        // The hinge must be away from its kinks for ε to be differentiable at l, and the
        // chosen point must exercise both active and inactive triplets.
        assert!(
            kink_distance(&c, &l) > 1e-3,
            "random L lies too close to a kink"
        );
        let mut grads = Vec::new();
        for limit in [0, usize::MAX] {
            obj.sparse_limit = limit;
            let mut g = vec![0.0; obj.param_len()];
            let e = obj.eval(&l, Some(&mut g));
            assert!(
                e.active > 0 && e.active < c.x.rows * c.k * 8,
                "active = {}",
                e.active
            );
            grads.push(g);
        }
        let h = 1e-6;
        let mut fd = vec![0.0; l.len()];
        for p in 0..l.len() {
            let mut lp = l.clone();
            lp[p] += h;
            let fp = obj.eval(&lp, None).loss;
            lp[p] -= 2.0 * h;
            let fm = obj.eval(&lp, None).loss;
            fd[p] = (fp - fm) / (2.0 * h);
        }
        for g in &grads {
            let diff: f64 = g
                .iter()
                .zip(&fd)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            let norm: f64 = g.iter().map(|a| a * a).sum::<f64>().sqrt();
            assert!(norm > 1.0);
            assert!(
                diff / norm < 1e-5,
                "relative gradient error {}",
                diff / norm
            );
        }
        // Dense (Laplacian product) and sparse (pair by pair) paths agree to rounding.
        for (a, b) in grads[0].iter().zip(&grads[1]) {
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0));
        }
    }

    #[test]
    fn pull_only_gradient_is_analytic() {
        // μ = 1: ε = Σ ‖L(x_i−x_j)‖², so ∂ε/∂L = 2 L Σ (x_i−x_j)(x_i−x_j)ᵀ exactly.
        let c = case(3);
        let mut obj = objective(&c, 1.0);
        let l = random_l(9, obj.param_len(), 1.0);
        let mut g = vec![0.0; obj.param_len()];
        obj.eval(&l, Some(&mut g));
        let (d, m) = (c.x.cols, c.m);
        let mut a = vec![0.0; d * d];
        for i in 0..c.x.rows {
            for t in 0..c.k {
                let j = c.targets[i * c.k + t];
                for p in 0..d {
                    for q in 0..d {
                        a[p * d + q] +=
                            (c.x.get(i, p) - c.x.get(j, p)) * (c.x.get(i, q) - c.x.get(j, q));
                    }
                }
            }
        }
        for r in 0..m {
            for q in 0..d {
                let want: f64 = 2.0 * (0..d).map(|p| l[r * d + p] * a[p * d + q]).sum::<f64>();
                assert!((g[r * d + q] - want).abs() < 1e-10 * want.abs().max(1.0));
            }
        }
    }
}

//! Bayesian optimisation over a box of integers (PAPER.md §4: the hyperparameters k, m, r and
//! the test-time kNN k are chosen by Bayesian optimisation on a validation part): a Gaussian
//! process surrogate with expected improvement, compact and deterministic.
//!
//! Surrogate: coordinates scaled to [0, 1] (fixed dimensions dropped), scores standardised,
//! Matérn 5/2 kernel k(r) = (1 + √5 r/ℓ + 5r²/3ℓ²) exp(−√5 r/ℓ) with unit signal variance and
//! noise variance [`NOISE`] (validation accuracies are noisy and often tied); the length scale
//! ℓ is the one of [`LENGTH_SCALES`] with the largest log marginal likelihood. Acquisition:
//! expected improvement EI = (μ − f* − ξ) Φ(z) + σ φ(z), z = (μ − f* − ξ)/σ, maximised over a
//! seeded candidate set (the whole box when it is small). The first [`BayesOpt::initial`]
//! points are a seeded Latin hypercube. A crate (egobox) was considered: its dependency tree
//! (ndarray, linfa, argmin) is far larger than these ~150 lines for a 12-trial, ≤ 4-d search.
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;

/// Noise variance of the standardised scores.
pub const NOISE: f64 = 1e-2;
/// Candidate length scales of the Matérn kernel (in units of the scaled box).
pub const LENGTH_SCALES: [f64; 7] = [0.08, 0.15, 0.25, 0.4, 0.6, 1.0, 1.6];
/// Exploration margin ξ of expected improvement (standardised units).
pub const XI: f64 = 0.01;

/// An inclusive integer box: dimension j ranges over `lo[j]..=hi[j]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IntBox {
    pub lo: Vec<usize>,
    pub hi: Vec<usize>,
}

impl IntBox {
    /// Number of points in the box (saturating).
    pub fn size(&self) -> usize {
        self.lo
            .iter()
            .zip(&self.hi)
            .fold(1usize, |s, (l, h)| s.saturating_mul(h - l + 1))
    }

    /// Coordinates scaled to [0, 1] over the dimensions that are not fixed.
    fn scale(&self, p: &[usize]) -> Vec<f64> {
        p.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .filter(|(_, (l, h))| h > l)
            .map(|(&v, (&l, &h))| (v - l) as f64 / (h - l) as f64)
            .collect()
    }
}

/// Settings of the search.
#[derive(Clone, Debug, PartialEq)]
pub struct BayesOpt {
    /// Total number of evaluations.
    pub trials: usize,
    /// Evaluations from the Latin hypercube before the GP takes over.
    pub initial: usize,
    /// Random candidates scored by EI per step (the whole box when it has fewer points).
    pub candidates: usize,
    pub seed: u64,
}

impl Default for BayesOpt {
    /// 12 trials (the budget), 4 of them space-filling, 4096 candidates.
    fn default() -> Self {
        BayesOpt {
            trials: 12,
            initial: 4,
            candidates: 4096,
            seed: 0,
        }
    }
}

/// A Gaussian process fitted to scaled points and standardised scores.
pub struct Gp {
    x: Vec<Vec<f64>>,
    /// Lower Cholesky factor of K + noise·I, row-major n×n.
    chol: Vec<f64>,
    alpha: Vec<f64>,
    pub length: f64,
    mean: f64,
    std: f64,
}

fn matern52(a: &[f64], b: &[f64], length: f64) -> f64 {
    let r = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f64>()
        .sqrt();
    let s = 5f64.sqrt() * r / length;
    (1.0 + s + s * s / 3.0) * (-s).exp()
}

/// Cholesky factor (lower, row-major) of a symmetric positive definite n×n matrix.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|t| l[i * n + t] * l[j * n + t]).sum();
            let v = a[i * n + j] - s;
            if i == j {
                if v <= 0.0 || !v.is_finite() {
                    return None;
                }
                l[i * n + i] = v.sqrt();
            } else {
                l[i * n + j] = v / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solves L v = b (forward substitution).
fn forward(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut v = vec![0.0; n];
    for i in 0..n {
        let s: f64 = (0..i).map(|t| l[i * n + t] * v[t]).sum();
        v[i] = (b[i] - s) / l[i * n + i];
    }
    v
}

/// Solves Lᵀ v = b (back substitution).
fn backward(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut v = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|t| l[t * n + i] * v[t]).sum();
        v[i] = (b[i] - s) / l[i * n + i];
    }
    v
}

impl Gp {
    /// Fits the GP to (scaled point, score) pairs; `None` if there are none.
    pub fn fit(x: Vec<Vec<f64>>, y: &[f64]) -> Option<Gp> {
        let n = y.len();
        if n == 0 || x.len() != n {
            return None;
        }
        let mean = y.iter().sum::<f64>() / n as f64;
        let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
        let std = if var > 1e-24 { var.sqrt() } else { 1.0 };
        let ys: Vec<f64> = y.iter().map(|v| (v - mean) / std).collect();
        let mut best: Option<(f64, Gp)> = None;
        for &length in &LENGTH_SCALES {
            let mut k = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    k[i * n + j] = matern52(&x[i], &x[j], length);
                }
                k[i * n + i] += NOISE;
            }
            let Some(chol) = cholesky(&k, n) else {
                continue;
            };
            let alpha = backward(&chol, n, &forward(&chol, n, &ys));
            // log p(y) = −½ yᵀα − Σ log L_ii − n/2 log 2π (the constant is dropped).
            let lml = -0.5 * ys.iter().zip(&alpha).map(|(a, b)| a * b).sum::<f64>()
                - (0..n).map(|i| chol[i * n + i].ln()).sum::<f64>();
            if best.as_ref().is_none_or(|(b, _)| lml > *b) {
                best = Some((
                    lml,
                    Gp {
                        x: x.clone(),
                        chol,
                        alpha,
                        length,
                        mean,
                        std,
                    },
                ));
            }
        }
        best.map(|(_, g)| g)
    }

    /// Posterior mean and standard deviation at a scaled point, in standardised units.
    pub fn predict_std(&self, p: &[f64]) -> (f64, f64) {
        let n = self.x.len();
        let ks: Vec<f64> = self
            .x
            .iter()
            .map(|xi| matern52(xi, p, self.length))
            .collect();
        let mu = ks.iter().zip(&self.alpha).map(|(a, b)| a * b).sum::<f64>();
        let v = forward(&self.chol, n, &ks);
        let var = (1.0 - v.iter().map(|a| a * a).sum::<f64>()).max(0.0);
        (mu, var.sqrt())
    }

    /// Posterior mean and standard deviation in the units of the scores.
    pub fn predict(&self, p: &[f64]) -> (f64, f64) {
        let (m, s) = self.predict_std(p);
        (self.mean + self.std * m, self.std * s)
    }

    /// The largest standardised training score (f* of EI).
    fn best_std(&self, y: &[f64]) -> f64 {
        y.iter()
            .map(|v| (v - self.mean) / self.std)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Standard normal density and distribution function.
fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}
fn big_phi(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// Expected improvement over `best` of a normal posterior (μ, σ) with margin ξ.
pub fn expected_improvement(mu: f64, sigma: f64, best: f64, xi: f64) -> f64 {
    let d = mu - best - xi;
    if sigma <= 1e-12 {
        return d.max(0.0);
    }
    let z = d / sigma;
    d * big_phi(z) + sigma * phi(z)
}

impl BayesOpt {
    /// The next point to evaluate, given the points evaluated so far and their scores
    /// (higher is better). Never repeats an evaluated point while the box has others; the
    /// result depends only on (self, space, history).
    pub fn propose(&self, space: &IntBox, history: &[(Vec<usize>, f64)]) -> Vec<usize> {
        let seen: HashSet<&[usize]> = history.iter().map(|(p, _)| p.as_slice()).collect();
        let t = history.len();
        if t < self.initial {
            let p = self.latin_point(space, t);
            if !seen.contains(p.as_slice()) {
                return p;
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ (0x9e37_79b9_7f4a_7c15 ^ t as u64));
        let mut cands: Vec<Vec<usize>> = Vec::new();
        if space.size() <= self.candidates {
            enumerate(space, &mut cands);
        } else {
            for _ in 0..self.candidates {
                cands.push(
                    space
                        .lo
                        .iter()
                        .zip(&space.hi)
                        .map(|(&l, &h)| rng.random_range(l..=h))
                        .collect(),
                );
            }
            // The neighbours of the best point, for local refinement.
            if let Some((b, _)) = history
                .iter()
                .rev()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(p, s)| (p.clone(), s))
            {
                for j in 0..b.len() {
                    for step in [1usize, 2, 4, 8] {
                        if b[j] >= space.lo[j] + step {
                            let mut q = b.clone();
                            q[j] -= step;
                            cands.push(q);
                        }
                        if b[j] + step <= space.hi[j] {
                            let mut q = b.clone();
                            q[j] += step;
                            cands.push(q);
                        }
                    }
                }
            }
        }
        cands.retain(|c| !seen.contains(c.as_slice()));
        if cands.is_empty() {
            // Everything (sampled) was evaluated: fall back to a fresh random point.
            return space
                .lo
                .iter()
                .zip(&space.hi)
                .map(|(&l, &h)| rng.random_range(l..=h))
                .collect();
        }
        let ys: Vec<f64> = history.iter().map(|h| h.1).collect();
        let gp = Gp::fit(history.iter().map(|(p, _)| space.scale(p)).collect(), &ys);
        let Some(gp) = gp else {
            return cands.swap_remove(0);
        };
        let best = gp.best_std(&ys);
        let mut pick = 0usize;
        let mut pick_ei = f64::NEG_INFINITY;
        for (i, c) in cands.iter().enumerate() {
            let (mu, s) = gp.predict_std(&space.scale(c));
            let ei = expected_improvement(mu, s, best, XI);
            if ei > pick_ei {
                pick_ei = ei;
                pick = i;
            }
        }
        cands.swap_remove(pick)
    }

    /// Point `t` of a seeded Latin hypercube with `initial` strata per dimension.
    fn latin_point(&self, space: &IntBox, t: usize) -> Vec<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let n = self.initial.max(1);
        let mut out = Vec::with_capacity(space.lo.len());
        for (&l, &h) in space.lo.iter().zip(&space.hi) {
            let mut perm: Vec<usize> = (0..n).collect();
            perm.shuffle(&mut rng);
            let u: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
            let width = (h - l + 1) as f64;
            let f = (perm[t % n] as f64 + u[t % n]) / n as f64;
            out.push((l + (f * width) as usize).min(h));
        }
        out
    }

    /// Runs the whole search: `min(trials, box size)` evaluations of `eval` at the proposed
    /// points, in order. Returns the history (point, score).
    pub fn run<E>(
        &self,
        space: &IntBox,
        mut eval: impl FnMut(&[usize]) -> Result<f64, E>,
    ) -> Result<Vec<(Vec<usize>, f64)>, E> {
        let mut history: Vec<(Vec<usize>, f64)> = Vec::new();
        for _ in 0..self.trials.min(space.size()) {
            let p = self.propose(space, &history);
            let s = eval(&p)?;
            history.push((p, s));
        }
        Ok(history)
    }
}

/// Every point of the box, in lexicographic order.
fn enumerate(space: &IntBox, out: &mut Vec<Vec<usize>>) {
    let mut cur = space.lo.clone();
    loop {
        out.push(cur.clone());
        let mut j = cur.len();
        loop {
            if j == 0 {
                return;
            }
            j -= 1;
            if cur[j] < space.hi[j] {
                cur[j] += 1;
                cur[j + 1..].copy_from_slice(&space.lo[j + 1..]);
                break;
            }
        }
    }
}

/// Index of the best trial: highest score, earliest on ties.
pub fn best_trial(history: &[(Vec<usize>, f64)]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, (_, s)) in history.iter().enumerate() {
        if best.is_none_or(|b| *s > history[b].1) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_improvement_closed_forms() {
        // μ = f*, σ = 1, ξ = 0: EI = φ(0) = 1/√(2π).
        let v = expected_improvement(0.0, 1.0, 0.0, 0.0);
        assert!((v - 0.398_942_280_401_432_7).abs() < 1e-12, "{v}");
        // Far above the best: EI ≈ μ − f*; no uncertainty: max(μ − f* − ξ, 0).
        assert!((expected_improvement(10.0, 1.0, 0.0, 0.0) - 10.0).abs() < 1e-9);
        assert_eq!(expected_improvement(-1.0, 0.0, 0.0, 0.0), 0.0);
        // EI grows with σ at fixed mean.
        assert!(
            expected_improvement(0.0, 2.0, 0.5, 0.0) > expected_improvement(0.0, 1.0, 0.5, 0.0)
        );
        // Φ(1.96) ≈ 0.975.
        assert!((big_phi(1.96) - 0.975_002_104_851_780).abs() < 1e-9);
    }

    #[test]
    fn gp_interpolates_and_is_uncertain_far_away() {
        let x: Vec<Vec<f64>> = [0.0, 0.25, 0.5, 0.75, 1.0]
            .iter()
            .map(|&v| vec![v])
            .collect();
        let y: Vec<f64> = x.iter().map(|p| (3.0 * p[0]).sin()).collect();
        let gp = Gp::fit(x.clone(), &y).unwrap();
        for (p, &v) in x.iter().zip(&y) {
            let (m, s) = gp.predict(p);
            assert!((m - v).abs() < 0.05, "mean {m} vs {v}");
            assert!(s < 0.1, "std {s}");
        }
        // Between samples the mean is smooth, far outside the std grows.
        let (m, _) = gp.predict(&[0.375]);
        assert!((m - (3.0f64 * 0.375).sin()).abs() < 0.1, "{m}");
        let (_, far) = gp.predict(&[5.0]);
        let (_, near) = gp.predict(&[0.5]);
        assert!(far > 10.0 * near, "{far} vs {near}");
    }

    #[test]
    fn finds_the_peak_of_a_smooth_function_and_never_repeats() {
        let space = IntBox {
            lo: vec![1, 2, 10],
            hi: vec![15, 150, 200],
        };
        let f = |p: &[usize]| {
            let a = (p[0] as f64 - 4.0) / 14.0;
            let b = (p[1] as f64 - 60.0) / 148.0;
            let c = (p[2] as f64 - 120.0) / 190.0;
            1.0 - (a * a + b * b + c * c)
        };
        let bo = BayesOpt {
            seed: 3,
            ..BayesOpt::default()
        };
        let h = bo.run(&space, |p| Ok::<f64, ()>(f(p))).unwrap();
        assert_eq!(h.len(), 12);
        let distinct: HashSet<&Vec<usize>> = h.iter().map(|(p, _)| p).collect();
        assert_eq!(distinct.len(), 12);
        for (p, _) in &h {
            for ((v, lo), hi) in p.iter().zip(&space.lo).zip(&space.hi) {
                assert!(lo <= v && v <= hi);
            }
        }
        let best = h[best_trial(&h).unwrap()].1;
        // The best of the 4 space-filling points is beaten by the GP-guided ones.
        let init_best = h[..4].iter().map(|x| x.1).fold(f64::MIN, f64::max);
        assert!(best > init_best, "{best} vs {init_best}");
        assert!(best > 0.97, "best {best}, history {h:?}");
        // Deterministic.
        assert_eq!(bo.run(&space, |p| Ok::<f64, ()>(f(p))).unwrap(), h);
    }

    #[test]
    fn small_box_is_enumerated_and_exhausted() {
        let space = IntBox {
            lo: vec![1, 5],
            hi: vec![3, 5],
        };
        assert_eq!(space.size(), 3);
        let h = BayesOpt::default()
            .run(&space, |p| Ok::<f64, ()>(-(p[0] as f64)))
            .unwrap();
        let mut pts: Vec<Vec<usize>> = h.iter().map(|x| x.0.clone()).collect();
        pts.sort();
        assert_eq!(pts, vec![vec![1, 5], vec![2, 5], vec![3, 5]]);
        assert_eq!(h[best_trial(&h).unwrap()].0, vec![1, 5]);
    }
}

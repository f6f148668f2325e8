//! Limited-memory BFGS with a strong-Wolfe line search (Nocedal & Wright, Numerical
//! Optimization, 2nd ed., Alg. 7.4 two-loop recursion, Alg. 3.5/3.6 bracketing and zoom with
//! safeguarded cubic interpolation), on flat `f64` vectors with preallocated buffers.
//!
//! Used instead of argmin's L-BFGS (tried first) because argmin's `Vec<f64>` arithmetic
//! allocates a fresh vector for nearly every operation: on LMNN's 44×150 = 6600 parameters its
//! optimiser overhead alone was about 0.2 ms per iteration (22 ms for 100 iterations on a
//! trivial objective, against 8–10 ms here), as much as all the loss evaluations of a fit.
//! This version allocates only while its history fills up and gives bit-identical results
//! run to run on one machine.
use std::collections::VecDeque;

use faer::linalg::matmul::dot::inner_prod;
use faer::{ColRef, Conj, RowRef};

/// Settings of one minimisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LbfgsConfig {
    /// Number of stored correction pairs.
    pub memory: usize,
    /// Maximum number of iterations (accepted steps).
    pub max_iter: usize,
    /// Stop once ‖∇f‖₂ ≤ grad_tol.
    pub grad_tol: f64,
    /// Sufficient-decrease constant c1 and curvature constant c2 (0 < c1 < c2 < 1).
    pub c1: f64,
    pub c2: f64,
    /// Maximum number of function evaluations within one line search.
    pub max_line_evals: usize,
}

impl Default for LbfgsConfig {
    /// memory 10, c1 = 1e-4, c2 = 0.9, 20 evaluations per line search (scipy's L-BFGS-B
    /// defaults, which the author's pylmnn uses).
    fn default() -> Self {
        LbfgsConfig {
            memory: 10,
            max_iter: 100,
            grad_tol: 1e-7,
            c1: 1e-4,
            c2: 0.9,
            max_line_evals: 20,
        }
    }
}

/// Why the minimisation stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stop {
    /// `max_iter` iterations were performed.
    MaxIter,
    /// ‖∇f‖ ≤ grad_tol.
    Converged,
    /// The line search found no point with a lower value along the search direction.
    LineSearch,
    /// f or ∇f at the current point is not finite.
    NonFinite,
}

/// Result of [`minimize`]: the best point found and how it was reached.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LbfgsResult {
    pub x: Vec<f64>,
    pub f: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub stop: Stop,
}

/// Dot product aᵀb (faer's SIMD kernel; fixed reduction order for a given machine).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    inner_prod(
        RowRef::from_slice(a),
        Conj::No,
        ColRef::from_slice(b),
        Conj::No,
    )
}

/// y ← y + a·x.
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Minimiser of the cubic interpolating (a, fa, ga) and (b, fb, gb), safeguarded into the
/// middle 80 % of the interval between a and b; bisection when the cubic has no minimiser.
fn cubic_step(a: f64, fa: f64, ga: f64, b: f64, fb: f64, gb: f64) -> f64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let w = hi - lo;
    let mid = 0.5 * (lo + hi);
    let d1 = ga + gb - 3.0 * (fa - fb) / (a - b);
    let disc = d1 * d1 - ga * gb;
    if disc.is_nan() || disc < 0.0 || !d1.is_finite() {
        return mid;
    }
    let d2 = (b - a).signum() * disc.sqrt();
    let den = gb - ga + 2.0 * d2;
    if den == 0.0 || !den.is_finite() {
        return mid;
    }
    let t = b - (b - a) * (gb + d2 - d1) / den;
    if !t.is_finite() {
        return mid;
    }
    t.clamp(lo + 0.1 * w, hi - 0.1 * w)
}

/// Work buffers of the line search: trial point/gradient and the best Armijo point so far.
struct LineBuffers {
    xt: Vec<f64>,
    gt: Vec<f64>,
    xlo: Vec<f64>,
    glo: Vec<f64>,
}

/// Outcome of one line search along `d` from `x` (value `f0`, slope `dg0` < 0).
enum LineOutcome {
    /// A point satisfying the strong Wolfe conditions, in `xlo`/`glo`, with its value.
    Wolfe(f64),
    /// Only sufficient decrease could be reached within the budget (point in `xlo`/`glo`).
    Armijo(f64),
    /// No point with sufficient decrease was found.
    Failed,
}

/// Strong-Wolfe line search (Nocedal & Wright Alg. 3.5 with zoom Alg. 3.6): finds α with
/// f(x+αd) ≤ f0 + c1 α dg0 and |∇f(x+αd)·d| ≤ c2 |dg0|, starting from `alpha0`.
#[allow(clippy::too_many_arguments)]
fn line_search<F: FnMut(&[f64], &mut [f64]) -> f64>(
    fg: &mut F,
    x: &[f64],
    d: &[f64],
    f0: f64,
    dg0: f64,
    alpha0: f64,
    cfg: &LbfgsConfig,
    buf: &mut LineBuffers,
    evals: &mut usize,
) -> LineOutcome {
    let mut eval_at = |alpha: f64, buf: &mut LineBuffers, evals: &mut usize| -> (f64, f64) {
        for ((xt, xi), di) in buf.xt.iter_mut().zip(x).zip(d) {
            *xt = xi + alpha * di;
        }
        let f = fg(&buf.xt, &mut buf.gt);
        *evals += 1;
        (f, dot(&buf.gt, d))
    };
    let armijo = |alpha: f64, f: f64| f <= f0 + cfg.c1 * alpha * dg0;
    let curvature = |dg: f64| dg.abs() <= -cfg.c2 * dg0;
    let keep_lo = |buf: &mut LineBuffers| {
        std::mem::swap(&mut buf.xt, &mut buf.xlo);
        std::mem::swap(&mut buf.gt, &mut buf.glo);
    };

    // Bracketing phase. (lo = the last point with sufficient decrease and a lower value.)
    let (mut a_lo, mut f_lo, mut g_lo) = (0.0, f0, dg0);
    let mut have_lo = false;
    let mut alpha = alpha0;
    let mut used = 0usize;
    let (mut a_hi, mut f_hi, mut g_hi);
    loop {
        if used >= cfg.max_line_evals {
            return if have_lo {
                LineOutcome::Armijo(f_lo)
            } else {
                LineOutcome::Failed
            };
        }
        used += 1;
        let (f, dg) = eval_at(alpha, buf, evals);
        if !f.is_finite() || !armijo(alpha, f) || (have_lo && f >= f_lo) {
            (a_hi, f_hi, g_hi) = (alpha, f, dg);
            break;
        }
        if curvature(dg) {
            keep_lo(buf);
            return LineOutcome::Wolfe(f);
        }
        if dg >= 0.0 {
            // Minimum bracketed between this point (new lo) and the previous lo.
            (a_hi, f_hi, g_hi) = (a_lo, f_lo, g_lo);
            (a_lo, f_lo, g_lo) = (alpha, f, dg);
            keep_lo(buf);
            have_lo = true;
            break;
        }
        (a_lo, f_lo, g_lo) = (alpha, f, dg);
        keep_lo(buf);
        have_lo = true;
        alpha *= 4.0;
    }

    // Zoom phase: the interval between a_lo and a_hi contains a strong-Wolfe point.
    loop {
        if used >= cfg.max_line_evals || (a_hi - a_lo).abs() <= 1e-14 * a_lo.abs().max(a_hi.abs()) {
            return if have_lo {
                LineOutcome::Armijo(f_lo)
            } else {
                LineOutcome::Failed
            };
        }
        let alpha = if f_hi.is_finite() {
            cubic_step(a_lo, f_lo, g_lo, a_hi, f_hi, g_hi)
        } else {
            0.5 * (a_lo + a_hi)
        };
        used += 1;
        let (f, dg) = eval_at(alpha, buf, evals);
        if !f.is_finite() || !armijo(alpha, f) || f >= f_lo {
            (a_hi, f_hi, g_hi) = (alpha, f, dg);
            continue;
        }
        if curvature(dg) {
            keep_lo(buf);
            return LineOutcome::Wolfe(f);
        }
        if dg * (a_hi - a_lo) >= 0.0 {
            (a_hi, f_hi, g_hi) = (a_lo, f_lo, g_lo);
        }
        (a_lo, f_lo, g_lo) = (alpha, f, dg);
        keep_lo(buf);
        have_lo = true;
    }
}

/// Minimises f from `x0` by L-BFGS. `fg(x, g)` returns f(x) and writes ∇f(x) into `g`.
///
/// Iteration: d = −H∇f by the two-loop recursion (H₀ = γI, γ = sᵀy/yᵀy of the newest pair;
/// d = −∇f with no history or when H∇f is not a descent direction), then the strong-Wolfe line
/// search from α = 1 (α = 1/‖∇f‖ on a steepest-descent step, so that it has unit length). A
/// pair (s, y) is stored only when sᵀy > 0 (always true after a Wolfe step; guards steps that
/// only reached sufficient decrease). Stops after `max_iter` accepted steps, when
/// ‖∇f‖ ≤ `grad_tol`, or when a line search finds no lower point. The returned point is the
/// last accepted one, which has the lowest value seen.
pub(crate) fn minimize<F: FnMut(&[f64], &mut [f64]) -> f64>(
    mut fg: F,
    x0: &[f64],
    cfg: &LbfgsConfig,
) -> LbfgsResult {
    let n = x0.len();
    let mem = cfg.memory.max(1);
    let mut x = x0.to_vec();
    let mut g = vec![0.0; n];
    let mut f = fg(&x, &mut g);
    let mut evals = 1usize;
    let mut iterations = 0usize;
    // Correction pairs (s, y, 1/sᵀy), oldest first; full pairs are recycled, so vectors are
    // allocated during the first `mem` iterations only.
    let mut hist: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::with_capacity(mem);
    let mut alpha_tmp = vec![0.0; mem];
    let mut d = vec![0.0; n];
    let (mut s_new, mut y_new) = (vec![0.0; n], vec![0.0; n]);
    let mut buf = LineBuffers {
        xt: vec![0.0; n],
        gt: vec![0.0; n],
        xlo: vec![0.0; n],
        glo: vec![0.0; n],
    };

    let stop = loop {
        let gnorm = dot(&g, &g).sqrt();
        if !(gnorm.is_finite() && f.is_finite()) {
            break Stop::NonFinite;
        }
        if gnorm <= cfg.grad_tol {
            break Stop::Converged;
        }
        if iterations >= cfg.max_iter {
            break Stop::MaxIter;
        }
        // Two-loop recursion: newest pair first, then back from the oldest.
        d.iter_mut().zip(&g).for_each(|(di, gi)| *di = -gi);
        for (t, (s, y, rho)) in hist.iter().rev().enumerate() {
            let a = rho * dot(s, &d);
            alpha_tmp[t] = a;
            axpy(-a, y, &mut d);
        }
        if let Some((s, y, _)) = hist.back() {
            let gamma = dot(s, y) / dot(y, y);
            d.iter_mut().for_each(|di| *di *= gamma);
        }
        let len = hist.len();
        for (t, (s, y, rho)) in hist.iter().enumerate() {
            let b = rho * dot(y, &d);
            axpy(alpha_tmp[len - 1 - t] - b, s, &mut d);
        }
        let mut dg = dot(&d, &g);
        let mut alpha0 = 1.0;
        if len == 0 || dg.is_nan() || dg >= 0.0 {
            d.iter_mut().zip(&g).for_each(|(di, gi)| *di = -gi);
            dg = -gnorm * gnorm;
            alpha0 = 1.0 / gnorm;
            hist.clear();
        }

        let fnew = match line_search(&mut fg, &x, &d, f, dg, alpha0, cfg, &mut buf, &mut evals) {
            LineOutcome::Wolfe(v) | LineOutcome::Armijo(v) => v,
            LineOutcome::Failed => break Stop::LineSearch,
        };
        for i in 0..n {
            s_new[i] = buf.xlo[i] - x[i];
            y_new[i] = buf.glo[i] - g[i];
        }
        std::mem::swap(&mut x, &mut buf.xlo);
        std::mem::swap(&mut g, &mut buf.glo);
        f = fnew;
        iterations += 1;
        let sy = dot(&s_new, &y_new);
        if sy > 0.0 {
            // Recycle the oldest pair's buffers once the history is full.
            let recycled = if hist.len() >= mem {
                hist.pop_front()
            } else {
                None
            };
            let (mut s_slot, mut y_slot) = match recycled {
                Some((s, y, _)) => (s, y),
                None => (vec![0.0; n], vec![0.0; n]),
            };
            std::mem::swap(&mut s_slot, &mut s_new);
            std::mem::swap(&mut y_slot, &mut y_new);
            hist.push_back((s_slot, y_slot, 1.0 / sy));
        }
    };
    LbfgsResult {
        x,
        f,
        iterations,
        evaluations: evals,
        stop,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
        let (a, b) = (x[0], x[1]);
        g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
        g[1] = 200.0 * (b - a * a);
        (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
    }

    #[test]
    fn ill_conditioned_quadratic_converges_to_its_minimiser() {
        let n = 50;
        let w: Vec<f64> = (0..n)
            .map(|i| 1.0 + 99.0 * (i as f64) / (n as f64 - 1.0))
            .collect();
        let c: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let fg = |x: &[f64], g: &mut [f64]| {
            let mut f = 0.0;
            for i in 0..x.len() {
                let r = x[i] - c[i];
                f += w[i] * r * r;
                g[i] = 2.0 * w[i] * r;
            }
            f
        };
        let cfg = LbfgsConfig {
            grad_tol: 1e-9,
            max_iter: 200,
            ..LbfgsConfig::default()
        };
        let r = minimize(fg, &vec![0.0; n], &cfg);
        assert_eq!(r.stop, Stop::Converged);
        assert!(r.iterations < 100, "{} iterations", r.iterations);
        for (i, (xi, ci)) in r.x.iter().zip(&c).enumerate() {
            assert!((xi - ci).abs() < 1e-9, "x[{i}] = {xi} vs {ci}");
        }
    }

    #[test]
    fn rosenbrock_reaches_the_valley_minimum() {
        let cfg = LbfgsConfig {
            grad_tol: 1e-10,
            max_iter: 500,
            ..LbfgsConfig::default()
        };
        let r = minimize(rosenbrock, &[-1.2, 1.0], &cfg);
        assert_eq!(r.stop, Stop::Converged);
        assert!(
            (r.x[0] - 1.0).abs() < 1e-8 && (r.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            r.x
        );
        assert!(r.f < 1e-16);
    }

    #[test]
    fn max_iter_is_respected_and_values_decrease() {
        let mut values = Vec::new();
        let cfg = LbfgsConfig {
            max_iter: 5,
            ..LbfgsConfig::default()
        };
        let r = minimize(
            |x: &[f64], g: &mut [f64]| {
                let f = rosenbrock(x, g);
                values.push(f);
                f
            },
            &[-1.2, 1.0],
            &cfg,
        );
        assert_eq!((r.stop, r.iterations), (Stop::MaxIter, 5));
        assert_eq!(r.evaluations, values.len());
        assert!(r.f < values[0]);
        assert!(values.iter().all(|&v| v >= r.f));
        // Zero iterations leave the start untouched.
        let r0 = minimize(
            rosenbrock,
            &[-1.2, 1.0],
            &LbfgsConfig { max_iter: 0, ..cfg },
        );
        assert_eq!(
            (r0.x, r0.iterations, r0.evaluations),
            (vec![-1.2, 1.0], 0, 1)
        );
    }

    #[test]
    fn line_search_returns_a_strong_wolfe_point() {
        let cfg = LbfgsConfig::default();
        let x = [-1.2, 1.0];
        let mut g = [0.0; 2];
        let f0 = rosenbrock(&x, &mut g);
        let d = [-g[0], -g[1]];
        let dg0 = dot(&d, &g);
        // Start far too long (α = 1 on a gradient of norm ≈ 230) so that zoom is exercised.
        let mut buf = LineBuffers {
            xt: vec![0.0; 2],
            gt: vec![0.0; 2],
            xlo: vec![0.0; 2],
            glo: vec![0.0; 2],
        };
        let mut evals = 0;
        let mut fg = rosenbrock;
        let out = line_search(&mut fg, &x, &d, f0, dg0, 1.0, &cfg, &mut buf, &mut evals);
        let f = match out {
            LineOutcome::Wolfe(f) => f,
            _ => panic!("expected a strong Wolfe point"),
        };
        let alpha = (buf.xlo[0] - x[0]) / d[0];
        let mut gl = [0.0; 2];
        assert_eq!(rosenbrock(&buf.xlo, &mut gl), f);
        assert_eq!(gl, [buf.glo[0], buf.glo[1]]);
        assert!(f <= f0 + cfg.c1 * alpha * dg0);
        assert!(dot(&gl, &d).abs() <= cfg.c2 * dg0.abs());
        assert!(evals > 1 && evals <= cfg.max_line_evals);
    }

    #[test]
    fn cubic_step_finds_the_minimum_of_a_cubic_and_stays_inside() {
        // φ(α) = (α − 1)² has its minimum at 1; from (0, 1, −2) and (3, 4, 4) the
        // interpolating cubic is the parabola itself.
        let t = cubic_step(0.0, 1.0, -2.0, 3.0, 4.0, 4.0);
        assert!((t - 1.0).abs() < 1e-12);
        // A minimiser outside the interval is clamped to its middle 80 %.
        let t = cubic_step(0.0, 1.0, -2.0, 0.5, 0.25, -1.0);
        assert!((0.05..=0.45).contains(&t));
        // No real minimiser: bisection.
        assert_eq!(cubic_step(0.0, 0.0, 2.0, 1.0, 1.0, 2.0), 0.5);
    }
}

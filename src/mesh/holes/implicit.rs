//! The implicit surface a hole is completed on: a radial basis function interpolant of the
//! surface around the hole (J. C. Carr et al., "Reconstruction and representation of 3D
//! objects with radial basis functions", SIGGRAPH 2001).
//!
//! f(x) = Σ_i w_i |x − c_i|³ + a·x + b, the triharmonic kernel φ(r) = r³ with a linear
//! polynomial (Carr et al. §3), interpolates f(p) = 0 at the surface points p, and
//! f(p ± ε n) = ±ε at their off-surface points along the unit normal n (§4.1), so f is
//! negative inside, positive outside and about the signed distance near the points. Among
//! all interpolants it minimises the triharmonic energy, so away from the data it continues
//! the surface smoothly; unlike a thin-plate fairing of the patch itself it reproduces a
//! cylinder or a sphere closely, because the constraint is on the zero set, not on the
//! curvature vector (bench/README.md: the wrapped tube).
//!
//! Coordinates are centred on the points' centroid and divided by their radius before the
//! fit, so the dense system's conditioning does not depend on the mesh's unit.
use crate::vec3::{dot, sub, V3};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve};
use faer::{Mat, Par};

/// The interpolant f, in the fit's normalised coordinates.
pub(super) struct Implicit {
    centre: V3,
    /// Points are divided by this radius.
    radius: f64,
    nodes: Vec<V3>,
    weights: Vec<f64>,
    /// b, then a.
    affine: [f64; 4],
}

/// Steps of [`Implicit::ray_hit`]'s search for a sign change.
const RAY_STEPS: usize = 32;

impl Implicit {
    /// Fits f to surface points with unit normals and off-surface distance `eps` (same
    /// unit as the points). `None` when there are fewer than 4 points, a normal or a point
    /// is not finite, or the system is singular (e.g. all points coincide).
    pub(super) fn fit(points: &[V3], normals: &[V3], eps: f64) -> Option<Self> {
        let n = points.len();
        if n < 4 || normals.len() != n || eps.is_nan() || eps <= 0.0 {
            return None;
        }
        let centre = {
            let mut c = [0.0; 3];
            for p in points {
                for d in 0..3 {
                    c[d] += p[d] / n as f64;
                }
            }
            c
        };
        let radius = points
            .iter()
            .map(|&p| dot(sub(p, centre), sub(p, centre)).sqrt())
            .fold(0.0, f64::max);
        if !(radius > 0.0 && radius.is_finite()) {
            return None;
        }
        let e = eps / radius;
        let local = |p: V3| sub(p, centre).map(|x| x / radius);
        let mut nodes = Vec::with_capacity(3 * n);
        let mut values = Vec::with_capacity(3 * n);
        for (&p, &nv) in points.iter().zip(normals) {
            if !nv.iter().chain(p.iter()).all(|x| x.is_finite()) {
                return None;
            }
            let q = local(p);
            nodes.push(q);
            values.push(0.0);
            for s in [1.0, -1.0] {
                nodes.push([
                    q[0] + s * e * nv[0],
                    q[1] + s * e * nv[1],
                    q[2] + s * e * nv[2],
                ]);
                values.push(s * e);
            }
        }
        let k = nodes.len();
        let a = Mat::<f64>::from_fn(k + 4, k + 4, |i, j| match (i < k, j < k) {
            (true, true) => {
                let d = sub(nodes[i], nodes[j]);
                dot(d, d).sqrt().powi(3)
            }
            (true, false) => poly(nodes[i], j - k),
            (false, true) => poly(nodes[j], i - k),
            (false, false) => 0.0,
        });
        let mut sol = Mat::<f64>::from_fn(k + 4, 1, |i, _| if i < k { values[i] } else { 0.0 });
        lu_solve(a, &mut sol)?;
        if !(0..k + 4).all(|i| sol[(i, 0)].is_finite()) {
            return None;
        }
        let fit = Implicit {
            centre,
            radius,
            nodes,
            weights: (0..k).map(|i| sol[(i, 0)]).collect(),
            affine: [
                sol[(k, 0)],
                sol[(k + 1, 0)],
                sol[(k + 2, 0)],
                sol[(k + 3, 0)],
            ],
        };
        // A singular system solves to garbage, not to NaN: check the interpolation.
        let worst = (0..k)
            .map(|i| (fit.value_local(fit.nodes[i]) - values[i]).abs())
            .fold(0.0, f64::max);
        (worst <= 1e-6 * e.max(1e-3)).then_some(fit)
    }

    fn value_local(&self, q: V3) -> f64 {
        let mut s = self.affine[0] + dot([self.affine[1], self.affine[2], self.affine[3]], q);
        for (c, w) in self.nodes.iter().zip(&self.weights) {
            let d = sub(q, *c);
            s += w * dot(d, d).sqrt().powi(3);
        }
        s
    }

    fn gradient_local(&self, q: V3) -> V3 {
        let mut g = [self.affine[1], self.affine[2], self.affine[3]];
        for (c, w) in self.nodes.iter().zip(&self.weights) {
            let d = sub(q, *c);
            let r = dot(d, d).sqrt();
            for k in 0..3 {
                g[k] += 3.0 * w * r * d[k];
            }
        }
        g
    }

    #[cfg(test)]
    /// f at x (in the points' unit).
    #[cfg(test)]
    pub(super) fn value(&self, x: V3) -> f64 {
        self.radius * self.value_local(self.to_local(x))
    }

    /// The unit gradient of f at x (the outward normal of the level set), or `None` where
    /// it vanishes.
    pub(super) fn normal(&self, x: V3) -> Option<V3> {
        let g = self.gradient_local(self.to_local(x));
        let n = dot(g, g).sqrt();
        (n > 1e-12 && n.is_finite()).then(|| g.map(|v| v / n))
    }

    /// First-order distance |f| / |∇f| from x to the zero set.
    pub(super) fn distance(&self, x: V3) -> f64 {
        let q = self.to_local(x);
        let g = self.gradient_local(q);
        self.radius * self.value_local(q).abs() / dot(g, g).sqrt().max(1e-300)
    }

    fn to_local(&self, x: V3) -> V3 {
        sub(x, self.centre).map(|v| v / self.radius)
    }

    /// The zero of f on the segment from x along the unit direction `dir` (forwards if f(x)
    /// < 0, backwards if > 0) nearest to x, at most `max_dist` away: the first sign change
    /// of f at 32 even steps, then bisection to 1e−12 of the fit's radius. `None` if f does
    /// not change sign there.
    pub(super) fn ray_hit(&self, x: V3, dir: V3, max_dist: f64) -> Option<V3> {
        let q = self.to_local(x);
        let f0 = self.value_local(q);
        if f0 == 0.0 {
            return Some(x);
        }
        let d = if f0 < 0.0 { dir } else { dir.map(|v| -v) };
        let at = |t: f64| [q[0] + t * d[0], q[1] + t * d[1], q[2] + t * d[2]];
        let reach = max_dist / self.radius;
        let mut lo = 0.0;
        let mut hi = None;
        for i in 1..=RAY_STEPS {
            let t = reach * i as f64 / RAY_STEPS as f64;
            if (self.value_local(at(t)) < 0.0) != (f0 < 0.0) {
                hi = Some(t);
                break;
            }
            lo = t;
        }
        let mut hi = hi?;
        while hi - lo > 1e-12 {
            let mid = 0.5 * (lo + hi);
            if (self.value_local(at(mid)) < 0.0) == (f0 < 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let y = at(0.5 * (lo + hi));
        Some([0, 1, 2].map(|k| self.centre[k] + self.radius * y[k]))
    }
}

/// Solves a x = b in place (LU with partial pivoting, `Par::Seq`: the same bits on any
/// number of threads).
fn lu_solve(mut a: Mat<f64>, b: &mut Mat<f64>) -> Option<()> {
    let n = a.nrows();
    let (mut perm, mut perm_inv) = (vec![0usize; n], vec![0usize; n]);
    let mut mem = MemBuffer::try_new(
        factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default())
            .or(solve::solve_in_place_scratch::<usize, f64>(n, 1, Par::Seq)),
    )
    .ok()?;
    let stack = MemStack::new(&mut mem);
    let (_, p) = factor::lu_in_place(
        a.as_mut(),
        &mut perm,
        &mut perm_inv,
        Par::Seq,
        stack,
        Default::default(),
    );
    solve::solve_in_place(a.as_ref(), a.as_ref(), p, b.as_mut(), Par::Seq, stack);
    Some(())
}

/// The linear polynomial's basis: 1, x, y, z.
fn poly(q: V3, j: usize) -> f64 {
    if j == 0 {
        1.0
    } else {
        q[j - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of a Fibonacci sphere, radius r, centre c.
    fn sphere(n: usize, r: f64, c: V3) -> (Vec<V3>, Vec<V3>) {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let s = (1.0 - z * z).sqrt();
                let t = golden * i as f64;
                let nv = [s * t.cos(), s * t.sin(), z];
                ([c[0] + r * nv[0], c[1] + r * nv[1], c[2] + r * nv[2]], nv)
            })
            .unzip()
    }

    #[test]
    fn sphere_points_give_the_sphere() {
        // A cap is missing (z > 0.5): the fit must close it on the sphere.
        let (p, n): (Vec<V3>, Vec<V3>) = {
            let (p, n) = sphere(300, 2.0, [1.0, -3.0, 0.5]);
            p.into_iter().zip(n).filter(|(_, n)| n[2] < 0.5).unzip()
        };
        let f = Implicit::fit(&p, &n, 0.05).unwrap();
        let (q, m) = sphere(200, 2.0, [1.0, -3.0, 0.5]);
        for (x, nv) in q.into_iter().zip(m) {
            // Among the data, and across the missing cap (a quarter of the sphere).
            let tol = if nv[2] < 0.5 { 0.005 } else { 0.05 };
            assert!(f.distance(x) < tol, "{x:?}: {}", f.distance(x));
        }
        assert!(f.value([1.0, -3.0, 0.5]) < 0.0);
        assert!(f.value([1.0, -3.0, 4.0]) > 0.0);
        // Along the axis from inside the cap: onto the sphere.
        let y = f.ray_hit([1.0, -3.0, 2.0], [0.0, 0.0, 1.0], 1.0).unwrap();
        let r = dot(sub(y, [1.0, -3.0, 0.5]), sub(y, [1.0, -3.0, 0.5])).sqrt();
        assert!((r - 2.0).abs() < 0.05, "{r}");
        let nrm = f.normal(y).unwrap();
        assert!(nrm[2] > 0.99, "{nrm:?}");
        // From outside the search goes backwards; a surface out of reach is no hit.
        let y = f.ray_hit([1.0, -3.0, 3.0], [0.0, 0.0, 1.0], 1.0).unwrap();
        assert!((y[2] - 2.5).abs() < 0.05, "{y:?}");
        assert!(f.ray_hit([1.0, -3.0, 0.5], [0.0, 0.0, 1.0], 0.5).is_none());
    }

    #[test]
    fn cylinder_with_a_wrapping_gap_is_completed() {
        // A tube of radius 0.3 with 270° of a band |z| < 0.4 missing.
        let mut p = Vec::new();
        let mut n = Vec::new();
        for j in 0..40 {
            let z = -1.0 + 2.0 * j as f64 / 39.0;
            for i in 0..24 {
                let t = std::f64::consts::TAU * i as f64 / 24.0;
                if z.abs() < 0.4 && t > 0.25 * std::f64::consts::PI {
                    continue;
                }
                p.push([0.3 * t.cos(), 0.3 * t.sin(), z]);
                n.push([t.cos(), t.sin(), 0.0]);
            }
        }
        let f = Implicit::fit(&p, &n, 0.02).unwrap();
        for i in 0..36 {
            let t = std::f64::consts::TAU * i as f64 / 36.0;
            // From the axis side and from outside, along the radius.
            for s in [0.1, 0.6, 1.5] {
                let dir = [t.cos(), t.sin(), 0.0];
                let y = f.ray_hit([s * 0.3 * t.cos(), s * 0.3 * t.sin(), 0.1], dir, 0.5);
                let y = y.unwrap();
                let r = (y[0] * y[0] + y[1] * y[1]).sqrt();
                assert!((r - 0.3).abs() < 0.015, "t {t} from {s}: r {r}");
            }
        }
    }

    #[test]
    fn unit_does_not_matter() {
        let (p, n) = sphere(120, 1.0, [0.2, 0.1, 0.0]);
        let f = Implicit::fit(&p, &n, 0.05).unwrap();
        let s = 1000.0;
        let ps: Vec<V3> = p.iter().map(|x| x.map(|v| v * s)).collect();
        let g = Implicit::fit(&ps, &n, 0.05 * s).unwrap();
        for x in [[0.3, 0.2, 0.9], [0.0, 0.0, 0.0], [1.5, 0.0, 0.0]] {
            let a = f.value(x);
            let b = g.value(x.map(|v| v * s)) / s;
            assert!((a - b).abs() < 1e-9 * a.abs().max(1.0), "{a} {b}");
        }
    }

    #[test]
    fn degenerate_input_is_refused() {
        let p = vec![[1.0, 2.0, 3.0]; 10];
        let n = vec![[0.0, 0.0, 1.0]; 10];
        assert!(Implicit::fit(&p, &n, 0.1).is_none());
        assert!(Implicit::fit(&p[..3], &n[..3], 0.1).is_none());
        let (q, m) = sphere(20, 1.0, [0.0; 3]);
        assert!(Implicit::fit(&q, &m, 0.0).is_none());
        let mut q2 = q.clone();
        q2[3][1] = f64::NAN;
        assert!(Implicit::fit(&q2, &m, 0.1).is_none());
    }
}

//! Signed distance fields of round cones (tapered capsules) and their smooth union: the
//! implicit surfaces the procedural demo dataset is meshed from. Negative inside, positive
//! outside, and 1-Lipschitz (|f(p) − f(q)| ≤ |p − q|), which the grid sampler relies on to
//! skip blocks that are provably far from the surface.

use crate::vec3::{add, dot, norm, scale, sub, V3};

/// The solid swept by a sphere whose radius varies linearly from `ra` at `a` to `rb` at `b`:
/// the convex hull of the two end spheres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RoundCone {
    pub a: V3,
    pub b: V3,
    pub ra: f64,
    pub rb: f64,
    /// Unit axis a → b (zero when the cone degenerates to a sphere).
    axis: V3,
    len: f64,
    /// sin and cos of the half-opening angle: sin θ = (ra − rb) / len.
    sin: f64,
    cos: f64,
    /// One end sphere contains the other: the solid is that sphere.
    degenerate: bool,
}

impl RoundCone {
    pub(crate) fn new(a: V3, b: V3, ra: f64, rb: f64) -> Self {
        let d = sub(b, a);
        let len = norm(d);
        let degenerate = len <= (ra - rb).abs() * (1.0 + 1e-12) || len == 0.0;
        let (axis, sin, cos) = if degenerate {
            ([0.0; 3], 0.0, 1.0)
        } else {
            let s = (ra - rb) / len;
            (scale(d, 1.0 / len), s, (1.0 - s * s).sqrt())
        };
        RoundCone {
            a,
            b,
            ra,
            rb,
            axis,
            len,
            sin,
            cos,
            degenerate,
        }
    }

    /// Exact signed distance to the round cone's surface. In the plane spanned by the axis
    /// and `p`, with `x` the axial and `y` the radial coordinate of `p − a`, the side of the
    /// solid is the common tangent of the two end circles, whose outward normal is
    /// (sin θ, cos θ); the coordinate `w` along that tangent decides which of the three
    /// pieces (sphere a, tangent cone, sphere b) is nearest.
    pub(crate) fn distance(&self, p: V3) -> f64 {
        let q = sub(p, self.a);
        if self.degenerate {
            let da = norm(q) - self.ra;
            let db = norm(sub(p, self.b)) - self.rb;
            return da.min(db);
        }
        let x = dot(q, self.axis);
        let y = norm(sub(q, scale(self.axis, x)));
        let w = x * self.cos - y * self.sin;
        if w < 0.0 {
            norm(q) - self.ra
        } else if w > self.len * self.cos {
            norm(sub(p, self.b)) - self.rb
        } else {
            x * self.sin + y * self.cos - self.ra
        }
    }

    /// Signed distance and its gradient (unit length; on the axis itself, where the
    /// radial direction is undefined, the axial part alone).
    pub(crate) fn distance_gradient(&self, p: V3) -> (f64, V3) {
        let q = sub(p, self.a);
        let sphere = |d: V3, r: f64| {
            let l = norm(d);
            let g = if l > 0.0 { scale(d, 1.0 / l) } else { [0.0; 3] };
            (l - r, g)
        };
        if self.degenerate {
            let (da, ga) = sphere(q, self.ra);
            let (db, gb) = sphere(sub(p, self.b), self.rb);
            return if da <= db { (da, ga) } else { (db, gb) };
        }
        let x = dot(q, self.axis);
        let radial = sub(q, scale(self.axis, x));
        let y = norm(radial);
        let w = x * self.cos - y * self.sin;
        if w < 0.0 {
            sphere(q, self.ra)
        } else if w > self.len * self.cos {
            sphere(sub(p, self.b), self.rb)
        } else {
            let er = if y > 0.0 {
                scale(radial, 1.0 / y)
            } else {
                [0.0; 3]
            };
            let g = add(scale(self.axis, self.sin), scale(er, self.cos));
            (x * self.sin + y * self.cos - self.ra, g)
        }
    }

    /// Axis-aligned box containing the solid.
    pub(crate) fn bounds(&self) -> (V3, V3) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            lo[k] = (self.a[k] - self.ra).min(self.b[k] - self.rb);
            hi[k] = (self.a[k] + self.ra).max(self.b[k] + self.rb);
        }
        (lo, hi)
    }

    /// Radius of the swept sphere at parameter `t ∈ [0, 1]` along the axis.
    pub(crate) fn radius_at(&self, t: f64) -> f64 {
        self.ra + (self.rb - self.ra) * t
    }

    /// Point on the axis at parameter `t ∈ [0, 1]`.
    pub(crate) fn point_at(&self, t: f64) -> V3 {
        add(self.a, scale(sub(self.b, self.a), t))
    }
}

/// Polynomial smooth minimum with blend radius `k > 0`:
/// smin(a, b) = min(a, b) − k·h²/4, h = max(k − |a − b|, 0)/k. Equals min(a, b) when
/// |a − b| ≥ k; its gradient is a convex combination of the two gradients, so the smooth
/// union of 1-Lipschitz fields stays 1-Lipschitz.
pub(crate) fn smooth_min(a: f64, b: f64, k: f64) -> f64 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Smooth union of round cones, folded in their stored order (the order is part of the
/// field's definition, which keeps it bit-reproducible).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ConeUnion {
    pub cones: Vec<RoundCone>,
    /// Blend radius of [`smooth_min`].
    pub blend: f64,
}

impl ConeUnion {
    /// Signed distance estimate of the union at `p` (exact away from the blends).
    pub(crate) fn eval(&self, p: V3) -> f64 {
        let mut iter = self.cones.iter();
        let Some(first) = iter.next() else {
            return f64::INFINITY;
        };
        let mut d = first.distance(p);
        for c in iter {
            d = smooth_min(d, c.distance(p), self.blend);
        }
        d
    }

    /// [`Self::eval`] and its gradient, folded the same way: for a ≤ b,
    /// ∇smin(a, b) = (1 − h/2)∇a + (h/2)∇b with h as in [`smooth_min`] (symmetric for b < a).
    pub(crate) fn eval_gradient(&self, p: V3) -> (f64, V3) {
        let mut iter = self.cones.iter();
        let Some(first) = iter.next() else {
            return (f64::INFINITY, [0.0; 3]);
        };
        let (mut d, mut g) = first.distance_gradient(p);
        let k = self.blend;
        for c in iter {
            let (e, ge) = c.distance_gradient(p);
            let h = (k - (d - e).abs()).max(0.0) / k;
            let (lo, glo, ghi) = if d <= e { (d, g, ge) } else { (e, ge, g) };
            d = lo - h * h * k * 0.25;
            g = add(scale(glo, 1.0 - 0.5 * h), scale(ghi, 0.5 * h));
        }
        (d, g)
    }

    /// Axis-aligned box containing the union (the smooth blend only adds material where
    /// two solids are within `blend` of each other, so `blend` pads the box).
    pub(crate) fn bounds(&self) -> (V3, V3) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for c in &self.cones {
            let (l, h) = c.bounds();
            for k in 0..3 {
                lo[k] = lo[k].min(l[k] - self.blend);
                hi[k] = hi[k].max(h[k] + self.blend);
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_distance_matches_closed_form() {
        // Equal radii: a capsule; distance = distance to the segment − r.
        let c = RoundCone::new([0.0, 0.0, 0.0], [0.0, 2.0, 0.0], 0.5, 0.5);
        assert!((c.distance([1.0, 1.0, 0.0]) - 0.5).abs() < 1e-15);
        assert!((c.distance([0.0, 3.0, 0.0]) - 0.5).abs() < 1e-15);
        assert!((c.distance([0.0, -1.0, 0.0]) - 0.5).abs() < 1e-15);
        assert!((c.distance([0.0, 1.0, 0.0]) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn round_cone_side_distance_is_along_tangent_normal() {
        // Cone from r=1 at the origin to r=0.5 at x=4: sin θ = 0.125.
        let c = RoundCone::new([0.0; 3], [4.0, 0.0, 0.0], 1.0, 0.5);
        let s: f64 = 0.125;
        let co = (1.0 - s * s).sqrt();
        // The tangent point on the first circle is (s, co); move 0.3 along the normal.
        let p = [s * 1.3, co * 1.3, 0.0];
        assert!((c.distance(p) - 0.3).abs() < 1e-14);
        // Beyond the small end: sphere distance.
        assert!((c.distance([5.5, 0.0, 0.0]) - 1.0).abs() < 1e-14);
        // Beyond the large end.
        assert!((c.distance([-3.0, 0.0, 0.0]) - 2.0).abs() < 1e-14);
    }

    #[test]
    fn round_cone_is_continuous_and_lipschitz() {
        let c = RoundCone::new([0.1, -0.2, 0.3], [1.0, 0.7, -0.4], 0.4, 0.15);
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let t = i as f64 * 0.001;
            let p = [t - 0.5, 0.3 * t.sin(), 0.2 * (3.0 * t).cos()];
            let q = add(p, [1e-4, -2e-4, 1e-4]);
            let ratio = (c.distance(p) - c.distance(q)).abs() / norm(sub(p, q));
            worst = worst.max(ratio);
        }
        assert!(worst <= 1.0 + 1e-9, "lipschitz ratio {worst}");
    }

    #[test]
    fn analytic_gradient_matches_finite_differences() {
        let cones = vec![
            RoundCone::new([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.3, 0.2),
            RoundCone::new([0.0, 1.0, 0.0], [0.7, 1.2, 0.1], 0.2, 0.15),
            RoundCone::new([0.2, -0.1, 0.0], [0.2, 0.0, 0.0], 0.4, 0.1),
        ];
        let u = ConeUnion { cones, blend: 0.1 };
        for i in 0..500 {
            let t = i as f64 * 0.013;
            let p = [0.6 * (3.1 * t).sin(), 1.4 * t - 0.5, 0.4 * (1.7 * t).cos()];
            let (d, g) = u.eval_gradient(p);
            assert_eq!(d, u.eval(p));
            let step = 1e-6;
            for k in 0..3 {
                let (mut lo, mut hi) = (p, p);
                lo[k] -= step;
                hi[k] += step;
                let fd = (u.eval(hi) - u.eval(lo)) / (2.0 * step);
                assert!(
                    (fd - g[k]).abs() < 1e-5,
                    "point {p:?} axis {k}: {fd} vs {}",
                    g[k]
                );
            }
            assert!(norm(g) <= 1.0 + 1e-12);
        }
    }

    #[test]
    fn degenerate_cone_is_the_larger_sphere() {
        let c = RoundCone::new([0.0; 3], [0.1, 0.0, 0.0], 1.0, 0.5);
        assert!((c.distance([0.0, 2.0, 0.0]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn smooth_min_blends_only_within_radius() {
        assert_eq!(smooth_min(1.0, 2.0, 0.5), 1.0);
        assert_eq!(smooth_min(2.0, 1.0, 0.5), 1.0);
        // Equal arguments: min − k/4.
        assert!((smooth_min(1.0, 1.0, 0.4) - 0.9).abs() < 1e-15);
    }
}

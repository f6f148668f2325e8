//! The canonical frame of a surface: where a shape's thumbnail looks from.
//!
//! Rule (documented in README.md "Thumbnails"):
//! 1. Moments of the surface with uniform area density: area A, centroid μ = (1/A)∫x dA and
//!    covariance C = (1/A)∫(x−μ)(x−μ)ᵀ dA, integrated exactly per triangle.
//! 2. The principal axes e₁, e₂, e₃ are C's eigenvectors by decreasing variance (for a
//!    standing body: height, width, depth).
//! 3. Signs: e₁ and e₃ point where the surface's third moment ∫((x−μ)·e)³ dA is positive
//!    (the skewed side: for a body, toes and face make the front, the head or the legs the
//!    top); e₂ = e₃ × e₁ makes the frame right-handed, so the view is a rotation, never a
//!    mirror. e₂ is not signed by its own skewness because bodies are left–right symmetric:
//!    that moment is near zero and its sign would flip from pose to pose.
//!
//! A point cloud (no faces) takes the same rule with each point weighing the same: μ, C and
//! the third moments are plain means over the points. A cloud sampled area-uniformly from a
//! surface thus estimates that surface's moments, and gets its frame up to sampling noise.
//!
//! Every step commutes with a rigid motion (the moments rotate with the shape, and cross
//! products with proper rotations), so a rotated or translated copy of a mesh gets the same
//! canonical coordinates up to round-off.
pub use crate::linalg::symmetric_eigen3;
use crate::mesh::repair::triangle_area;
use crate::mesh::Mesh;
use crate::vec3::{cross, dot, sub, unit_or_self};

/// Origin and orthonormal right-handed axes (`axes[k]` is e_{k+1}), variances descending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub origin: [f64; 3],
    pub axes: [[f64; 3]; 3],
    pub variances: [f64; 3],
}

fn corners(m: &Mesh, f: &[u32; 3]) -> [[f64; 3]; 3] {
    f.map(|i| m.vertices[i as usize])
}

/// Total area and centroid μ = Σ A_t (a+b+c)/3 / Σ A_t; `None` for zero area.
fn area_centroid(m: &Mesh) -> Option<(f64, [f64; 3])> {
    let (mut area, mut s) = (0.0, [0.0; 3]);
    for f in &m.faces {
        let t = corners(m, f);
        let a = triangle_area(t[0], t[1], t[2]);
        area += a;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += a * (t[0][k] + t[1][k] + t[2][k]) / 3.0;
        }
    }
    (area > 0.0 && area.is_finite()).then(|| (area, s.map(|x| x / area)))
}

/// Covariance about `mu`: per triangle ∫ x xᵀ dA = A/12 (Σᵢ vᵢvᵢᵀ + s sᵀ), s = Σᵢ vᵢ (the
/// exact second moment of a linear triangle, vertices taken relative to μ), over the area.
fn covariance(m: &Mesh, mu: [f64; 3], area: f64) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for f in &m.faces {
        let t = corners(m, f).map(|v| sub(v, mu));
        let a = triangle_area(t[0], t[1], t[2]);
        let s = [
            t[0][0] + t[1][0] + t[2][0],
            t[0][1] + t[1][1] + t[2][1],
            t[0][2] + t[1][2] + t[2][2],
        ];
        for (i, row) in c.iter_mut().enumerate() {
            for (j, cij) in row.iter_mut().enumerate() {
                let vv: f64 = t.iter().map(|v| v[i] * v[j]).sum();
                *cij += a / 12.0 * (vv + s[i] * s[j]);
            }
        }
    }
    c.map(|r| r.map(|x| x / area))
}

/// Third moment along a unit direction: Σ_t A_t/10 · h₃(u₀, u₁, u₂) with uᵢ = (vᵢ−μ)·e and
/// h₃ the complete homogeneous cubic (Σuᵢ³ + Σ_{i≠j}uᵢ²u_j + u₀u₁u₂), from
/// ∫λ₀^a λ₁^b λ₂^c dA = 2A a!b!c!/(a+b+c+2)!.
fn third_moment(m: &Mesh, mu: [f64; 3], e: [f64; 3]) -> f64 {
    m.faces
        .iter()
        .map(|f| {
            let t = corners(m, f);
            let u = t.map(|v| dot(sub(v, mu), e));
            let cubes: f64 = u.iter().map(|x| x * x * x).sum();
            let mixed = u[0] * u[0] * (u[1] + u[2])
                + u[1] * u[1] * (u[0] + u[2])
                + u[2] * u[2] * (u[0] + u[1]);
            triangle_area(t[0], t[1], t[2]) / 10.0 * (cubes + mixed + u[0] * u[1] * u[2])
        })
        .sum()
}

/// The canonical frame of the module's rule; `None` for a mesh of zero or non-finite area.
/// A mesh without faces is taken as a point cloud ([`cloud_frame`] of its vertices).
pub fn canonical_frame(m: &Mesh) -> Option<Frame> {
    if m.faces.is_empty() {
        return cloud_frame(&m.vertices);
    }
    let (area, mu) = area_centroid(m)?;
    Some(signed_frame(mu, covariance(m, mu, area), |e| {
        third_moment(m, mu, e)
    }))
}

/// The canonical frame of points of equal weight; `None` for no points or moments that are
/// not finite. One point, or points on a line, still get a frame (the Jacobi vectors of a
/// singular covariance).
pub fn cloud_frame(points: &[[f64; 3]]) -> Option<Frame> {
    let n = points.len() as f64;
    let mut mu = [0.0; 3];
    for p in points {
        for k in 0..3 {
            mu[k] += p[k];
        }
    }
    let mu = mu.map(|x| x / n);
    let mut c = [[0.0; 3]; 3];
    for p in points {
        let d = sub(*p, mu);
        for (i, row) in c.iter_mut().enumerate() {
            for (j, cij) in row.iter_mut().enumerate() {
                *cij += d[i] * d[j];
            }
        }
    }
    let c = c.map(|r| r.map(|x| x / n));
    let finite = mu.iter().chain(c.iter().flatten()).all(|x| x.is_finite());
    (!points.is_empty() && finite).then(|| {
        signed_frame(mu, c, |e| {
            points.iter().map(|&p| dot(sub(p, mu), e).powi(3)).sum()
        })
    })
}

/// Steps 2 and 3 of the rule from the centroid, the covariance and the third moment along a
/// unit direction: shared by surfaces and clouds.
fn signed_frame(mu: [f64; 3], c: [[f64; 3]; 3], third: impl Fn([f64; 3]) -> f64) -> Frame {
    let (variances, e) = symmetric_eigen3(c);
    let signed = |v: [f64; 3]| if third(v) < 0.0 { v.map(|x| -x) } else { v };
    let e1 = unit_or_self(signed(e[0]));
    let e3 = unit_or_self(signed(e[2]));
    // Re-orthogonalise e3 against e1 (Jacobi vectors are orthogonal to round-off).
    let e3 = unit_or_self(sub(e3, e1.map(|x| x * dot(e1, e3))));
    let e2 = cross(e3, e1);
    Frame {
        origin: mu,
        axes: [e1, e2, e3],
        variances,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::primitives::icosphere;

    fn ellipsoid() -> Mesh {
        let mut m = icosphere(3);
        for v in &mut m.vertices {
            // Axes 3, 2, 1 and a bulge towards +x and +z (positive skew there).
            let bump = 0.4 * (v[0].max(0.0)).powi(2) + 0.3 * (v[2].max(0.0)).powi(2);
            *v = [3.0 * v[0] * (1.0 + bump), 2.0 * v[1], v[2] * (1.0 + bump)];
        }
        m
    }

    #[test]
    fn jacobi_diagonalises() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.25], [0.5, 0.25, 1.0]];
        let (l, v) = symmetric_eigen3(a);
        assert!(l[0] >= l[1] && l[1] >= l[2]);
        for k in 0..3 {
            let av = [dot(a[0], v[k]), dot(a[1], v[k]), dot(a[2], v[k])];
            for i in 0..3 {
                assert!((av[i] - l[k] * v[k][i]).abs() < 1e-12);
            }
        }
        assert!((l.iter().sum::<f64>() - 8.0).abs() < 1e-12);
    }

    #[test]
    fn moments_of_a_unit_square_are_exact() {
        // Two triangles of the square [0,1]²: area 1, centroid (½,½,0), variance 1/12 per axis.
        let m = crate::procedural::primitives::grid_square(1, 1);
        let (a, mu) = area_centroid(&m).unwrap();
        assert!((a - 1.0).abs() < 1e-15);
        assert!((mu[0] - 0.5).abs() < 1e-15 && (mu[1] - 0.5).abs() < 1e-15);
        let c = covariance(&m, mu, a);
        assert!((c[0][0] - 1.0 / 12.0).abs() < 1e-15);
        assert!((c[1][1] - 1.0 / 12.0).abs() < 1e-15);
        assert!(c[0][1].abs() < 1e-15 && c[2][2].abs() < 1e-15);
        // Symmetric about its centre: third moments vanish.
        assert!(third_moment(&m, mu, [1.0, 0.0, 0.0]).abs() < 1e-15);
    }

    #[test]
    fn third_moment_of_a_triangle_matches_quadrature() {
        // Triangle (0,0), (1,0), (0,1): ∫x³ dA = 3!·1!... = 2A·3!/5! = 1/20 with A = ½.
        let m = Mesh {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            faces: vec![[0, 1, 2]],
        };
        let x3 = third_moment(&m, [0.0; 3], [1.0, 0.0, 0.0]);
        assert!((x3 - 1.0 / 20.0).abs() < 1e-15, "{x3}");
    }

    #[test]
    fn cloud_moments_are_plain_means() {
        // Box corners with one corner doubled: skewed towards it along every axis.
        let mut p: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    (i & 1) as f64 * 4.0,
                    (i >> 1 & 1) as f64 * 2.0,
                    (i >> 2) as f64,
                ]
            })
            .collect();
        p.push([4.0, 2.0, 1.0]);
        let f = cloud_frame(&p).unwrap();
        let mu = [20.0 / 9.0, 10.0 / 9.0, 5.0 / 9.0];
        for (o, m) in f.origin.iter().zip(mu) {
            assert!((o - m).abs() < 1e-15);
        }
        // Variances per axis (x: 4 points at −20/9, 5 at +16/9, …) sum to the trace.
        let trace = (2880.0 + 720.0 + 180.0) / 729.0;
        assert!((f.variances.iter().sum::<f64>() - trace).abs() < 1e-12);
        // The doubled corner pulls the mean its way, so the long tail (negative skew) is on
        // the other side: e1 ≈ −x, e3 ≈ −z, and e2 = e3 × e1 ≈ +y.
        assert!(f.axes[0][0] < -0.99 && f.axes[2][2] < -0.99, "{:?}", f.axes);
        assert!(f.axes[1][1] > 0.99, "{:?}", f.axes);
        assert_eq!(cloud_frame(&[]), None);
        assert_eq!(cloud_frame(&[[1e300, 0.0, 0.0], [-1e300, 0.0, 0.0]]), None);
        // One point: a frame at the point.
        assert_eq!(
            cloud_frame(&[[1.0, 2.0, 3.0]]).unwrap().origin,
            [1.0, 2.0, 3.0]
        );
    }

    #[test]
    fn frame_follows_axes_and_skew() {
        let f = canonical_frame(&ellipsoid()).unwrap();
        // e1 ≈ +x (longest, skewed to +x), e3 ≈ ±z, positive skew towards +z; right-handed.
        assert!(f.axes[0][0] > 0.99, "{:?}", f.axes);
        assert!(f.axes[2][2] > 0.99, "{:?}", f.axes);
        let det = dot(cross(f.axes[0], f.axes[1]), f.axes[2]);
        assert!((det - 1.0).abs() < 1e-12);
    }
}

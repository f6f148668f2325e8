//! Points and vectors in 3D as `[f64; 3]`: the few operations geometric code shares.

/// A point or vector in 3D.
pub type V3 = [f64; 3];

pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `|a − b|²`.
pub fn dist2(a: V3, b: V3) -> f64 {
    let d = sub(a, b);
    dot(d, d)
}

pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`, each coordinate divided (as geometry-central's `normalize`; NaN for the zero
/// vector).
pub fn unit(a: V3) -> V3 {
    let l = norm(a);
    [a[0] / l, a[1] / l, a[2] / l]
}

/// [`unit`], or `a` itself where |a| is 0 (a degenerate face's normal stays as it is).
pub fn unit_or_self(a: V3) -> V3 {
    let l = norm(a);
    if l > 0.0 {
        [a[0] / l, a[1] / l, a[2] / l]
    } else {
        a
    }
}

/// `a · (1/|a|)`: one division and three products, so a coordinate can differ from
/// [`unit`]'s in the last bit (the robust Laplacian's frames were computed this way); NaN
/// for the zero vector.
pub fn unit_recip(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// `a · (1/|a|)` as [`unit_recip`], or the zero vector where |a| is not positive (hole
/// filling's normals).
pub fn unit_or_zero(a: V3) -> V3 {
    let l = norm(a);
    if l > 0.0 {
        scale(a, 1.0 / l)
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_is_orthogonal_and_right_handed() {
        let (a, b) = ([1.0, 2.0, 3.0], [-4.0, 0.5, 2.0]);
        let c = cross(a, b);
        assert_eq!(dot(c, a), 0.0);
        assert_eq!(dot(c, b), 0.0);
        assert_eq!(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        assert!((norm(unit([3.0, 4.0, 12.0])) - 1.0).abs() < 1e-15);
        assert_eq!(add(sub(a, b), b), a);
    }

    #[test]
    fn zero_vectors_follow_each_unit_rule() {
        let tiny = [1e-200, 0.0, 0.0];
        assert_eq!(norm(tiny), 0.0);
        assert!(unit(tiny)[0].is_infinite() || unit(tiny)[0].is_nan());
        assert_eq!(unit_or_self(tiny), tiny);
        assert_eq!(unit_or_zero(tiny), [0.0; 3]);
        assert!(unit_recip([0.0; 3]).iter().all(|x| x.is_nan()));
        let a = [0.3, -1.7, 2.9];
        assert_eq!(unit_or_self(a), unit(a));
        assert_eq!(unit_or_zero(a), unit_recip(a));
        assert_eq!(unit_recip(a), scale(a, 1.0 / norm(a)));
    }
}

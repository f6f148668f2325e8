//! Step 2: the minimal-area triangulation of a loop, Liepa's dynamic program over the
//! dihedral angles and areas (module doc of `holes`).
use super::{angle, normal, proper, triangle_area, ANGLE_TIE, AREA_TIE};
use crate::vec3::{norm, unit_or_zero, V3};

#[derive(Clone, Copy, Debug)]
pub(super) struct Cost {
    pub(super) angle: f64,
    pub(super) area: f64,
}

pub(super) const INFEASIBLE: Cost = Cost {
    angle: f64::INFINITY,
    area: f64::INFINITY,
};

/// Lexicographic (largest dihedral angle, area), with ties up to rounding.
pub(super) fn better(a: Cost, b: Cost) -> bool {
    if a.angle < b.angle - ANGLE_TIE {
        true
    } else if a.angle > b.angle + ANGLE_TIE {
        false
    } else {
        a.area < b.area * (1.0 - AREA_TIE)
    }
}

/// Triangulates the polygon `p[0..m]` (edge j = p[j] → p[j+1], closing edge p[m−1] → p[0])
/// without new vertices. `outer[j]` is the unit normal of the old face across edge j
/// (oriented like the polygon's triangles); `diagonal_ok(i, k)` says whether the diagonal
/// between polygon vertices i and k may be used. Returns triangles of polygon indices, each
/// (i, j, k) with i < j < k, or `None` if every triangulation has a degenerate triangle or a
/// forbidden diagonal.
pub(super) fn triangulate(
    p: &[V3],
    outer: &[V3],
    diagonal_ok: impl Fn(usize, usize) -> bool,
) -> Option<Vec<[usize; 3]>> {
    let m = p.len();
    if m < 3 {
        return None;
    }
    let at = |i: usize, k: usize| i * m + k;
    let mut w = vec![INFEASIBLE; m * m];
    let mut apex = vec![usize::MAX; m * m];
    let mut tri_n = vec![[0.0f64; 3]; m * m];
    for i in 0..m - 1 {
        w[at(i, i + 1)] = Cost {
            angle: 0.0,
            area: 0.0,
        };
    }
    for len in 2..m {
        for i in 0..m - len {
            let k = i + len;
            let closing = i == 0 && k == m - 1;
            if !closing && !diagonal_ok(i, k) {
                continue;
            }
            let mut best = INFEASIBLE;
            let mut best_j = usize::MAX;
            let mut best_n = [0.0; 3];
            for j in i + 1..k {
                let (wl, wr) = (w[at(i, j)], w[at(j, k)]);
                if !wl.angle.is_finite() || !wr.angle.is_finite() {
                    continue;
                }
                if !proper(p[i], p[j], p[k]) {
                    continue;
                }
                let nrm = normal(p[i], p[j], p[k]);
                let nu = unit_or_zero(nrm);
                let left = if j == i + 1 {
                    outer[i]
                } else {
                    tri_n[at(i, j)]
                };
                let right = if k == j + 1 {
                    outer[j]
                } else {
                    tri_n[at(j, k)]
                };
                let mut a = angle(nu, left).max(angle(nu, right));
                if closing {
                    a = a.max(angle(nu, outer[m - 1]));
                }
                let c = Cost {
                    angle: a.max(wl.angle).max(wr.angle),
                    area: wl.area + wr.area + 0.5 * norm(nrm),
                };
                if better(c, best) {
                    best = c;
                    best_j = j;
                    best_n = nu;
                }
            }
            w[at(i, k)] = best;
            apex[at(i, k)] = best_j;
            tri_n[at(i, k)] = best_n;
        }
    }
    if !w[at(0, m - 1)].angle.is_finite() {
        return None;
    }
    let mut tris = Vec::with_capacity(m - 2);
    let mut stack = vec![(0usize, m - 1)];
    while let Some((i, k)) = stack.pop() {
        if k - i < 2 {
            continue;
        }
        let j = apex[at(i, k)];
        tris.push([i, j, k]);
        stack.push((i, j));
        stack.push((j, k));
    }
    tris.sort_unstable();
    Some(tris)
}

/// The least area of any triangulation of the polygon `p` without new vertices (O(m³)
/// dynamic program over area alone; the openings rule's lower bound of a fill's area).
pub(super) fn least_area(p: &[V3]) -> f64 {
    let m = p.len();
    // best[i·m + k]: least area of the polygon p[i..=k], k ≥ i + 1.
    let mut best = vec![0.0f64; m * m];
    for len in 2..m {
        for i in 0..m - len {
            let k = i + len;
            best[i * m + k] = (i + 1..k)
                .map(|j| best[i * m + j] + best[j * m + k] + triangle_area(p[i], p[j], p[k]))
                .fold(f64::INFINITY, f64::min);
        }
    }
    best[m - 1]
}

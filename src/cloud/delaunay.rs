//! Stars from an exact planar Delaunay triangulation (`spade`) of a point's neighbours in
//! its tangent plane: the triangles of that triangulation with the point as a corner.
//!
//! The reference's sweep ([`super::local::star_of`]) takes, from each neighbour, the first
//! later one whose circle through the point is empty; where a true Delaunay neighbour is
//! not the first such one it skips an angle, and its stars miss area (a random unit-sphere
//! cloud loses 7% of its area at 20,000 points with 30 neighbours and 60% with 12, in
//! robust-laplacian 1.1 as here). The triangulation's star covers the full angle around
//! every interior point.
use super::knn::Neighbourhoods;
use super::local::{tangent_basis, Stars};
use rayon::prelude::*;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// A projected neighbour: its position in the tangent plane and its index in the cloud.
struct Projected {
    at: Point2<f64>,
    index: u32,
}

impl HasPosition for Projected {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.at
    }
}

/// The Delaunay star of every point (see the module doc), counter-clockwise in each point's
/// tangent frame, the point first.
pub fn delaunay_stars(points: &[[f64; 3]], nb: &Neighbourhoods, normals: &[[f64; 3]]) -> Stars {
    let per: Vec<Vec<[u32; 3]>> = (0..points.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| delaunay_star(points, i, nb.of(i), normals[i]))
        .collect();
    let mut offsets = Vec::with_capacity(points.len() + 1);
    offsets.push(0);
    let mut tris = Vec::with_capacity(per.iter().map(Vec::len).sum());
    for s in per {
        tris.extend_from_slice(&s);
        offsets.push(tris.len());
    }
    Stars { offsets, tris }
}

/// The star of point `i` (neighbours `of`, normal `n`) in the Delaunay triangulation of
/// the point and its neighbours projected onto its tangent plane. A neighbour that projects
/// onto an earlier one is left out (the first keeps the position).
pub fn delaunay_star(points: &[[f64; 3]], i: usize, of: &[u32], n: [f64; 3]) -> Vec<[u32; 3]> {
    let (bx, by) = tangent_basis(n);
    let c = points[i];
    let proj = |j: u32| {
        let p = points[j as usize];
        let v = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        Point2::new(
            bx[0] * v[0] + bx[1] * v[1] + bx[2] * v[2],
            by[0] * v[0] + by[1] * v[1] + by[2] * v[2],
        )
    };
    let mut dt: DelaunayTriangulation<Projected> = DelaunayTriangulation::new();
    let Ok(centre) = dt.insert(Projected {
        at: Point2::new(0.0, 0.0),
        index: i as u32,
    }) else {
        return Vec::new();
    };
    for &j in of {
        let at = proj(j);
        if !(at.x.is_finite() && at.y.is_finite()) {
            continue;
        }
        // Inserting onto an existing vertex would replace it; keep the first.
        if dt.locate_vertex(at).is_some() {
            continue;
        }
        let _ = dt.insert(Projected { at, index: j });
    }
    let mut out = Vec::new();
    for e in dt.vertex(centre).out_edges() {
        if let Some(face) = e.face().as_inner() {
            let [a, b, d] = face.vertices();
            let t = [a.data().index, b.data().index, d.data().index];
            let r = t
                .iter()
                .position(|&v| v == i as u32)
                .expect("the face is the centre's");
            out.push([t[r], t[(r + 1) % 3], t[(r + 2) % 3]]);
        }
    }
    // Out-edges come in rotation order; start at a fixed place so the star is reproducible.
    if let Some(m) = (0..out.len()).min_by_key(|&s| out[s][1]) {
        out.rotate_left(m);
    }
    out
}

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
use crate::vec3::{dot, sub};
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
    Stars::collect_with(
        points.len(),
        || SheetScratch::new(points.len()),
        |scratch, i| {
            let sheet = scratch.sheet(nb, i, SHEET_LINKS);
            delaunay_star(points, i, sheet, normals[i])
        },
    )
}

/// Links of the sheet rule ([`sheet_of`]): each point's 10 nearest, the cleaning's
/// [`super::clean::LINK_NEIGHBOURS`].
pub const SHEET_LINKS: usize = super::clean::LINK_NEIGHBOURS;

/// The neighbours of `i` on its own sheet: those joined to `i` by a path of
/// `link`-nearest-neighbour links (either direction) that stays inside its neighbourhood.
///
/// Where two parts of a surface come close (a hand on a hip, an arm against the torso,
/// thighs) the k nearest neighbours of a point hold points of both, and their projections
/// interleave in the tangent plane: the star would join the parts and short-circuit the
/// surface's geodesics. The 10 nearest of a point reach about 1.8 spacings, the 30 nearest
/// about 3.1, so a part more than about two spacings away is joined only through points
/// outside the neighbourhood and is left out; a neighbourhood on one sheet, curved or
/// wrapping a thin part, is connected and stays whole. (Measured on the humans as clouds:
/// CSD+LMNN 0.966 → 0.983, no-learning NN 0.81 → 0.83, with [`project`]'s radial distances.)
///
/// Each call allocates a [`SheetScratch`] of the cloud's size; for many points reuse one.
pub fn sheet_of(nb: &Neighbourhoods, i: usize, link: usize) -> Vec<u32> {
    SheetScratch::new(nb.len()).sheet(nb, i, link).to_vec()
}

/// Working memory of the sheet rule, reused from point to point on one thread: `slot`
/// maps a cloud index to its place among the current point's members (u32::MAX: not a
/// member), so a link is found in O(1); links are rows of a bit matrix.
pub struct SheetScratch {
    slot: Vec<u32>,
    members: Vec<u32>,
    adj: Vec<u64>,
    reached: Vec<u64>,
    stack: Vec<u32>,
    out: Vec<u32>,
}

impl SheetScratch {
    /// Scratch for a cloud of `n` points.
    pub fn new(n: usize) -> Self {
        SheetScratch {
            slot: vec![u32::MAX; n],
            members: Vec::new(),
            adj: Vec::new(),
            reached: Vec::new(),
            stack: Vec::new(),
            out: Vec::new(),
        }
    }

    /// [`sheet_of`] in this scratch: the neighbours of `i` on its sheet, in `nb`'s order.
    pub fn sheet(&mut self, nb: &Neighbourhoods, i: usize, link: usize) -> &[u32] {
        let of = nb.of(i);
        let link = link.min(nb.k);
        // Members: i at slot 0, then its neighbours.
        self.members.clear();
        self.members.push(i as u32);
        self.members.extend_from_slice(of);
        let m = self.members.len();
        for (s, &u) in self.members.iter().enumerate() {
            self.slot[u as usize] = s as u32;
        }
        let words = m.div_ceil(64);
        self.adj.clear();
        self.adj.resize(m * words, 0);
        let (slot, adj) = (&self.slot[..], &mut self.adj[..]);
        for (s, &u) in self.members.iter().enumerate() {
            let (row, bit) = (s * words, 1u64 << (s % 64));
            for &v in &nb.of(u as usize)[..link] {
                let t = slot[v as usize] as usize;
                if t < m {
                    adj[row + t / 64] |= 1 << (t % 64);
                    adj[t * words + s / 64] |= bit;
                }
            }
        }
        // A search from slot 0 over the rows of the bit matrix.
        self.reached.clear();
        self.reached.resize(words, 0);
        self.reached[0] = 1;
        self.stack.clear();
        self.stack.push(0);
        while let Some(s) = self.stack.pop() {
            let row = &self.adj[s as usize * words..(s as usize + 1) * words];
            for (w, (&links, seen)) in row.iter().zip(self.reached.iter_mut()).enumerate() {
                let mut new = links & !*seen;
                *seen |= new;
                while new != 0 {
                    self.stack.push((w * 64) as u32 + new.trailing_zeros());
                    new &= new - 1;
                }
            }
        }
        for &u in &self.members {
            self.slot[u as usize] = u32::MAX;
        }
        self.out.clear();
        let reached = &self.reached;
        self.out.extend(
            of.iter()
                .enumerate()
                .filter(|&(s, _)| reached[(s + 1) / 64] >> ((s + 1) % 64) & 1 == 1)
                .map(|(_, &v)| v),
        );
        &self.out
    }
}

/// The star of point `i` (neighbours `of`, normal `n`) in the Delaunay triangulation of
/// the point and its neighbours projected onto its tangent plane. A neighbour that projects
/// onto an earlier one is left out (the first keeps the position).
///
/// Computed directly (see [`hull_star`]); where that meets a near-tie it cannot decide
/// with certainty, the full triangulation ([`spade_star`]) answers instead, so the result
/// is always the exact triangulation's star.
pub fn delaunay_star(points: &[[f64; 3]], i: usize, of: &[u32], n: [f64; 3]) -> Vec<[u32; 3]> {
    hull_star(points, i, of, n).unwrap_or_else(|| spade_star(points, i, of, n))
}

/// The tangent-plane position of point `j` seen from `c` in the basis (`bx`, `by`): its
/// direction projected onto the plane, at its 3D distance from `c` (a first-order
/// logarithmic map). Plain projection foreshortens neighbours where the surface curves
/// away, so farther ones than the surface's own ring enter the star (λ1..λ99 of the humans
/// at 5,000 points: median error 8.2% projected, 7.2% radial). Both star paths use this
/// one expression, so they see bit-identical coordinates, and the star operator's weights
/// (`spectral::star_laplacian`) are taken in the same chart.
#[inline]
pub fn project(points: &[[f64; 3]], c: [f64; 3], bx: [f64; 3], by: [f64; 3], j: u32) -> (f64, f64) {
    let v = sub(points[j as usize], c);
    let (x, y) = (dot(bx, v), dot(by, v));
    let r2 = x * x + y * y;
    if r2 > 0.0 {
        let s = (dot(v, v) / r2).sqrt();
        (x * s, y * s)
    } else {
        (x, y)
    }
}

/// A projected neighbour for [`hull_star`]: position, squared distance to the centre, a
/// key increasing with its angle about the centre, and its index in the cloud.
#[derive(Clone, Copy)]
struct Spoke {
    x: f64,
    y: f64,
    r2: f64,
    key: f64,
    index: u32,
}

/// A sign is trusted only where the value exceeds this fraction of the sum of its terms'
/// magnitudes (the rounding error of the expressions below is under 10 ε of that sum).
const TIE: f64 = 1e-12;

/// Coordinates are trusted in this magnitude range (zero aside): no product below can
/// underflow or overflow, and `spade` accepts them all (it skips some outside it).
const SMALLEST: f64 = 1e-30;
const LARGEST: f64 = 1e30;

/// A pseudo-angle of (x, y) ≠ 0 in [0, 4): increasing with the angle from the +x axis.
#[inline]
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let t = x.abs() + y.abs();
    if y >= 0.0 {
        if x >= 0.0 {
            y / t
        } else {
            1.0 - x / t
        }
    } else if x < 0.0 {
        2.0 - y / t
    } else {
        3.0 + x / t
    }
}

/// The sign of `a × b` if certain: `Some(true)` positive, `Some(false)` negative.
#[inline]
fn cross_sign(a: &Spoke, b: &Spoke) -> Option<bool> {
    let (l, r) = (a.x * b.y, a.y * b.x);
    certain(l - r, TIE * (l.abs() + r.abs()))
}

/// The sign of `d` when it clears the margin `e`.
#[inline]
fn certain(d: f64, e: f64) -> Option<bool> {
    if d > e {
        Some(true)
    } else if d < -e {
        Some(false)
    } else {
        None
    }
}

/// The sign of `(u × v)|w|² + (v × w)|u|² + (w × u)|v|²`, if certain. It is the orientation of the
/// inverted points u/|u|², v/|v|², w/|w|² (positive: a left turn at v), and the in-circle
/// determinant of (0, u, v, w).
#[inline]
fn turn_sign(u: &Spoke, v: &Spoke, w: &Spoke) -> Option<bool> {
    let (a1, a2) = (u.x * v.y, u.y * v.x);
    let (b1, b2) = (v.x * w.y, v.y * w.x);
    let (c1, c2) = (w.x * u.y, w.y * u.x);
    let d = (a1 - a2) * w.r2 + (b1 - b2) * u.r2 + (c1 - c2) * v.r2;
    let e = TIE
        * ((a1.abs() + a2.abs()) * w.r2
            + (b1.abs() + b2.abs()) * u.r2
            + (c1.abs() + c2.abs()) * v.r2);
    certain(d, e)
}

/// [`delaunay_star`] without building a triangulation, or `None` where a sign it needs is
/// too close to a tie to be certain (duplicate or collinear projections, four points nearly
/// cocircular, coordinates out of range).
///
/// Inversion about the centre (q ↦ q/|q|²) maps circles through the centre to lines, their
/// insides to the far sides: the centre's Delaunay triangles (0, a, b) are exactly the
/// edges (a', b') of the convex hull of the inverted neighbours and the centre that do not
/// touch the centre. The hull comes from a Graham scan of the neighbours in angular order:
/// about the centre when the centre is inside (an interior point: the star closes), from
/// the centre when the neighbours leave an angle over π empty (a boundary point: the two
/// hull edges at the centre bound the outer face and give no triangle). Every sign is
/// computed from the projected coordinates with an error bound, so a certain sign is the
/// exact one and the star is the exact triangulation's.
fn hull_star(points: &[[f64; 3]], i: usize, of: &[u32], n: [f64; 3]) -> Option<Vec<[u32; 3]>> {
    let (bx, by) = tangent_basis(n);
    let c = points[i];
    let mut q: Vec<Spoke> = Vec::with_capacity(of.len());
    for &j in of {
        let (x, y) = project(points, c, bx, by, j);
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        if x == 0.0 && y == 0.0 {
            // Onto the centre: the triangulation keeps the centre.
            continue;
        }
        let fine = |t: f64| t == 0.0 || (SMALLEST..=LARGEST).contains(&t.abs());
        if !(fine(x) && fine(y)) {
            return None;
        }
        q.push(Spoke {
            x,
            y,
            r2: x * x + y * y,
            key: pseudo_angle(x, y),
            index: j,
        });
    }
    let m = q.len();
    if m < 2 {
        return Some(Vec::new());
    }
    q.sort_unstable_by(|a, b| a.key.total_cmp(&b.key));
    // Consecutive spokes must turn counter-clockwise by under π, except across at most one
    // empty angle over π (a boundary point). A tie (duplicates, spokes collinear with the
    // centre) or a second wide gap (the angular order in doubt) is left to spade.
    let mut gap = None;
    for s in 0..m {
        match cross_sign(&q[s], &q[(s + 1) % m])? {
            true => {}
            false if gap.is_none() => gap = Some(s),
            false => return None,
        }
    }
    let first = match gap {
        Some(g) => (g + 1) % m,
        // Interior: start the scan at a certain hull vertex, the inverted point farthest
        // from the centre (the nearest neighbour).
        None => (0..m).min_by(|&a, &b| q[a].r2.total_cmp(&q[b].r2))?,
    };
    let closed = gap.is_none();
    let mut hull: Vec<usize> = Vec::with_capacity(m + 1);
    let order = (0..m)
        .map(|s| (first + s) % m)
        .chain(closed.then_some(first));
    for w in order {
        // With the centre below the stack's bottom (a boundary point) the bottom always
        // turns left, so it is never tested.
        while hull.len() >= 2 {
            let (u, v) = (hull[hull.len() - 2], hull[hull.len() - 1]);
            if turn_sign(&q[u], &q[v], &q[w])? {
                break;
            }
            hull.pop();
        }
        hull.push(w);
    }
    if closed {
        // The hull closes back at `first` (pushed twice): it must turn left there too.
        let h = hull.len();
        if h < 4 || !turn_sign(&q[hull[h - 2]], &q[first], &q[hull[1]])? {
            return None;
        }
    }
    let i = i as u32;
    let mut out: Vec<[u32; 3]> = hull
        .windows(2)
        .map(|p| [i, q[p[0]].index, q[p[1]].index])
        .collect();
    super::local::start_at_lowest(&mut out);
    Some(out)
}

/// [`delaunay_star`] from a full `spade` triangulation of the centre and its projected
/// neighbours: the reference, and the answer wherever [`hull_star`] meets a tie.
fn spade_star(points: &[[f64; 3]], i: usize, of: &[u32], n: [f64; 3]) -> Vec<[u32; 3]> {
    let (bx, by) = tangent_basis(n);
    let c = points[i];
    let mut dt: DelaunayTriangulation<Projected> = DelaunayTriangulation::new();
    let Ok(centre) = dt.insert(Projected {
        at: Point2::new(0.0, 0.0),
        index: i as u32,
    }) else {
        return Vec::new();
    };
    for &j in of {
        let (x, y) = project(points, c, bx, by, j);
        let at = Point2::new(x, y);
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
    super::local::start_at_lowest(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::{k_nearest, local::pca_normals};
    use crate::procedural::{primitives::icosphere, scan::sample_surface};

    /// A seeded uniform in [0, 1) (SplitMix64).
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn sphere(n: usize, seed: u64) -> Vec<[f64; 3]> {
        sample_surface(&icosphere(4), n, seed)
            .into_iter()
            .map(|p| {
                let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                [p[0] / l, p[1] / l, p[2] / l]
            })
            .collect()
    }

    /// Checks the direct star against the triangulation's for every point, with PCA
    /// normals and k neighbours; returns (points the direct path decided, boundary points
    /// among them, points left to spade).
    fn agree(points: &[[f64; 3]], k: usize) -> (usize, usize, usize) {
        let r = agree_counts(points, k);
        eprintln!(
            "{} points, k {k}: (decided, boundary, left to spade) = {r:?}",
            points.len()
        );
        r
    }

    fn agree_counts(points: &[[f64; 3]], k: usize) -> (usize, usize, usize) {
        let nb = k_nearest(points, k).unwrap();
        let normals = pca_normals(points, &nb);
        let (mut decided, mut boundary, mut left) = (0, 0, 0);
        for (i, &n) in normals.iter().enumerate() {
            let reference = spade_star(points, i, nb.of(i), n);
            assert_eq!(
                delaunay_star(points, i, nb.of(i), n),
                reference,
                "point {i}"
            );
            match hull_star(points, i, nb.of(i), n) {
                Some(s) => {
                    assert_eq!(s, reference, "point {i}");
                    decided += 1;
                    let closed = s.first().map(|t| t[1]) == s.last().map(|t| t[2]);
                    if !closed {
                        boundary += 1;
                    }
                }
                None => left += 1,
            }
        }
        (decided, boundary, left)
    }

    #[test]
    fn sphere_stars_match_the_triangulation() {
        for seed in 1..=3 {
            for k in [30, 12, 6] {
                let (decided, _, left) = agree(&sphere(3000, seed), k);
                assert!(
                    left * 1000 <= decided,
                    "seed {seed}, k {k}: {left} left to spade"
                );
            }
        }
    }

    #[test]
    fn jittered_grid_stars_match_the_triangulation() {
        for seed in 1..=3u64 {
            let mut s = seed;
            let mut points = Vec::new();
            for a in 0..50 {
                for b in 0..50 {
                    let x = a as f64 + 0.4 * (uniform(&mut s) - 0.5);
                    let y = b as f64 + 0.4 * (uniform(&mut s) - 0.5);
                    points.push([x * 0.01, y * 0.01, 1e-4 * (uniform(&mut s) - 0.5)]);
                }
            }
            let (decided, boundary, left) = agree(&points, 30);
            assert!(left * 1000 <= decided, "seed {seed}: {left} left to spade");
            assert!(
                boundary >= 10,
                "seed {seed}: only {boundary} boundary points"
            );
        }
    }

    #[test]
    fn open_patch_stars_match_the_triangulation() {
        for seed in 1..=3 {
            let cap: Vec<[f64; 3]> = sphere(6000, seed)
                .into_iter()
                .filter(|p| p[2] > 0.4)
                .collect();
            for k in [30, 10] {
                let (decided, boundary, left) = agree(&cap, k);
                assert!(
                    left * 1000 <= decided,
                    "seed {seed}, k {k}: {left} left to spade"
                );
                assert!(
                    boundary >= 3,
                    "seed {seed}, k {k}: only {boundary} boundary points"
                );
            }
        }
    }

    /// Degenerate inputs (every square of a regular grid cocircular, duplicate points) still
    /// give the triangulation's star, through the fallback where needed.
    #[test]
    fn degenerate_inputs_fall_back_to_the_triangulation() {
        let mut points = Vec::new();
        for a in 0..20 {
            for b in 0..20 {
                points.push([a as f64, b as f64, 0.0]);
            }
        }
        let (_, _, left) = agree(&points, 30);
        assert!(left > 0);
        let mut doubled = sphere(500, 7);
        doubled.extend_from_within(..100);
        let (_, _, left) = agree(&doubled, 30);
        assert!(left > 0);
    }

    /// Two parallel jittered grids (spacing 1) 2.2 apart: a point's 30 nearest hold points
    /// of the other grid, its 10 nearest (about 1.8 spacings) do not.
    fn two_sheets() -> (Vec<[f64; 3]>, usize) {
        let mut s = 11u64;
        let mut points = Vec::new();
        for z in [0.0, 2.2] {
            for a in 0..24 {
                for b in 0..24 {
                    let x = a as f64 + 0.3 * (uniform(&mut s) - 0.5) + z * 0.2;
                    let y = b as f64 + 0.3 * (uniform(&mut s) - 0.5);
                    points.push([x, y, z + 0.05 * (uniform(&mut s) - 0.5)]);
                }
            }
        }
        (points, 24 * 24)
    }

    /// The sheet rule as first written: a dense boolean link matrix and a plain search.
    fn sheet_by_matrix(nb: &Neighbourhoods, i: usize, link: usize) -> Vec<u32> {
        let of = nb.of(i);
        let mut members = vec![i as u32];
        members.extend_from_slice(of);
        let m = members.len();
        let slot = |v: u32| members.iter().position(|&u| u == v);
        let mut adj = vec![false; m * m];
        for (s, &u) in members.iter().enumerate() {
            for &v in &nb.of(u as usize)[..link.min(nb.k)] {
                if let Some(t) = slot(v) {
                    adj[s * m + t] = true;
                    adj[t * m + s] = true;
                }
            }
        }
        let mut seen = vec![false; m];
        seen[0] = true;
        let mut stack = vec![0];
        while let Some(s) = stack.pop() {
            for t in 0..m {
                if adj[s * m + t] && !seen[t] {
                    seen[t] = true;
                    stack.push(t);
                }
            }
        }
        of.iter()
            .zip(&seen[1..])
            .filter(|(_, &r)| r)
            .map(|(&v, _)| v)
            .collect()
    }

    /// The bit-matrix search with reused scratch gives the plain search's sheets, point
    /// after point, for neighbourhoods below, at and above a machine word.
    #[test]
    fn the_sheet_rule_matches_a_plain_search() {
        let (mut points, _) = two_sheets();
        points.extend(
            sphere(400, 3)
                .iter()
                .map(|p| [p[0] * 6.0 + 12.0, p[1] * 6.0 + 12.0, p[2] * 3.0 + 1.1]),
        );
        for k in [16, 30, 63, 64, 100] {
            let nb = k_nearest(&points, k).unwrap();
            let mut scratch = SheetScratch::new(points.len());
            let mut partial = 0;
            for i in 0..points.len() {
                let want = sheet_by_matrix(&nb, i, SHEET_LINKS);
                partial += (want.len() < k) as usize;
                assert_eq!(
                    scratch.sheet(&nb, i, SHEET_LINKS),
                    &want[..],
                    "k {k}, point {i}"
                );
            }
            assert!(partial > 0, "k {k}: the test needs split neighbourhoods");
        }
    }

    #[test]
    fn the_sheet_rule_leaves_out_a_nearby_parallel_sheet() {
        let (points, per) = two_sheets();
        let nb = k_nearest(&points, 30).unwrap();
        let (mut mixed, mut interior) = (0, 0);
        for (i, &[x, y, _]) in points.iter().enumerate() {
            if !(5.0..19.0).contains(&x) || !(5.0..19.0).contains(&y) {
                continue;
            }
            interior += 1;
            let other = |j: &u32| (*j as usize >= per) != (i >= per);
            mixed += nb.of(i).iter().any(other) as usize;
            let sheet = sheet_of(&nb, i, SHEET_LINKS);
            assert!(
                !sheet.iter().any(other),
                "point {i} reaches the other sheet"
            );
            // Its own sheet's neighbours all stay.
            let own = nb.of(i).iter().filter(|j| !other(j)).count();
            assert_eq!(sheet.len(), own, "point {i}");
        }
        assert!(mixed * 2 > interior, "the test needs mixed neighbourhoods");
    }

    /// More neighbours than a machine word has bits (`cloud.neighbors` goes to 128): one
    /// sheet stays whole, two stay apart.
    #[test]
    fn the_sheet_rule_takes_any_neighbourhood_size() {
        let (points, per) = two_sheets();
        let nb = k_nearest(&points, 128).unwrap();
        let i = 12 * 24 + 12;
        let own = nb.of(i).iter().filter(|&&j| (j as usize) < per).count();
        assert!(own < 128, "the test needs mixed neighbourhoods");
        let sheet = sheet_of(&nb, i, SHEET_LINKS);
        assert_eq!(sheet.len(), own);
        assert!(sheet.iter().all(|&j| (j as usize) < per));
    }

    #[test]
    fn neighbours_keep_their_3d_distance_in_the_tangent_plane() {
        // Points on the unit sphere seen from its north pole: the chord, not its projection.
        let c = [0.0, 0.0, 1.0];
        let (bx, by) = tangent_basis([0.0, 0.0, 1.0]);
        for t in [0.1f64, 0.5, 1.0, 1.5] {
            let q = [t.sin() * 0.6, t.sin() * 0.8, t.cos()];
            let (x, y) = project(&[q], c, bx, by, 0);
            let chord = 2.0 * (t / 2.0).sin();
            assert!(((x * x + y * y).sqrt() - chord).abs() < 1e-14, "angle {t}");
            // The direction is the projection's.
            let dx = bx[0] * q[0] + bx[1] * q[1];
            let dy = by[0] * q[0] + by[1] * q[1];
            assert!((x * dy - y * dx).abs() < 1e-14);
        }
    }
}

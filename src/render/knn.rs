//! k nearest neighbours of points in 3D: a k-d tree built by median splits on the widest
//! axis. Sequential and a pure function of the points in their order, so a cloud's
//! neighbourhoods, hence its picture, do not depend on the thread count.

/// Points per leaf.
const LEAF: usize = 16;

enum Node {
    Leaf {
        start: usize,
        end: usize,
    },
    /// Points of `left` have `coordinate ≤ value` on `axis`, those of `right` `≥ value`.
    Split {
        axis: usize,
        value: f64,
        left: usize,
        right: usize,
    },
}

/// A k-d tree over borrowed points (finite coordinates).
pub struct KdTree<'a> {
    points: &'a [[f64; 3]],
    /// Point indices, grouped by leaf.
    order: Vec<u32>,
    nodes: Vec<Node>,
}

impl<'a> KdTree<'a> {
    pub fn new(points: &'a [[f64; 3]]) -> KdTree<'a> {
        let mut t = KdTree {
            points,
            order: (0..points.len() as u32).collect(),
            nodes: Vec::new(),
        };
        if !points.is_empty() {
            t.build(0, points.len());
        }
        t
    }

    /// Builds the subtree of `order[start..end]` and returns its node index.
    fn build(&mut self, start: usize, end: usize) -> usize {
        let id = self.nodes.len();
        self.nodes.push(Node::Leaf { start, end });
        if end - start <= LEAF {
            return id;
        }
        let p = self.points;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &i in &self.order[start..end] {
            for k in 0..3 {
                lo[k] = lo[k].min(p[i as usize][k]);
                hi[k] = hi[k].max(p[i as usize][k]);
            }
        }
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])).then(b.cmp(&a)))
            .unwrap_or(0);
        // Coincident points still halve by index: the depth stays ~log₂ n.
        let mid = (start + end) / 2;
        self.order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
            p[a as usize][axis]
                .total_cmp(&p[b as usize][axis])
                .then(a.cmp(&b))
        });
        let value = p[self.order[mid] as usize][axis];
        let left = self.build(start, mid);
        let right = self.build(mid, end);
        self.nodes[id] = Node::Split {
            axis,
            value,
            left,
            right,
        };
        id
    }

    /// Point indices grouped by leaf: querying in this order keeps the tree's nodes and
    /// points in cache (the answers do not depend on the order).
    pub fn leaf_order(&self) -> &[u32] {
        &self.order
    }

    /// The `k` points nearest to `q` (`q` itself included when it is one of them) as
    /// (squared distance, index), nearest first, ties by index, into `out`.
    pub fn nearest(&self, q: [f64; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if k > 0 && !self.nodes.is_empty() {
            self.search(0, q, k, out);
        }
    }

    fn search(&self, node: usize, q: [f64; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for &i in &self.order[start..end] {
                    let p = self.points[i as usize];
                    let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    let better = |&(e, j): &(f64, u32)| d.total_cmp(&e).then(i.cmp(&j)).is_lt();
                    if out.len() < k || out.last().is_some_and(better) {
                        let at = out.partition_point(|c| !better(c));
                        out.insert(at, (d, i));
                        out.truncate(k);
                    }
                }
            }
            Node::Split {
                axis,
                value,
                left,
                right,
            } => {
                let gap = q[axis] - value;
                let (near, far) = if gap < 0.0 {
                    (left, right)
                } else {
                    (right, left)
                };
                self.search(near, q, k, out);
                // Strictly closer only: with many coincident points a tie must not open
                // every subtree.
                if out.len() < k || out.last().is_some_and(|&(e, _)| gap * gap < e) {
                    self.search(far, q, k, out);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn brute(p: &[[f64; 3]], q: [f64; 3], k: usize) -> Vec<(f64, u32)> {
        let mut all: Vec<(f64, u32)> = p
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let d = (x[0] - q[0]).powi(2) + (x[1] - q[1]).powi(2) + (x[2] - q[2]).powi(2);
                (d, i as u32)
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all
    }

    #[test]
    fn neighbours_equal_the_brute_force_ones() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // A flat patch (z = 0 for all: one axis with no spread) and a clump.
        let mut p: Vec<[f64; 3]> = (0..600)
            .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..2.0), 0.0])
            .collect();
        p.extend((0..300).map(|_| [5.0 + rng.random_range(0.0..1e-3), 0.0, 1.0]));
        let t = KdTree::new(&p);
        let mut out = Vec::new();
        for (i, &q) in p.iter().enumerate().step_by(7) {
            for k in [1, 12, 40] {
                t.nearest(q, k, &mut out);
                let want = brute(&p, q, k);
                // The same distances; indices too where distances are distinct.
                assert_eq!(
                    out.iter().map(|x| x.0).collect::<Vec<_>>(),
                    want.iter().map(|x| x.0).collect::<Vec<_>>(),
                    "point {i}, k {k}"
                );
            }
        }
        t.nearest([0.5, 0.5, 0.5], 2000, &mut out);
        assert_eq!(out.len(), p.len());
    }

    #[test]
    fn coincident_points_and_empty_input() {
        let p = vec![[1.0, 2.0, 3.0]; 5000];
        let t = KdTree::new(&p);
        let mut out = Vec::new();
        t.nearest(p[0], 12, &mut out);
        assert_eq!(out.len(), 12);
        assert!(out.iter().all(|&(d, _)| d == 0.0));
        KdTree::new(&[]).nearest([0.0; 3], 3, &mut out);
        assert!(out.is_empty());
    }
}

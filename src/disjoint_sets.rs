//! Disjoint sets (union–find) over `0..n`, shared by the mesh, procedural and spectral
//! layers for connected components.
//!
//! Path halving on `find`; `union` hangs the larger root under the smaller, so a set's root
//! is always its smallest element and the partition, and every root, depend only on the
//! unions made, never on their order.

/// A partition of `0..n`, starting from singletons.
#[derive(Debug, Clone)]
pub struct DisjointSets {
    parent: Vec<usize>,
}

impl DisjointSets {
    pub fn new(n: usize) -> DisjointSets {
        DisjointSets {
            parent: (0..n).collect(),
        }
    }

    /// The root (smallest element) of `x`'s set. Panics if `x ≥ n`, like indexing.
    pub fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`; true if they were different.
    pub fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_are_smallest_members_whatever_the_union_order() {
        // Unions that hang a stale root under a smaller one (the order that loses a set
        // when a caller keeps a root across unions).
        let mut s = DisjointSets::new(8);
        assert!(s.union(5, 3));
        assert!(s.union(5, 1));
        assert!(s.union(7, 6));
        assert!(!s.union(3, 1));
        let roots: Vec<usize> = (0..8).map(|x| s.find(x)).collect();
        assert_eq!(roots, [0, 1, 2, 1, 4, 1, 6, 6]);
        let mut t = DisjointSets::new(8);
        for (a, b) in [(6, 7), (1, 3), (3, 5)] {
            t.union(a, b);
        }
        assert_eq!((0..8).map(|x| t.find(x)).collect::<Vec<_>>(), roots);
    }
}

//! A nested-dissection ordering of a sparse symmetric pattern from breadth-first level
//! structures (George's level-set dissection): no coordinates, no METIS. A surface
//! mesh's graph has separators of O(√n) vertices, and ordering each separator after the
//! two halves it splits keeps the Cholesky fill near the O(n log n) of a planar graph,
//! where minimum degree drifts above it on large compact surfaces (a head, a bunny).
//!
//! Each part is split at the median level of a BFS from a pseudo-peripheral vertex; the
//! separator is the part of that level adjacent to the next one. Disconnected parts are
//! ordered component by component. O(n log n) time, O(nnz) memory.

/// Parts of at most this many vertices are not split further.
const LEAF: usize = 48;

/// The fill-reducing permutation `fwd` (row i of the permuted matrix is row `fwd[i]`) for
/// the symmetric pattern whose lower triangle is given column by column (`colptr`,
/// `rowidx`, rows ≥ the column; the diagonal may be present).
pub(crate) fn nested_dissection(n: usize, colptr: &[usize], rowidx: &[usize]) -> Vec<usize> {
    // Full adjacency without the diagonal (CSR).
    let mut deg = vec![0usize; n];
    for j in 0..n {
        for &i in &rowidx[colptr[j]..colptr[j + 1]] {
            if i != j {
                deg[i] += 1;
                deg[j] += 1;
            }
        }
    }
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0usize);
    for d in &deg {
        ptr.push(ptr.last().unwrap() + d);
    }
    let mut fill = ptr[..n].to_vec();
    let mut adj = vec![0usize; ptr[n]];
    for j in 0..n {
        for &i in &rowidx[colptr[j]..colptr[j + 1]] {
            if i != j {
                adj[fill[i]] = j;
                fill[i] += 1;
                adj[fill[j]] = i;
                fill[j] += 1;
            }
        }
    }
    let nbrs = |v: usize| &adj[ptr[v]..ptr[v + 1]];

    let mut perm = vec![0usize; n];
    // owner[v]: the task v currently belongs to; level[v]: BFS level in the current task.
    let mut owner = vec![0u32; n];
    let mut level = vec![u32::MAX; n];
    let mut queue: Vec<usize> = Vec::with_capacity(n);
    let mut next_task = 1u32;
    // (vertices, first output position); positions [lo, lo + len) belong to the task.
    let mut tasks: Vec<(Vec<usize>, usize)> = vec![((0..n).collect(), 0)];
    while let Some((set, lo)) = tasks.pop() {
        let id = next_task;
        next_task += 1;
        for &v in &set {
            owner[v] = id;
        }
        if set.len() <= LEAF {
            perm[lo..lo + set.len()].copy_from_slice(&set);
            continue;
        }
        // BFS within the task from `start`: fills `queue` in visiting order, `level`.
        let bfs = |start: usize, queue: &mut Vec<usize>, level: &mut [u32]| {
            queue.clear();
            for &v in &set {
                level[v] = u32::MAX;
            }
            level[start] = 0;
            queue.push(start);
            let mut head = 0;
            while head < queue.len() {
                let v = queue[head];
                head += 1;
                for &w in nbrs(v) {
                    if owner[w] == id && level[w] == u32::MAX {
                        level[w] = level[v] + 1;
                        queue.push(w);
                    }
                }
            }
        };
        bfs(set[0], &mut queue, &mut level);
        if queue.len() < set.len() {
            // Disconnected: this component, then the rest, each on its own.
            let comp = queue.clone();
            let rest: Vec<usize> = set
                .iter()
                .copied()
                .filter(|&v| level[v] == u32::MAX)
                .collect();
            let len = comp.len();
            tasks.push((comp, lo));
            tasks.push((rest, lo + len));
            continue;
        }
        // Pseudo-peripheral start: the last vertex reached, twice.
        for _ in 0..2 {
            let far = *queue.last().unwrap();
            bfs(far, &mut queue, &mut level);
        }
        // The median level: the first whose cumulative count reaches half.
        let half = set.len() / 2;
        let median = level[queue[half]];
        let mut a = Vec::new();
        let mut b = Vec::new();
        let mut sep = Vec::new();
        for &v in queue.iter() {
            let l = level[v];
            if l < median {
                a.push(v);
            } else if l > median {
                b.push(v);
            } else if nbrs(v)
                .iter()
                .any(|&w| owner[w] == id && level[w] == median + 1)
            {
                sep.push(v);
            } else {
                a.push(v);
            }
        }
        if b.is_empty() || a.is_empty() {
            // No useful split (a star, a clique): keep the BFS order.
            perm[lo..lo + set.len()].copy_from_slice(&queue);
            continue;
        }
        let (la, lb) = (a.len(), b.len());
        perm[lo + la + lb..lo + set.len()].copy_from_slice(&sep);
        tasks.push((a, lo));
        tasks.push((b, lo + la));
    }
    perm
}

/// A breadth-first order of the graph of `a` (symmetric pattern, CSC with both triangles):
/// each connected component from a pseudo-peripheral vertex (the last one reached by a BFS
/// from its first vertex), neighbours in index order (Cuthill–McKee without the degree
/// sort). `order[l]` is the vertex placed at l. Graph neighbours end up near each other, so
/// a matrix stored in this order is read with locality whatever order its rows came in.
pub(crate) fn breadth_first_order(n: usize, colptr: &[usize], rowidx: &[usize]) -> Vec<usize> {
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    let mut probe = vec![false; n];
    let bfs = |start: usize, mark: &mut [bool], out: &mut Vec<usize>| {
        let first = out.len();
        mark[start] = true;
        out.push(start);
        let mut head = first;
        while head < out.len() {
            let v = out[head];
            head += 1;
            for &w in &rowidx[colptr[v]..colptr[v + 1]] {
                if !mark[w] {
                    mark[w] = true;
                    out.push(w);
                }
            }
        }
    };
    let mut scratch = Vec::new();
    for s in 0..n {
        if seen[s] {
            continue;
        }
        scratch.clear();
        bfs(s, &mut probe, &mut scratch);
        let far = *scratch.last().expect("the start is reached");
        bfs(far, &mut seen, &mut order);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{seq::SliceRandom, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A shuffled 60 × 50 grid (4-neighbours) and a separate triangle: every vertex once,
    /// each component contiguous, and every edge within two grid rows of the diagonal
    /// (a breadth-first order of a grid runs along its anti-diagonals).
    #[test]
    fn breadth_first_order_is_local_whatever_the_given_order() {
        let (w, h) = (60usize, 50usize);
        let n = w * h + 3;
        let mut shuffle: Vec<usize> = (0..n).collect();
        shuffle.shuffle(&mut ChaCha8Rng::seed_from_u64(99));
        let mut edges = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let v = y * w + x;
                if x + 1 < w {
                    edges.push((v, v + 1));
                }
                if y + 1 < h {
                    edges.push((v, v + w));
                }
            }
        }
        let t = w * h;
        edges.extend([(t, t + 1), (t + 1, t + 2), (t, t + 2)]);
        let edges: Vec<(usize, usize)> = edges
            .iter()
            .map(|&(a, b)| (shuffle[a], shuffle[b]))
            .collect();
        // Both triangles of the symmetric pattern, with the diagonal, column by column.
        let mut cols = vec![vec![]; n];
        for (v, col) in cols.iter_mut().enumerate() {
            col.push(v);
        }
        for &(a, b) in &edges {
            cols[a].push(b);
            cols[b].push(a);
        }
        let mut colptr = vec![0];
        let mut rowidx = Vec::new();
        for mut c in cols {
            c.sort_unstable();
            rowidx.extend(c);
            colptr.push(rowidx.len());
        }
        let order = breadth_first_order(n, &colptr, &rowidx);
        let mut at = vec![usize::MAX; n];
        for (l, &v) in order.iter().enumerate() {
            assert_eq!(at[v], usize::MAX, "vertex {v} twice");
            at[v] = l;
        }
        let worst = edges
            .iter()
            .map(|&(a, b)| at[a].abs_diff(at[b]))
            .max()
            .unwrap();
        assert!(worst <= 2 * w.max(h), "an edge spans {worst} places");
        let given = edges
            .iter()
            .filter(|&&(a, b)| a.abs_diff(b) > 2 * w)
            .count();
        assert!(given > edges.len() / 2, "the shuffle left the grid local");
    }

    #[test]
    fn orders_every_vertex_once_and_separates_a_grid() {
        // A 40 × 30 grid with 4-neighbours, plus an isolated vertex and a separate edge.
        let (w, h) = (40usize, 30usize);
        let n = w * h + 3;
        let mut colptr = vec![0usize];
        let mut rowidx = Vec::new();
        for j in 0..n {
            rowidx.push(j);
            if j < w * h {
                let (x, y) = (j % w, j / w);
                if x + 1 < w {
                    rowidx.push(j + 1);
                }
                if y + 1 < h {
                    rowidx.push(j + w);
                }
            }
            if j == w * h + 1 {
                rowidx.push(j + 1);
            }
            colptr.push(rowidx.len());
        }
        let perm = nested_dissection(n, &colptr, &rowidx);
        let mut seen = vec![false; n];
        for &v in &perm {
            assert!(!seen[v], "vertex {v} ordered twice");
            seen[v] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let mut pos = vec![0; n];
        for (i, &v) in perm.iter().enumerate() {
            pos[v] = i;
        }
        // Elimination fill: with ND the factor of the grid is far below the banded one.
        let fill = |pos: &[usize]| -> usize {
            // Symbolic Cholesky by elimination tree (Liu): count nonzeros of L.
            let m = w * h;
            let mut adj: Vec<Vec<usize>> = vec![Vec::new(); m];
            for j in 0..m {
                let (x, y) = (j % w, j / w);
                if x + 1 < w {
                    adj[pos[j]].push(pos[j + 1]);
                    adj[pos[j + 1]].push(pos[j]);
                }
                if y + 1 < h {
                    adj[pos[j]].push(pos[j + w]);
                    adj[pos[j + w]].push(pos[j]);
                }
            }
            let mut parent = vec![usize::MAX; m];
            let mut mark = vec![usize::MAX; m];
            let mut count = 0;
            for k in 0..m {
                mark[k] = k;
                for &i in &adj[k] {
                    if i >= k {
                        continue;
                    }
                    let mut t = i;
                    while mark[t] != k {
                        mark[t] = k;
                        count += 1;
                        if parent[t] == usize::MAX {
                            parent[t] = k;
                        }
                        t = parent[t];
                    }
                }
            }
            count
        };
        // The grid's vertices in their order among themselves (the extra three last).
        let mut rank: Vec<usize> = (0..w * h).collect();
        rank.sort_by_key(|&v| pos[v]);
        let mut dense_pos = vec![0; w * h];
        for (i, &v) in rank.iter().enumerate() {
            dense_pos[v] = i;
        }
        let natural: Vec<usize> = (0..w * h).collect();
        let (nd, banded) = (fill(&dense_pos), fill(&natural));
        assert!(
            (nd as f64) < 0.6 * banded as f64,
            "nested dissection fill {nd} vs banded {banded}"
        );
    }
}

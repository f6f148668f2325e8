//! Step 1: the boundary loops, traced on the faces' half-edges (module doc of `holes`).
use super::super::Mesh;
use super::after;
use std::collections::HashMap;

/// One directed half-edge of a face: `from → to` in face `face`; `count` faces share the
/// undirected edge.
#[derive(Clone, Copy, Debug)]
pub(super) struct Half {
    pub(super) from: u32,
    pub(super) to: u32,
    pub(super) face: usize,
    pub(super) count: usize,
}

pub(super) struct Topology {
    /// All half-edges sorted by (from, to, face).
    pub(super) halves: Vec<Half>,
    /// Undirected vertex adjacency (CSR, neighbours ascending).
    pub(super) adj_ptr: Vec<usize>,
    pub(super) adj: Vec<u32>,
}

/// A face whose indices are all in range and distinct.
pub(super) fn valid_face(f: &[u32; 3], n: usize) -> bool {
    f.iter().all(|&k| (k as usize) < n) && f[0] != f[1] && f[1] != f[2] && f[0] != f[2]
}

/// Whether some undirected edge lies on exactly one valid face (what [`trace_loops`] starts
/// from): without one there is no loop to trace. Each face's edges are bucketed by their
/// smaller vertex, a counting pass over `u32`s instead of [`Topology::new`]'s sorts.
pub(super) fn has_boundary_edge(mesh: &Mesh) -> bool {
    let n = mesh.vertices.len();
    let edges = || {
        mesh.faces
            .iter()
            .filter(|f| valid_face(f, n))
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
    };
    let mut start = vec![0usize; n + 1];
    for (lo, _) in edges() {
        start[lo as usize + 1] += 1;
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut his = vec![0u32; start[n]];
    for (lo, hi) in edges() {
        his[fill[lo as usize]] = hi;
        fill[lo as usize] += 1;
    }
    (0..n).any(|v| {
        let run = &mut his[start[v]..start[v + 1]];
        run.sort_unstable();
        run.chunk_by(|a, b| a == b).any(|r| r.len() == 1)
    })
}

impl Topology {
    pub(super) fn new(mesh: &Mesh) -> Topology {
        let n = mesh.vertices.len();
        // (lo, hi, from, to, face) grouped by the undirected edge.
        let mut und: Vec<(u32, u32, u32, u32, usize)> = Vec::with_capacity(3 * mesh.faces.len());
        for (fi, f) in mesh.faces.iter().enumerate() {
            if !valid_face(f, n) {
                continue;
            }
            for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                und.push((a.min(b), a.max(b), a, b, fi));
            }
        }
        und.sort_unstable();
        let mut halves = Vec::with_capacity(und.len());
        let mut degree = vec![0usize; n + 1];
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for run in und.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            for &(_, _, from, to, face) in run {
                halves.push(Half {
                    from,
                    to,
                    face,
                    count: run.len(),
                });
            }
            let (lo, hi) = (run[0].0, run[0].1);
            pairs.push((lo, hi));
            pairs.push((hi, lo));
            degree[lo as usize] += 1;
            degree[hi as usize] += 1;
        }
        halves.sort_unstable_by_key(|h| (h.from, h.to, h.face));
        pairs.sort_unstable();
        let mut adj_ptr = Vec::with_capacity(n + 1);
        adj_ptr.push(0);
        for d in degree.iter().take(n) {
            adj_ptr.push(adj_ptr.last().copied().unwrap_or(0) + d);
        }
        let adj = pairs.iter().map(|p| p.1).collect();
        Topology {
            halves,
            adj_ptr,
            adj,
        }
    }

    pub(super) fn neighbours(&self, v: u32) -> &[u32] {
        &self.adj[self.adj_ptr[v as usize]..self.adj_ptr[v as usize + 1]]
    }

    pub(super) fn has_edge(&self, a: u32, b: u32) -> bool {
        self.neighbours(a).binary_search(&b).is_ok()
    }

    /// The half-edges leaving `from`.
    pub(super) fn directed_from(&self, from: u32) -> &[Half] {
        let lo = self.halves.partition_point(|h| h.from < from);
        let hi = self.halves.partition_point(|h| h.from <= from);
        &self.halves[lo..hi]
    }

    /// The half-edges `from → to`.
    pub(super) fn directed(&self, from: u32, to: u32) -> &[Half] {
        let lo = self.halves.partition_point(|h| (h.from, h.to) < (from, to));
        let hi = self
            .halves
            .partition_point(|h| (h.from, h.to) <= (from, to));
        &self.halves[lo..hi]
    }
}

/// A boundary loop: `verts[i] → verts[i+1]` is an edge of face `faces[i]`, in that face's
/// direction unless `flipped[i]`.
pub(super) struct Loop {
    pub(super) verts: Vec<u32>,
    pub(super) faces: Vec<usize>,
    pub(super) flipped: Vec<bool>,
}

/// Traces the boundary loops (module doc, step 1). Returns the loops and the number of
/// boundary edges on none.
pub(super) fn trace_loops(mesh: &Mesh, topo: &Topology) -> (Vec<Loop>, usize) {
    let n = mesh.vertices.len();
    // Boundary half-edges, sorted by (from, to).
    let bnd: Vec<Half> = topo
        .halves
        .iter()
        .copied()
        .filter(|h| h.count == 1)
        .collect();
    let mut out_ptr = vec![0usize; n + 1];
    let mut in_count = vec![0usize; n];
    for h in &bnd {
        out_ptr[h.from as usize + 1] += 1;
        in_count[h.to as usize] += 1;
    }
    for v in 0..n {
        out_ptr[v + 1] += out_ptr[v];
    }
    let outs = |v: u32| out_ptr[v as usize]..out_ptr[v as usize + 1];
    let faces = &mesh.faces;

    // Walks the fan of `v` from boundary half-edge `h` (ending at v) to the outgoing
    // boundary half-edge of the same fan.
    let fan_out = |h: usize| -> Option<usize> {
        let v = bnd[h].to;
        let mut f = bnd[h].face;
        let limit = topo.neighbours(v).len() + 1;
        for _ in 0..limit {
            let x = after(&faces[f], v);
            let fwd = topo.directed(v, x);
            if fwd.len() != 1 {
                return None;
            }
            if fwd[0].count == 1 {
                let r = outs(v);
                return (r.start..r.end).find(|&k| bnd[k].to == x);
            }
            let back = topo.directed(x, v);
            if fwd[0].count != 2 || back.len() != 1 || back[0].face == f {
                return None;
            }
            f = back[0].face;
        }
        None
    };
    // Boundary half-edges ending at each vertex.
    let mut in_list: Vec<usize> = (0..bnd.len()).collect();
    in_list.sort_unstable_by_key(|&k| (bnd[k].to, bnd[k].from));
    let ins = |v: u32| {
        let lo = in_list.partition_point(|&k| bnd[k].to < v);
        let hi = in_list.partition_point(|&k| bnd[k].to <= v);
        &in_list[lo..hi]
    };
    let next = |h: usize| -> Option<usize> {
        let v = bnd[h].to;
        let r = outs(v);
        match (r.len(), in_count[v as usize]) {
            (1, 1) => Some(r.start),
            (2, 2) => {
                // Two fans: continue along the other fan's outgoing edge, provided the
                // other incoming edge walks to the other outgoing one.
                let same = fan_out(h)?;
                let other = if same == r.start {
                    r.start + 1
                } else {
                    r.start
                };
                let &h2 = ins(v).iter().find(|&&k| k != h)?;
                (fan_out(h2)? == other).then_some(other)
            }
            _ => None,
        }
    };

    let mut state = vec![0u8; bnd.len()]; // 0 untouched, 1 on a loop, 2 failed
    let mut loops = Vec::new();
    for h0 in 0..bnd.len() {
        if state[h0] != 0 {
            continue;
        }
        let mut chain = vec![h0];
        state[h0] = 2;
        let mut cur = h0;
        let closed = loop {
            match next(cur) {
                Some(x) if x == h0 => break true,
                Some(x) if state[x] == 0 => {
                    state[x] = 2;
                    chain.push(x);
                    cur = x;
                }
                _ => break false,
            }
        };
        if closed {
            for &k in &chain {
                state[k] = 1;
            }
            loops.push(Loop {
                verts: chain.iter().map(|&k| bnd[k].from).collect(),
                faces: chain.iter().map(|&k| bnd[k].face).collect(),
                flipped: vec![false; chain.len()],
            });
        }
    }

    // Leftovers: undirected cycles through vertices with exactly two leftover edges.
    let rest: Vec<usize> = (0..bnd.len()).filter(|&k| state[k] == 2).collect();
    let mut deg = vec![0usize; n];
    for &k in &rest {
        deg[bnd[k].from as usize] += 1;
        deg[bnd[k].to as usize] += 1;
    }
    // Incident leftover edges per vertex (only needed where deg == 2).
    let mut inc: HashMap<u32, Vec<usize>> = HashMap::new();
    for &k in &rest {
        inc.entry(bnd[k].from).or_default().push(k);
        inc.entry(bnd[k].to).or_default().push(k);
    }
    let mut used = vec![false; bnd.len()];
    let mut untraced = 0;
    for &k0 in &rest {
        if used[k0] {
            continue;
        }
        // Walk from k0 in its own direction until back at its start or stuck.
        let start = bnd[k0].from;
        let mut verts = vec![start];
        let mut edges = vec![k0];
        let mut at = bnd[k0].to;
        let mut prev = k0;
        let ok = loop {
            if at == start {
                break true;
            }
            if deg[at as usize] != 2 || edges.len() > rest.len() {
                break false;
            }
            let e = &inc[&at];
            let nx = if e[0] == prev { e[1] } else { e[0] };
            if used[nx] || nx == k0 {
                break false;
            }
            verts.push(at);
            edges.push(nx);
            at = if bnd[nx].from == at {
                bnd[nx].to
            } else {
                bnd[nx].from
            };
            prev = nx;
        };
        if !ok || deg[start as usize] != 2 {
            // Mark the whole connected piece walked so far; the rest is found from its
            // own start and fails the same way.
            for &e in &edges {
                used[e] = true;
            }
            untraced += edges.len();
            continue;
        }
        for &e in &edges {
            used[e] = true;
        }
        let m = verts.len();
        let flipped: Vec<bool> = (0..m).map(|i| bnd[edges[i]].from != verts[i]).collect();
        loops.push(Loop {
            verts,
            faces: edges.iter().map(|&e| bnd[e].face).collect(),
            flipped,
        });
    }
    (loops, untraced)
}

//! Step 5: the bi-Laplacian fairing of a patch's new vertices (module doc of `holes`).
use super::super::Mesh;
use super::loops::Topology;
use super::{normal, WEIGHT_MAX, WEIGHT_MIN};
use crate::vec3::{add, dot, norm, scale, sub, V3};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// One row of the fairing energy: vertex key, (neighbour key, weight) pairs, row weight.
pub(super) type Row = (usize, Vec<(usize, f64)>, f64);

/// Positions of the new vertices (local ≥ m) minimising Σ_r ρ_r |L_r x|² over the new and
/// the loop vertices r (module doc, step 5), with the cotangent weights and masses of the
/// geometry `pos` (patch) and `mesh` (the old faces at the loop). `global[j]` is the global
/// id of loop vertex j. Returns `None` if the system cannot be factorised or the solution is
/// not finite.
pub(super) fn fair(
    pos: &[V3],
    faces: &[[usize; 3]],
    m: usize,
    mesh: &Mesh,
    topo: &Topology,
    global: &[u32],
) -> Option<Vec<V3>> {
    let total = pos.len();
    let nfree = total - m;
    if nfree == 0 {
        return Some(pos.to_vec());
    }
    // Key of a vertex in the combined mesh: loop and outside vertices by global id, new
    // ones after every original index.
    let nv = mesh.vertices.len();
    let key = |local: usize| -> usize {
        if local < m {
            global[local] as usize
        } else {
            nv + (local - m)
        }
    };
    let pos_of = |k: usize| -> V3 {
        if k < nv {
            mesh.vertices[k]
        } else {
            pos[m + (k - nv)]
        }
    };
    // Rows r (new and loop vertices): L_r x = Σ_j w_rj (x_j − x_r), energy weight ρ_r.
    let rows: Vec<Row> = {
        // Faces around the rows: the patch, and the old faces at the loop vertices.
        let mut tris: Vec<[usize; 3]> = faces.iter().map(|t| t.map(key)).collect();
        let mut old: Vec<usize> = global
            .iter()
            .flat_map(|&v| topo.directed_from(v).iter().map(|h| h.face))
            .collect();
        old.sort_unstable();
        old.dedup();
        tris.extend(old.iter().map(|&f| mesh.faces[f].map(|k| k as usize)));
        let mut w: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
        let mut mass: std::collections::BTreeMap<usize, f64> = Default::default();
        for t in &tris {
            let p = t.map(pos_of);
            let area2 = norm(normal(p[0], p[1], p[2]));
            for c in 0..3 {
                let (i, j) = ((c + 1) % 3, (c + 2) % 3);
                let (u, v) = (sub(p[i], p[c]), sub(p[j], p[c]));
                let cot = if area2 > 0.0 { dot(u, v) / area2 } else { 0.0 };
                let e = (t[i].min(t[j]), t[i].max(t[j]));
                *w.entry(e).or_default() += 0.5 * cot;
                *mass.entry(t[c]).or_default() += area2 / 6.0;
            }
        }
        let mut nb: std::collections::BTreeMap<usize, Vec<(usize, f64)>> = Default::default();
        for (&(a, b), &x) in &w {
            let x = x.clamp(WEIGHT_MIN, WEIGHT_MAX);
            nb.entry(a).or_default().push((b, x));
            nb.entry(b).or_default().push((a, x));
        }
        (0..total)
            .map(|r| {
                let k = key(r);
                let l = nb.remove(&k).unwrap_or_default();
                let a = mass.get(&k).copied().unwrap_or(0.0);
                (k, l, if a > 0.0 { 1.0 / a } else { 0.0 })
            })
            .collect()
    };
    // Normal equations N x = rhs, N = Σ_r ρ_r u_rᵀ u_r over the free columns of row r.
    let mut trip: Vec<(usize, usize, f64)> = Vec::new();
    let mut rhs = vec![0.0f64; 3 * nfree];
    let mut free_coef: Vec<(usize, f64)> = Vec::new();
    for (r, l, rho) in &rows {
        if l.is_empty() {
            continue;
        }
        free_coef.clear();
        let mut fixed = [0.0f64; 3];
        let mut term = |k: usize, c: f64, free_coef: &mut Vec<(usize, f64)>| {
            if k >= nv {
                free_coef.push((k - nv, c));
            } else {
                fixed = add(fixed, scale(mesh.vertices[k], c));
            }
        };
        let wsum: f64 = l.iter().map(|x| x.1).sum();
        term(*r, -wsum, &mut free_coef);
        for &(k, wk) in l {
            term(k, wk, &mut free_coef);
        }
        let sr = rho.sqrt();
        for c in free_coef.iter_mut() {
            c.1 *= sr;
        }
        fixed = scale(fixed, sr);
        for &(i, ci) in &free_coef {
            for d in 0..3 {
                rhs[d * nfree + i] -= ci * fixed[d];
            }
            for &(j, cj) in &free_coef {
                if i >= j {
                    trip.push((j, i, ci * cj));
                }
            }
        }
    }
    // Lower-triangular CSC (column j, rows i ≥ j ascending), duplicates summed in order.
    trip.sort_by_key(|&(j, i, _)| (j, i));
    let mut colptr = vec![0usize; nfree + 1];
    let mut rowidx = Vec::with_capacity(trip.len());
    let mut vals: Vec<f64> = Vec::with_capacity(trip.len());
    let mut last: Option<(usize, usize)> = None;
    for &(j, i, v) in &trip {
        if last == Some((j, i)) {
            *vals.last_mut()? += v;
        } else {
            rowidx.push(i);
            vals.push(v);
            colptr[j + 1] += 1;
            last = Some((j, i));
        }
    }
    for j in 0..nfree {
        colptr[j + 1] += colptr[j];
    }
    let structure = SymbolicSparseColMatRef::new_checked(nfree, nfree, &colptr, None, &rowidx);
    let symbolic = factorize_symbolic_cholesky(
        structure,
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        },
    )
    .ok()?;
    let mut lvals = vec![0.0f64; symbolic.len_val()];
    let mut mem = MemBuffer::try_new(
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
    )
    .ok()?;
    symbolic
        .factorize_numeric_llt(
            &mut lvals,
            SparseColMatRef::new(structure, &vals),
            Side::Lower,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .ok()?;
    let mut smem = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(3, Par::Seq)).ok()?;
    LltRef::<usize, f64>::new(&symbolic, &lvals).solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut rhs, nfree, 3),
        Par::Seq,
        MemStack::new(&mut smem),
    );
    let mut pos = pos.to_vec();
    for i in 0..nfree {
        let p = [rhs[i], rhs[nfree + i], rhs[2 * nfree + i]];
        if !p.iter().all(|x| x.is_finite()) {
            return None;
        }
        pos[m + i] = p;
    }
    Some(pos)
}

//! Measures `csd::mesh::holes::fill_holes` on closed meshes: cuts geodesic-ish patches
//! (Dijkstra over face centroids from a seed face) of a given fraction of the faces, refills
//! them, and compares with the original closed mesh: loop sizes, area, the distance of the
//! new vertices to the removed surface, and the eigenvalues λ1..λ10 of the cotangent
//! Laplacian, for the holed (open) mesh and the refilled one.
//!
//! `cargo run --release --example holes_measure [DIR] [MESHES] [SEEDS]`
//! (defaults: /work/shared/data/humans, 6 meshes, 4 seeds per mesh).
use csd::mesh::holes::{fill_holes, MAX_EDGES_LIMIT};
use csd::mesh::repair::surface_area;
use csd::mesh::{connected_components, read_mesh, repair, Mesh};
use csd::spectral::{cotangent_laplacian, smallest_eigenpairs, EigenParams};
use std::collections::{BinaryHeap, HashMap};
use std::path::PathBuf;
use std::time::Instant;

#[path = "shared/triangle.rs"]
mod triangle;
use csd::vec3::{norm, sub, V3};

/// Distance from p to triangle abc.
fn point_triangle(p: V3, a: V3, b: V3, c: V3) -> f64 {
    norm(sub(p, triangle::closest_on_triangle(p, a, b, c)))
}

fn centroid(m: &Mesh, f: usize) -> V3 {
    let [a, b, c] = m.faces[f].map(|k| m.vertices[k as usize]);
    [
        (a[0] + b[0] + c[0]) / 3.0,
        (a[1] + b[1] + c[1]) / 3.0,
        (a[2] + b[2] + c[2]) / 3.0,
    ]
}

/// Face adjacency across shared edges.
fn face_neighbours(m: &Mesh) -> Vec<Vec<usize>> {
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (i, f) in m.faces.iter().enumerate() {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    let mut nb = vec![Vec::new(); m.faces.len()];
    for (i, f) in m.faces.iter().enumerate() {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            for &j in &by_edge[&(a.min(b), a.max(b))] {
                if j != i {
                    nb[i].push(j);
                }
            }
        }
        nb[i].sort_unstable();
    }
    nb
}

/// The `count` faces nearest to `seed` by Dijkstra over centroid distances.
fn grow(m: &Mesh, nb: &[Vec<usize>], seed: usize, count: usize) -> Vec<bool> {
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }
    let mut dist = vec![f64::INFINITY; m.faces.len()];
    let mut taken = vec![false; m.faces.len()];
    let mut heap = BinaryHeap::new();
    dist[seed] = 0.0;
    heap.push(Item(0.0, seed));
    let mut n = 0;
    while let Some(Item(d, f)) = heap.pop() {
        if taken[f] || d > dist[f] {
            continue;
        }
        taken[f] = true;
        n += 1;
        if n == count {
            break;
        }
        for &g in &nb[f] {
            let nd = d + norm(sub(centroid(m, f), centroid(m, g)));
            if nd < dist[g] {
                dist[g] = nd;
                heap.push(Item(nd, g));
            }
        }
    }
    taken
}

/// λ1..λ10 of the compacted mesh.
fn spectrum(m: &Mesh) -> Option<Vec<f64>> {
    let (c, _) = repair(m.clone()).ok()?;
    let lap = cotangent_laplacian(&c).ok()?;
    let pairs = smallest_eigenpairs(&lap, &EigenParams::new(11)).ok()?;
    Some(pairs.values[1..].to_vec())
}

fn rel_err(a: &[f64], b: &[f64]) -> (f64, f64) {
    let e: Vec<f64> = a.iter().zip(b).map(|(x, y)| ((x - y) / y).abs()).collect();
    (
        e.iter().sum::<f64>() / e.len() as f64,
        e.iter().copied().fold(0.0, f64::max),
    )
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(
        args.get(1)
            .cloned()
            .unwrap_or_else(|| "/work/shared/data/humans".into()),
    );
    let meshes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(6);
    let seeds: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("data dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "obj" || x == "off"))
        .collect();
    files.sort();
    let step = (files.len() / meshes.max(1)).max(1);
    let files: Vec<PathBuf> = files.into_iter().step_by(step).take(meshes).collect();
    let fractions = [0.005, 0.01, 0.02, 0.05, 0.10];
    // Per fraction: loop sizes, area error, eigen error open / filled, distance, time.
    let mut agg: Vec<Vec<[f64; 9]>> = vec![Vec::new(); fractions.len()];
    let mut loop_sizes: Vec<Vec<f64>> = vec![Vec::new(); fractions.len()];
    let mut cut_through = vec![0usize; fractions.len()];
    println!(
        "mesh  frac  loops(edges)        new_v  area_open  area_fill  eig_open(mean/max)  eig_fill(mean/max)  dist/h(mean/max)  ms"
    );
    for path in &files {
        let (mesh, _) = repair(read_mesh(path).expect("mesh")).expect("repair");
        let area0 = surface_area(&mesh);
        let Some(eig0) = spectrum(&mesh) else {
            println!("{}: no spectrum", path.display());
            continue;
        };
        let nb = face_neighbours(&mesh);
        let h = {
            let mut s = 0.0;
            for f in &mesh.faces {
                let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
                s += norm(sub(a, b)) + norm(sub(b, c)) + norm(sub(c, a));
            }
            s / (3.0 * mesh.faces.len() as f64)
        };
        println!(
            "{}: {} vertices, {} faces, area {area0:.3}, mean edge h {h:.4}",
            path.display(),
            mesh.vertices.len(),
            mesh.faces.len()
        );
        for s in 0..seeds {
            let seed = (s * 2_654_435_761 + 12_345) % mesh.faces.len();
            for (fi, &frac) in fractions.iter().enumerate() {
                let count = ((frac * mesh.faces.len() as f64).ceil() as usize).max(1);
                let cut = grow(&mesh, &nb, seed, count);
                let holed = Mesh {
                    vertices: mesh.vertices.clone(),
                    faces: (0..mesh.faces.len())
                        .filter(|&i| !cut[i])
                        .map(|i| mesh.faces[i])
                        .collect(),
                };
                let t = Instant::now();
                let (filled, report) = fill_holes(&holed, MAX_EDGES_LIMIT);
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let removed: Vec<usize> = (0..mesh.faces.len()).filter(|&i| cut[i]).collect();
                let dists: Vec<f64> = filled.vertices[mesh.vertices.len()..]
                    .iter()
                    .map(|&p| {
                        removed
                            .iter()
                            .map(|&f| {
                                let [a, b, c] = mesh.faces[f].map(|k| mesh.vertices[k as usize]);
                                point_triangle(p, a, b, c)
                            })
                            .fold(f64::INFINITY, f64::min)
                            / h
                    })
                    .collect();
                let dmean = dists.iter().sum::<f64>() / dists.len().max(1) as f64;
                let dmax = dists.iter().copied().fold(0.0, f64::max);
                let a_open = (surface_area(&holed) - area0) / area0;
                let a_fill = (surface_area(&filled) - area0) / area0;
                let eo = spectrum(&holed).map(|e| rel_err(&e, &eig0));
                let ef = spectrum(&filled).map(|e| rel_err(&e, &eig0));
                let (Some(eo), Some(ef)) = (eo, ef) else {
                    println!("{}: spectrum failed", path.display());
                    continue;
                };
                let mut loops: Vec<String> = report.filled.iter().map(|m| m.to_string()).collect();
                loops.extend(report.open.iter().map(|m| format!("{m}open")));
                loops.extend(report.skipped.iter().map(|m| format!("{m}skip")));
                println!(
                    "{:>4}  {:>4.1}%  {:<18}  {:>5}  {:>+8.4}  {:>+9.5}  {:>8.4} / {:<8.4}  {:>8.4} / {:<8.4}  {:>6.3} / {:<6.3}  {:>5.1}",
                    path.file_stem().unwrap().to_string_lossy(),
                    100.0 * frac,
                    loops.join(","),
                    report.new_vertices,
                    a_open,
                    a_fill,
                    eo.0,
                    eo.1,
                    ef.0,
                    ef.1,
                    dmean,
                    dmax,
                    ms
                );
                // A cut through a limb separates it: no hole filling reconnects that, so
                // those cases are counted apart.
                let separated = connected_components(&filled) > 1;
                if separated {
                    println!("      (separated a component: not in the medians)");
                    cut_through[fi] += 1;
                    continue;
                }
                loop_sizes[fi].extend(report.filled.iter().map(|&m| m as f64));
                let biggest = report.filled.iter().copied().max().unwrap_or(0) as f64;
                agg[fi].push([
                    biggest,
                    a_open.abs(),
                    a_fill.abs(),
                    eo.0,
                    ef.0,
                    dmean,
                    dmax,
                    ms,
                    report.filled.len() as f64,
                ]);
            }
        }
    }
    println!("\nper cut fraction, over the cuts that leave one component (relative errors; dist in mean edge lengths h):");
    println!("frac   cases  sep  filled loops min/med/max   |area| open -> filled   eig λ1..10 mean err open -> filled (median; max)   dist mean/max (median)  ms (median)");
    for (fi, &frac) in fractions.iter().enumerate() {
        let col = |k: usize| -> Vec<f64> { agg[fi].iter().map(|r| r[k]).collect() };
        let mx = |v: Vec<f64>| v.iter().copied().fold(0.0, f64::max);
        let mut l = loop_sizes[fi].clone();
        let lmin = l.iter().copied().fold(f64::INFINITY, f64::min);
        let lmax = mx(l.clone());
        println!(
            "{:>4.1}%  {:>5}  {:>3}  {:>4} / {:>4} / {:>4}         {:.4} -> {:.5}       {:.4} -> {:.5} ({:.3} -> {:.4})                  {:.3} / {:.3}          {:.1}",
            100.0 * frac,
            agg[fi].len(),
            cut_through[fi],
            lmin,
            median(&mut l),
            lmax,
            median(&mut col(1)),
            median(&mut col(2)),
            median(&mut col(3)),
            median(&mut col(4)),
            mx(col(3)),
            mx(col(4)),
            median(&mut col(5)),
            median(&mut col(6)),
            median(&mut col(7)),
        );
    }
}

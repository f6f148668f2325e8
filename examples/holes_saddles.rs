//! Measures `csd::mesh::holes::fill_holes` on a messy `--every holes` set against its
//! `--every clean` twin (same seed: the same re-triangulation, uncorrupted): per shape, the
//! holes filled on the fitted surface, and the distance of the new vertices to the clean
//! surface in units of the clean mesh's mean edge length h.
//!
//! `cargo run --release --example holes_saddles -- HOLES_DIR CLEAN_DIR [FIRST] [COUNT]`
//! (`HOLES_FILL_ONLY=1`: only the fill's report per shape. `ORACLE_OUT=DIR`: instead, write
//! each filled mesh with its new vertices moved to their closest points on the clean surface,
//! an oracle fill no method can have, to DIR/NNNN.obj, and copy the holes set's .cla files.)
use csd::engine::config::MeshCfg;
use csd::engine::queries::{laplacian_of, prepare_mesh, unit_area_eigenpairs};
use csd::mesh::holes::{fill_holes, DEFAULT_MAX_EDGES};
use csd::mesh::repair::surface_area;
use csd::mesh::write::write_obj;
use csd::mesh::{read_mesh, repair, Mesh};
use csd::spectral::EigenParams;
use std::path::Path;

#[path = "shared/triangle.rs"]
mod triangle;
use csd::vec3::{norm, sub, V3};
use triangle::closest_on_triangle;

/// The point of `m` closest to p.
fn closest(m: &Mesh, p: V3) -> V3 {
    m.faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|k| m.vertices[k as usize]);
            closest_on_triangle(p, a, b, c)
        })
        .min_by(|x, y| norm(sub(*x, p)).total_cmp(&norm(sub(*y, p))))
        .unwrap()
}

fn mean_edge(m: &Mesh) -> f64 {
    let mut s = 0.0;
    for f in &m.faces {
        for e in 0..3 {
            s += norm(sub(
                m.vertices[f[e] as usize],
                m.vertices[f[(e + 1) % 3] as usize],
            ));
        }
    }
    s / (3 * m.faces.len()) as f64
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let holes = Path::new(&args[1]);
    let clean = Path::new(&args[2]);
    let first: usize = args.get(3).map_or(0, |s| s.parse().unwrap());
    let count: usize = args.get(4).map_or(30, |s| s.parse().unwrap());
    let oracle = std::env::var_os("ORACLE_OUT").map(std::path::PathBuf::from);
    if let Some(dir) = &oracle {
        std::fs::create_dir_all(dir).expect("ORACLE_OUT");
        for e in std::fs::read_dir(holes).expect("holes dir") {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "cla") {
                std::fs::copy(&p, dir.join(p.file_name().unwrap())).expect("copy .cla");
            }
        }
    }
    let (mut all_h, mut all_s, mut means, mut worsts, mut devs) =
        (0, 0, Vec::new(), Vec::new(), Vec::new());
    for i in first..first + count {
        let name = format!("{i:04}.obj");
        let (m, _) = repair(read_mesh(&holes.join(&name)).expect("holes mesh")).expect("repair");
        let c = read_mesh(&clean.join(&name)).expect("clean mesh");
        let h = mean_edge(&c);
        let n0 = m.vertices.len();
        let (mut f, rep) = fill_holes(&m, DEFAULT_MAX_EDGES);
        if let Some(dir) = &oracle {
            for k in n0..f.vertices.len() {
                f.vertices[k] = closest(&c, f.vertices[k]);
            }
            let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join(&name)).unwrap());
            write_obj(&f, &mut w).expect("write oracle mesh");
            println!(
                "{name}: {rep}, {} new vertices moved",
                f.vertices.len() - n0
            );
            continue;
        }
        let d: Vec<f64> = f.vertices[n0..]
            .iter()
            .map(|&p| norm(sub(closest(&c, p), p)) / h)
            .collect();
        if std::env::var_os("HOLES_FILL_ONLY").is_some() {
            println!("{name}: {rep}");
            continue;
        }
        let spectrum = |m: &Mesh| {
            let lap = laplacian_of(m, &Default::default(), &Default::default()).unwrap();
            unit_area_eigenpairs(&lap, &EigenParams::new(30))
                .unwrap()
                .0
                .values
        };
        let mut notes = Vec::new();
        let raw = read_mesh(&holes.join(&name)).expect("holes mesh");
        let prepared = prepare_mesh(raw, &MeshCfg::default(), &name, &mut notes).unwrap();
        let dev = spectrum(&prepared)
            .iter()
            .zip(&spectrum(&c))
            .skip(1)
            .map(|(x, y)| ((x - y) / y).abs())
            .fold(0.0, f64::max);
        devs.push(dev);
        let area = surface_area(&f) / surface_area(&c) - 1.0;
        let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
        let worst = d.iter().copied().fold(0.0, f64::max);
        all_h += rep.filled.len();
        all_s += rep.on_surface;
        means.push(mean);
        worsts.push(worst);
        println!(
            "{name}: {} of {} holes on the surface, {} new vertices, dist/h mean {mean:.3} worst {worst:.3}, λ1..30 deviation {dev:.4}, area {area:+.4}",
            rep.on_surface,
            rep.filled.len(),
            d.len()
        );
    }
    if means.is_empty() {
        return; // HOLES_FILL_ONLY or ORACLE_OUT: no summary
    }
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mut sorted = worsts.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "{all_s} of {all_h} holes on the surface; per shape dist/h: mean {:.3}, worst mean {:.3}, median worst {:.3}, worst {:.3}",
        avg(&means),
        avg(&worsts),
        sorted[sorted.len() / 2],
        sorted[sorted.len() - 1]
    );
    let mut sd = devs.clone();
    sd.sort_by(f64::total_cmp);
    println!(
        "λ1..30 largest relative deviation per shape: mean {:.4}, median {:.4}, worst {:.4}",
        avg(&devs),
        sd[sd.len() / 2],
        sd[sd.len() - 1]
    );
}

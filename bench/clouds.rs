//! A seeded point-cloud copy of a mesh dataset, as a scanner would deliver it: each mesh
//! becomes an area-uniform cloud of a random size, written as .xyz, .ply (vertices only) or
//! binary .pcd in turn, with the .cla copied; `--noisy` adds Gaussian noise of 0.2% of the
//! bounding-box diagonal and 1% outliers in the grown bounding box.
//!
//!     cargo run --release --example clouds -- SRC_DIR OUT_DIR [--noisy] [--points MIN-MAX]
//!         [--format mixed|xyz|ply|pcd] [--seed S] [--noise SIGMA] [--outliers FRACTION]
//!
//! `--noise` and `--outliers` set the two parts of `--noisy` apart (fractions of the
//! diagonal and of the points; each defaults to `--noisy`'s value when `--noisy` is given
//! and to 0 otherwise).
use csd::mesh::{self, Mesh};
use csd::procedural::scan::{sample_surface, scan_noise};
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let noisy = args.iter().any(|a| a == "--noisy");
    let sigma: f64 = flag("--noise").map_or(if noisy { 0.002 } else { 0.0 }, |v| {
        v.parse().expect("--noise SIGMA")
    });
    let outliers: f64 = flag("--outliers").map_or(if noisy { 0.01 } else { 0.0 }, |v| {
        v.parse().expect("--outliers FRACTION")
    });
    let (lo, hi) = flag("--points")
        .map(|r| {
            let (a, b) = r.split_once('-').expect("--points MIN-MAX");
            (a.parse::<usize>().unwrap(), b.parse::<usize>().unwrap())
        })
        .unwrap_or((4000, 9000));
    let format = flag("--format").unwrap_or_else(|| "mixed".into());
    let seed: u64 = flag("--seed").map_or(0, |s| s.parse().unwrap());
    let pos: Vec<&String> = {
        let mut skip = false;
        args.iter()
            .filter(|a| {
                if skip {
                    skip = false;
                    return false;
                }
                if a.starts_with("--") {
                    skip = a.as_str() != "--noisy";
                    return false;
                }
                true
            })
            .collect()
    };
    let (src, out) = (Path::new(pos[0]), Path::new(pos[1]));
    std::fs::create_dir_all(out).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(src)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    let mut written = 0;
    for f in &files {
        if f.extension().is_some_and(|e| e == "cla") {
            std::fs::copy(f, out.join(f.file_name().unwrap())).unwrap();
            continue;
        }
        let Ok(m) = mesh::read_mesh(f) else { continue };
        if m.faces.is_empty() {
            continue;
        }
        let s = seed.wrapping_mul(1_000_003).wrapping_add(written as u64);
        let n = lo + (csd_mix(s) % (hi - lo + 1) as u64) as usize;
        let mut pts = sample_surface(&m, n, s);
        if sigma > 0.0 || outliers > 0.0 {
            pts = scan_noise(&pts, sigma, outliers, s);
        }
        let cloud = Mesh {
            vertices: pts,
            faces: Vec::new(),
        };
        let kind = match format.as_str() {
            "mixed" => ["xyz", "ply", "pcd"][written % 3],
            k => k,
        };
        let stem = f.file_stem().unwrap().to_string_lossy();
        let path = out.join(format!("{stem}.{kind}"));
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        match kind {
            "xyz" => mesh::write_xyz(&cloud, &mut w),
            "ply" => mesh::write_ply_binary(&cloud, &mut w),
            "pcd" => mesh::write_pcd_binary(&cloud, &mut w),
            k => panic!("unknown format {k}"),
        }
        .unwrap();
        written += 1;
    }
    eprintln!("wrote {written} clouds to {}", out.display());
}

/// SplitMix64, for the per-shape cloud size.
fn csd_mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

//! Point clouds of real bodies, a CI-sized subset: 5 identities × 8 poses of
//! `../shared/data/humans` sampled as seeded area-uniform clouds of 4,000–9,000 points (as
//! `bench/clouds.rs` writes them: .xyz, binary .ply and binary .pcd in turn), built with the
//! default settings, clean and as a scanner would deliver them (Gaussian noise of 0.2% of the
//! bounding-box diagonal and 1% outliers in the grown box, `procedural::scan::scan_noise`).
//! Also the meshes' own vertices as clouds (uneven, as a cloud exported from a mesh is).
//! Skipped, with the reason, when the data is absent.
mod common;
use common::*;
use csd::mesh::{self, Mesh};
use csd::procedural::scan::{sample_surface, scan_noise};
use std::fmt::Write as _;
use std::time::Instant;

/// man_0, man_3, woman_1, woman_4, child_2: every third identity of the .cla. (Five
/// neighbouring identities, e.g. the five men, are much harder at 8 poses: CSD+LMNN
/// 0.74–0.84 with a split-to-split std of 0.05–0.13, too noisy for a threshold.)
const CLASSES: [usize; 5] = [0, 3, 6, 9, 12];
/// The first poses (smallest model ids) of each.
const POSES: usize = 8;
/// Thresholds of the noisy build: measured CSD+LMNN 0.970 ± 0.024, Euclidean kNN 0.950, NN
/// 0.950 (0.59 and 0.47 before outlier links had to be mutual), so the margin is 3 std.
const NOISY_ACC: f64 = 0.88;
const NOISY_NN: f64 = 0.85;

/// The cloud size of model `id`: 4,000–9,000 points, fixed by the id (SplitMix64).
fn points_of(id: u64) -> usize {
    let mut z = id.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    4000 + ((z ^ (z >> 31)) % 5001) as usize
}

/// Figures of one build of the subset.
struct Figures {
    acc: f64,
    euclid: f64,
    nn: f64,
}

/// What each cloud of the subset is.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// Area-uniform samples.
    Clean,
    /// The same with noise and outliers.
    Noisy,
    /// The mesh's own vertices: uneven, dense on the face and hands.
    Vertices,
}

/// Writes the subset and builds it with the defaults.
fn build_subset(src: &std::path::Path, kind: Kind) -> Figures {
    let labels = mesh::parse_cla(&std::fs::read_to_string(src.join("humans.cla")).unwrap())
        .expect("humans.cla");
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("clouds");
    std::fs::create_dir_all(&data).unwrap();
    let t = Instant::now();
    let mut cla = String::new();
    let mut written = 0;
    for &c in &CLASSES {
        let ids: Vec<u64> = labels
            .models
            .iter()
            .filter(|m| m.1 == c)
            .map(|m| m.0)
            .take(POSES)
            .collect();
        assert_eq!(ids.len(), POSES);
        writeln!(cla, "{} 0 {POSES}", labels.class_names[c]).unwrap();
        for &id in &ids {
            writeln!(cla, "{id}").unwrap();
            let m = mesh::read_mesh(&src.join(format!("{id:04}.obj"))).unwrap();
            let vertices = match kind {
                Kind::Clean => sample_surface(&m, points_of(id), id),
                Kind::Noisy => scan_noise(&sample_surface(&m, points_of(id), id), 0.002, 0.01, id),
                Kind::Vertices => m.vertices,
            };
            let cloud = Mesh {
                vertices,
                faces: Vec::new(),
            };
            let ext = ["xyz", "ply", "pcd"][written % 3];
            let path = data.join(format!("{id:04}.{ext}"));
            let mut w = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
            match ext {
                "xyz" => mesh::write_xyz(&cloud, &mut w),
                "ply" => mesh::write_ply_binary(&cloud, &mut w),
                _ => mesh::write_pcd_binary(&cloud, &mut w),
            }
            .unwrap();
            written += 1;
        }
        cla.push('\n');
    }
    let n = CLASSES.len() * POSES;
    let cla = format!("PSB 1\n{} {n}\n\n{cla}", CLASSES.len());
    std::fs::write(data.join("humans.cla"), cla).unwrap();
    let written_s = t.elapsed().as_secs_f64();
    // The defaults: only the dataset is set.
    let p = dir.path().join("humans_clouds.toml");
    std::fs::write(
        &p,
        "name = \"humans_clouds\"\n[dataset]\nmeshes = \"clouds\"\nlabels = \"clouds/humans.cla\"\n",
    )
    .unwrap();
    let t = Instant::now();
    let s = json(&csd(&build_args(
        &p,
        &dir.path().join("cache"),
        &dir.path().join("out"),
    )));
    let build_s = t.elapsed().as_secs_f64();
    assert_eq!(s["shapes"], n);
    assert_eq!(s["clouds"], n);
    assert_eq!(s["classes"], CLASSES.len());
    assert!(
        s["skipped"].as_array().unwrap().is_empty(),
        "{}",
        s["skipped"]
    );
    let acc = s["learned"]["accuracy"]["mean"].as_f64().unwrap();
    let acc_std = s["learned"]["accuracy"]["std"].as_f64().unwrap();
    let euclid = s["learned"]["euclidean_accuracy"]["mean"].as_f64().unwrap();
    let nn = s["baseline"]["nn"].as_f64().unwrap();
    println!(
        "humans as {} clouds ({n} shapes, {} classes): CSD+LMNN accuracy {acc:.3} ± {acc_std:.3}, \
         Euclidean kNN accuracy {euclid:.3}, no-learning NN {nn:.3}; clouds written in \
         {written_s:.1} s, build {build_s:.1} s wall",
        match kind {
            Kind::Clean => "clean",
            Kind::Noisy => "noisy",
            Kind::Vertices => "vertex",
        },
        CLASSES.len()
    );
    Figures { acc, euclid, nn }
}

#[test]
fn humans_as_clouds_build_with_the_defaults() {
    let Some(src) = shared_humans() else {
        println!("skipped: ../shared/data/humans is not present beside the repository");
        return;
    };
    let Figures { acc, euclid, nn } = build_subset(&src, Kind::Clean);
    // Measured with the star operator and `denoise = "auto"` (which leaves these clean
    // clouds in place): CSD+LMNN 0.960 ± 0.020, Euclidean 0.960, NN 0.975; with one
    // projection pass (the default before "auto") 0.940 ± 0.037, 0.950, 0.950 (Sharp & Crane's operator: 0.970 ± 0.024, 0.930, 0.975 with these seeds; with the
    // sampling seeds moved by 1000, 2000, 3000: CSD+LMNN 0.94–0.97, Euclidean 0.89–0.91,
    // NN 0.925 each time). 20 test shapes per split (100 in all over
    // the 5 splits), 40 queries for NN: one shape is 0.01 of the accuracy, 0.025 of NN.
    assert!(acc >= 0.88, "CSD+LMNN accuracy {acc}");
    assert!(nn >= 0.85, "no-learning NN {nn}");
    // Learning may lose a shape or two to plain kNN on so few, never many.
    assert!(
        acc + 0.05 >= euclid,
        "LMNN {acc} far below Euclidean kNN {euclid}"
    );
}

#[test]
fn noisy_humans_clouds_with_outliers_build_with_the_defaults() {
    let Some(src) = shared_humans() else {
        println!("skipped: ../shared/data/humans is not present beside the repository");
        return;
    };
    let Figures { acc, euclid, nn } = build_subset(&src, Kind::Noisy);
    assert!(acc >= NOISY_ACC, "CSD+LMNN accuracy {acc}");
    assert!(nn >= NOISY_NN, "no-learning NN {nn}");
    assert!(
        acc + 0.05 >= euclid,
        "LMNN {acc} far below Euclidean kNN {euclid}"
    );
}

/// A mesh's own vertices as a cloud, as a cloud exported from a mesh dataset is: clean but
/// uneven, where a projection onto fitted quadrics would distort the surface, so
/// `denoise = "auto"` must leave them in place.
#[test]
fn humans_vertices_as_clouds_build_with_the_defaults() {
    let Some(src) = shared_humans() else {
        println!("skipped: ../shared/data/humans is not present beside the repository");
        return;
    };
    let Figures { acc, euclid, nn } = build_subset(&src, Kind::Vertices);
    // Measured: CSD+LMNN 1.000 ± 0.000, Euclidean kNN 0.980, NN 1.000; with the projection
    // kept (`denoise = 1`, the default before "auto") 0.990 ± 0.020, 0.910 and 0.925.
    assert!(acc >= 0.95, "CSD+LMNN accuracy {acc}");
    assert!(nn >= 0.95, "no-learning NN {nn}");
    assert!(euclid >= 0.95, "Euclidean kNN accuracy {euclid}");
}

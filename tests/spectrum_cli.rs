//! `csd spectrum` on a unit icosphere shows l(l+1) with multiplicity 2l+1.
mod common;
use common::*;

#[test]
fn icosphere_spectrum_has_the_spherical_harmonic_pattern() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sphere.obj");
    let mesh = csd::procedural::primitives::icosphere(5);
    assert!(mesh.vertices.len() > 10_000);
    let mut f = std::fs::File::create(&path).unwrap();
    csd::mesh::write::write_obj(&mesh, &mut f).unwrap();
    drop(f);
    let v = json(&csd(&[
        "spectrum",
        path.to_str().unwrap(),
        "--k",
        "49",
        "--json",
    ]));
    assert_eq!(
        v["vertices"].as_u64().unwrap() as usize,
        mesh.vertices.len()
    );
    let ev: Vec<f64> = v["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(ev.len(), 49);
    assert!(ev[0].abs() < 1e-6, "lambda_0 = {}", ev[0]);
    let mut i = 1;
    for l in 1..=6usize {
        let exact = (l * (l + 1)) as f64;
        for _ in 0..(2 * l + 1) {
            let rel = (ev[i] - exact).abs() / exact;
            assert!(rel < 0.01, "lambda_{i} = {} vs l(l+1) = {exact}", ev[i]);
            i += 1;
        }
    }
}

#[test]
fn bad_mesh_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.off");
    std::fs::write(&path, "OFF\n1000000000000 1 0\n0 0 0\n").unwrap();
    let out = csd(&["spectrum", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("broken.off"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

//! Shared by the mesh targets: parse, and when the parse succeeds check the mesh (or point
//! cloud) is well-formed and that repair, clean and the checks run on it without panicking.
use csd::mesh::clean::{clean, CleanParams, Components};
use csd::mesh::{connected_components, non_manifold_edges, parse_mesh, repair, MeshFormat};

pub fn check(data: &[u8], format: MeshFormat) {
    let Ok(mesh) = parse_mesh(data, format) else {
        return;
    };
    assert!(!mesh.vertices.is_empty(), "a parsed mesh or cloud has vertices");
    assert!(mesh.vertices.iter().flatten().all(|c| c.is_finite()));
    let n = mesh.vertices.len();
    assert!(mesh.faces.iter().flatten().all(|&k| (k as usize) < n));
    // A point cloud (no faces) still goes through the checks: they must refuse it cleanly.
    let _ = connected_components(&mesh);
    let _ = non_manifold_edges(&mesh);
    for components in [Components::Largest, Components::All] {
        let params = CleanParams {
            components,
            ..CleanParams::default()
        };
        if let Ok((cleaned, _report)) = clean(mesh.clone(), &params) {
            // Nothing left for repair to do, and at most one component with Largest.
            let (again, r) = repair(cleaned.clone()).expect("a cleaned mesh repairs");
            assert!(r.is_empty() && again == cleaned, "clean left {r}");
            if components == Components::Largest {
                assert_eq!(connected_components(&cleaned), 1);
            }
        }
    }
    if let Ok((fixed, _report)) = repair(mesh) {
        let n = fixed.vertices.len();
        assert!(!fixed.faces.is_empty());
        assert!(fixed.faces.iter().flatten().all(|&k| (k as usize) < n));
        assert!(fixed
            .faces
            .iter()
            .all(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
    }
}

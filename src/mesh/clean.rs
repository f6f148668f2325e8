//! The whole input clean-up in one call: validate, weld, repair, keep the largest component.
//! After it, no isolated vertex, degenerate, zero-area or duplicate face reaches the solver.
use super::components::{largest_component, ComponentsReport};
use super::error::MeshError;
use super::repair::{repair, validate, RepairReport};
use super::weld::{weld, WELD_TOL_REL};
use super::Mesh;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Which connected components [`clean`] keeps (pipeline config `mesh.components`:
/// `"largest"` or `"all"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Components {
    /// The component of largest area (see [`largest_component`]): one surface, one zero
    /// eigenvalue.
    #[default]
    Largest,
    /// Every component (each adds a zero eigenvalue).
    All,
}

/// Parameters of [`clean`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CleanParams {
    /// Weld tolerance relative to the bounding-box diagonal (see [`WELD_TOL_REL`]).
    pub weld_tol_rel: f64,
    pub components: Components,
}

impl Default for CleanParams {
    fn default() -> Self {
        CleanParams {
            weld_tol_rel: WELD_TOL_REL,
            components: Components::Largest,
        }
    }
}

/// What [`clean`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CleanReport {
    /// Vertices merged into another by welding.
    pub welded: usize,
    /// What the standard repairs removed (after welding).
    pub repair: RepairReport,
    /// What the component filter removed (empty for [`Components::All`]).
    pub components: ComponentsReport,
}

impl CleanReport {
    /// True if the mesh came out unchanged.
    pub fn is_empty(&self) -> bool {
        self.welded == 0 && self.repair.is_empty() && self.components.is_empty()
    }
}

impl fmt::Display for CleanReport {
    /// One line, only what happened, e.g. `welded 15000 vertices; removed 2 duplicate faces;
    /// dropped 20 of 21 components (20 faces, 0.01% of the area)`; `nothing to clean` when
    /// empty.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if self.welded > 0 {
            let noun = if self.welded == 1 {
                "vertex"
            } else {
                "vertices"
            };
            parts.push(format!("welded {} {noun}", self.welded));
        }
        if !self.repair.is_empty() {
            parts.push(self.repair.to_string());
        }
        let c = &self.components;
        if c.dropped_components > 0 || c.dropped_faces > 0 {
            parts.push(c.to_string());
        }
        if parts.is_empty() {
            f.write_str("nothing to clean")
        } else {
            f.write_str(&parts.join("; "))
        }
    }
}

/// Cleans an input mesh, in this order:
/// 1. [`validate`]: finite coordinates, face indices in range (else the error);
/// 2. [`weld`] vertices within `weld_tol_rel` of the bounding-box diagonal (an STL soup
///    becomes a surface);
/// 3. [`repair`]: degenerate, zero-area and duplicate faces (welding can make them), then
///    unreferenced vertices; [`MeshError::NoFacesAfterRepair`] if no face remains;
/// 4. with [`Components::Largest`], [`largest_component`] by area, compacting the vertices.
///
/// No second repair is needed after step 4: the kept faces are a subset of repaired ones
/// (so none repeats an index or another face), their vertices are compacted, and the
/// zero-area threshold, relative to the bounding box of the used vertices, can only shrink
/// with the box. So isolated vertices and zero-area remnants never reach the solver (the
/// tests check `repair` finds nothing in `clean`'s output).
///
/// The tolerances are relative to the box of the whole input: debris far from the body
/// enlarges it (debris 100 diagonals away makes the weld tolerance 1e-4 of the body's
/// diagonal).
pub fn clean(mesh: Mesh, params: &CleanParams) -> Result<(Mesh, CleanReport), MeshError> {
    validate(&mesh)?;
    let (mesh, welded) = weld(mesh, params.weld_tol_rel);
    let (mesh, repair_report) = repair(mesh)?;
    let (mesh, components) = match params.components {
        Components::Largest => largest_component(&mesh),
        Components::All => (mesh, ComponentsReport::default()),
    };
    let report = CleanReport {
        welded,
        repair: repair_report,
        components,
    };
    Ok((mesh, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::repair::{connected_components, surface_area};
    use crate::mesh::weld::tests::{first_use_order, humans, soup};
    use crate::mesh::write::{write_stl_ascii, write_stl_binary};
    use crate::mesh::{parse_mesh, Location, MeshFormat};
    use crate::procedural::primitives::{disjoint_union, icosphere, translate_mesh};

    fn meshes() -> Vec<(&'static str, Mesh)> {
        let mut m = vec![("icosphere 3", icosphere(3))];
        m.extend(humans().map(|h| ("humans 0000", h)));
        m
    }

    /// `repair` finds nothing to do in a cleaned mesh.
    fn assert_clean(m: &Mesh, name: &str) {
        let (again, r) = repair(m.clone()).unwrap();
        assert!(r.is_empty(), "{name}: {r}");
        assert_eq!(&again, m, "{name}");
    }

    #[test]
    fn soup_cleans_to_the_welded_mesh_exactly() {
        for (name, mesh) in meshes() {
            let s = soup(&mesh);
            let (m, r) = clean(s.clone(), &CleanParams::default()).unwrap();
            assert_eq!(m, first_use_order(&mesh), "{name}");
            assert_eq!(r.welded, s.vertices.len() - mesh.vertices.len(), "{name}");
            assert!(
                r.repair.is_empty() && r.components.is_empty(),
                "{name}: {r}"
            );
            assert_eq!(r.to_string(), format!("welded {} vertices", r.welded));
            assert_clean(&m, name);
            // A clean mesh is left alone.
            let (same, r) = clean(mesh.clone(), &CleanParams::default()).unwrap();
            assert_eq!(same, mesh, "{name}");
            assert!(r.is_empty(), "{name}: {r}");
            assert_eq!(r.to_string(), "nothing to clean");
        }
    }

    /// `body` with 20 tiny triangles floating around it, debris first in the file.
    fn with_debris(body: &Mesh) -> Mesh {
        let mut parts: Vec<Mesh> = (0..20)
            .map(|i| {
                let t = f64::from(i) * 0.3;
                let tri = Mesh {
                    vertices: vec![[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]],
                    faces: vec![[0, 1, 2]],
                };
                translate_mesh(&tri, [1.5 * t.cos(), 1.5 * t.sin(), 0.1 * t])
            })
            .collect();
        parts.insert(7, body.clone());
        disjoint_union(&parts).unwrap()
    }

    #[test]
    fn debris_is_dropped_with_largest_and_kept_with_all() {
        for (name, body) in meshes() {
            let messy = with_debris(&body);
            let largest = CleanParams::default();
            let (m, r) = clean(messy.clone(), &largest).unwrap();
            assert_eq!(m, body, "{name}");
            assert_eq!(r.components.dropped_components, 20, "{name}");
            assert_eq!(r.components.components, 21, "{name}");
            assert_eq!(r.components.dropped_faces, 20, "{name}");
            assert_eq!(r.components.dropped_vertices, 60, "{name}");
            let debris = 20.0 * 0.5e-4;
            let frac = debris / (surface_area(&body) + debris);
            let got = r.components.dropped_area_fraction();
            assert!((got - frac).abs() < 1e-9 * frac, "{name}: {got} vs {frac}");
            assert!(
                r.to_string()
                    .starts_with("dropped 20 of 21 components (20 faces, "),
                "{r}"
            );
            assert_clean(&m, name);

            let all = CleanParams {
                components: Components::All,
                ..CleanParams::default()
            };
            let (m, r) = clean(messy.clone(), &all).unwrap();
            assert_eq!(m, messy, "{name}");
            assert!(r.is_empty(), "{name}: {r}");
            assert_eq!(connected_components(&m), 21);
        }
    }

    #[test]
    fn repairs_after_welding_are_reported() {
        // A soup with a duplicated facet (reversed) and a sliver that welds to an edge.
        let mesh = icosphere(1);
        let mut s = soup(&mesh);
        let [a, b, c] = s.faces[0];
        let n = s.vertices.len() as u32;
        s.vertices.extend([
            s.vertices[c as usize],
            s.vertices[b as usize],
            s.vertices[a as usize],
        ]);
        s.faces.push([n, n + 1, n + 2]);
        // A facet whose three corners weld onto two vertices: degenerate after welding.
        let (p, q) = (s.vertices[a as usize], s.vertices[b as usize]);
        let q2 = [q[0] + 1e-9, q[1], q[2]];
        s.vertices.extend([p, q, q2]);
        s.faces.push([n + 3, n + 4, n + 5]);
        let (m, r) = clean(s, &CleanParams::default()).unwrap();
        assert_eq!(m, first_use_order(&mesh));
        assert_eq!(r.repair.duplicate_faces, 1);
        assert_eq!(r.repair.degenerate_faces, 1);
        assert_eq!(
            r.to_string(),
            format!(
                "welded {} vertices; removed 1 duplicate face, 1 degenerate face",
                r.welded
            )
        );
        assert_clean(&m, "icosphere 1");
    }

    #[test]
    fn stl_of_a_mesh_cleans_to_the_mesh_at_f32_precision() {
        for (name, mesh) in meshes() {
            let f32_mesh = Mesh {
                vertices: mesh
                    .vertices
                    .iter()
                    .map(|v| v.map(|c| f64::from(c as f32)))
                    .collect(),
                faces: mesh.faces.clone(),
            };
            let want = first_use_order(&f32_mesh);
            for binary in [true, false] {
                let mut bytes = Vec::new();
                if binary {
                    write_stl_binary(&mesh, &mut bytes).unwrap();
                } else {
                    write_stl_ascii(&mesh, &mut bytes).unwrap();
                }
                let soup = parse_mesh(&bytes, MeshFormat::Stl).unwrap();
                assert_eq!(soup.vertices.len(), 3 * mesh.faces.len());
                let (m, r) = clean(soup, &CleanParams::default()).unwrap();
                assert_eq!(m, want, "{name} binary {binary}");
                assert_eq!(m.faces, first_use_order(&mesh).faces, "{name}: same faces");
                assert_eq!(r.welded, 3 * mesh.faces.len() - mesh.vertices.len());
                assert!(r.repair.is_empty() && r.components.is_empty(), "{r}");
            }
        }
    }

    #[test]
    fn errors_and_serde() {
        let mut m = icosphere(0);
        m.vertices[3][1] = f64::NAN;
        assert_eq!(
            clean(m, &CleanParams::default()).unwrap_err(),
            MeshError::NonFinite {
                at: Location::Vertex(3),
                value: "NaN".into()
            }
        );
        let mut m = icosphere(0);
        m.faces[5][2] = 12;
        assert!(matches!(
            clean(m, &CleanParams::default()).unwrap_err(),
            MeshError::IndexOutOfRange { index: 12, .. }
        ));
        // Everything welds into one point: nothing remains.
        let mut m = icosphere(0);
        crate::mesh::repair::scale(&mut m, 0.0);
        assert_eq!(
            clean(m, &CleanParams::default()).unwrap_err(),
            MeshError::NoFacesAfterRepair
        );

        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct Cfg {
            components: Components,
        }
        for (c, text) in [(Components::Largest, "largest"), (Components::All, "all")] {
            let json = serde_json::to_string(&Cfg { components: c }).unwrap();
            assert_eq!(json, format!("{{\"components\":\"{text}\"}}"));
            let back: Cfg = toml::from_str(&format!("components = \"{text}\"")).unwrap();
            assert_eq!(back.components, c);
        }
        assert!(toml::from_str::<Cfg>("components = \"Largest\"").is_err());
        assert_eq!(Components::default(), Components::Largest);
    }

    fn arb_mesh() -> impl proptest::strategy::Strategy<Value = Mesh> {
        use proptest::prelude::*;
        // Coordinates on a coarse grid, some nudged below the tolerance: welds, duplicates,
        // degenerate and zero-area faces and several components all happen often.
        let coord = prop_oneof![
            (0i32..4).prop_map(f64::from),
            (0i32..4).prop_map(|c| f64::from(c) + 1e-9),
        ];
        (3usize..14).prop_flat_map(move |n| {
            let vertices =
                proptest::collection::vec([coord.clone(), coord.clone(), coord.clone()], n);
            let faces = proptest::collection::vec([0..n as u32, 0..n as u32, 0..n as u32], 1..16);
            (vertices, faces).prop_map(|(vertices, faces)| Mesh { vertices, faces })
        })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]

        #[test]
        fn cleaned_meshes_need_nothing_more(mesh in arb_mesh()) {
            for components in [Components::Largest, Components::All] {
                let p = CleanParams { components, ..CleanParams::default() };
                let Ok((m, r)) = clean(mesh.clone(), &p) else { continue };
                let (again, rr) = repair(m.clone()).unwrap();
                proptest::prop_assert!(rr.is_empty(), "{}", rr);
                proptest::prop_assert_eq!(&again, &m);
                if components == Components::Largest {
                    proptest::prop_assert_eq!(connected_components(&m), 1);
                    proptest::prop_assert_eq!(
                        r.components.dropped_components + 1,
                        r.components.components
                    );
                }
                // Positions are input positions (representatives, never averages), in order.
                let mut pos = mesh.vertices.iter();
                for v in &m.vertices {
                    proptest::prop_assert!(pos.any(|p| p == v));
                }
                // Deterministic.
                proptest::prop_assert_eq!(clean(mesh.clone(), &p).unwrap(), (m, r));
            }
        }
    }
}

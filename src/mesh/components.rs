//! Connected components of a surface and the largest-component filter (by area), used by
//! [`clean`](super::clean::clean) and after decimation.
//!
//! Two faces are connected when they share a vertex, as in
//! [`connected_components`](super::repair::connected_components): each such component adds
//! one zero eigenvalue to the Laplacian, so this is the notion that matters downstream.
use super::repair::triangle_area;
use super::Mesh;
use crate::disjoint_sets::DisjointSets;
use std::fmt;

/// What [`largest_component`] dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ComponentsReport {
    /// Components of the input (vertex-connected, faces with an out-of-range index ignored).
    pub components: usize,
    /// Components removed (all but the kept one).
    pub dropped_components: usize,
    /// Faces removed: those of the dropped components and any with an out-of-range index.
    pub dropped_faces: usize,
    /// Vertices removed: those of the dropped components and any no face used.
    pub dropped_vertices: usize,
    /// Total area of the input's faces.
    pub area: f64,
    /// Area of the removed faces.
    pub dropped_area: f64,
}

impl ComponentsReport {
    /// True if nothing was removed.
    pub fn is_empty(&self) -> bool {
        self.dropped_components == 0 && self.dropped_faces == 0 && self.dropped_vertices == 0
    }

    /// `dropped_area / area`, 0 for a mesh without area.
    pub fn dropped_area_fraction(&self) -> f64 {
        if self.area > 0.0 {
            self.dropped_area / self.area
        } else {
            0.0
        }
    }
}

impl fmt::Display for ComponentsReport {
    /// For example `dropped 20 of 21 components (20 faces, 0.0042% of the area)`; `nothing
    /// dropped` when empty; removed unreferenced vertices are not mentioned.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.dropped_components == 0 && self.dropped_faces == 0 {
            return f.write_str("nothing dropped");
        }
        let faces = if self.dropped_faces == 1 {
            "face"
        } else {
            "faces"
        };
        write!(
            f,
            "dropped {} of {} components ({} {faces}, {:.2}% of the area)",
            self.dropped_components,
            self.components,
            self.dropped_faces,
            100.0 * self.dropped_area_fraction()
        )
    }
}

/// The component of every face (`None` for a face with an out-of-range index), components
/// numbered 0, 1, ... in the order of their first face; and the number of components.
pub fn face_components(mesh: &Mesh) -> (Vec<Option<u32>>, usize) {
    let n = mesh.vertices.len();
    let mut sets = DisjointSets::new(n);
    let valid = |f: &[u32; 3]| f.iter().all(|&k| (k as usize) < n);
    for f in mesh.faces.iter().filter(|f| valid(f)) {
        sets.union(f[0] as usize, f[1] as usize);
        sets.union(f[0] as usize, f[2] as usize);
    }
    const NONE: u32 = u32::MAX;
    let mut label_of_root = vec![NONE; n];
    let mut count = 0u32;
    let labels = mesh
        .faces
        .iter()
        .map(|f| {
            if !valid(f) {
                return None;
            }
            let r = sets.find(f[0] as usize);
            if label_of_root[r] == NONE {
                label_of_root[r] = count;
                count += 1;
            }
            Some(label_of_root[r])
        })
        .collect();
    (labels, count as usize)
}

/// Keeps the connected component (faces linked through shared vertices) of largest total
/// area; ties go to the component with the lowest first face. Faces keep their order, the
/// kept vertices their relative order (compacted: vertices no kept face uses are removed, so
/// a one-component mesh without unreferenced vertices is returned unchanged). Faces with an
/// out-of-range index belong to no component and are dropped. Never fails; a mesh without
/// valid faces gives an empty mesh.
pub fn largest_component(mesh: &Mesh) -> (Mesh, ComponentsReport) {
    let (labels, components) = face_components(mesh);
    let areas: Vec<f64> = mesh
        .faces
        .iter()
        .zip(&labels)
        .map(|(f, l)| match l {
            Some(_) => {
                let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
                triangle_area(a, b, c)
            }
            None => 0.0,
        })
        .collect();
    let mut area_of = vec![0.0f64; components];
    for (l, a) in labels.iter().zip(&areas) {
        if let Some(l) = l {
            area_of[*l as usize] += a;
        }
    }
    // Strictly greater replaces: ties keep the lowest label, i.e. the lowest first face.
    let mut best: Option<u32> = None;
    for (l, &a) in area_of.iter().enumerate() {
        if best.is_none_or(|b| a > area_of[b as usize]) {
            best = Some(l as u32);
        }
    }
    let mut report = ComponentsReport {
        components,
        dropped_components: components.saturating_sub(1),
        area: areas.iter().sum(),
        ..Default::default()
    };
    let mut faces = Vec::with_capacity(mesh.faces.len());
    for ((f, l), a) in mesh.faces.iter().zip(&labels).zip(&areas) {
        if l.is_some() && *l == best {
            faces.push(*f);
        } else {
            report.dropped_faces += 1;
            report.dropped_area += a;
        }
    }
    let kept = compact(&mesh.vertices, faces);
    report.dropped_vertices = mesh.vertices.len() - kept.vertices.len();
    (kept, report)
}

/// The mesh of `faces` (indices in range) over the vertices they use, renumbered in their
/// original order.
pub(crate) fn compact(vertices: &[[f64; 3]], faces: Vec<[u32; 3]>) -> Mesh {
    let mut used = vec![false; vertices.len()];
    for &k in faces.iter().flatten() {
        used[k as usize] = true;
    }
    let mut new_index = vec![0u32; vertices.len()];
    let mut out = Vec::new();
    for (i, v) in vertices.iter().enumerate() {
        if used[i] {
            // At most the vertex count, which a Mesh indexes with u32.
            new_index[i] = out.len() as u32;
            out.push(*v);
        }
    }
    let faces = faces
        .into_iter()
        .map(|f| f.map(|k| new_index[k as usize]))
        .collect();
    Mesh {
        vertices: out,
        faces,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::repair::{connected_components, scale, surface_area};
    use crate::procedural::primitives::{disjoint_union, icosphere, translate_mesh};

    #[test]
    fn keeps_the_largest_area_not_the_most_faces() {
        // A fine small sphere (1280 faces, area ~ 4π·0.01) and a coarse big one (80 faces).
        let mut fine = icosphere(3);
        scale(&mut fine, 0.1);
        let mut coarse = translate_mesh(&icosphere(1), [5.0, 0.0, 0.0]);
        scale(&mut coarse, 2.0);
        let both = disjoint_union(&[fine.clone(), coarse.clone()]).unwrap();
        let (m, r) = largest_component(&both);
        assert_eq!(m, coarse);
        assert_eq!(
            (r.components, r.dropped_components, r.dropped_faces),
            (2, 1, 1280)
        );
        assert_eq!(r.dropped_vertices, fine.vertices.len());
        let frac = surface_area(&fine) / (surface_area(&fine) + surface_area(&coarse));
        assert!((r.dropped_area_fraction() - frac).abs() < 1e-12, "{r:?}");
        assert_eq!(
            r.to_string(),
            format!(
                "dropped 1 of 2 components (1280 faces, {:.2}% of the area)",
                100.0 * frac
            )
        );
    }

    #[test]
    fn ties_go_to_the_lowest_first_face_and_one_component_is_unchanged() {
        // b mirrors a (x -> -x): every face area is bitwise the same, so the areas tie.
        let a = icosphere(1);
        let mut b = a.clone();
        for v in &mut b.vertices {
            v[0] = -v[0];
        }
        // b's first face is face 0, but a's vertices come first.
        let mut both = disjoint_union(&[a.clone(), b.clone()]).unwrap();
        let nf = a.faces.len();
        both.faces.swap(0, nf);
        let (m, r) = largest_component(&both);
        assert_eq!(r.dropped_components, 1);
        assert_eq!(m, b, "b holds face 0");
        let (same, r) = largest_component(&a);
        assert_eq!(same, a);
        assert!(r.is_empty());
        assert_eq!(r.to_string(), "nothing dropped");
        assert_eq!(r.components, connected_components(&a));
    }

    #[test]
    fn vertex_connected_faces_are_one_component_and_bad_faces_are_dropped() {
        // Two triangles touching at one vertex: one component; an out-of-range face dropped.
        let m = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, -1.0, 0.0],
                [7.0, 7.0, 7.0],
            ],
            faces: vec![[0, 1, 2], [9, 1, 2], [0, 3, 4]],
        };
        let (labels, count) = face_components(&m);
        assert_eq!((labels, count), (vec![Some(0), None, Some(0)], 1));
        let (k, r) = largest_component(&m);
        assert_eq!(k.faces, vec![[0, 1, 2], [0, 3, 4]]);
        assert_eq!(k.vertices.len(), 5);
        assert_eq!(
            (r.dropped_components, r.dropped_faces, r.dropped_vertices),
            (0, 1, 1)
        );
        let empty = Mesh {
            vertices: vec![[0.0; 3]],
            faces: vec![],
        };
        let (k, r) = largest_component(&empty);
        assert!(k.vertices.is_empty() && k.faces.is_empty());
        assert_eq!((r.components, r.dropped_vertices), (0, 1));
    }
}

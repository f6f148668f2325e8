//! Wavefront OBJ reader (`v` and `f` records only).
//!
//! Own parser rather than tobj 4.0.5, which (checked) merges nothing across `o`/`g` groups:
//! each group gets its own compacted vertex list in first-use order, so shared vertices are
//! duplicated and the file's vertex order (needed for correspondences) is lost; it also turns
//! `f 1 2` and `l 1 2 3` into triangles, accepts NaN/inf, treats a texture index 0 as missing,
//! reports no line numbers, and overflows (a panic in debug builds) on a huge negative texture
//! index. tobj stays the reference in this module's tests.
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, clip, fan, parse_coord, text_lines};
use super::Mesh;

/// Parses OBJ text: `v x y z [w | r g b]` vertices and `f` polygons whose corners are
/// `v`, `v/vt`, `v//vn` or `v/vt/vn` with 1-based or negative (relative) vertex indices;
/// returns 0-based triangles (fan triangulation), vertices in file order. Every other record
/// (`vt`, `vn`, `l`, `p`, `o`, `g`, `usemtl`, `mtllib`, ...) is ignored, so all objects and
/// groups merge into one mesh. `#` starts a comment anywhere on a line. A file with `v` lines
/// and no `f` lines is a point cloud (no faces).
pub(crate) fn parse_obj(bytes: &[u8]) -> Result<Mesh, MeshError> {
    if bytes.is_empty() {
        return Err(MeshError::Empty);
    }
    // First pass: the vertex count, so positive forward references can be checked at once.
    let mut total_vertices = 0usize;
    for line in text_lines(bytes) {
        let (_, text) = line?;
        if content(text).split_whitespace().next() == Some("v") {
            total_vertices += 1;
        }
    }
    check_vertex_count(total_vertices)?;

    // A valid `v` line has at least 8 bytes (`v 0 0 0\n`); more `v` lines than that means a
    // parse error below, so the reservation never exceeds what the input can hold.
    let mut vertices = Vec::with_capacity(total_vertices.min(bytes.len() / 7));
    let mut faces = Vec::new();
    let mut polygon: Vec<u32> = Vec::new();
    let mut has_content = false;
    for line in text_lines(bytes) {
        let (n, text) = line?;
        let at = Location::Line(n);
        let mut tokens = content(text).split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        has_content = true;
        match keyword {
            "v" => {
                let mut xyz = [0.0; 3];
                for (k, c) in xyz.iter_mut().enumerate() {
                    let token = tokens.next().ok_or(MeshError::TooFewValues {
                        at,
                        what: "vertex",
                        found: k,
                        expected: 3,
                    })?;
                    *c = parse_coord(token, at)?;
                }
                // Optional weight or colour: must still be numbers.
                for token in tokens {
                    if token.parse::<f64>().is_err() {
                        return Err(MeshError::NotANumber {
                            at,
                            expected: "a number",
                            token: clip(token),
                        });
                    }
                }
                vertices.push(xyz);
            }
            "f" => {
                polygon.clear();
                for token in tokens {
                    polygon.push(parse_corner(token, at, vertices.len(), total_vertices)?);
                }
                if polygon.len() < 3 {
                    return Err(MeshError::DegeneratePolygon {
                        at,
                        count: polygon.len() as u64,
                    });
                }
                fan(&polygon, &mut faces);
            }
            _ => {}
        }
    }
    if !has_content {
        return Err(MeshError::Empty);
    }
    if vertices.is_empty() {
        // Faces without vertices already failed their index check.
        return Err(MeshError::NoVertices);
    }
    Ok(Mesh { vertices, faces })
}

/// The part of a line before any `#` comment.
fn content(line: &str) -> &str {
    line.split('#').next().unwrap_or("")
}

/// Resolves one face corner to a 0-based vertex index. `defined` is the number of vertices
/// before this line (the base of relative indices), `total` the number in the whole file.
fn parse_corner(token: &str, at: Location, defined: usize, total: usize) -> Result<u32, MeshError> {
    let mut parts = token.split('/');
    let vertex = parts.next().unwrap_or("");
    let bad = || MeshError::NotANumber {
        at,
        expected: "a vertex index",
        token: clip(token),
    };
    // Texture and normal indices are not used, but they must be integers when present.
    for (k, part) in parts.enumerate() {
        if k >= 2 || (!part.is_empty() && part.parse::<i64>().is_err()) {
            return Err(bad());
        }
    }
    let index: i128 = vertex.parse().map_err(|_| bad())?;
    let resolved = if index > 0 {
        if index > total as i128 {
            return Err(MeshError::IndexOutOfRange {
                at,
                index,
                count: total,
            });
        }
        index - 1
    } else if index < 0 {
        if -index > defined as i128 {
            return Err(MeshError::RelativeIndexBeforeStart {
                at,
                index,
                available: defined,
            });
        }
        defined as i128 + index
    } else {
        return Err(MeshError::ZeroIndex { at });
    };
    // `total` fits u32 (checked by the caller), so the resolved index does too.
    u32::try_from(resolved).map_err(|_| MeshError::IndexOutOfRange {
        at,
        index,
        count: total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Mesh, MeshError> {
        parse_obj(s.as_bytes())
    }

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

    #[test]
    fn triangle_and_quad_fan() {
        let m = parse(&format!("{SQUARE}f 1 2 3 4\n")).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.vertices[2], [1.0, 1.0, 0.0]);
        let m = parse(&format!("{SQUARE}v 0.5 2 0\nf 1 2 3 5 4\n")).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 4], [0, 4, 3]]);
    }

    #[test]
    fn corner_forms_comments_crlf_and_groups() {
        let text = "# header\r\nv 0 0 0\r\nv 1 0 0 1.0\r\nv 1 1 0 0.5 0.5 0.5\r\nv 0 1 0\r\n\
                    vt 0 0\nvn 0 0 1\no a\ng part\nusemtl skin\nf 1/1 2/1/1 3//1 # tri\n\
                    g other\ns off\nf 1 3 4\nl 1 2 3\np 4\n";
        let m = parse(text).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn negative_relative_indices() {
        // -1 is the most recent vertex at the time the face is read.
        let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -1 -2 -3\n").unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [3, 2, 1]]);
        let m = parse(&format!("{SQUARE}f 1 -3 -2\n")).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn forward_positive_reference_is_accepted() {
        let m = parse("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn vertices_without_faces_are_a_point_cloud() {
        let m = parse("v 0 0 0\nv 1 0 0 1.0\n# no faces\nvn 0 0 1\nv 0 1 0\n").unwrap();
        assert_eq!(
            m.vertices,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert!(m.faces.is_empty());
    }

    #[test]
    fn full_precision_coordinates() {
        let m = parse("v 0.1 -2.5e-300 1e300\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(m.vertices[0], [0.1, -2.5e-300, 1e300]);
    }

    #[test]
    fn errors() {
        let e = |s: &str| parse(s).unwrap_err();
        assert_eq!(e(""), MeshError::Empty);
        assert_eq!(e("# nothing\n\n   \n"), MeshError::Empty);
        assert_eq!(e("vt 0 0\nvn 0 0 1\n"), MeshError::NoVertices);
        let at = Location::Line(4);
        assert_eq!(
            e(&format!("{SQUARE}f 0 1 2")),
            MeshError::ZeroIndex {
                at: Location::Line(5)
            }
        );
        assert_eq!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"),
            MeshError::IndexOutOfRange {
                at,
                index: 4,
                count: 3
            }
        );
        assert_eq!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"),
            MeshError::RelativeIndexBeforeStart {
                at,
                index: -4,
                available: 3
            }
        );
        assert!(matches!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n"),
            MeshError::NotANumber {
                at: Location::Line(4),
                ..
            }
        ));
        assert!(matches!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3/a\n"),
            MeshError::NotANumber {
                at: Location::Line(4),
                ..
            }
        ));
        assert!(matches!(
            e("v 0 abc 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            MeshError::NotANumber {
                at: Location::Line(1),
                ..
            }
        ));
        assert_eq!(
            e("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            MeshError::TooFewValues {
                at: Location::Line(1),
                what: "vertex",
                found: 2,
                expected: 3
            }
        );
        for bad in ["NaN", "inf", "-infinity", "1e400"] {
            assert_eq!(
                e(&format!("v 0 0 0\nv 1 {bad} 0\nv 0 1 0\nf 1 2 3\n")),
                MeshError::NonFinite {
                    at: Location::Line(2),
                    value: bad.to_owned()
                }
            );
        }
        assert_eq!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"),
            MeshError::DegeneratePolygon { at, count: 2 }
        );
        assert_eq!(
            e("v 0 0 0\nf\n"),
            MeshError::DegeneratePolygon {
                at: Location::Line(2),
                count: 0
            }
        );
        assert_eq!(
            parse_obj(b"v 0 0 0\n\xFFv\n").unwrap_err(),
            MeshError::NotText {
                at: Location::Line(2)
            }
        );
        // A texture index that overflowed tobj's arithmetic is simply validated as an integer.
        assert!(
            parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/-9223372036854775807 2/1 3/1\n").is_ok()
        );
        assert!(matches!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999999999999999999999\n"),
            MeshError::NotANumber { .. }
        ));
    }

    #[test]
    fn error_messages_are_one_line_with_line_numbers() {
        let msg = parse(&format!("{SQUARE}f 0 1 2")).unwrap_err().to_string();
        assert_eq!(
            msg,
            "line 5: face index 0 is out of range (OBJ indices are 1-based)"
        );
        let msg = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n")
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("line 4: relative face index -4"), "{msg}");
        assert!(!msg.contains('\n'));
    }

    /// tobj (multi-index mode, one group) and this reader agree on the triangles as
    /// coordinate triples; tobj renumbers vertices in first-use order, so compare positions.
    #[test]
    fn agrees_with_tobj_on_a_single_group_file() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nv 9 9 9\n\
                    f 1 2 5\nf 2 3 5\nf 3 4 -2\nf 4 1 5\nf 4 3 2 1\n";
        let ours = parse(text).unwrap();
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ..Default::default()
        };
        let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(text), &opts, |_| {
            Ok((Vec::new(), Default::default()))
        })
        .unwrap();
        assert_eq!(models.len(), 1);
        let tm = &models[0].mesh;
        let pos = |i: u32| {
            let i = i as usize * 3;
            [tm.positions[i], tm.positions[i + 1], tm.positions[i + 2]]
        };
        let theirs: Vec<[[f64; 3]; 3]> = tm
            .indices
            .chunks(3)
            .map(|t| [pos(t[0]), pos(t[1]), pos(t[2])])
            .collect();
        let mine: Vec<[[f64; 3]; 3]> = ours
            .faces
            .iter()
            .map(|f| f.map(|i| ours.vertices[i as usize]))
            .collect();
        assert_eq!(mine, theirs);
    }
}

//! Object File Format (OFF) reader, ascii only.
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, clip, fan, parse_coord, text_lines};
use super::Mesh;

/// Smallest number of bytes a vertex line (`0 0 0\n`) and a triangle line (`3 0 1 2\n`) take;
/// used to reject header counts the file cannot hold before anything is reserved.
const MIN_VERTEX_BYTES: u64 = 6;
const MIN_FACE_BYTES: u64 = 8;

/// Parses OFF text: an optional `[ST][C][N]OFF` keyword line (counts may follow on the same
/// line, also glued as in `OFF1234 5 0`), a `vertices faces [edges]` line, one vertex per line
/// (`x y z`, extra values such as colours or normals ignored) and one face per line
/// (`n i_1 .. i_n` with 0-based indices, trailing colour values ignored). `#` starts a comment,
/// blank lines are skipped. Polygons are fan-triangulated; the result is 0-based. A face count
/// of 0 gives a point cloud (no faces).
pub(crate) fn parse_off(bytes: &[u8]) -> Result<Mesh, MeshError> {
    let mut lines = text_lines(bytes).filter_map(|line| match line {
        Ok((n, text)) => {
            let text = text.split('#').next().unwrap_or("").trim();
            (!text.is_empty()).then_some(Ok((n, text)))
        }
        Err(e) => Some(Err(e)),
    });
    let Some(first) = lines.next() else {
        return Err(MeshError::Empty);
    };
    let (header_line, header) = first?;
    let at = Location::Line(header_line);

    // Counts: on the keyword line, on the next line, or (keyword omitted) on the first line.
    let mut counts: Vec<&str> = Vec::new();
    let mut tokens = header.split_whitespace();
    let keyword = tokens.next().unwrap_or("");
    let mut counts_line = header_line;
    if keyword.bytes().next().is_some_and(|b| b.is_ascii_digit()) {
        counts.push(keyword);
    } else {
        let glued = strip_keyword(keyword).ok_or_else(|| MeshError::BadHeader {
            at,
            detail: format!("expected \"OFF\", found {:?}", clip(keyword)),
        })?;
        if !glued.is_empty() {
            counts.push(glued);
        }
    }
    counts.extend(tokens);
    if counts.is_empty() {
        let (n, text) = lines.next().ok_or_else(|| MeshError::Truncated {
            detail: "missing the vertex and face counts after \"OFF\"".into(),
        })??;
        counts_line = n;
        counts.extend(text.split_whitespace());
    }
    let at = Location::Line(counts_line);
    if counts.len() < 2 || counts.len() > 3 {
        return Err(MeshError::BadHeader {
            at,
            detail: format!(
                "expected \"vertices faces [edges]\", found {} values",
                counts.len()
            ),
        });
    }
    let count = |token: &str| -> Result<u64, MeshError> {
        token.parse::<u64>().map_err(|_| MeshError::NotANumber {
            at,
            expected: "a count",
            token: clip(token),
        })
    };
    let nv = count(counts[0])?;
    let nf = count(counts[1])?;
    if let Some(ne) = counts.get(2) {
        count(ne)?;
    }

    // A file of `len` bytes holds at most (len + 1) / 6 vertex lines (the last line may lack
    // its newline), and the faces fit in what the vertices leave.
    let len = bytes.len();
    let room = len as u64 + 1;
    let max_v = room / MIN_VERTEX_BYTES;
    if nv > max_v {
        return Err(MeshError::AbsurdCount {
            what: "vertices".into(),
            declared: nv,
            max: max_v,
            len,
        });
    }
    let max_f = (room - nv * MIN_VERTEX_BYTES) / MIN_FACE_BYTES;
    if nf > max_f {
        return Err(MeshError::AbsurdCount {
            what: "faces".into(),
            declared: nf,
            max: max_f,
            len,
        });
    }
    // Bounded by len / 6 above, so it fits usize.
    let nv_usize = usize::try_from(nv).map_err(|_| MeshError::TooManyVertices(nv))?;
    check_vertex_count(nv_usize)?;

    let mut vertices = Vec::with_capacity(nv_usize);
    for found in 0..nv_usize {
        let (n, text) = lines.next().ok_or_else(|| MeshError::Truncated {
            detail: format!("expected {nv} vertices, found {found}"),
        })??;
        let at = Location::Line(n);
        let mut tokens = text.split_whitespace();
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
        vertices.push(xyz);
    }

    let mut faces = Vec::with_capacity(usize::try_from(nf).unwrap_or(0));
    let mut polygon: Vec<u32> = Vec::new();
    for found in 0..nf {
        let (n, text) = lines.next().ok_or_else(|| MeshError::Truncated {
            detail: format!("expected {nf} faces, found {found}"),
        })??;
        let at = Location::Line(n);
        let mut tokens = text.split_whitespace();
        let size_token = tokens.next().unwrap_or("");
        let size: u64 = size_token.parse().map_err(|_| MeshError::NotANumber {
            at,
            expected: "a polygon size",
            token: clip(size_token),
        })?;
        if size < 3 {
            return Err(MeshError::DegeneratePolygon { at, count: size });
        }
        polygon.clear();
        // Iterate the tokens, not `size`: a huge declared size costs nothing.
        for token in tokens {
            if polygon.len() as u64 == size {
                break;
            }
            let index: i128 = token.parse().map_err(|_| MeshError::NotANumber {
                at,
                expected: "a vertex index",
                token: clip(token),
            })?;
            if index < 0 || index >= nv as i128 {
                return Err(MeshError::IndexOutOfRange {
                    at,
                    index,
                    count: nv_usize,
                });
            }
            // In range of nv, which fits u32.
            polygon.push(index as u32);
        }
        if (polygon.len() as u64) < size {
            return Err(MeshError::CountMismatch {
                at,
                detail: format!("face declares {size} vertices but lists {}", polygon.len()),
            });
        }
        fan(&polygon, &mut faces);
    }
    if let Some(extra) = lines.next() {
        let (n, _) = extra?;
        return Err(MeshError::CountMismatch {
            at: Location::Line(n),
            detail: format!("header declares {nv} vertices and {nf} faces but more data follows"),
        });
    }
    if vertices.is_empty() {
        // Faces without vertices already failed their index check.
        return Err(MeshError::NoVertices);
    }
    Ok(Mesh { vertices, faces })
}

/// Strips an `[ST][C][N]OFF` keyword and returns what is glued after it (digits of a count in
/// some broken exporters); `None` if the token is not such a keyword.
fn strip_keyword(token: &str) -> Option<&str> {
    let t = token.strip_prefix("ST").unwrap_or(token);
    let t = t.strip_prefix('C').unwrap_or(t);
    let t = t.strip_prefix('N').unwrap_or(t);
    let rest = t.strip_prefix("OFF")?;
    rest.bytes().all(|b| b.is_ascii_digit()).then_some(rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Mesh, MeshError> {
        parse_off(s.as_bytes())
    }

    const CUBE_TOP: &str = "OFF\n# a square\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\n4 0 1 2 3\n";

    #[test]
    fn quad_is_fan_triangulated() {
        let m = parse(CUBE_TOP).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.vertices[2], [1.0, 1.0, 0.0]);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn header_variants() {
        let body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        for header in [
            "OFF\n3 1 0\n",
            "OFF 3 1 0\n",
            "OFF3 1 0\n",
            "3 1\n",
            "COFF\n3 1 3\n",
        ] {
            let m = parse(&format!("{header}{body}")).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2]], "{header:?}");
        }
        // Colours after vertices and faces, comments after data, CRLF.
        let m = parse("COFF\r\n3 1 0\r\n0 0 0 255 0 0 255\r\n1 0 0 0 0 0 0\r\n0 1 0 # c\r\n3 2 1 0 0.5 0.5 0.5\r\n")
            .unwrap();
        assert_eq!(m.faces, vec![[2, 1, 0]]);
        assert_eq!(m.vertices[1], [1.0, 0.0, 0.0]);
    }

    #[test]
    fn zero_faces_is_a_point_cloud() {
        let m = parse("OFF\n3 0 0\n0 0 0\n1 0 0 9 9 9\n0 1 0\n").unwrap();
        assert_eq!(
            m.vertices,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert!(m.faces.is_empty());
    }

    #[test]
    fn errors() {
        let e = |s: &str| parse(s).unwrap_err();
        assert_eq!(e(""), MeshError::Empty);
        assert_eq!(e("# only a comment\n"), MeshError::Empty);
        assert!(matches!(
            e("PLY\n3 1 0\n"),
            MeshError::BadHeader {
                at: Location::Line(1),
                ..
            }
        ));
        assert!(matches!(
            e("OFF\n3\n"),
            MeshError::BadHeader {
                at: Location::Line(2),
                ..
            }
        ));
        assert!(matches!(e("OFF\n"), MeshError::Truncated { .. }));
        assert!(matches!(
            e("OFF\nthree 1 0\n"),
            MeshError::NotANumber {
                at: Location::Line(2),
                ..
            }
        ));
        assert_eq!(
            e("OFF\n3 1 0\n0.000001 0.000002 0.000003\n1.000001 0.000002 0.000003\n"),
            MeshError::Truncated {
                detail: "expected 3 vertices, found 2".into()
            }
        );
        assert_eq!(
            e("OFF\n3 2 0\n0.5 0.5 0.5\n1.5 0.5 0.5\n0.5 1.5 0.5\n3 0 1 2\n"),
            MeshError::Truncated {
                detail: "expected 2 faces, found 1".into()
            }
        );
        assert_eq!(e("OFF\n0 0 0\n"), MeshError::NoVertices);
        assert!(matches!(
            e("OFF\n2 0 0\n0 0 0\n1 0 0\n3 0 1 1\n"),
            MeshError::CountMismatch {
                at: Location::Line(5),
                ..
            }
        ));
        assert_eq!(
            e("OFF\n3 1 0\n0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n"),
            MeshError::NonFinite {
                at: Location::Line(4),
                value: "nan".into()
            }
        );
        assert!(matches!(
            e("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n"),
            MeshError::NotANumber {
                at: Location::Line(4),
                ..
            }
        ));
        assert_eq!(
            e("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n"),
            MeshError::TooFewValues {
                at: Location::Line(4),
                what: "vertex",
                found: 2,
                expected: 3
            }
        );
        assert_eq!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
            MeshError::IndexOutOfRange {
                at: Location::Line(6),
                index: 3,
                count: 3
            }
        );
        assert_eq!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"),
            MeshError::IndexOutOfRange {
                at: Location::Line(6),
                index: -1,
                count: 3
            }
        );
        assert_eq!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n"),
            MeshError::DegeneratePolygon {
                at: Location::Line(6),
                count: 2
            }
        );
        assert!(matches!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n"),
            MeshError::CountMismatch {
                at: Location::Line(6),
                ..
            }
        ));
        assert!(matches!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n1000000000000 0 1 2\n"),
            MeshError::CountMismatch {
                at: Location::Line(6),
                ..
            }
        ));
        assert!(matches!(
            e("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n"),
            MeshError::CountMismatch {
                at: Location::Line(7),
                ..
            }
        ));
    }

    #[test]
    fn absurd_header_counts_fail_before_allocating() {
        let e = parse("OFF\n1000000000000 1 0\n0 0 0\n").unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::AbsurdCount {
                    declared: 1_000_000_000_000,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse("OFF\n3 1000000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap_err();
        assert!(
            matches!(e, MeshError::AbsurdCount { ref what, .. } if what == "faces"),
            "{e}"
        );
        let e = parse("OFF\n18446744073709551615 18446744073709551615 0\n").unwrap_err();
        assert!(matches!(e, MeshError::AbsurdCount { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "header declares 18446744073709551615 vertices but a 48-byte file can hold at most 8 \
             (truncated or corrupt file)"
        );
        // The bound is tight enough for the smallest real file (no trailing newline).
        assert!(parse("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2").is_ok());
    }
}

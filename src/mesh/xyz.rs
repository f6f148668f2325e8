//! Point cloud text reader (`.xyz`, `.pts`, `.txt`): one point per line, x y z first.
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, parse_coord, text_lines};
use super::Mesh;

/// Parses a point-per-line text file: the first three fields of a line are x y z, further
/// fields (normals, colours, intensity) are ignored. A line holding a comma is split at commas
/// (fields trimmed), any other at whitespace. Blank lines and lines starting with `#` or `//`
/// are skipped. The first other line may be a header: one integer (the point count of Leica
/// and Faro `.pts` files, checked against the points that follow) or column names (each field
/// starts with a letter and is no number, e.g. `X,Y,Z,R,G,B`), skipped. Coordinates must be
/// finite, as in OBJ. The result has no faces.
pub(crate) fn parse_xyz(bytes: &[u8]) -> Result<Mesh, MeshError> {
    // At most one point per line, and a point line has at least 6 bytes (`0 0 0\n`).
    let lines = bytes.iter().filter(|&&b| b == b'\n').count() + 1;
    let mut vertices = Vec::with_capacity(lines.min(bytes.len() / 6));
    let mut first = true;
    let mut declared: Option<(u64, usize)> = None;
    let mut fields: Vec<&str> = Vec::new();
    for line in text_lines(bytes) {
        let (n, text) = line?;
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') || text.starts_with("//") {
            continue;
        }
        let at = Location::Line(n);
        fields.clear();
        if text.contains(',') {
            fields.extend(text.split(',').map(str::trim));
        } else {
            fields.extend(text.split_whitespace());
        }
        if std::mem::take(&mut first) {
            if let [count] = fields[..] {
                if let Ok(count) = count.parse::<u64>() {
                    declared = Some((count, n));
                    continue;
                }
            }
            if fields.iter().all(|f| is_name(f)) {
                continue;
            }
        }
        if fields.len() < 3 {
            return Err(MeshError::TooFewValues {
                at,
                what: "point",
                found: fields.len(),
                expected: 3,
            });
        }
        let mut xyz = [0.0; 3];
        for (c, field) in xyz.iter_mut().zip(&fields) {
            *c = parse_coord(field, at).map_err(|e| match e {
                // An empty comma-separated field gets a clearer token than "".
                MeshError::NotANumber { at, expected, .. } if field.is_empty() => {
                    MeshError::NotANumber {
                        at,
                        expected,
                        token: "(empty field)".into(),
                    }
                }
                e => e,
            })?;
        }
        vertices.push(xyz);
    }
    if first {
        return Err(MeshError::Empty);
    }
    if let Some((count, line)) = declared {
        if count != vertices.len() as u64 {
            return Err(MeshError::CountMismatch {
                at: Location::Line(line),
                detail: format!(
                    "the header declares {count} points but the file has {}",
                    vertices.len()
                ),
            });
        }
    }
    if vertices.is_empty() {
        return Err(MeshError::NoVertices);
    }
    check_vertex_count(vertices.len())?;
    vertices.shrink_to_fit();
    Ok(Mesh {
        vertices,
        faces: Vec::new(),
    })
}

/// A column name: starts with a letter or `_` and is not a number (`nan`, `inf` are).
fn is_name(field: &str) -> bool {
    field
        .chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
        && field.parse::<f64>().is_err()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Mesh, MeshError> {
        parse_xyz(s.as_bytes())
    }

    const POINTS: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [1.5, -2.0, 3.0], [1e-3, 2e10, -0.25]];

    fn cloud(m: Mesh) {
        assert_eq!(m.vertices, POINTS);
        assert!(m.faces.is_empty());
    }

    #[test]
    fn separators_comments_and_extra_columns() {
        cloud(parse("0 0 0\n1.5 -2 3\n0.001 2e10 -0.25\n").unwrap());
        cloud(parse("0,0,0\n1.5, -2 ,3\r\n0.001,2e10,-0.25").unwrap());
        cloud(parse("0\t0\t0\n1.5\t-2\t3\n 0.001 \t 2e10  -0.25\t\n").unwrap());
        cloud(
            parse(
                "# scan 4\n\n// CloudCompare\n0 0 0 0 0 1 255 0 0\n  # indented\n\
                 1.5 -2 3 0 0 1 0 255 0\n0.001 2e10 -0.25 0.5 0.5 0.5 0 0 255 0.75\n\n",
            )
            .unwrap(),
        );
        cloud(parse("0,0,0,12,ab\n1.5,-2,3,,\n0.001,2e10,-0.25,1,1\n").unwrap());
    }

    #[test]
    fn headers() {
        cloud(parse("3\n0 0 0 10 1 2 3\n1.5 -2 3 10 1 2 3\n0.001 2e10 -0.25 10 1 2 3\n").unwrap());
        cloud(parse("# made by hand\n   3  \n0 0 0\n1.5 -2 3\n0.001 2e10 -0.25\n").unwrap());
        cloud(
            parse("x y z nx ny nz\n0 0 0 0 0 1\n1.5 -2 3 0 0 1\n0.001 2e10 -0.25 0 0 1\n").unwrap(),
        );
        cloud(parse("X,Y,Z,R,G,B\n0,0,0,1,2,3\n1.5,-2,3,1,2,3\n0.001,2e10,-0.25,1,2,3\n").unwrap());
        assert_eq!(
            parse("# count\n4\n0 0 0\n1.5 -2 3\n0.001 2e10 -0.25\n").unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Line(2),
                detail: "the header declares 4 points but the file has 3".into()
            }
        );
        assert!(matches!(
            parse("2\n0 0 0\n1.5 -2 3\n0.001 2e10 -0.25\n").unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Line(1),
                ..
            }
        ));
        // Only the first line can be a header.
        assert_eq!(
            parse("0 0 0\n3\n").unwrap_err(),
            MeshError::TooFewValues {
                at: Location::Line(2),
                what: "point",
                found: 1,
                expected: 3
            }
        );
        assert!(matches!(
            parse("x y z\nx y z\n").unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(2),
                ..
            }
        ));
        // A header that mixes names and numbers is not tolerated.
        assert!(matches!(
            parse("x y 1\n0 0 0\n").unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(1),
                ..
            }
        ));
    }

    #[test]
    fn errors() {
        let e = |s: &str| parse(s).unwrap_err();
        assert_eq!(e(""), MeshError::Empty);
        assert_eq!(e("# nothing\n\n// here\n"), MeshError::Empty);
        assert_eq!(e("x y z\n"), MeshError::NoVertices);
        assert_eq!(e("0\n# none\n"), MeshError::NoVertices);
        assert_eq!(
            e("0 0 0\n1 2\n"),
            MeshError::TooFewValues {
                at: Location::Line(2),
                what: "point",
                found: 2,
                expected: 3
            }
        );
        assert_eq!(
            e("0 0 0\n1 2 abc 4\n"),
            MeshError::NotANumber {
                at: Location::Line(2),
                expected: "a number",
                token: "abc".into()
            }
        );
        assert_eq!(
            e("0,0,0\n1,,3\n"),
            MeshError::NotANumber {
                at: Location::Line(2),
                expected: "a number",
                token: "(empty field)".into()
            }
        );
        assert!(matches!(e("0;0;0\n"), MeshError::TooFewValues { .. }));
        assert!(matches!(e("nan nan nan\n"), MeshError::NonFinite { .. }));
        for bad in ["nan", "-inf", "1e400"] {
            assert_eq!(
                e(&format!("0 0 0\n1 {bad} 0\n")),
                MeshError::NonFinite {
                    at: Location::Line(2),
                    value: bad.into()
                }
            );
        }
        assert_eq!(
            parse_xyz(b"0 0 0\n\xff 1 1\n").unwrap_err(),
            MeshError::NotText {
                at: Location::Line(2)
            }
        );
        let msg = e("0 0 0\n1 2\n").to_string();
        assert_eq!(msg, "line 2: point has 2 values, expected at least 3");
    }
}

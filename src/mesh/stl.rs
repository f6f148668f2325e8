//! STL reader, binary and ascii.
//!
//! STL stores every facet with its own three vertex copies (a triangle soup) and a normal.
//! The reader returns the raw soup: vertices in file order, facet `i` as the face
//! `[3i, 3i+1, 3i+2]`; normals and the binary attribute word are ignored. Welding the
//! copies into a surface is [`weld`](super::weld::weld)'s job (run by
//! [`clean`](super::clean::clean)).
//!
//! Which variant a file is: many binary files start with `solid` too (it is a common header
//! text), so the binary size rule comes first: a file of `84 + 50·n` bytes, `n` the
//! little-endian u32 at byte 80, is binary. Otherwise a file whose first word is `solid` is
//! parsed as ascii; if that fails and the file is not text (a NUL byte or invalid UTF-8), it
//! is reported as a binary file of the wrong size, which is what it most likely is.
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, clip, parse_coord, text_lines};
use super::Mesh;

/// Binary STL: 80-byte header, u32 facet count.
const HEADER_BYTES: usize = 84;
/// Binary STL facet: normal and three vertices as 12 f32, then a u16 attribute word.
const FACET_BYTES: usize = 50;

/// Parses STL bytes (binary or ascii, see the module documentation) into the raw soup.
pub(crate) fn parse_stl(bytes: &[u8]) -> Result<Mesh, MeshError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::Empty);
    }
    if let Some(n) = binary_facet_count(bytes) {
        if binary_len(n) == bytes.len() as u64 {
            return parse_binary(bytes, n);
        }
    }
    if starts_with_solid(bytes) {
        return parse_ascii(bytes).map_err(|e| {
            let text = !bytes.contains(&0) && std::str::from_utf8(bytes).is_ok();
            if text {
                e
            } else {
                binary_size_error(bytes)
            }
        });
    }
    Err(binary_size_error(bytes))
}

/// The facet count of a binary header, if the file is long enough to have one.
fn binary_facet_count(bytes: &[u8]) -> Option<u32> {
    let word = bytes.get(80..HEADER_BYTES)?;
    Some(u32::from_le_bytes([word[0], word[1], word[2], word[3]]))
}

/// The exact length of a binary STL with `n` facets.
fn binary_len(n: u32) -> u64 {
    HEADER_BYTES as u64 + FACET_BYTES as u64 * u64::from(n)
}

/// Why `bytes`, read as binary STL, do not match the size rule.
fn binary_size_error(bytes: &[u8]) -> MeshError {
    let len = bytes.len();
    let Some(n) = binary_facet_count(bytes) else {
        return MeshError::Truncated {
            detail: format!(
                "a binary STL starts with an {HEADER_BYTES}-byte header (80 bytes, then the \
                 facet count) but the file has {len} bytes, and it is not ascii STL (which \
                 starts with \"solid\")"
            ),
        };
    };
    let expected = binary_len(n);
    if (len as u64) < expected {
        MeshError::AbsurdCount {
            what: "facets".into(),
            declared: u64::from(n),
            max: ((len - HEADER_BYTES) / FACET_BYTES) as u64,
            len,
        }
    } else {
        MeshError::TrailingBytes {
            // expected < len, so it fits usize.
            at: Location::Byte(expected as usize),
            count: len - expected as usize,
            facets: u64::from(n),
        }
    }
}

/// Parses a binary STL whose length is exactly `binary_len(n)`.
fn parse_binary(bytes: &[u8], n: u32) -> Result<Mesh, MeshError> {
    if n == 0 {
        return Err(MeshError::NoFaces);
    }
    // n facets fit in the file, so 3n fits usize.
    let nv = 3 * n as usize;
    check_vertex_count(nv)?;
    let mut vertices = Vec::with_capacity(nv);
    let mut faces = Vec::with_capacity(n as usize);
    for (i, facet) in bytes[HEADER_BYTES..].chunks_exact(FACET_BYTES).enumerate() {
        // Skip the normal (12 bytes); the attribute word (last 2) is ignored too.
        for corner in facet[12..48].chunks_exact(12) {
            let mut xyz = [0.0; 3];
            for (c, raw) in xyz.iter_mut().zip(corner.chunks_exact(4)) {
                let v = f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]);
                if !v.is_finite() {
                    return Err(MeshError::NonFinite {
                        at: Location::Face(i),
                        value: v.to_string(),
                    });
                }
                *c = f64::from(v);
            }
            vertices.push(xyz);
        }
        // i < n <= u32::MAX / 3 by check_vertex_count.
        let k = 3 * i as u32;
        faces.push([k, k + 1, k + 2]);
    }
    Ok(Mesh { vertices, faces })
}

/// True if the first word (after a byte-order mark and white space) is `solid`, any case.
fn starts_with_solid(bytes: &[u8]) -> bool {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let rest = &bytes[start..];
    rest.len() >= 5
        && rest[..5].eq_ignore_ascii_case(b"solid")
        && rest.get(5).is_none_or(u8::is_ascii_whitespace)
}

/// True if `token` is `keyword`, compared case-insensitively.
fn is(token: Option<&str>, keyword: &str) -> bool {
    token.is_some_and(|t| t.eq_ignore_ascii_case(keyword))
}

/// `text` quoted and clipped for an error message.
fn quoted(text: &str) -> String {
    format!("{:?}", clip(text))
}

/// Parses ascii STL, one record per line (keywords compared case-insensitively):
///
/// ```text
/// solid [name]
///   facet normal nx ny nz
///     outer loop
///       vertex x y z      (exactly three)
///     endloop
///   endfacet
///   ...
/// endsolid [name]
/// ```
///
/// Several `solid ... endsolid` blocks in one file are read as one mesh. Normal components
/// must be numbers (NaN is accepted, some writers emit it for degenerate facets) and are
/// ignored; vertex coordinates must be finite. A file that ends before `endsolid` is an error
/// (the sign of a cut-off file).
fn parse_ascii(bytes: &[u8]) -> Result<Mesh, MeshError> {
    let mut lines = text_lines(bytes).filter_map(|line| match line {
        Ok((n, text)) => {
            let text = text.trim();
            (!text.is_empty()).then_some(Ok((n, text)))
        }
        Err(e) => Some(Err(e)),
    });
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();

    while let Some(line) = lines.next() {
        let (n, text) = line?;
        if !is(text.split_whitespace().next(), "solid") {
            return Err(MeshError::UnexpectedRecord {
                at: Location::Line(n),
                expected: "\"solid\" (or the end of the file after \"endsolid\")",
                found: quoted(text),
            });
        }
        loop {
            let (n, text) = lines.next().ok_or_else(|| MeshError::Truncated {
                detail: format!(
                    "the file ends after {} facets, before \"endsolid\"",
                    faces.len()
                ),
            })??;
            let at = Location::Line(n);
            let mut tokens = text.split_whitespace();
            let keyword = tokens.next();
            if is(keyword, "endsolid") {
                break;
            }
            if !is(keyword, "facet") || !is(tokens.next(), "normal") {
                return Err(MeshError::UnexpectedRecord {
                    at,
                    expected: "\"facet normal nx ny nz\" or \"endsolid\"",
                    found: quoted(text),
                });
            }
            let mut found = 0;
            for token in tokens {
                if found == 3 {
                    return Err(MeshError::UnexpectedRecord {
                        at,
                        expected: "the end of the line after three normal components",
                        found: quoted(token),
                    });
                }
                token.parse::<f64>().map_err(|_| MeshError::NotANumber {
                    at,
                    expected: "a normal component",
                    token: clip(token),
                })?;
                found += 1;
            }
            if found < 3 {
                return Err(MeshError::TooFewValues {
                    at,
                    what: "facet normal",
                    found,
                    expected: 3,
                });
            }
            let facet = faces.len();
            let mut next = |what: &'static str| {
                lines.next().unwrap_or_else(|| {
                    Err(MeshError::Truncated {
                        detail: format!(
                            "the file ends inside facet {facet} (0-based), before {what}"
                        ),
                    })
                })
            };
            let (n, text) = next("\"outer loop\"")?;
            let mut tokens = text.split_whitespace();
            if !is(tokens.next(), "outer") || !is(tokens.next(), "loop") || tokens.next().is_some()
            {
                return Err(MeshError::UnexpectedRecord {
                    at: Location::Line(n),
                    expected: "\"outer loop\"",
                    found: quoted(text),
                });
            }
            let mut corners = [[0.0; 3]; 3];
            let mut count = 0usize;
            loop {
                let (n, text) = next("\"endloop\"")?;
                let at = Location::Line(n);
                let mut tokens = text.split_whitespace();
                let keyword = tokens.next();
                if is(keyword, "endloop") && tokens.next().is_none() {
                    if count < 3 {
                        return Err(MeshError::CountMismatch {
                            at,
                            detail: format!(
                                "facet {facet} (0-based) has {count} vertices, expected 3"
                            ),
                        });
                    }
                    break;
                }
                if !is(keyword, "vertex") {
                    return Err(MeshError::UnexpectedRecord {
                        at,
                        expected: "\"vertex x y z\" or \"endloop\"",
                        found: quoted(text),
                    });
                }
                if count == 3 {
                    return Err(MeshError::CountMismatch {
                        at,
                        detail: format!(
                            "facet {facet} (0-based) has more than 3 vertices (STL facets are \
                             triangles)"
                        ),
                    });
                }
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
                if let Some(extra) = tokens.next() {
                    return Err(MeshError::UnexpectedRecord {
                        at,
                        expected: "the end of the line after three coordinates",
                        found: quoted(extra),
                    });
                }
                corners[count] = xyz;
                count += 1;
            }
            let (n, text) = next("\"endfacet\"")?;
            let mut tokens = text.split_whitespace();
            if !is(tokens.next(), "endfacet") || tokens.next().is_some() {
                return Err(MeshError::UnexpectedRecord {
                    at: Location::Line(n),
                    expected: "\"endfacet\"",
                    found: quoted(text),
                });
            }
            check_vertex_count(vertices.len() + 3)?;
            // Checked just above: the three new indices fit u32.
            let k = vertices.len() as u32;
            vertices.extend_from_slice(&corners);
            faces.push([k, k + 1, k + 2]);
        }
    }
    if faces.is_empty() {
        return Err(MeshError::NoFaces);
    }
    Ok(Mesh { vertices, faces })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::write::{write_stl_ascii, write_stl_binary};
    use crate::mesh::{parse_mesh, MeshFormat};
    use crate::procedural::primitives::icosphere;
    use proptest::prelude::*;

    type Writer = fn(&Mesh, &mut Vec<u8>) -> std::io::Result<()>;

    fn writers() -> [(&'static str, Writer); 2] {
        [
            ("stl binary", |m, w| write_stl_binary(m, w)),
            ("stl ascii", |m, w| write_stl_ascii(m, w)),
        ]
    }

    fn bytes_of(write: Writer, mesh: &Mesh) -> Vec<u8> {
        let mut out = Vec::new();
        write(mesh, &mut out).unwrap();
        out
    }

    /// What an STL of `mesh` holds: three f32-rounded vertex copies per face.
    fn soup_f32(mesh: &Mesh) -> Mesh {
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        for f in &mesh.faces {
            let k = vertices.len() as u32;
            for &i in f {
                vertices.push(mesh.vertices[i as usize].map(|c| f64::from(c as f32)));
            }
            faces.push([k, k + 1, k + 2]);
        }
        Mesh { vertices, faces }
    }

    fn parse(bytes: &[u8]) -> Result<Mesh, MeshError> {
        parse_mesh(bytes, MeshFormat::Stl)
    }

    fn tetra() -> Mesh {
        Mesh {
            vertices: vec![
                [0.1, 0.0, 0.0],
                [1.0, 1.0 / 3.0, 0.0],
                [0.0, 1.0, -2.5e-8],
                [0.0, 0.0, 1e30],
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn round_trips_are_exact_at_f32_precision() {
        for mesh in [tetra(), icosphere(2)] {
            for (name, write) in writers() {
                let back = parse(&bytes_of(write, &mesh)).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(back, soup_f32(&mesh), "{name}");
            }
        }
        // f32 rounding is visible: 0.1 is not an f32.
        let back = parse(&bytes_of(writers()[1].1, &tetra())).unwrap();
        assert_eq!(back.vertices[0][0], f64::from(0.1f32));
        assert_ne!(back.vertices[0][0], 0.1);
    }

    #[test]
    fn binary_starting_with_solid_is_read_as_binary() {
        let mut bytes = bytes_of(writers()[0].1, &tetra());
        assert!(
            !bytes.starts_with(b"solid"),
            "our header avoids the ambiguity"
        );
        bytes[..12].copy_from_slice(b"solid thing ");
        assert_eq!(parse(&bytes).unwrap(), soup_f32(&tetra()));
        // Cut by one byte: the size rule fails, the ascii parse fails on binary bytes, and the
        // error names the size.
        bytes.pop();
        let err = parse(&bytes).unwrap_err();
        assert!(
            matches!(
                err,
                MeshError::AbsurdCount {
                    declared: 4,
                    max: 3,
                    ..
                }
            ),
            "{err}"
        );
        bytes.extend_from_slice(&[0, 0, 0]);
        let err = parse(&bytes).unwrap_err();
        assert_eq!(
            err,
            MeshError::TrailingBytes {
                at: Location::Byte(84 + 200),
                count: 2,
                facets: 4
            }
        );
        assert_eq!(
            err.to_string(),
            "byte 284 (0-based): 2 bytes after the last of the 4 facets the binary STL header \
             declares (corrupt file?)"
        );
    }

    #[test]
    fn ascii_variants_are_accepted() {
        let text = "\u{feff}  SOLID Part 1\r\n\
             facet normal nan -nan 0\n outer loop\n\n  vertex 0 0 0\n  VERTEX 1 0 0\n\
             vertex 0 1 0\n endloop\nendfacet\nendsolid Part 1\n\
             solid\nfacet normal 0 0 1\nouter loop\nvertex 0 0 1\nvertex 1 0 1\nvertex 0 1 1\n\
             endloop\nendfacet\nendsolid";
        let m = parse(text.as_bytes()).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [3, 4, 5]]);
        assert_eq!(m.vertices[4], [1.0, 0.0, 1.0]);
        // Full f64 precision of the text is kept.
        let text = "solid\nfacet normal 0 0 1\nouter loop\nvertex 0.1 0 0\nvertex 1 0 0\n\
                    vertex 0 1 0\nendloop\nendfacet\nendsolid\n";
        assert_eq!(parse(text.as_bytes()).unwrap().vertices[0][0], 0.1);
    }

    #[test]
    fn errors_name_the_problem_and_place() {
        let good = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
                    vertex 0 1 0\nendloop\nendfacet\nendsolid s\n";
        let cases: [(String, &str); 12] = [
            (String::new(), "file is empty"),
            (" \n\t\n".into(), "file is empty"),
            ("solid s\nendsolid s\n".into(), "mesh has no faces"),
            (
                "solid s\n".into(),
                "truncated file: the file ends after 0 facets, before \"endsolid\"",
            ),
            (
                good.replace("endloop\n", ""),
                "line 7: expected \"vertex x y z\" or \"endloop\", found \"endfacet\"",
            ),
            (
                good.replace("vertex 0 1 0\n", ""),
                "line 6: facet 0 (0-based) has 2 vertices, expected 3",
            ),
            (
                good.replace("vertex 0 1 0\n", "vertex 0 1 0\nvertex 1 1 0\n"),
                "line 7: facet 0 (0-based) has more than 3 vertices (STL facets are triangles)",
            ),
            (
                good.replace("vertex 1 0 0", "vertex 1 0"),
                "line 5: vertex has 2 values, expected at least 3",
            ),
            (
                good.replace("vertex 1 0 0", "vertex 1 0 1e999"),
                "line 5: vertex coordinate 1e999 is not finite",
            ),
            (
                good.replace("normal 0 0 1", "normal 0 x 1"),
                "line 2: expected a normal component, found \"x\"",
            ),
            (
                good.replace("outer loop", "outer"),
                "line 3: expected \"outer loop\", found \"outer\"",
            ),
            (
                good.replace("endfacet\nendsolid s\n", ""),
                "truncated file: the file ends inside facet 0 (0-based), before \"endfacet\"",
            ),
        ];
        for (text, want) in cases {
            let err = parse(text.as_bytes()).unwrap_err();
            assert_eq!(err.to_string(), want, "{text:?}");
        }
        // A cut last line is flagged as a probable truncation.
        let cut = &good[..good.find("vertex 1 0 0").unwrap() + 10];
        let err = parse(cut.as_bytes()).unwrap_err();
        assert!(matches!(err, MeshError::CutLastLine(_)), "{err}");
        // Binary: short header, non-finite coordinate (facet index named), zero facets.
        assert_eq!(
            parse(b"hello").unwrap_err().to_string(),
            "truncated file: a binary STL starts with an 84-byte header (80 bytes, then the \
             facet count) but the file has 5 bytes, and it is not ascii STL (which starts \
             with \"solid\")"
        );
        let mut bytes = bytes_of(writers()[0].1, &tetra());
        let at = 84 + 2 * 50 + 12 + 4;
        bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(
            parse(&bytes).unwrap_err().to_string(),
            "face 2 (0-based): vertex coordinate NaN is not finite"
        );
        let mut empty = vec![b' '; 80];
        empty.extend_from_slice(&0u32.to_le_bytes());
        assert_eq!(parse(&empty).unwrap_err(), MeshError::NoFaces);
        let mut huge = vec![0u8; 80];
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        huge.extend_from_slice(&[0; 120]);
        assert_eq!(
            parse(&huge).unwrap_err().to_string(),
            "header declares 4294967295 facets but a 204-byte file can hold at most 2 \
             (truncated or corrupt file)"
        );
    }

    fn arb_mesh() -> impl Strategy<Value = Mesh> {
        let coord = prop_oneof![-1e3f64..1e3, (-1e38f64..1e38), Just(0.0), Just(-0.0),];
        (1usize..10).prop_flat_map(move |n| {
            let vertices =
                proptest::collection::vec([coord.clone(), coord.clone(), coord.clone()], n);
            let faces = proptest::collection::vec([0..n as u32, 0..n as u32, 0..n as u32], 1..12);
            (vertices, faces).prop_map(|(vertices, faces)| Mesh { vertices, faces })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn random_meshes_round_trip(mesh in arb_mesh()) {
            for (name, write) in writers() {
                let back = parse(&bytes_of(write, &mesh));
                prop_assert_eq!(back.as_ref(), Ok(&soup_f32(&mesh)), "{}", name);
            }
        }

        #[test]
        fn truncated_files_are_errors(mesh in arb_mesh(), cut in any::<prop::sample::Index>()) {
            for (name, write) in writers() {
                let bytes = bytes_of(write, &mesh);
                // Ascii: any cut before the final "endsolid" keyword is complete.
                let last = if name == "stl ascii" {
                    bytes.windows(8).rposition(|w| w == b"endsolid").unwrap() + 8
                } else {
                    bytes.len()
                };
                let at = cut.index(last);
                prop_assert!(parse(&bytes[..at]).is_err(), "{} cut at {} of {}", name, at, bytes.len());
            }
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse(&bytes);
            let mut ascii = b"solid x\nfacet normal 0 0 1\nouter loop\n".to_vec();
            ascii.extend(&bytes);
            let _ = parse(&ascii);
            // A binary header whose count matches the random payload, rounded to facets.
            let n = bytes.len() / FACET_BYTES;
            let mut binary = b"solid but binary".to_vec();
            binary.resize(80, 0);
            binary.extend_from_slice(&(n as u32).to_le_bytes());
            binary.extend_from_slice(&bytes[..n * FACET_BYTES]);
            if let Ok(m) = parse(&binary) {
                prop_assert_eq!(m.faces.len(), n);
                prop_assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
            }
        }

        #[test]
        fn mutated_valid_files_never_panic(
            which in 0usize..2,
            edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
        ) {
            let mut bytes = bytes_of(writers()[which].1, &tetra());
            for (at, byte, op) in edits {
                let i = at.index(bytes.len() + 1);
                match op {
                    0 if i < bytes.len() => bytes[i] = byte,
                    1 => bytes.insert(i, byte),
                    _ if i < bytes.len() => { bytes.remove(i); }
                    _ => {}
                }
            }
            if let Ok(m) = parse(&bytes) {
                prop_assert!(!m.faces.is_empty());
                prop_assert_eq!(m.vertices.len(), 3 * m.faces.len());
                prop_assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
                prop_assert!(m.faces.iter().flatten().all(|&k| (k as usize) < m.vertices.len()));
            }
        }
    }
}

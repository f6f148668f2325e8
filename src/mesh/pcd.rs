//! Point Cloud Data reader (PCL's `.pcd`, `DATA ascii` and `DATA binary`).
//!
//! The header's counts are checked against the bytes after it before anything is reserved,
//! as in `ply`. `binary_compressed` (LZF) is refused with a clear error: there is no
//! established LZF crate (`lzf` is deprecated, `lzf-rust` had one release, 0.1.0, when this
//! was written).
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, clip, text_lines};
use super::Mesh;

/// One `FIELDS` entry with its `SIZE`, `TYPE` and `COUNT`.
struct Field {
    name: String,
    size: u64,
    kind: u8,
    count: u64,
}

/// Where a coordinate field sits in a record: its index among the ascii values, its byte
/// offset in a binary record, and its type.
#[derive(Clone, Copy, Default)]
struct Slot {
    value: usize,
    byte: usize,
    kind: u8,
    size: usize,
}

#[derive(Clone, Copy)]
enum Data {
    Ascii,
    Binary,
}

/// What the header says: the fields in record order, the point count, the encoding, and where
/// the data starts (byte offset, and the number of lines before it).
struct Header {
    fields: Vec<Field>,
    points: u64,
    data: Data,
    end: usize,
    lines: usize,
}

/// Parses a PCD file: header lines (`# comments`, `VERSION`, `FIELDS`, `SIZE`, `TYPE` F/U/I,
/// `COUNT`, `WIDTH`, `HEIGHT`, `VIEWPOINT`, `POINTS`, `DATA`), then `POINTS` records, as text
/// lines or packed little-endian binary records of the fields in order. x, y and z are read as
/// f64 from any numeric type (F4, F8 or integers); every other field is skipped. Points with a
/// non-finite coordinate (an organised cloud's missing depth pixels) are dropped, as PCL's
/// convention is. The result has no faces.
pub(crate) fn parse_pcd(bytes: &[u8]) -> Result<Mesh, MeshError> {
    if bytes.is_empty() {
        return Err(MeshError::Empty);
    }
    let Header {
        fields,
        points,
        data,
        end,
        lines,
    } = parse_header(bytes)?;
    // Where field `f` starts among a record's values (ascii) and bytes (binary).
    let mut value = 0u64;
    let mut byte = 0u64;
    let mut xyz = [Slot::default(); 3];
    for f in &fields {
        if let Some(k) = ["x", "y", "z"].iter().position(|a| *a == f.name) {
            // Used only once the records are checked to fit in the file, so they fit usize.
            xyz[k] = Slot {
                value: value as usize,
                byte: byte as usize,
                kind: f.kind,
                size: f.size as usize,
            };
        }
        let bytes_of = f.size.checked_mul(f.count);
        match (
            value.checked_add(f.count),
            bytes_of.and_then(|b| byte.checked_add(b)),
        ) {
            (Some(v), Some(b)) => (value, byte) = (v, b),
            _ => {
                return Err(MeshError::UnsupportedPcd(format!(
                    "field {} has an absurd COUNT {}",
                    clip(&f.name),
                    f.count
                )))
            }
        }
    }
    let payload = &bytes[end..];
    let (values, record) = (value, byte);
    let mut vertices = Vec::new();
    match data {
        Data::Ascii => {
            // A point line holds at least one character and a separator per value.
            let room = payload.len() as u64 + 1;
            let max = room / values.saturating_mul(2);
            if points > max {
                return Err(MeshError::AbsurdCount {
                    what: "points".into(),
                    declared: points,
                    max,
                    len: bytes.len(),
                });
            }
            vertices.reserve(points as usize);
            read_ascii(bytes, lines, points, values, &xyz, &mut vertices)?;
        }
        Data::Binary => {
            let fit = payload.len() as u64 / record;
            if points > fit {
                return Err(MeshError::Truncated {
                    detail: format!(
                        "the binary data holds {} bytes, less than the {points} points of \
                         {record} bytes the header declares",
                        payload.len()
                    ),
                });
            }
            // points * record <= payload.len(), so both fit usize.
            let (n, record) = (points as usize, record as usize);
            let used = n * record;
            if let Some(i) = payload[used..]
                .iter()
                .position(|b| !b.is_ascii_whitespace())
            {
                return Err(MeshError::CountMismatch {
                    at: Location::Byte(end + used + i),
                    detail: format!("header declares {points} points but more data follows"),
                });
            }
            vertices.reserve(n);
            for rec in payload[..used].chunks_exact(record) {
                let p = xyz.map(|slot| binary_value(rec, slot));
                if p.iter().all(|c| c.is_finite()) {
                    vertices.push(p);
                }
            }
        }
    }
    if vertices.is_empty() {
        return Err(if points == 0 {
            MeshError::NoVertices
        } else {
            MeshError::NoFinitePoints { points }
        });
    }
    check_vertex_count(vertices.len())?;
    Ok(Mesh {
        vertices,
        faces: Vec::new(),
    })
}

/// Reads the ascii records after the header's `lines` lines: one point a line, `values`
/// whitespace-separated values each; x, y, z at the positions in `xyz`.
fn read_ascii(
    bytes: &[u8],
    lines: usize,
    points: u64,
    values: u64,
    xyz: &[Slot; 3],
    vertices: &mut Vec<[f64; 3]>,
) -> Result<(), MeshError> {
    let mut found = 0u64;
    let mut tokens: Vec<&str> = Vec::new();
    for line in text_lines(bytes).skip(lines) {
        let (n, text) = line?;
        let at = Location::Line(n);
        tokens.clear();
        tokens.extend(text.split_whitespace());
        if tokens.is_empty() {
            continue;
        }
        if found == points {
            return Err(MeshError::CountMismatch {
                at,
                detail: format!("header declares {points} points but more data follows"),
            });
        }
        found += 1;
        let have = tokens.len() as u64;
        if have < values {
            return Err(MeshError::TooFewValues {
                at,
                what: "point",
                found: tokens.len(),
                // Not above the line's length (the AbsurdCount check), so it fits usize.
                expected: values as usize,
            });
        }
        if have > values {
            return Err(MeshError::CountMismatch {
                at,
                detail: format!("point has {have} values but the fields declare {values}"),
            });
        }
        let mut p = [0.0f64; 3];
        for (c, slot) in p.iter_mut().zip(xyz) {
            let token = tokens[slot.value];
            *c = token.parse().map_err(|_| MeshError::NotANumber {
                at,
                expected: "a number",
                token: clip(token),
            })?;
        }
        if p.iter().all(|c| c.is_finite()) {
            vertices.push(p);
        }
    }
    if found < points {
        return Err(MeshError::Truncated {
            detail: format!("expected {points} points, found {found}"),
        });
    }
    Ok(())
}

/// The coordinate in `slot` of a binary record (type and size checked in the header).
fn binary_value(rec: &[u8], slot: Slot) -> f64 {
    let Slot {
        byte, kind, size, ..
    } = slot;
    let mut b = [0u8; 8];
    b[..size].copy_from_slice(&rec[byte..byte + size]);
    match (kind, size) {
        (b'F', 4) => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        (b'F', _) => f64::from_le_bytes(b),
        (b'U', _) => u64::from_le_bytes(b) as f64,
        // Sign-extend the low `size` bytes.
        (_, _) => {
            let shift = 64 - 8 * size as u32;
            ((i64::from_le_bytes(b) << shift) >> shift) as f64
        }
    }
}

/// The header keywords (`COLUMNS` is v0.6's name for `FIELDS`).
const KEYWORDS: [&str; 11] = [
    "VERSION",
    "FIELDS",
    "COLUMNS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
];

/// One header line: its keyword (upper case, `COLUMNS` read as `FIELDS`), its values and its
/// 1-based line number.
struct HeaderLine<'a> {
    keyword: String,
    args: Vec<&'a str>,
    at: Location,
}

impl HeaderLine<'_> {
    fn bad(&self, detail: String) -> MeshError {
        MeshError::BadHeader {
            at: self.at,
            detail,
        }
    }

    /// The one value of `WIDTH`, `HEIGHT` or `POINTS`.
    fn count(&self) -> Result<u64, MeshError> {
        match self.args[..] {
            [v] => v.parse().map_err(|_| MeshError::NotANumber {
                at: self.at,
                expected: "a count",
                token: clip(v),
            }),
            _ => Err(self.bad(format!(
                "{} takes one value, found {}",
                self.keyword,
                self.args.len()
            ))),
        }
    }

    /// The values of `SIZE`, `TYPE` or `COUNT`, one per field, each read by `parse`.
    fn per_field<T>(
        &self,
        fields: usize,
        expected: &'static str,
        parse: impl Fn(&str) -> Option<T>,
    ) -> Result<Vec<T>, MeshError> {
        if self.args.len() != fields {
            return Err(self.bad(format!(
                "{} has {} values for {fields} fields",
                self.keyword,
                self.args.len()
            )));
        }
        self.args
            .iter()
            .map(|v| {
                parse(v).ok_or_else(|| MeshError::NotANumber {
                    at: self.at,
                    expected,
                    token: clip(v),
                })
            })
            .collect()
    }
}

/// Splits the header into its lines up to and including `DATA` (comments and blank lines
/// left out); also returns where the data starts, as a byte offset and as the number of
/// lines before it. Each keyword may appear once.
fn header_lines(bytes: &[u8]) -> Result<(Vec<HeaderLine<'_>>, usize, usize), MeshError> {
    let body = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let bom = bytes.len() - body.len();
    let mut lines: Vec<HeaderLine> = Vec::new();
    let mut offset = 0;
    let mut n = 0;
    while offset < body.len() {
        let stop = body[offset..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(body.len(), |i| offset + i);
        let raw = &body[offset..stop];
        offset = (stop + 1).min(body.len());
        n += 1;
        let at = Location::Line(n);
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text = std::str::from_utf8(raw).map_err(|_| MeshError::NotText { at })?;
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let mut tokens = text.split_whitespace();
        let word = tokens.next().unwrap_or("");
        let mut keyword = word.to_ascii_uppercase();
        if !KEYWORDS.contains(&keyword.as_str()) {
            return Err(MeshError::BadHeader {
                at,
                detail: format!(
                    "expected a pcd header keyword (FIELDS, SIZE, TYPE, ..., DATA), found {:?}",
                    clip(word)
                ),
            });
        }
        if keyword == "COLUMNS" {
            keyword = "FIELDS".into();
        }
        let line = HeaderLine {
            keyword,
            args: tokens.collect(),
            at,
        };
        if lines.iter().any(|l| l.keyword == line.keyword) {
            return Err(line.bad(format!("{} is given twice", line.keyword)));
        }
        let data = line.keyword == "DATA";
        lines.push(line);
        if data {
            return Ok((lines, bom + offset, n));
        }
    }
    if lines.is_empty() {
        Err(MeshError::Empty)
    } else {
        Err(MeshError::Truncated {
            detail: "pcd header has no DATA line".into(),
        })
    }
}

/// Parses the header lines up to and including `DATA` and checks their layout: a field list
/// with x, y and z (each once, COUNT 1), types and sizes PCL can write, and
/// POINTS = WIDTH × HEIGHT. `COUNT` (all 1) and `HEIGHT` (1) may be left out, as in older
/// files, and so may `POINTS` (WIDTH × HEIGHT).
fn parse_header(bytes: &[u8]) -> Result<Header, MeshError> {
    let (lines, end, count) = header_lines(bytes)?;
    // header_lines ends at the DATA line.
    let data_line = &lines[lines.len() - 1];
    let get = |keyword: &str| lines.iter().find(|l| l.keyword == keyword);
    let need = |keyword: &str| {
        get(keyword).ok_or_else(|| data_line.bad(format!("no {keyword} line before DATA")))
    };
    let data = match data_line.args[..] {
        [v] if v.eq_ignore_ascii_case("ascii") => Data::Ascii,
        [v] if v.eq_ignore_ascii_case("binary") => Data::Binary,
        [v] if v.eq_ignore_ascii_case("binary_compressed") => {
            return Err(MeshError::UnsupportedPcd(
                "binary_compressed PCD is not supported; convert with \
                 pcl_convert_pcd_ascii_binary"
                    .into(),
            ))
        }
        _ => {
            return Err(data_line.bad(format!(
                "expected DATA ascii, binary or binary_compressed, found {:?}",
                clip(&data_line.args.join(" "))
            )))
        }
    };
    let names = &need("FIELDS")?.args;
    let nf = names.len();
    let sizes = need("SIZE")?.per_field(nf, "a field size (1, 2, 4 or 8)", |v| {
        v.parse::<u64>().ok().filter(|s| [1, 2, 4, 8].contains(s))
    })?;
    let kinds = need("TYPE")?.per_field(nf, "a field type (F, U or I)", |v| match v {
        "F" | "U" | "I" => Some(v.as_bytes()[0]),
        _ => None,
    })?;
    let counts = match get("COUNT") {
        Some(line) => line.per_field(nf, "a field count", |v| v.parse::<u64>().ok())?,
        None => vec![1; nf],
    };
    let width = need("WIDTH")?.count()?;
    let height = get("HEIGHT").map_or(Ok(1), HeaderLine::count)?;

    let mut fields = Vec::with_capacity(nf);
    for (i, name) in names.iter().enumerate() {
        let (size, kind, count) = (sizes[i], kinds[i], counts[i]);
        if kind == b'F' && size != 4 && size != 8 {
            return Err(MeshError::UnsupportedPcd(format!(
                "field {} is a {size}-byte float (expected 4 or 8)",
                clip(name)
            )));
        }
        fields.push(Field {
            name: name.to_string(),
            size,
            kind,
            count,
        });
    }
    for axis in ["x", "y", "z"] {
        let mut found = fields.iter().filter(|f| f.name == axis);
        let problem = match (found.next(), found.next()) {
            (None, _) => format!("no field {axis}"),
            (Some(_), Some(_)) => format!("field {axis} is declared twice"),
            (Some(f), None) if f.count != 1 => {
                format!("field {axis} has COUNT {}, expected 1", f.count)
            }
            _ => continue,
        };
        return Err(MeshError::UnsupportedPcd(problem));
    }

    let grid = width.checked_mul(height);
    let points = match get("POINTS") {
        Some(line) => {
            let points = line.count()?;
            if Some(points) != grid {
                return Err(MeshError::CountMismatch {
                    at: line.at,
                    detail: format!("POINTS is {points} but WIDTH × HEIGHT is {width} × {height}"),
                });
            }
            points
        }
        None => grid.ok_or_else(|| {
            MeshError::UnsupportedPcd(format!("WIDTH × HEIGHT ({width} × {height}) overflows"))
        })?,
    };
    Ok(Header {
        fields,
        points,
        data,
        end,
        lines: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field: name, SIZE, TYPE, COUNT.
    type Spec = (&'static str, u64, char, u64);

    /// A header for `fields` (name, size, type, count), `n` points in one row.
    fn head(fields: &[Spec], n: u64, data: &str) -> String {
        let col = |f: &dyn Fn(&Spec) -> String| fields.iter().map(f).collect::<Vec<_>>().join(" ");
        format!(
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {}\nSIZE {}\n\
             TYPE {}\nCOUNT {}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n\
             DATA {data}\n",
            col(&|f| f.0.to_owned()),
            col(&|f| f.1.to_string()),
            col(&|f| f.2.to_string()),
            col(&|f| f.3.to_string()),
        )
    }

    const RGB: [Spec; 4] = [
        ("x", 4, 'F', 1),
        ("y", 4, 'F', 1),
        ("z", 4, 'F', 1),
        ("rgb", 4, 'F', 1),
    ];
    const NORMALS: [Spec; 7] = [
        ("x", 8, 'F', 1),
        ("y", 8, 'F', 1),
        ("z", 8, 'F', 1),
        ("normal_x", 4, 'F', 1),
        ("normal_y", 4, 'F', 1),
        ("normal_z", 4, 'F', 1),
        ("curvature", 4, 'F', 1),
    ];

    const POINTS: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [1.5, -2.0, 3.0], [0.25, 8.0, -0.125]];

    fn cloud(m: Mesh) {
        assert_eq!(m.vertices, POINTS);
        assert!(m.faces.is_empty());
    }

    /// Binary records of `fields` for `points`: x y z in their type, every other field's
    /// bytes filled with 0xAB.
    fn records(fields: &[Spec], points: &[[f64; 3]]) -> Vec<u8> {
        let mut b = Vec::new();
        for p in points {
            for &(name, size, kind, count) in fields {
                match ["x", "y", "z"].iter().position(|a| *a == name) {
                    Some(k) => match (kind, size) {
                        ('F', 4) => b.extend((p[k] as f32).to_le_bytes()),
                        ('F', 8) => b.extend(p[k].to_le_bytes()),
                        ('I', 2) => b.extend((p[k] as i16).to_le_bytes()),
                        ('U', 1) => b.push(p[k] as u8),
                        ('I', 8) => b.extend((p[k] as i64).to_le_bytes()),
                        _ => unreachable!(),
                    },
                    None => b.extend(std::iter::repeat_n(0xAB, (size * count) as usize)),
                }
            }
        }
        b
    }

    fn binary(fields: &[Spec], points: &[[f64; 3]]) -> Vec<u8> {
        let mut b = head(fields, points.len() as u64, "binary").into_bytes();
        b.extend(records(fields, points));
        b
    }

    #[test]
    fn ascii_with_colour_and_with_normals() {
        let text = format!(
            "{}0 0 0 4.2108e+06\n1.5 -2 3 4.2108e+06\n0.25 8 -0.125 4.2108e+06\n",
            head(&RGB, 3, "ascii")
        );
        cloud(parse_pcd(text.as_bytes()).unwrap());
        let text = format!(
            "{}0 0 0 0 0 1 0.01\r\n1.5 -2 3 0 0 1 0.01\r\n\r\n0.25 8 -0.125 0 1 0 0",
            head(&NORMALS, 3, "ascii")
        );
        cloud(parse_pcd(text.as_bytes()).unwrap());
    }

    #[test]
    fn binary_f4_f8_integers_and_padding() {
        cloud(parse_pcd(&binary(&RGB, &POINTS)).unwrap());
        cloud(parse_pcd(&binary(&NORMALS, &POINTS)).unwrap());
        // Fields around x y z, with counts > 1 and PCL's `_` padding (repeated).
        let padded = [
            ("_", 1, 'U', 3),
            ("x", 8, 'F', 1),
            ("fpfh", 4, 'F', 33),
            ("y", 8, 'F', 1),
            ("_", 1, 'U', 1),
            ("z", 8, 'F', 1),
        ];
        cloud(parse_pcd(&binary(&padded, &POINTS)).unwrap());
        let ints = [("x", 2, 'I', 1), ("y", 8, 'I', 1), ("z", 1, 'U', 1)];
        let m = parse_pcd(&binary(&ints, &[[-3.0, -40000.0, 200.0]])).unwrap();
        assert_eq!(m.vertices, vec![[-3.0, -40000.0, 200.0]]);
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let organised =
            |data: &str| head(&RGB, 4, data).replace("WIDTH 4\nHEIGHT 1", "WIDTH 2\nHEIGHT 2");
        let text = format!(
            "{}0 0 0 1\nnan nan nan 1\n1.5 -2 3 1\n0.25 8 -0.125 1\n",
            organised("ascii")
        );
        cloud(parse_pcd(text.as_bytes()).unwrap());
        let mut b = organised("binary").into_bytes();
        let pts = [
            POINTS[0],
            [f64::NAN, 0.0, f64::INFINITY],
            POINTS[1],
            POINTS[2],
        ];
        b.extend(records(&RGB, &pts));
        cloud(parse_pcd(&b).unwrap());
        let mut b = organised("binary").into_bytes();
        b.extend(records(&RGB, &[[f64::NAN; 3]; 4]));
        assert_eq!(
            parse_pcd(&b).unwrap_err(),
            MeshError::NoFinitePoints { points: 4 }
        );
    }

    #[test]
    fn count_errors() {
        let points_off =
            format!("{}0 0 0 1\n", head(&RGB, 1, "ascii")).replace("POINTS 1", "POINTS 2");
        assert_eq!(
            parse_pcd(points_off.as_bytes()).unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Line(10),
                detail: "POINTS is 2 but WIDTH × HEIGHT is 1 × 1".into()
            }
        );
        assert_eq!(
            parse_pcd(format!("{}0.00 0.00 0.00 1.00\n", head(&RGB, 2, "ascii")).as_bytes())
                .unwrap_err(),
            MeshError::Truncated {
                detail: "expected 2 points, found 1".into()
            }
        );
        // Header lines 1-11, points from line 12.
        assert_eq!(
            parse_pcd(format!("{}0 0 0 1\n1 1 1 1\n", head(&RGB, 1, "ascii")).as_bytes())
                .unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Line(13),
                detail: "header declares 1 points but more data follows".into()
            }
        );
        assert_eq!(
            parse_pcd(format!("{}0.0 0.0 0.0\n", head(&RGB, 1, "ascii")).as_bytes()).unwrap_err(),
            MeshError::TooFewValues {
                at: Location::Line(12),
                what: "point",
                found: 3,
                expected: 4
            }
        );
        assert!(matches!(
            parse_pcd(format!("{}0 0 0 1 2\n", head(&RGB, 1, "ascii")).as_bytes()).unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Line(12),
                ..
            }
        ));
        assert_eq!(
            parse_pcd(format!("{}0 x 0 1\n", head(&RGB, 1, "ascii")).as_bytes()).unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(12),
                expected: "a number",
                token: "x".into()
            }
        );
        let full = binary(&NORMALS, &POINTS);
        let e = parse_pcd(&full[..full.len() - 1]).unwrap_err();
        assert!(matches!(e, MeshError::Truncated { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "truncated file: the binary data holds 119 bytes, less than the 3 points of 40 \
             bytes the header declares"
        );
        let mut extra = full.clone();
        extra.extend(b"\n");
        assert!(parse_pcd(&extra).is_ok());
        extra.extend(b"junk");
        assert!(matches!(
            parse_pcd(&extra).unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Byte(_),
                ..
            }
        ));
        // Absurd counts fail before anything is reserved.
        for data in ["ascii", "binary"] {
            let huge = head(&RGB, 1 << 40, data);
            let e = parse_pcd(huge.as_bytes()).unwrap_err();
            assert!(
                matches!(
                    e,
                    MeshError::AbsurdCount { .. } | MeshError::Truncated { .. }
                ),
                "{e}"
            );
        }
        let h = head(&RGB, 0, "ascii");
        assert_eq!(parse_pcd(h.as_bytes()).unwrap_err(), MeshError::NoVertices);
    }

    #[test]
    fn header_errors() {
        let e = |s: String| parse_pcd(s.as_bytes()).unwrap_err();
        assert_eq!(parse_pcd(b"").unwrap_err(), MeshError::Empty);
        assert_eq!(e("# only\n\n".into()), MeshError::Empty);
        assert!(matches!(
            e("ply\nformat ascii 1.0\n".into()),
            MeshError::BadHeader {
                at: Location::Line(1),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("DATA ascii\n", "")),
            MeshError::Truncated { .. }
        ));
        let compressed = e(head(&RGB, 1, "binary_compressed"));
        assert_eq!(
            compressed.to_string(),
            "unsupported pcd file: binary_compressed PCD is not supported; convert with \
             pcl_convert_pcd_ascii_binary"
        );
        assert!(matches!(
            e(head(&RGB, 1, "text")),
            MeshError::BadHeader {
                at: Location::Line(11),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("SIZE 4 4 4 4", "SIZE 4 4 4")),
            MeshError::BadHeader {
                at: Location::Line(4),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("SIZE 4 4 4 4", "SIZE 4 4 3 4")),
            MeshError::NotANumber {
                at: Location::Line(4),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("TYPE F F F F", "TYPE F F D F")),
            MeshError::NotANumber {
                at: Location::Line(5),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("SIZE 4 4 4 4", "SIZE 4 4 2 4")),
            MeshError::UnsupportedPcd(_)
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("FIELDS x y z", "FIELDS x y w")),
            MeshError::UnsupportedPcd(_)
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("COUNT 1 1 1 1", "COUNT 1 1 3 1")),
            MeshError::UnsupportedPcd(_)
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("FIELDS x y z rgb", "FIELDS x y z x")),
            MeshError::UnsupportedPcd(_)
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("WIDTH 1\n", "")),
            MeshError::BadHeader { .. }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("VERSION 0.7", "WIDTH 1")),
            MeshError::BadHeader {
                at: Location::Line(7),
                ..
            }
        ));
        assert!(matches!(
            e(head(&RGB, 1, "ascii").replace("HEIGHT 1", "HEIGHT 1 2")),
            MeshError::BadHeader {
                at: Location::Line(8),
                ..
            }
        ));
        // COUNT and HEIGHT may be left out (older files).
        let old = format!(
            "{}0 0 0 1\n",
            head(&RGB, 1, "ascii")
                .replace("COUNT 1 1 1 1\n", "")
                .replace("HEIGHT 1\n", "")
        );
        assert_eq!(parse_pcd(old.as_bytes()).unwrap().vertices, vec![[0.0; 3]]);
    }
}

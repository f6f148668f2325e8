//! Stanford PLY reader (ascii, binary little endian, binary big endian) on top of ply-rs-bw.
//!
//! ply-rs-bw trusts the header's element counts for its loops (it caps pre-allocation, but an
//! element without properties and a count of 10^12 would loop and grow forever) and keeps only
//! the last of two same-named properties (misreading binary data). So the header is checked
//! here first: names are unique, the layout is a point cloud or a triangle-able mesh, and
//! every count fits in the bytes that follow the header.
use super::error::{Location, MeshError};
use super::parse::{check_vertex_count, clip, clip_to, fan};
use super::Mesh;
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};
use std::io::{Cursor, ErrorKind};

/// Names accepted for the face (and triangle strip) index list.
const FACE_LISTS: [&str; 2] = ["vertex_indices", "vertex_index"];

/// The elements that hold index lists: polygons, and Stanford-style triangle strips.
const INDEX_ELEMENTS: [&str; 2] = ["face", "tristrips"];

/// Parses a PLY file: `element vertex` with scalar `x y z` of type float or double (other
/// vertex properties ignored), and optionally `element face` and/or `element tristrips`, each
/// with an integer list `vertex_indices` (or `vertex_index`) of 0-based indices, any integer
/// types; other elements are skipped. Polygons are fan-triangulated, strips unrolled (see
/// [`unroll_strip`]); faces are appended in the header's element order. Without faces (no face
/// element, or a count of 0) the file is a point cloud. Ascii errors name the line, binary
/// errors the 0-based element.
pub(crate) fn parse_ply(bytes: &[u8]) -> Result<Mesh, MeshError> {
    if bytes.is_empty() {
        return Err(MeshError::Empty);
    }
    let scan = scan_header(bytes)?;
    let mut reader = Reader::new(Cursor::new(bytes));
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(ply_error)?;
    check_layout(&header, &scan)?;
    check_counts(&header, bytes.len(), bytes.len().saturating_sub(scan.end))?;

    let ascii = header.encoding == Encoding::Ascii;
    let mut line_base = scan.lines;
    let mut vertices: Option<(Vec<PlyVertex>, usize)> = None;
    // (is a tristrips element, its lists, its line base) in header order.
    let mut index_lists: Vec<(bool, Vec<PlyFace>, usize)> = Vec::new();
    for (name, def) in &header.elements {
        let payload_error = |e| payload_error(e, name, def, bytes, &scan, &header);
        match name.as_str() {
            "vertex" => {
                let v = Parser::<PlyVertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
                vertices = Some((v, line_base));
            }
            "face" | "tristrips" => {
                let f = Parser::<PlyFace>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
                index_lists.push((name == "tristrips", f, line_base));
            }
            _ => {
                Parser::<Skip>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
            }
        }
        line_base += def.count;
    }
    check_trailing(bytes, reader.get_ref().position(), line_base, &header)?;
    // check_layout guarantees the vertex element exists.
    let (raw_vertices, v_base) = vertices.unwrap_or_default();
    let at = |base: usize, i: usize, element: fn(usize) -> Location| {
        if ascii {
            Location::Line(base + i + 1)
        } else {
            element(i)
        }
    };

    check_vertex_count(raw_vertices.len())?;
    let mut mesh = Mesh {
        vertices: Vec::with_capacity(raw_vertices.len()),
        faces: Vec::with_capacity(index_lists.iter().map(|(_, f, _)| f.len()).sum()),
    };
    for (i, v) in raw_vertices.iter().enumerate() {
        if let Some(bad) = v.xyz.iter().find(|c| !c.is_finite()) {
            return Err(MeshError::NonFinite {
                at: at(v_base, i, Location::Vertex),
                value: bad.to_string(),
            });
        }
        mesh.vertices.push(v.xyz);
    }
    let nv = mesh.vertices.len();
    let mut polygon = Vec::new();
    for (strips, raw, base) in &index_lists {
        for (i, f) in raw.iter().enumerate() {
            if *strips {
                unroll_strip(
                    &f.indices,
                    nv,
                    at(*base, i, Location::Strip),
                    &mut mesh.faces,
                )?;
            } else {
                let loc = at(*base, i, Location::Face);
                add_polygon(&f.indices, nv, loc, &mut polygon, &mut mesh.faces)?;
            }
        }
    }
    if mesh.vertices.is_empty() {
        // Faces without vertices already failed their index check.
        return Err(MeshError::NoVertices);
    }
    Ok(mesh)
}

/// Appends the fan triangulation of one face's index list (`polygon` is scratch space).
fn add_polygon(
    indices: &[i64],
    nv: usize,
    at: Location,
    polygon: &mut Vec<u32>,
    faces: &mut Vec<[u32; 3]>,
) -> Result<(), MeshError> {
    if indices.len() < 3 {
        return Err(MeshError::DegeneratePolygon {
            at,
            count: indices.len() as u64,
        });
    }
    polygon.clear();
    for &index in indices {
        polygon.push(vertex_index(index, nv, at)?);
    }
    fan(polygon, faces);
    Ok(())
}

/// A 0-based vertex index checked against the vertex count.
fn vertex_index(index: i64, nv: usize, at: Location) -> Result<u32, MeshError> {
    match u32::try_from(index) {
        Ok(k) if (k as usize) < nv => Ok(k),
        _ => Err(MeshError::IndexOutOfRange {
            at,
            index: i128::from(index),
            count: nv,
        }),
    }
}

/// Appends the triangles of a `tristrips` index list. `-1` ends a strip and starts the next;
/// triangle k of a strip `v0 v1 v2 ..` is `(v_k, v_k+1, v_k+2)` for even k and
/// `(v_k+1, v_k, v_k+2)` for odd k, so all have the orientation of the first. Triangles that
/// repeat an index are skipped (strips are joined by such degenerate triangles); they still
/// count for the parity, as renderers draw them.
fn unroll_strip(
    indices: &[i64],
    nv: usize,
    at: Location,
    faces: &mut Vec<[u32; 3]>,
) -> Result<(), MeshError> {
    let mut prev = [0u32; 2];
    let mut len = 0usize;
    for &index in indices {
        if index == -1 {
            len = 0;
            continue;
        }
        let k = vertex_index(index, nv, at)?;
        if len >= 2 {
            let [a, b] = prev;
            if a != b && b != k && a != k {
                faces.push(if len.is_multiple_of(2) {
                    [a, b, k]
                } else {
                    [b, a, k]
                });
            }
        }
        prev = [prev[1], k];
        len += 1;
    }
    Ok(())
}

/// What a plain byte scan of the header finds: its byte length, its line count, and per
/// `element` line the number of `property` lines (to detect names ply-rs would merge).
struct HeaderScan {
    end: usize,
    lines: usize,
    properties: Vec<usize>,
}

fn scan_header(bytes: &[u8]) -> Result<HeaderScan, MeshError> {
    let mut offset = 0;
    let mut lines = 0;
    let mut properties: Vec<usize> = Vec::new();
    for raw in bytes.split(|&b| b == b'\n') {
        lines += 1;
        offset += raw.len() + 1;
        let first = raw
            .split(|b| b.is_ascii_whitespace())
            .find(|t| !t.is_empty())
            .unwrap_or(b"");
        if lines == 1 && first != b"ply" {
            return Err(MeshError::BadHeader {
                at: Location::Line(1),
                detail: "expected \"ply\"".into(),
            });
        }
        match first {
            b"element" => properties.push(0),
            b"property" => {
                if let Some(p) = properties.last_mut() {
                    *p += 1;
                }
            }
            b"end_header" => {
                return Ok(HeaderScan {
                    end: offset.min(bytes.len()),
                    lines,
                    properties,
                })
            }
            _ => {}
        }
    }
    Err(MeshError::Truncated {
        detail: "ply header has no end_header line".into(),
    })
}

/// Checks the header describes a mesh this reader understands.
fn check_layout(header: &Header, scan: &HeaderScan) -> Result<(), MeshError> {
    let unsupported = |s: String| Err(MeshError::UnsupportedPly(s));
    if header.elements.len() != scan.properties.len() {
        return unsupported("an element name is declared twice".into());
    }
    for ((name, def), &declared) in header.elements.iter().zip(&scan.properties) {
        if def.properties.len() != declared {
            return unsupported(format!("element {name} declares a property name twice"));
        }
    }
    let Some(vertex) = header.elements.get("vertex") else {
        return unsupported("no vertex element".into());
    };
    for axis in ["x", "y", "z"] {
        match vertex.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(ScalarType::Float | ScalarType::Double)) => {}
            Some(t) => {
                return unsupported(format!(
                    "vertex property {axis} has type {t:?}, expected float or double"
                ))
            }
            None => return unsupported(format!("vertex element has no property {axis}")),
        }
    }
    for element in INDEX_ELEMENTS {
        match header.elements.get(element) {
            // An empty element needs no list: some scanners write a bare `element face 0`.
            Some(def) if def.count > 0 => check_index_list(element, def)?,
            _ => {}
        }
    }
    Ok(())
}

/// Checks a face or tristrips element has exactly one integer index list.
fn check_index_list(element: &str, def: &ElementDef) -> Result<(), MeshError> {
    let unsupported = |s: String| Err(MeshError::UnsupportedPly(s));
    let mut found = false;
    for name in FACE_LISTS {
        if let Some(p) = def.properties.get(name) {
            if found {
                return unsupported(format!(
                    "{element} element has both vertex_indices and vertex_index"
                ));
            }
            match &p.data_type {
                PropertyType::List(count, item) if is_int(count) && is_int(item) => {}
                t => {
                    return unsupported(format!(
                        "{element} property {name} has type {t:?}, expected a list of integers"
                    ))
                }
            }
            found = true;
        }
    }
    if found {
        Ok(())
    } else {
        unsupported(format!("{element} element has no vertex_indices list"))
    }
}

fn is_int(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

fn scalar_size(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Smallest encoding of one element: binary, the scalars plus list counts (empty lists);
/// ascii, one character per value, separators and a line break.
fn min_element_bytes(def: &ElementDef, encoding: &Encoding) -> u64 {
    if *encoding == Encoding::Ascii {
        (2 * def.properties.len() as u64).max(1)
    } else {
        def.properties
            .values()
            .map(|p| match &p.data_type {
                PropertyType::Scalar(t) | PropertyType::List(t, _) => scalar_size(t),
            })
            .sum()
    }
}

/// Rejects element counts the payload cannot hold, before ply-rs loops over them.
fn check_counts(header: &Header, len: usize, payload: usize) -> Result<(), MeshError> {
    // An ascii payload's last line may lack its line break.
    let mut room = payload as u64 + u64::from(header.encoding == Encoding::Ascii);
    for (name, def) in &header.elements {
        let count = def.count as u64;
        if count == 0 {
            continue;
        }
        let per = min_element_bytes(def, &header.encoding);
        if per == 0 {
            return Err(MeshError::UnsupportedPly(format!(
                "element {name} has no properties but a count of {count}"
            )));
        }
        let max = room / per;
        if count > max {
            return Err(MeshError::AbsurdCount {
                what: format!("{name} elements"),
                declared: count,
                max,
                len,
            });
        }
        room -= count * per;
    }
    Ok(())
}

/// Rejects data after the last declared element (the header's counts are too small), as OFF
/// does; trailing whitespace is allowed. `position` is where the element data ended and
/// `lines` the number of lines up to there (ascii).
fn check_trailing(
    bytes: &[u8],
    position: u64,
    lines: usize,
    header: &Header,
) -> Result<(), MeshError> {
    let start = usize::try_from(position).map_or(bytes.len(), |p| p.min(bytes.len()));
    let rest = &bytes[start..];
    let Some(first) = rest.iter().position(|b| !b.is_ascii_whitespace()) else {
        return Ok(());
    };
    let at = if header.encoding == Encoding::Ascii {
        // The element lines were read through their line breaks, so `rest` starts a line.
        let breaks = rest[..first].iter().filter(|&&b| b == b'\n').count();
        Location::Line(lines + 1 + breaks)
    } else {
        Location::Byte(start + first)
    };
    let declared: Vec<String> = header
        .elements
        .iter()
        .map(|(name, def)| format!("{} {name}", def.count))
        .collect();
    Err(MeshError::CountMismatch {
        at,
        detail: format!(
            "header declares {} elements but more data follows",
            declared.join(", ")
        ),
    })
}

/// The error for a failed read of element `name`. Ascii files are re-checked line by line
/// against the header to name the line and the bad value in this module's terms; otherwise
/// (binary, or nothing found) the ply-rs message is shortened to its first sentence.
fn payload_error(
    e: ParseError,
    name: &str,
    def: &ElementDef,
    bytes: &[u8],
    scan: &HeaderScan,
    header: &Header,
) -> MeshError {
    if header.encoding == Encoding::Ascii {
        if let Some(found) = diagnose_ascii(bytes, scan, header) {
            return found;
        }
    }
    if e.kind() == ErrorKind::UnexpectedEof {
        return MeshError::Truncated {
            detail: format!(
                "the data ends inside the {} {name} elements the header declares",
                def.count
            ),
        };
    }
    let text = e.to_string();
    let text = text
        .strip_prefix(&format!("Line {}: ", e.line().unwrap_or(0)))
        .unwrap_or(&text);
    let first = text.split('\n').next().unwrap_or("").trim();
    let first = clip_to(first, 120);
    match e.line() {
        Some(line) if header.encoding == Encoding::Ascii => MeshError::Ply(format!(
            "line {line}: cannot read the {name} element: {first}"
        )),
        _ => MeshError::Ply(format!("cannot read the {name} elements: {first}")),
    }
}

/// Finds the first ascii payload line that does not match the header's element layout, as a
/// typed error; `None` if every line matches (the caller falls back to the parser's message).
fn diagnose_ascii(bytes: &[u8], scan: &HeaderScan, header: &Header) -> Option<MeshError> {
    let payload = bytes.get(scan.end..)?;
    let body = payload.strip_suffix(b"\n").unwrap_or(payload);
    let mut lines = body.split(|&b| b == b'\n').filter(|_| !payload.is_empty());
    let mut number = scan.lines;
    for (name, def) in &header.elements {
        for found in 0..def.count {
            number += 1;
            let at = Location::Line(number);
            let Some(raw) = lines.next() else {
                return Some(MeshError::Truncated {
                    detail: format!("expected {} {name} elements, found {found}", def.count),
                });
            };
            let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
            let Ok(text) = std::str::from_utf8(raw) else {
                return Some(MeshError::NotText { at });
            };
            if let Err(e) = check_ascii_line(text, name, def, at) {
                return Some(e);
            }
        }
    }
    None
}

/// Checks one ascii element line: every property in header order, with its type.
fn check_ascii_line(
    text: &str,
    name: &str,
    def: &ElementDef,
    at: Location,
) -> Result<(), MeshError> {
    let what = match name {
        "vertex" => "vertex",
        "face" => "face",
        "tristrips" => "triangle strip",
        _ => "element",
    };
    let mut tokens = text.split_whitespace();
    let found = text.split_whitespace().count();
    // Fewest values the line needs, as far as known: one per property plus list lengths.
    let mut need = def.properties.len();
    let mut take = |need: usize| {
        tokens.next().ok_or(MeshError::TooFewValues {
            at,
            what,
            found,
            expected: need,
        })
    };
    for (property, p) in &def.properties {
        match &p.data_type {
            PropertyType::Scalar(t) => {
                let coordinate = what == "vertex" && ["x", "y", "z"].contains(&property.as_str());
                check_ascii_value(take(need)?, t, at, coordinate)?;
            }
            PropertyType::List(_, item) => {
                let token = take(need)?;
                let count: usize = token.parse().map_err(|_| MeshError::NotANumber {
                    at,
                    expected: "a list length",
                    token: clip(token),
                })?;
                need = need.saturating_add(count);
                // Bounded by the tokens on the line, whatever the count says.
                for _ in 0..count {
                    check_ascii_value(take(need)?, item, at, false)?;
                }
            }
        }
    }
    Ok(())
}

/// Checks one ascii value against its declared type.
fn check_ascii_value(
    token: &str,
    t: &ScalarType,
    at: Location,
    coordinate: bool,
) -> Result<(), MeshError> {
    let bad = |expected: &'static str| MeshError::NotANumber {
        at,
        expected,
        token: clip(token),
    };
    match t {
        ScalarType::Float | ScalarType::Double => {
            let v: f64 = token.parse().map_err(|_| bad("a number"))?;
            if v.is_finite() {
                Ok(())
            } else if coordinate {
                Err(MeshError::NonFinite {
                    at,
                    value: clip(token),
                })
            } else {
                Err(bad("a finite number"))
            }
        }
        ScalarType::Char => token
            .parse::<i8>()
            .map(drop)
            .map_err(|_| bad("an integer in -128..=127")),
        ScalarType::UChar => token
            .parse::<u8>()
            .map(drop)
            .map_err(|_| bad("an integer in 0..=255")),
        ScalarType::Short => token
            .parse::<i16>()
            .map(drop)
            .map_err(|_| bad("an integer in -32768..=32767")),
        ScalarType::UShort => token
            .parse::<u16>()
            .map(drop)
            .map_err(|_| bad("an integer in 0..=65535")),
        ScalarType::Int => token
            .parse::<i32>()
            .map(drop)
            .map_err(|_| bad("a 32-bit integer")),
        ScalarType::UInt => token
            .parse::<u32>()
            .map(drop)
            .map_err(|_| bad("an unsigned 32-bit integer")),
    }
}

/// A ply-rs error as one short line.
fn ply_error(e: ParseError) -> MeshError {
    let text = e.to_string();
    let mut line = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if let Some((cut, _)) = line.char_indices().nth(200) {
        line.truncate(cut);
        line.push_str("...");
    }
    if e.kind() == ErrorKind::UnexpectedEof {
        MeshError::Truncated { detail: line }
    } else {
        MeshError::Ply(line)
    }
}

/// A vertex's coordinates; every other property is ignored.
#[derive(Default)]
struct PlyVertex {
    xyz: [f64; 3],
}

impl PlyVertex {
    fn set(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[k] = v;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        self.set(name, v)
    }
}

/// A face's vertex index list, widened to i64; every other property is ignored.
#[derive(Default)]
struct PlyFace {
    indices: Vec<i64>,
}

impl PlyFace {
    fn set<T: Into<i64>>(&mut self, name: &str, v: Vec<T>) -> PropertyAccessResult {
        if FACE_LISTS.contains(&name) {
            self.indices = v.into_iter().map(Into::into).collect();
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_list_char(&mut self, name: &str, v: Vec<i8>) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn set_list_uchar(&mut self, name: &str, v: Vec<u8>) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn set_list_short(&mut self, name: &str, v: Vec<i16>) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn set_list_ushort(&mut self, name: &str, v: Vec<u16>) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn set_list_int(&mut self, name: &str, v: Vec<i32>) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn set_list_uint(&mut self, name: &str, v: Vec<u32>) -> PropertyAccessResult {
        self.set(name, v)
    }
}

/// An element whose values are read (and so validated) but not kept.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quad (two triangles after the fan) in the given binary byte order, with float
    /// coordinates, an extra vertex property, a `ushort`/`uint` index list, an extra face
    /// property and an extra element, all of which must be skipped correctly.
    fn binary_quad(big: bool) -> Vec<u8> {
        let order = if big { "big" } else { "little" };
        let mut b = format!(
            "ply\nformat binary_{order}_endian 1.0\ncomment made by hand\nelement vertex 4\n\
             property float x\nproperty float y\nproperty float z\nproperty uchar red\n\
             element face 1\nproperty list ushort uint vertex_indices\nproperty uchar flag\n\
             element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
        )
        .into_bytes();
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let u32b = |v: u32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        for p in [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.5],
            [0.0, 1.0, -0.25],
        ] {
            for c in p {
                b.extend(f32b(c));
            }
            b.push(200);
        }
        b.extend(if big {
            4u16.to_be_bytes()
        } else {
            4u16.to_le_bytes()
        });
        for i in [0u32, 1, 2, 3] {
            b.extend(u32b(i));
        }
        b.push(7);
        b.extend(u32b(0));
        b.extend(u32b(1));
        b
    }

    fn expected_quad() -> Mesh {
        Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.5],
                [0.0, 1.0, -0.25],
            ],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    #[test]
    fn binary_both_byte_orders_with_extra_properties() {
        assert_eq!(parse_ply(&binary_quad(true)).unwrap(), expected_quad());
        assert_eq!(parse_ply(&binary_quad(false)).unwrap(), expected_quad());
    }

    const ASCII_HEAD: &str = "ply\r\nformat ascii 1.0\r\nobj_info x\r\nelement vertex 4\r\n\
        property double x\r\nproperty double y\r\nproperty double z\r\n\
        element face 1\r\nproperty list uchar int vertex_index\r\nend_header\r\n";

    #[test]
    fn ascii_with_vertex_index_and_crlf() {
        let text = format!("{ASCII_HEAD}0 0 0\r\n1 0 0\r\n1 1 0.5\r\n0 1 -0.25\r\n4 0 1 2 3\r\n");
        assert_eq!(parse_ply(text.as_bytes()).unwrap(), expected_quad());
    }

    fn head(encoding: &str, nv: u64, nf: u64, vtype: &str, list: &str) -> String {
        format!(
            "ply\nformat {encoding} 1.0\nelement vertex {nv}\nproperty {vtype} x\n\
             property {vtype} y\nproperty {vtype} z\nelement face {nf}\n\
             property list {list} vertex_indices\nend_header\n"
        )
    }

    fn ascii(body: &str) -> Result<Mesh, MeshError> {
        parse_ply(format!("{}{body}", head("ascii", 3, 1, "float", "uchar int")).as_bytes())
    }

    /// Binary little-endian triangle file with double coordinates and the given face list.
    fn binary_triangle(coords: [f64; 9], face: &[i32]) -> Vec<u8> {
        let mut b = head("binary_little_endian", 3, 1, "double", "uchar int").into_bytes();
        for c in coords {
            b.extend(c.to_le_bytes());
        }
        b.push(face.len() as u8);
        for &i in face {
            b.extend(i.to_le_bytes());
        }
        b
    }

    const TRI: [f64; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    #[test]
    fn value_errors() {
        assert!(parse_ply(&binary_triangle(TRI, &[0, 1, 2])).is_ok());
        assert_eq!(
            parse_ply(&binary_triangle(TRI, &[0, 1, 3])).unwrap_err(),
            MeshError::IndexOutOfRange {
                at: Location::Face(0),
                index: 3,
                count: 3
            }
        );
        assert_eq!(
            parse_ply(&binary_triangle(TRI, &[0, -1, 2])).unwrap_err(),
            MeshError::IndexOutOfRange {
                at: Location::Face(0),
                index: -1,
                count: 3
            }
        );
        assert_eq!(
            parse_ply(&binary_triangle(TRI, &[0, 1])).unwrap_err(),
            MeshError::DegeneratePolygon {
                at: Location::Face(0),
                count: 2
            }
        );
        let mut nan = TRI;
        nan[4] = f64::NAN;
        assert_eq!(
            parse_ply(&binary_triangle(nan, &[0, 1, 2])).unwrap_err(),
            MeshError::NonFinite {
                at: Location::Vertex(1),
                value: "NaN".into()
            }
        );
        // Ascii: header is 9 lines, so vertices are lines 10-12 and the face line 13.
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n").unwrap_err(),
            MeshError::IndexOutOfRange {
                at: Location::Line(13),
                index: 5,
                count: 3
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 1e39 0\n0 1 0\n3 0 1 2\n").unwrap_err(),
            MeshError::NonFinite {
                at: Location::Line(11),
                value: "inf".into()
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n").unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(11),
                expected: "a number",
                token: "abc".into()
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1 2").unwrap().faces,
            vec![[0, 1, 2]]
        );
    }

    /// Regression (robustness review): ply-rs reports ascii value errors as nested
    /// multi-sentence messages and rejects `inf`/`nan` as a grammar error; they are now
    /// typed errors naming the line, like OBJ and OFF.
    #[test]
    fn ascii_value_errors_name_the_line_and_value() {
        assert_eq!(
            ascii("0 0 0\n1 0 -inf\n0 1 0\n3 0 1 2\n").unwrap_err(),
            MeshError::NonFinite {
                at: Location::Line(11),
                value: "-inf".into()
            }
        );
        assert_eq!(
            ascii("0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n").unwrap_err(),
            MeshError::NonFinite {
                at: Location::Line(11),
                value: "nan".into()
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 0\n0 1 0\n3 0 1 2\n").unwrap_err(),
            MeshError::TooFewValues {
                at: Location::Line(11),
                what: "vertex",
                found: 2,
                expected: 3
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1\n").unwrap_err(),
            MeshError::TooFewValues {
                at: Location::Line(13),
                what: "face",
                found: 3,
                expected: 4
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1\n")
                .unwrap_err()
                .to_string(),
            "line 13: face has 3 values, expected at least 4"
        );
        // Ascii list lengths are read as plain counts (as ply-rs does), items by their type.
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n").unwrap_err(),
            MeshError::TooFewValues {
                at: Location::Line(13),
                what: "face",
                found: 4,
                expected: 301
            }
        );
        let mut short_items = head("ascii", 3, 1, "float", "uchar short").into_bytes();
        short_items.extend(b"0 0 0\n1 0 0\n0 1 0\n3 0 1 40000\n");
        assert_eq!(
            parse_ply(&short_items).unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(13),
                expected: "an integer in -32768..=32767",
                token: "40000".into()
            }
        );
        assert_eq!(
            ascii("0 0 0\n1 0 0\n0 1 0\n3 0 x 2\n").unwrap_err(),
            MeshError::NotANumber {
                at: Location::Line(13),
                expected: "a 32-bit integer",
                token: "x".into()
            }
        );
        assert_eq!(
            ascii("0.000 0.000 0.000\n1.000 0.000 0.000\n").unwrap_err(),
            MeshError::Truncated {
                detail: "expected 3 vertex elements, found 2".into()
            }
        );
        let mut bad = head("ascii", 3, 1, "float", "uchar int").into_bytes();
        bad.extend(b"0 0 0\n1 0 0\n\xff 1 0\n3 0 1 2\n");
        assert_eq!(
            parse_ply(&bad).unwrap_err(),
            MeshError::NotText {
                at: Location::Line(12)
            }
        );
    }

    /// Regression (robustness review): element counts smaller than the data silently dropped
    /// the rest of the file; now an error, as in OFF. Trailing whitespace stays accepted.
    #[test]
    fn data_after_the_declared_elements_is_an_error() {
        let e = ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n\n3 2 1 0\n").unwrap_err();
        assert_eq!(
            e,
            MeshError::CountMismatch {
                at: Location::Line(15),
                detail: "header declares 3 vertex, 1 face elements but more data follows".into()
            }
        );
        assert!(ascii("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n \n\t\n").is_ok());
        let mut b = binary_triangle(TRI, &[0, 1, 2]);
        let end = b.len();
        assert!(parse_ply(&b).is_ok());
        b.extend(b"\n");
        assert!(parse_ply(&b).is_ok(), "a final line break is tolerated");
        b.extend([3, 0, 0, 0, 0]);
        assert_eq!(
            parse_ply(&b).unwrap_err(),
            MeshError::CountMismatch {
                at: Location::Byte(end + 1),
                detail: "header declares 3 vertex, 1 face elements but more data follows".into()
            }
        );
    }

    /// Regression (robustness review): a binary file cut inside an element reported ply-rs's
    /// nested message with a meaningless line number.
    #[test]
    fn binary_truncation_names_the_element() {
        let full = binary_triangle(TRI, &[0, 1, 2]);
        assert_eq!(
            parse_ply(&full[..full.len() - 3]).unwrap_err(),
            MeshError::Truncated {
                detail: "the data ends inside the 1 face elements the header declares".into()
            }
        );
    }

    #[test]
    fn structure_errors() {
        let e = |b: &[u8]| parse_ply(b).unwrap_err();
        assert_eq!(e(b""), MeshError::Empty);
        assert!(matches!(
            e(b"plx\nformat ascii 1.0\n"),
            MeshError::BadHeader { .. }
        ));
        assert!(matches!(
            e(b"ply\nformat ascii 1.0\nelement vertex 3\n"),
            MeshError::Truncated { .. }
        ));
        assert!(matches!(
            e(b"ply\nformat ascii 1.0\nelemnt vertex 3\nend_header\n"),
            MeshError::Ply(_)
        ));
        // Truncated payloads: binary by the size check, ascii by the parser.
        let full = binary_triangle(TRI, &[0, 1, 2]);
        assert!(matches!(
            e(&full[..full.len() - 5]),
            MeshError::Truncated { .. }
        ));
        assert!(matches!(
            e(&full[..full.len() - 20]),
            MeshError::AbsurdCount { .. }
        ));
        let big = format!(
            "{}0 0 0\n1 0 0\n",
            head("ascii", 3, 1, "float", "uchar int")
        ) + &"        ".repeat(4);
        assert_eq!(
            e(big.as_bytes()),
            MeshError::TooFewValues {
                at: Location::Line(12),
                what: "vertex",
                found: 0,
                expected: 3
            }
        );
        let layout = |h: String| e(format!("{h}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").as_bytes());
        assert!(matches!(
            layout(head("ascii", 3, 1, "int", "uchar int")),
            MeshError::UnsupportedPly(_)
        ));
        assert!(matches!(
            layout(head("ascii", 3, 1, "float", "uchar float")),
            MeshError::UnsupportedPly(_)
        ));
        assert!(matches!(
            layout(head("ascii", 3, 1, "float", "uchar int").replace("property float z\n", "")),
            MeshError::UnsupportedPly(_)
        ));
        assert!(matches!(
            layout(head("ascii", 3, 1, "float", "uchar int").replace("z\n", "y\n")),
            MeshError::UnsupportedPly(_)
        ));
        assert!(matches!(
            layout(
                head("ascii", 3, 1, "float", "uchar int").replace("element face", "element vertex")
            ),
            MeshError::UnsupportedPly(_)
        ));
        assert!(matches!(
            layout(head("ascii", 3, 1, "float", "uchar int").replace("vertex_indices", "corners")),
            MeshError::UnsupportedPly(_)
        ));
        assert_eq!(
            e(head("ascii", 0, 0, "float", "uchar int").as_bytes()),
            MeshError::NoVertices
        );
        assert!(matches!(
            layout(
                head("ascii", 3, 1, "float", "uchar int")
                    .replace("element face", "element tristrips")
                    .replace("vertex_indices", "corners")
            ),
            MeshError::UnsupportedPly(_)
        ));
    }

    /// Regression: a file with vertices and no faces was `NoFaces`; it is a point cloud.
    #[test]
    fn vertices_without_faces_are_a_point_cloud() {
        let cloud = |m: Mesh| {
            assert_eq!(
                m.vertices,
                vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]]
            );
            assert!(m.faces.is_empty());
        };
        let no_face = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n\
                       property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0.5\n";
        cloud(parse_ply(no_face.as_bytes()).unwrap());
        let zero = format!(
            "{}0 0 0\n1 0 0\n0 1 0.5\n",
            head("ascii", 3, 0, "float", "uchar int")
        );
        cloud(parse_ply(zero.as_bytes()).unwrap());
        // A bare `element face 0` without its list, as some scanners write.
        let bare = no_face.replace("end_header", "element face 0\nend_header");
        cloud(parse_ply(bare.as_bytes()).unwrap());

        // Scanner output: normals, colours, confidence and intensity around the coordinates.
        let props = "property float nx\nproperty double x\nproperty double y\n\
                     property double z\nproperty float ny\nproperty float nz\n\
                     property uchar red\nproperty uchar green\nproperty uchar blue\n\
                     property float confidence\nproperty float intensity\n";
        let text = format!(
            "ply\nformat ascii 1.0\nelement vertex 3\n{props}end_header\n\
             0 0 0 0 0 1 255 0 0 0.5 7\n0 1 0 0 0 1 0 255 0 0.5 7\n0 0 1 0.5 0 1 0 0 255 1 7\n"
        );
        cloud(parse_ply(text.as_bytes()).unwrap());
        for big in [false, true] {
            let order = if big { "big" } else { "little" };
            let mut b = format!(
                "ply\nformat binary_{order}_endian 1.0\nelement vertex 3\n{props}end_header\n"
            )
            .into_bytes();
            for p in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]] {
                let f4 = |v: f32| {
                    if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    }
                };
                let f8 = |v: f64| {
                    if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    }
                };
                b.extend(f4(0.25));
                for c in p {
                    b.extend(f8(c));
                }
                b.extend(f4(0.0));
                b.extend(f4(1.0));
                b.extend([10, 20, 30]);
                b.extend(f4(0.5));
                b.extend(f4(7.0));
            }
            cloud(parse_ply(&b).unwrap());
        }
    }

    /// Two strips' lists in the Stanford layout (`list int int vertex_indices`).
    fn strips_ply(encoding: &str, strips: &[&[i32]]) -> Vec<u8> {
        // A 2 × 3 grid in the plane z = 0.
        let grid = [
            [0.0, 0.0],
            [0.0, 1.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [2.0, 0.0],
            [2.0, 1.0],
        ];
        let mut b = format!(
            "ply\nformat {encoding} 1.0\nelement vertex 6\nproperty float x\nproperty float y\n\
             property float z\nelement tristrips {}\nproperty list int int vertex_indices\n\
             end_header\n",
            strips.len()
        )
        .into_bytes();
        for [x, y] in grid {
            if encoding == "ascii" {
                b.extend(format!("{x} {y} 0\n").bytes());
            } else {
                for c in [x as f32, y as f32, 0.0] {
                    b.extend(c.to_le_bytes());
                }
            }
        }
        for strip in strips {
            if encoding == "ascii" {
                let items: Vec<String> = strip.iter().map(|i| i.to_string()).collect();
                b.extend(format!("{} {}\n", strip.len(), items.join(" ")).bytes());
            } else {
                b.extend((strip.len() as i32).to_le_bytes());
                for i in *strip {
                    b.extend(i.to_le_bytes());
                }
            }
        }
        b
    }

    fn normal_z(m: &Mesh, f: [u32; 3]) -> f64 {
        let p = f.map(|k| m.vertices[k as usize]);
        crate::mesh::repair::triangle_normal(p[0], p[1], p[2])[2]
    }

    #[test]
    fn tristrips_unroll_with_one_orientation() {
        for encoding in ["ascii", "binary_little_endian"] {
            let m = parse_ply(&strips_ply(encoding, &[&[0, 1, 2, 3]])).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2], [2, 1, 3]], "{encoding}");
            let (a, b) = (normal_z(&m, m.faces[0]), normal_z(&m, m.faces[1]));
            assert!(a != 0.0 && a.signum() == b.signum(), "{encoding}: {a} {b}");

            // The whole grid as one strip: four triangles, all facing one way.
            let m = parse_ply(&strips_ply(encoding, &[&[0, 1, 2, 3, 4, 5]])).unwrap();
            assert_eq!(m.faces.len(), 4);
            let first = normal_z(&m, m.faces[0]).signum();
            assert!(m.faces.iter().all(|&f| normal_z(&m, f).signum() == first));

            // -1 restarts, and the parity with it; a short tail gives nothing.
            let m = parse_ply(&strips_ply(encoding, &[&[0, 1, 2, -1, 2, 3, 4, -1, 5]])).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2], [2, 3, 4]], "{encoding}");

            // Degenerate joiners (2 2 and 2 3 repeated) are skipped, parity kept.
            let m = parse_ply(&strips_ply(encoding, &[&[0, 1, 2, 2, 2, 3, 4, 5]])).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2], [2, 3, 4], [4, 3, 5]], "{encoding}");
            assert!(m.faces.iter().all(|&f| normal_z(&m, f).signum() == first));

            // Several strip elements, each its own strip.
            let m = parse_ply(&strips_ply(encoding, &[&[0, 1, 2], &[3, 2, 5, 4]])).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2], [3, 2, 5], [5, 2, 4]]);
        }
        let e = parse_ply(&strips_ply("binary_little_endian", &[&[0, 1, 6]])).unwrap_err();
        assert_eq!(
            e,
            MeshError::IndexOutOfRange {
                at: Location::Strip(0),
                index: 6,
                count: 6
            }
        );
        assert!(
            e.to_string()
                .starts_with("triangle strip 0 (0-based): face index 6"),
            "{e}"
        );
        // Ascii: 9 header lines, 6 vertex lines, the strip on line 16.
        assert_eq!(
            parse_ply(&strips_ply("ascii", &[&[0, 1, -2]])).unwrap_err(),
            MeshError::IndexOutOfRange {
                at: Location::Line(16),
                index: -2,
                count: 6
            }
        );
    }

    #[test]
    fn faces_and_tristrips_are_both_taken() {
        let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n\
                    property float y\nproperty float z\nelement face 1\n\
                    property list uchar int vertex_indices\nelement tristrips 1\n\
                    property list int int vertex_indices\nend_header\n\
                    0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n4 1 3 2 -1\n";
        let m = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
    }

    #[test]
    fn absurd_counts_fail_before_allocating() {
        let mut b = head(
            "binary_little_endian",
            1_000_000_000_000,
            1,
            "float",
            "uchar int",
        )
        .into_bytes();
        b.extend([0u8; 40]);
        let err = parse_ply(&b).unwrap_err();
        assert!(
            matches!(
                err,
                MeshError::AbsurdCount {
                    declared: 1_000_000_000_000,
                    max: 3,
                    ..
                }
            ),
            "{err}"
        );
        let mut b = head("ascii", 3, 1u64 << 60, "float", "uchar int").into_bytes();
        b.extend(b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert!(matches!(
            parse_ply(&b).unwrap_err(),
            MeshError::AbsurdCount { .. }
        ));
        // An element without properties would make the parser loop without reading a byte.
        let b = format!(
            "{}element nothing 1000000000000\nend_header\n",
            head("binary_little_endian", 0, 0, "float", "uchar int")
                .trim_end_matches("end_header\n")
        );
        assert!(matches!(
            parse_ply(b.as_bytes()).unwrap_err(),
            MeshError::UnsupportedPly(_)
        ));
        // A list length of u32::MAX in a tiny file is a truncation error, not an allocation.
        let mut b = head("binary_little_endian", 3, 1, "double", "uint int").into_bytes();
        for c in TRI {
            b.extend(c.to_le_bytes());
        }
        b.extend(u32::MAX.to_le_bytes());
        b.extend(0i32.to_le_bytes());
        assert!(matches!(
            parse_ply(&b).unwrap_err(),
            MeshError::Truncated { .. }
        ));
    }
}

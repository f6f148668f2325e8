//! Token and polygon helpers shared by the text and binary readers (`obj`, `off`, `ply`,
//! `stl`).
use super::error::{Location, MeshError};

/// Lines of a text mesh file: `(1-based line number, line)` with the line ending (`\n` or
/// `\r\n`) and a leading UTF-8 byte-order mark removed; a line that is not UTF-8 is an error.
pub(super) fn text_lines(
    bytes: &[u8],
) -> impl Iterator<Item = Result<(usize, &str), MeshError>> + '_ {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    // A trailing newline does not start another line.
    let body = bytes.strip_suffix(b"\n").unwrap_or(bytes);
    body.split(|&b| b == b'\n').enumerate().map(|(i, raw)| {
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        std::str::from_utf8(raw)
            .map(|s| (i + 1, s))
            .map_err(|_| MeshError::NotText {
                at: Location::Line(i + 1),
            })
    })
}

/// Parses a coordinate token: a decimal number that must be finite.
pub(super) fn parse_coord(token: &str, at: Location) -> Result<f64, MeshError> {
    let v: f64 = token.parse().map_err(|_| MeshError::NotANumber {
        at,
        expected: "a number",
        token: clip(token),
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(MeshError::NonFinite {
            at,
            value: clip(token),
        })
    }
}

/// A token shortened for an error message (at most 40 characters).
pub(super) fn clip(token: &str) -> String {
    clip_to(token, 40)
}

/// Text shortened to at most `max` characters (`...` marks a cut).
pub(super) fn clip_to(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text.to_owned(),
    }
}

/// Checks a vertex count fits the `u32` index space of [`Mesh`].
pub(super) fn check_vertex_count(n: usize) -> Result<(), MeshError> {
    if u32::try_from(n).is_ok() {
        Ok(())
    } else {
        Err(MeshError::TooManyVertices(n as u64))
    }
}

/// Appends the fan triangulation `(p0, p_i, p_{i+1})` of a polygon with at least 3 vertices.
pub(super) fn fan(poly: &[u32], faces: &mut Vec<[u32; 3]>) {
    if let Some((&first, rest)) = poly.split_first() {
        for w in rest.windows(2) {
            faces.push([first, w[0], w[1]]);
        }
    }
}

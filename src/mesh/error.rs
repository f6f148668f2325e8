//! Why a mesh could not be read or repaired ([`MeshError`]), and where ([`Location`]).
//! The vocabulary every reader and repair shares; it imports nothing from its siblings.
use std::fmt;

/// Where in a file (or in a hand-built mesh) an error was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// A 1-based line number of a text file (OBJ, OFF, ascii PLY, ascii STL, XYZ, ascii
    /// PCD).
    Line(usize),
    /// A 0-based vertex position (binary PLY, hand-built meshes).
    Vertex(usize),
    /// A 0-based face position (binary PLY, binary STL facets, hand-built meshes).
    Face(usize),
    /// A 0-based position in a binary PLY `tristrips` element.
    Strip(usize),
    /// A 0-based byte offset into the file (binary PLY data outside any element, bytes after
    /// the last facet of a binary STL).
    Byte(usize),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Vertex(i) => write!(f, "vertex {i} (0-based)"),
            Location::Face(i) => write!(f, "face {i} (0-based)"),
            Location::Strip(i) => write!(f, "triangle strip {i} (0-based)"),
            Location::Byte(i) => write!(f, "byte {i} (0-based)"),
        }
    }
}

/// Why a mesh could not be read or repaired. Messages are one line and never contain the file
/// path (the caller prefixes it).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read mesh file: {0}")]
    Io(String),
    /// The extension is not one of those `MeshFormat::from_path` knows.
    #[error(
        "unsupported mesh file extension {0:?} (expected obj, off, ply, stl, xyz, pts, txt or \
         pcd)"
    )]
    UnknownExtension(String),
    /// The file has no bytes (or only whitespace and comments).
    #[error("file is empty")]
    Empty,
    /// A text format line is not valid UTF-8.
    #[error("{at}: not valid UTF-8 text")]
    NotText { at: Location },
    /// The header (OFF keyword and counts, PLY magic) is malformed.
    #[error("{at}: bad header: {detail}")]
    BadHeader { at: Location, detail: String },
    /// The file ends before the data the header announced.
    #[error("truncated file: {detail}")]
    Truncated { detail: String },
    /// A header count larger than the file could possibly hold (absurd, or a cut-off file).
    #[error(
        "header declares {declared} {what} but a {len}-byte file can hold at most {max} \
         (truncated or corrupt file)"
    )]
    AbsurdCount {
        what: String,
        declared: u64,
        max: u64,
        len: usize,
    },
    /// Data disagrees with a count given in the file (polygon size, element counts).
    #[error("{at}: {detail}")]
    CountMismatch { at: Location, detail: String },
    /// A token where a number (or integer) belongs.
    #[error("{at}: expected {expected}, found {token:?}")]
    NotANumber {
        at: Location,
        expected: &'static str,
        token: String,
    },
    /// A keyword or record other than the one the format requires here (ascii STL).
    #[error("{at}: expected {expected}, found {found}")]
    UnexpectedRecord {
        at: Location,
        expected: &'static str,
        /// The offending text, quoted and clipped, or `end of file`.
        found: String,
    },
    /// Bytes after the data a binary header announced (binary STL).
    #[error(
        "{at}: {count} bytes after the last of the {facets} facets the binary STL header \
         declares (corrupt file?)"
    )]
    TrailingBytes {
        at: Location,
        count: usize,
        facets: u64,
    },
    /// A record with fewer values than it needs (e.g. a vertex with two coordinates).
    #[error("{at}: {what} has {found} values, expected at least {expected}")]
    TooFewValues {
        at: Location,
        what: &'static str,
        found: usize,
        expected: usize,
    },
    /// A NaN or infinite coordinate (including decimal overflow such as `1e400`).
    #[error("{at}: vertex coordinate {value} is not finite")]
    NonFinite { at: Location, value: String },
    /// A face index outside `0..vertex_count` (0-based) or `1..=vertex_count` (OBJ).
    #[error("{at}: face index {index} is out of range (the mesh has {count} vertices)")]
    IndexOutOfRange {
        at: Location,
        index: i128,
        count: usize,
    },
    /// OBJ face index 0.
    #[error("{at}: face index 0 is out of range (OBJ indices are 1-based)")]
    ZeroIndex { at: Location },
    /// OBJ negative (relative) index pointing before the first vertex.
    #[error(
        "{at}: relative face index {index} reaches before the first vertex \
         (only {available} vertices defined so far)"
    )]
    RelativeIndexBeforeStart {
        at: Location,
        index: i128,
        available: usize,
    },
    /// An STL file with no facets (STL cannot hold a point cloud).
    #[error("mesh has no faces")]
    NoFaces,
    /// A file with neither vertices nor faces (a header, or a PLY/OFF/PCD count of 0). Files
    /// with vertices and no faces are point clouds, not errors.
    #[error("the file has no vertices")]
    NoVertices,
    /// A PCD file whose every point has a NaN or infinite coordinate (PCD marks missing
    /// points so; they are dropped).
    #[error("all {points} points of the pcd file have a non-finite coordinate")]
    NoFinitePoints { points: u64 },
    /// A polygon with fewer than 3 vertices.
    #[error("{at}: face has only {count} {}, a polygon needs at least 3", vertex_noun(.count))]
    DegeneratePolygon { at: Location, count: u64 },
    /// A PLY file that is valid PLY but not a triangle mesh layout this reader understands.
    #[error("unsupported ply layout: {0}")]
    UnsupportedPly(String),
    /// A PCD file that is valid PCD but uses a layout or encoding this reader does not
    /// support.
    #[error("unsupported pcd file: {0}")]
    UnsupportedPcd(String),
    /// An error reported by the PLY parser (already one line).
    #[error("ply: {0}")]
    Ply(String),
    /// More vertices than 32-bit face indices can address.
    #[error("mesh has {0} vertices, more than 32-bit face indices can address")]
    TooManyVertices(u64),
    /// Repair removed every face.
    #[error("no faces remain after removing degenerate, zero-area and duplicate faces")]
    NoFacesAfterRepair,
    /// A short or malformed record on the last line of a text file that has no final line
    /// ending: the classic sign of a file cut off in transfer.
    #[error("{0} (the file ends inside this line: truncated file?)")]
    CutLastLine(Box<MeshError>),
}

impl MeshError {
    /// The line a text-format error points at, if any.
    fn line(&self) -> Option<usize> {
        match self {
            MeshError::NotANumber {
                at: Location::Line(n),
                ..
            }
            | MeshError::TooFewValues {
                at: Location::Line(n),
                ..
            }
            | MeshError::CountMismatch {
                at: Location::Line(n),
                ..
            }
            | MeshError::DegeneratePolygon {
                at: Location::Line(n),
                ..
            }
            | MeshError::UnexpectedRecord {
                at: Location::Line(n),
                ..
            } => Some(*n),
            _ => None,
        }
    }
}

impl From<std::io::Error> for MeshError {
    fn from(e: std::io::Error) -> Self {
        MeshError::Io(e.to_string())
    }
}

/// Marks an error a cut-off last line can cause (too few values, a half-written number) as a
/// probable truncation when it sits on the last line and the file has no final line ending.
pub(super) fn flag_cut_last_line(bytes: &[u8], err: MeshError) -> MeshError {
    if bytes.is_empty() || bytes.ends_with(b"\n") {
        return err;
    }
    let body = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let last = body.iter().filter(|&&b| b == b'\n').count() + 1;
    match err.line() {
        Some(n) if n == last => MeshError::CutLastLine(Box::new(err)),
        _ => err,
    }
}

/// "vertex" or "vertices" for an error message.
fn vertex_noun(count: &u64) -> &'static str {
    if *count == 1 {
        "vertex"
    } else {
        "vertices"
    }
}

//! Mesh writers (OBJ, OFF, PLY ascii and binary little endian) that round-trip exactly through
//! [`parse_mesh`](super::parse_mesh): coordinates are written with `{}` (shortest string that
//! parses back to the same `f64`) or as raw doubles. The STL writers (binary, ascii) round-trip
//! at f32 precision, as a soup (three vertex copies per face), the only thing STL stores. The
//! point cloud writers (XYZ, PCD ascii and binary with F8 fields) write the vertices only and
//! round-trip them exactly.
use super::Mesh;
use std::io::{self, Write};

/// Writes `mesh` as OBJ: `v x y z` lines, then `f a b c` lines with 1-based indices.
pub fn write_obj(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    for [x, y, z] in &mesh.vertices {
        writeln!(out, "v {x} {y} {z}")?;
    }
    for [a, b, c] in &mesh.faces {
        writeln!(
            out,
            "f {} {} {}",
            u64::from(*a) + 1,
            u64::from(*b) + 1,
            u64::from(*c) + 1
        )?;
    }
    out.flush()
}

/// Writes `mesh` as OFF: `OFF`, `vertices faces 0`, vertex lines, then `3 a b c` lines
/// (0-based indices).
pub fn write_off(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    writeln!(out, "OFF\n{} {} 0", mesh.vertices.len(), mesh.faces.len())?;
    for [x, y, z] in &mesh.vertices {
        writeln!(out, "{x} {y} {z}")?;
    }
    for [a, b, c] in &mesh.faces {
        writeln!(out, "3 {a} {b} {c}")?;
    }
    out.flush()
}

fn ply_header(mesh: &Mesh, format: &str, out: &mut impl Write) -> io::Result<()> {
    if mesh.vertices.len() > i32::MAX as usize {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "more vertices than a ply int index list can address",
        ));
    }
    write!(
        out,
        "ply\nformat {format} 1.0\ncomment written by csd\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.faces.len()
    )
}

/// Writes `mesh` as binary little-endian PLY: `double x y z` vertices and
/// `list uchar int vertex_indices` faces (0-based). Fails with `InvalidInput` if an index does
/// not fit `int`.
pub fn write_ply_binary(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    ply_header(mesh, "binary_little_endian", &mut out)?;
    for v in &mesh.vertices {
        for c in v {
            out.write_all(&c.to_le_bytes())?;
        }
    }
    for f in &mesh.faces {
        out.write_all(&[3u8])?;
        for &i in f {
            let i = i32::try_from(i).map_err(|_| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "face index does not fit a ply int",
                )
            })?;
            out.write_all(&i.to_le_bytes())?;
        }
    }
    out.flush()
}

/// Writes `mesh` as ascii PLY with the same layout as [`write_ply_binary`].
pub fn write_ply_ascii(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    ply_header(mesh, "ascii", &mut out)?;
    for [x, y, z] in &mesh.vertices {
        writeln!(out, "{x} {y} {z}")?;
    }
    for [a, b, c] in &mesh.faces {
        writeln!(out, "3 {a} {b} {c}")?;
    }
    out.flush()
}

/// The f32 corners and unit normal (zero for a degenerate facet) of face `f` as STL stores
/// them; `InvalidInput` for an out-of-range index or a coordinate outside the f32 range.
fn stl_facet(mesh: &Mesh, f: &[u32; 3]) -> io::Result<([f32; 3], [[f32; 3]; 3])> {
    let mut corners = [[0f32; 3]; 3];
    for (corner, &i) in corners.iter_mut().zip(f) {
        let v = mesh.vertices.get(i as usize).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, "face index out of range")
        })?;
        *corner = v.map(|c| c as f32);
        if corner.iter().any(|c| !c.is_finite()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "vertex coordinate is not a finite f32 (STL stores single precision)",
            ));
        }
    }
    let [a, b, c] = corners.map(|p| p.map(f64::from));
    let n = super::repair::triangle_normal(a, b, c);
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let normal = if len > 0.0 && len.is_finite() {
        n.map(|x| (x / len) as f32)
    } else {
        [0.0; 3]
    };
    Ok((normal, corners))
}

/// Writes `mesh` as binary STL: an 80-byte header (not starting with `solid`), the facet
/// count, then per face its unit normal, three corners as little-endian f32 and a zero
/// attribute word. Coordinates are rounded to f32 (STL has no other precision); reading the
/// file back gives the soup of those f32 values exactly. Fails with `InvalidInput` for more
/// than `u32::MAX` faces, an out-of-range index, or a coordinate outside the f32 range.
pub fn write_stl_binary(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let n = u32::try_from(mesh.faces.len()).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "more faces than a binary STL facet count can hold",
        )
    })?;
    let mut out = io::BufWriter::new(w);
    let text = b"binary STL written by csd";
    let mut header = [b' '; 80];
    header[..text.len()].copy_from_slice(text);
    out.write_all(&header)?;
    out.write_all(&n.to_le_bytes())?;
    for f in &mesh.faces {
        let (normal, corners) = stl_facet(mesh, f)?;
        for c in normal.iter().chain(corners.iter().flatten()) {
            out.write_all(&c.to_le_bytes())?;
        }
        out.write_all(&[0, 0])?;
    }
    out.flush()
}

/// Writes `mesh` as ascii STL (`solid csd`, one `facet normal ... endfacet` block per face,
/// `endsolid csd`). Coordinates are rounded to f32 as in [`write_stl_binary`] and written as
/// the shortest decimal of that value as an f64, so they read back exactly.
pub fn write_stl_ascii(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    writeln!(out, "solid csd")?;
    for f in &mesh.faces {
        let (n, corners) = stl_facet(mesh, f)?;
        writeln!(
            out,
            "  facet normal {} {} {}\n    outer loop",
            n[0], n[1], n[2]
        )?;
        for p in corners {
            let [x, y, z] = p.map(f64::from);
            writeln!(out, "      vertex {x} {y} {z}")?;
        }
        writeln!(out, "    endloop\n  endfacet")?;
    }
    writeln!(out, "endsolid csd")?;
    out.flush()
}

/// Writes the vertices of `mesh` as XYZ text, `x y z` per line; faces are not written.
pub fn write_xyz(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    for [x, y, z] in &mesh.vertices {
        writeln!(out, "{x} {y} {z}")?;
    }
    out.flush()
}

fn pcd_header(mesh: &Mesh, data: &str, out: &mut impl Write) -> io::Result<()> {
    let n = mesh.vertices.len();
    write!(
        out,
        "# .PCD v0.7 - Point Cloud Data file format (written by csd)\nVERSION 0.7\n\
         FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\n\
         VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
}

/// Writes the vertices of `mesh` as an ascii PCD cloud with `F8` fields `x y z` (one row,
/// `HEIGHT 1`); faces are not written.
pub fn write_pcd_ascii(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    pcd_header(mesh, "ascii", &mut out)?;
    for [x, y, z] in &mesh.vertices {
        writeln!(out, "{x} {y} {z}")?;
    }
    out.flush()
}

/// Writes the vertices of `mesh` as a binary PCD cloud with the layout of
/// [`write_pcd_ascii`]: packed little-endian doubles.
pub fn write_pcd_binary(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let mut out = io::BufWriter::new(w);
    pcd_header(mesh, "binary", &mut out)?;
    for c in mesh.vertices.iter().flatten() {
        out.write_all(&c.to_le_bytes())?;
    }
    out.flush()
}

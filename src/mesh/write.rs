//! Mesh writers (OBJ, OFF, PLY ascii and binary little endian) that round-trip exactly through
//! [`parse_mesh`](super::parse_mesh): coordinates are written with `{}` (shortest string that
//! parses back to the same `f64`) or as raw doubles.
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

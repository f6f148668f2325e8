//! Whether a file holds a mesh or a point cloud, from a cheap look at its bytes (the
//! dataset scan decides a shape's stage chain before anything is parsed).
use super::MeshFormat;

/// True when the file declares faces: an OBJ `f` line, an OFF or PLY header with a non-zero
/// face (or PLY `tristrips`) count, any STL. A file that declares none is a point cloud; the
/// full parse (`parse_mesh`) is the one that checks the data, and a file whose data
/// disagrees with this is reported there.
pub fn declares_faces(bytes: &[u8], format: MeshFormat) -> bool {
    match format {
        MeshFormat::Stl => true,
        MeshFormat::Obj => bytes.split(|&b| b == b'\n').any(|line| {
            let t = line.trim_ascii_start();
            t.len() > 1 && t[0] == b'f' && t[1].is_ascii_whitespace()
        }),
        MeshFormat::Off => off_faces(bytes),
        MeshFormat::Ply => ply_faces(bytes),
        #[allow(unreachable_patterns)]
        _ => false,
    }
}

/// OFF: the face count, the second number after the (optional) `OFF` keyword.
fn off_faces(bytes: &[u8]) -> bool {
    let mut numbers = Vec::new();
    for line in bytes.split(|&b| b == b'\n') {
        let line = match line.iter().position(|&b| b == b'#') {
            Some(c) => &line[..c],
            None => line,
        };
        for tok in line
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty())
        {
            if numbers.is_empty() && tok.iter().any(|b| b.is_ascii_alphabetic()) {
                // The keyword (OFF, COFF, NOFF, …); digits glued to it (e.g. "OFF3") are no count.
                continue;
            }
            match std::str::from_utf8(tok)
                .ok()
                .and_then(|s| s.parse::<u64>().ok())
            {
                Some(v) => numbers.push(v),
                None => return true,
            }
            if numbers.len() == 2 {
                return numbers[1] > 0;
            }
        }
    }
    true
}

/// PLY: an `element face N` or `element tristrips N` header line with N > 0.
fn ply_faces(bytes: &[u8]) -> bool {
    for line in bytes.split(|&b| b == b'\n').take(10_000) {
        let mut toks = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        match toks.next() {
            Some(b"end_header") => return false,
            Some(b"element") => {
                let name = toks.next().unwrap_or_default();
                let count = toks.next().unwrap_or_default();
                if name == b"face" || name == b"tristrips" {
                    let n = std::str::from_utf8(count)
                        .ok()
                        .and_then(|s| s.parse::<u64>().ok());
                    if n != Some(0) {
                        return true;
                    }
                }
            }
            _ => {}
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tells_clouds_from_meshes() {
        let obj_mesh = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n  f 1 2 3\n";
        let obj_cloud = b"v 0 0 0\nv 1 0 0\n# f 1 2 3\nvn 0 0 1\n";
        assert!(declares_faces(obj_mesh, MeshFormat::Obj));
        assert!(!declares_faces(obj_cloud, MeshFormat::Obj));
        assert!(declares_faces(b"OFF\n# c\n3 1 0\n", MeshFormat::Off));
        assert!(!declares_faces(b"OFF\n3 0 0\n0 0 0\n", MeshFormat::Off));
        assert!(!declares_faces(b"3 0 0\n", MeshFormat::Off));
        let ply = |e: &str| {
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n{e}end_header\n")
        };
        assert!(!declares_faces(ply("").as_bytes(), MeshFormat::Ply));
        assert!(!declares_faces(
            ply("element face 0\nproperty list uchar int vertex_indices\n").as_bytes(),
            MeshFormat::Ply
        ));
        assert!(declares_faces(
            ply("element face 2\nproperty list uchar int vertex_indices\n").as_bytes(),
            MeshFormat::Ply
        ));
        assert!(declares_faces(
            ply("element tristrips 1\nproperty list int int vertex_indices\n").as_bytes(),
            MeshFormat::Ply
        ));
        assert!(declares_faces(b"solid x\nendsolid x\n", MeshFormat::Stl));
    }
}

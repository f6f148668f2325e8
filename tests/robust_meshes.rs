//! Bad mesh files through the whole binary: `csd spectrum FILE` and a `csd build` of a small
//! dataset that contains the file, with and without `--keep-going`.
//!
//! Contract checked for every bad input: exit status 1 with exactly one stderr line that
//! starts with `error:` and names the file (or exit 0 with a repair/note line naming it),
//! never a panic; `--keep-going` skips the shape, lists it under "skipped" in the JSON
//! summary and keeps every good shape's artifacts (a rerun computes no per-shape artifact).
#[path = "robust_support.rs"]
mod support;
use csd::mesh::{write_off, write_ply_ascii, write_ply_binary, Mesh};
use csd::procedural::primitives::{disjoint_union, translate_mesh};
use support::*;

/// The mesh every file-level defect is applied to: a perturbed icosphere (162 vertices).
fn base() -> Mesh {
    blob(2, [1.0, 1.0, 1.0], 0.03, 99)
}

fn off_bytes(m: &Mesh) -> Vec<u8> {
    let mut b = Vec::new();
    write_off(m, &mut b).unwrap();
    b
}

fn ply_binary_bytes(m: &Mesh) -> Vec<u8> {
    let mut b = Vec::new();
    write_ply_binary(m, &mut b).unwrap();
    b
}

fn ply_ascii_bytes(m: &Mesh) -> Vec<u8> {
    let mut b = Vec::new();
    write_ply_ascii(m, &mut b).unwrap();
    b
}

/// OBJ text of the base mesh with `extra` lines appended.
fn obj_with(extra: &str) -> Vec<u8> {
    let mut b = obj_bytes(&base());
    b.extend_from_slice(extra.as_bytes());
    b
}

/// Deterministic pseudo-random bytes (xorshift64*).
fn garbage(len: usize, seed: u64) -> Vec<u8> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..len)
        .map(|_| {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

/// Replaces the first occurrence of `from` by `to` in the bytes (binary files included).
fn replace_once(bytes: &[u8], from: &str, to: &str) -> Vec<u8> {
    let from = from.as_bytes();
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .unwrap_or_else(|| panic!("{:?} not in the file", String::from_utf8_lossy(from)));
    [&bytes[..at], to.as_bytes(), &bytes[at + from.len()..]].concat()
}

/// `csd spectrum FILE --k 12`.
fn spectrum(path: &std::path::Path) -> std::process::Output {
    csd(&["spectrum", path.to_str().unwrap(), "--k", "12"])
}

/// A bad file that must be rejected: by `csd spectrum`, by a build (naming the file), and
/// skipped by `--keep-going` with every good shape kept. `fragments` must appear in every
/// error line (after the file name). Returns the spectrum error line.
fn rejected(name: &str, ext: &str, bytes: &[u8], fragments: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let mut d = Dataset::new(dir.path(), 2, &[4, 4]);
    let bad = d.add_file(0, ext, bytes);
    let file = bad.to_str().unwrap();
    let mut names = vec![file];
    names.extend_from_slice(fragments);

    let line = assert_one_error_line(&spectrum(&bad), &names, &format!("{name}: spectrum"));
    eprintln!("[{name}] spectrum: {line}");

    let out = d.build_in(&dir.path().join("strict-cache"), &[]);
    let build_line = assert_one_error_line(&out, &names, &format!("{name}: build"));
    assert!(
        stdout(&out).trim().is_empty(),
        "{name}: a failed --json build prints no summary"
    );

    let out = d.build(&["--keep-going"]);
    let s = summary(&out);
    assert_eq!(s["shapes"], 8, "{name}: the 8 good shapes are built");
    let skipped = s["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 1, "{name}: {skipped:?}");
    assert_eq!(skipped[0]["shape"], file, "{name}");
    assert!(!skipped[0]["error"].as_str().unwrap().is_empty());
    assert!(
        build_line.contains(skipped[0]["error"].as_str().unwrap()),
        "{name}: the skipped entry repeats the build error: {build_line} vs {}",
        skipped[0]["error"]
    );
    assert_eq!(computed(&s, "mesh"), 8, "{name}");
    assert_eq!(computed(&s, "eigen"), 8, "{name}");
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert!(
        err.lines().any(|l| l.contains(file)),
        "{name}: the build log names the skipped file: {err}"
    );

    let again = summary(&d.build(&["--keep-going"]));
    assert_eq!(
        per_shape_computed(&again),
        0,
        "{name}: good shapes' artifacts are kept"
    );
    assert_eq!(
        computed(&again, "lmnn") + computed(&again, "metrics"),
        0,
        "{name}"
    );
    assert_eq!(
        again["skipped"], s["skipped"],
        "{name}: a failure is never cached"
    );
    assert_eq!(results(&again), results(&s), "{name}");
    eprintln!("[{name}] build: {build_line}");
    line
}

/// A defective file that csd repairs (or only notes): spectrum and build succeed, the build
/// log on stderr has a line naming the file that contains `log`, and a rerun computes nothing.
fn accepted(
    name: &str,
    ext: &str,
    bytes: &[u8],
    log: &str,
    spectrum_logs: bool,
) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let mut d = Dataset::new(dir.path(), 2, &[4, 4]);
    let file_path = d.add_file(0, ext, bytes);
    let file = file_path.to_str().unwrap();

    let out = spectrum(&file_path);
    assert!(
        out.status.success(),
        "{name}: spectrum failed: {}",
        stderr(&out)
    );
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{name}: {err}");
    if spectrum_logs {
        let line = err.lines().find(|l| l.contains(file) && l.contains(log));
        assert!(
            line.is_some(),
            "{name}: spectrum does not log {log:?} naming the file: {err}"
        );
        eprintln!("[{name}] spectrum: {}", line.unwrap_or_default());
    }

    let out = d.build(&[]);
    let s = summary(&out);
    assert_eq!(s["shapes"], 9, "{name}");
    assert_eq!(s["skipped"].as_array().map(Vec::len), Some(0), "{name}");
    let err = stderr(&out);
    let line = err.lines().find(|l| l.contains(file) && l.contains(log));
    assert!(
        line.is_some(),
        "{name}: build log does not show {log:?} naming the file: {err}"
    );
    eprintln!("[{name}] build: {}", line.unwrap_or_default());
    let notes = s["notes"].as_array().unwrap();
    assert!(
        notes.iter().any(|n| n
            .as_str()
            .is_some_and(|n| n.contains(file) && n.contains(log))),
        "{name}: summary notes {notes:?}"
    );
    let again = summary(&d.build(&[]));
    assert_eq!(per_shape_computed(&again), 0, "{name}");
    assert_eq!(results(&again), results(&s), "{name}");
    s
}

#[test]
fn empty_files() {
    for ext in ["obj", "off", "ply"] {
        rejected(&format!("empty {ext}"), ext, b"", &["file is empty"]);
    }
    rejected(
        "comments only obj",
        "obj",
        b"# nothing here\n\n",
        &["file is empty"],
    );
}

#[test]
fn truncated_obj() {
    let full = obj_bytes(&base());
    // In the vertex block at a line end: no face survives.
    let third = full[..full.len() / 3]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    // Cut in the vertex block at a line end: vertices and no faces, a point cloud now.
    let dir = tempfile::tempdir().unwrap();
    let cloud = dir.path().join("cut.obj");
    std::fs::write(&cloud, &full[..third]).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_csd"))
        .args(["spectrum", cloud.to_str().unwrap(), "--k", "5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.contains("point cloud of"),
        "{err}"
    );
    // Inside a vertex line, after its first coordinate.
    let cut = third + full[third..].iter().position(|&b| b == b' ').unwrap() + 3;
    let line = rejected(
        "obj cut inside a vertex",
        "obj",
        &full[..cut],
        &["vertex has", "truncated"],
    );
    assert!(line.contains("expected at least 3"), "{line}");
    // In the last face, after its first index.
    let last_f = full[..full.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    let cut = last_f + full[last_f..].iter().position(|&b| b == b' ').unwrap() + 3;
    let line = rejected("obj cut in a face", "obj", &full[..cut], &["line 482"]);
    assert!(line.contains("a polygon needs at least 3"), "{line}");
}

#[test]
fn truncated_off() {
    let full = off_bytes(&base());
    rejected(
        "off cut in the middle",
        "off",
        &full[..full.len() / 2],
        &["truncated"],
    );
    let last_line = full[..full.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    rejected(
        "off without its last face",
        "off",
        &full[..last_line],
        &["expected 320 faces, found 319"],
    );
}

#[test]
fn truncated_ply() {
    let full = ply_binary_bytes(&base());
    rejected(
        "binary ply cut in the middle",
        "ply",
        &full[..full.len() / 2],
        &["truncated"],
    );
    rejected(
        "binary ply cut in the last face",
        "ply",
        &full[..full.len() - 3],
        &["truncated"],
    );
    let header_end = full.windows(11).position(|w| w == b"end_header\n").unwrap();
    rejected(
        "ply cut in the header",
        "ply",
        &full[..header_end],
        &["no end_header"],
    );
    let ascii = ply_ascii_bytes(&base());
    rejected(
        "ascii ply cut in the middle",
        "ply",
        &ascii[..ascii.len() / 2],
        &["truncated"],
    );
}

#[test]
fn header_counts_that_lie() {
    let off = off_bytes(&base());
    let huge = replace_once(&off, "162 320 0", "1000000000000 320 0");
    let line = rejected(
        "off 10^12 vertices",
        "off",
        &huge,
        &["1000000000000 vertices"],
    );
    assert!(line.contains("truncated or corrupt"), "{line}");
    let huge = replace_once(&off, "162 320 0", "162 1000000000000 0");
    rejected("off 10^12 faces", "off", &huge, &["1000000000000 faces"]);
    let max = replace_once(&off, "162 320 0", "18446744073709551615 320 0");
    rejected(
        "off u64::MAX vertices",
        "off",
        &max,
        &["18446744073709551615 vertices"],
    );
    let over = replace_once(&off, "162 320 0", "162 320000000000000000000 0");
    rejected("off count beyond u64", "off", &over, &["expected a count"]);
    let fewer = replace_once(&off, "162 320 0", "162 300 0");
    rejected(
        "off fewer faces than present",
        "off",
        &fewer,
        &["more data follows"],
    );
    let fewer = replace_once(&off, "162 320 0", "150 320 0");
    rejected(
        "off fewer vertices than present",
        "off",
        &fewer,
        &["expected a polygon size"],
    );

    let ply = ply_binary_bytes(&base());
    let huge = replace_once(&ply, "element vertex 162", "element vertex 1000000000000");
    rejected(
        "binary ply 10^12 vertices",
        "ply",
        &huge,
        &["1000000000000 vertex elements"],
    );
    let huge = replace_once(&ply, "element face 320", "element face 1000000000000");
    rejected(
        "binary ply 10^12 faces",
        "ply",
        &huge,
        &["1000000000000 face elements"],
    );
    let fewer = replace_once(&ply, "element face 320", "element face 300");
    rejected(
        "binary ply fewer faces than present",
        "ply",
        &fewer,
        &["more data follows"],
    );
    let ascii = ply_ascii_bytes(&base());
    let huge = replace_once(&ascii, "element vertex 162", "element vertex 1000000000000");
    rejected(
        "ascii ply 10^12 vertices",
        "ply",
        &huge,
        &["1000000000000 vertex elements"],
    );
    let fewer = replace_once(&ascii, "element face 320", "element face 300");
    rejected(
        "ascii ply fewer faces than present",
        "ply",
        &fewer,
        &["more data follows"],
    );
}

#[test]
fn non_finite_coordinates() {
    let obj = obj_bytes(&base());
    let first_v = String::from_utf8(obj.clone())
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    for bad in ["nan", "inf", "-inf", "NaN", "1e400"] {
        let text = replace_once(&obj, &first_v, &format!("v {bad} 0 0"));
        let line = rejected(
            &format!("obj {bad}"),
            "obj",
            &text,
            &["line 1", "is not finite"],
        );
        assert!(line.contains(bad), "{line}");
    }
    let off = off_bytes(&base());
    let text = String::from_utf8(off).unwrap();
    let v3 = text.lines().nth(4).unwrap().to_string();
    let bad = text.replacen(&v3, "0 inf 0", 1).into_bytes();
    rejected("off inf", "off", &bad, &["line 5", "not finite"]);
    let mut m = base();
    m.vertices[7][2] = f64::NAN;
    rejected(
        "binary ply nan",
        "ply",
        &ply_binary_bytes(&m),
        &["vertex 7", "not finite"],
    );
    m.vertices[7][2] = f64::NEG_INFINITY;
    rejected(
        "ascii ply -inf",
        "ply",
        &ply_ascii_bytes(&m),
        &["line 18", "not finite"],
    );
}

#[test]
fn text_where_a_number_belongs() {
    rejected(
        "obj vertex word",
        "obj",
        &obj_with("v 1 x 0\n"),
        &["line 483", "expected a number", "\"x\""],
    );
    rejected(
        "obj face word",
        "obj",
        &obj_with("f 1 two 3\n"),
        &["line 483", "vertex index"],
    );
    rejected(
        "obj two coordinates",
        "obj",
        &obj_with("v 1 2\n"),
        &["line 483", "vertex has 2 values"],
    );
    let off = off_bytes(&base());
    rejected(
        "off count word",
        "off",
        &replace_once(&off, "162 320 0", "many 320 0"),
        &["line 2", "expected a count"],
    );
    rejected(
        "off face word",
        "off",
        &replace_once(&off, "\n3 0 ", "\n3 zero "),
        &["vertex index", "\"zero\""],
    );
    let ply = ply_ascii_bytes(&base());
    let text = String::from_utf8(ply).unwrap();
    let v = text.lines().nth(10).unwrap().to_string();
    let bad = text.replacen(&v, "0.5 oops 0.5", 1).into_bytes();
    rejected("ascii ply vertex word", "ply", &bad, &["oops"]);
}

#[test]
fn face_indices_out_of_range() {
    let line = rejected(
        "obj index too large",
        "obj",
        &obj_with("f 1 2 163\n"),
        &["line 483", "163"],
    );
    assert!(line.contains("out of range"), "{line}");
    rejected(
        "obj index zero",
        "obj",
        &obj_with("f 0 1 2\n"),
        &["line 483", "face index 0", "1-based"],
    );
    rejected(
        "obj negative before start",
        "obj",
        &obj_with("f -1 -2 -163\n"),
        &["line 483", "-163", "before the first vertex"],
    );
    rejected(
        "obj index beyond i128",
        "obj",
        &obj_with(&format!("f 1 2 {}\n", "9".repeat(50))),
        &["line 483"],
    );
    let off = off_bytes(&base());
    rejected(
        "off index too large",
        "off",
        &replace_once(&off, "\n3 0 ", "\n3 162 "),
        &["162", "out of range"],
    );
    rejected(
        "off negative index",
        "off",
        &replace_once(&off, "\n3 0 ", "\n3 -1 "),
        &["-1", "out of range"],
    );
    let mut m = base();
    m.faces[5][1] = 5000;
    rejected(
        "binary ply index too large",
        "ply",
        &ply_binary_bytes(&m),
        &["face 5", "5000", "out of range"],
    );
}

#[test]
fn faces_with_repeated_vertices() {
    // Alone: nothing remains.
    let line = rejected(
        "obj only repeated-vertex faces",
        "obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 2 3 3\n",
        &["no faces remain"],
    );
    assert!(line.contains("degenerate"), "{line}");
    // Among good faces: removed and logged.
    accepted(
        "obj repeated-vertex face",
        "obj",
        &obj_with("f 1 1 2\n"),
        "removed 1 degenerate face",
        true,
    );
}

#[test]
fn zero_area_faces_only() {
    rejected(
        "obj collinear triangle",
        "obj",
        b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        &["no faces remain"],
    );
    rejected(
        "off coincident points",
        "off",
        b"OFF\n3 1 0\n1 1 1\n1 1 1\n1 1 1\n3 0 1 2\n",
        &["no faces remain"],
    );
}

#[test]
fn unreferenced_vertices_are_removed_and_logged() {
    accepted(
        "obj unreferenced vertices",
        "obj",
        &obj_with("v 5 5 5\nv 6 6 6\n"),
        "removed 2 unreferenced vertices",
        true,
    );
}

#[test]
fn duplicate_faces_are_removed_and_logged() {
    // The same triangle again, rotated and flipped: both count as duplicates.
    let m = base();
    let [a, b, c] = m.faces[10].map(|k| k + 1);
    accepted(
        "obj duplicate faces",
        "obj",
        &obj_with(&format!("f {b} {c} {a}\nf {a} {c} {b}\n")),
        "removed 2 duplicate faces",
        true,
    );
}

#[test]
fn non_manifold_edges_are_noted() {
    // A fin: a third triangle on an existing edge, to a new vertex off the surface.
    let m = base();
    let [a, b, _] = m.faces[0].map(|k| k + 1);
    let extra = format!("v 3 3 3\nf {a} {b} {}\n", m.vertices.len() + 1);
    accepted(
        "obj non-manifold edge",
        "obj",
        &obj_with(&extra),
        "1 non-manifold edges",
        false,
    );
}

#[test]
fn several_components_work_with_one_zero_eigenvalue_each() {
    let two = disjoint_union(&[base(), translate_mesh(&base(), [5.0, 0.0, 0.0])]).unwrap();
    let bytes = obj_bytes(&two);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.obj");
    std::fs::write(&path, &bytes).unwrap();
    // Kept with `--components all` (the default keeps the largest).
    let out = csd(&[
        "spectrum",
        path.to_str().unwrap(),
        "--k",
        "6",
        "--components",
        "all",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ev: Vec<f64> = v["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(ev.len(), 6);
    assert!(
        ev[0].abs() < 1e-8 && ev[1].abs() < 1e-8,
        "two zero eigenvalues: {ev:?}"
    );
    // The unit sphere's first non-zero eigenvalue is 2 (l = 1), and each component has it.
    assert!(ev[2] > 1.0, "{ev:?}");
    assert!((ev[2] - ev[3]).abs() < 0.2 * ev[2], "{ev:?}");
    accepted(
        "obj two components",
        "obj",
        &bytes,
        "dropped 1 of 2 components",
        false,
    );
}

#[test]
fn fewer_vertices_than_k_plus_one() {
    let tet = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n";
    let line = rejected("tetrahedron with k = 12", "obj", tet, &["has 4"]);
    assert!(line.contains("--k 12"), "{line}");
}

#[test]
fn random_binary_garbage() {
    for (i, ext) in ["obj", "off", "ply"].iter().enumerate() {
        for (j, len) in [1usize, 17, 4096].iter().enumerate() {
            let bytes = garbage(*len, (i * 10 + j) as u64);
            rejected(&format!("{len} random bytes as .{ext}"), ext, &bytes, &[]);
        }
    }
    // Plausible magic followed by garbage.
    let mut ply = b"ply\nformat binary_little_endian 1.0\n".to_vec();
    ply.extend(garbage(2000, 7));
    rejected("ply magic then garbage", "ply", &ply, &[]);
    let mut off = b"OFF\n".to_vec();
    off.extend(garbage(2000, 8));
    rejected("off keyword then garbage", "off", &off, &[]);
}

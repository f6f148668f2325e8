//! Mesh file formats and the dispatch to their readers (`parse_mesh`, `read_mesh`).
use super::error::{flag_cut_last_line, MeshError};
use super::Mesh;
use std::fmt;
use std::path::Path;

/// A supported mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Wavefront OBJ (text).
    Obj,
    /// Object File Format (text).
    Off,
    /// Stanford PLY (ascii, binary little endian or binary big endian).
    Ply,
    /// STL (binary or ascii): a triangle soup, three vertex copies per facet.
    Stl,
    /// Point cloud text, one `x y z ...` point per line (`.xyz`, `.pts`, `.txt`).
    Xyz,
    /// PCL's Point Cloud Data (ascii or binary).
    Pcd,
}

impl MeshFormat {
    /// The format named by a path's extension (`obj`, `off`, `ply`, `stl`, `xyz`, `pts`,
    /// `txt`, `pcd`, compared case-insensitively); `None` for any other or a missing
    /// extension.
    pub fn from_path(path: &Path) -> Option<MeshFormat> {
        let ext = path.extension()?.to_str()?;
        let formats = [
            ("obj", MeshFormat::Obj),
            ("off", MeshFormat::Off),
            ("ply", MeshFormat::Ply),
            ("stl", MeshFormat::Stl),
            ("xyz", MeshFormat::Xyz),
            ("pts", MeshFormat::Xyz),
            ("txt", MeshFormat::Xyz),
            ("pcd", MeshFormat::Pcd),
        ];
        formats
            .into_iter()
            .find(|(name, _)| ext.eq_ignore_ascii_case(name))
            .map(|(_, format)| format)
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Off => "off",
            MeshFormat::Ply => "ply",
            MeshFormat::Stl => "stl",
            MeshFormat::Xyz => "xyz",
            MeshFormat::Pcd => "pcd",
        })
    }
}

/// Parses a mesh from the bytes of a file in `format`. Pure (no I/O) and total: any byte input
/// gives `Ok` or a typed error, never a panic, and allocation is bounded by the input length
/// (header counts are checked against what the bytes can hold before anything is reserved).
///
/// Polygons with more than 3 vertices are fan-triangulated `(v0, v_i, v_{i+1})`; indices in the
/// result are 0-based; coordinates are `f64`. Several OBJ objects/groups merge into one mesh
/// with the file's vertex order kept. STL gives the raw soup (facet `i` is the face
/// `[3i, 3i+1, 3i+2]`, three vertex copies per facet); welding is `mesh::weld`'s job. A file
/// with vertices and no faces (OBJ without `f` lines, OFF or PLY with a face count of 0, every
/// XYZ and PCD file) is a point cloud: `Ok` with empty `faces`; one with no vertices is
/// [`MeshError::NoVertices`] (STL, which cannot hold points, keeps [`MeshError::NoFaces`]).
/// No repairs are done here (see `mesh::repair`, `mesh::clean`).
pub fn parse_mesh(bytes: &[u8], format: MeshFormat) -> Result<Mesh, MeshError> {
    match format {
        MeshFormat::Obj => super::obj::parse_obj(bytes),
        MeshFormat::Off => super::off::parse_off(bytes),
        MeshFormat::Ply => super::ply::parse_ply(bytes),
        MeshFormat::Stl => super::stl::parse_stl(bytes),
        MeshFormat::Xyz => super::xyz::parse_xyz(bytes),
        MeshFormat::Pcd => super::pcd::parse_pcd(bytes),
    }
    .map_err(|e| flag_cut_last_line(bytes, e))
}

/// Reads the file at `path` and parses it with the format its extension names
/// (see [`MeshFormat::from_path`]); an unknown extension or an I/O failure is a `MeshError`.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshError> {
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        MeshError::UnknownExtension(
            path.extension()
                .map(|e| e.to_string_lossy().into_owned())
                .unwrap_or_default(),
        )
    })?;
    let bytes = std::fs::read(path)?;
    parse_mesh(&bytes, format)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::repair::{connected_components, non_manifold_edges, repair};
    use crate::mesh::write::{
        write_obj, write_off, write_pcd_ascii, write_pcd_binary, write_ply_ascii, write_ply_binary,
        write_xyz,
    };
    use proptest::prelude::*;

    type Writer = fn(&Mesh, &mut Vec<u8>) -> std::io::Result<()>;

    /// Every writer with the format that reads it back.
    fn writers() -> [(&'static str, MeshFormat, Writer); 4] {
        [
            ("obj", MeshFormat::Obj, |m, w| write_obj(m, w)),
            ("off", MeshFormat::Off, |m, w| write_off(m, w)),
            ("ply ascii", MeshFormat::Ply, |m, w| write_ply_ascii(m, w)),
            ("ply binary", MeshFormat::Ply, |m, w| write_ply_binary(m, w)),
        ]
    }

    /// Every writer that can hold a point cloud (the mesh writers with no faces, too).
    fn cloud_writers() -> [(&'static str, MeshFormat, Writer); 7] {
        let [obj, off, ply_ascii, ply_binary] = writers();
        [
            obj,
            off,
            ply_ascii,
            ply_binary,
            ("xyz", MeshFormat::Xyz, |m, w| write_xyz(m, w)),
            ("pcd ascii", MeshFormat::Pcd, |m, w| write_pcd_ascii(m, w)),
            ("pcd binary", MeshFormat::Pcd, |m, w| write_pcd_binary(m, w)),
        ]
    }

    fn bits(m: &Mesh) -> Vec<u64> {
        m.vertices.iter().flatten().map(|c| c.to_bits()).collect()
    }

    fn awkward_mesh() -> Mesh {
        Mesh {
            vertices: vec![
                [0.1, 1.0 / 3.0, -2.0 / 7.0],
                [1e-300, -1e300, f64::MIN_POSITIVE],
                [5e-324, 123_456_789.123_456_79, -0.0],
                [f64::MAX, f64::MIN, 1.0],
                [std::f64::consts::PI, std::f64::consts::E, 1e-7],
            ],
            faces: vec![[0, 1, 2], [2, 3, 4], [4, 3, 0], [1, 4, 0]],
        }
    }

    #[test]
    fn round_trips_are_bit_exact() {
        let mesh = awkward_mesh();
        for (name, format, write) in writers() {
            let mut bytes = Vec::new();
            write(&mesh, &mut bytes).unwrap();
            let back = parse_mesh(&bytes, format).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(back, mesh, "{name}");
            assert_eq!(
                bits(&back),
                bits(&mesh),
                "{name}: -0.0 and subnormals keep their bits"
            );
        }
    }

    #[test]
    fn cloud_round_trips_are_bit_exact() {
        let cloud = Mesh {
            faces: vec![],
            ..awkward_mesh()
        };
        for (name, format, write) in cloud_writers() {
            let mut bytes = Vec::new();
            write(&cloud, &mut bytes).unwrap();
            let back = parse_mesh(&bytes, format).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(bits(&back), bits(&cloud), "{name}");
            assert!(back.faces.is_empty(), "{name}");
        }
        // The point writers drop faces.
        let mut bytes = Vec::new();
        write_xyz(&awkward_mesh(), &mut bytes).unwrap();
        assert_eq!(parse_mesh(&bytes, MeshFormat::Xyz).unwrap(), cloud);
    }

    #[test]
    fn quad_is_fan_triangulated_in_every_format() {
        let texts: [(&[u8], MeshFormat); 3] = [
            (
                b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
                MeshFormat::Obj,
            ),
            (
                b"OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
                MeshFormat::Off,
            ),
            (
                b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
                  property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                  end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
                MeshFormat::Ply,
            ),
        ];
        for (bytes, format) in texts {
            let m = parse_mesh(bytes, format).unwrap();
            assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]], "{format}");
            assert_eq!(m.vertices[3], [0.0, 1.0, 0.0], "{format}");
        }
    }

    #[test]
    fn format_from_path() {
        assert_eq!(
            MeshFormat::from_path(Path::new("a/b.obj")),
            Some(MeshFormat::Obj)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("B.OFF")),
            Some(MeshFormat::Off)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("c.Ply")),
            Some(MeshFormat::Ply)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("c.StL")),
            Some(MeshFormat::Stl)
        );
        for (path, format) in [
            ("scan.xyz", MeshFormat::Xyz),
            ("scan.PTS", MeshFormat::Xyz),
            ("scan.Txt", MeshFormat::Xyz),
            ("kinect.pcd", MeshFormat::Pcd),
            ("KINECT.PCD", MeshFormat::Pcd),
        ] {
            assert_eq!(
                MeshFormat::from_path(Path::new(path)),
                Some(format),
                "{path}"
            );
        }
        assert_eq!(MeshFormat::Xyz.to_string(), "xyz");
        assert_eq!(MeshFormat::Pcd.to_string(), "pcd");
        assert_eq!(MeshFormat::from_path(Path::new("c.stp")), None);
        assert_eq!(MeshFormat::from_path(Path::new("obj")), None);
    }

    #[test]
    fn read_mesh_dispatches_and_reports_io_errors() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = awkward_mesh();
        for (i, (name, _, write)) in writers().into_iter().enumerate() {
            let ext = ["OBJ", "off", "ply", "PLY"][i];
            let path = dir.path().join(format!("m{i}.{ext}"));
            let mut bytes = Vec::new();
            write(&mesh, &mut bytes).unwrap();
            std::fs::write(&path, bytes).unwrap();
            assert_eq!(read_mesh(&path).unwrap(), mesh, "{name}");
        }
        let stl = dir.path().join("m.STL");
        let tri = Mesh {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            faces: vec![[0, 1, 2]],
        };
        let mut bytes = Vec::new();
        crate::mesh::write::write_stl_binary(&tri, &mut bytes).unwrap();
        std::fs::write(&stl, bytes).unwrap();
        assert_eq!(read_mesh(&stl).unwrap(), tri);
        let cloud = Mesh {
            faces: vec![],
            ..mesh.clone()
        };
        for (ext, write) in [
            ("XYZ", write_xyz as Writer),
            ("pts", write_xyz as Writer),
            ("txt", write_xyz as Writer),
            ("pcd", write_pcd_binary as Writer),
        ] {
            let path = dir.path().join(format!("cloud.{ext}"));
            let mut bytes = Vec::new();
            write(&mesh, &mut bytes).unwrap();
            std::fs::write(&path, bytes).unwrap();
            assert_eq!(read_mesh(&path).unwrap(), cloud, "{ext}");
        }
        let step = dir.path().join("m.step");
        std::fs::write(&step, b"solid").unwrap();
        assert_eq!(
            read_mesh(&step).unwrap_err(),
            MeshError::UnknownExtension("step".into())
        );
        let missing = dir.path().join("missing.obj");
        let err = read_mesh(&missing).unwrap_err();
        assert!(matches!(err, MeshError::Io(_)), "{err}");
        assert!(
            !err.to_string().contains("missing.obj"),
            "the caller adds the path"
        );
        let empty = dir.path().join("empty.ply");
        std::fs::write(&empty, b"").unwrap();
        assert_eq!(read_mesh(&empty).unwrap_err(), MeshError::Empty);
    }

    #[test]
    fn messages_are_single_lines() {
        let bad: [(&[u8], MeshFormat); 10] = [
            (b"x y z\n1 2\n", MeshFormat::Xyz),
            (b"5\n1 2 3\n", MeshFormat::Xyz),
            (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 3\nDATA ascii\n", MeshFormat::Pcd),
            (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA binary_compressed\n", MeshFormat::Pcd),
            (b"v 0 0 0\nf 1 2 3\n", MeshFormat::Obj),
            (b"OFF\n3 1\n0 0 0\n", MeshFormat::Off),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\nx y z\n3 0 0 0\n", MeshFormat::Ply),
            (b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nend_header\n", MeshFormat::Ply),
            (b"ply\nformat ascii 2\nend_header\n", MeshFormat::Ply),
            (b"\xFF\xFE", MeshFormat::Obj),
        ];
        for (bytes, format) in bad {
            let msg = parse_mesh(bytes, format).unwrap_err().to_string();
            assert!(
                !msg.contains('\n') && !msg.contains('\t') && !msg.is_empty(),
                "{msg:?}"
            );
        }
    }

    /// The committed fuzz seeds are valid files, so the fuzzer starts inside each format.
    #[test]
    fn fuzz_seeds_parse() {
        let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds");
        let mut read = 0;
        for dir in ["obj", "off", "ply", "stl", "xyz", "pcd"] {
            for entry in std::fs::read_dir(seeds.join(dir)).unwrap() {
                let path = entry.unwrap().path();
                let mesh = read_mesh(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!mesh.vertices.is_empty());
                read += 1;
            }
        }
        assert!(read >= 17, "{read} seeds");
        let strips = read_mesh(&seeds.join("ply/tristrips.ply")).unwrap();
        assert_eq!(
            strips.faces,
            vec![[0, 1, 2], [2, 1, 3], [2, 3, 4], [4, 3, 5]]
        );
        let organised = read_mesh(&seeds.join("pcd/binary_normals_organised.pcd")).unwrap();
        assert_eq!(organised.vertices.len(), 3, "the NaN point is dropped");
    }

    /// What the checks downstream see for a cloud: no panic, and the repairs refuse it.
    #[test]
    fn clouds_pass_through_the_checks_without_panic() {
        let cloud = parse_mesh(b"0 0 0\n1 0 0\n0 1 0\n", MeshFormat::Xyz).unwrap();
        assert_eq!(connected_components(&cloud), 0, "components are of faces");
        assert_eq!(non_manifold_edges(&cloud), 0);
        assert_eq!(
            repair(cloud.clone()).unwrap_err(),
            MeshError::NoFacesAfterRepair
        );
        let params = crate::mesh::clean::CleanParams::default();
        assert_eq!(
            crate::mesh::clean::clean(cloud, &params).unwrap_err(),
            MeshError::NoFacesAfterRepair
        );
    }

    /// The bundled dataset's first mesh: 5002 vertices, 10000 triangles, closed and clean.
    #[test]
    fn humans_mesh_reads_clean() {
        let candidates = [
            std::path::PathBuf::from("/work/shared/data/humans/0000.obj"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("shared/data/humans/0000.obj"),
        ];
        let Some(path) = candidates.iter().find(|p| p.exists()) else {
            println!("skipped: humans/0000.obj not found in {candidates:?}");
            return;
        };
        let mesh = read_mesh(path).unwrap();
        assert_eq!((mesh.vertices.len(), mesh.faces.len()), (5002, 10000));
        assert_eq!(connected_components(&mesh), 1);
        assert_eq!(non_manifold_edges(&mesh), 0);
        let (repaired, report) = repair(mesh.clone()).unwrap();
        assert!(report.is_empty(), "{report}");
        assert_eq!(repaired, mesh);
    }

    fn arb_mesh() -> impl Strategy<Value = Mesh> {
        let coord = prop_oneof![
            -1e3f64..1e3,
            any::<f64>().prop_filter("finite", |c| c.is_finite()),
        ];
        (1usize..12).prop_flat_map(move |n| {
            let vertices =
                proptest::collection::vec([coord.clone(), coord.clone(), coord.clone()], n);
            let faces = proptest::collection::vec([0..n as u32, 0..n as u32, 0..n as u32], 1..20);
            (vertices, faces).prop_map(|(vertices, faces)| Mesh { vertices, faces })
        })
    }

    /// Valid files of each format, to mutate: meshes, clouds, PLY triangle strips, and PCD
    /// records with more fields than x y z.
    fn seeds() -> Vec<(Vec<u8>, MeshFormat)> {
        let cloud = Mesh {
            faces: vec![],
            ..awkward_mesh()
        };
        let mesh_files = writers().map(|w| (awkward_mesh(), w));
        let cloud_files = cloud_writers().map(|w| (cloud.clone(), w));
        let mut seeds: Vec<(Vec<u8>, MeshFormat)> = mesh_files
            .into_iter()
            .chain(cloud_files)
            .map(|(mesh, (_, format, write))| {
                let mut bytes = Vec::new();
                write(&mesh, &mut bytes).unwrap();
                (bytes, format)
            })
            .collect();
        seeds.push((
            b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
              property float z\nproperty uchar red\nelement tristrips 1\n\
              property list int int vertex_indices\nend_header\n0 0 0 1\n1 0 0 2\n0 1 0 3\n\
              1 1 0 4\n7 0 1 2 2 3 -1 1\n"
                .to_vec(),
            MeshFormat::Ply,
        ));
        seeds.push((
            b"# scan\nx,y,z,r,g,b\n0,0,0,1,2,3\n1.5,-2,3e5,4,5,6\n".to_vec(),
            MeshFormat::Xyz,
        ));
        seeds.push((b"2\n0 0 0 9\n1 2 3 9\n".to_vec(), MeshFormat::Xyz));
        let mut pcd = b"VERSION .7\nFIELDS x y z rgb _\nSIZE 4 4 8 4 1\nTYPE F F F U I\n\
            COUNT 1 1 1 1 2\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
            .to_vec();
        for p in [[0.0f64, 1.0, 2.0], [f64::NAN, -1.0, 0.5]] {
            pcd.extend((p[0] as f32).to_le_bytes());
            pcd.extend((p[1] as f32).to_le_bytes());
            pcd.extend(p[2].to_le_bytes());
            pcd.extend([1, 2, 3, 4, 5, 6]);
        }
        seeds.push((pcd, MeshFormat::Pcd));
        seeds.push((
            b"FIELDS x y z normal_x\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 2\nHEIGHT 1\n\
              POINTS 2\nDATA ascii\n0 0 0 1\nnan nan nan 0\n"
                .to_vec(),
            MeshFormat::Pcd,
        ));
        seeds
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn random_meshes_round_trip(mesh in arb_mesh()) {
            for (name, format, write) in writers() {
                let mut bytes = Vec::new();
                write(&mesh, &mut bytes).unwrap();
                prop_assert_eq!(&parse_mesh(&bytes, format).unwrap(), &mesh, "{}", name);
            }
        }

        #[test]
        fn random_clouds_round_trip(mesh in arb_mesh()) {
            let cloud = Mesh { faces: vec![], ..mesh };
            for (name, format, write) in cloud_writers() {
                let mut bytes = Vec::new();
                write(&cloud, &mut bytes).unwrap();
                let back = parse_mesh(&bytes, format).unwrap();
                prop_assert_eq!(bits(&back), bits(&cloud), "{}", name);
                prop_assert!(back.faces.is_empty());
            }
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            for format in [
                MeshFormat::Obj,
                MeshFormat::Off,
                MeshFormat::Ply,
                MeshFormat::Stl,
                MeshFormat::Xyz,
                MeshFormat::Pcd,
            ] {
                let _ = parse_mesh(&bytes, format);
            }
            for data in ["ascii", "binary"] {
                let mut b = format!(
                    "VERSION 0.7\nFIELDS x _ y z rgb\nSIZE 4 1 8 2 4\nTYPE F U F I U\n\
                     COUNT 1 3 1 1 1\nWIDTH 4\nHEIGHT 2\nPOINTS 8\nDATA {data}\n"
                )
                .into_bytes();
                b.extend(&bytes);
                let _ = parse_mesh(&b, MeshFormat::Pcd);
            }
            let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n\
                property float y\nproperty float z\nelement tristrips 1\n\
                property list int int vertex_indices\nend_header\n".to_vec();
            b.extend(&bytes);
            let _ = parse_mesh(&b, MeshFormat::Ply);
            // With a valid header in front, the payload parsers see the random bytes.
            for head in [&b"OFF\n"[..], b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n", b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list int uint vertex_index\nend_header\n"] {
                let mut b = head.to_vec();
                b.extend(&bytes);
                let format = if head.starts_with(b"OFF") { MeshFormat::Off } else { MeshFormat::Ply };
                let _ = parse_mesh(&b, format);
            }
        }

        #[test]
        fn mutated_valid_files_never_panic(
            which in 0usize..16,
            edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
        ) {
            let mut seeds = seeds();
            let (mut bytes, format) = seeds.swap_remove(which % seeds.len());
            for (at, byte, op) in edits {
                let i = at.index(bytes.len() + 1);
                match op {
                    0 if i < bytes.len() => bytes[i] = byte,
                    1 => bytes.insert(i, byte),
                    _ if i < bytes.len() => { bytes.remove(i); }
                    _ => {}
                }
            }
            if let Ok(m) = parse_mesh(&bytes, format) {
                // Whatever parses is a well-formed mesh or point cloud.
                prop_assert!(!m.vertices.is_empty());
                prop_assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
                prop_assert!(m.faces.iter().flatten().all(|&k| (k as usize) < m.vertices.len()));
            }
        }
    }
}

#![no_main]
//! The xyz point cloud parser (and the mesh checks on whatever it accepts) on arbitrary bytes.
use libfuzzer_sys::fuzz_target;
mod mesh_check;

fuzz_target!(|data: &[u8]| mesh_check::check(data, csd::mesh::MeshFormat::Xyz));

#![no_main]
//! The stl parser (binary and ascii; repair and clean on whatever it accepts) on arbitrary
//! bytes.
use libfuzzer_sys::fuzz_target;
mod mesh_check;

fuzz_target!(|data: &[u8]| mesh_check::check(data, csd::mesh::MeshFormat::Stl));

//! Procedural datasets: generated shapes with known structure, for the demo, tests and
//! scale benchmarks. Nothing here reads user files; everything is seeded and
//! bit-identical on every machine.
//!
//! - [`demo`]: articulated humanoids (classes = bodies, instances = poses), the built-in
//!   retrieval benchmark, meshed from [`sdf`] round cones by [`isosurface`].
//! - [`blob`]: cheap bumped icospheres for throughput and memory tests.
//! - [`primitives`]: icosphere, grid, translation and disjoint union: meshes with known
//!   spectra for the numeric tests.
pub mod blob;
pub mod demo;
mod isosurface;
pub mod primitives;
mod random;
pub mod scan;
pub(crate) mod sdf;

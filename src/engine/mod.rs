//! The engine: pipeline configuration, the content-addressed store, the salsa queries that
//! make up the dataflow, and the build driver. The engine does no numerics itself: it calls
//! the numeric layers and stores what they return.
mod artifacts;
pub mod build;
pub mod config;
pub mod dataset;
mod dataset_stages;
mod db;
mod gc;
pub mod import;
mod inputs;
pub mod key;
pub mod log;
pub mod queries;
pub mod query;
pub mod query_index;
mod shape_stages;
pub mod slurm;
pub mod spectrum;
pub mod store;
pub mod summary;
mod thumbnails;
mod validate;
pub mod version;

pub use build::{BuildError, BuildOptions, Engine};
pub use config::{load, LoadedPipeline, Pipeline};
pub use key::Key;
pub use summary::Summary;

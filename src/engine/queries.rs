//! The dataflow: the stages, their keys and the salsa queries of the dataset stages.
//!
//! Every artifact is named by a content [`Key`] derived from the stage name, its algorithm
//! version, its canonical parameters and its input keys, so it is known before any work.
//! Per-shape keys are plain functions of the inputs ([`shape_keys`]); [`ensure_shape`] makes
//! sure one shape's artifacts exist in the [`Store`], computing only the absent ones, and
//! keeps nothing of the shape in memory afterwards. Dataset stages are tracked functions
//! returning keys (the descriptor matrix, [`view_matrix`], is the one memoised value): salsa
//! gives in-process dependency tracking and early cutoff (a parameter change re-runs only the
//! queries that read it; an unchanged key stops propagation); the store gives persistence.
//!
//! `load_*` functions fetch a stage's value (verified by its content hash) and recompute it
//! when the stored file is missing or corrupt.
//!
//! The stages live in [`super::db`] (database, inputs, store access), [`super::artifacts`],
//! [`super::shape_stages`], [`super::dataset_stages`] and [`super::version`]; this module is
//! their one public face.
pub use super::artifacts::*;
pub use super::dataset_stages::*;
pub use super::db::*;
pub use super::shape_stages::*;
pub use super::version;

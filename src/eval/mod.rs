//! eval layer.

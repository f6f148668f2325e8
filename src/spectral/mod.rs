//! spectral layer.

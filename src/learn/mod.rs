//! learn layer.

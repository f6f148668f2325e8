//! descriptors layer.

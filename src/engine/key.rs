//! Content keys: every artifact is named by the blake3 hash of what determines it.
use serde::{Deserialize, Serialize};
use std::fmt;

/// A 32-byte blake3 content key.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Key(pub [u8; 32]);

impl Key {
    /// Key of an artifact: blake3 over (stage name, algorithm version, canonical parameters,
    /// input keys in order). Each part is length-prefixed so that no two different tuples
    /// encode to the same byte string.
    pub fn derive<P: Serialize>(stage: &str, version: u32, params: &P, inputs: &[Key]) -> Key {
        let mut h = blake3::Hasher::new();
        let mut part = |bytes: &[u8]| {
            h.update(&(bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        };
        part(b"csd-artifact-v1");
        part(stage.as_bytes());
        part(&version.to_le_bytes());
        part(canonical_json(params).as_bytes());
        part(&(inputs.len() as u64).to_le_bytes());
        for k in inputs {
            part(&k.0);
        }
        Key(*h.finalize().as_bytes())
    }

    /// Key of raw input bytes (a mesh file, a label file): the hash of the content only,
    /// never of the path or the modification time.
    pub fn of_bytes(bytes: &[u8]) -> Key {
        Key(*blake3::hash(bytes).as_bytes())
    }

    pub fn hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    pub fn from_hex(s: &str) -> Option<Key> {
        if s.len() != 64 || !s.is_ascii() {
            return None;
        }
        let mut out = [0u8; 32];
        for (i, o) in out.iter_mut().enumerate() {
            *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Key(out))
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", &self.hex()[..12])
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

/// Canonical encoding of parameters: serde_json of the value, with object keys sorted
/// (serde_json's default map is a BTreeMap) and floats in shortest round-trip form, so equal
/// parameters always hash equally regardless of how they were written in the TOML.
pub fn canonical_json<P: Serialize>(params: &P) -> String {
    match serde_json::to_value(params) {
        Ok(v) => v.to_string(),
        // Parameters are plain structs of numbers and strings; serialisation cannot fail.
        Err(e) => format!("unserialisable:{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derive_depends_on_every_part() {
        let a = Key::of_bytes(b"a");
        let b = Key::of_bytes(b"b");
        let base = Key::derive("wks", 1, &(100, 6.0), &[a]);
        assert_eq!(base, Key::derive("wks", 1, &(100, 6.0), &[a]));
        assert_ne!(base, Key::derive("sihks", 1, &(100, 6.0), &[a]));
        assert_ne!(base, Key::derive("wks", 2, &(100, 6.0), &[a]));
        assert_ne!(base, Key::derive("wks", 1, &(100, 4.5), &[a]));
        assert_ne!(base, Key::derive("wks", 1, &(100, 6.0), &[b]));
        assert_ne!(base, Key::derive("wks", 1, &(100, 6.0), &[a, b]));
    }

    #[test]
    fn hex_round_trip() {
        let k = Key::of_bytes(b"mesh");
        assert_eq!(Key::from_hex(&k.hex()), Some(k));
        assert_eq!(Key::from_hex("zz"), None);
    }

    #[test]
    fn canonical_json_sorts_keys() {
        #[derive(Serialize)]
        struct A {
            b: f64,
            a: u32,
        }
        assert_eq!(canonical_json(&A { b: 6.0, a: 1 }), r#"{"a":1,"b":6.0}"#);
    }
}

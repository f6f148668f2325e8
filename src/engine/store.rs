//! The on-disk content-addressed artifact store.
//!
//! Layout: `ROOT/STAGE/XX/KEYHEX.bin`, XX the first two hex digits of the key. A file is
//! `magic "CSDA" | format u32 | key [32] | blake3(payload) [32] | payload length u64 | payload`,
//! payload = bincode (standard config) of the artifact. Files are written to a temporary file
//! in the destination folder and renamed into place, so a reader sees a complete file or none;
//! every load re-hashes the payload, so a truncated or corrupted file is detected (and the
//! caller recomputes it) instead of being decoded. Any number of processes may write the same
//! key at once: the content is the same and the last rename wins. No lock is ever held.
use super::key::Key;
use serde::{de::DeserializeOwned, Serialize};
use std::any::Any;
use std::collections::VecDeque;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const MAGIC: &[u8; 4] = b"CSDA";
const FORMAT: u32 = 1;
const HEADER: usize = 4 + 4 + 32 + 32 + 8;
/// Decoded artifacts kept in memory for the next stage of the same shape; bounded so memory
/// does not grow with the dataset.
const RECENT_CAPACITY: usize = 24;

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error(
        "cache folder {path}: {source}; pass --cache DIR (or set CSD_CACHE) to use another folder"
    )]
    Unusable { path: PathBuf, source: io::Error },
    #[error("cannot write cache artifact {path}: {source}")]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot read cache artifact {path}: {source}")]
    Read { path: PathBuf, source: io::Error },
    #[error("cache: {path} is corrupt ({why})")]
    Corrupt { path: PathBuf, why: String },
    #[error("cache: cannot encode artifact: {0}")]
    Encode(String),
}

type Recent = VecDeque<(String, Key, Arc<dyn Any + Send + Sync>)>;

/// Handle to a cache folder. Cheap to share across threads.
pub struct Store {
    root: PathBuf,
    recent: Mutex<Recent>,
}

/// One artifact found by [`Store::list`].
#[derive(Debug, Clone)]
pub struct Entry {
    pub stage: String,
    pub key: Option<Key>,
    pub path: PathBuf,
    pub bytes: u64,
    /// A leftover temporary file of an interrupted write (never read, removed by gc).
    pub temporary: bool,
}

impl Store {
    /// Opens (creating if needed) the cache folder and checks that it is writable.
    pub fn open(root: &Path) -> Result<Store, StoreError> {
        let unusable = |source| StoreError::Unusable {
            path: root.to_path_buf(),
            source,
        };
        fs::create_dir_all(root).map_err(unusable)?;
        let probe = tempfile::Builder::new()
            .prefix(".tmp-probe-")
            .tempfile_in(root);
        probe.map_err(unusable)?;
        Ok(Store {
            root: root.to_path_buf(),
            recent: Mutex::new(VecDeque::new()),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn path_of(&self, stage: &str, key: &Key) -> PathBuf {
        let hex = key.hex();
        self.root
            .join(stage)
            .join(&hex[..2])
            .join(format!("{hex}.bin"))
    }

    /// Whether a complete file for the artifact exists (not verified: loads verify).
    pub fn contains(&self, stage: &str, key: &Key) -> bool {
        self.path_of(stage, key).is_file()
    }

    /// Encodes and stores an artifact atomically; returns the bytes written.
    pub fn put<T: Serialize>(&self, stage: &str, key: &Key, value: &T) -> Result<u64, StoreError> {
        let payload = bincode::serde::encode_to_vec(value, bincode::config::standard())
            .map_err(|e| StoreError::Encode(e.to_string()))?;
        let path = self.path_of(stage, key);
        let werr = |source| StoreError::Write {
            path: path.clone(),
            source,
        };
        let dir = path.parent().unwrap_or(&self.root);
        fs::create_dir_all(dir).map_err(werr)?;
        let mut tmp = crate::atomic_file::temp_file_in(dir, ".tmp-").map_err(werr)?;
        let mut header = Vec::with_capacity(HEADER);
        header.extend_from_slice(MAGIC);
        header.extend_from_slice(&FORMAT.to_le_bytes());
        header.extend_from_slice(&key.0);
        header.extend_from_slice(blake3::hash(&payload).as_bytes());
        header.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        tmp.write_all(&header).map_err(werr)?;
        tmp.write_all(&payload).map_err(werr)?;
        tmp.flush().map_err(werr)?;
        // On error the temporary file is deleted when `tmp` drops: no partial artifact.
        tmp.persist(&path).map_err(|e| werr(e.error))?;
        Ok((HEADER + payload.len()) as u64)
    }

    /// Reads and verifies an artifact's payload. `Ok(None)` when absent.
    pub fn get_bytes(&self, stage: &str, key: &Key) -> Result<Option<Vec<u8>>, StoreError> {
        let path = self.path_of(stage, key);
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            // A missing file, or a missing folder on its path (something else in its place, which
            // the write then reports), means the artifact is absent.
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::NotFound | io::ErrorKind::NotADirectory
                ) =>
            {
                return Ok(None)
            }
            Err(source) => return Err(StoreError::Read { path, source }),
        };
        check_file(&bytes, Some(key)).map_err(|why| StoreError::Corrupt { path, why })?;
        Ok(Some(bytes[HEADER..].to_vec()))
    }

    /// Loads, verifies and decodes an artifact. `Ok(None)` when absent; `Err(Corrupt)` when
    /// the file fails its content hash or does not decode as `T`.
    pub fn get<T>(&self, stage: &str, key: &Key) -> Result<Option<Arc<T>>, StoreError>
    where
        T: DeserializeOwned + Send + Sync + 'static,
    {
        if let Some(v) = self.recent_get::<T>(stage, key) {
            return Ok(Some(v));
        }
        let Some(payload) = self.get_bytes(stage, key)? else {
            return Ok(None);
        };
        let (value, used): (T, usize) =
            bincode::serde::decode_from_slice(&payload, bincode::config::standard()).map_err(
                |e| StoreError::Corrupt {
                    path: self.path_of(stage, key),
                    why: e.to_string(),
                },
            )?;
        if used != payload.len() {
            let why = format!("{} trailing bytes after the artifact", payload.len() - used);
            return Err(StoreError::Corrupt {
                path: self.path_of(stage, key),
                why,
            });
        }
        let value = Arc::new(value);
        self.remember(stage, key, value.clone());
        Ok(Some(value))
    }

    /// Keeps a decoded artifact in the small in-memory cache of recent artifacts.
    pub fn remember<T: Send + Sync + 'static>(&self, stage: &str, key: &Key, value: Arc<T>) {
        let Ok(mut recent) = self.recent.lock() else {
            return;
        };
        if recent.iter().any(|(s, k, _)| s == stage && k == key) {
            return;
        }
        if recent.len() >= RECENT_CAPACITY {
            recent.pop_front();
        }
        recent.push_back((stage.to_string(), *key, value));
    }

    fn recent_get<T: Send + Sync + 'static>(&self, stage: &str, key: &Key) -> Option<Arc<T>> {
        let recent = self.recent.lock().ok()?;
        let (_, _, v) = recent.iter().find(|(s, k, _)| s == stage && k == key)?;
        v.clone().downcast::<T>().ok()
    }

    /// Removes an artifact (used after a corrupt one was found, before recomputing it).
    pub fn remove(&self, stage: &str, key: &Key) {
        if let Ok(mut recent) = self.recent.lock() {
            recent.retain(|(s, k, _)| !(s == stage && k == key));
        }
        let _ = fs::remove_file(self.path_of(stage, key));
    }

    /// Every file of the store, sorted by stage then path.
    pub fn list(&self) -> io::Result<Vec<Entry>> {
        let mut out = Vec::new();
        let Ok(stages) = fs::read_dir(&self.root) else {
            return Ok(out);
        };
        for stage in stages {
            let stage = stage?;
            if !stage.file_type()?.is_dir() {
                continue;
            }
            let name = stage.file_name().to_string_lossy().to_string();
            for sub in fs::read_dir(stage.path())? {
                let sub = sub?;
                if !sub.file_type()?.is_dir() {
                    continue;
                }
                for f in fs::read_dir(sub.path())? {
                    let f = f?;
                    let fname = f.file_name().to_string_lossy().to_string();
                    let temporary = fname.starts_with(".tmp-");
                    let key = fname.strip_suffix(".bin").and_then(Key::from_hex);
                    let bytes = f.metadata().map(|m| m.len()).unwrap_or(0);
                    out.push(Entry {
                        stage: name.clone(),
                        key,
                        path: f.path(),
                        bytes,
                        temporary,
                    });
                }
            }
        }
        out.sort_by(|a, b| (&a.stage, &a.path).cmp(&(&b.stage, &b.path)));
        Ok(out)
    }

    /// Checks one stored file's header and content hash.
    pub fn verify_entry(&self, entry: &Entry) -> Result<(), String> {
        let bytes = fs::read(&entry.path).map_err(|e| e.to_string())?;
        check_file(&bytes, entry.key.as_ref())
    }
}

fn check_file(bytes: &[u8], key: Option<&Key>) -> Result<(), String> {
    if bytes.len() < HEADER {
        return Err(format!(
            "truncated: {} bytes, header needs {HEADER}",
            bytes.len()
        ));
    }
    if &bytes[..4] != MAGIC {
        return Err("not a csd artifact (bad magic)".into());
    }
    let format = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if format != FORMAT {
        return Err(format!("artifact format {format}, this csd reads {FORMAT}"));
    }
    if let Some(key) = key {
        if bytes[8..40] != key.0 {
            return Err("key in the file does not match its name".into());
        }
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[72..80]);
    let len = u64::from_le_bytes(len);
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != len {
        return Err(format!(
            "truncated: payload {} of {len} bytes",
            payload.len()
        ));
    }
    if blake3::hash(payload).as_bytes()[..] != bytes[40..72] {
        return Err("content hash mismatch".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(dir.path()).unwrap();
        (dir, s)
    }

    #[test]
    fn round_trip_and_absent() {
        let (_d, s) = store();
        let k = Key::of_bytes(b"x");
        assert!(s.get::<Vec<f64>>("wks", &k).unwrap().is_none());
        s.put("wks", &k, &vec![1.0f64, 2.5]).unwrap();
        assert!(s.contains("wks", &k));
        let fresh = Store::open(s.root()).unwrap();
        assert_eq!(
            *fresh.get::<Vec<f64>>("wks", &k).unwrap().unwrap(),
            vec![1.0, 2.5]
        );
    }

    #[test]
    fn corruption_and_truncation_are_detected() {
        let (_d, s) = store();
        let k = Key::of_bytes(b"y");
        s.put("eigen", &k, &vec![7u32; 100]).unwrap();
        let p = s.path_of("eigen", &k);
        let mut bytes = fs::read(&p).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        fs::write(&p, &bytes).unwrap();
        let fresh = Store::open(s.root()).unwrap();
        assert!(matches!(
            fresh.get::<Vec<u32>>("eigen", &k),
            Err(StoreError::Corrupt { .. })
        ));
        fs::write(&p, &bytes[..50]).unwrap();
        assert!(matches!(
            fresh.get::<Vec<u32>>("eigen", &k),
            Err(StoreError::Corrupt { .. })
        ));
        let entries = fresh.list().unwrap();
        assert_eq!(entries.len(), 1);
        assert!(fresh.verify_entry(&entries[0]).is_err());
    }

    #[test]
    fn unwritable_folder_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain-file");
        fs::write(&file, b"x").unwrap();
        let err = Store::open(&file.join("cache")).err().unwrap().to_string();
        assert!(err.contains("--cache"), "{err}");
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            /// What is put is what a fresh handle gets back, and the file verifies.
            #[test]
            fn round_trip(values in proptest::collection::vec(any::<f64>(), 0..200), text in ".{0,40}") {
                let (_d, s) = store();
                let k = Key::of_bytes(text.as_bytes());
                let value = (values.clone(), text.clone());
                s.put("wks", &k, &value).unwrap();
                let fresh = Store::open(s.root()).unwrap();
                let back = fresh.get::<(Vec<f64>, String)>("wks", &k).unwrap().unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&back.0), bits(&values));
                prop_assert_eq!(&back.1, &text);
                let entries = fresh.list().unwrap();
                prop_assert_eq!(entries.len(), 1);
                prop_assert!(fresh.verify_entry(&entries[0]).is_ok());
            }

            /// Any changed byte anywhere in the file, and any truncation, is detected both by
            /// a load (never a wrong value) and by verify.
            #[test]
            fn corruption_anywhere_is_detected(
                values in proptest::collection::vec(any::<u32>(), 1..100),
                at in any::<prop::sample::Index>(),
                flip in 1u8..=255,
                cut in any::<prop::sample::Index>(),
            ) {
                let (_d, s) = store();
                let k = Key::of_bytes(b"p");
                s.put("eigen", &k, &values).unwrap();
                let p = s.path_of("eigen", &k);
                let good = fs::read(&p).unwrap();
                let mut bad = good.clone();
                let i = at.index(bad.len());
                bad[i] ^= flip;
                let short = &good[..cut.index(good.len())];
                for (what, bytes) in [("flipped byte", &bad[..]), ("truncated", short)] {
                    fs::write(&p, bytes).unwrap();
                    let fresh = Store::open(s.root()).unwrap();
                    let got = fresh.get::<Vec<u32>>("eigen", &k);
                    prop_assert!(matches!(got, Err(StoreError::Corrupt { .. })), "{}: {:?}", what, got);
                    let entries = fresh.list().unwrap();
                    prop_assert!(fresh.verify_entry(&entries[0]).is_err(), "{}", what);
                }
            }
        }
    }
}

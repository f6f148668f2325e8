//! The query index: what `csd query` needs from a pipeline's last full query, so that the
//! next one need not re-read the dataset when no file changed since.
//!
//! Keys stay keys of bytes: the index records the dataset as that full query resolved it
//! (files, labels, each file's blake3 content key, the scale) and, per file it read (every
//! mesh, the labels file, the meshes folder), the size and modification time taken *before*
//! the bytes were read. A later query trusts the recorded content keys only when every one
//! of those stamps is unchanged and none was taken within [`RACY_NS`] of a modification
//! (a file rewritten inside one timestamp tick, as git's "racy clean" entries); otherwise
//! it reads and hashes the dataset as a build does. The index also names what that query
//! read (the database, the first split's model: functions of the pipeline, the stage
//! versions and the content keys, all in the index's key or checked), loaded verified.
use super::config::Pipeline;
use super::dataset::ResolvedDataset;
use super::key::Key;
use super::version;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// A file's modification window: a stamp within this of the moment it was taken is not
/// trusted (filesystems with 1–2 s timestamps).
pub const RACY_NS: i128 = 2_000_000_000;

/// Size and modification time of a file or folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileStamp {
    pub len: u64,
    /// Nanoseconds since the Unix epoch (negative before it).
    pub mtime_ns: i128,
}

impl FileStamp {
    pub fn of(path: &Path) -> std::io::Result<FileStamp> {
        let m = std::fs::metadata(path)?;
        Ok(FileStamp {
            len: m.len(),
            mtime_ns: ns_since_epoch(m.modified()?),
        })
    }
}

/// Now, in nanoseconds since the Unix epoch.
pub fn now_ns() -> i128 {
    ns_since_epoch(SystemTime::now())
}

fn ns_since_epoch(t: SystemTime) -> i128 {
    match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_nanos() as i128,
        Err(e) => -(e.duration().as_nanos() as i128),
    }
}

/// The stamps of the files a dataset was read from, taken before reading them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct DatasetStamps {
    pub files: Vec<(PathBuf, FileStamp)>,
    pub taken_ns: i128,
}

impl DatasetStamps {
    /// True when every stamp still holds and none is racy.
    pub fn still_hold(&self) -> bool {
        use rayon::prelude::*;
        self.files.par_iter().all(|(path, s)| {
            s.mtime_ns < self.taken_ns - RACY_NS && FileStamp::of(path).is_ok_and(|now| now == *s)
        })
    }
}

/// What a query needs of the dataset without reading it (stage `index`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QueryIndex {
    /// The shapes that were kept, in model-id order.
    pub dataset: ResolvedDataset,
    /// blake3 of each kept file's bytes, as `dataset.files`.
    pub contents: Vec<Key>,
    /// Which of them are point clouds (`ShapeInput::cloud`), as `dataset.files`.
    pub clouds: Vec<bool>,
    pub stamps: DatasetStamps,
    /// The dataset scale the build used ("auto" resolved).
    pub scale: f64,
    pub basis: QueryBasis,
}

/// What a query reads besides its own shape: the database's and the first split's model's
/// keys (derived from the dataset's content keys and the pipeline) and the classifier's k.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QueryBasis {
    pub database: Key,
    pub lmnn: Option<Key>,
    pub knn: usize,
}

/// The index's key: the whole resolved pipeline (a changed setting or `--set` is another
/// index) and every stage version (a binary that derives other keys is another index).
pub fn index_key(p: &Pipeline) -> Key {
    Key::derive("index", version::QUERY_INDEX, &(p, version::ALL), &[])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs::File;
    use std::time::Duration;

    fn set_mtime(path: &Path, t: SystemTime) {
        let f = File::options().write(true).open(path).unwrap();
        f.set_modified(t).unwrap();
    }

    fn stamps_of(paths: &[PathBuf]) -> DatasetStamps {
        DatasetStamps {
            files: paths
                .iter()
                .map(|p| (p.clone(), FileStamp::of(p).unwrap()))
                .collect(),
            taken_ns: now_ns(),
        }
    }

    #[test]
    fn stamps_detect_changes_and_distrust_recent_files() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.obj");
        std::fs::write(&a, "v 0 0 0\n").unwrap();
        // Just written: racy, not trusted.
        assert!(!stamps_of(std::slice::from_ref(&a)).still_hold());
        let old = SystemTime::now() - Duration::from_secs(3600);
        set_mtime(&a, old);
        let s = stamps_of(std::slice::from_ref(&a));
        assert!(s.still_hold());
        // Same size, other time.
        set_mtime(&a, old + Duration::from_secs(1));
        assert!(!s.still_hold());
        // Other size, the recorded time.
        std::fs::write(&a, "v 0 0 0\nv 1 0 0\n").unwrap();
        set_mtime(&a, old);
        assert!(!s.still_hold());
        // Gone.
        std::fs::remove_file(&a).unwrap();
        assert!(!s.still_hold());
    }
}

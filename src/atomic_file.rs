//! Atomic file writes (temporary file in the destination folder, then a rename) whose result
//! has the permissions of an ordinary file: `0o666` filtered by the process umask (0644 under
//! umask 022). `tempfile` creates its files 0600 and a rename keeps the mode, so without this
//! a shared cache or a report handed to a colleague could only be read by its writer.
use std::fs::Permissions;
use std::io::{self, Write};
use std::path::Path;
use tempfile::NamedTempFile;

/// An empty temporary file in `dir`, named `PREFIX…`, created with mode `0o666 & !umask`.
pub fn temp_file_in(dir: &Path, prefix: &str) -> io::Result<NamedTempFile> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(Permissions::from_mode(0o666));
    }
    #[cfg(not(unix))]
    let _: Option<Permissions> = None;
    b.tempfile_in(dir)
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder, which is
/// then renamed over `path`. On any error nothing is left behind and `path` is untouched.
pub fn write_atomic<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut NamedTempFile) -> io::Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = temp_file_in(dir, ".tmp-")?;
    write(&mut tmp)?;
    tmp.flush()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// The process umask as Linux reports it (`Umask:` in /proc/self/status); `None` elsewhere.
pub fn current_umask() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Umask:"))?;
    u32::from_str_radix(line["Umask:".len()..].trim(), 8).ok()
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn written_files_honour_the_umask_not_0600() {
        let Some(umask) = current_umask() else {
            eprintln!("skipped: no /proc/self/status to read the umask from");
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write_atomic(&path, |f| f.write_all(b"hello")).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"hello");
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o666 & !umask, "umask {umask:o}");
        // Replacing keeps the rule, and a failed write leaves the old file and no temporary.
        let err = write_atomic(&path, |f| {
            f.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"hello");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}

//! Atomic file output: write to a temporary file beside the target, flush it to disk, then
//! rename it over the target. Readers see either the old file or the whole new one.

use std::io::{self, Write};
use std::path::Path;

/// Check, before a command writes any of its outputs, that each can be written: a file name in
/// an existing folder, not a folder itself. A command with several outputs calls this first, so
/// that a bad later path does not leave the earlier outputs behind.
pub fn check_outputs<'a>(paths: impl IntoIterator<Item = &'a Path>) -> io::Result<()> {
    for p in paths {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let fail = |why: &str| io::Error::new(io::ErrorKind::InvalidInput, format!("{}: {why}", p.display()));
        if p.file_name().is_none() || p.is_dir() {
            return Err(fail("is not a file path"));
        }
        if !dir.is_dir() {
            return Err(fail(&format!("its folder {} does not exist", dir.display())));
        }
    }
    Ok(())
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Serialise `value` as pretty JSON (with a final newline) to `path` atomically.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> io::Result<()> {
    write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Stream into `path` atomically through `fill`.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut io::BufWriter<std::fs::File>) -> io::Result<()>,
) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    fill(f.writer())?;
    f.commit()
}

/// A file written over a long time (a live run's features) that appears at its path only when
/// complete: written to a temporary file beside it, renamed over it by [`AtomicFile::commit`].
/// Dropped without a commit (an error on the way), the temporary file is removed.
pub struct AtomicFile {
    path: std::path::PathBuf,
    tmp: std::path::PathBuf,
    w: Option<io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Start writing `path`.
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let name = path.file_name().ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, format!("{} is not a file path", path.display()))
        })?;
        let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        let file = std::fs::File::create(&tmp)?;
        Ok(AtomicFile { path: path.to_path_buf(), tmp, w: Some(io::BufWriter::new(file)) })
    }

    /// The writer (buffered; [`AtomicFile::commit`] flushes it).
    pub fn writer(&mut self) -> &mut io::BufWriter<std::fs::File> {
        self.w.as_mut().unwrap_or_else(|| unreachable!("written after its commit"))
    }

    /// Flush to disk and move into place.
    pub fn commit(mut self) -> io::Result<()> {
        let w = self.w.take().unwrap_or_else(|| unreachable!("committed twice"));
        let done = w.into_inner().map_err(|e| e.into_error()).and_then(|file| {
            file.sync_all()?;
            std::fs::rename(&self.tmp, &self.path)
        });
        if done.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        done
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.w.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_checked_before_anything_is_written() {
        let d = tempfile::tempdir().unwrap();
        let good = d.path().join("a.jsonl");
        let bad = d.path().join("missing/b.svg");
        assert!(check_outputs([good.as_path()]).is_ok());
        let e = check_outputs([good.as_path(), bad.as_path()]).unwrap_err().to_string();
        assert!(e.contains("missing") && e.contains("does not exist"), "{e}");
        assert!(check_outputs([d.path()]).is_err());
    }

    #[test]
    fn writes_and_replaces_whole_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "second");
        // A failing writer leaves the old file and no temporary behind.
        let e = write_atomic_with(&p, |_| Err(io::Error::other("boom")));
        assert!(e.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "second");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn missing_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        assert!(write_atomic(&dir.path().join("no/such/out.txt"), b"x").is_err());
    }
}

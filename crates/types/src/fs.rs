//! The project's one way to write a file on disk: a temporary sibling, fsync, rename over the
//! target, fsync of the folder. A crash leaves either the old file or the new one, never a
//! torn one. Every crate that writes a file (sessions, models, exports, reports, recordings)
//! goes through here: [`write_atomic`] for bytes in memory, [`AtomicFile`] for a file written
//! as a stream (an MCAP recording, a PNG), [`persist_dir`] for a folder built beside its
//! target. `std::fs::write` and `File::create` are refused by clippy
//! (`disallowed-methods`, clippy.toml) everywhere else.

#![allow(clippy::disallowed_methods)]

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling `write_atomic` writes before renaming: hidden, named after the target
/// and the process, so two processes writing the same file never share one.
pub fn temp_sibling(path: &Path) -> PathBuf {
    let dir = parent_or_dot(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

fn parent_or_dot(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Writes `bytes` to `path` atomically and durably. On failure the temporary file is removed
/// and `path` is as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_sibling(path);
    let written = File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|()| persist(&tmp, path));
    if written.is_err() {
        // The write's own error is the one to report; a temporary file that cannot be removed
        // either is left for the user to see, named after its target.
        std::fs::remove_file(&tmp).ok();
    }
    written
}

/// Moves a finished temporary file over `path` durably: fsync the file, rename, fsync the
/// folder (so the rename itself survives a power cut).
pub fn persist(tmp: &Path, path: &Path) -> std::io::Result<()> {
    File::open(tmp).and_then(|f| f.sync_all())?;
    std::fs::rename(tmp, path)?;
    sync_dir(parent_or_dot(path))
}

/// A folder built at `tmp` (beside `path`, its files already synced) put in place: renamed
/// over `path` (which must not exist, or be an empty folder), then the parent folder synced.
pub fn persist_dir(tmp: &Path, path: &Path) -> std::io::Result<()> {
    sync_dir(tmp)?;
    std::fs::rename(tmp, path)?;
    sync_dir(parent_or_dot(path))
}

/// A file written as a stream and put in place whole: the bytes go to a temporary sibling
/// ([`temp_sibling`]), [`AtomicFile::commit`] syncs it and renames it over the target. Dropped
/// without a commit (an error on the way), the temporary file is removed and the target is as
/// it was.
#[derive(Debug)]
pub struct AtomicFile {
    tmp: PathBuf,
    target: PathBuf,
    file: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Starts writing `path` (nothing changes there until the commit).
    pub fn create(path: &Path) -> std::io::Result<AtomicFile> {
        let tmp = temp_sibling(path);
        let file = File::create(&tmp)?;
        Ok(AtomicFile {
            tmp,
            target: path.to_path_buf(),
            file: Some(BufWriter::new(file)),
        })
    }

    fn finish(&mut self) -> std::io::Result<File> {
        let w = self
            .file
            .take()
            .ok_or_else(|| std::io::Error::other("the file was already committed"))?;
        w.into_inner().map_err(std::io::IntoInnerError::into_error)
    }

    /// Syncs the file, renames it over the target and syncs the folder: the new file, whole,
    /// survives a crash or a power cut.
    pub fn commit(mut self) -> std::io::Result<()> {
        let f = self.finish()?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&self.tmp, &self.target)?;
        sync_dir(parent_or_dot(&self.target))
    }

    /// Renames the file over the target without syncing: a reader sees the old file or the
    /// new one whole, but a power cut may lose the new one. For outputs made again from their
    /// inputs (a simulated session), where a sync per file would cost more than it keeps.
    pub fn commit_unsynced(mut self) -> std::io::Result<()> {
        drop(self.finish()?);
        std::fs::rename(&self.tmp, &self.target)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => Err(std::io::Error::other("the file was already committed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

/// Writers that seek back to fill in lengths (MCAP's summary offsets) seek in the temporary
/// file.
impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        match &mut self.file {
            Some(f) => f.seek(pos),
            None => Err(std::io::Error::other("the file was already committed")),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            std::fs::remove_file(&self.tmp).ok();
        }
    }
}

/// fsync of a folder, so that the names created or renamed in it are durable.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir).and_then(|d| d.sync_all())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() -> std::io::Result<()> {
        let dir = std::env::temp_dir().join(format!("socialteach-fs-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let path = dir.join("a.json");
        write_atomic(&path, b"old")?;
        write_atomic(&path, b"new")?;
        assert_eq!(std::fs::read(&path)?, b"new");
        let left: Vec<_> = std::fs::read_dir(&dir)?.collect::<std::io::Result<_>>()?;
        assert_eq!(left.len(), 1, "only the target is left: {left:?}");
        std::fs::remove_dir_all(&dir)
    }

    #[test]
    fn a_streamed_file_appears_whole_at_its_commit_and_not_at_all_without() -> std::io::Result<()> {
        let dir =
            std::env::temp_dir().join(format!("socialteach-fs-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let path = dir.join("bag.mcap");
        write_atomic(&path, b"old")?;
        let mut f = AtomicFile::create(&path)?;
        f.write_all(b"new ")?;
        f.write_all(b"bytes")?;
        assert_eq!(
            std::fs::read(&path)?,
            b"old",
            "nothing changes before the commit"
        );
        f.commit()?;
        assert_eq!(std::fs::read(&path)?, b"new bytes");
        // Dropped on an error: the target is kept, the temporary gone.
        let mut g = AtomicFile::create(&path)?;
        g.write_all(b"half")?;
        drop(g);
        assert_eq!(std::fs::read(&path)?, b"new bytes");
        let mut h = AtomicFile::create(&dir.join("fast.png"))?;
        h.write_all(b"png")?;
        h.commit_unsynced()?;
        assert_eq!(std::fs::read(dir.join("fast.png"))?, b"png");
        let left: Vec<_> = std::fs::read_dir(&dir)?.collect::<std::io::Result<_>>()?;
        assert_eq!(left.len(), 2, "only the targets are left: {left:?}");
        // A folder built beside its target.
        let tmp = dir.join(".session.partial");
        std::fs::create_dir_all(&tmp)?;
        write_atomic(&tmp.join("manifest.json"), b"{}")?;
        persist_dir(&tmp, &dir.join("session"))?;
        assert_eq!(std::fs::read(dir.join("session/manifest.json"))?, b"{}");
        assert!(!tmp.exists());
        std::fs::remove_dir_all(&dir)
    }

    #[test]
    fn a_failed_write_leaves_the_target_as_it_was() -> std::io::Result<()> {
        let dir = std::env::temp_dir().join(format!("socialteach-fs-fail-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let path = dir.join("model.json");
        write_atomic(&path, b"kept")?;
        // A target that is a folder cannot be renamed over: the write fails, nothing changes.
        let blocked = dir.join("blocked");
        std::fs::create_dir_all(blocked.join("inside"))?;
        assert!(write_atomic(&blocked, b"x").is_err());
        assert_eq!(std::fs::read(&path)?, b"kept");
        assert!(!temp_sibling(&blocked).exists());
        std::fs::remove_dir_all(&dir)
    }
}

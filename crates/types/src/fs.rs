//! The project's one way to replace a file on disk: a temporary sibling, fsync, rename over the
//! target, fsync of the folder. A crash leaves either the old file or the new one, never a
//! torn one. Every crate that writes a file a user keeps (sessions, models, exports, reports)
//! goes through here.

use std::fs::File;
use std::io::Write as _;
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

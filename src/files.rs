//! Files written whole or not at all: every output goes to a temporary
//! file in the target folder, is flushed to disk, and is renamed into
//! place, so a run killed at any moment, or the machine losing power,
//! leaves the old file or the new one, never a torn one. A [`Batch`] does
//! the same for many files at once with one wait for the disk instead of
//! one per file. Kept pieces of work ([`crate::checkpoint`]) are renamed
//! into place unflushed ([`replace_unflushed`]): their reader refuses a
//! torn one, and a complete run deletes them before the disk ever sees
//! them.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The temporary name beside `path`: the same folder, so the rename is
/// atomic, and the same extension, for writers that pick the format by it.
fn temporary(path: &Path) -> PathBuf {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    dir.join(format!(".tmp-{}-{name}", std::process::id()))
}

/// Write `bytes` to `path` atomically, creating the folder if needed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(bytes)
    })
}

/// Let `write` fill a temporary file (for writers that want a path, such
/// as an image encoder), then flush it and rename it to `path`.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = temporary(path);
    let result = write(&tmp).and_then(|()| std::fs::File::open(&tmp)?.sync_all());
    settle(&tmp, path, result)
}

/// Write `bytes` to `path` in an existing folder through a temporary file
/// renamed into place, not flushed to disk: a killed process leaves the
/// old file or the new one (the rename is atomic), but a system crash
/// may leave the new name with a torn or empty file. Only for files whose
/// reader detects that and whose loss costs only work done again: a flush
/// is a wait for the disk in the middle of the computation.
pub fn replace_unflushed(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary(path);
    let result = std::fs::write(&tmp, bytes);
    settle(&tmp, path, result)
}

/// Rename `tmp` to `path` if it was written, else remove it.
fn settle(tmp: &Path, path: &Path, result: std::io::Result<()>) -> std::io::Result<()> {
    if let Err(e) = result {
        let _ = std::fs::remove_file(tmp);
        return Err(e);
    }
    std::fs::rename(tmp, path)
}

/// Many files written together: each to a temporary file beside its
/// target (from any thread), then, at [`Batch::commit`], all flushed to
/// disk concurrently (the file system commits them together: one wait,
/// not one per file) and renamed into place in name order. A crash leaves
/// each file old or new, never torn; a batch dropped uncommitted removes
/// its temporary files.
pub struct Batch {
    dir: PathBuf,
    staged: Mutex<Vec<(PathBuf, PathBuf)>>,
}

impl Batch {
    /// A batch of files in `dir`, created if needed.
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        Ok(Batch {
            dir: dir.to_path_buf(),
            staged: Mutex::new(Vec::new()),
        })
    }

    /// Stage `bytes` as `name`.
    pub fn put(&self, name: &str, bytes: &[u8]) -> std::io::Result<()> {
        self.put_with(name, |tmp| std::fs::write(tmp, bytes))
    }

    /// Let `write` fill the temporary file of `name` (for writers that want
    /// a path, such as an image encoder).
    pub fn put_with(
        &self,
        name: &str,
        write: impl FnOnce(&Path) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        let path = self.dir.join(name);
        let tmp = temporary(&path);
        if let Err(e) = write(&tmp) {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        self.staged
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push((tmp, path));
        Ok(())
    }

    /// Flush every staged file to disk, then rename each into place;
    /// returns the files written, in name order.
    pub fn commit(self) -> std::io::Result<Vec<PathBuf>> {
        let mut staged = std::mem::take(
            &mut *self
                .staged
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        );
        staged.sort_by(|a, b| a.1.cmp(&b.1));
        let synced: std::io::Result<()> = std::thread::scope(|s| {
            let handles: Vec<_> = staged
                .chunks(staged.len().div_ceil(16).max(1))
                .map(|chunk| {
                    s.spawn(move || {
                        chunk
                            .iter()
                            .try_for_each(|(tmp, _)| std::fs::File::open(tmp)?.sync_all())
                    })
                })
                .collect();
            handles.into_iter().try_for_each(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(std::io::Error::other("a flush thread panicked")))
            })
        });
        let result = synced.and_then(|()| {
            staged
                .iter()
                .try_for_each(|(tmp, path)| std::fs::rename(tmp, path))
        });
        if let Err(e) = result {
            for (tmp, _) in &staged {
                let _ = std::fs::remove_file(tmp);
            }
            return Err(e);
        }
        Ok(staged.into_iter().map(|(_, p)| p).collect())
    }
}

impl Drop for Batch {
    fn drop(&mut self) {
        let staged = self
            .staged
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        for (tmp, _) in staged.drain(..) {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the bytes read back are the bytes written, and no temporary
    // file is left beside them, also when the writer fails.
    #[test]
    fn written_whole_and_nothing_left_behind() {
        let dir = std::env::temp_dir().join(format!("samd-files-{}", std::process::id()));
        let path = dir.join("a.txt");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let failed = write_atomic_with(&dir.join("b.txt"), |_| Err(std::io::Error::other("no")));
        assert!(failed.is_err() && !dir.join("b.txt").exists());
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.txt")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    // Truth: the bytes read back are the bytes staged, in name order, and
    // nothing temporary is left, also for a batch dropped uncommitted.
    #[test]
    fn a_batch_is_written_whole_and_a_dropped_one_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("samd-batch-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let b = Batch::new(&dir).unwrap();
        b.put("b.txt", b"two").unwrap();
        b.put("a.txt", b"one").unwrap();
        let written = b.commit().unwrap();
        assert_eq!(written, vec![dir.join("a.txt"), dir.join("b.txt")]);
        assert_eq!(std::fs::read(dir.join("b.txt")).unwrap(), b"two");
        let dropped = Batch::new(&dir).unwrap();
        dropped.put("c.txt", b"three").unwrap();
        drop(dropped);
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        assert_eq!(names, ["a.txt", "b.txt"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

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
/// target (from any thread), its flush to disk begun at once on a thread
/// of its own, so that the disk writes one file while the next is made;
/// at [`Batch::commit`], every flush waited for (the file system commits
/// those still open together: one wait, not one per file), then the files
/// renamed into place in name order. A crash leaves each file old or new,
/// never torn; a batch dropped uncommitted removes its temporary files.
pub struct Batch {
    dir: PathBuf,
    staged: Mutex<Vec<Staged>>,
}

/// A staged file: its temporary name, its name, its flush under way.
struct Staged {
    tmp: PathBuf,
    path: PathBuf,
    flush: std::thread::JoinHandle<std::io::Result<()>>,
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
        self.stage(name, |tmp| {
            let mut f = std::fs::File::create(tmp)?;
            f.write_all(bytes)?;
            Ok(f)
        })
    }

    /// Let `write` fill the temporary file of `name` (for writers that want
    /// a path, such as an image encoder).
    pub fn put_with(
        &self,
        name: &str,
        write: impl FnOnce(&Path) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        self.stage(name, |tmp| {
            write(tmp)?;
            std::fs::File::open(tmp)
        })
    }

    /// Let `write` fill the temporary file of `name` and hand it back
    /// open, then begin its flush.
    fn stage(
        &self,
        name: &str,
        write: impl FnOnce(&Path) -> std::io::Result<std::fs::File>,
    ) -> std::io::Result<()> {
        let path = self.dir.join(name);
        let tmp = temporary(&path);
        let file = match write(&tmp) {
            Ok(f) => f,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        };
        let flush = std::thread::Builder::new()
            .name("flush".into())
            .spawn(move || file.sync_all());
        let flush = match flush {
            Ok(f) => f,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        };
        self.staged
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(Staged { tmp, path, flush });
        Ok(())
    }

    /// Wait for every staged file's flush to disk, then rename each into
    /// place; returns the files written, in name order.
    pub fn commit(self) -> std::io::Result<Vec<PathBuf>> {
        let mut staged = std::mem::take(
            &mut *self
                .staged
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        );
        staged.sort_by(|a, b| a.path.cmp(&b.path));
        let mut names = Vec::with_capacity(staged.len());
        let mut synced = Ok(());
        for s in staged {
            let flushed = s
                .flush
                .join()
                .unwrap_or_else(|_| Err(std::io::Error::other("a flush thread panicked")));
            synced = synced.and(flushed);
            names.push((s.tmp, s.path));
        }
        let result = synced.and_then(|()| {
            names
                .iter()
                .try_for_each(|(tmp, path)| std::fs::rename(tmp, path))
        });
        if let Err(e) = result {
            for (tmp, _) in &names {
                let _ = std::fs::remove_file(tmp);
            }
            return Err(e);
        }
        Ok(names.into_iter().map(|(_, p)| p).collect())
    }
}

impl Drop for Batch {
    fn drop(&mut self) {
        let staged = self
            .staged
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // a flush still under way flushes a file no name leads to
        for s in staged.drain(..) {
            let _ = std::fs::remove_file(s.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names in `dir`, sorted.
    fn names_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        names
    }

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
        assert_eq!(names_in(&dir), ["a.txt"]);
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
        assert_eq!(names_in(&dir), ["a.txt", "b.txt"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    // Truth: the batch's promise with its flushes begun at staging: before
    // the commit no file has its name (however far its flush got), a
    // writer that fails leaves nothing, and after the commit every file has
    // the bytes staged for it and nothing temporary is left.
    #[test]
    fn nothing_is_named_before_the_commit() {
        let dir = std::env::temp_dir().join(format!("samd-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let b = Batch::new(&dir).unwrap();
        let big: Vec<u8> = (0..3_000_000u32).map(|i| (i % 251) as u8).collect();
        b.put("big.bin", &big).unwrap();
        b.put_with("b.txt", |tmp| std::fs::write(tmp, b"two"))
            .unwrap();
        let failed = b.put_with("c.txt", |_| Err(std::io::Error::other("no")));
        assert!(failed.is_err());
        std::thread::sleep(std::time::Duration::from_millis(50));
        for name in ["big.bin", "b.txt", "c.txt"] {
            assert!(!dir.join(name).exists(), "{name} before the commit");
        }
        let written = b.commit().unwrap();
        assert_eq!(written, vec![dir.join("b.txt"), dir.join("big.bin")]);
        assert_eq!(std::fs::read(dir.join("big.bin")).unwrap(), big);
        assert_eq!(std::fs::read(dir.join("b.txt")).unwrap(), b"two");
        assert_eq!(names_in(&dir), ["b.txt", "big.bin"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

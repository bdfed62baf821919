//! Files written whole or not at all: every output and every kept piece of
//! work goes to a temporary file in the target folder, is flushed to disk,
//! and is renamed into place, so a run killed at any moment leaves the old
//! file or the new one, never a torn one.

use std::io::Write as _;
use std::path::{Path, PathBuf};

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
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path)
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
}

//! What the benches share: the paths of the project's problem files.

use std::path::PathBuf;

/// A file of the samd-opt repository, by its path from the root.
pub fn repo_file(rel: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
}

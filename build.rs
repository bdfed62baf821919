//! Embeds the git commit the binary is built from (SAMD_OPT_COMMIT), for
//! `--version`, summary.json and report.html. Without git or outside a
//! repository (a source tarball, `cargo install` from a copy) it is
//! "unknown"; a tree whose sources differ from the commit gets "-dirty".

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // rebuilt when the sources or the checked-out commit change
    for p in ["src", "Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={p}");
    }
    // cargo reruns a script that watches a missing path at every build, so
    // only paths that exist are watched: a branch whose ref lives in
    // packed-refs is watched there and by a directory; a missing
    // packed-refs needs no watch (packing the refs removes the loose ref,
    // which is watched)
    let watch = |path: &Path| {
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    };
    for p in ["HEAD", "packed-refs"] {
        if let Some(path) = git(&["rev-parse", "--git-path", p]) {
            watch(Path::new(&path));
        }
    }
    if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
        if let Some(path) = git(&["rev-parse", "--git-path", &head]) {
            let path = Path::new(&path);
            // else its nearest directory that exists, where the loose ref
            // will appear (packing the refs removes a branch's empty
            // directories: `refs/heads/a` of branch `a/b`)
            match path.exists() {
                true => watch(path),
                false => path
                    .ancestors()
                    .find(|d| d.exists())
                    .into_iter()
                    .for_each(watch),
            }
        }
    }
    let commit = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&[
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "src",
                "Cargo.toml",
                "Cargo.lock",
                "build.rs",
            ])
            .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c}-dirty")
            } else {
                c
            }
        }
        _ => "unknown".to_string(),
    };
    println!("cargo:rustc-env=SAMD_OPT_COMMIT={commit}");
}
